"""PPO from TorchRL parts, many runs at once: the pieces and the independence of runs."""

from dataclasses import asdict

import numpy as np
import pytest
import torch

from tendon_rl.algos.ppo import PPO, CheckpointError, NoiseStream, PPOConfig, RunNormal, per_run_clip_

SHORT = PPOConfig(total_steps=1024, rollout=256)


def test_observation_is_the_published_qpos_and_qvel():
    ppo = PPO(SHORT, [5000.0], [0])
    td = ppo.env.reset()
    obs = td["observation"][0].numpy()
    sim = ppo.env.base_env.sim
    np.testing.assert_allclose(obs, np.concatenate([sim.bind("qpos")[0], sim.bind("qvel")[0]]), atol=1e-6)
    assert obs.shape == (8,)


def test_actor_and_critic_are_the_published_networks():
    ppo = PPO(SHORT, [0.0, 1.0], [0, 1])
    mlp = ppo.actor.module[0].module[0].module
    assert mlp.sizes == (8, 64, 64, 3) and mlp.activation == "tanh" and mlp.members == 2
    assert ppo.critic.module.sizes == (8, 64, 64, 1)
    log_std = ppo.actor.module[0].module[1].module.log_std
    assert log_std.shape == (2, 3) and (log_std == 0).all()
    assert ppo.optimizer.param_groups[0]["eps"] == 1e-5 and ppo.optimizer.param_groups[0]["lr"] == 1e-3


def test_lr_and_clip_anneal_linearly_to_zero():
    ppo = PPO(SHORT, [0.0], [0])
    ppo._anneal(0)
    assert ppo.optimizer.param_groups[0]["lr"] == pytest.approx(1e-3)
    assert float(ppo.loss.clip_epsilon) == pytest.approx(0.2)
    assert float(ppo.loss.clip_value) == pytest.approx(0.2)
    ppo._anneal(ppo.updates // 2)
    assert ppo.optimizer.param_groups[0]["lr"] == pytest.approx(0.5e-3)
    assert float(ppo.loss.clip_epsilon) == pytest.approx(0.1)
    assert float(ppo.loss.clip_value) == pytest.approx(0.1)  # baselines' cliprange clips the value too


def test_sampling_noise_is_per_run():
    loc, scale = torch.zeros(3, 2), torch.ones(3, 2)
    batch = NoiseStream([torch.Generator().manual_seed(s) for s in (5, 6, 7)], block=4)
    alone = NoiseStream([torch.Generator().manual_seed(6)], block=4)
    for _ in range(6):  # across a refill of the blocks
        a = RunNormal(loc, scale, batch).sample()
        b = RunNormal(loc[1:2], scale[1:2], alone).sample()
        assert torch.equal(a[1], b[0]) and not torch.equal(a[0], a[1])


def test_an_interrupted_training_resumes_bit_for_bit(tmp_path):
    """Killed after its third update (checkpoints after every update), then resumed in
    a new trainer: the simulations mid-episode, noise, shuffling, Adam and returns carry on."""
    cfg = PPOConfig(total_steps=1280, rollout=256)  # 5 updates; episodes end at step 1000, mid-rollout
    whole = PPO(cfg, [0.0, 5000.0], [0, 1])
    returns = whole.train(progress=False)

    def stop(update, logs):
        if update == 3:
            raise KeyboardInterrupt

    ckpt = tmp_path / "checkpoint.pt"
    with pytest.raises(KeyboardInterrupt):
        PPO(cfg, [0.0, 5000.0], [0, 1]).train(progress=False, log=stop, checkpoint=ckpt, checkpoint_every_s=0)
    assert torch.load(ckpt, weights_only=True)["update"] == 3
    resumed = PPO(cfg, [0.0, 5000.0], [0, 1])
    assert resumed.train(progress=False, checkpoint=ckpt) == returns
    for p, q in zip(whole.params, resumed.params):
        assert torch.equal(p, q)
    assert torch.load(ckpt, weights_only=True)["update"] == 5


def test_a_damaged_or_foreign_checkpoint_is_refused(tmp_path):
    ckpt = tmp_path / "checkpoint.pt"
    PPO(SHORT, [0.0], [0]).train(progress=False, checkpoint=ckpt)
    # What a checkpoint names, as written before tendon_rl.identity (so they still resume):
    # the config's fields, the seeds and the stiffness of each simulation.
    assert torch.load(ckpt, weights_only=True)["identity"] == {"config": asdict(SHORT), "seeds": [0],
                                                                 "stiffness": [0.0]}
    with pytest.raises(CheckpointError, match=r"checkpoint of another training \(differs in: seeds\)"):
        PPO(SHORT, [0.0], [1]).train(progress=False, checkpoint=ckpt)
    ckpt.write_bytes(ckpt.read_bytes()[:1000])  # truncated
    with pytest.raises(CheckpointError, match=r"checkpoint.pt is not a readable checkpoint .*delete it"):
        PPO(SHORT, [0.0], [0]).train(progress=False, checkpoint=ckpt)


def test_gradient_norms_are_clipped_per_run():
    p = torch.nn.Parameter(torch.zeros(2, 3))
    p.grad = torch.tensor([[3.0, 4.0, 0.0], [0.1, 0.0, 0.0]])
    norms = per_run_clip_([p], 0.5)
    torch.testing.assert_close(norms, torch.tensor([5.0, 0.1]))
    torch.testing.assert_close(p.grad[0].norm(), torch.tensor(0.5), atol=1e-5, rtol=0)
    torch.testing.assert_close(p.grad[1], torch.tensor([0.1, 0.0, 0.0]))  # under the limit: untouched


def test_a_runs_gradient_is_clipped_over_all_its_parameters_together():
    """A run's norm is over every parameter of the run (weights and biases together), and
    clipping scales all of them by one factor: the direction is kept."""
    w, b = torch.nn.Parameter(torch.zeros(2, 2, 2)), torch.nn.Parameter(torch.zeros(2, 2))
    w.grad = torch.tensor([[[3.0, 0.0], [0.0, 0.0]], [[0.3, 0.0], [0.0, 0.0]]])
    b.grad = torch.tensor([[0.0, 4.0], [0.0, 0.4]])
    norms = per_run_clip_([w, b], 1.0)
    torch.testing.assert_close(norms, torch.tensor([5.0, 0.5]))  # sqrt(3^2 + 4^2), sqrt(0.3^2 + 0.4^2)
    torch.testing.assert_close(w.grad[0, 0, 0], torch.tensor(0.6), atol=1e-6, rtol=0)  # 3 / 5
    torch.testing.assert_close(b.grad[0, 1], torch.tensor(0.8), atol=1e-6, rtol=0)  # 4 / 5
    torch.testing.assert_close(w.grad[1, 0, 0], torch.tensor(0.3))  # run 1 under the limit: untouched
    torch.testing.assert_close(b.grad[1, 1], torch.tensor(0.4))


def test_an_update_steps_with_the_clipped_gradients():
    """Adam's step of a parameter is lr * m / (sqrt(v) + eps), and |m| is at most the largest
    gradient it averaged: with every run's gradient clipped to a norm far below eps, one
    update (16 Adam steps) moves no parameter by more than 16 * lr * max_grad_norm / eps.
    Unclipped, the first step alone moves each parameter by about lr."""
    cfg = PPOConfig(total_steps=256, rollout=256, max_grad_norm=1e-9)  # one update of 4 epochs x 4 minibatches
    ppo = PPO(cfg, [0.0, 5000.0], [0, 1])
    before = [p.detach().clone() for p in ppo.run_parameters()]
    ppo.train(progress=False)
    bound = 16 * cfg.lr * cfg.max_grad_norm / cfg.adam_eps
    moved = max(float((p - q).abs().max()) for p, q in zip(ppo.run_parameters(), before))
    assert 0 < moved <= bound * 1.001


def test_a_run_learns_in_a_batch_bit_for_bit_as_it_would_alone():
    """Same data, noise and shuffling, and no computation whose rounding depends on how
    many runs share the batch: parameters and returns are equal, not merely close."""
    batch = PPO(SHORT, [0.0, 5000.0, 20000.0], [0, 1, 2])
    returns = batch.train(progress=False)
    alone = PPO(SHORT, [5000.0], [1])
    returns_alone = alone.train(progress=False)
    assert returns[1] == returns_alone[0]
    for p, q in zip(batch.params, alone.params):
        assert torch.equal(p[1], q[0])
    assert not np.allclose(returns[0], returns[2])  # the runs really differ


def test_groups_of_runs_collected_and_updated_on_threads_change_no_number_and_share_one_checkpoint(tmp_path):
    """Four runs in groups of 1, 2 and 1, each stepping simulations of its own and collected
    and updated at once on threads: returns (in the order episodes ended too), the
    simulations' states and every run's parameters equal one group's, bit for bit; a checkpoint written by one grouping (after
    its first update, mid-training) resumes in the other to the same end (Adam's step counts
    included: each group's must be its own)."""
    cfg = PPOConfig(total_steps=384, rollout=128)  # 3 updates
    ks, seeds = [0.0, 5000.0, 20000.0, 10000.0], [0, 1, 2, 3]
    one = PPO(cfg, ks, seeds, groups=1)
    returns = one.train(progress=False)
    three = PPO(cfg, ks, seeds, groups=3)
    assert [rows.stop - rows.start for rows in three.groups] == [1, 2, 1]
    assert [e.base_env.num_envs for e in three.envs] == [1, 2, 1]
    assert three.train(progress=False) == returns
    assert three.episodes.in_order == one.episodes.in_order
    states = one.env_state(), three.env_state()
    assert all(np.array_equal(states[0][k], states[1][k]) for k in ("sim", "steps", "stiffness"))
    assert states[0]["rngs"] == states[1]["rngs"]
    for p, q in zip(one.run_parameters(), three.run_parameters()):
        assert torch.equal(p, q)
    for name in ("actor", "env", "rollouts"):
        with pytest.raises(AttributeError, match="3 groups"):
            getattr(three, name)

    def stop(update, logs):
        if update == 1:
            raise KeyboardInterrupt

    for first, then in ((1, 3), (3, 1)):
        ckpt = tmp_path / f"from-{first}.pt"
        with pytest.raises(KeyboardInterrupt):
            PPO(cfg, ks, seeds, groups=first).train(progress=False, log=stop, checkpoint=ckpt, checkpoint_every_s=0)
        assert torch.load(ckpt, weights_only=True)["update"] == 1
        resumed = PPO(cfg, ks, seeds, groups=then)
        assert resumed.train(progress=False, checkpoint=ckpt) == returns
        for p, q in zip(one.run_parameters(), resumed.run_parameters()):
            assert torch.equal(p, q)
    with pytest.raises(ValueError, match=r"groups must be between 1 and the number of runs \(4\); got 5"):
        PPO(cfg, ks, seeds, groups=5)


def test_the_trainers_rollouts_are_torchrls_collector_over_the_actor_bit_for_bit():
    """The trainer's own step loop gives the batches TorchRL's Collector gives over the
    ProbabilisticActor with the same noise streams, across episodes' ends mid-rollout
    (run 0's K = 1e6 diverges at once and restarts every few steps, next to run 1) and
    from one rollout to the next."""
    from torchrl.collectors import Collector
    from torchrl.envs.utils import ExplorationType

    from tendon_rl.algos.common import single_threaded

    cfg = PPOConfig(total_steps=256, rollout=128, minibatch=64)
    reference = PPO(cfg, [1e6, 5000.0], [0, 1])
    collector = Collector(reference.env, reference.actor, frames_per_batch=2 * 128, total_frames=2 * 256,
                          exploration_type=ExplorationType.RANDOM, auto_register_policy_transforms=False)
    ours = PPO(cfg, [1e6, 5000.0], [0, 1])
    ours.rollouts.start()
    keys = ["observation", "loc", "scale", "action", "action_log_prob", *(("next", k) for k in (
        "observation", "reward", "done", "terminated", "truncated", "diverged"))]
    with torch.no_grad(), single_threaded():  # as in training (torch's threads against MuJoCo's cost minutes)
        for want in collector:
            got = ours.rollouts.collect(128)
            for key in keys:
                assert torch.equal(got[key], want[key]), key
    collector.shutdown()
    assert want["next", "done"][0].sum() > 10 and not want["next", "done"][1].any()  # restarts next to a run going on


def test_ctrl_c_saves_a_checkpoint_after_the_update_under_way_and_the_resumed_run_is_bit_identical(tmp_path):
    """A real SIGINT mid-training, with no periodic checkpoint due: the training stops after
    the update it was in, saved there; resumed, it ends exactly as uninterrupted."""
    import os
    import signal

    cfg = PPOConfig(total_steps=1280, rollout=256)
    whole = PPO(cfg, [0.0, 5000.0], [0, 1])
    returns = whole.train(progress=False)

    def ctrl_c(update, logs):
        if update == 2:
            os.kill(os.getpid(), signal.SIGINT)

    ckpt = tmp_path / "checkpoint.pt"
    with pytest.raises(KeyboardInterrupt):
        PPO(cfg, [0.0, 5000.0], [0, 1]).train(progress=False, log=ctrl_c, checkpoint=ckpt, checkpoint_every_s=3600)
    saved = torch.load(ckpt, weights_only=True)
    assert saved["update"] == 3 and saved["seconds"] > 0
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # Ctrl-C is Python's again
    resumed = PPO(cfg, [0.0, 5000.0], [0, 1])
    assert resumed.train(progress=False, checkpoint=ckpt) == returns
    for p, q in zip(whole.params, resumed.params):
        assert torch.equal(p, q)
    assert resumed.seconds_before == saved["seconds"]


def test_progress_counts_env_steps_and_shows_the_displacement_in_metres(capsys):
    ppo = PPO(SHORT, [5000.0], [0])
    returns = ppo.train(progress=True)
    err = capsys.readouterr().err
    assert "1.02k/1.02k" in err and "step/s" in err  # 4 updates of 256 env steps, and the rate
    shown = float(err.rsplit("displacement=", 1)[1].split(" m", 1)[0])  # the last episode, metres
    assert shown == pytest.approx(returns[0][-1] * ppo.control_dt, abs=0.005)


def test_a_diverging_run_gets_a_diverged_row_and_no_displacement_for_its_diverged_episodes():
    """K = 1e6 with the published Euler integrator diverges; its neighbour in the batch
    trains on, and the experiment's rows say which run diverged, as G2P's do."""
    from omegaconf import OmegaConf

    from tendon_rl.experiments import locomotion_ppo

    cfg = OmegaConf.create({"ppo": OmegaConf.structured(PPOConfig(total_steps=1024, rollout=256)),
                            "stiffness": [5000.0, 1e6], "seed": 0, "progress": False, "checkpoint_s": 60.0,
                            "model": {}})
    rows = locomotion_ppo.run(cfg, [0])
    by_k = {k: [r for r in rows if r["stiffness"] == k] for k in (5000.0, 1e6)}
    assert [r["metric"] for r in by_k[5000.0]] == ["displacement", "displacement_m"]  # one whole episode
    diverged = [r for r in by_k[1e6] if r["metric"] == "diverged"]
    assert len(diverged) == 1 and diverged[0]["value"] == 1.0 and diverged[0]["step"] == 0
    assert all(np.isfinite(r["value"]) for r in rows)
