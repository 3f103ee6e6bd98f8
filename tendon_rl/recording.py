"""A simulated trajectory of a body (the leg by default) as a rerun recording (``.rrd``), written headless.

:func:`record_trajectory` writes joint angles, targets, muscle activations, controls,
tendon lengths and forces as time series, and the body itself in 3-D (bodies, tendon
paths, foot contacts) replayed from ``qpos``, all on one ``sim_time`` timeline (seconds;
sample ``i`` at ``i * dt``). Nothing here opens a viewer or a network port: the
recording goes to a file through its own ``rr.RecordingStream``, never the global one.

Entity paths (stable: other code and the tests rely on them), named by the body's parts
(:func:`tendon_rl.envs.bodies.parts`; the leg's joints hip, knee, its muscles and tendons
T0..T2)::

    joints/<joint>/achieved   joints/<joint>/target   rad (m for a slide)
    muscles/activation/<actuator>                     (a motor's: its control)
    actuators/control/<actuator>                      the control applied (control=)
    tendons/length/<tendon>                           m
    tendons/force/<tendon>                            N
    scalars/<name>                                    extra_scalars
    world/<body>                                Transform3D per sample (world frame)
    world/<body>/<geom>                         static shape in its body's frame
    world/<geom>                                static shapes of the world body (floor)
    world/tendons                               LineStrips3D per sample (T0, T1, T2)
    world/contacts                              Points3D per sample (contacts=True)

:func:`read_scalars` and :func:`summarize` read a recording back with rerun's own
reader (``rerun.chunk.RrdReader``; rerun 0.41 has no ``rerun.dataframe`` any more).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from tendon_rl.envs import bodies
from tendon_rl.files import atomic_path

TIMELINE = "sim_time"

# Series colours: the leg's hip and knee first, then one per joint (tab10's order); one per
# tendon (or actuator) i, the leg's T0, T1, T2 first.
_JOINT_COLORS = ((31, 119, 180), (255, 127, 14), (23, 190, 207), (188, 189, 34), (127, 127, 127))
_TENDON_COLORS = ((214, 39, 40), (44, 160, 44), (148, 103, 189), (140, 86, 75), (227, 119, 194),
                  (31, 119, 180), (255, 127, 14))
_TARGET_DIM = 0.55  # targets drawn in a paler shade of the joint's colour

# Extent of the (infinite) floor plane as drawn, half-sizes in m, and its thickness.
_FLOOR_HALF_EXTENT = (20.0, 2.0)
_FLOOR_THICKNESS = 0.01


def _rr():
    import rerun as rr

    return rr


def _as_series(name: str, value, n: int, width: int | None) -> np.ndarray:
    a = np.asarray(value, dtype=np.float64)
    if a.ndim == 0 or a.shape[0] != n:
        raise ValueError(f"{name} must have one row per qpos sample ({n}); got shape {a.shape}")
    if width is not None and a.shape != (n, width):
        raise ValueError(f"{name} must have shape [{n}, {width}]; got {a.shape}")
    if a.ndim > 2:
        raise ValueError(f"{name} must be [T] or [T, k]; got shape {a.shape}")
    return a


def _xyzw(wxyz: np.ndarray) -> np.ndarray:
    """MuJoCo quaternions (w, x, y, z) as rerun's (x, y, z, w)."""
    return np.ascontiguousarray(np.asarray(wxyz)[..., [1, 2, 3, 0]])


def _color(palette, i: int) -> tuple[int, int, int]:
    return palette[i % len(palette)]


def _rgba8(rgba) -> np.ndarray:
    return np.clip(np.round(np.asarray(rgba, dtype=np.float64) * 255.0), 0, 255).astype(np.uint8)


def _name(model: mujoco.MjModel, obj: mujoco.mjtObj, i: int, fallback: str) -> str:
    name = mujoco.mj_id2name(model, obj, i)
    return name if name else f"{fallback}{i}"


@dataclass
class _Replay:
    """Everything of the 3-D scene that depends on qpos, one entry per sample."""

    xpos: np.ndarray  # [T, nbody, 3]
    xquat: np.ndarray  # [T, nbody, 4] wxyz
    ten_length: np.ndarray  # [T, ntendon]
    strip_points: np.ndarray  # [P, 3] all tendon path points, sample-major then tendon
    strip_lengths: np.ndarray  # [T * ntendon] points per strip
    contact_points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))  # [C, 3]
    contact_counts: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))  # [T]


def _replay(model: mujoco.MjModel, qpos: np.ndarray, contacts: bool) -> _Replay:
    """Positions of bodies, tendon paths and contacts for each qpos row.

    ``mj_fwdPosition`` runs kinematics, tendons (with wrapping) and collision for a
    pose; velocities play no part in any of them.
    """
    data = mujoco.MjData(model)
    n = len(qpos)
    xpos = np.empty((n, model.nbody, 3))
    xquat = np.empty((n, model.nbody, 4))
    ten_length = np.empty((n, model.ntendon))
    points, lengths, cpoints, ccounts = [], [], [], np.zeros(n, dtype=int)
    for i in range(n):
        data.qpos[:] = qpos[i]
        mujoco.mj_fwdPosition(model, data)
        xpos[i] = data.xpos
        xquat[i] = data.xquat
        ten_length[i] = data.ten_length
        wrap = data.wrap_xpos.reshape(-1, 3)
        for t in range(model.ntendon):
            adr, num = data.ten_wrapadr[t], data.ten_wrapnum[t]
            points.append(wrap[adr:adr + num])
            lengths.append(num)
        if contacts and data.ncon:
            c = data.contact
            touching = c.dist[: data.ncon] <= 0
            if touching.any():
                cpoints.append(np.array(c.pos[: data.ncon][touching]))
                ccounts[i] = int(touching.sum())
    return _Replay(
        xpos=xpos,
        xquat=xquat,
        ten_length=ten_length,
        strip_points=np.concatenate(points) if points else np.zeros((0, 3)),
        strip_lengths=np.asarray(lengths, dtype=int),
        contact_points=np.concatenate(cpoints) if cpoints else np.zeros((0, 3)),
        contact_counts=ccounts,
    )


def _geom_archetype(model: mujoco.MjModel, g: int):
    """The static rerun shape of geom ``g`` in its body's frame, or None if not drawn."""
    rr = _rr()
    kind = model.geom_type[g]
    pos = np.array(model.geom_pos[g])
    quat_wxyz = np.array(model.geom_quat[g])
    quat = _xyzw(quat_wxyz)
    size = model.geom_size[g]
    color = _rgba8(model.geom_rgba[g])
    if kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
        # MuJoCo: centred at pos along local z, half-length size[1];
        # rerun: from the origin to (0, 0, length) along +z.
        rot = np.empty(9)
        mujoco.mju_quat2Mat(rot, quat_wxyz)
        start = pos - rot.reshape(3, 3)[:, 2] * size[1]
        return rr.Capsules3D(lengths=[2 * size[1]], radii=[size[0]], translations=[start],
                             quaternions=[quat], colors=[color])
    if kind == mujoco.mjtGeom.mjGEOM_CYLINDER:
        return rr.Cylinders3D(lengths=[2 * size[1]], radii=[size[0]], centers=[pos],
                              quaternions=[quat], colors=[color])
    if kind == mujoco.mjtGeom.mjGEOM_BOX:
        return rr.Boxes3D(half_sizes=[size], centers=[pos], quaternions=[quat], colors=[color],
                          fill_mode=rr.components.FillMode.Solid)
    if kind == mujoco.mjtGeom.mjGEOM_SPHERE:
        return rr.Ellipsoids3D(half_sizes=[[size[0]] * 3], centers=[pos], colors=[color],
                               fill_mode=rr.components.FillMode.Solid)
    if kind == mujoco.mjtGeom.mjGEOM_ELLIPSOID:
        return rr.Ellipsoids3D(half_sizes=[size], centers=[pos], quaternions=[quat], colors=[color],
                               fill_mode=rr.components.FillMode.Solid)
    if kind == mujoco.mjtGeom.mjGEOM_PLANE:
        # An infinite plane (size 0) is drawn as a large thin slab whose top is the plane.
        hx = size[0] if size[0] > 0 else _FLOOR_HALF_EXTENT[0]
        hy = size[1] if size[1] > 0 else _FLOOR_HALF_EXTENT[1]
        rot = np.empty(9)
        mujoco.mju_quat2Mat(rot, quat_wxyz)
        centre = pos - rot.reshape(3, 3)[:, 2] * _FLOOR_THICKNESS / 2
        return rr.Boxes3D(half_sizes=[[hx, hy, _FLOOR_THICKNESS / 2]], centers=[centre],
                          quaternions=[quat], colors=[color], fill_mode=rr.components.FillMode.Solid)
    return None  # meshes, heightfields, ...: not drawn


def _log_series(stream, entity: str, times, values: np.ndarray, names) -> None:
    rr = _rr()
    values = np.asarray(values, dtype=np.float64)
    k = 1 if values.ndim == 1 else values.shape[1]
    if names is not None:
        stream.log(entity, rr.SeriesLines.from_fields(**names), static=True)
    cols = rr.Scalars.columns(scalars=values.reshape(-1))
    if k != 1:
        cols = cols.partition(np.full(len(values), k))
    stream.send_columns(entity, indexes=[times], columns=cols)


def _log_scene(stream, model: mujoco.MjModel, rep: _Replay, times, contacts: bool, colors: int) -> None:
    """The 3-D scene; tendon t drawn in the colour of actuated tendon ``t % colors``."""
    rr = _rr()
    n = len(rep.xpos)
    stream.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    for g in range(model.ngeom):
        shape = _geom_archetype(model, g)
        if shape is None:
            continue
        b = model.geom_bodyid[g]
        geom = _name(model, mujoco.mjtObj.mjOBJ_GEOM, g, "geom")
        entity = f"world/{geom}" if b == 0 else f"world/{_name(model, mujoco.mjtObj.mjOBJ_BODY, b, 'body')}/{geom}"
        stream.log(entity, shape, static=True)
    for b in range(1, model.nbody):
        entity = f"world/{_name(model, mujoco.mjtObj.mjOBJ_BODY, b, 'body')}"
        if model.body_weldid[b] == 0:  # welded to the world: one static pose
            stream.log(entity, rr.Transform3D(translation=rep.xpos[0, b],
                                              quaternion=_xyzw(rep.xquat[0, b])), static=True)
            continue
        stream.send_columns(
            entity,
            indexes=[times],
            columns=rr.Transform3D.columns(translation=rep.xpos[:, b], quaternion=_xyzw(rep.xquat[:, b])),
        )
    if model.ntendon:
        tnames = [_name(model, mujoco.mjtObj.mjOBJ_TENDON, t, "tendon") for t in range(model.ntendon)]
        strip_colors = [_color(_TENDON_COLORS, t % colors) for t in range(model.ntendon)]
        stream.log("world/tendons", rr.LineStrips3D.from_fields(colors=strip_colors, labels=tnames, radii=[0.006]),
                   static=True)
        offsets = np.concatenate([[0], np.cumsum(rep.strip_lengths)])
        strips = [rep.strip_points[offsets[j]:offsets[j + 1]] for j in range(len(rep.strip_lengths))]
        stream.send_columns(
            "world/tendons",
            indexes=[times],
            columns=rr.LineStrips3D.columns(strips=strips).partition(np.full(n, model.ntendon)),
        )
    if contacts:
        stream.log("world/contacts", rr.Points3D.from_fields(colors=[(255, 0, 0)], radii=[0.02]), static=True)
        stream.send_columns(
            "world/contacts",
            indexes=[times],
            columns=rr.Points3D.columns(positions=rep.contact_points.reshape(-1, 3)).partition(rep.contact_counts),
        )


def record_trajectory(
    path,
    model: mujoco.MjModel,
    qpos: np.ndarray,
    *,
    dt: float,
    body="leg",
    activation: np.ndarray | None = None,
    control: np.ndarray | None = None,
    tendon_length=None,
    tendon_force=None,
    target: np.ndarray | None = None,
    contacts: bool = False,
    name: str = "tendon_rl",
    extra_scalars: Mapping[str, np.ndarray] | None = None,
    extra_names: Mapping[str, Sequence[str]] | None = None,
) -> Path:
    """Write a trajectory of ``model`` to the rerun file ``path``; returns its Path.

    Args:
      path: the ``.rrd`` file to write (its directory is created if missing). It is
        written under a temporary name in the same directory and moved into place at
        the end, so ``path`` never holds a partial recording.
      model: the MuJoCo model the trajectory was simulated with.
      qpos: ``[T, nq]`` full qpos, one row per control sample (sample ``i`` = the
        state after control step ``i``, logged at ``sim_time = i * dt``).
      dt: the control period, s.
      body: the body ``model`` is (:func:`tendon_rl.envs.bodies.get`): its n tracked
        joints, m actuators and the m tendons they pull name the series below.
      activation: ``[T, m]`` muscle activations (``data.act``; a motor's: its control).
      control: ``[T, m]`` the controls applied; not logged when None.
      tendon_length: ``[T, m]`` tendon lengths, m. When None, the lengths are taken
        from the qpos replay (a tendon's length is a function of qpos alone) if the
        model has no other tendons.
      tendon_force: ``[T, m]`` tendon forces, N (whatever convention the caller uses,
        e.g. the observation's total tension); not logged when None.
      target: ``[T, n]`` target angles of the joints, rad; not logged when None.
      contacts: also log the contact points (distance <= 0) per sample.
      name: the recording's application id.
      extra_scalars: more named series, ``[T]`` or ``[T, k]``, logged under
        ``scalars/<name>`` (e.g. ``{"chassis_x": qpos[:, 0]}``).
      extra_names: the k series names of a ``[T, k]`` extra (default ``<name>[i]``).
    """
    rr = _rr()
    path = Path(path)
    qpos = np.asarray(qpos, dtype=np.float64)
    if qpos.ndim != 2 or qpos.shape[1] != model.nq:
        raise ValueError(f"qpos must have shape [T, nq={model.nq}]; got {qpos.shape}")
    n = len(qpos)
    if n == 0:
        raise ValueError("qpos holds no samples (T = 0); nothing to record")
    dt = float(dt)
    if not np.isfinite(dt) or dt <= 0:
        raise ValueError(f"dt must be a finite number > 0 (s); got {dt!r}")

    parts = bodies.parts(body, model)
    joints = {}
    for j in parts.joints:
        jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j)
        if jid < 0:
            raise ValueError(f"model has no joint named {j!r}")
        joints[j] = int(model.jnt_qposadr[jid])
    nt = len(parts.tendons)
    series = {}
    if activation is not None:
        series["activation"] = _as_series("activation", activation, n, nt)
    if control is not None:
        series["control"] = _as_series("control", control, n, nt)
    if tendon_length is not None:
        series["length"] = _as_series("tendon_length", tendon_length, n, nt)
    if tendon_force is not None:
        series["force"] = _as_series("tendon_force", tendon_force, n, nt)
    if target is not None:
        target = _as_series("target", target, n, len(joints))
    extras = {}
    for key, value in (extra_scalars or {}).items():
        if not isinstance(key, str) or not key.strip("/"):
            raise ValueError(f"extra_scalars names must be non-empty strings; got {key!r}")
        value = _as_series(f"extra_scalars[{key!r}]", value, n, None)
        names = (extra_names or {}).get(key)
        if names is None:
            names = [key] if value.ndim == 1 else [f"{key}[{c}]" for c in range(value.shape[1])]
        elif len(names) != (1 if value.ndim == 1 else value.shape[1]):
            raise ValueError(f"extra_names[{key!r}] must name each of its series; got {list(names)!r}")
        extras[key.strip("/")] = value, list(names)

    rep = _replay(model, qpos, contacts)
    if "length" not in series and model.ntendon == nt:
        series["length"] = rep.ten_length[:, [model.tendon(t).id for t in parts.tendons]]

    path.parent.mkdir(parents=True, exist_ok=True)
    # Written whole or not at all, as every result (tendon_rl.files).
    with atomic_path(path) as tmp:
        stream = rr.RecordingStream(application_id=name, default_enabled=True)
        try:
            if not rr.is_enabled(recording=stream):
                raise RuntimeError("rerun logging is disabled (RERUN=off in the environment?); "
                                   f"cannot write {path}")
            stream.save(tmp)
            # Sample i at i * dt s, rounded to the nearest ns (rerun truncates float seconds,
            # which would put e.g. 211 * 0.01 s at 2.109999999 s).
            ns = np.round(np.arange(n) * dt * 1e9).astype(np.int64)
            times = rr.TimeColumn(TIMELINE, duration=ns.astype("timedelta64[ns]"))

            for i, (j, adr) in enumerate(joints.items()):
                color = _color(_JOINT_COLORS, i)
                _log_series(stream, f"joints/{j}/achieved", times, qpos[:, adr],
                            {"names": [f"{j} achieved"], "colors": [color]})
                if target is not None:
                    pale = tuple(int(255 - _TARGET_DIM * (255 - c)) for c in color)
                    _log_series(stream, f"joints/{j}/target", times, target[:, i],
                                {"names": [f"{j} target"], "colors": [pale]})
            # (The leg's muscles are named as their tendons, T0..T2.)
            groups = {"activation": ("muscles/activation", parts.actuators),
                      "control": ("actuators/control", parts.actuators),
                      "length": ("tendons/length", parts.tendons), "force": ("tendons/force", parts.tendons)}
            for key, (prefix, names) in groups.items():
                if key in series:
                    for t, tname in enumerate(names):
                        _log_series(stream, f"{prefix}/{tname}", times, series[key][:, t],
                                    {"names": [tname], "colors": [_color(_TENDON_COLORS, t)]})
            for key, (value, names) in extras.items():
                _log_series(stream, f"scalars/{key}", times, value, {"names": names})

            _log_scene(stream, model, rep, times, contacts, nt)
            # Flush the batcher; closing the file sink writes the footer, before the move.
            stream.flush()
        finally:
            stream.disconnect()
    return path


# --- reading back --------------------------------------------------------------------


def _entity(entity: str) -> str:
    return "/" + entity.strip("/")


def read_scalars(path, entity: str, *, timeline: str = TIMELINE) -> tuple[np.ndarray, np.ndarray]:
    """A scalar series of a recording: ``(times_s, values)``, sorted by time.

    ``values`` is ``[n]`` for a single series and ``[n, k]`` for ``k`` series logged
    together (e.g. a ``[T, k]`` extra scalar). Raises KeyError if ``entity`` has no
    scalars on ``timeline``.
    """
    from rerun.chunk import RrdReader

    ent = _entity(entity)
    times, values, lengths = [], [], []
    stream = RrdReader(str(path)).stream().filter(content=ent, has_timeline=timeline,
                                                 components="Scalars:scalars")
    for chunk in stream:
        if chunk.entity_path != ent:
            continue
        batch = chunk.to_record_batch()
        names = batch.schema.names
        if "Scalars:scalars" not in names or timeline not in names:
            continue
        col = batch.column("Scalars:scalars")
        t = batch.column(timeline).cast("int64").to_numpy(zero_copy_only=False)
        times.append(t)
        lengths.append(col.value_lengths().fill_null(0).to_numpy(zero_copy_only=False))
        values.append(col.flatten().to_numpy(zero_copy_only=False))
    if not times:
        raise KeyError(f"{path}: no scalars at entity {ent!r} on timeline {timeline!r}")
    t = np.concatenate(times)
    lens = np.concatenate(lengths)
    flat = np.concatenate(values).astype(np.float64)
    k = int(lens.max()) if len(lens) else 1
    if not (lens == k).all():
        raise ValueError(f"{path}: entity {ent!r} has rows with different numbers of scalars")
    v = flat.reshape(len(t), k)
    order = np.argsort(t, kind="stable")
    v = v[order]
    return t[order] / 1e9, (v[:, 0] if k == 1 else v)


@dataclass
class EntityInfo:
    path: str
    components: list[str]
    rows: int  # temporal rows on the timeline
    static: bool  # has static data
    time_range: tuple[float, float] | None  # seconds on the timeline, None if static only


def summarize(path, *, timeline: str = TIMELINE) -> dict:
    """What a recording holds: application id, time range and its entities.

    Returns ``{"application_id", "recording_id", "time_range": (t0, t1) | None,
    "entities": {entity_path: EntityInfo}}`` (properties entities left out).
    """
    from rerun.chunk import RrdReader

    reader = RrdReader(str(path))
    recs = reader.recordings()
    if not recs:
        raise ValueError(f"{path}: no recording in this file")
    entities: dict[str, EntityInfo] = {}
    for chunk in reader.stream(store=recs[0]):
        ent = chunk.entity_path
        if ent.startswith("/__"):
            continue
        info = entities.setdefault(ent, EntityInfo(ent, [], 0, False, None))
        batch = chunk.to_record_batch()
        for fld in batch.schema:
            meta = fld.metadata or {}
            if meta.get(b"rerun:kind") == b"data" and fld.name not in info.components:
                info.components.append(fld.name)
        if chunk.is_static:
            info.static = True
        elif timeline in batch.schema.names:
            t = batch.column(timeline).cast("int64").to_numpy(zero_copy_only=False) / 1e9
            if len(t):
                lo, hi = float(t.min()), float(t.max())
                if info.time_range is not None:
                    lo, hi = min(lo, info.time_range[0]), max(hi, info.time_range[1])
                info.time_range = (lo, hi)
                info.rows += len(t)
    ranges = [e.time_range for e in entities.values() if e.time_range is not None]
    time_range = (min(r[0] for r in ranges), max(r[1] for r in ranges)) if ranges else None
    return {
        "application_id": recs[0].application_id,
        "recording_id": recs[0].recording_id,
        "time_range": time_range,
        "entities": dict(sorted(entities.items())),
    }
