"""What G2P must do, checked against the physics and hand computations: a trained map
predicts babbling it never saw, every one of its inputs matters, refinement learns from
what was really applied at each posture, and each adaptation condition starts from the
right map and refines at the right stiffness."""

import math

import mujoco
import numpy as np
import pytest
import torch
from helpers import reproduce_config
from tensordict import TensorDict

from tendon_rl import seeding, targets
from tendon_rl.algos.babbling import BabblingCollector
from tendon_rl.algos.ensemble import torch_generator
from tendon_rl.algos.g2p.core import G2P, G2PConfig
from tendon_rl.algos.g2p.inverse_map import InverseMapTrainer, make_inverse_map
from tendon_rl.envs import make_model
from tendon_rl.experiments import adaptation
from tendon_rl.seeding import run_seed
from tendon_rl.experiments.configs import AdaptationG2PConfig
from tendon_rl.reproduce import resolve

K = 5000.0
# The published 20 epochs: after 8 the map beat the best constant on held-out babbling by
# 2-22 % across seeds 3-5 (too near the bound to test); after 20 by 18-31 %.
TRAIN = G2PConfig(babbling_samples=3200, babbling_discard=200, epochs=20)
SMALL = AdaptationG2PConfig(babbling_samples=1200, babbling_discard=200, epochs=2, refine_epochs=1,
                            attempt_samples=200, adaptation_refinements=1)


@pytest.fixture(scope="module")
def held_out():
    """Babbling of another seed at the same K: (kinematics, activation)."""
    collector = BabblingCollector([K], [99], samples=2200, discard=200, progress=False)
    data = next(iter(collector))
    collector.shutdown()
    return data["kinematics"][0].numpy(), data["activation"][0].numpy()


@pytest.fixture(scope="module")
def trained():
    g = G2P(TRAIN, [3], progress=False)
    g.babble([K])
    g.fit()
    return g


def _mse(g, kinematics, activation):
    return float(np.mean((g.trainer.predict(kinematics[None])[0] - activation) ** 2))


def test_a_trained_map_beats_an_untrained_one_and_a_constant_on_held_out_babbling(trained, held_out):
    kin, act = held_out
    constant = float(np.mean((act - trained.data["activation"][0].numpy().mean(0)) ** 2))  # the best constant
    untrained = _mse(G2P(TRAIN, [3], progress=False), kin, act)
    mse = _mse(trained, kin, act)
    # Activations are not fully determined by kinematics (co-contraction), so the margin is modest.
    assert mse < 0.9 * constant and mse < 0.6 * untrained, (mse, constant, untrained)


def test_every_input_of_the_map_matters(trained, held_out):
    kin, _ = held_out
    base = trained.trainer.predict(kin[None])[0]
    for j in range(6):
        moved = kin.copy()
        moved[:, j] += kin[:, j].std()
        change = np.abs(trained.trainer.predict(moved[None])[0] - base).mean()
        assert change > 1e-3, (j, change)


def test_refinement_pairs_the_posture_after_each_sample_with_the_activation_applied_in_it():
    g = G2P(SMALL, [0], progress=False)
    g.babble([K])
    g.fit()
    n0 = g.data.batch_size[1]
    rec = g.attempt(targets.cyclical(200)[None], [K])
    g.add_attempt(rec)
    command = rec["command"][0].numpy()
    # The physics: replay the applied activations with mj_step; posture t is after sample t.
    m = make_model("air", K)
    d = mujoco.MjData(m)
    q = []
    for a in command:
        d.ctrl[:] = a
        mujoco.mj_step(m, d)
        q.append(d.qpos.copy())
    q = np.array(q)
    dq = np.gradient(q, 0.01, axis=0)
    kin = np.stack([q[:, 0], dq[:, 0], np.gradient(dq[:, 0], 0.01), q[:, 1], dq[:, 1], np.gradient(dq[:, 1], 0.01)], 1)
    start = 40  # the first fifth is left out
    new = g.data[0, n0:]
    assert new.batch_size == (160,)
    np.testing.assert_array_equal(new["activation"].numpy(), command[start:])
    np.testing.assert_allclose(new["kinematics"].numpy(), kin[start:], rtol=1e-4, atol=1e-3)


def test_each_adaptation_condition_starts_from_its_first_stiffness_map_and_refines_at_its_second():
    a, b = 7000.0, 1000.0
    cfg = reproduce_config("experiment=adaptation", f"stiffness=[{a},{b}]", "progress=false",
                           *(f"g2p.{k}={getattr(SMALL, k)}" for k in ("babbling_samples", "babbling_discard", "epochs",
                                                                      "refine_epochs", "attempt_samples",
                                                                      "adaptation_refinements")))
    rows = [r for r in adaptation.run(resolve(cfg), [0]) if r["task"] == "cyclical" and r["joint"] in ("hip", "knee")]
    got = {(r["condition"], r["step"], r["joint"]): r["value"] for r in rows}
    target = targets.cyclical(SMALL.attempt_samples)[None]
    k_of = {"A": a, "B": b}
    for cond in adaptation.CONDITIONS:
        g = G2P(SMALL, [run_seed(0, 0)], progress=False)
        g.babble([k_of[cond[0]]])  # babbled on the first letter's stiffness
        g.fit()
        for step in (0, 1):
            rec = g.attempt(target, [k_of[cond[2]]])  # run, and refined, on the second's
            hip, knee = g.rmse(rec)[0]
            assert (got[cond, step, "hip"], got[cond, step, "knee"]) == (hip, knee), (cond, step)
            g.refine(rec)
    assert got["A_B", 0, "hip"] != got["B_B", 0, "hip"] and got["A_B", 0, "hip"] != got["A_A", 0, "hip"]


def test_the_protocol_split_keeps_validation_samples_out_of_training():
    """Per member, every epoch's minibatches together are one 80 % of the samples, each once,
    and the validation MSE is taken on the other 20 %: the same split all through one fit."""
    E, n, epochs = 2, 1000, 2
    rngs = seeding.generators([0, 1], E, seeding.MAP)
    trainer = InverseMapTrainer(make_inverse_map([torch_generator(r) for r in rngs]), rngs)
    g = torch.Generator().manual_seed(7)
    data = TensorDict(kinematics=torch.randn(E, n, 6, generator=g), activation=torch.rand(E, n, 3, generator=g),
                      batch_size=[E, n])
    calls = []  # the kinematics of every call of the loss: minibatches, then the validation set, per epoch
    trainer.loss.register_forward_pre_hook(lambda module, args: calls.append(args[0]["kinematics"].clone()))
    trainer.fit(data, epochs)
    per_epoch = math.ceil(800 / 32) + 1
    assert len(calls) == epochs * per_epoch
    for e in range(E):
        index = {tuple(row.tolist()): i for i, row in enumerate(data["kinematics"][e])}
        assert len(index) == n  # every sample is recognisable by its kinematics

        def samples(k):
            return [index[tuple(row.tolist())] for row in k[e]]

        val = set(samples(calls[per_epoch - 1]))
        assert len(val) == 200
        for epoch in range(epochs):
            block = calls[epoch * per_epoch:(epoch + 1) * per_epoch]
            trained = [i for k in block[:-1] for i in samples(k)]
            assert len(trained) == 800 and len(set(trained)) == 800
            assert not set(trained) & val and set(trained) | val == set(range(n))
            assert set(samples(block[-1])) == val
