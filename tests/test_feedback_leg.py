"""The kinematic-feedback study's leg (``body=feedback_leg``) against its spec,
``shared/spec/feedback_leg.md`` section 1: every joint, tendon, actuator and body of both
variants as MuJoCo compiles them, and its passive and muscle forces at random poses
against their laws, written here (MuJoCo's muscle curves from its ``mju_muscleGain`` and
``mju_muscleBias``, not called).

The spec's compiled values are MuJoCo 4.2.0's; this is 4.0.1, and where the two could
differ (the lengthrange MuJoCo finds by simulating, the springdamper) the tolerance says
how closely they agree."""

import itertools
import math

import mujoco
import numpy as np
import pytest

from tendon_rl.envs import bodies, make_model

JOINTS = ("Hip", "Knee")
TENDONS = ("T_M0", "T_M1", "T_M2")
RANGES = {"Hip": (-math.pi / 3, math.pi / 3), "Knee": (-math.pi / 2, 0.0)}  # +-60 deg, -90..0 deg
# section 1.1's tables
LENGTH_AT_QPOS0 = (2.04859, 1.23408, 1.73408)  # m
MOMENT_ARMS = ((-0.1, 0.1), (0.1, 0.0), (-0.1, -0.1))  # dL/dq (hip, knee), m
LENGTHRANGE = ((1.8586, 2.2319), (1.1293, 1.3388), (1.5192, 1.9175))  # m
ACC0 = (1.0375, 0.2359, 0.5753)
GAINPRM = (0.75, 1.05, 6000.0, 200.0, 0.5, 1.6, 1.5, 1.3, 1.2)  # range, force, scale, lmin, lmax, vmax, fpmax, fvmax
# Each tendon's path: (site, or geom wrapped on the side of a side-site), in order.
PATHS = {"T_M0": ("S_M0", ("Hip", "S_J0_0"), "S_L0_3", ("Knee", "S_J1_1"), "S_L1_1"),
         "T_M1": ("S_M1", ("Hip", "S_J0_1"), "S_L0_1"),
         "T_M2": ("S_M2", ("Hip", "S_J0_0"), "S_L0_2", ("Knee", "S_J1_0"), "S_L1_0")}
SITES = {"S_M0": ("Chassis", (0.4, 0, 1.8)), "S_M2": ("Chassis", (0.4, 0, 1.5)), "S_M1": ("Chassis", (-0.4, 0, 1.5)),
         "S_J0_0": ("Thigh", (-0.15, 0, 0)), "S_J0_1": ("Thigh", (0.15, 0, 0)), "S_L0_1": ("Thigh", (0.05, 0, -0.1)),
         "S_L0_0": ("Thigh", (-0.05, 0, -0.1)), "S_L0_2": ("Thigh", (-0.1, 0, -0.25)),
         "S_L0_3": ("Thigh", (0, 0, -0.25)),
         "S_J1_0": ("Shank", (-0.15, 0, 0)), "S_J1_1": ("Shank", (0.15, 0, 0)), "S_L1_0": ("Shank", (-0.05, 0, -0.1)),
         "S_L1_1": ("Shank", (0.05, 0, -0.1))}


def _capsule_mass(radius, length, density=1000.0):
    return density * (math.pi * radius**2 * length + 4 / 3 * math.pi * radius**3)


def _jacobian(m, d):
    """dL/dq of every tendon, dense [ntendon, nv] (MuJoCo keeps it sparse)."""
    out = np.zeros((m.ntendon, m.nv))
    mujoco.mju_sparse2dense(out, d.ten_J, m.ten_J_rownnz, m.ten_J_rowadr, m.ten_J_colind)
    return out


def _full_mass(m, d):
    out = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, out)
    return out


def _forward(m, qpos=None, qvel=None, act=None):
    d = mujoco.MjData(m)
    if qpos is not None:
        d.qpos[:] = qpos
    if qvel is not None:
        d.qvel[:] = qvel
    if act is not None:
        d.act[:] = act
    mujoco.mj_forward(m, d)
    return d


@pytest.mark.parametrize("variant", ["air", "contact"])
def test_options_and_joints_are_the_spec_s(variant):
    m = make_model(variant, body="feedback_leg")
    assert m.opt.timestep == 0.005 and m.opt.integrator == mujoco.mjtIntegrator.mjINT_EULER
    assert m.opt.solver == mujoco.mjtSolver.mjSOL_NEWTON and m.opt.iterations == 50 and m.opt.tolerance == 1e-10
    np.testing.assert_array_equal(m.opt.gravity, [0, 0, -9.81])
    chassis = ("rootx", "rootz") if variant == "contact" else ()
    assert tuple(m.joint(j).name for j in range(m.njnt)) == (*chassis, *JOINTS)
    for name in JOINTS:
        j = m.joint(name)
        assert j.type[0] == mujoco.mjtJoint.mjJNT_HINGE and j.limited[0]
        np.testing.assert_array_equal(j.axis, [0, 1, 0])
        np.testing.assert_allclose(j.range, RANGES[name], rtol=0, atol=1e-15)
        assert (j.stiffness[0], m.dof_damping[j.dofadr[0]], m.dof_frictionloss[j.dofadr[0]],
                m.dof_armature[j.dofadr[0]]) == (0.0, 1.0, 3.0, 0.0)
    # the joint angles are the last two entries of qpos; qpos0 is hip 0, knee at its ref -45 deg
    assert list(m.jnt_qposadr[[m.joint(j).id for j in JOINTS]]) == [m.nq - 2, m.nq - 1]
    np.testing.assert_allclose(m.qpos0, [0.0] * len(chassis) + [0.0, -math.pi / 4], rtol=0, atol=1e-15)
    assert m.nu == 3 and m.ntendon == 3


def test_bodies_masses_and_inertia_are_the_spec_s():
    m = make_model(body="feedback_leg")
    thigh = 0.3 + _capsule_mass(0.045, 0.5)  # the Hip cylinder's 0.3 kg and capsule L0 of density 1000
    shank = 0.3 + _capsule_mass(0.045, 0.34 * math.sqrt(2))
    assert _capsule_mass(0.045, 0.5) == pytest.approx(3.5626, abs=1e-4)
    np.testing.assert_allclose(m.body("Chassis").mass, 0.1, rtol=1e-12)
    np.testing.assert_allclose([m.body("Thigh").mass[0], m.body("Shank").mass[0]], [thigh, shank], rtol=1e-12)
    np.testing.assert_allclose([thigh, shank], [3.86257, 3.74063], atol=5e-6)
    np.testing.assert_allclose(m.body("Thigh").ipos, [0, 0, -0.23058], atol=5e-6)
    np.testing.assert_allclose(m.body("Shank").ipos, [0.156366, 0, -0.156366], atol=5e-7)
    np.testing.assert_allclose(m.body("Thigh").inertia, [0.114058, 0.113558, 0.004530], atol=5e-7)
    np.testing.assert_allclose(m.body("Shank").inertia, [0.103402, 0.102902, 0.004406], atol=5e-7)
    assert m.body_mass.sum() == pytest.approx(7.703, abs=5e-4)
    # bodies where the spec puts them; the chassis box 1.0 x 0.5 x 0.6 m, centred 1.7 above it
    np.testing.assert_array_equal(m.body("Chassis").pos, [0, 0, 0.1])
    np.testing.assert_array_equal(m.body("Thigh").pos, [0, 0, 0.5])
    np.testing.assert_array_equal(m.body("Shank").pos, [0, 0, -0.5])
    d = _forward(m)
    box = m.geom("Chassis_frame")
    np.testing.assert_allclose(d.geom_xpos[box.id], [0, 0, 1.8], atol=1e-12)
    extent = np.abs(d.geom_xmat[box.id].reshape(3, 3)) @ box.size * 2
    np.testing.assert_allclose(extent, [1.0, 0.5, 0.6], atol=1e-12)
    for name, (body, pos) in SITES.items():
        s = m.site(name)
        assert m.body(s.bodyid[0]).name == body, name
        np.testing.assert_allclose(s.pos, pos, atol=1e-15, err_msg=name)
    # the mass-matrix diagonal at qpos0 (hip, knee), kg m^2
    np.testing.assert_allclose(np.diag(_full_mass(m, d)), [2.1258, 0.2863], atol=5e-5)


def test_tendons_lengths_paths_and_moment_arms_are_the_spec_s():
    m = make_model(body="feedback_leg")
    assert tuple(m.tendon(t).name for t in range(m.ntendon)) == TENDONS
    for t in TENDONS:
        i = m.tendon(t).id
        path = []
        for w in range(m.tendon_adr[i], m.tendon_adr[i] + m.tendon_num[i]):
            if m.wrap_type[w] == mujoco.mjtWrap.mjWRAP_SITE:
                path.append(m.site(m.wrap_objid[w]).name)
            else:
                assert m.wrap_type[w] == mujoco.mjtWrap.mjWRAP_CYLINDER
                path.append((m.geom(m.wrap_objid[w]).name, m.site(int(m.wrap_prm[w])).name))
        assert tuple(path) == PATHS[t]
    d = _forward(m)
    np.testing.assert_allclose(d.ten_length, LENGTH_AT_QPOS0, atol=5e-6)
    np.testing.assert_allclose(_jacobian(m, d), MOMENT_ARMS, atol=1e-9)
    # and as central differences of the lengths, which do not use MuJoCo's Jacobian
    h, arms = 1e-6, np.zeros((3, 2))
    for j in range(2):
        step = np.eye(2)[j] * h
        arms[:, j] = (_forward(m, m.qpos0 + step).ten_length - _forward(m, m.qpos0 - step).ten_length) / (2 * h)
    np.testing.assert_allclose(arms, MOMENT_ARMS, atol=1e-8)
    # no tendon spring and no tendon damper (the study's), whatever variant
    for variant in ("air", "contact"):
        mv = make_model(variant, body="feedback_leg")
        assert not mv.tendon_stiffness.any() and not mv.tendon_stiffnesspoly.any() and not mv.tendon_damping.any()
        assert not _forward(mv, qvel=np.full(mv.nv, 0.3)).qfrc_spring[-2:].any()


def test_muscles_are_the_spec_s():
    m = make_model(body="feedback_leg")
    assert tuple(m.actuator(a).name for a in range(m.nu)) == TENDONS  # ctrl[0..2]
    for a, t in enumerate(TENDONS):
        assert m.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_TENDON and m.tendon(m.actuator_trnid[a, 0]).name == t
    assert (m.actuator_dyntype == mujoco.mjtDyn.mjDYN_MUSCLE).all()
    assert (m.actuator_gaintype == mujoco.mjtGain.mjGAIN_MUSCLE).all()
    assert (m.actuator_biastype == mujoco.mjtBias.mjBIAS_MUSCLE).all()
    np.testing.assert_array_equal(m.actuator_gainprm[:, :9], np.tile(GAINPRM, (3, 1)))
    np.testing.assert_array_equal(m.actuator_biasprm[:, :9], np.tile(GAINPRM, (3, 1)))
    np.testing.assert_array_equal(m.actuator_dynprm[:, :2], np.tile([0.01, 0.04], (3, 1)))
    assert m.actuator_ctrllimited.all() and not m.actuator_forcelimited.any() and not m.actuator_actlimited.any()
    np.testing.assert_array_equal(m.actuator_ctrlrange, np.tile([0.0, 1.0], (3, 1)))
    np.testing.assert_array_equal(m.actuator_gear[:, 0], 1.0)
    # MuJoCo finds the lengthrange by simulating; 4.0.1 agrees with the spec's 4.2.0 digits
    np.testing.assert_allclose(m.actuator_lengthrange, LENGTHRANGE, atol=1e-4)
    np.testing.assert_allclose(m.actuator_acc0, ACC0, atol=1e-4)
    # ... which are the tendon lengths at the corners of the joint ranges (to 2e-4: the
    # simulation runs a little past the soft limits)
    corners = np.array([_forward(m, q).ten_length for q in itertools.product(RANGES["Hip"], RANGES["Knee"])])
    np.testing.assert_allclose(m.actuator_lengthrange, np.stack([corners.min(0), corners.max(0)], 1), atol=2e-4)
    # limit_activation: the same muscles as <general>, with the activation clamped to [0, 1]
    limited = make_model(body="feedback_leg", limit_activation=True)
    for f in ("actuator_gainprm", "actuator_biasprm", "actuator_dynprm", "actuator_lengthrange", "actuator_acc0",
              "actuator_ctrlrange", "actuator_dyntype", "actuator_gaintype", "actuator_biastype"):
        np.testing.assert_array_equal(getattr(limited, f), getattr(m, f), err_msg=f)
    assert limited.actuator_actlimited.all()
    np.testing.assert_array_equal(limited.actuator_actrange, np.tile([0.0, 1.0], (3, 1)))


def test_the_contact_variant_is_the_spec_s_v2():
    m = make_model("contact", body="feedback_leg")
    np.testing.assert_array_equal(m.body("Chassis").pos, [0, 0, -0.2])
    x, z = m.joint("rootx"), m.joint("rootz")
    for j, axis in ((x, [1, 0, 0]), (z, [0, 0, 1])):
        assert j.type[0] == mujoco.mjtJoint.mjJNT_SLIDE and not j.limited[0] and m.dof_armature[j.dofadr[0]] == 0
        np.testing.assert_array_equal(j.axis, axis)
    assert (x.stiffness[0], m.dof_damping[x.dofadr[0]], m.dof_frictionloss[x.dofadr[0]]) == (0.0, 0.0, 10.0)
    assert m.dof_frictionloss[z.dofadr[0]] == 5.0 and m.qpos_spring[z.qposadr[0]] == 0.0
    # springdamper="0.01 10": time constant 0.01 s, damping ratio 10 on the effective mass at qpos0
    d = _forward(m)
    mass = 1.0 / np.linalg.inv(_full_mass(m, d))[z.dofadr[0], z.dofadr[0]]
    assert mass == pytest.approx(6.1195, abs=5e-5)
    tau, ratio = 0.01, 10.0
    k, b = z.stiffness[0], m.dof_damping[z.dofadr[0]]
    np.testing.assert_allclose([k, b], [mass / (tau * ratio) ** 2, 2 * mass / tau], rtol=1e-9)
    np.testing.assert_allclose([k, b], [611.95, 1223.91], rtol=1e-3)
    # at qpos0 the shank's capsule reaches 0.085 m into the floor (world z = -0.5)
    np.testing.assert_allclose(m.geom("floor").pos, [0, 0, -0.5])
    assert _lowest_point(m, d) == pytest.approx(-0.5 - 0.085, abs=1e-9)
    touching = {(m.geom(c.geom1).name, m.geom(c.geom2).name) for c in d.contact[:d.ncon]}
    assert d.ncon >= 1 and touching == {("floor", "L1")}
    assert min(c.dist for c in d.contact[:d.ncon]) == pytest.approx(-0.085, abs=1e-9)
    assert (m.geom_contype == 1).all() and (m.geom_conaffinity == 1).all()
    # contact uses MuJoCo's defaults
    np.testing.assert_array_equal(m.geom_friction, np.tile([1.0, 0.005, 0.0001], (m.ngeom, 1)))
    np.testing.assert_array_equal(m.geom_solref, np.tile([0.02, 1.0], (m.ngeom, 1)))


def _lowest_point(m, d):
    """The lowest world z of the shank's capsule L1: an end of its axis, less its radius."""
    g = m.geom("L1")
    axis, centre = d.geom_xmat[g.id].reshape(3, 3)[:, 2], d.geom_xpos[g.id]
    half, radius = g.size[1], g.size[0]
    return min(centre[2] + s * half * axis[2] for s in (-1, 1)) - radius


def test_in_the_air_nothing_touches_and_the_straight_foot_is_7_cm_above_the_floor():
    m = make_model(body="feedback_leg")
    d = _forward(m)
    assert d.ncon == 0 and _lowest_point(m, d) > -0.5
    straight = _forward(m, [0.0, 0.0])
    assert straight.ncon == 0 and _lowest_point(m, straight) + 0.5 == pytest.approx(0.074, abs=1e-3)
    # both variants' chassis carry every origin site: the same lengths at the same posture
    c = make_model("contact", body="feedback_leg")
    np.testing.assert_allclose(_forward(c).ten_length, d.ten_length, rtol=0, atol=1e-12)


def _random_states(m, rng, n, wide=1.0):
    """n random (qpos, qvel): the joints uniform in ``wide`` times their ranges about their
    middle, the sliders within 0.1 m, velocities up to 5 rad/s (m/s)."""
    for _ in range(n):
        q = np.zeros(m.nq)
        for j in range(m.njnt):
            lo, hi = m.jnt_range[j] if m.jnt_limited[j] else (-0.1, 0.1)
            mid, half = (lo + hi) / 2, wide * (hi - lo) / 2
            q[m.jnt_qposadr[j]] = rng.uniform(mid - half, mid + half)
        yield q, rng.uniform(-5, 5, m.nv)


@pytest.mark.parametrize("variant", ["air", "contact"])
def test_the_parallel_spring_pulls_minus_k_times_the_stretch_from_the_straight_leg(variant):
    """qfrc_spring = J^T f with f = -K (L - L0) per tendon, L0 its length at hip = knee = 0
    (MuJoCo's spring reference, as on the paper's leg), set when the model is built or at
    runtime; the joints add only their damper 1 N m s/rad (and v2's z slider its spring)."""
    ks = np.array([300.0, 700.0, 1100.0])
    built = make_model(variant, ks.tolist(), body="feedback_leg")
    runtime = make_model(variant, body="feedback_leg")
    runtime.tendon_stiffness[:] = ks
    np.testing.assert_array_equal(built.tendon_stiffness, ks)
    np.testing.assert_array_equal(built.tendon_lengthspring, runtime.tendon_lengthspring)
    straight = np.zeros(built.nq)
    rest = _forward(built, straight).ten_length
    np.testing.assert_allclose(built.tendon_lengthspring, np.stack([rest, rest], 1), rtol=0, atol=1e-12)
    rng = np.random.default_rng(0)
    for q, v in _random_states(built, rng, 5):
        for m in (built, runtime):
            d = _forward(m, q, v)
            f = -ks * (d.ten_length - rest)
            spring = _jacobian(m, d).T @ f
            z = m.joint("rootz").dofadr[0] if variant == "contact" else None
            if z is not None:  # v2's slider spring at rest at rootz = 0
                spring[z] += -m.jnt_stiffness[m.joint("rootz").id] * q[m.joint("rootz").qposadr[0]]
            np.testing.assert_allclose(d.qfrc_spring, spring, rtol=1e-12, atol=1e-9)
            np.testing.assert_allclose(d.qfrc_passive, spring - m.dof_damping * v, rtol=1e-12, atol=1e-9)
    # a run with K set at runtime is the run built with it, bit for bit
    a, b = mujoco.MjData(built), mujoco.MjData(runtime)
    u = rng.uniform(0, 1, (40, 3))
    for i in range(200):
        a.ctrl[:] = b.ctrl[:] = u[i // 5]
        mujoco.mj_step(built, a)
        mujoco.mj_step(runtime, b)
    np.testing.assert_array_equal(a.qpos, b.qpos)
    assert np.ptp(a.qpos[-2:]) > 0


def _length_curve(L, lmin, lmax):
    """MuJoCo's normalised active force-length curve: two half-quadratics each side of
    the optimum L = 1, down to 0 at lmin and lmax."""
    a, b = 0.5 * (lmin + 1), 0.5 * (1 + lmax)
    if L < lmin or L > lmax:
        return 0.0
    if L <= a:
        return 0.5 * ((L - lmin) / (a - lmin)) ** 2
    if L <= 1:
        return 1 - 0.5 * ((1 - L) / (1 - a)) ** 2
    if L <= b:
        return 1 - 0.5 * ((L - 1) / (b - 1)) ** 2
    return 0.5 * ((lmax - L) / (lmax - b)) ** 2


def _velocity_curve(V, fvmax):
    """The force-velocity curve: 0 at the shortening speed limit V = -1, quadratic to 1 at
    V = 0, then up to fvmax at V = fvmax - 1 while lengthening."""
    y = fvmax - 1
    if V <= -1:
        return 0.0
    if V <= 0:
        return (V + 1) ** 2
    if V <= y:
        return fvmax - (y - V) ** 2 / y
    return fvmax


def _passive_curve(L, lmax, fpmax):
    """The passive force: 0 below the optimum, half-quadratic to fpmax / 2 at (1 + lmax) / 2,
    linear beyond."""
    b = 0.5 * (1 + lmax)
    if L <= 1:
        return 0.0
    if L <= b:
        return fpmax * 0.5 * ((L - 1) / (b - 1)) ** 2
    return fpmax * (0.5 + (L - b) / (b - 1))


def test_the_muscle_force_is_mujocos_muscle_law_at_random_activations_lengths_and_velocities():
    """actuator_force = -F (FL(L) FV(V) a + FP(L)), F = 6000 N, with L the length normalised
    so that the lengthrange spans the spec's range 0.75-1.05 (L0 = (lr1 - lr0) / 0.3) and V
    the velocity over L0 vmax; the curves written above from MuJoCo's definitions. The poses
    reach past the joint ranges, and a copy of the model has its lengthranges narrowed to a
    fifth about their middles (the law takes them as they are), so that every branch of
    the curves is met: its own ranges keep L within 0.5-1.2."""
    own = make_model(body="feedback_leg")
    narrow = make_model(body="feedback_leg")
    mid, half = narrow.actuator_lengthrange.mean(1), np.ptp(narrow.actuator_lengthrange, 1) / 2
    narrow.actuator_lengthrange[:] = np.stack([mid - half / 5, mid + half / 5], 1)
    rmin, rmax, force, _, lmin, lmax, vmax, fpmax, fvmax = GAINPRM
    rng = np.random.default_rng(1)
    met = set()
    for k, (q, _) in enumerate(_random_states(own, rng, 400, wide=2.5)):
        m = (own, narrow)[k % 2]
        v = rng.uniform(-40, 40, m.nv)
        act = rng.uniform(0, 1, m.nu)
        d = _forward(m, q, v, act)
        want = np.zeros(m.nu)
        for i in range(m.nu):
            lr0, lr1 = m.actuator_lengthrange[i]
            L0 = (lr1 - lr0) / (rmax - rmin)
            L = rmin + (d.actuator_length[i] - lr0) / L0
            V = d.actuator_velocity[i] / (L0 * vmax)
            fl, fv, fp = _length_curve(L, lmin, lmax), _velocity_curve(V, fvmax), _passive_curve(L, lmax, fpmax)
            want[i] = -force * (fl * fv * act[i] + fp)
            met |= {("L", np.searchsorted([lmin, 0.5 * (lmin + 1), 1, 0.5 * (1 + lmax), lmax], L)),
                    ("V", np.searchsorted([-1, 0, fvmax - 1], V))}
        np.testing.assert_allclose(d.actuator_force, want, rtol=1e-12, atol=1e-9)
        # the muscle's length and velocity are its tendon's (gear 1), and it pulls along it
        np.testing.assert_array_equal(d.actuator_length, d.ten_length)
        np.testing.assert_allclose(d.qfrc_actuator, _jacobian(m, d).T @ d.actuator_force, rtol=1e-12, atol=1e-9)
    assert met == {("L", k) for k in range(6)} | {("V", k) for k in range(4)}, sorted(met)


def test_it_is_a_body_with_its_own_rules_and_refuses_other_bodies_options_in_one_line():
    from tendon_rl.envs import tasks as T
    from tendon_rl.envs.feedback_leg import FeedbackLeg

    body = bodies.get("feedback_leg")
    assert isinstance(body, FeedbackLeg) and isinstance(body, bodies.Body) and "feedback_leg" in bodies.names()
    assert body.variants == ("air", "contact") and not body.scales_controls and not body.published
    assert body.parts() == bodies.Parts(JOINTS, TENDONS, TENDONS)
    assert bodies.frame_skip(body, 0.005) == 1 and body.control_dt(0.005) == 0.005
    np.testing.assert_array_equal(body.target_range(JOINTS, None), [RANGES["Hip"], RANGES["Knee"]])
    assert body.chassis(make_model(body=body)).tolist() == []
    assert body.chassis(make_model("contact", body=body)).tolist() == [0, 1]
    assert body.series(make_model(body=body))[0].tolist() == []
    assert T.tasks_of(body) == ("babble", "cyclical", "p2p")
    # the dm_control domain's MJCF text is the model make_model builds
    for variant in body.variants:
        a = mujoco.MjModel.from_xml_string(body.xml(variant, 500.0))
        b = make_model(variant, 500.0, body=body)
        for f in ("body_mass", "tendon_stiffness", "tendon_lengthspring", "tendon_damping", "actuator_lengthrange",
                  "jnt_stiffness", "dof_damping"):
            np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)
    # a tendon damper only where asked (model.tendon_damping; body=feedback_leg's config sets 0)
    np.testing.assert_array_equal(make_model(body=body, tendon_damping=100.0).tendon_damping, 100.0)
    errors = [
        (dict(variant="walk"), r"^variant must be one of air, contact; got 'walk'$"),
        (dict(stiffness=[1.0, 2.0]), r"^stiffness must be a number or three numbers \(T_M0, T_M1, T_M2\), each finite "
                                     r"and >= 0 \(N/m\); got 2 values$"),
        (dict(series_stiffness=5000.0), r"^series_stiffness is the leg's .*body=feedback_leg has the parallel spring "
                                        r"only: series_stiffness=null$"),
        (dict(stiffness_poly=[1.0, 2.0]), r"^stiffness_poly needs spring=tension_only"),
        (dict(timestep=-1.0), r"^timestep must be a finite number > 0; got -1.0$"),
    ]
    for kwargs, message in errors:
        with pytest.raises(ValueError, match=message):
            make_model(body=body, **kwargs)
    for field, value in (("path", "leg.xml"), ("joints", ["Hip"]), ("actuators", ["T_M0"]),
                         ("reach", {"Hip": [0, 1]})):
        with pytest.raises(ValueError) as e:
            bodies.get({"name": "feedback_leg", field: value})
        assert "\n" not in str(e.value) and f"body.{field}" in str(e.value) and "body=feedback_leg" in str(e.value)


def test_its_config_group_gives_the_study_s_model_with_no_tendon_damper():
    """``body=feedback_leg`` sets model.tendon_damping to 0, the study's (the leg's group
    keeps its published 100); an explicit value wins, and either is a run of its own."""
    from helpers import config, reproduce_config

    from tendon_rl.train import run_id, validate

    cfg = config("algo=g2p", "body=feedback_leg")
    validate(cfg)
    assert cfg.body.name == "feedback_leg" and cfg.model.tendon_damping == 0.0
    assert config("algo=g2p").model.tendon_damping == 100.0
    damped = config("algo=g2p", "body=feedback_leg", "model.tendon_damping=100")
    assert damped.model.tendon_damping == 100.0 and run_id(damped) != run_id(cfg)
    assert reproduce_config("body=feedback_leg").model.tendon_damping == 0.0
