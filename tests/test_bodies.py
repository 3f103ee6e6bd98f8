"""Bodies other than the leg: myo-sim's elbow and fingers and any MJCF, their parallel springs,
targets, babbling and the errors of a model that lacks a part."""

import importlib.resources
from pathlib import Path

import mujoco
import numpy as np
import pytest

from tendon_rl import targets
from tendon_rl.algos.babbling import babbling_signal
from tendon_rl.envs import bodies, make_model, mjcf_body
from tendon_rl.envs import tasks as T

MYO = Path(str(importlib.resources.files("myo_sim"))) / "models" / "legacy"
ELBOW_MUSCLES = ("TRIlong", "TRIlat", "TRImed", "BIClong", "BICshort", "BRA")
FINGER_ACTUATORS = ("extn", "adabR", "adabL", "mflx", "dflx")

# What each of myo-sim's files holds (read from its XML by hand): joints, actuators, their tendons.
EXPECTED = {
    "myoelbow": (MYO / "elbow/myoelbow_1dof6muscles.xml", ("r_elbow_flex",), ELBOW_MUSCLES,
                 tuple(f"{m}_tendon" for m in ELBOW_MUSCLES)),
    "motorfinger": (MYO / "finger/motorfinger_v0.xml", ("IFadb", "IFmcp", "IFpip", "IFdip"), FINGER_ACTUATORS,
                    FINGER_ACTUATORS),
    "myofinger": (MYO / "finger/myofinger_v0.xml", ("IFadb", "IFmcp", "IFpip", "IFdip"), FINGER_ACTUATORS,
                  FINGER_ACTUATORS),
}

# A small tendon-driven MJCF body: one hinge, two antagonist tendons, two motors.
TWO_TENDONS = """<mujoco><compiler angle="radian"/><option timestep="0.005"/>
<worldbody><site name="a" pos="0.05 0 0.1"/><site name="b" pos="-0.05 0 0.1"/>
<body name="link"><joint name="hinge" type="hinge" axis="0 1 0" range="-1 1"/>{extra_joint}
<geom type="capsule" fromto="0 0 0 0 0 -0.3" size="0.02"/>
<site name="c" pos="0.05 0 -0.1"/><site name="d" pos="-0.05 0 -0.1"/></body></worldbody>
<tendon><spatial name="front"><site site="a"/><site site="c"/></spatial>
<spatial name="back"><site site="b"/><site site="d"/></spatial></tendon>
<actuator>{actuators}</actuator></mujoco>"""
MOTORS = ('<motor name="pull_front" tendon="front" ctrlrange="-1 0" gear="5"/>'
          '<motor name="pull_back" tendon="back" ctrlrange="-1 0" gear="5"/>')


def _mjcf(tmp_path, actuators=MOTORS, extra_joint=""):
    path = tmp_path / f"body{len(list(tmp_path.iterdir()))}.xml"
    path.write_text(TWO_TENDONS.format(actuators=actuators, extra_joint=extra_joint))
    return {"name": "mjcf", "path": str(path)}


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_myo_sim_bodies_load_with_their_parts_from_the_installed_package(name):
    path, joints, actuators, tendons = EXPECTED[name]
    body = bodies.get(name)
    assert Path(body.path) == path  # read where myo-sim is installed, not a copy
    model = make_model(body=name)
    p = bodies.parts(name, model)
    assert (p.joints, p.actuators, p.tendons) == (joints, actuators, tendons)
    layout = T.Layout.of(model, name)
    assert layout.joints == joints and len(layout.leg) == len(joints) and len(layout.tendons) == len(actuators)
    assert model.opt.timestep == 0.002 and bodies.frame_skip(name, model.opt.timestep) == 5


def _spring_law(model, raw, k_by_tendon, poly=(0.0, 0.0), tension_only=False, seed=0):
    """qfrc_spring against J^T f at random poses, f written here: f = -(K x + b x^2 + c x^3)
    for x = L - L0, L0 the tendon's length in the file's own model at qpos0 (for a
    tension-only spring, no force when x < 0)."""
    d0 = mujoco.MjData(raw)
    mujoco.mj_forward(raw, d0)
    data, rng = mujoco.MjData(model), np.random.default_rng(seed)
    sprung = k_by_tendon > 0
    for _ in range(3):
        for j in range(model.njnt):
            data.qpos[model.jnt_qposadr[j]] = rng.uniform(*model.jnt_range[j])
        mujoco.mj_forward(model, data)
        x = data.ten_length - d0.ten_length
        if tension_only:
            x = np.maximum(x, 0.0)
        f = -np.where(sprung, k_by_tendon * x + poly[0] * x**2 + poly[1] * x**3, 0.0)
        np.testing.assert_allclose(data.qfrc_spring, mjcf_body.tendon_jacobian(model, data).T @ f,
                                   rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("name", ["myoelbow", "motorfinger"])
def test_each_actuated_tendon_gets_a_parallel_spring_resting_at_its_qpos0_length(name):
    raw = mujoco.MjModel.from_xml_path(str(EXPECTED[name][0]))
    ks = np.linspace(200.0, 2000.0, raw.nu)  # one K per tendon, in the body's (actuators') order
    model = make_model(body=name, stiffness=list(ks))
    per_tendon = np.zeros(raw.ntendon)
    per_tendon[raw.actuator_trnid[:, 0]] = ks  # actuator i's tendon gets the i-th value
    np.testing.assert_array_equal(model.tendon_stiffness, per_tendon)
    np.testing.assert_array_equal(model.tendon_damping[raw.actuator_trnid[:, 0]], 100.0)
    _spring_law(model, raw, per_tendon)
    # tension-only with the polynomial: slack when short, K x + b x^2 + c x^3 when stretched
    tension = make_model(body=name, stiffness=800.0, spring="tension_only", stiffness_poly=[3e4, 2e6])
    _spring_law(tension, raw, np.where(per_tendon > 0, 800.0, 0.0), poly=(3e4, 2e6), tension_only=True)


def test_series_tendons_and_a_stiffness_per_tendon_follow_the_body():
    with pytest.raises(ValueError, match="^series_stiffness is the leg's .*body=myoelbow"):
        make_model(body="myoelbow", series_stiffness=5000.0)
    with pytest.raises(ValueError, match=r"^stiffness must be a number or 5 numbers \(extn, adabR, adabL, mflx, "
                                         r"dflx\), each finite and >= 0 \(N/m\); got 3 values$"):
        make_model(body="motorfinger", stiffness=[1.0, 2.0, 3.0])


def test_cyclical_target_of_a_body_is_a_sinusoid_per_joint_in_80_percent_of_its_range_phase_shifted():
    ranges = np.array([[-0.4, 0.4], [-0.4, 1.0], [0.0, 1.0], [0.0, 1.0]])
    dt, n = 0.01, 1000  # 10 s at 0.7 Hz: 7 whole cycles
    q = targets.sinusoids(ranges, n, dt)
    assert q.shape == (n, 4)
    centre, half = ranges.mean(1), 0.4 * (ranges[:, 1] - ranges[:, 0])
    np.testing.assert_allclose(q.max(0), centre + half, rtol=0, atol=1e-3 * half.max())
    np.testing.assert_allclose(q.min(0), centre - half, rtol=0, atol=1e-3 * half.max())
    np.testing.assert_allclose(q[0], centre + half * np.sin(np.pi / 6 * np.arange(4)), atol=1e-12)
    # joint j leads joint 0 by j / 3 of a quarter cycle (the last by a quarter, as the leg's knee), at 0.7 Hz
    t = np.arange(n) * dt
    for j in range(4):
        want = centre[j] + half[j] * np.sin(2 * np.pi * 0.7 * t + j * np.pi / 6)
        np.testing.assert_allclose(q[:, j], want, atol=1e-12)
    # and the leg keeps its published ellipse (hip pi/3 sin, knee -pi/4 (1 - cos)), not its joints' ranges
    leg, t = targets.cyclical(300), np.arange(300) * 0.01
    np.testing.assert_allclose(leg, np.stack([np.pi / 3 * np.sin(1.4 * np.pi * t),
                                              -np.pi / 4 * (1 - np.cos(1.4 * np.pi * t))], 1), atol=1e-12)


def test_motorfinger_targets_span_what_it_reaches_babbling_at_500_n_per_m_and_other_bodies_their_ranges():
    from tendon_rl import seeding

    # Babble as the published protocol does (seed 0's stream, each control held for the 5
    # physics steps of a 0.01 s control step), stepping MuJoCo here, at the reference K.
    model = make_model(body="motorfinger", stiffness=mjcf_body.REACH_STIFFNESS)
    layout, data = T.Layout.of(model, "motorfinger"), mujoco.MjData(model)
    controls = babbling_signal(seeding.generators([0], 1, seeding.BABBLING)[0], 18000, 0.01, layout.ctrlrange)
    q = np.zeros((len(controls), 4))
    for i, u in enumerate(controls):
        data.ctrl[layout.actuators] = u
        mujoco.mj_step(model, data, 5)
        q[i] = data.qpos[layout.leg]
    reached = np.percentile(q[200:], [1, 99], axis=0).T  # the 2 s G2P discards left out
    assert ((layout.joint_range[:, 0] - 1e-3 <= reached[:, 0]) & (reached[:, 1] <= layout.joint_range[:, 1] + 1e-3)).all()
    np.testing.assert_allclose(layout.target_range, reached, rtol=0, atol=0.005 + 1e-9)
    assert layout.target_range.tolist() == [list(mjcf_body.REACH["motorfinger"][j]) for j in layout.joints]
    # pip and dip hardly leave rest: 80 % of their ranges (0.84 rad) is out of reach there
    assert (reached[2:, 1] < 0.05).all() and (np.ptp(layout.joint_range[2:], axis=1) > 1.0).all()
    # both tasks follow it, in the env as in G2P: sinusoids within it, postures drawn from it
    cyc = T.TASKS["cyclical"].target(None, layout, 0.01)
    R, t = np.array(layout.target_range), np.arange(3000)[:, None] * 0.01
    want = R.mean(1) + 0.4 * (R[:, 1] - R[:, 0]) * np.sin(2 * np.pi * 0.7 * t + np.pi / 6 * np.arange(4))
    np.testing.assert_allclose(cyc, want, rtol=0, atol=1e-12)
    assert ((cyc >= layout.joint_range[:, 0]) & (cyc <= layout.joint_range[:, 1])).all()
    p2p = T.TASKS["p2p"].target(np.random.default_rng(0), layout, 0.01)
    assert ((p2p >= layout.target_range[:, 0]) & (p2p <= layout.target_range[:, 1])).all()
    assert (np.ptp(p2p, axis=0)[[0, 1]] > 0.5 * np.ptp(layout.target_range, axis=1)[[0, 1]]).all()
    # the elbow reaches its whole range (and myofinger's muscles more): their targets keep the joints' ranges
    for name in ("myoelbow", "myofinger"):
        other = T.Layout.of(make_model(body=name), name)
        np.testing.assert_array_equal(other.target_range, other.joint_range)


def test_babbling_of_a_body_stays_in_each_actuators_control_range_and_the_leg_babbles_as_before():
    ranges = np.array([[-1.0, 0.0], [0.001, 1.0], [-2.0, -1.0]])
    a = babbling_signal(np.random.default_rng(0), 5000, 0.01, ranges)
    assert a.shape == (5000, 3)
    assert ((a >= ranges[:, 0]) & (a <= ranges[:, 1])).all()
    np.testing.assert_array_equal(a[0], [0.0, 0.001, -1.0])  # 0, clipped into each range, until the first jump
    assert 0.005 < (np.diff(a, axis=0) != 0).mean() < 0.015  # piecewise constant, ~1 jump per 100 samples
    # the same draws as the leg's [0, 1) levels, scaled into each range
    unit = babbling_signal(np.random.default_rng(0), 5000, 0.01, np.array([[0.0, 1.0]] * 3))
    moved = np.arange(5000)[:, None] >= np.argmax(np.diff(np.vstack([np.zeros((1, 3)), unit]), axis=0) != 0, 0)
    np.testing.assert_allclose(np.where(moved, a, 0), np.where(moved, ranges[:, 0] + np.ptp(ranges, 1) * unit, 0),
                               atol=1e-12)
    np.testing.assert_array_equal(babbling_signal(np.random.default_rng(0), 50, 0.01, np.array([[0.0, 1.0]] * 3)),
                                  babbling_signal(np.random.default_rng(0), 50, 0.01))


def test_an_mjcf_body_finds_its_parts_and_names_what_is_missing(tmp_path):
    body = _mjcf(tmp_path)
    model = make_model(body=body, stiffness=300.0)
    assert bodies.parts(body, model) == bodies.Parts(("hinge",), ("pull_front", "pull_back"), ("front", "back"))
    assert model.opt.timestep == 0.005 and bodies.frame_skip(body, 0.005) == 2
    raw = mujoco.MjModel.from_xml_path(body["path"])
    _spring_law(model, raw, np.array([300.0, 300.0]))
    errors = [
        (dict(body, actuators=["pull_back"], joints=["nope"]), "^body=mjcf: the model has no joint 'nope'$"),
        (_mjcf(tmp_path, actuators=""), "^body=mjcf: the model has no actuators$"),
        (_mjcf(tmp_path, actuators=MOTORS + '<motor name="direct" joint="hinge"/>'),
         "^body=mjcf: actuator 'direct' pulls no tendon"),
        (_mjcf(tmp_path, extra_joint='<body><joint name="free_spin" type="hinge" range="-1 1"/>'
                                     '<geom size="0.01"/></body>'),
         r"^body=mjcf: no tendon drives joint 'free_spin' \(name the driven ones with body.joints=\[...\]\)$"),
        ({"name": "mjcf"}, r"^body=mjcf needs body.path=FILE"),
        ({"name": "mjcf", "path": str(tmp_path / "absent.xml")}, "^body.path must be an MJCF file; .* does not exist$"),
        ("arm", "^body must be one of leg, myoelbow, motorfinger, myofinger, mjcf, feedback_leg; got 'arm'$"),
    ]
    for bad, message in errors:
        with pytest.raises(ValueError, match=message):
            make_model(body=bad)
    # named parts: a subset of the actuators (and their tendons); the rest get no spring
    one = make_model(body=dict(body, actuators=["pull_back"]), stiffness=300.0)
    np.testing.assert_array_equal(one.tendon_stiffness, [0.0, 300.0])


def test_the_sweep_report_of_another_body_tests_claim_1_and_says_why_claim_2_does_not_apply():
    from test_report import sweep_table  # a sweep built so that both claims hold on the leg

    from tendon_rl import report as rp
    from tendon_rl.report.document import _claims, _context

    df = sweep_table(n_runs=3, ks=[0.0, 4000.0, 20000.0], epochs=2)
    verdicts = {}
    for body in ("leg", "myoelbow"):
        claims = _claims(_context(df, 50, 0.95, 0, {"body": {"name": body}}))
        verdicts[body] = {c.id: (c.verdict, [k.reason for k in c.checks]) for c in claims}
    assert verdicts["leg"]["1"][0] == verdicts["myoelbow"]["1"][0] == rp.HOLDS
    assert verdicts["leg"]["2"] == (rp.HOLDS, ["", ""])
    verdict, reasons = verdicts["myoelbow"]["2"]
    assert verdict == rp.NOT_TESTABLE and len(reasons) == 2
    assert all(r.startswith("not applicable to body=myoelbow: its mid-range (2k-10k N/m) is the leg's") for r in reasons)


def test_a_run_recorded_before_a_numbers_version_is_another_run():
    """A G2P run's identity holds the algorithm's numbers version and, for motorfinger (whose
    targets changed), the body's: runs recorded before either was raised get other ids, so
    they are run again rather than found complete."""
    from helpers import config

    from tendon_rl import algos, identity
    from tendon_rl.train import identity as run_identity
    from tendon_rl.train import run_id

    g2p = algos.registry.get("g2p").numerics
    assert g2p >= 2
    for name in ("myoelbow", "myofinger", "motorfinger"):
        held = run_identity(config("algo=g2p", f"body={name}", "stiffness=500"))
        assert held["numerics"] == g2p
        before = {k: v for k, v in held.items() if k != "numerics"}
        assert identity.digest(before) != identity.digest(held)
    assert run_identity(config("algo=g2p", "body=motorfinger"))["body"]["numerics"] == mjcf_body.NUMERICS["motorfinger"] == 2
    assert "numerics" not in run_identity(config("algo=g2p", "body=myoelbow"))["body"]
    # ids recorded before G2P's numbers version 2 (`train algo=g2p body=B stiffness=500 seed=0`)
    assert run_id(config("algo=g2p", "body=myoelbow", "stiffness=500")) != "air-k500-s0-7ac65d124b"
    assert run_id(config("algo=g2p", "body=myofinger", "stiffness=500")) != "air-k500-s0-8bd8598839"


def test_a_bodys_own_numbers_version_enters_its_runs_identity(monkeypatch):
    """Any body versions its numbers (Body.numerics): from 2 it is in a run's identity, so a
    body from a file (here body=mjcf, as another package's would be) gets new ids when raised."""
    from helpers import ROOT, config

    from tendon_rl.train import identity as run_identity

    cfg = config("algo=g2p", "body=mjcf", f"body.path={ROOT / 'tests' / 'data' / 'two_tendons.xml'}")
    assert "numerics" not in run_identity(cfg)["body"]
    monkeypatch.setattr(mjcf_body, "mjcf", lambda path=None, **f: mjcf_body.from_file("mjcf", path, numerics=3, **f))
    assert run_identity(cfg)["body"]["numerics"] == 3


def test_body_reach_sets_the_range_an_mjcf_bodys_targets_span_and_is_refused_in_one_line_where_wrong(tmp_path):
    """A model's joint ranges may be wider than its tendons can move it (as motorfinger's):
    ``body.reach`` names the range per joint; its targets, in the env as in G2P, follow it,
    and the run is another run. Wrong values are refused before any work, in one line."""
    from helpers import config

    from tendon_rl.errors import ConfigError
    from tendon_rl.train import run_id, validate

    body = dict(_mjcf(tmp_path), reach={"hinge": [-0.2, 0.6]})
    layout = T.Layout.of(make_model(body=body), body)
    np.testing.assert_array_equal(layout.target_range, [[-0.2, 0.6]])
    np.testing.assert_array_equal(layout.joint_range, [[-1.0, 1.0]])
    cyc = T.TASKS["cyclical"].target(None, layout, 0.01)  # 80 % of [-0.2, 0.6] about its centre
    np.testing.assert_allclose([cyc.min(), cyc.max()], [0.2 - 0.32, 0.2 + 0.32], atol=1e-3)
    p2p = T.TASKS["p2p"].target(np.random.default_rng(0), layout, 0.01)
    assert -0.2 <= p2p.min() and p2p.max() <= 0.6
    path = body["path"]
    plain = config("algo=g2p", "body=mjcf", f"body.path={path}")
    reached = config("algo=g2p", "body=mjcf", f"body.path={path}", "body.reach={hinge:[-0.2,0.6]}")
    assert run_id(plain) != run_id(reached)
    from tendon_rl.train import identity as run_identity  # without body.reach, no reach in the identity
    assert "reach" not in run_identity(config("algo=g2p", "body=myoelbow", "stiffness=500"))["body"]
    for override, message in (
            ("body.reach={elbow:[0,1]}", r"^body.reach names 'elbow', not a tracked joint of body=mjcf \(tracked: hinge\)$"),
            ("body.reach={hinge:[0.6,-0.2]}", "^body.reach must be null or a mapping of joint names to"),
            ("body.reach={hinge:[0]}", "^body.reach must be null or a mapping of joint names to")):
        with pytest.raises(ConfigError, match=message):
            validate(config("algo=g2p", "body=mjcf", f"body.path={path}", override))
    with pytest.raises(ConfigError, match="^body.reach is for the other bodies; the leg's targets are the published"):
        validate(config("algo=g2p", "body.reach={hip:[0,1]}"))


def test_every_body_is_a_body_and_the_leg_s_rules_are_its_own():
    """Each body implements the protocol; the core asks it, never its name (the grep of the
    house check: no ``is_leg`` and no comparison with a body's name outside the body modules)."""
    import re
    import subprocess

    from helpers import ROOT

    for name in bodies.names():
        body = bodies.get(name if name != "mjcf" else {"name": "mjcf", "path": str(ROOT / "tests" / "data" / "two_tendons.xml")})
        assert isinstance(body, bodies.Body) and body.name == name
        assert bodies.get(body) is body
        assert "air" in body.variants and body.parts().actuators
    leg = bodies.get("leg")
    assert leg.variants == ("air", "walk", "gantry") and not leg.scales_controls and leg.published
    assert bodies.frame_skip("leg", 0.01) == 1 and bodies.frame_skip("myoelbow", 0.002) == 5
    np.testing.assert_array_equal(leg.cyclical_target(3000, 0.01, None), targets.cyclical(3000))
    grep = subprocess.run(["grep", "-rnE",
                           r'is_leg|(name|body) *[!=]= *"(leg|myoelbow|motorfinger|myofinger|mjcf|feedback_leg)"',
                           "tendon_rl", "--include=*.py"], capture_output=True, text=True, cwd=ROOT).stdout
    outside = [line for line in grep.splitlines()
               if not re.match(r"^tendon_rl/([^:]*/)?((feedback_)?leg[^/:]*|bodies)(/[^:]*)?\.py:", line)]
    assert outside == []


def test_an_unknown_body_or_a_factory_returning_no_body_is_refused_in_one_line(monkeypatch):
    with pytest.raises(ValueError, match="^body must be one of leg, myoelbow, motorfinger, myofinger, mjcf"):
        bodies.get("nobody")
    monkeypatch.setitem(bodies._BUILT_IN, "broken", "builtins:dict")
    with pytest.raises(TypeError, match="^body=broken: its factory returned"):
        bodies.get("broken")
