"""Series-elastic tendons (issue 12): a compliant tendon between each muscle and the bone,
so the muscle's length is the path length less the tendon's stretch."""

import mujoco
import numpy as np
import pytest

from tendon_rl.algos.babbling import babbling_signal
from tendon_rl.envs.model import TENDONS, make_model, series_lead


def muscle_tension(m, i, length, act):
    """MuJoCo's muscle law at zero velocity (its own functions, not the simulation)."""
    lr, acc0 = m.actuator_lengthrange[i], m.actuator_acc0[i]
    gain = mujoco.mju_muscleGain(length, 0.0, lr, acc0, m.actuator_gainprm[i, :9])
    bias = mujoco.mju_muscleBias(length, lr, acc0, m.actuator_biasprm[i, :9])
    return -(gain * act + bias)


def static_stretch(m, i, length, act, ks):
    """Solve ks·s = the muscle's tension at its length less s."""
    def excess(s):
        return ks * s - muscle_tension(m, i, length - s, act)
    lo, hi = -0.5, 1.0
    assert excess(lo) < 0 < excess(hi)
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if excess(mid) < 0 else (lo, mid)
    return 0.5 * (lo + hi)


@pytest.mark.parametrize("k", [0.0, 3000.0])
@pytest.mark.parametrize("pose, act", [([0.0, -0.7854], [0.5, 0.3, 0.7]), ([0.6, -1.2], [1.0, 0.2, 0.05]),
                                        ([-0.5, -0.2], [0.1, 0.9, 0.6]), ([1.0, 0.0], [0.7, 0.7, 0.7])])
def test_held_joints_and_constant_activation_stretch_the_tendon_by_force_over_stiffness(k, pose, act):
    ks = np.array([2e4, 1e5, 5e4])
    m = make_model("air", k, series_stiffness=ks, integrator="discrete")
    assert [m.joint(j).name for j in range(m.njnt)] == ["hip", "knee"] + [f"series_{t}" for t in TENDONS]
    m.dof_damping[:2] = 1e12  # the joints held (implicit damping: they creep < 1e-6 rad)
    d = mujoco.MjData(m)
    d.qpos[:2] = pose
    for _ in range(500):
        d.ctrl[:] = act
        mujoco.mj_step(m, d)
    mujoco.mj_forward(m, d)
    np.testing.assert_allclose(d.qpos[:2], pose, atol=1e-6)
    inelastic = make_model("air", k)
    di = mujoco.MjData(inelastic)
    di.qpos[:] = d.qpos[:2]
    mujoco.mj_forward(inelastic, di)
    s, path = d.qpos[2:], di.ten_length
    # The parallel spring and damper still span the published chassis-to-bone path ...
    np.testing.assert_array_equal(d.ten_length[:3], path)
    # ... but the muscle's length is no longer the path length: it is the path less the
    # stretch (plus the constant lead from the slider to the origin, which its length
    # normalisation absorbs).
    lead = np.array([series_lead(k) for k in ks])
    np.testing.assert_allclose(d.actuator_length, path + lead - s, atol=1e-12)
    np.testing.assert_allclose(m.actuator_lengthrange, inelastic.actuator_lengthrange + lead[:, None], atol=1e-12)
    assert (s > 1e-3).all()
    for i in range(3):
        assert s[i] == pytest.approx(static_stretch(m, i, path[i] + lead[i], act[i], ks[i]), rel=1e-6), TENDONS[i]
    np.testing.assert_allclose(s, -d.actuator_force / ks, rtol=1e-6)


def rollout(m, ctrl):
    d = mujoco.MjData(m)
    out = []
    for u in ctrl:
        d.ctrl[:] = u
        mujoco.mj_step(m, d)
        out.append(d.qpos.copy())
    return np.array(out)


def test_a_stiff_series_tendon_converges_to_the_inelastic_leg():
    ctrl = babbling_signal(np.random.default_rng(2), 600)
    ref = rollout(make_model("air", 4000.0, integrator="discrete"), ctrl)
    err = [np.abs(rollout(make_model("air", 4000.0, series_stiffness=ks, integrator="discrete"), ctrl)[:, :2]
                  - ref).max() for ks in (1e6, 1e8)]
    assert err[1] < 2e-3 and err[1] < err[0] / 5


@pytest.mark.parametrize("variant", ["air", "walk", "gantry"])
def test_series_tendons_run_stable_at_100_hz_with_the_discrete_integrator(variant):
    ctrl = babbling_signal(np.random.default_rng(5), 3000)  # 30 s of babbling
    for ks in (1e3, 1e5, 1e7):
        m = make_model(variant, 20000.0, series_stiffness=ks, integrator="discrete")
        assert m.opt.timestep == 0.01
        q = rollout(m, ctrl)
        assert np.isfinite(q).all()
        stretch = q[:, -3:]
        # bounded by the largest muscle force (6000 N x (fvmax 1.2 + fpmax 1.3)) over ks,
        # and the muscles do stretch the tendons
        assert stretch.max() < 6000 * 2.5 / ks and stretch.max() > 100 / ks


@pytest.mark.parametrize("value, message", [
    (0.0, r"series_stiffness must be None \(inelastic\) or a finite number > 0"),
    (-5.0, "series_stiffness must be None"),
    (float("nan"), "series_stiffness must be None"),
    ([1e4, 1e5], "series_stiffness must be None.*got 2 values"),
    ("stiff", "series_stiffness must be None"),
])
def test_bad_series_stiffness(value, message):
    with pytest.raises(ValueError, match=message) as e:
        make_model("air", series_stiffness=value)
    assert "\n" not in str(e.value)
