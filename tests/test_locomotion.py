"""G2P locomotion: the step cycle against hand-computed values, the search rules, and the
batched open-loop walk."""

import mujoco
import numpy as np
import pytest
from scipy.signal import filtfilt

from tendon_rl import targets
from tendon_rl.algos.g2p import locomotion as L
from tendon_rl.algos.g2p.core import G2P, G2PConfig
from tendon_rl.envs import make_env, make_model


def test_key_postures_by_hand():
    f = np.array([0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.4, 0.5, 0.6, 0.7])
    p = L.key_postures(f)
    theta1 = 2 * np.pi * 10 / 11 / 9  # linspace(0, 2 pi 10/11, 10)[1]
    assert p[0, 0] == 0.0 and p[0, 1] == pytest.approx(-((1 - 0.4) / 2) * np.pi / 2)
    assert p[1, 0] == pytest.approx(0.5 * np.sin(theta1) * np.pi / 3)
    assert p[1, 1] == pytest.approx(-((1 - 0.5 * np.cos(theta1)) / 2) * np.pi / 2)


def test_step_cycle_by_hand():
    f = np.random.default_rng(0).uniform(0.4, 0.9, 10)
    p = L.key_postures(f)
    closed = np.vstack([p, p[:1]])
    cycle = []
    for j in range(10):  # 13 points per segment, both ends included
        for s in range(13):
            cycle.append(closed[j] + (closed[j + 1] - closed[j]) * s / 12)
    cycle = np.array(cycle)
    assert len(cycle) == 130 and np.allclose(cycle[0], cycle[-1])
    tiled = np.vstack([cycle[:-1], cycle[:-1], cycle])
    assert len(tiled) == 388
    smooth = filtfilt(np.ones(13) / 13, [1.0], tiled, axis=0)
    np.testing.assert_allclose(L.step_cycle(f), smooth[129:258], atol=1e-12)
    assert L.step_cycle(f).shape == (129, 2)
    # One attempt: the cycle's own finite differences, ten times (12.9 s).
    kin = L.attempt_kinematics(f)
    assert kin.shape == (1290, 6)
    np.testing.assert_allclose(kin[:129], targets.kinematics(smooth[129:258]))
    np.testing.assert_array_equal(kin[129:258], kin[:129])


def test_energy_is_the_sum_of_squared_activations():
    a = np.full((2, 10, 3), 0.5)
    np.testing.assert_allclose(L.energy(a), [7.5, 7.5])


def test_play_walks_open_loop_like_mj_step():
    u = np.random.default_rng(0).uniform(0, 1, (200, 3))
    env = make_env("walk", stiffness=[4000.0, 1e6], num_envs=2)
    out, diverged = env.play(np.stack([u, u]))
    m, q = make_model("walk", 4000.0), []
    d = mujoco.MjData(m)
    for a in u:
        d.ctrl[:] = a
        mujoco.mj_step(m, d)
        q.append(d.qpos.copy())
    np.testing.assert_array_equal(out["qpos"][0], np.array(q))
    assert diverged.tolist() == [False, True]
    with pytest.raises(ValueError, match="NaN"):
        env.play(np.full((2, 5, 3), np.nan))


class _Scripted:
    """A walker whose rewards are scripted per attempt, to test the search rules alone."""

    def __init__(self, rewards):
        self.rewards, self.calls = {i: list(r) for i, r in enumerate(rewards)}, []

    def attempt(self, features, ids):
        self.calls.append((ids.copy(), features.copy()))
        r = np.array([self.rewards[i].pop(0) if self.rewards[i] else 0.0 for i in ids])
        return r, np.ones(len(ids)), np.zeros(len(ids), bool)


def _search(monkeypatch, rewards, cfg=L.WalkSearchConfig(max_exploration=5, exploitation=3)):
    walker = _Scripted(rewards)
    monkeypatch.setattr(L, "Walker", lambda g2p, stiffness, cfg: walker)
    g2p = type("G", (), {"runs": len(rewards), "seeds": list(range(len(rewards)))})()
    return L.search(g2p, [0.0] * len(rewards), cfg), walker


def test_search_explores_until_the_threshold_then_exploits_then_reruns_the_best(monkeypatch):
    # Run 0: reaches 3.5 m at its 2nd attempt, then 3 exploitation attempts (one better: 4.2),
    # then the re-run of the best. Run 1: never reaches 3 m in 5 explorations: fails.
    out, walker = _search(monkeypatch, [[1.0, 3.5, 3.0, 4.2, 2.0, 4.2], [0.5, 2.9, 1.0, 0.2, 0.1, 2.9]])
    assert out["exploration_attempts"].tolist() == [2, 5]
    assert out["success"].tolist() == [True, False]
    assert out["reward"][0] == 4.2
    attempts_of = lambda i: [f[list(ids).index(i)] for ids, f in walker.calls if i in ids]  # noqa: E731
    run0 = attempts_of(0)
    assert len(run0) == 2 + 3 + 1  # explore, exploit, re-run of the best
    np.testing.assert_array_equal(run0[-1], run0[3])  # the re-run uses the best features
    # Exploitation stays near the best features of the time (sigma = (6 - best) / 100).
    assert np.abs(run0[2] - run0[1]).max() < 5 * 0.025 + 1e-9
    assert all(((f >= 0.4) & (f <= 0.9)).all() for f in run0)
    assert out["reward"][1] == 2.9 and not out["success"][1]  # best re-run, below 3 m


def test_a_run_that_never_walks_forward_has_no_features(monkeypatch):
    out, _ = _search(monkeypatch, [[-1.0] * 5])
    assert np.isnan(out["features"][0]).all() and not out["success"][0] and out["exploration_attempts"][0] == 5


def test_search_with_babbled_maps_runs_end_to_end():
    cfg = G2PConfig(babbling_samples=3000, epochs=5)
    g2p = G2P(cfg, [0, 0], progress=False)
    g2p.babble([0.0, 4000.0])
    g2p.fit()
    out = L.search(g2p, [0.0, 4000.0], L.WalkSearchConfig(max_exploration=3, exploitation=2))
    assert out["exploration_attempts"].min() >= 1 and out["exploration_attempts"].max() <= 3
    assert np.isfinite(out["reward"]).all() and (out["energy"] >= 0).all()
