"""Rendering: the chassis-tracking camera of every variant (and that it changes no
dynamics), rgb_array frames under EGL, and a Python error, never an abort, without a
GL backend. dm_control picks its GL backend when first imported, so every rendering
case runs in a fresh interpreter with its own MUJOCO_GL."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import mujoco
import numpy as np
import pytest

from tendon_rl.envs.model import CAMERA, VARIANTS, make_model, model_xml

ROOT = Path(__file__).resolve().parents[1]


def python(code: str, **env_changes):
    """Run ``code`` in a fresh interpreter with the environment changed (None: unset)."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    for k, v in env_changes.items():
        env.pop(k, None) if v is None else env.__setitem__(k, v)
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True,
                          env=env, cwd=ROOT, timeout=300)


def rollout(model: mujoco.MjModel, steps: int = 400) -> np.ndarray:
    """qpos, qvel, act, tendon lengths and forces after each step, from a noised start
    under random activations (the chassis moves on the sliders)."""
    rng = np.random.default_rng(0)
    d = mujoco.MjData(model)
    d.qpos[:] = model.qpos0 + rng.uniform(-0.1, 0.1, model.nq)
    out = []
    for _ in range(steps):
        d.ctrl[:] = rng.random(model.nu)
        mujoco.mj_step(model, d)
        out.append(np.concatenate([d.qpos, d.qvel, d.act, d.ten_length, d.actuator_force]))
    return np.array(out)


@pytest.mark.parametrize("variant", VARIANTS)
def test_every_variant_has_a_camera_that_tracks_the_chassis(variant):
    m = make_model(variant, 5000)
    cam = m.camera(CAMERA)
    assert m.ncam == 1 and cam.mode[0] == mujoco.mjtCamLight.mjCAMLIGHT_TRACKCOM
    assert m.body(cam.bodyid[0]).name == "chassis"
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    com = d.subtree_com[cam.bodyid[0]].copy()
    offset, mat = d.cam_xpos[cam.id] - com, d.cam_xmat[cam.id].copy()
    # Side-on: 4 m to the side, looking along +y at the leg's plane (x-z).
    assert offset[1] == pytest.approx(-4.0)
    np.testing.assert_allclose(-mat.reshape(3, 3)[:, 2], [0, 1, 0], atol=1e-12)
    # It follows the leg's centre of mass (the leg swung, the chassis 1 m forward),
    # keeping its orientation.
    d.qpos[m.joint("hip").qposadr[0]] += 0.8
    if variant != "air":
        d.qpos[m.joint("rootx").qposadr[0]] += 1.0
    mujoco.mj_forward(m, d)
    moved = d.subtree_com[cam.bodyid[0]] - com
    assert abs(moved[0]) > 0.05  # it did move
    np.testing.assert_allclose(d.cam_xpos[cam.id] - d.subtree_com[cam.bodyid[0]], offset, atol=1e-12)
    np.testing.assert_array_equal(d.cam_xmat[cam.id], mat)


@pytest.mark.parametrize("variant", VARIANTS)
def test_the_camera_changes_no_trajectory(variant):
    xml = model_xml(variant, 5000)
    without = re.sub(r"<camera [^>]*/>\n", "", xml)
    assert without != xml
    plain = mujoco.MjModel.from_xml_string(without)
    assert plain.ncam == 0
    with_camera, without_camera = rollout(mujoco.MjModel.from_xml_string(xml)), rollout(plain)
    assert np.ptp(with_camera[:, 0]) > 0.01  # something moved
    np.testing.assert_array_equal(with_camera, without_camera)


EGL_PROBE = "import mujoco.egl; c = mujoco.egl.GLContext(8, 8); c.make_current(); c.free()"


def test_rgb_array_frames_under_egl(tmp_path):
    probe = python(EGL_PROBE, MUJOCO_GL="egl", PYOPENGL_PLATFORM="egl")
    if probe.returncode != 0:
        pytest.skip(f"no EGL here to render with: {(probe.stderr.strip().splitlines() or ['?'])[-1]}")
    r = python(f"""
        import gymnasium, numpy as np, tendon_rl
        from tendon_rl.envs import domain
        for name, env_id in (("air", "tendon_rl/TendonLegCyclical-v0"), ("gantry", "tendon_rl/TendonLegLocomotion-v0")):
            env = gymnasium.make(env_id, stiffness=5000, render_mode="rgb_array")
            env.reset(seed=0)
            first = env.render()
            for _ in range(40):
                env.step(np.array([1.0, 0.0, 1.0], np.float32))
            np.save(r"{tmp_path}/" + name + "_0.npy", first)
            np.save(r"{tmp_path}/" + name + "_1.npy", env.render())
            # dm_control's physics.render of the same state, with the camera's name
            np.save(r"{tmp_path}/" + name + "_dm.npy", env.unwrapped.physics.render(480, 640, camera_id="track"))
            env.close()
        """, MUJOCO_GL="egl")
    assert r.returncode == 0, r.stderr
    for name in ("air", "gantry"):
        first, moved, dm = (np.load(tmp_path / f"{name}_{s}.npy") for s in ("0", "1", "dm"))
        assert first.shape == (480, 640, 3) and first.dtype == np.uint8
        # Not blank: the leg's orange segments are in the frame, and the image has contrast.
        orange = (first[..., 0] > 120) & (first[..., 0] > first[..., 2] + 60)
        assert orange.mean() > 0.002 and first.std() > 20, name
        # The leg moved, so the frame changed; the same state renders the same frame.
        assert (np.abs(moved.astype(int) - first).max(axis=2) > 30).mean() > 0.002, name
        np.testing.assert_array_equal(dm, moved)


FAIL = """
    import gymnasium, tendon_rl
    env = gymnasium.make("tendon_rl/TendonLegCyclical-v0", render_mode="rgb_array")
"""
RETRY = """
    from tendon_rl.envs import domain
    env = domain.load("cyclical", 5000)
    env.reset()
    for _ in range(3):  # before the fix, the second try aborted the process (exit 134)
        try:
            env.physics.render(64, 64, camera_id="track")
        except RuntimeError as e:
            print(type(e).__name__, e)
    print("still here")
"""


@pytest.mark.parametrize("setting", [
    dict(MUJOCO_GL=None, DISPLAY=None, WAYLAND_DISPLAY=None),  # GLFW is picked, with no display
    dict(MUJOCO_GL=None, DISPLAY=":4242", WAYLAND_DISPLAY=None),  # a display that is not there
    dict(MUJOCO_GL="disable"),
], ids=["unset-no-display", "unset-bad-display", "disable"])
def test_without_a_gl_backend_a_python_error_says_what_to_set(setting):
    r = python(FAIL, **setting)
    assert r.returncode == 1, (r.returncode, r.stderr)
    last = r.stderr.strip().splitlines()[-1]
    assert last.startswith("tendon_rl.envs.rendering.RenderingUnavailable: cannot render: MUJOCO_GL is ")
    assert "set MUJOCO_GL=egl" in last
    r = python(RETRY, **setting)
    assert r.returncode == 0, (r.returncode, r.stderr)
    lines = r.stdout.strip().splitlines()
    assert lines[-1] == "still here" and len(lines) == 4
    assert all(line.startswith("RenderingUnavailable cannot render: MUJOCO_GL is ") and "MUJOCO_GL=egl" in line
               for line in lines[:3])
