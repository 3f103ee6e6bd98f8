"""G2P's parts, each on its own and together, on the real model and real TorchRL parts."""

import math

import mujoco
import numpy as np
import torch
from tensordict import TensorDict

from tendon_rl import seeding, targets
from tendon_rl.algos.babbling import BabblingCollector, babbling_signal
from tendon_rl.algos.ensemble import torch_generator
from tendon_rl.algos.g2p.core import G2P, G2PConfig
from tendon_rl.algos.g2p.inverse_map import InverseMapLoss, InverseMapTrainer, make_inverse_map
from tendon_rl.envs import make_model

SMALL = G2PConfig(babbling_samples=1200, babbling_discard=200, epochs=2, refine_epochs=1, attempt_samples=400)


def test_babbling_signal_is_piecewise_constant_with_1_s_levels():
    a = babbling_signal(np.random.default_rng(0), 200_000)
    assert a.shape == (200_000, 3) and (a >= 0).all() and (a < 1).all()
    jumps = (np.diff(a, axis=0) != 0).sum(axis=0)
    np.testing.assert_allclose(200_000 / jumps, 100, rtol=0.1)  # p = 0.01 per sample
    first = np.argmax(a != 0, axis=0)
    assert all((a[:f, m] == 0).all() for m, f in enumerate(first))  # starts at 0
    assert abs(np.corrcoef(a[:, 0], a[:, 1])[0, 1]) < 0.1  # muscles independent


def test_kinematics_are_finite_differences_and_rmse_skips_a_quarter():
    q = np.stack([np.sin(np.linspace(0, 6, 500)), np.cos(np.linspace(0, 6, 500))], axis=1)
    k = targets.kinematics(q, 0.01)
    np.testing.assert_array_equal(k[:, 0], q[:, 0])
    np.testing.assert_allclose(k[:, 1], np.gradient(q[:, 0], 0.01))
    np.testing.assert_allclose(k[:, 5], np.gradient(np.gradient(q[:, 1], 0.01), 0.01))
    achieved = q.copy()
    achieved[:125] += 10.0  # the first 25 % are ignored
    achieved[125:, 1] += 0.1
    np.testing.assert_allclose(targets.rmse(q, achieved), [0.0, 0.1], atol=1e-12)


def test_babbling_collector_pairs_each_activation_with_the_posture_after_its_step():
    seed, k = 7, 7000.0
    collector = BabblingCollector([0.0, k], [seed, seed], samples=600, discard=100, progress=False)
    data = next(iter(collector))
    collector.shutdown()
    assert data.batch_size == (2, 500)
    # Paired runs: the same activations at both stiffness values, different motion.
    torch.testing.assert_close(data["activation"][0], data["activation"][1], rtol=0, atol=0)
    assert (data["joint_pos"][0] - data["joint_pos"][1]).abs().max() > 0.01
    # The activations are the run's babbling stream; replaying them with mj_step gives the postures.
    u = babbling_signal(seeding.generators([seed], 1, seeding.BABBLING)[0], 600)
    np.testing.assert_allclose(data["activation"][1].numpy(), u[100:], atol=1e-7)
    m = make_model("air", k)
    d = mujoco.MjData(m)
    q = []
    for a in u.astype(np.float32):
        d.ctrl[:] = a
        mujoco.mj_step(m, d)
        q.append(d.qpos.copy())
    np.testing.assert_allclose(data["joint_pos"][1].numpy(), np.array(q)[100:], atol=1e-6)
    np.testing.assert_allclose(data["kinematics"][1].numpy(), targets.kinematics(np.array(q), 0.01)[100:],
                               rtol=1e-5, atol=1e-3)
    assert not data["diverged"].any()


def test_inverse_map_is_6_15_3_glorot_with_zero_biases_and_sigmoid_output():
    net = make_inverse_map([torch.Generator().manual_seed(0)]).module
    assert [tuple(w.shape) for w in net.weights] == [(1, 6, 15), (1, 15, 3)]
    assert all((b == 0).all() for b in net.biases)
    assert net.weights[0].abs().max() <= math.sqrt(6 / 21) and net.weights[0].std() > 0.2
    y = net(torch.randn(1, 100, 6, generator=torch.Generator().manual_seed(1)))
    assert ((y > 0) & (y < 1)).all()


def test_inverse_map_loss_is_each_members_mse_summed():
    imap = make_inverse_map([torch.Generator().manual_seed(i) for i in range(2)])
    td = TensorDict(kinematics=torch.randn(2, 32, 6), activation=torch.rand(2, 32, 3), batch_size=[2, 32])
    out = InverseMapLoss(imap)(td)
    pred = imap.module(td["kinematics"])
    mse = ((pred - td["activation"]) ** 2).mean(dim=(1, 2))
    torch.testing.assert_close(out["mse"], mse.detach())
    torch.testing.assert_close(out["loss_inverse_map"], mse.sum())
    assert set(out.keys()) == {"loss_inverse_map", "mse"}


def _data(seed, n=600):
    g = torch.Generator().manual_seed(seed)
    return TensorDict(kinematics=torch.randn(n, 6, generator=g), activation=torch.rand(n, 3, generator=g),
                      batch_size=[n])


def test_an_ensemble_trains_each_map_exactly_as_alone():
    seeds = [3, 4, 5]
    rngs = seeding.generators(seeds, 3, seeding.MAP)
    ens = InverseMapTrainer(make_inverse_map([torch_generator(r) for r in rngs]), rngs)
    data = torch.stack([_data(s) for s in seeds])
    curves = ens.fit(data, 3)
    for i, s in enumerate(seeds):
        rng = seeding.generators([s], 1, seeding.MAP)
        alone = InverseMapTrainer(make_inverse_map([torch_generator(r) for r in rng]), rng)
        c = alone.fit(data[i:i + 1], 3)
        np.testing.assert_array_equal(curves["train_mse"][i], c["train_mse"][0])
        np.testing.assert_array_equal(curves["val_mse"][i], c["val_mse"][0])
        for p_ens, p_alone in zip(ens.inverse_map.parameters(), alone.inverse_map.parameters()):
            assert torch.equal(p_ens[i], p_alone[0])
    assert curves["train_mse"][:, -1].std() > 0  # the members really differ


def test_training_follows_the_protocol_split_and_batches():
    rng = seeding.generators([0], 1, seeding.MAP)
    tr = InverseMapTrainer(make_inverse_map([torch_generator(r) for r in rng]), rng)
    tr.fit(_data(0, 1000)[None], 2)
    state = tr.optimizer.state[next(tr.inverse_map.parameters())]
    assert int(state["step"]) == 2 * math.ceil(800 / 32)  # 80 % train, minibatch 32
    assert tr.optimizer.param_groups[0]["lr"] == 0.01


def test_refinement_appends_the_attempt_less_its_first_fifth_and_continues_the_optimiser():
    g = G2P(SMALL, [0], progress=False)
    g.babble([7000.0])
    g.fit()
    steps = int(g.trainer.optimizer.state[next(g.inverse_map.parameters())]["step"])
    rec = g.attempt(targets.cyclical(400)[None], [7000.0])
    g.refine(rec)
    assert g.data.batch_size == (1, 1000 + 320)
    torch.testing.assert_close(g.data["activation"][0, 1000:], rec["command"][0, 80:])
    after = int(g.trainer.optimizer.state[next(g.inverse_map.parameters())]["step"])
    assert after == steps + math.ceil(round(0.8 * 1320) / 32)


def test_a_run_alone_equals_the_same_run_in_a_batch():
    target = np.stack([targets.cyclical(400)] * 3)
    batch = G2P(SMALL, [0, 1, 1], progress=False)
    batch.babble([0.0, 7000.0, 20000.0])
    batch.fit()
    err_batch = batch.rmse(batch.attempt(target, [0.0, 7000.0, 20000.0]))
    alone = G2P(SMALL, [1], progress=False)
    alone.babble([7000.0])
    alone.fit()
    err_alone = alone.rmse(alone.attempt(target[:1], [7000.0]))
    np.testing.assert_array_equal(err_batch[1], err_alone[0])  # bit for bit
    assert not np.allclose(err_batch[1], err_batch[2])


def test_select_copies_maps_data_and_optimiser_state():
    g = G2P(SMALL, [0, 1], progress=False)
    g.babble([7000.0, 1000.0])
    g.fit()
    copies = g.select([1, 1, 0])
    for p, q in zip(copies.inverse_map.parameters(), g.inverse_map.parameters()):
        torch.testing.assert_close(p, q[[1, 1, 0]])
    torch.testing.assert_close(copies.data["kinematics"], g.data["kinematics"][[1, 1, 0]])
    # Training on: each copy continues exactly as its source would.
    a = copies.fit(1)
    b = g.fit(1)
    np.testing.assert_allclose(a["train_mse"], b["train_mse"][[1, 1, 0]], rtol=1e-6)


def test_open_loop_plays_every_sample_from_the_first_one():
    """The collector may probe the policy before collecting; the attempt still starts
    with sample 0 of the command (the policy reads the env's step count)."""
    from tendon_rl.algos.g2p.core import open_loop

    u = babbling_signal(np.random.default_rng(5), 300).astype(np.float32)
    rec = open_loop(u[None], [4000.0], [0], progress=False)
    m = make_model("air", 4000.0)
    d = mujoco.MjData(m)
    q = []
    for a in u:
        d.ctrl[:] = a
        mujoco.mj_step(m, d)
        q.append(d.qpos.copy())
    np.testing.assert_allclose(rec["joint_pos"][0].numpy(), np.array(q), atol=1e-6)
