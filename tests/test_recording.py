"""Rerun recordings of a real simulation of the leg, read back with rerun's own reader."""

import os
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest
from rerun.chunk import RrdReader

from tendon_rl import recording, view
from tendon_rl.envs.model import make_model
from tendon_rl.recording import read_scalars, record_trajectory, summarize

DT = 0.01
STEPS = 300
ENV = {**os.environ, "MUJOCO_GL": "disable", "WANDB_MODE": "disabled"}


def simulate(model, seed=0, steps=STEPS, hold=30):
    """Step the model under piecewise-constant random activations; one row per step."""
    rng = np.random.default_rng(seed)
    data = mujoco.MjData(model)
    out = {k: [] for k in ("qpos", "act", "ten_length", "force")}
    for i in range(steps):
        if i % hold == 0:
            data.ctrl[:] = rng.uniform(0.0, 1.0, 3)
        mujoco.mj_step(model, data)
        out["qpos"].append(data.qpos.copy())
        out["act"].append(data.act.copy())
        out["ten_length"].append(data.ten_length.copy())
        out["force"].append(-data.actuator_force.copy())
    return {k: np.array(v) for k, v in out.items()}


def entities(path):
    return {c.entity_path for c in RrdReader(str(path)).stream()}


def temporal_column(path, entity, component):
    """Rows of one component of an entity on sim_time: (times_s, list of per-row lists)."""
    times, rows = [], []
    for c in RrdReader(str(path)).stream().filter(content=entity, has_timeline="sim_time"):
        batch = c.to_record_batch()
        if component not in batch.schema.names:
            continue
        times.append(batch.column("sim_time").cast("int64").to_numpy() / 1e9)
        rows += [r or [] for r in batch.column(component).to_pylist()]
    t = np.concatenate(times)
    order = np.argsort(t, kind="stable")
    return t[order], [rows[i] for i in order]


@pytest.fixture(scope="module")
def air_run(tmp_path_factory):
    model = make_model("air")
    sim = simulate(model)
    target = np.stack([0.3 * np.sin(np.arange(STEPS) * DT), -0.7 + 0.2 * np.cos(np.arange(STEPS) * DT)], 1)
    d = tmp_path_factory.mktemp("air_run")
    path = record_trajectory(
        d / "rollout.rrd", model, sim["qpos"], dt=DT, activation=sim["act"], tendon_length=sim["ten_length"],
        tendon_force=sim["force"], target=target, name="test_air",
        extra_scalars={"reward": -np.sum((sim["qpos"] - target) ** 2, 1), "pair": sim["qpos"][:, :2]},
    )
    return model, sim, target, path


@pytest.fixture(scope="module")
def walk_run(tmp_path_factory):
    model = make_model("walk")
    sim = simulate(model, seed=3)
    d = tmp_path_factory.mktemp("walk_run")
    path = record_trajectory(d / "walk.rrd", model, sim["qpos"], dt=DT, activation=sim["act"], contacts=True,
                             extra_scalars={"chassis_x": sim["qpos"][:, 0]})
    return model, sim, path


def test_series_read_back_at_their_times(air_run):
    model, sim, target, path = air_run
    assert path.is_file() and path.suffix == ".rrd"
    t_expected = np.arange(STEPS) * DT
    hip, knee = (model.jnt_qposadr[model.joint(j).id] for j in ("hip", "knee"))

    t, v = read_scalars(path, "joints/hip/achieved")
    np.testing.assert_allclose(t, t_expected, rtol=0, atol=1e-9)
    np.testing.assert_allclose(v, sim["qpos"][:, hip], rtol=1e-6, atol=1e-7)
    t, v = read_scalars(path, "joints/knee/achieved")
    np.testing.assert_allclose(v, sim["qpos"][:, knee], rtol=1e-6, atol=1e-7)
    t, v = read_scalars(path, "/joints/hip/target")
    np.testing.assert_allclose(t, t_expected, rtol=0, atol=1e-9)
    np.testing.assert_allclose(v, target[:, 0], rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(read_scalars(path, "joints/knee/target")[1], target[:, 1], rtol=1e-6, atol=1e-7)
    for k, tendon in enumerate(("T0", "T1", "T2")):
        np.testing.assert_allclose(read_scalars(path, f"muscles/activation/{tendon}")[1], sim["act"][:, k],
                                   rtol=1e-6, atol=1e-7)
        np.testing.assert_allclose(read_scalars(path, f"tendons/length/{tendon}")[1], sim["ten_length"][:, k],
                                   rtol=1e-6, atol=1e-7)
        np.testing.assert_allclose(read_scalars(path, f"tendons/force/{tendon}")[1], sim["force"][:, k],
                                   rtol=1e-6, atol=1e-4)
    assert np.ptp(sim["act"][:, 1]) > 0.1  # the activations really vary

    t, v = read_scalars(path, "scalars/reward")
    assert v.shape == (STEPS,)
    t, v = read_scalars(path, "scalars/pair")
    np.testing.assert_allclose(v, sim["qpos"][:, :2], rtol=1e-6, atol=1e-7)
    with pytest.raises(KeyError, match="nope"):
        read_scalars(path, "joints/nope")


def test_scene_entities_and_no_leftovers(air_run):
    model, sim, target, path = air_run
    ents = entities(path)
    for e in ("/world/thigh", "/world/shank", "/world/chassis", "/world/thigh/thigh", "/world/shank/shank",
              "/world/thigh/hip_pulley", "/world/shank/knee_pulley", "/world/chassis/chassis", "/world/floor",
              "/world/tendons"):
        assert e in ents, e
    assert "/world/contacts" not in ents  # contacts=False
    # The leg's series are those it always had: no controls, no other body's names.
    series = {e for e in ents if not e.startswith(("/world", "/__"))}
    assert series == {"/joints/hip/achieved", "/joints/hip/target", "/joints/knee/achieved", "/joints/knee/target",
                      *(f"/{g}/{t}" for g in ("muscles/activation", "tendons/length", "tendons/force")
                        for t in ("T0", "T1", "T2")), "/scalars/reward", "/scalars/pair"}
    assert sorted(p.name for p in path.parent.iterdir()) == ["rollout.rrd"]  # no .tmp left behind
    info = summarize(path)
    assert info["application_id"] == "test_air"
    assert info["time_range"] == pytest.approx((0.0, (STEPS - 1) * DT))
    assert len(RrdReader(str(path)).store()) > 0  # the footer/manifest was written


def test_transforms_follow_the_kinematics(walk_run):
    model, sim, path = walk_run
    data = mujoco.MjData(model)
    xpos, xquat = [], []
    for q in sim["qpos"]:
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        xpos.append(data.xpos[model.body("shank").id].copy())
        xquat.append(data.xquat[model.body("shank").id].copy())
    t, rows = temporal_column(path, "/world/shank", "Transform3D:translation")
    np.testing.assert_allclose(t, np.arange(STEPS) * DT, atol=1e-9)
    np.testing.assert_allclose(np.concatenate(rows), np.array(xpos), atol=1e-5)
    _, rows = temporal_column(path, "/world/shank", "Transform3D:quaternion")
    np.testing.assert_allclose(np.concatenate(rows), np.array(xquat)[:, [1, 2, 3, 0]], atol=1e-5)  # xyzw
    # The chassis slides in walk: its transform is per sample too.
    _, rows = temporal_column(path, "/world/chassis", "Transform3D:translation")
    np.testing.assert_allclose(np.concatenate(rows)[:, 0], sim["qpos"][:, 0], atol=1e-5)
    # Tendon paths: three strips per sample, starting at the muscles' origin sites.
    _, rows = temporal_column(path, "/world/tendons", "LineStrips3D:strips")
    assert len(rows) == STEPS
    data.qpos[:] = sim["qpos"][-1]
    mujoco.mj_fwdPosition(model, data)
    strips = [np.array(s) for s in rows[-1]]
    assert len(strips) == 3 and all(len(r) == 3 for r in rows)
    for k, site in enumerate(("M0", "M1", "M2")):
        np.testing.assert_allclose(strips[k][0], data.site(site).xpos, atol=1e-5)


def test_contacts_per_sample(walk_run):
    model, sim, path = walk_run
    assert "/world/contacts" in entities(path)
    data = mujoco.MjData(model)
    expected, lengths = [], []
    for q in sim["qpos"]:
        data.qpos[:] = q
        mujoco.mj_fwdPosition(model, data)
        expected.append(int((data.contact.dist[: data.ncon] <= 0).sum()))
        lengths.append(data.ten_length.copy())
    lengths = np.array(lengths)
    t, rows = temporal_column(path, "/world/contacts", "Points3D:positions")
    assert len(rows) == STEPS
    counts = [len(r) for r in rows]
    rows = [np.array(r, dtype=float).reshape(-1, 3) for r in rows]
    assert counts == expected
    assert sum(counts) > 0, "the walk simulation should touch the floor"
    touching = np.concatenate([r for r in rows if len(r)])
    np.testing.assert_allclose(touching[:, 2], -0.5, atol=0.02)  # on the floor
    # Without tendon_length, the lengths are the replay's: those of each sample's qpos.
    # (After mj_step, data.ten_length is still that of the state before the step.)
    for k, tendon in enumerate(("T0", "T1", "T2")):
        np.testing.assert_allclose(read_scalars(path, f"tendons/length/{tendon}")[1], lengths[:, k], rtol=1e-6,
                                   atol=1e-7)
    np.testing.assert_allclose(lengths[:-1], sim["ten_length"][1:], atol=1e-9)
    np.testing.assert_allclose(read_scalars(path, "scalars/chassis_x")[1], sim["qpos"][:, 0], rtol=1e-6, atol=1e-7)


def test_bad_input_and_failed_write_leave_nothing(tmp_path, monkeypatch):
    model = make_model("air")
    qpos = np.tile(model.qpos0, (10, 1))
    with pytest.raises(ValueError, match="qpos"):
        record_trajectory(tmp_path / "a.rrd", model, qpos[:, :1], dt=DT)
    with pytest.raises(ValueError, match="activation"):
        record_trajectory(tmp_path / "a.rrd", model, qpos, dt=DT, activation=np.zeros((9, 3)))
    with pytest.raises(ValueError, match="dt"):
        record_trajectory(tmp_path / "a.rrd", model, qpos, dt=0.0)

    def boom(*args, **kwargs):
        raise RuntimeError("boom")

    monkeypatch.setattr(recording, "_log_scene", boom)
    with pytest.raises(RuntimeError, match="boom"):
        record_trajectory(tmp_path / "a.rrd", model, qpos, dt=DT)
    assert list(tmp_path.iterdir()) == []


def run_view(*args):
    return subprocess.run([sys.executable, "-m", "tendon_rl.view", *map(str, args)], capture_output=True,
                          text=True, env=ENV, timeout=120)


def test_view_print_lists_entities(air_run):
    path = air_run[3]
    r = run_view(path.parent, "--print")
    assert r.returncode == 0, r.stderr
    assert str(path) in r.stdout
    for e in ("/joints/hip/achieved", "/muscles/activation/T1", "/world/thigh", "/world/tendons"):
        assert e in r.stdout
    assert "0.000..2.990 s" in r.stdout


@pytest.mark.parametrize("kind", ["missing", "empty"])
def test_view_errors_name_the_path(tmp_path, kind):
    target = Path("/does/not/exist") if kind == "missing" else tmp_path
    (tmp_path / ".x.rrd.123.tmp").write_text("")  # unfinished recordings do not count
    r = run_view(target)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and str(target) in lines[0], r.stderr


def test_view_runs_the_rerun_viewer_on_the_files(air_run, walk_run, tmp_path, monkeypatch):
    run_dir = tmp_path / "run"
    (run_dir / "eval").mkdir(parents=True)
    a, b = run_dir / "a.rrd", run_dir / "eval" / "b.rrd"
    a.write_bytes(air_run[3].read_bytes())
    b.write_bytes(walk_run[2].read_bytes())
    (run_dir / ".a.rrd.0.tmp").write_text("")
    calls = []
    monkeypatch.setattr(view.subprocess, "call", lambda cmd: calls.append(cmd) or 0)
    monkeypatch.setenv("DISPLAY", ":0")  # as at a desktop (the viewer is not really started)
    assert view.main([str(run_dir)]) == 0
    (cmd,) = calls
    assert cmd[:-2] == view.viewer_command()
    assert Path(cmd[0]).is_file()  # the rerun executable of this environment
    assert cmd[-2:] == [str(a), str(b)]
    assert view.find_recordings(a) == [a]
    calls.clear()
    assert view.main([str(b)]) == 0 and calls[0][-1] == str(b)


def test_view_without_a_display_points_to_print(air_run):
    run_dir = air_run[3].parent
    env = {k: v for k, v in ENV.items() if k not in view.DISPLAY_VARIABLES}
    r = subprocess.run([sys.executable, "-m", "tendon_rl.view", str(run_dir)], capture_output=True, text=True,
                       env=env, timeout=120)
    assert r.returncode == 1 and r.stdout == ""
    (line,) = r.stderr.strip().splitlines()  # one line, no traceback, no viewer backtrace
    assert line.startswith("tendon_rl.view: error: no display to open the rerun viewer on")
    assert line.endswith(f"python -m tendon_rl.view {run_dir} --print")


def test_another_body_is_recorded_under_its_own_names(tmp_path):
    """myo-sim's elbow: its joint, six muscles and their tendons name the series, and each
    series reads back as simulated (tendon lengths from the qpos replay)."""
    from tendon_rl.envs import bodies

    model = make_model(body="myoelbow", stiffness=500)
    parts = bodies.parts("myoelbow", model)
    rng = np.random.default_rng(0)
    data = mujoco.MjData(model)
    rows = {k: [] for k in ("qpos", "act", "ctrl", "length")}
    for i in range(60):
        if i % 20 == 0:
            data.ctrl[:] = rng.uniform(0.0, 1.0, model.nu)
        for _ in range(5):
            mujoco.mj_step(model, data)
        rows["qpos"].append(data.qpos.copy())
        rows["act"].append(data.act.copy())
        rows["ctrl"].append(data.ctrl.copy())
    sim = {k: np.array(v) for k, v in rows.items() if v}
    for q in sim["qpos"]:  # a tendon's length at each recorded pose
        data.qpos[:] = q
        mujoco.mj_fwdPosition(model, data)
        rows["length"].append(data.ten_length.copy())
    length = np.array(rows["length"])
    target = np.linspace(0.5, 1.5, 60)[:, None]
    d = tmp_path
    path = record_trajectory(Path(d) / "elbow.rrd", model, sim["qpos"], dt=DT, body="myoelbow",
                             activation=sim["act"], control=sim["ctrl"], target=target)
    ents = set(summarize(path)["entities"])
    assert {"/joints/r_elbow_flex/achieved", "/joints/r_elbow_flex/target", "/world/tendons"} <= ents
    assert not any(e.startswith("/joints/hip") for e in ents)
    np.testing.assert_allclose(read_scalars(path, "joints/r_elbow_flex/achieved")[1], sim["qpos"][:, 0],
                               rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(read_scalars(path, "joints/r_elbow_flex/target")[1], target[:, 0], rtol=1e-6)
    assert parts.actuators == ("TRIlong", "TRIlat", "TRImed", "BIClong", "BICshort", "BRA")
    for k, (actuator, tendon) in enumerate(zip(parts.actuators, parts.tendons)):
        np.testing.assert_allclose(read_scalars(path, f"muscles/activation/{actuator}")[1], sim["act"][:, k],
                                   rtol=1e-6, atol=1e-7)
        np.testing.assert_allclose(read_scalars(path, f"actuators/control/{actuator}")[1], sim["ctrl"][:, k],
                                   rtol=1e-6, atol=1e-7)
        np.testing.assert_allclose(read_scalars(path, f"tendons/length/{tendon}")[1],
                                   length[:, model.tendon(tendon).id], rtol=1e-6, atol=1e-7)
    assert np.ptp(sim["qpos"][:, 0]) > 0.05  # the elbow really moved
    with pytest.raises(ValueError, match=r"activation must have shape \[60, 6\]"):
        record_trajectory(Path(d) / "x.rrd", model, sim["qpos"], dt=DT, body="myoelbow", activation=sim["act"][:, :3])
    with pytest.raises(ValueError, match=r"target must have shape \[60, 1\]"):
        record_trajectory(Path(d) / "x.rrd", model, sim["qpos"], dt=DT, body="myoelbow",
                          target=np.zeros((60, 2)))
    assert sorted(p.name for p in Path(d).iterdir()) == ["elbow.rrd"]
