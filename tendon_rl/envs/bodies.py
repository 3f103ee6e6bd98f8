"""The bodies tendon_rl learns to control: the paper's leg, myo-sim's elbow and fingers, any MJCF.

A :class:`Body` says where its model comes from (the leg is built by
:mod:`tendon_rl.envs.model`; the others are MJCF files, myo-sim's read from the installed
package, never copied) and which of its parts matter: the joints a task tracks, the
actuators an action drives and the tendon each of them pulls, which carries the parallel
elastic element. Parts not named are found from the model (:func:`parts`), and a model
that lacks one is refused in one line ("no tendon drives joint X").

This module only names and checks; building a model (and its springs) is
:func:`tendon_rl.envs.model.make_model`'s.
"""

from __future__ import annotations

import functools
import importlib.resources
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

BODIES = ("leg", "myoelbow", "motorfinger", "myofinger", "mjcf")
DEFAULT = "leg"
# Control period of every body, s: the paper's 100 Hz. The leg's physics steps at it; a
# body whose model steps faster (myo-sim's: 0.002 s) holds each action for several physics
# steps (frame skip 5 there).
CONTROL_DT = 0.01

# myo-sim's models, inside its installed package.
_MYO_SIM = {"myoelbow": "legacy/elbow/myoelbow_1dof6muscles.xml",
            "motorfinger": "legacy/finger/motorfinger_v0.xml",
            "myofinger": "legacy/finger/myofinger_v0.xml"}

# The joint ranges a body's tracking targets span where they are not its joints' ranges:
# what the body reaches. motorfinger's 5-20 N motors pull ~2.5 cm moment arms against the
# parallel springs, so at K = REACH_STIFFNESS its babbling (the published protocol, seed 0)
# keeps IFpip and IFdip within 0.03 rad of rest, and IFadb, IFmcp within a third of their
# ranges: these are the 1st-99th percentiles of its babbled postures, rounded to 0.01 rad
# (tests/test_bodies.py measures them again). A sinusoid over 80 % of the joints' own
# ranges would ask pip and dip for 0.84 rad they cannot reach at that K.
REACH_STIFFNESS = 500.0  # N/m
REACH = {"motorfinger": {"IFadb": (-0.14, 0.24), "IFmcp": (0.06, 0.62), "IFpip": (0.0, 0.01),
                         "IFdip": (0.0, 0.03)}}


@dataclass(frozen=True)
class Body:
    """A body: its name, its MJCF file (None: the leg) and the parts named in config
    (None: found from the model)."""

    name: str = DEFAULT
    path: str | None = None
    joints: tuple[str, ...] | None = None
    tendons: tuple[str, ...] | None = None
    actuators: tuple[str, ...] | None = None
    # The range each named joint's targets span, where it is not REACH's or the joint's own:
    # ((joint, low, high), ...), in rad or m.
    reach: tuple[tuple[str, float, float], ...] | None = None

    @property
    def is_leg(self) -> bool:
        return self.name == "leg"


@dataclass(frozen=True)
class Parts:
    """What a model's body is made of, by name and in order: the tracked joints (each with
    its range), the actuators an action drives and the tendon each pulls (one per actuator)."""

    joints: tuple[str, ...]
    actuators: tuple[str, ...]
    tendons: tuple[str, ...]


# The paper's leg (built by tendon_rl.envs.model): muscle Ti pulls tendon Ti.
LEG = Parts(("hip", "knee"), ("T0", "T1", "T2"), ("T0", "T1", "T2"))


def myo_sim_path(name: str) -> Path:
    """The installed myo-sim file of body ``name``."""
    try:
        root = importlib.resources.files("myo_sim")
    except ModuleNotFoundError:
        raise ValueError(f"body={name} needs the myo-sim package (pip install myo-sim==0.2.3)") from None
    return Path(str(root / "models" / _MYO_SIM[name]))


def _reach(value) -> tuple[tuple[str, float, float], ...] | None:
    """``body.reach``, a mapping joint -> [low, high], as a Body holds it (checked)."""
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


def _names(value, field: str) -> tuple[str, ...] | None:
    if value is None:
        return None
    if isinstance(value, str) or not all(isinstance(v, str) for v in value) or not len(value):
        raise ValueError(f"body.{field} must be null (found from the model) or a non-empty list of names; "
                         f"got {value!r}")
    return tuple(value)


def get(body=DEFAULT) -> Body:
    """The :class:`Body` that ``body`` names: a name of :data:`BODIES`, a Body, or a mapping
    (``body=`` of a config: name, path, joints, tendons, actuators)."""
    if isinstance(body, Body):
        return body
    if isinstance(body, str):
        body = {"name": body}
    try:
        fields = {k: body[k] for k in ("name", "path", "joints", "tendons", "actuators", "reach") if k in body}
    except TypeError:
        raise ValueError(f"body must be one of {', '.join(BODIES)} (or a body config); got {body!r}") from None
    name = fields.get("name", DEFAULT)
    if name not in BODIES:
        raise ValueError(f"body must be one of {', '.join(BODIES)}; got {name!r}")
    path = fields.get("path")
    if name == "mjcf":
        if not path:
            raise ValueError("body=mjcf needs body.path=FILE (an MJCF model with tendons and actuators)")
        if not Path(path).is_file():
            raise ValueError(f"body.path must be an MJCF file; {path!r} does not exist")
        path = str(Path(path).resolve())
    elif path:
        raise ValueError(f"body.path is for body=mjcf; body={name} is {'built in' if name == 'leg' else 'myo-sim`s'}")
    elif name in _MYO_SIM:
        path = str(myo_sim_path(name))
    named = {f: _names(fields.get(f), f) for f in ("joints", "tendons", "actuators")}
    if name == "leg" and any(v is not None for v in named.values()):
        raise ValueError("body.joints, body.tendons and body.actuators are for the MJCF bodies; the leg's are "
                         "hip, knee and T0, T1, T2")
    reach = _reach(fields.get("reach"))
    if name == "leg" and reach is not None:
        raise ValueError("body.reach is for the other bodies; the leg's targets are the published ones")
    return Body(name, path, **named, reach=reach)


def target_range(body, joints, joint_range) -> np.ndarray:
    """The range ``[n, 2]`` each of ``joints`` spans in the tracking targets of ``body``: its
    ``body.reach`` where given, else its :data:`REACH` where it has one, else the joint's
    range (``joint_range``, ``[n, 2]``)."""
    b = get(body)
    reach = REACH.get(b.name, {}) if b.reach is None else {j: (lo, hi) for j, lo, hi in b.reach}
    return np.array([reach.get(j, r) for j, r in zip(joints, np.asarray(joint_range, dtype=np.float64))],
                    dtype=np.float64).reshape(-1, 2)


def name_of(body) -> str:
    return get(body).name


# Poses at which a tendon's moment arm on a joint is looked for: the reference posture
# and points across each joint's range (a moment arm may vanish at one pose).
_PROBES = (0.25, 0.5, 0.75)
_HINGE_SLIDE = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))
_TENDON = int(mujoco.mjtTrn.mjTRN_TENDON)


def tendon_jacobian(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """d length / d q of every tendon, dense ``[ntendon, nv]`` (MuJoCo keeps it sparse)."""
    dense = np.zeros((model.ntendon, model.nv))
    if model.ntendon and model.nv:
        mujoco.mju_sparse2dense(dense, data.ten_J, model.ten_J_rownnz, model.ten_J_rowadr, model.ten_J_colind)
    return dense


def _moment_arms(model: mujoco.MjModel) -> np.ndarray:
    """max |d length / d q| of each tendon on each dof, ``[ntendon, nv]``, over the probe poses."""
    data = mujoco.MjData(model)
    arms = np.zeros((model.ntendon, model.nv))
    poses = [model.qpos0.copy()]
    for f in _PROBES:
        q = model.qpos0.copy()
        for j in range(model.njnt):
            if model.jnt_type[j] in _HINGE_SLIDE and model.jnt_limited[j]:
                lo, hi = model.jnt_range[j]
                q[model.jnt_qposadr[j]] = lo + f * (hi - lo)
        poses.append(q)
    for q in poses:
        data.qpos[:] = q
        mujoco.mj_forward(model, data)
        arms = np.maximum(arms, np.abs(tendon_jacobian(model, data)))
    return arms


def _name(model, kind, i: int) -> str:
    return mujoco.mj_id2name(model, kind, i) or f"#{i}"


def parts(body, model: mujoco.MjModel) -> Parts:
    """The joints, actuators and tendons of ``body`` in ``model``, named in config or found
    from the model, checked: every actuator pulls one tendon of its own, every joint is
    a limited hinge or slide that some actuated tendon drives."""
    b = get(body)
    if b.is_leg:
        return LEG
    p = _parts(b.name, b.joints, b.tendons, b.actuators, model)
    unknown = [j for j, _, _ in b.reach or () if j not in p.joints]
    if unknown:
        raise ValueError(f"body.reach names {', '.join(map(repr, unknown))}, not a tracked joint of body={b.name} "
                         f"(tracked: {', '.join(p.joints)})")
    return p


def _parts(label, joints, tendons, actuators, model) -> Parts:
    A, J, Tn = mujoco.mjtObj.mjOBJ_ACTUATOR, mujoco.mjtObj.mjOBJ_JOINT, mujoco.mjtObj.mjOBJ_TENDON
    if model.nu == 0:
        raise ValueError(f"body={label}: the model has no actuators")
    if model.ntendon == 0:
        raise ValueError(f"body={label}: the model has no tendons")

    def ids(kind, names, what):
        out = []
        for n in names:
            i = mujoco.mj_name2id(model, kind, n)
            if i < 0:
                raise ValueError(f"body={label}: the model has no {what} {n!r}")
            out.append(i)
        return out

    pulled = {}  # tendon id -> actuator ids pulling it
    for a in range(model.nu):
        if model.actuator_trntype[a] == _TENDON:
            pulled.setdefault(int(model.actuator_trnid[a, 0]), []).append(a)
    if actuators is not None:
        act = ids(A, actuators, "actuator")
    elif tendons is not None:
        act = []
        for t in ids(Tn, tendons, "tendon"):
            if t not in pulled:
                raise ValueError(f"body={label}: no actuator pulls tendon {_name(model, Tn, t)!r}")
            act += pulled[t]
    else:
        act = list(range(model.nu))
    ten = []
    for a in act:
        if model.actuator_trntype[a] != _TENDON:
            raise ValueError(f"body={label}: actuator {_name(model, A, a)!r} pulls no tendon (a tendon-driven "
                             "body's actuators act on tendons; name the others out with body.actuators=[...])")
        ten.append(int(model.actuator_trnid[a, 0]))
    if len(set(ten)) != len(ten):
        raise ValueError(f"body={label}: each actuator must pull a tendon of its own; tendon "
                         f"{_name(model, Tn, max(ten, key=ten.count))!r} has several")
    if tendons is not None and [_name(model, Tn, t) for t in ten] != list(tendons):
        raise ValueError(f"body={label}: body.tendons {list(tendons)} are not the tendons the actuators pull "
                         f"({[_name(model, Tn, t) for t in ten]})")
    if joints is not None:
        jnt = ids(J, joints, "joint")
    else:
        jnt = [j for j in range(model.njnt) if model.jnt_type[j] in _HINGE_SLIDE]
        if not jnt:
            raise ValueError(f"body={label}: the model has no hinge or slide joint")
    arms = _moment_arms(model)
    for j in jnt:
        name = _name(model, J, j)
        if model.jnt_type[j] not in _HINGE_SLIDE:
            raise ValueError(f"body={label}: joint {name!r} is not a hinge or slide joint")
        if not model.jnt_limited[j]:
            raise ValueError(f"body={label}: joint {name!r} has no range (limited=false); tracking targets need one")
        if not (arms[ten, model.jnt_dofadr[j]] > 1e-9).any():
            raise ValueError(f"body={label}: no tendon drives joint {name!r}"
                             + ("" if joints is not None else " (name the driven ones with body.joints=[...])"))
    return Parts(tuple(_name(model, J, j) for j in jnt), tuple(_name(model, A, a) for a in act),
                 tuple(_name(model, Tn, t) for t in ten))


def loaded(body: Body) -> mujoco.MjModel:
    """``body``'s MJCF model as its file has it (no springs added)."""
    return _load(body.name, *version(body))


def version(body: Body) -> tuple:
    """What a model of ``body`` is cached by: its file, as it is now (an edited file is read again)."""
    stat = Path(body.path).stat()
    return body.path, stat.st_mtime_ns, stat.st_size


@functools.lru_cache(maxsize=16)
def _load(name: str, path: str, *_) -> mujoco.MjModel:
    try:
        return mujoco.MjModel.from_xml_path(path)
    except ValueError as e:
        raise ValueError(f"body={name}: {path} does not load: {str(e).splitlines()[0]}") from None


def frame_skip(body, timestep: float) -> int:
    """Physics steps per control step of ``body`` at physics ``timestep``: 1 for the leg
    (its control period is its physics step, as published), else CONTROL_DT / timestep."""
    if get(body).is_leg:
        return 1
    n = int(round(CONTROL_DT / timestep))
    if n < 1 or abs(n * timestep - CONTROL_DT) > 1e-9:
        raise ValueError(f"timestep must divide the control period {CONTROL_DT} s of body={name_of(body)}; "
                         f"got {timestep!r}")
    return n
