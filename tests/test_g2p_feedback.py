"""Closed-loop G2P (arXiv 1907.04539; ``shared/spec/feedback_leg.md`` section 6): the law's
inputs against the law written out here, closed loop without gains against open loop, a run
alone and in a batch, its one-line errors, and the study's claim on its own leg."""

import os

import numpy as np
import pytest
import torch

from tendon_rl import feedback_targets, targets
from tendon_rl.algos.configs import FeedbackConfig, G2PConfig
from tendon_rl.algos.g2p.core import G2P, open_loop
from tendon_rl.algos.g2p.feedback import FeedbackLaw, Gains, gains
from tendon_rl.envs import bodies
from tendon_rl.errors import ConfigError
from tendon_rl.train import identity, run

from helpers import cli, config

ON = FeedbackConfig(enabled=True)
SHORT = G2PConfig(babbling_samples=1213, babbling_discard=200, epochs=1, refine_epochs=1, attempt_samples=307,
                  feedback=ON)
FEEDBACK_LEG = {"body": "feedback_leg", "tendon_damping": 0.0}  # (what body=feedback_leg sets)


def _law_by_hand(desired, q, dt, p, i, d):
    """The map's inputs ``[T, 6]`` of one run by section 6, step by step."""
    v = np.gradient(desired, dt, axis=0)
    a = np.gradient(v, dt, axis=0)
    rows, stored = [], []
    for k in range(len(desired)):
        row = np.stack([desired[k], v[k], a[k]], axis=1)  # [joint, (q, qdot, qddot)]
        if k >= max(1, d + 1):
            e = desired[k] - q[k - 1 - d]
            stored.append(e)
            integral = dt * np.sum(stored, axis=0)  # from the first feedback step to k, e_k included
            row[:, 1] = v[k] + p * e + i * integral
            row[:, 2] = (v[k] - v[k - 1]) / dt
        rows.append(row.reshape(-1))
    return np.array(rows)


@pytest.mark.parametrize("delay", [0, 2])
def test_the_law_gives_the_inputs_of_section_6(delay):
    rng = np.random.default_rng(delay)
    T, dt, p, i = 9, 0.005, np.array([10.0, 15.0]), np.array([2.0, 6.0])
    desired = rng.uniform(-1, 1, (T, 2))
    q = rng.uniform(-1, 1, (T, 2))
    law = FeedbackLaw(desired[None], dt, Gains.of(p, i, delay, 1, 2))
    seen = np.full((1, T, 2), np.nan)  # the postures only as the steps are taken: nothing later is read
    got = []
    for k in range(T):
        got.append(law.inputs(k, seen)[0])
        seen[0, k] = q[k]
    got = np.array(got)
    np.testing.assert_allclose(got, _law_by_hand(desired, q, dt, p, i, delay), rtol=1e-12, atol=1e-12)
    first = max(1, delay + 1)
    kin = targets.kinematics(desired, dt)
    np.testing.assert_array_equal(got[:first], kin[:first])  # no feedback before the first error exists
    np.testing.assert_array_equal(got[:, 0::3], desired)  # the position input is the target's
    # The first feedback step's integral already holds its own error, dt e (I alone shows it).
    only_i = FeedbackLaw(desired[None], dt, Gains.of([0, 0], i, delay, 1, 2))
    for k in range(first + 1):
        x = only_i.inputs(k, q[None])
    e = desired[first] - q[first - 1 - delay]
    np.testing.assert_allclose(x[0, 1::3], kin[first, 1::3] + i * dt * e, rtol=1e-12)
    # The acceleration input is the desired velocity's backward difference, not the target's own.
    np.testing.assert_allclose(got[first:, 2::3], np.diff(kin[:, 1::3], axis=0)[first - 1:] / dt, rtol=1e-12)
    assert not np.allclose(got[first:, 2::3], kin[first:, 2::3])


def test_the_integral_is_never_reset():
    # A constant error of one sign, then of the other: the integral falls back, it does not restart.
    T, dt = 40, 0.01
    desired = np.zeros((T, 1))
    q = np.where(np.arange(T)[:, None] < 20, -1.0, 1.0)  # error +1 for steps 1..20, then -1
    law = FeedbackLaw(desired[None], dt, Gains.of([0.0], [1.0], 0, 1, 1))
    velocity = [law.inputs(k, q[None])[0, 1] for k in range(T)]
    # step k >= 1 sums the errors of steps 1..k: +min(k, 20) - max(k - 20, 0)
    np.testing.assert_allclose(velocity[1:], [dt * (min(k, 20) - max(k - 20, 0)) for k in range(1, T)], atol=1e-12)


def test_each_run_has_its_own_gains_and_delay_in_one_law():
    rng = np.random.default_rng(3)
    desired, q = rng.uniform(-1, 1, (3, 12, 2)), rng.uniform(-1, 1, (3, 12, 2))
    p, i, d = rng.uniform(0, 20, (3, 2)), rng.uniform(0, 8, (3, 2)), [0, 3, 1]
    law = FeedbackLaw(desired, 0.01, Gains.of(p, i, d, 3, 2))
    got = np.array([law.inputs(k, q) for k in range(12)]).transpose(1, 0, 2)
    for r in range(3):
        alone = FeedbackLaw(desired[r:r + 1], 0.01, Gains.of(p[r], i[r], d[r], 1, 2))
        np.testing.assert_array_equal(got[r], np.array([alone.inputs(k, q[r:r + 1])[0] for k in range(12)]))


@pytest.fixture(scope="module")
def trained():
    """Three feedback-leg runs (seeds 3, 5, 3 at K 0, 2000, 7000), babbled and trained once."""
    seeds, ks = [3, 5, 3], [0.0, 2000.0, 7000.0]
    g = G2P(SHORT, seeds, progress=False, **FEEDBACK_LEG)
    g.babble(ks)
    g.fit()
    return g, seeds, ks


def test_without_gains_the_closed_loop_plays_what_the_open_loop_plays_from_the_same_inputs(trained):
    # P = I = 0 leaves the position and velocity inputs the target's; the acceleration input is
    # still the backward difference of the desired velocity (section 6), so the closed loop equals
    # the open loop played from the law's inputs, bit for bit, and differs from the plain open
    # loop by that column alone.
    g, seeds, ks = trained
    delay = 2
    target = np.broadcast_to(g.cyclical_target(SHORT.attempt_samples), (3, SHORT.attempt_samples, 2))
    closed = g.attempt(target, ks, feedback=Gains.of([0, 0], [0, 0], delay, 3, 2))
    kin = targets.kinematics(target, g.dt)
    v = kin[..., 1::3]
    kin[:, delay + 1:, 2::3] = (v[:, delay + 1:] - v[:, delay:-1]) / g.dt
    np.testing.assert_array_equal(closed["kinematics"].numpy(), kin.astype(np.float32))
    command = g.predict(kin)  # every step at once: the map's numbers are a row's alone
    np.testing.assert_array_equal(closed["command"].numpy(), command)
    played = open_loop(command, ks, seeds, progress=False, **g.model_options)
    for key in played.keys():
        torch.testing.assert_close(closed[key], played[key], rtol=0, atol=0, msg=key)
    plain = g.attempt(target, ks, feedback=False)
    np.testing.assert_array_equal(plain["command"].numpy(), g.predict(targets.kinematics(target, g.dt)))


def _closed_run(seeds, ks, delays):
    g = G2P(SHORT, seeds, progress=False, **FEEDBACK_LEG)
    g.babble(ks)
    g.fit()
    target = np.stack([feedback_targets.point_to_point(np.random.default_rng(s), hold=0.25)[:SHORT.attempt_samples]
                       for s in seeds])
    fb = Gains.of(*bodies.get("feedback_leg").feedback_gains, delays, len(seeds), 2)
    first = g.attempt(target, ks, feedback=fb)
    g.refine(first)  # the observed postures with the controls written
    second = g.attempt(target, ks, feedback=fb)
    return first, second, [p.detach().clone() for p in g.inverse_map.parameters()]


def test_a_closed_loop_run_is_the_same_alone_and_in_a_batch_of_three_with_mixed_stiffness():
    before = torch.get_num_threads()
    torch.set_num_threads(max(2, os.cpu_count() or 1))  # G2P pins its own work to one thread
    try:
        seeds, ks, delays = [3, 5, 3], [0.0, 2000.0, 7000.0], [1, 0, 2]
        batch = _closed_run(seeds, ks, delays)
        for r in (0, 2):
            alone = _closed_run([seeds[r]], [ks[r]], [delays[r]])
            for b, a in zip(batch[:2], alone[:2]):
                for key in ("joint_pos", "command", "kinematics", "tendon_force", "diverged"):
                    torch.testing.assert_close(b[key][r], a[key][0], rtol=0, atol=0, msg=key)
            for p, q in zip(batch[2], alone[2]):
                assert torch.equal(p[r], q[0])
        assert not torch.equal(batch[0]["joint_pos"][0], batch[0]["joint_pos"][2])  # another K: another run
    finally:
        torch.set_num_threads(before)


def test_refinement_pairs_the_observed_postures_with_the_controls_written(trained):
    g, seeds, ks = trained
    g = g.select([0])
    target = g.cyclical_target(SHORT.attempt_samples)[None]
    rec = g.attempt(target, ks[:1])
    n = len(g.data["kinematics"][0])
    g.add_attempt(rec)
    start = round(SHORT.refine_drop * SHORT.attempt_samples)
    observed = targets.kinematics(rec["joint_pos"].numpy().astype(np.float64), g.dt)[:, start:]
    np.testing.assert_array_equal(g.data["kinematics"][:, n:].numpy(), observed.astype(np.float32))
    np.testing.assert_array_equal(g.data["activation"][:, n:].numpy(), rec["command"][:, start:].numpy())
    # and those controls are what the map gave for the corrected inputs
    np.testing.assert_array_equal(rec["command"].numpy(), g.predict(rec["kinematics"].numpy()))


@pytest.mark.parametrize("body, p, i", [("leg", [10.0, 15.0], [2.0, 6.0]), ("myoelbow", [10.0], [2.0])])
def test_the_closed_loop_runs_on_the_paper_leg_and_on_myoelbow_with_gains_given(body, p, i):
    cfg = G2PConfig(babbling_samples=613, babbling_discard=100, epochs=1, attempt_samples=157,
                    feedback=FeedbackConfig(enabled=True, p=p, i=i, delay=1))
    g = G2P(cfg, [1], progress=False, body=body)
    g.babble([0.0])
    g.fit()
    rec = g.attempt(g.cyclical_target(157)[None], [0.0])
    lo, hi = g.layout.ctrlrange.T
    command = rec["command"].numpy()
    assert rec["joint_pos"].shape == (1, 157, len(p)) and np.isfinite(rec["joint_pos"].numpy()).all()
    assert ((command >= lo) & (command <= hi)).all()
    np.testing.assert_array_equal(command, g.predict(rec["kinematics"].numpy()))
    assert not np.array_equal(rec["kinematics"].numpy(), targets.kinematics(g.cyclical_target(157)[None], g.dt))


def test_the_feedback_leg_has_the_published_gains_and_other_bodies_need_theirs():
    fb = gains(ON, bodies.get("feedback_leg"), ("Hip", "Knee"), 2)
    np.testing.assert_array_equal(fb.p, [[10, 15], [10, 15]])
    np.testing.assert_array_equal(fb.i, [[2, 6], [2, 6]])
    np.testing.assert_array_equal(fb.delay, [0, 0])
    with pytest.raises(ConfigError, match=r"^g2p.feedback.p must be given, 2 numbers \(one per joint: hip, knee\)"):
        gains(ON, bodies.get("leg"), ("hip", "knee"), 1)


# --- the command: open loop stays the run it was; bad values are one line before any work -------

def test_open_loop_keeps_the_run_identity_and_closed_loop_is_another_run():
    open_ = identity(config("algo=g2p", "stiffness=7000"))
    assert "feedback" not in open_["algo"] and "sensor_delay" not in open_["model"]
    closed = identity(config("algo=g2p", "body=feedback_leg", "algo.feedback.enabled=true"))
    assert closed["algo"]["feedback"] == {"enabled": True, "p": None, "i": None, "delay": 0}
    delayed = identity(config("algo=g2p", "body=feedback_leg", "algo.feedback.enabled=true", "algo.feedback.delay=4"))
    assert delayed != closed


@pytest.mark.parametrize("overrides, message", [
    (["body=feedback_leg", "algo.feedback.enabled=true", "algo.feedback.p=[10]"],
     "algo.feedback.p must be 2 numbers, one per joint of body=feedback_leg (Hip, Knee); got 1"),
    (["body=myoelbow", "algo.feedback.enabled=true", "algo.feedback.p=[1]", "algo.feedback.i=[1,2]"],
     "algo.feedback.i must be 1 number, one per joint of body=myoelbow (r_elbow_flex); got 2"),
    (["algo.feedback.enabled=true"], "algo.feedback.p must be given, 2 numbers (one per joint: hip, knee): body=leg "
     "has no published gains"),
    (["body=feedback_leg", "algo.feedback.p=[1,2]"], "algo.feedback.p is the closed loop's: set enabled=true too"),
    (["body=feedback_leg", "algo.feedback.delay=3"], "algo.feedback.delay is the closed loop's: set enabled=true"),
    (["algo.feedback.enabled=true", "algo.feedback.delay=-1"], "algo.feedback.delay must be an integer >= 0; got -1"),
    (["algo.feedback.enabled=true", "algo.feedback.p=[1,nan]"], "algo.feedback.p must be null or a non-empty list"),
    (["algo.feedback.enabled=true", "algo.feedback.p=[1,2]", "algo.feedback.i=[1,2]", "task=walk"],
     "algo.feedback is the air attempts'"),
    (["model.sensor_delay=2"], "model.sensor_delay is the observations' delay of an env that a policy observes"),
])
def test_a_bad_feedback_value_is_refused_naming_its_field_before_any_work(tmp_path, overrides, message):
    with pytest.raises(ConfigError) as e:
        run(config("algo=g2p", *overrides), tmp_path / "run")
    assert str(e.value).startswith(message), str(e.value)
    assert "\n" not in str(e.value)
    assert not (tmp_path / "run" / "metrics.json").exists()


def test_the_command_prints_one_line_for_a_wrong_number_of_gains(tmp_path):
    out = cli(tmp_path / "run", "algo=g2p", "body=feedback_leg", "algo.feedback.enabled=true",
              "algo.feedback.i=[1,2,3]")
    assert out.returncode == 2, out.stderr
    assert out.stderr.strip().splitlines() == [
        "tendon_rl.train: error: algo.feedback.i must be 2 numbers, one per joint of body=feedback_leg (Hip, Knee); "
        "got 3"]


def test_gains_of_the_wrong_shape_are_refused():
    with pytest.raises(ValueError, match=r"^p must be 2 numbers \(one per joint\) or \[3, 2\]; got shape \(3,\)"):
        Gains.of([1, 2, 3], [1, 2], 0, 3, 2)
    with pytest.raises(ValueError, match=r"^delay must be integers >= 0"):
        Gains.of([1, 2], [1, 2], -1, 3, 2)


# --- the study's claim, on its own leg ----------------------------------------------------------

def test_on_the_feedback_leg_the_closed_loop_tracks_the_cyclical_task_better_than_the_open_loop():
    # Seed 0, 30 s babbled (25 s trained, the first 5 s dropped as the study does), 10 epochs, the
    # study's fixed cyclical task (4990 samples) and error (the joints' mean RMSE over every
    # sample). Measured: open loop 0.388 rad, closed loop with the published gains 0.138 rad (seeds
    # 1-3: 0.254/0.127, 0.392/0.147, 0.361/0.130). The claim asked here: closed below open, by a
    # margin well inside what was measured.
    cfg = G2PConfig(babbling_samples=6000, babbling_discard=1000, epochs=10, feedback=ON)
    g = G2P(cfg, [0], progress=False, **FEEDBACK_LEG)
    g.babble([0.0])
    g.fit()
    target = feedback_targets.cyclical(np.ones(10))[None]
    err = {loop: feedback_targets.error(target, g.attempt(target, [0.0], feedback=fb)["joint_pos"].numpy())[0]
           for loop, fb in (("open", False), ("closed", None))}
    assert not g.diverged.any()
    assert err["closed"] < 0.6 * err["open"], err


def test_the_walk_search_refuses_feedback_before_any_work():
    from hydra import compose, initialize_config_dir

    from tendon_rl.codesign.command import resolve as codesign_resolve
    from tendon_rl.commands import CONFIG_DIR
    from tendon_rl.reproduce import resolve

    from helpers import reproduce_config

    with pytest.raises(ConfigError, match="^g2p.feedback is the air attempts' closed loop; the walk search"):
        resolve(reproduce_config("experiment=locomotion_g2p", "g2p.feedback.enabled=true"))
    with initialize_config_dir(config_dir=CONFIG_DIR, version_base=None):
        cfg = compose("codesign", overrides=["objective=walk", "g2p.feedback.enabled=true"])
    with pytest.raises(ConfigError, match="^g2p.feedback is the air attempts' closed loop; objective=walk"):
        codesign_resolve(cfg)
