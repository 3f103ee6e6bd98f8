"""Bodies from MJCF files as :class:`~tendon_rl.envs.bodies.Body`: myo-sim's elbow and
fingers (read from the installed package, never copied), ``body=mjcf body.path=FILE``, and
any other package's body built on a file (:func:`from_file`).

Parts not named are found from the model (:meth:`MjcfBody.parts`), and a model that lacks
one is refused in one line ("no tendon drives joint X"). The model gets the leg's elastic
options on each actuated tendon (MjSpec edits: the parallel spring and damper, rest
length = the tendon's length at the reference posture qpos0). It has one variant (in the
air), steps at its own timestep and holds each action for
:data:`~tendon_rl.envs.bodies.CONTROL_DT` (frame skip 5 at myo-sim's 0.002 s).
"""

from __future__ import annotations

import copy
import functools
import importlib.resources
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from tendon_rl import targets
from tendon_rl.envs.bodies import CONTROL_DT, Parts, check_names, check_reach
from tendon_rl.envs.model import (INTEGRATORS, SPRINGS, _positive, check_choice, check_stiffness,
                                  check_stiffness_poly, check_tendon_stiffness)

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
# The versions of myo-sim bodies' numbers (Body.numerics) where they are not 1: a body whose
# runs give other numbers than when they were first recorded is at a new version, so that a
# run (or out) computed before is run again rather than found complete (tendon_rl.identity).
# 2: motorfinger's targets span what it reaches (REACH), not its joints' ranges.
NUMERICS = {"motorfinger": 2}
REACH_STIFFNESS = 500.0  # N/m
REACH = {"motorfinger": {"IFadb": (-0.14, 0.24), "IFmcp": (0.06, 0.62), "IFpip": (0.0, 0.01),
                         "IFdip": (0.0, 0.03)}}


@dataclass(frozen=True)
class MjcfBody:
    """A body from the MJCF file ``path``, with the parts named in config (None: found
    from the model) and the range each named joint's targets span where it is not the
    joint's own (``reach``: ((joint, low, high), ...), in rad or m)."""

    name: str
    path: str
    joints: tuple[str, ...] | None = None
    tendons: tuple[str, ...] | None = None
    actuators: tuple[str, ...] | None = None
    reach: tuple[tuple[str, float, float], ...] | None = None
    numerics: int = 1
    variants = ("air",)
    scales_controls = True
    policy_sees_target = True
    published = False
    camera = -1  # MuJoCo's free camera

    def xml(self, variant: str = "air", stiffness=0.0, **options) -> None:
        return None  # (built by MjSpec edits of its file)

    def model(self, variant: str = "air", stiffness=0.0, *, spring: str = "two_way", stiffness_poly=None,
              series_stiffness=None, tendon_damping: float = 100.0, integrator: str = "Euler",
              timestep: float | None = None, limit_activation: bool = False) -> mujoco.MjModel:
        if not isinstance(limit_activation, (bool, np.bool_)):
            raise ValueError(f"limit_activation must be True or False; got {limit_activation!r}")
        check_choice("spring", spring, SPRINGS)
        check_choice("integrator", integrator, INTEGRATORS)
        if series_stiffness is not None:
            raise ValueError(f"series_stiffness is the leg's (a slider between each muscle and its tendon, built "
                             f"into its model); body={self.name} has the parallel spring only: series_stiffness=null")
        poly = check_stiffness_poly(stiffness_poly)
        if poly is not None and spring != "tension_only":
            raise ValueError("stiffness_poly needs spring=tension_only (the polynomial acts only when stretched)")
        damping = check_stiffness(tendon_damping, "tendon_damping")
        dt = None if timestep is None else _positive("timestep", timestep)
        ks = check_tendon_stiffness(stiffness, tendons=self.parts().tendons)
        return copy.copy(_compiled(self, version(self), ks, spring, poly, damping, integrator, dt,
                                   bool(limit_activation)))

    def parts(self, model: mujoco.MjModel | None = None) -> Parts:
        p = _parts(self.name, self.joints, self.tendons, self.actuators, loaded(self) if model is None else model)
        unknown = [j for j, _, _ in self.reach or () if j not in p.joints]
        if unknown:
            raise ValueError(f"body.reach names {', '.join(map(repr, unknown))}, not a tracked joint of "
                             f"body={self.name} (tracked: {', '.join(p.joints)})")
        return p

    def target_range(self, joints, joint_range) -> np.ndarray:
        reach = {j: (lo, hi) for j, lo, hi in self.reach or ()}
        return np.array([reach.get(j, r) for j, r in zip(joints, np.asarray(joint_range, dtype=np.float64))],
                        dtype=np.float64).reshape(-1, 2)

    def cyclical_target(self, samples: int, dt: float, target_range) -> np.ndarray:
        return targets.sinusoids(target_range, samples, dt)

    def control_dt(self, timestep: float) -> float:
        return CONTROL_DT

    def chassis(self, model: mujoco.MjModel) -> np.ndarray:
        return np.zeros(0, dtype=int)

    def series(self, model: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray]:
        return np.zeros(0, dtype=int), np.zeros(0)


def from_file(name: str, path, joints=None, tendons=None, actuators=None, reach=None,
              numerics: int = 1) -> MjcfBody:
    """The body ``name`` of the MJCF file ``path``, its config fields checked (one line each)."""
    if not Path(path).is_file():
        raise ValueError(f"body.path must be an MJCF file; {str(path)!r} does not exist")
    named = {f: check_names(v, f) for f, v in (("joints", joints), ("tendons", tendons), ("actuators", actuators))}
    return MjcfBody(name, str(Path(path).resolve()), **named, reach=check_reach(reach), numerics=numerics)


def mjcf(path=None, **fields) -> MjcfBody:
    """``body=mjcf body.path=FILE``: any MJCF model with tendons and actuators."""
    if not path:
        raise ValueError("body=mjcf needs body.path=FILE (an MJCF model with tendons and actuators)")
    return from_file("mjcf", path, **fields)


def _myo_sim(name: str, path, reach, fields) -> MjcfBody:
    if path:
        raise ValueError(f"body.path is for body=mjcf; body={name} is myo-sim`s")
    if reach is None:
        reach = REACH.get(name)
    return from_file(name, myo_sim_path(name), reach=reach, numerics=NUMERICS.get(name, 1), **fields)


def myoelbow(path=None, reach=None, **fields) -> MjcfBody:
    return _myo_sim("myoelbow", path, reach, fields)


def motorfinger(path=None, reach=None, **fields) -> MjcfBody:
    return _myo_sim("motorfinger", path, reach, fields)


def myofinger(path=None, reach=None, **fields) -> MjcfBody:
    return _myo_sim("myofinger", path, reach, fields)


def myo_sim_path(name: str) -> Path:
    """The installed myo-sim file of body ``name``."""
    try:
        root = importlib.resources.files("myo_sim")
    except ModuleNotFoundError:
        raise ValueError(f"body={name} needs the myo-sim package (pip install myo-sim==0.2.3)") from None
    return Path(str(root / "models" / _MYO_SIM[name]))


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


def loaded(body: MjcfBody) -> mujoco.MjModel:
    """``body``'s MJCF model as its file has it (no springs added)."""
    return _load(body.name, *version(body))


def version(body: MjcfBody) -> tuple:
    """What a model of ``body`` is cached by: its file, as it is now (an edited file is read again)."""
    stat = Path(body.path).stat()
    return body.path, stat.st_mtime_ns, stat.st_size


@functools.lru_cache(maxsize=16)
def _load(name: str, path: str, *_) -> mujoco.MjModel:
    try:
        return mujoco.MjModel.from_xml_path(path)
    except ValueError as e:
        raise ValueError(f"body={name}: {path} does not load: {str(e).splitlines()[0]}") from None


_INTEGRATORS = {"Euler": mujoco.mjtIntegrator.mjINT_EULER, "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
                "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST, "RK4": mujoco.mjtIntegrator.mjINT_RK4,
                "discrete": mujoco.mjtIntegrator.mjINT_DISCRETE}


@functools.lru_cache(maxsize=32)
def _compiled(body, version, ks, spring, poly, damping, integrator, dt, limit_activation) -> mujoco.MjModel:
    # Compiling a myo-sim model takes ~0.1 s (its meshes): a model of the same options is
    # compiled once, and each caller gets its own copy.
    base = loaded(body)
    parts = body.parts(base)
    data = mujoco.MjData(base)  # at qpos0, the reference posture
    mujoco.mj_forward(base, data)
    spec = mujoco.MjSpec.from_file(body.path)
    b2, c3 = poly or (0.0, 0.0)
    for name, k in zip(parts.tendons, ks):
        rest = float(data.ten_length[base.tendon(name).id])
        tendon = spec.tendon(name)
        tendon.stiffness = [k, b2, c3] if spring == "tension_only" else [k, 0.0, 0.0]
        # Two-way: the spring pushes below L0 too; tension-only: slack in the dead band [0, L0].
        tendon.springlength = [0.0, rest] if spring == "tension_only" else [rest, rest]
        tendon.damping = [damping, *list(tendon.damping)[1:]]
    if limit_activation:
        for name in parts.actuators:
            actuator = spec.actuator(name)
            if int(actuator.dyntype) != int(mujoco.mjtDyn.mjDYN_NONE):
                actuator.actlimited, actuator.actrange = 1, [0.0, 1.0]
    spec.option.integrator = _INTEGRATORS[integrator]
    if dt is not None:
        spec.option.timestep = dt
    return spec.compile()
