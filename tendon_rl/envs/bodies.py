"""The bodies tendon_rl learns to control, and what a body is: the :class:`Body` protocol.

A body brings its model (with the springs applied), the parts that matter (the joints a
task tracks, the actuators an action drives and the tendon each pulls, which carries
the parallel elastic element), its control ranges, what its tracking targets span, its
control period, and the version of its numbers. The simulation core, the tasks and the
algorithms ask it and test no body's name.

Bodies are found by name (``body=NAME``): tendon_rl's own (the paper's leg,
:class:`tendon_rl.envs.leg.Leg`; myo-sim's elbow and fingers and any MJCF file,
:class:`tendon_rl.envs.mjcf_body.MjcfBody`; the leg of the kinematic-feedback study,
:class:`tendon_rl.envs.feedback_leg.FeedbackLeg`) and those another package names in the
``tendon_rl.bodies`` entry-point group. Each name leads to a factory, given as
``"module:function"`` and imported only when that body is asked for: it takes the body
config's fields (``path``, ``joints``, ``tendons``, ``actuators``, ``reach``; None where
not given) and returns the :class:`Body`, or raises :class:`ValueError` in one line.
"""

from __future__ import annotations

import importlib
from collections.abc import Mapping
from dataclasses import dataclass
from importlib.metadata import entry_points
from typing import Protocol, runtime_checkable

import mujoco
import numpy as np

DEFAULT = "leg"
ENTRY_POINTS = "tendon_rl.bodies"  # the entry-point group of other packages' bodies: name = "module:factory"
# The body config's fields a factory takes, besides the name.
FIELDS = ("path", "joints", "tendons", "actuators", "reach")
# Control period of every body but the leg, s: the paper's 100 Hz. A body whose model
# steps faster (myo-sim's: 0.002 s) holds each action for several physics steps.
CONTROL_DT = 0.01

# tendon_rl's own bodies, as another package's would be named (imported on first use).
_BUILT_IN = {"leg": "tendon_rl.envs.leg:make", "myoelbow": "tendon_rl.envs.mjcf_body:myoelbow",
             "motorfinger": "tendon_rl.envs.mjcf_body:motorfinger", "myofinger": "tendon_rl.envs.mjcf_body:myofinger",
             "mjcf": "tendon_rl.envs.mjcf_body:mjcf", "feedback_leg": "tendon_rl.envs.feedback_leg:make"}
# The model options (``model.*``) whose default a built-in body's config group sets, where
# its own is not the leg's: the feedback study's leg has no tendon damper.
MODEL_DEFAULTS = {"feedback_leg": {"tendon_damping": 0.0}}


@dataclass(frozen=True)
class Parts:
    """What a model's body is made of, by name and in order: the tracked joints (each with
    its range), the actuators an action drives and the tendon each pulls (one per actuator)."""

    joints: tuple[str, ...]
    actuators: tuple[str, ...]
    tendons: tuple[str, ...]


@runtime_checkable
class Body(Protocol):
    """What a body brings. Implementations are frozen (hashable, picklable) values: a run's
    env, model cache and copies hold the body itself.

    ``numerics`` is the version of its numbers: raised when a fix changes what the same
    config computes on it, so that a run recorded before is run again, not found complete
    (1: as first recorded; in a run's identity from 2, :mod:`tendon_rl.identity`).
    ``variants``: the model variants it has (``air``, and the leg's ``walk`` and ``gantry``):
    a task runs on the bodies that have its variant. ``scales_controls``: whether its
    controls are scaled from each actuator's control range to [0, 1] and back where an
    algorithm works in [0, 1] (G2P's map, babbling and random activations draw within the
    ranges), and logged apart from the activations; False: the controls are muscle
    activations in [0, 1], used and recorded as they are. ``policy_sees_target``: whether a
    policy's observation (SAC's) holds the tracking target (the leg's, as first recorded,
    does not). ``published``: whether it is the paper's body, on which the published protocols
    other than the stiffness sweep (adaptation, locomotion, elasticity) are defined. ``camera``: the camera a
    rendering uses (a name, or -1: MuJoCo's free camera). Optional, not part of the protocol:
    ``feedback_gains``, ``((P...), (I...))`` per tracked joint, the published gains of
    closed-loop G2P on it (:mod:`tendon_rl.algos.g2p.feedback`; a body without them needs
    them given).
    """

    name: str
    numerics: int
    variants: tuple[str, ...]
    scales_controls: bool
    policy_sees_target: bool
    published: bool
    camera: str | int

    def model(self, variant: str = "air", stiffness=0.0, **options) -> mujoco.MjModel:
        """Its MuJoCo model of ``variant``, with the parallel springs of ``stiffness`` (one
        K for every actuated tendon, or one each) and the model options of
        :func:`make_model` applied (an option not given: its own default)."""
        ...

    def xml(self, variant: str = "air", stiffness=0.0, **options) -> str | None:
        """The MJCF text :meth:`model` compiles, where there is one (dm_control's Physics is
        built from it); None: the model is built otherwise (from a spec) and used as it is."""
        ...

    def parts(self, model: mujoco.MjModel | None = None) -> Parts:
        """Its tracked joints, actuators and their tendons in ``model`` (one of its own;
        None: its model as its file has it), checked: a missing part is one line."""
        ...

    def target_range(self, joints: tuple[str, ...], joint_range: np.ndarray) -> np.ndarray:
        """The range ``[n, 2]`` each of ``joints`` (its tracked ones) spans in its tracking
        targets, given the joints' own ranges ``[n, 2]``."""
        ...

    def cyclical_target(self, samples: int, dt: float, target_range: np.ndarray) -> np.ndarray:
        """Its cyclical target ``[samples, n]``, sampled every ``dt`` s, within ``target_range``."""
        ...

    def control_dt(self, timestep: float) -> float:
        """Its control period, s, on physics of ``timestep`` s (a multiple of it)."""
        ...

    def chassis(self, model: mujoco.MjModel) -> np.ndarray:
        """qpos (= qvel) indices of what carries it (the leg's rootx, rootz), possibly none."""
        ...

    def series(self, model: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray]:
        """qpos indices of its series tendons' stretches (sliders) and their stiffness, N/m
        (possibly none)."""
        ...


def check_names(value, field: str) -> tuple[str, ...] | None:
    """``body.<field>`` (joints, tendons, actuators) as a body holds it: None or names."""
    if value is None:
        return None
    if isinstance(value, str) or not all(isinstance(v, str) for v in value) or not len(value):
        raise ValueError(f"body.{field} must be null (found from the model) or a non-empty list of names; "
                         f"got {value!r}")
    return tuple(value)


def check_reach(value) -> tuple[tuple[str, float, float], ...] | None:
    """``body.reach``, a mapping joint -> [low, high], as a body holds it: ((joint, low, high), ...)."""
    if value is None:
        return None
    rule = "body.reach must be null or a mapping of joint names to [low, high] with low < high"
    try:
        items = [(str(j), *map(float, r)) for j, r in dict(value).items()]
    except (TypeError, ValueError):
        raise ValueError(f"{rule}; got {value!r}") from None
    if not items or any(len(t) != 3 or not (np.isfinite(t[1:]).all() and t[1] < t[2]) for t in items):
        raise ValueError(f"{rule}; got {value!r}")
    return tuple(items)


def refuse_mjcf_fields(body: str, parts: str, reach_words: str, path=None, joints=None, tendons=None,
                       actuators=None, reach=None) -> None:
    """A built-in body's check of its body config: the MJCF bodies' fields are refused in one
    line naming them, with ``parts`` (what the body's are) and ``reach_words`` (why no reach)."""
    if path:
        raise ValueError(f"body.path is for body=mjcf; body={body} is built in")
    named = {f: check_names(v, f) for f, v in (("joints", joints), ("tendons", tendons), ("actuators", actuators))}
    if any(v is not None for v in named.values()):
        raise ValueError(f"body.joints, body.tendons and body.actuators are for the MJCF bodies; {parts}")
    if check_reach(reach) is not None:
        raise ValueError(f"body.reach is for {reach_words}")


def qpos_addresses(model: mujoco.MjModel, names) -> np.ndarray:
    """qpos addresses of those of the joints ``names`` that ``model`` has, in their order."""
    return np.array([model.jnt_qposadr[model.joint(j).id] for j in names
                     if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j) >= 0], dtype=int)


def names() -> tuple[str, ...]:
    """Every body ``body=NAME`` may name: tendon_rl's own, then other packages' (sorted)."""
    return (*_BUILT_IN, *sorted(_plugins().keys() - _BUILT_IN.keys()))


def _plugins() -> dict[str, str]:
    return {ep.name: ep.value for ep in entry_points(group=ENTRY_POINTS)}


def _factory(name: str):
    where = _BUILT_IN.get(name) or _plugins().get(name)
    if where is None:
        raise ValueError(f"body must be one of {', '.join(names())}; got {name!r}")
    module, _, attr = where.partition(":")
    return getattr(importlib.import_module(module), attr)


def get(body=DEFAULT) -> Body:
    """The :class:`Body` that ``body`` names: a name of :func:`names`, a Body, or a mapping
    (``body=`` of a config: name and the factory's fields, :data:`FIELDS`)."""
    if isinstance(body, Body):
        return body
    if isinstance(body, str):
        body = {"name": body}
    if not isinstance(body, Mapping) and not hasattr(body, "keys"):
        raise ValueError(f"body must be one of {', '.join(names())} (or a body config); got {body!r}")
    name = body.get("name", DEFAULT)
    if not isinstance(name, str):
        raise ValueError(f"body must be one of {', '.join(names())}; got {name!r}")
    made = _factory(name)(**{k: body.get(k) for k in FIELDS})
    if not isinstance(made, Body):
        raise TypeError(f"body={name}: its factory returned {made!r}, not a tendon_rl.envs.bodies.Body")
    return made


def name_of(body) -> str:
    return get(body).name


def parts(body, model: mujoco.MjModel | None = None) -> Parts:
    """The joints, actuators and tendons of ``body`` in ``model`` (see :meth:`Body.parts`)."""
    return get(body).parts(model)


def target_range(body, joints, joint_range) -> np.ndarray:
    """The range ``[n, 2]`` each of ``joints`` spans in the tracking targets of ``body``."""
    return get(body).target_range(tuple(joints), np.asarray(joint_range, dtype=np.float64))


def frame_skip(body, timestep: float) -> int:
    """Physics steps per control step of ``body`` at physics ``timestep``: its control
    period (:meth:`Body.control_dt`) over the timestep, which must divide it."""
    b = get(body)
    dt = b.control_dt(timestep)
    n = int(round(dt / timestep))
    if n < 1 or abs(n * timestep - dt) > 1e-9:
        raise ValueError(f"timestep must divide the control period {dt} s of body={b.name}; got {timestep!r}")
    return n

