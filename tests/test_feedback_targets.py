"""The kinematic-feedback study's tasks and error (``tendon_rl.feedback_targets``) against
values computed here from the spec's description (``shared/spec/feedback_leg.md`` sections
7 and 8), never from the module's own helpers, and against rows of the authors' own
``results/withdynamics_desired.csv``."""

import math

import numpy as np
import pytest
from scipy.signal import filtfilt

from tendon_rl import feedback_targets as F
from tendon_rl import targets

DT = 0.005
# Rows of the authors' results/withdynamics_desired.csv (repository yifanxue1213/
# G2P_with_fb_yifan_fork, results/ at c175f30): the desired kinematics
# [q0, dq0, ddq0, q1, dq1, ddq1] of seed 0's first random cyclical task (features
# np.random.rand(10) after np.random.seed(0), T = 2.5 s), 4990 rows.
AUTHORS_ROWS = {
    0: [0.045373410175850705, 1.3747779621296667, 1.6129994725940122, -0.37895074088418373, 0.38657265537506147,
        -1.337893479812502],
    1: [0.05224729998649904, 1.3828429594926368, 2.3776762670085105, -0.3770178776073084, 0.37988318797599896,
        -2.0212608011738187],
    250: [-0.02762509486135304, -1.0686344355754853, 0.06010404594305463, -1.2146568223868905, 0.06370659208454477,
          7.313916143611987],
    498: [0.038584352633020284, 1.3487328373583143, 3.5481341829186386, -0.3809490567769042, 0.4059191812292029,
          -2.5009477391535473],
    2495: [0.045373410175850705, 1.3662947353478754, 3.411012213432252, -0.37895074088418373, 0.3931179169595789,
           -2.6035993253203937],
    4989: [0.038584352633020284, 1.3396541661505446, 1.768154526371113, -0.3809490567769042, 0.4121751839143095,
           -1.1904420873609656],
}


def spec_cycle(features, period=2.5, dt=DT):
    """Section 7, steps 2-5, written out: the 10 corners at theta = linspace(0, 2 pi 10/11, 10),
    hip = f sin(theta) pi/3, knee = (f cos(theta) - 1) pi/4; the loop closed on its first
    corner; each segment L = round(T/10/dt) samples with both ends; three copies joined (the
    first two without their last sample), filtfilt with a length-L moving average; the 10L - 1
    samples from 10L on (where the authors' code cuts: the middle copy's second sample
    through the third copy's first)."""
    f = np.asarray(features, dtype=np.float64)
    L = int(round(period / 10 / dt))
    theta = np.linspace(0, 2 * np.pi * 10 / 11, 10)
    hip, knee = f * np.sin(theta) * np.pi / 3, (f * np.cos(theta) - 1) * np.pi / 4
    cols = []
    for corners in (hip, knee):
        closed = np.append(corners, corners[0])
        raw = np.concatenate([np.linspace(closed[k], closed[k + 1], L) for k in range(10)])
        assert len(raw) == 10 * L
        joined = np.concatenate([raw[:-1], raw[:-1], raw])
        smooth = filtfilt(np.ones(L) / L, 1, joined)
        cols.append(smooth[10 * L:20 * L - 1])
    return np.stack(cols, axis=1)


def gradient_kinematics(q, dt=DT):
    """Section 2: numpy's gradient over dt, applied twice; rows [q0, dq0, ddq0, q1, dq1, ddq1]."""
    out = []
    for j in range(q.shape[1]):
        v = np.gradient(q[:, j]) / dt
        out += [q[:, j], v, np.gradient(v) / dt]
    return np.stack(out, axis=1)


def test_the_fixed_cyclical_task_is_the_spec_s_loop_of_499_samples_repeated_10_times():
    task = F.cyclical(np.ones(10))
    cycle = spec_cycle(np.ones(10))
    assert cycle.shape == (499, 2) and task.shape == (4990, 2)  # 2.495 s per cycle, 24.95 s per task
    np.testing.assert_allclose(task, np.tile(cycle, (10, 1)), rtol=0, atol=1e-14)
    np.testing.assert_array_equal(task[:499], task[499:998])
    # the all-ones loop spans hip +-0.979 rad and knee -1.520 ... -0.047 rad
    np.testing.assert_allclose([task[:, 0].min(), task[:, 0].max()], [-0.979, 0.979], atol=5e-4)
    np.testing.assert_allclose([task[:, 1].min(), task[:, 1].max()], [-1.520, -0.047], atol=5e-4)
    # ... within the joints' ranges, and the copies join smoothly: no step between cycles
    # larger than a step within one
    assert (np.abs(task[:, 0]) <= np.pi / 3).all() and ((-np.pi / 2 <= task[:, 1]) & (task[:, 1] <= 0)).all()
    steps = np.abs(np.diff(task, axis=0))
    assert steps[498].max() <= steps[:498].max()
    # the corners' angles: a step of 0.6347 rad, and a closing segment of 0.5712 rad
    theta = np.linspace(0, 2 * np.pi * 10 / 11, 10)
    assert np.diff(theta)[0] == pytest.approx(0.6347, abs=5e-5)
    assert 2 * np.pi - theta[-1] == pytest.approx(0.5712, abs=5e-5)


def test_a_random_cyclical_task_is_the_spec_s_and_the_authors_first_task_of_seed_0():
    rng = np.random.RandomState(0)  # np.random.seed(0); np.random.rand(10)
    features = F.random_features(rng)
    np.testing.assert_array_equal(features, np.random.RandomState(0).random_sample(10))
    task = F.cyclical(features)
    np.testing.assert_allclose(task, np.tile(spec_cycle(features), (10, 1)), rtol=0, atol=1e-14)
    kin = targets.kinematics(task, DT)
    np.testing.assert_allclose(kin, gradient_kinematics(task), rtol=0, atol=1e-9)
    for row, want in AUTHORS_ROWS.items():
        np.testing.assert_allclose(task[row], np.array(want)[[0, 3]], rtol=0, atol=1e-14, err_msg=f"row {row}")
        np.testing.assert_allclose(kin[row], want, rtol=0, atol=1e-10, err_msg=f"row {row}")
    # one sample earlier (the middle copy as joined) is another loop, which the authors' is not
    hip = np.asarray(features) * np.sin(np.linspace(0, 2 * np.pi * 10 / 11, 10)) * np.pi / 3
    closed = np.append(hip, hip[0])
    raw = np.concatenate([np.linspace(closed[k], closed[k + 1], 50) for k in range(10)])
    early = filtfilt(np.ones(50) / 50, 1, np.concatenate([raw[:-1], raw[:-1], raw]))[499:998]
    assert abs(early[0] - AUTHORS_ROWS[0][0]) > 1e-3
    # and a Generator draws U[0, 1) features too
    drawn = F.random_features(np.random.default_rng(0))
    assert drawn.shape == (10,) and ((0 <= drawn) & (drawn < 1)).all()


def test_the_cycle_period_sweep_is_50_periods_with_l_from_10_to_200():
    """L = round(20 T) for T = linspace(0.5, 10, 50): 10, 14, 18, ..., 196, 200, as the spec
    says, but not in steps of 4 throughout: T steps by 9.5/49 s, so 20 T by 3.878, and 6 of
    the 49 steps are 3 (26 -> 29, 57 -> 60, ..., 181 -> 184)."""
    periods = np.linspace(0.5, 10, 50)
    np.testing.assert_array_equal(F.SWEEP_PERIODS, periods)
    L = [round(20 * t) for t in periods]
    assert L[:5] == [10, 14, 18, 22, 26] and L[-4:] == [188, 192, 196, 200]
    assert np.diff(L).tolist().count(4) == 43 and np.diff(L).tolist().count(3) == 6
    assert all(abs(abs(20 * t - round(20 * t)) - 0.5) > 0.01 for t in periods)  # no ties
    tasks = F.period_sweep()
    assert [len(t) for t in tasks] == [10 * (10 * n - 1) for n in L]
    assert len(tasks[0]) * DT == pytest.approx(4.95) and len(tasks[-1]) * DT == pytest.approx(99.95)
    for i in (0, 20, 49):
        np.testing.assert_allclose(tasks[i], np.tile(spec_cycle(np.ones(10), periods[i]), (10, 1)), rtol=0,
                                   atol=1e-14)
    # T = 2.5 s is the fixed cyclical task
    np.testing.assert_array_equal(F.period_sweep([2.5])[0], F.cyclical(np.ones(10)))


def test_a_point_to_point_task_draws_10_hip_then_10_knee_targets_each_held_500_samples():
    task = F.point_to_point(np.random.RandomState(0))
    assert task.shape == (5000, 2)  # 25 s
    # the authors' draws, written out: (high - low) rand + low, the hip's 10 first
    rng = np.random.RandomState(0)
    hip = [(np.pi / 3 - -np.pi / 3) * rng.rand(1)[0] + -np.pi / 3 for _ in range(10)]
    knee = [(0 - -np.pi / 2) * rng.rand(1)[0] + -np.pi / 2 for _ in range(10)]
    want = np.stack([np.repeat(hip, 500), np.repeat(knee, 500)], axis=1)
    np.testing.assert_array_equal(task, want)
    # exact steps: 10 levels of 500 samples each, and the next task goes on with the stream
    for k in range(10):
        assert (task[500 * k:500 * (k + 1)] == task[500 * k]).all()
    assert (task[1:] != task[:-1]).any(axis=1).sum() == 9
    rng = np.random.RandomState(0)
    F.point_to_point(rng)
    second = F.point_to_point(rng)
    np.testing.assert_array_equal(second[::500, 0], np.random.RandomState(0).rand(40)[20:30] * (2 * np.pi / 3)
                                  - np.pi / 3)
    # within the ranges, for a Generator too
    g = F.point_to_point(np.random.default_rng(3))
    assert (np.abs(g[:, 0]) <= np.pi / 3).all() and ((-np.pi / 2 <= g[:, 1]) & (g[:, 1] <= 0)).all()
    # velocity and acceleration come from the gradient: they spike at the steps
    kin = targets.kinematics(task, DT)
    jump = task[500, 0] - task[499, 0]
    np.testing.assert_allclose(kin[[499, 500], 1], [jump / (2 * DT)] * 2, rtol=1e-12)
    assert (kin[1:498, 1] == 0).all()


def test_the_error_is_the_rmse_over_every_sample_per_joint_and_their_mean():
    rng = np.random.default_rng(0)
    target, achieved = rng.normal(size=(3, 400, 2)), rng.normal(size=(3, 400, 2))
    got, mean = F.rmse(target, achieved), F.error(target, achieved)
    assert got.shape == (3, 2) and mean.shape == (3,)
    for r in range(3):
        per = [math.sqrt(sum((target[r, i, j] - achieved[r, i, j]) ** 2 for i in range(400)) / 400) for j in range(2)]
        np.testing.assert_allclose(got[r], per, rtol=1e-12)
        assert mean[r] == pytest.approx(0.5 * (per[0] + per[1]), rel=1e-12)
    # no transient is dropped: the first sample counts
    moved = achieved.copy()
    moved[:, 0] += 1.0
    assert (F.rmse(target, moved) != got).all()
    # a constant offset d on one joint: RMSE d, the other joint's 0, the mean d / 2
    q = rng.normal(size=(50, 2))
    np.testing.assert_allclose(F.rmse(q, q + [0.3, 0.0]), [0.3, 0.0], atol=1e-15)
    assert F.error(q, q + [0.3, 0.0]) == pytest.approx(0.15)


@pytest.mark.parametrize("call, message", [
    (lambda: F.cyclical(np.ones(9)), r"^features must be 10 finite numbers .*; got shape \(9,\)$"),
    (lambda: F.cyclical([np.nan] * 10), r"^features must be 10 finite numbers"),
    (lambda: F.cyclical(np.ones(10), period=-1.0), r"^period must be a finite number > 0 \(s\); got -1.0$"),
    (lambda: F.cyclical(np.ones(10), period=0.05), r"^period must span at least 2 samples per segment"),
    (lambda: F.cyclical(np.ones(10), dt="x"), r"^dt must be a finite number > 0 \(s\); got 'x'$"),
    (lambda: F.cyclical(np.ones(10), cycles=0), r"^cycles must be an integer >= 1; got 0$"),
    (lambda: F.period_sweep(["a"]), r"^periods must be cycle periods, s, each a finite number > 0; got \['a'\]$"),
    (lambda: F.point_to_point(np.random.default_rng(0), hold=0.0), r"^hold must be a finite number > 0 \(s\)"),
    (lambda: F.point_to_point(np.random.default_rng(0), hold=0.001), r"^hold must be at least one sample"),
    (lambda: F.point_to_point(np.random.default_rng(0), levels=2.5), r"^levels must be an integer >= 1; got 2.5$"),
    (lambda: F.rmse(np.zeros((5, 2)), np.zeros((4, 2))), r"^target and achieved must be series of the same shape"),
])
def test_bad_input_is_refused_in_one_line_naming_the_field(call, message):
    with pytest.raises(ValueError, match=message) as e:
        call()
    assert "\n" not in str(e.value)
