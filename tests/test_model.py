"""The compiled leg against the numbers of the model spec (shared/spec/tendon_leg_model.md)."""

import itertools

import mujoco
import numpy as np
import pytest
from mujoco import batch as mjbatch

from tendon_rl.algos.babbling import babbling_signal
from tendon_rl.envs.model import PUBLISHED_STIFFNESS, make_model
from helpers import mj_rollout as babble  # noqa: E402


def body(m, name):
    return m.body(name)


@pytest.fixture(scope="module")
def air():
    return make_model("air")


def test_masses_inertias_and_coms(air):
    np.testing.assert_allclose([air.body("chassis").mass[0], air.body("thigh").mass[0], air.body("shank").mass[0]],
                               [0.1, 3.8626, 3.7406], atol=1e-4)
    assert air.body_mass.sum() == pytest.approx(7.703, abs=1e-3)
    np.testing.assert_allclose(air.body("thigh").inertia, [0.11406, 0.11356, 0.00453], atol=1e-5)
    np.testing.assert_allclose(air.body("thigh").ipos, [0, 0, -0.23058], atol=1e-5)
    np.testing.assert_allclose(air.body("shank").inertia, [0.1034, 0.1029, 0.00441], atol=1e-4)
    np.testing.assert_allclose(air.body("shank").ipos, [0.15637, 0, -0.15637], atol=1e-5)


def test_gantry_is_scaled_to_14_kg():
    m = make_model("gantry")
    assert m.body_mass.sum() == pytest.approx(14.0, abs=1e-9)
    np.testing.assert_allclose([m.body("chassis").mass[0], m.body("thigh").mass[0], m.body("shank").mass[0]],
                               [0.18174, 7.01994, 6.79832], atol=1e-5)


def test_joints(air):
    hip, knee = air.joint("hip"), air.joint("knee")
    np.testing.assert_allclose(hip.range, [-1.0472, 1.0472], atol=1e-4)
    np.testing.assert_allclose(knee.range, [-1.5708, 0.0], atol=1e-4)
    np.testing.assert_allclose(air.qpos0, [0.0, -0.7854], atol=1e-4)  # knee ref = -45 deg
    np.testing.assert_array_equal(air.dof_damping, [1, 1])
    np.testing.assert_array_equal(air.dof_frictionloss, [30, 30])
    np.testing.assert_array_equal(air.dof_armature, [0, 0])
    np.testing.assert_array_equal(air.jnt_axis, [[0, 1, 0], [0, 1, 0]])


@pytest.mark.parametrize("variant, joints, z, frictionloss", [
    ("air", ["hip", "knee"], 0.10, [30, 30]),
    ("walk", ["rootx", "hip", "knee"], -0.05, [10, 30, 30]),
    ("gantry", ["rootx", "rootz", "hip", "knee"], -0.20, [10, 5, 3, 3]),
])
def test_variants(variant, joints, z, frictionloss):
    m = make_model(variant)
    assert [m.joint(i).name for i in range(m.njnt)] == joints  # qpos order
    assert m.body("chassis").pos[2] == pytest.approx(z)
    np.testing.assert_array_equal(m.dof_frictionloss, frictionloss)
    if "rootx" in joints:
        assert m.dof_damping[0] == 50 and not m.jnt_limited[0]
    if variant == "gantry":
        rootz = m.joint("rootz").id
        assert m.jnt_stiffness[rootz] == pytest.approx(1112.18, abs=0.01)
        assert m.dof_damping[1] == pytest.approx(2224.37, abs=0.01)
        assert m.qpos_spring[1] == 0.0 and not m.jnt_limited[rootz]


# Every joint of every variant, as the model spec's tables give it (written out here
# from the spec, not read from the code): damping N*s/m or N*m*s/rad, frictionloss N or
# N*m, armature, spring stiffness N/m and spring rest position, limited or not. The
# rootz spring-damper (timeconst 0.01, dampratio 10) compiles to the spec's stiffness
# 1112.18 and damping 2224.37.
HIP = dict(damping=1.0, armature=0.0, stiffness=0.0, springref=0.0, limited=True)
SPEC_JOINTS = {
    "air": {"hip": HIP | {"frictionloss": 30.0}, "knee": HIP | {"frictionloss": 30.0}},
    "walk": {"rootx": dict(damping=50.0, frictionloss=10.0, armature=0.0, stiffness=0.0, springref=0.0,
                           limited=False),
             "hip": HIP | {"frictionloss": 30.0}, "knee": HIP | {"frictionloss": 30.0}},
    "gantry": {"rootx": dict(damping=50.0, frictionloss=10.0, armature=0.0, stiffness=0.0, springref=0.0,
                             limited=False),
               "rootz": dict(damping=2224.37, frictionloss=5.0, armature=0.0, stiffness=1112.18, springref=0.0,
                             limited=False),
               "hip": HIP | {"frictionloss": 3.0}, "knee": HIP | {"frictionloss": 3.0}},
}


@pytest.mark.parametrize("variant", list(SPEC_JOINTS))
def test_every_joint_matches_the_spec_table(variant):
    m = make_model(variant)
    spec = SPEC_JOINTS[variant]
    assert [m.joint(i).name for i in range(m.njnt)] == list(spec)  # the spec's qpos order
    for name, want in spec.items():
        j = m.joint(name)
        dof, adr = m.jnt_dofadr[j.id], m.jnt_qposadr[j.id]
        got = dict(damping=m.dof_damping[dof], frictionloss=m.dof_frictionloss[dof], armature=m.dof_armature[dof],
                   stiffness=m.jnt_stiffness[j.id], springref=m.qpos_spring[adr], limited=bool(m.jnt_limited[j.id]))
        for field, value in want.items():
            assert got[field] == pytest.approx(value, abs=0.01), f"{variant}.{name}.{field}"
    # The same facts as forces: at a random pose and velocity, the joints' passive spring
    # force is -k (q - q_spring) and their damper force -b qdot (tendons have K = 0 here).
    d = mujoco.MjData(m)
    rng = np.random.default_rng(0)
    d.qpos[:] = rng.uniform(-0.5, 0.5, m.nq)
    d.qvel[:] = rng.uniform(-1.0, 1.0, m.nv)
    mujoco.mj_forward(m, d)
    k = np.array([w["stiffness"] for w in spec.values()])
    b = np.array([w["damping"] for w in spec.values()])
    np.testing.assert_allclose(d.qfrc_spring, -k * d.qpos, rtol=1e-5, atol=1e-9)
    # Tendon dampers (100 N*s/m) add J^T b_t J qdot on top of the joints' own.
    J = np.stack([(tendon_state(m, mujoco.MjData(m), d.qpos + e)[0] - tendon_state(m, mujoco.MjData(m), d.qpos - e)[0])
                  / 2e-6 for e in 1e-6 * np.eye(m.nq)], axis=1)
    np.testing.assert_allclose(d.qfrc_damper, -b * d.qvel - J.T @ (100.0 * (J @ d.qvel)), rtol=1e-4, atol=1e-3)


def test_options(air):
    assert air.opt.timestep == 0.01
    assert air.opt.integrator == mujoco.mjtIntegrator.mjINT_EULER
    assert air.opt.solver == mujoco.mjtSolver.mjSOL_NEWTON
    assert air.opt.iterations == 50 and air.opt.tolerance == 1e-10
    np.testing.assert_array_equal(air.opt.gravity, [0, 0, -9.81])
    assert air.geom("floor").pos[2] == -0.5
    np.testing.assert_array_equal(air.geom_friction[air.geom("floor").id], [1, 0.005, 0.0001])
    m = make_model("air", integrator="discrete", timestep=0.005)
    assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_DISCRETE and m.opt.timestep == 0.005


def test_muscles(air):
    assert air.nu == 3
    np.testing.assert_allclose(air.actuator_gainprm[:, :9],
                               np.tile([0.75, 1.05, 6000, 200, 0.5, 1.6, 1.5, 1.3, 1.2], (3, 1)))
    np.testing.assert_allclose(air.actuator_dynprm[:, :2], np.tile([0.01, 0.04], (3, 1)))
    np.testing.assert_array_equal(air.actuator_ctrlrange, np.tile([0, 1], (3, 1)))
    assert air.actuator_ctrllimited.all()
    np.testing.assert_allclose(air.actuator_lengthrange,
                               [[1.8586, 2.2319], [1.1293, 1.3388], [1.5192, 1.9175]], atol=2e-4)


def tendon_state(m, d, q):
    d.qpos[:] = q
    mujoco.mj_fwdPosition(m, d)
    J = np.zeros((m.ntendon, m.nv))
    mujoco.mju_sparse2dense(J, d.ten_J, m.ten_J_rownnz, m.ten_J_rowadr, m.ten_J_colind)
    return d.ten_length.copy(), J


def test_tendon_lengths_and_moment_arms_at_check_poses(air):
    d = mujoco.MjData(air)
    L, J = tendon_state(air, d, air.qpos0)
    np.testing.assert_allclose(L, [2.04859, 1.23408, 1.73408], atol=1e-5)
    np.testing.assert_allclose(J, [[-0.1, 0.1], [0.1, 0.0], [-0.1, -0.1]], atol=1e-6)
    L, _ = tendon_state(air, d, [0.0, 0.0])
    np.testing.assert_allclose(L, [2.12713, 1.23408, 1.65515], atol=1e-5)


def test_rest_length_is_the_straight_leg_for_every_stiffness():
    for k in (0.0, 7000.0):
        m = make_model("air", k)
        np.testing.assert_allclose(m.tendon_lengthspring, np.tile([[2.12713], [1.23408], [1.65515]], (1, 2)),
                                   atol=1e-5)
        np.testing.assert_array_equal(m.tendon_stiffness, [k, k, k])
        np.testing.assert_array_equal(m.tendon_damping, [100, 100, 100])


def test_tendons_wrap_the_right_side_over_the_whole_joint_box(air):
    """Over a grid of the joint box: the extremes of each tendon's length are the spec's
    compiled muscle length ranges; moment arms keep the spec's signs, never fall below the
    pulley radius (a tendon on the wrong side of a pulley would), and match dL/dq."""
    d = mujoco.MjData(air)
    grid = list(itertools.product(np.linspace(-1.0472, 1.0472, 13), np.linspace(-1.5708, 0.0, 13)))
    lengths, arms = zip(*(tendon_state(air, d, q) for q in grid))
    lengths, arms = np.array(lengths), np.array(arms)
    np.testing.assert_allclose(np.stack([lengths.min(0), lengths.max(0)], 1),
                               [[1.8586, 2.2319], [1.1293, 1.3388], [1.5192, 1.9175]], atol=2e-4)
    sign = np.array([[-1, 1], [1, 0], [-1, -1]])
    assert (np.sign(np.round(arms, 9)) == sign).all()
    assert (np.abs(arms)[:, sign != 0] >= 0.1 - 1e-9).all()
    assert (np.abs(arms)[:, sign != 0] <= 0.21).all()
    e = 1e-6
    for q, J in zip(grid[::7], arms[::7]):
        fd = np.stack([(tendon_state(air, d, np.add(q, dq))[0] - tendon_state(air, d, np.subtract(q, dq))[0]) / (2 * e)
                       for dq in ([e, 0], [0, e])], axis=1)
        np.testing.assert_allclose(J, fd, atol=1e-7)


@pytest.mark.parametrize("variant, integrator", [("air", "Euler"), ("walk", "Euler"), ("gantry", "Euler"),
                                                  ("air", "implicitfast"), ("air", "discrete")])
def test_runtime_stiffness_equals_compiled_stiffness(variant, integrator):
    ctrl = babbling_signal(np.random.default_rng(0), 600)
    for k in (2000.0, 20000.0):
        compiled = babble(make_model(variant, k, integrator=integrator), ctrl)
        runtime = babble(make_model(variant, 0.0, integrator=integrator), ctrl,
                         lambda m: m.tendon_stiffness.__setitem__(slice(None), k))
        np.testing.assert_array_equal(compiled, runtime)


def test_one_batch_holds_a_stiffness_sweep():
    """Per-simulation stiffness in one mujoco.batch gives each simulation's own trajectory."""
    ks = PUBLISHED_STIFFNESS[::2]
    ctrl = babbling_signal(np.random.default_rng(1), 300)
    sim = mjbatch.Batch(make_model("air"), len(ks), nthread=2)
    sim.expand("tendon_stiffness")[:] = np.array(ks)[:, None]
    qpos = sim.bind("qpos")
    got = []
    for u in ctrl:
        sim.bind("ctrl")[:] = u
        sim.step()
        got.append(qpos.copy())
    got = np.array(got)
    for i, k in enumerate(ks):
        np.testing.assert_array_equal(got[:, i], babble(make_model("air", k), ctrl)[:, :2])
    assert np.abs(got[:, 0] - got[:, -1]).max() > 0.1  # stiffness really changes the motion


@pytest.mark.parametrize("kwargs, message", [
    ({"stiffness": -1}, "stiffness must be a finite number >= 0"),
    ({"stiffness": float("nan")}, "stiffness must be a finite number >= 0"),
    ({"stiffness": float("inf")}, "stiffness must be a finite number >= 0"),
    ({"stiffness": "abc"}, "stiffness must be a finite number >= 0"),
    ({"variant": "moon"}, "variant must be one of air, walk, gantry"),
    ({"integrator": "rk5"}, "integrator must be one of Euler"),
    ({"timestep": 0}, "timestep must be a finite number > 0"),
    ({"tendon_damping": -3}, "tendon_damping must be a finite number >= 0"),
])
def test_bad_model_parameters(kwargs, message):
    with pytest.raises(ValueError, match=message):
        make_model(**kwargs)


def _one_step_at_full_ctrl(m):
    d = mujoco.MjData(m)
    d.ctrl[:] = 1.0
    mujoco.mj_step(m, d)
    return d.act.copy()


def test_published_euler_step_takes_activation_to_2_and_the_limit_option_keeps_it_in_0_1():
    """MuJoCo's muscle activation dynamics, da/dt = (u - a) / (tau_act (0.5 + 1.5 a)) for
    u > a (tau_act = 0.01 s), one explicit Euler step of dt = 0.01 s from a = 0 at u = 1:
    a = 0.01 * 1 / (0.01 * 0.5) = 2.0 (the published runs). ``limit_activation`` clamps it."""
    tau, dt = 0.01, 0.01
    expect = 0.0 + dt * (1.0 - 0.0) / (tau * (0.5 + 1.5 * 0.0))
    assert expect == 2.0
    np.testing.assert_array_equal(_one_step_at_full_ctrl(make_model("air")), [expect] * 3)
    np.testing.assert_array_equal(_one_step_at_full_ctrl(make_model("air", limit_activation=True)), [1.0] * 3)
    # Babbling with the limit: never outside [0, 1]; without it, past 1.
    ctrl = babbling_signal(np.random.default_rng(0), 600)
    limited, free = (babble(make_model("air", 7000.0, limit_activation=on), ctrl)[:, -3:] for on in (True, False))
    assert limited.min() >= 0.0 and limited.max() <= 1.0
    assert free.max() > 1.2


@pytest.mark.parametrize("variant", ["air", "walk", "gantry"])
def test_limit_activation_changes_only_the_activation_limit(variant):
    default, limited = make_model(variant), make_model(variant, limit_activation=True)
    assert not default.actuator_actlimited.any()  # the published model: no limit
    assert limited.actuator_actlimited.all()
    np.testing.assert_array_equal(limited.actuator_actrange, np.tile([0.0, 1.0], (3, 1)))
    for field in ("actuator_dyntype", "actuator_gaintype", "actuator_biastype", "actuator_dynprm",
                  "actuator_gainprm", "actuator_biasprm", "actuator_lengthrange", "actuator_acc0",
                  "actuator_ctrlrange", "actuator_gear", "actuator_trnid", "body_mass", "dof_damping"):
        np.testing.assert_array_equal(getattr(limited, field), getattr(default, field), err_msg=field)
    # Commands that keep every activation below 1 give the same trajectory either way.
    ctrl = np.full((300, 3), 0.3)
    np.testing.assert_array_equal(babble(limited, ctrl), babble(default, ctrl))


def test_limit_activation_is_a_model_config_field_reaching_every_interface():
    import dataclasses

    import gymnasium
    import torch

    from tendon_rl.config import ModelConfig
    from tendon_rl.envs import domain, make_env

    assert ModelConfig().limit_activation is False
    options = dataclasses.asdict(ModelConfig(limit_activation=True))
    del options["sensor_delay"]  # the batched env's option (its observations' delay), not the model's
    assert make_model("air", **options).actuator_actlimited.all()
    for on, want in ((False, 2.0), (True, 1.0)):
        env = make_env("babble", num_envs=1, seed=0, limit_activation=on)
        td = env.reset()
        td["action"] = torch.ones(1, 3)
        assert env.step(td)["next", "activation"].tolist() == [[want] * 3]
        g = gymnasium.make("tendon_rl/TendonLegBabble-v0", limit_activation=on)
        g.reset(seed=0)
        assert g.step(np.ones(3, np.float32))[0]["activation"].tolist() == [want] * 3
        dm = domain.load("babble", random=0, limit_activation=on)
        dm.reset()
        assert dm.step(np.ones(3)).observation["activation"].tolist() == [want] * 3


def test_limit_activation_must_be_a_bool():
    with pytest.raises(ValueError, match="limit_activation must be True or False; got 'yes'"):
        make_model("air", limit_activation="yes")
