"""A run's numbers do not depend on which batch, or how large a batch, it runs in: bit for
bit, over several seeds, odd numbers of runs, every position in the batch (the last
members of a tensor are where SIMD code hands over to scalar code), and lengths that are
not multiples of any vector width."""

import numpy as np
import pytest
import torch

from tendon_rl import targets
from tendon_rl.algos.configs import WalkSearchConfig
from tendon_rl.algos.ensemble import EnsembleMLP
from tendon_rl.algos.g2p import locomotion as L
from tendon_rl.algos.g2p.core import G2P, G2PConfig
from tendon_rl.algos.ppo import PPO, PPOConfig

# 1013 babbled samples (810 to train: minibatches of 32 and a last one of 10), 397-sample attempts.
ODD = G2PConfig(babbling_samples=1213, babbling_discard=200, epochs=2, refine_epochs=1, attempt_samples=400)


@pytest.mark.parametrize("output", ["sigmoid", "tanh", None])
def test_an_ensemble_member_computes_the_same_alone_forward_and_backward(output):
    gens = [torch.Generator().manual_seed(s) for s in range(5)]
    net = EnsembleMLP(gens, (6, 15, 3), activation="relu", output=output)
    for n in (1, 3, 7, 13, 33, 97, 3001):
        x = torch.randn(5, n, 6, generator=torch.Generator().manual_seed(n)) * 3
        y = net(x)
        grads = torch.autograd.grad(y.square().sum(), list(net.parameters())) if n <= 97 else None
        for members in ([4], [2, 4], [0, 1, 2]):
            sub = EnsembleMLP([torch.Generator() for _ in members], (6, 15, 3), activation="relu", output=output)
            with torch.no_grad():
                for p, q in zip(sub.parameters(), net.parameters()):
                    p.copy_(q[members])
            y_sub = sub(x[members])
            assert torch.equal(y_sub, y[members]), (n, members)
            if grads is not None:
                for g_sub, g in zip(torch.autograd.grad(y_sub.square().sum(), list(sub.parameters())), grads):
                    assert torch.equal(g_sub, g[members]), (n, members)


def test_the_map_output_is_a_sigmoid():
    net = EnsembleMLP([torch.Generator().manual_seed(0)], (2, 1), activation="relu", output="sigmoid")
    with torch.no_grad():
        net.weights[0].fill_(1.0)
    x = torch.tensor([[[-200.0, 0.0], [0.0, 0.0], [1.0, 1.0], [50.0, 0.0]]], requires_grad=True)
    y = net(x)[0, :, 0]
    torch.testing.assert_close(y, torch.tensor([0.0, 0.5, 1 / (1 + np.exp(-2.0)), 1.0], dtype=torch.float32))
    (g,) = torch.autograd.grad(y.sum(), x)
    torch.testing.assert_close(g[0, :, 0], (y * (1 - y)).detach())  # no NaN where exp(-x) overflows


def _g2p_run(seeds, stiffness, target):
    g = G2P(ODD, seeds, progress=False)
    g.babble(stiffness)
    curves = g.fit()
    first = g.attempt(target, stiffness)
    g.refine(first)
    second = g.attempt(target, stiffness)
    return g, curves, g.rmse(first), g.rmse(second)


def test_g2p_runs_are_the_same_alone_and_in_an_odd_batch_at_every_position():
    seeds, ks = [2, 5, 11, 2, 7], [7000.0, 0.0, 3000.0, 20000.0, 7000.0]
    target = np.broadcast_to(targets.cyclical(397), (5, 397, 2))
    batch, curves, err1, err2 = _g2p_run(seeds, ks, target)
    for i in (0, 3, 4):  # first, one before the last, last
        alone, c, e1, e2 = _g2p_run([seeds[i]], [ks[i]], target[:1])
        np.testing.assert_array_equal(curves["train_mse"][i], c["train_mse"][0])
        np.testing.assert_array_equal(curves["val_mse"][i], c["val_mse"][0])
        np.testing.assert_array_equal(err1[i], e1[0])
        np.testing.assert_array_equal(err2[i], e2[0])
        for p, q in zip(batch.inverse_map.parameters(), alone.inverse_map.parameters()):
            assert torch.equal(p[i], q[0])
    assert not np.array_equal(err1[0], err1[4])  # same K, other seed: really another run


def test_ppo_runs_are_the_same_alone_and_in_an_odd_batch_at_every_position():
    cfg = PPOConfig(total_steps=400, rollout=200, minibatch=40)  # 40 samples: not a multiple of 16
    seeds, ks = [3, 8, 3, 13, 21], [5000.0, 0.0, 20000.0, 5000.0, 2000.0]
    batch = PPO(cfg, ks, seeds)
    returns = batch.train(progress=False)
    for i in (0, 4):
        alone = PPO(cfg, [ks[i]], [seeds[i]])
        assert alone.train(progress=False)[0] == returns[i]
        for p, q in zip(batch.params, alone.params):
            assert torch.equal(p[i], q[0])


def test_the_locomotion_search_is_the_same_alone_and_in_a_batch():
    cfg = G2PConfig(babbling_samples=1213, babbling_discard=200, epochs=2)
    loc = WalkSearchConfig(steps=2, max_exploration=3, exploitation=2, threshold=0.05)
    seeds, ks = [4, 9, 4], [4000.0, 1000.0, 0.0]

    def search(seeds, ks):
        g = G2P(cfg, seeds, progress=False)
        g.babble(ks)
        g.fit()
        return L.search(g, ks, loc)

    batch = search(seeds, ks)
    for i in (0, 2):
        alone = search([seeds[i]], [ks[i]])
        for key, value in batch.items():
            np.testing.assert_array_equal(value[i], alone[key][0], err_msg=key)
