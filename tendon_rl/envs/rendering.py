"""Whether MuJoCo can render in this process, asked before any GL context is made.

The gymnasium and dm_control interfaces render through dm_control, which picks its
OpenGL backend from ``MUJOCO_GL`` when it is first imported (unset: GLFW if it imports,
then EGL, then OSMesa). Without a usable one, MuJoCo's ``mjr_makeContext`` raises a
``FatalError``, and a second attempt in the same process aborts it (libc++:
"recursive initialization", exit 134): so :func:`check_gl` decides first, and a failure
is remembered, so that no later attempt reaches MuJoCo again.
"""

from __future__ import annotations

import os
import warnings

HOW = ("set MUJOCO_GL=egl (headless: a GPU's or Mesa's EGL) in the environment before Python starts, "
       "or run where a display is (MUJOCO_GL=glfw)")

_failed: str | None = None  # why a GL context could not be made in this process


class RenderingUnavailable(RuntimeError):
    """No OpenGL backend can render here; the message says what to set."""


def _problem() -> str | None:
    """Why dm_control's backend cannot make a context here, or None if it can."""
    from dm_control import _render  # reads MUJOCO_GL (at its first import)
    from dm_control._render import constants

    setting = os.environ.get(constants.MUJOCO_GL)
    shown = "unset" if setting is None else f"{setting!r}"
    if _render.BACKEND is None:
        return f"MUJOCO_GL is {shown} and no OpenGL backend (glfw, egl, osmesa) could be loaded"
    if _render.BACKEND in constants.NO_RENDERER:
        return f"MUJOCO_GL is {shown}, which disables rendering"
    if _render.BACKEND in constants.GLFW:
        import glfw

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # pyglfw reports a failed init as a warning
            ok = glfw.init()
        if not ok:
            display = os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
            where = f"the display {display!r} cannot be opened" if display else "there is no display (DISPLAY unset)"
            return f"MUJOCO_GL is {shown}, so GLFW would render, but {where}"
    return None


def check_gl() -> None:
    """Raise :class:`RenderingUnavailable` unless MuJoCo can render in this process."""
    problem = _failed or _problem()
    if problem:
        raise RenderingUnavailable(f"cannot render: {problem}; {HOW}")


def failed(error: BaseException) -> RenderingUnavailable:
    """Remember that making a GL context failed with ``error``; the error to raise."""
    global _failed
    _failed = f"making an OpenGL context failed ({str(error).splitlines()[0] if str(error) else type(error).__name__})"
    return RenderingUnavailable(f"cannot render: {_failed}; {HOW}")
