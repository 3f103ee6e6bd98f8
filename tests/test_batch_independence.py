"""A run's numbers do not depend on which batch, or how large a batch, it runs in: bit for
bit, over several seeds, odd numbers of runs, every position in the batch (the last
members of a tensor are where SIMD code hands over to scalar code), and lengths that are
not multiples of any vector width."""

import os

import numpy as np
import pytest
import torch

from tendon_rl import targets
from tendon_rl.algos.configs import WalkSearchConfig
from tendon_rl.algos.ensemble import EnsembleMLP, tree_sum
from tendon_rl.algos.g2p import locomotion as L
from tendon_rl.algos.g2p.core import G2P, G2PConfig
from tendon_rl.algos.ppo import PPO, PPOConfig

# 1013 babbled samples (810 to train: minibatches of 32 and a last one of 10), 397-sample attempts.
ODD = G2PConfig(babbling_samples=1213, babbling_discard=200, epochs=2, refine_epochs=1, attempt_samples=400)


# The maps of every body: the leg's (2 joints, 3 muscles), the elbow's (1, 6), the fingers' (4, 5).
MAP_SIZES = [(6, 15, 3), (3, 15, 6), (12, 15, 5)]


def _copy(net, members, **kwargs):
    sub = EnsembleMLP([torch.Generator() for _ in members], net.sizes, activation=net.activation,
                      output=net.output, **kwargs)
    with torch.no_grad():
        for p, q in zip(sub.parameters(), net.parameters()):
            p.copy_(q[members])
    return sub


@pytest.mark.parametrize("threads", [1, max(2, os.cpu_count() or 1)])
@pytest.mark.parametrize("sizes", MAP_SIZES)
@pytest.mark.parametrize("output", ["sigmoid", "tanh", None])
def test_an_ensemble_member_computes_the_same_alone_forward_and_backward(output, sizes, threads):
    """Alone, or at any place in an ensemble of 2, 3 or 33, a member's outputs and gradients
    are the same, bit for bit, on 1 thread and on several, for minibatches of any length."""
    before = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        net = EnsembleMLP([torch.Generator().manual_seed(s) for s in range(33)], sizes, activation="relu",
                          output=output)
        for n in (1, 7, 10, 32, 97):
            x = torch.randn(33, n, sizes[0], generator=torch.Generator().manual_seed(n)) * 3
            y = net(x)
            grads = torch.autograd.grad(y.square().sum(), list(net.parameters()))
            for members in ([32], [1, 32], [0, 16, 32], [32, *range(32)]):
                sub = _copy(net, members)
                y_sub = sub(x[members])
                pos = members.index(32)
                assert torch.equal(y_sub[pos], y[32]), (n, members)
                for g_sub, g in zip(torch.autograd.grad(y_sub.square().sum(), list(sub.parameters())), grads):
                    assert torch.equal(g_sub[pos], g[32]), (n, members)
    finally:
        torch.set_num_threads(before)


def test_the_exact_kernel_is_the_product_and_the_blas_kernel_agrees_closely():
    """The exact kernel computes x @ w + b (against float64), and so does "blas"."""
    net = EnsembleMLP([torch.Generator().manual_seed(s) for s in range(3)], (6, 15, 3), output=None)
    x = torch.randn(3, 50, 6)
    w0, b0, w1, b1 = (p.detach().double() for p in (net.weights[0], net.biases[0], net.weights[1], net.biases[1]))
    want = torch.relu(x.double() @ w0 + b0) @ w1 + b1
    torch.testing.assert_close(net(x).double(), want, rtol=1e-5, atol=1e-5)
    torch.testing.assert_close(_copy(net, [0, 1, 2], kernel="blas")(x).double(), want, rtol=1e-5, atol=1e-5)
    with pytest.raises(ValueError, match="kernel must be exact or blas"):
        EnsembleMLP([torch.Generator()], (2, 1), kernel="fast")


def test_tree_sum_adds_halves_pairwise():
    t = torch.tensor([[1e8, 1.0, -1e8, 1.0, 3.0]], dtype=torch.float32)
    # ((1e8 + -1e8) + (1 + 1)) + 3, the halves first; a left-to-right sum gives 3 + 1 (1e8 + 1 == 1e8)
    assert tree_sum(t, 1).item() == 5.0
    assert torch.equal(tree_sum(t[:, :4], 1), torch.tensor([[2.0]]))
    assert tree_sum(torch.ones(2, 1), 1).shape == (2, 1)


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


SHORT = G2PConfig(babbling_samples=1213, babbling_discard=200, epochs=1, refine_epochs=1, attempt_samples=307)


def _g2p_numbers(seeds, ks, cfg=SHORT, **body):
    """A run's numbers after babbling, training, an attempt, a refinement on it (which
    appends 307 - 61 samples: a last minibatch of another length) and a second attempt."""
    g = G2P(cfg, seeds, progress=False, **body)
    g.babble(ks)
    curves = g.fit()
    target = np.broadcast_to(g.cyclical_target(cfg.attempt_samples), (len(seeds), cfg.attempt_samples,
                                                                      len(g.layout.joints)))
    first = g.attempt(target, ks)
    g.refine(first)
    return {"train_mse": curves["train_mse"], "val_mse": curves["val_mse"], "first": g.rmse(first),
            "second": g.rmse(g.attempt(target, ks)), "params": [p.detach().clone() for p in g.inverse_map.parameters()]}


def _assert_member(batch, i, alone):
    for key in ("train_mse", "val_mse", "first", "second"):
        np.testing.assert_array_equal(batch[key][i], alone[key][0], err_msg=key)
    for p, q in zip(batch["params"], alone["params"]):
        assert torch.equal(p[i], q[0])


@pytest.fixture
def several_torch_threads():
    """torch set to several threads around the test: G2P must pin its own work to one."""
    before = torch.get_num_threads()
    torch.set_num_threads(max(2, os.cpu_count() or 1))
    yield
    torch.set_num_threads(before)


@pytest.mark.threads_set
def test_a_leg_run_is_the_same_in_batches_of_1_2_3_and_33_with_mixed_stiffness(several_torch_threads):
    ks = [float(k) for k in np.resize([0, 500, 1000, 2000, 4000, 7000, 10000, 15000, 20000], 33)]
    seeds = [3 * i + 1 for i in range(33)]
    batch = _g2p_numbers(seeds, ks)
    for i in (0, 32):  # the first place and the last
        alone = _g2p_numbers([seeds[i]], [ks[i]])
        _assert_member(batch, i, alone)
        two = _g2p_numbers([seeds[(i + 5) % 33], seeds[i]], [ks[(i + 5) % 33], ks[i]])
        _assert_member(two, 1, alone)
        three = _g2p_numbers([seeds[i], seeds[1], seeds[2]], [ks[i], ks[1], ks[2]])
        _assert_member(three, 0, alone)
    assert not np.array_equal(batch["first"][0], batch["first"][9])  # same K, another seed: another run


@pytest.mark.threads_set
@pytest.mark.parametrize("body", ["myoelbow", "motorfinger", "myofinger"])
def test_a_run_of_every_body_is_the_same_alone_and_in_a_batch_with_mixed_stiffness(body, several_torch_threads):
    cfg = G2PConfig(babbling_samples=613, babbling_discard=100, epochs=1, refine_epochs=1, attempt_samples=157)
    seeds, ks = [5, 2, 5], [500.0, 0.0, 2000.0]
    batch = _g2p_numbers(seeds, ks, cfg, body=body)
    for i in (0, 2):
        _assert_member(batch, i, _g2p_numbers([seeds[i]], [ks[i]], cfg, body=body))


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
