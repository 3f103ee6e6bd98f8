"""The tendon-driven leg as a MuJoCo model, built from the facts in the model spec.

One builder serves the three variants (``air``, ``walk``, ``gantry``); stiffness,
tendon damping, integrator and timestep are parameters of it, never copies of a
file. Stiffness is also a runtime parameter: ``model.tendon_stiffness[:] = K`` gives
the same trajectories as building with ``stiffness=K`` (tested).

The elastic element of each tendon is one of :data:`SPRINGS`: the paper's linear
``two_way`` spring (it pushes when the tendon is shorter than its rest length), or a
``tension_only`` one, slack below the rest length (MuJoCo's ``springlength`` dead band
from 0 to L0), optionally stiffening as f = K·x + b·x² + c·x³ (MuJoCo's polynomial
tendon stiffness, x = L − L0 > 0). Every kind keeps the spec's straight-leg rest
lengths.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import mujoco
import numpy as np

from tendon_rl.envs import bodies

VARIANTS = ("air", "walk", "gantry")
INTEGRATORS = ("Euler", "implicit", "implicitfast", "RK4", "discrete")
TENDONS = ("T0", "T1", "T2")  # muscle Ti pulls tendon Ti
# Elastic element of a tendon: the paper's linear spring, or one that is slack when short.
SPRINGS = ("two_way", "tension_only")
JOINTS = ("hip", "knee")
# Stiffness values of the published sweep, N/m.
PUBLISHED_STIFFNESS = (0.0, 500.0, 1000.0, 2000.0, 4000.0, 7000.0, 10000.0, 15000.0, 20000.0)
# Total mass of the PPO ("gantry") body, kg; the other variants weigh 7.703 kg.
GANTRY_TOTAL_MASS = 14.0
# The camera of every variant: side-on, following the leg's centre of mass
# (mode trackcom on the chassis body), as the published models had one.
CAMERA = "track"


@dataclass(frozen=True)
class Variant:
    chassis_z: float
    chassis_joints: tuple[str, ...]
    joint_frictionloss: float
    rootx_frictionloss: float
    rootz_frictionloss: float
    total_mass: float | None  # None: the masses as specified


_VARIANTS = {
    "air": Variant(0.10, (), 30.0, 0.0, 0.0, None),
    "walk": Variant(-0.05, ("rootx",), 30.0, 10.0, 0.0, None),
    "gantry": Variant(-0.20, ("rootx", "rootz"), 3.0, 10.0, 5.0, GANTRY_TOTAL_MASS),
}


def _capsule_volume(radius: float, length: float) -> float:
    return math.pi * radius**2 * length + 4.0 / 3.0 * math.pi * radius**3


def _leg_mass() -> float:
    """Total mass of the specified bodies, kg (7.703)."""
    capsules = _capsule_volume(0.045, 0.5) + _capsule_volume(0.045, 0.34 * math.sqrt(2))
    return 0.1 + 2 * 0.3 + 1000.0 * capsules


def check_choice(name: str, value, allowed) -> None:
    if value not in allowed:
        raise ValueError(f"{name} must be one of {', '.join(map(str, allowed))}; got {value!r}")


def check_stiffness(stiffness, name: str = "stiffness") -> float:
    """A stiffness in N/m: a finite number >= 0."""
    try:
        k = float(stiffness)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a finite number >= 0 (N/m); got {stiffness!r}") from None
    if not math.isfinite(k) or k < 0:
        raise ValueError(f"{name} must be a finite number >= 0 (N/m); got {stiffness!r}")
    return k


def tendon_stiffness_words(tendons=TENDONS) -> str:
    """What a stiffness per tendon of a body may be, as the messages say it (completes
    "<field> must be ..."): the leg's is :data:`TENDON_STIFFNESS`."""
    count = "three" if len(tendons) == 3 else str(len(tendons))
    return f"a number or {count} numbers ({', '.join(tendons)}), each finite and >= 0 (N/m)"


# What a stiffness per tendon of the leg may be, as the messages say it.
TENDON_STIFFNESS = tendon_stiffness_words()


def check_tendon_stiffness(stiffness, name: str = "stiffness", tendons=TENDONS) -> tuple[float, ...]:
    """K of each of a body's ``tendons`` (the leg's: T0, T1, T2), N/m: one finite number
    >= 0 for all of them, or one per tendon. The one rule of a stiffness per tendon
    (train's ``stiffness`` is checked here too)."""
    n = len(tendons)
    if np.ndim(stiffness) == 0:
        k = check_stiffness(stiffness, name)
        return (k,) * n
    if len(stiffness) != n:
        raise ValueError(f"{name} must be {tendon_stiffness_words(tendons)}; got {len(stiffness)} values")
    return tuple(check_stiffness(v, name) for v in stiffness)


def check_stiffness_poly(poly, name: str = "stiffness_poly") -> tuple[float, float] | None:
    """The quadratic and cubic terms [b, c] of a tension-only spring (N/m², N/m³), or None."""
    if poly is None:
        return None
    message = f"{name} must be two finite numbers >= 0 [b, c] (N/m², N/m³)"
    if np.ndim(poly) != 1 or len(poly) != 2:
        raise ValueError(f"{message}; got {poly!r}")
    terms = []
    for v in poly:
        try:
            t = float(v)
        except (TypeError, ValueError):
            raise ValueError(f"{message}; got {poly!r}") from None
        if not math.isfinite(t) or t < 0:
            raise ValueError(f"{message}; got {poly!r}")
        terms.append(t)
    return tuple(terms)


def check_series_stiffness(value, name: str = "series_stiffness") -> tuple[float, float, float] | None:
    """Stiffness of the series-elastic tendons (T0, T1, T2), N/m: None (inelastic, the
    paper's), one finite number > 0 for all three, or three."""
    if value is None:
        return None
    message = f"{name} must be None (inelastic) or a finite number > 0 (N/m), or three of them (T0, T1, T2)"
    values = [value] if np.ndim(value) == 0 else list(value)
    if len(values) not in (1, len(TENDONS)):
        raise ValueError(f"{message}; got {len(values)} values")
    out = []
    for v in values:
        try:
            k = float(v)
        except (TypeError, ValueError):
            raise ValueError(f"{message}; got {value!r}") from None
        if not math.isfinite(k) or k <= 0:
            raise ValueError(f"{message}; got {value!r}")
        out.append(k)
    return tuple(out * 3) if len(out) == 1 else tuple(out)


def _positive(name: str, value) -> float:
    v = float(value)
    if not math.isfinite(v) or v <= 0:
        raise ValueError(f"{name} must be a finite number > 0; got {value!r}")
    return v


def model_xml(
    variant: str = "air",
    stiffness=0.0,
    *,
    spring: str = "two_way",
    stiffness_poly=None,
    series_stiffness=None,
    tendon_damping: float = 100.0,
    integrator: str = "Euler",
    timestep: float = 0.01,
    limit_activation: bool = False,
) -> str:
    """MJCF text of the leg. See :func:`make_model` for the parameters."""
    if not isinstance(limit_activation, (bool, np.bool_)):
        raise ValueError(f"limit_activation must be True or False; got {limit_activation!r}")
    check_choice("variant", variant, VARIANTS)
    check_choice("spring", spring, SPRINGS)
    check_choice("integrator", integrator, INTEGRATORS)
    ks = check_tendon_stiffness(stiffness)
    poly = check_stiffness_poly(stiffness_poly)
    if poly is not None and spring != "tension_only":
        # A two-way b·x² term would pull the same way on both sides of the rest length.
        raise ValueError("stiffness_poly needs spring=tension_only (the polynomial acts only when stretched)")
    series = check_series_stiffness(series_stiffness)
    b = check_stiffness(tendon_damping, "tendon_damping")
    dt = _positive("timestep", timestep)
    v = _VARIANTS[variant]

    chassis_joints = ""
    if "rootx" in v.chassis_joints:
        chassis_joints += (
            '<joint name="rootx" type="slide" axis="1 0 0" damping="50" '
            f'frictionloss="{v.rootx_frictionloss}" limited="false"/>\n'
        )
    if "rootz" in v.chassis_joints:
        # The vertical spring-damper of the PPO body; rest at rootz = 0.
        chassis_joints += (
            '<joint name="rootz" type="slide" axis="0 0 1" springdamper="0.01 10" '
            f'frictionloss="{v.rootz_frictionloss}" limited="false"/>\n'
        )
    # Scale every mass (explicit masses and densities) so the total is the
    # variant's; inertias follow from the scaled masses.
    scale = v.total_mass / _leg_mass() if v.total_mass else 1.0

    def tendon(name: str, origin: str, path: str, attributes: str) -> str:
        return (f'<spatial name="{name}" {attributes}width="0.01">\n'
                f'{origin}{_PATHS[path]}\n</spatial>\n')

    def elastic(i: int) -> str:
        if spring == "two_way":  # exactly the published model's attributes
            return f'stiffness="{ks[i]!r}" damping="{b!r}" '
        b2, c3 = poly or (0.0, 0.0)
        return (f'stiffness="{ks[i]!r} {b2!r} {c3!r}" springlength="0 {rest_lengths(variant)[i]!r}" '
                f'damping="{b!r}" ')

    # The parallel spring and damper span the chassis-to-bone path in every kind.
    tendons = "".join(tendon(t, f'<site site="M{i}"/>', t, elastic(i)) for i, t in enumerate(TENDONS))
    series_bodies, muscle_tendons, lengthranges = "", list(TENDONS), [""] * len(TENDONS)
    if series is not None:
        inelastic = _inelastic(variant)
        lead = [series_lead(k) for k in series]
        series_bodies = "".join(_series_body(t, f"M{i}", inelastic.series_axes[i], series[i], lead[i])
                                for i, t in enumerate(TENDONS))
        muscle_tendons = [f"muscle_{t}" for t in TENDONS]
        tendons += "".join(tendon(f"muscle_{t}", f'<site site="series_{t}"/><site site="M{i}"/>', t, "")
                           for i, t in enumerate(TENDONS))
        # The muscles keep the inelastic leg's length normalisation (MuJoCo would
        # otherwise recompute it by simulating the leg with its sliders): shifted by the lead.
        lengthranges = [f' lengthrange="{lo + d!r} {hi + d!r}"'
                        for (lo, hi), d in zip(inelastic.muscle_lengthranges, lead)]
    muscle = '<muscle name="{t}" tendon="{mt}" ctrllimited="true" ctrlrange="0 1" force="6000"{lr}/>\n'
    if limit_activation:
        # MuJoCo's <muscle> shortcut has no actlimited: the same muscle as a <general>
        # with the parameters the shortcut compiles to (tested equal but for the limit).
        prm = "0.75 1.05 6000 200 0.5 1.6 1.5 1.3 1.2"
        muscle = ('<general name="{t}" tendon="{mt}" ctrllimited="true" ctrlrange="0 1" dyntype="muscle" '
                  f'gaintype="muscle" biastype="muscle" dynprm="0.01 0.04 0" gainprm="{prm}" biasprm="{prm}" '
                  'actlimited="true" actrange="0 1"{lr}/>\n')
    muscles = "".join(muscle.format(t=t, mt=mt, lr=lr) for t, mt, lr in zip(TENDONS, muscle_tendons, lengthranges))
    return f"""<mujoco model="tendon_leg_{variant}">
<compiler angle="radian"/>
<option timestep="{dt!r}" integrator="{integrator}" solver="Newton" iterations="50" tolerance="1e-10" gravity="0 0 -9.81"/>
<worldbody>
<light pos="0 -3 3" dir="0 1 -1"/>
<geom name="floor" type="plane" pos="0 0 -0.5" size="0 0 0.05" rgba="0.8 0.8 0.8 1"/>
<body name="chassis" pos="0 0 {v.chassis_z}">
{chassis_joints}<camera name="{CAMERA}" mode="trackcom" pos="0 -4 0.6" xyaxes="1 0 0 0 0 1"/>
<geom name="chassis" type="box" size="0.5 0.3 0.25" pos="0 0 1.7" mass="{0.1 * scale!r}" rgba="0.5 0.5 0.6 0.4"/>
<site name="M0" pos="0.4 0 1.8"/><site name="M2" pos="0.4 0 1.5"/><site name="M1" pos="-0.4 0 1.5"/>
<body name="thigh" pos="0 0 0.5">
<joint name="hip" type="hinge" axis="0 1 0" range="-1.0471975511965976 1.0471975511965976" damping="1" frictionloss="{v.joint_frictionloss}"/>
<geom name="hip_pulley" type="cylinder" size="0.1 0.05" zaxis="0 1 0" mass="{0.3 * scale!r}" rgba="0.3 0.3 0.3 1"/>
<geom name="thigh" type="capsule" size="0.045" fromto="0 0 0 0 0 -0.5" density="{1000 * scale!r}" rgba="0.8 0.5 0.3 1"/>
<site name="J0_0" pos="-0.15 0 0.05"/><site name="J0_1" pos="0.15 0 0.05"/>
<site name="L0_1" pos="0.05 0 -0.1"/><site name="L0_2" pos="-0.1 0 -0.25"/><site name="L0_3" pos="0 0 -0.25"/>
<body name="shank" pos="0 0 -0.5">
<joint name="knee" type="hinge" axis="0 1 0" range="-1.5707963267948966 0" ref="-0.7853981633974483" damping="1" frictionloss="{v.joint_frictionloss}"/>
<geom name="knee_pulley" type="cylinder" size="0.1 0.05" zaxis="0 1 0" mass="{0.3 * scale!r}" rgba="0.3 0.3 0.3 1"/>
<geom name="shank" type="capsule" size="0.045" fromto="0 0 0 0.34 0 -0.34" density="{1000 * scale!r}" rgba="0.8 0.5 0.3 1"/>
<site name="J1_0" pos="-0.15 0 0"/><site name="J1_1" pos="0.15 0 0"/>
<site name="L1_0" pos="-0.05 0 -0.1"/><site name="L1_1" pos="0.05 0 -0.1"/>
</body>
</body>
{series_bodies}</body>
</worldbody>
<tendon>
{tendons}</tendon>
<actuator>
{muscles}</actuator>
</mujoco>
"""


# Each tendon's path after its origin site on the chassis.
_PATHS = {
    "T0": '<geom geom="hip_pulley" sidesite="J0_0"/><site site="L0_3"/><geom geom="knee_pulley" sidesite="J1_1"/>'
          '<site site="L1_1"/>',
    "T1": '<geom geom="hip_pulley" sidesite="J0_1"/><site site="L0_1"/>',
    "T2": '<geom geom="hip_pulley" sidesite="J0_0"/><site site="L0_2"/><geom geom="knee_pulley" sidesite="J1_0"/>'
          '<site site="L1_0"/>',
}
_ORIGINS = {"M0": (0.4, 0.0, 1.8), "M1": (-0.4, 0.0, 1.5), "M2": (0.4, 0.0, 1.5)}  # chassis frame
# The slider carrying a series-elastic tendon: light and gravity-compensated, with a
# damper that keeps the muscle's force-velocity term (explicit in every MuJoCo
# integrator) from chattering on it (see README, "Series-elastic tendons").
SERIES_MASS = 0.01  # kg
SERIES_DAMPING = 300.0  # N·s/m
# The largest tension a muscle can pull with, N: force x (fvmax + fpmax).
_MAX_TENSION = 6000.0 * (1.2 + 1.3)


def series_lead(k: float) -> float:
    """Length of the lead segment from the slider to the muscle's origin site at zero
    stretch, m: longer than any stretch the muscle can cause, so the slider never
    reaches the origin."""
    return 0.2 + 1.5 * _MAX_TENSION / k


def _series_body(tendon: str, origin: str, axis, k: float, lead: float) -> str:
    """The muscle's end on a slider, ``lead`` metres behind its origin site on the chassis
    along the tendon's first segment; the muscle's tendon runs slider → origin → the
    published path, so a slider displacement s (the series tendon's stretch, held by the
    spring k) shortens the muscle by exactly s at every pose."""
    pos = " ".join(repr(float(o - lead * a)) for o, a in zip(_ORIGINS[origin], axis))
    ax = " ".join(repr(float(a)) for a in axis)
    i = SERIES_MASS * 1e-4
    return (f'<body name="series_{tendon}" pos="{pos}" gravcomp="1">\n'
            f'<joint name="series_{tendon}" type="slide" axis="{ax}" stiffness="{k!r}" '
            f'damping="{SERIES_DAMPING!r}" limited="false"/>\n'
            f'<inertial pos="0 0 0" mass="{SERIES_MASS!r}" diaginertia="{i!r} {i!r} {i!r}"/>\n'
            f'<site name="series_{tendon}"/>\n</body>\n')


@dataclass(frozen=True)
class _Inelastic:
    rest_lengths: tuple[float, float, float]
    muscle_lengthranges: tuple[tuple[float, float], ...]
    # unit, chassis frame: the first segment (origin → hip pulley) at qpos0, the sliders' axes
    series_axes: tuple[tuple[float, float, float], ...]


@functools.cache
def _inelastic(variant: str) -> _Inelastic:
    """What the published (inelastic, two-way) leg compiles to, for the other kinds."""
    m = mujoco.MjModel.from_xml_string(model_xml(variant))
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)  # qpos0 is a pose where every tendon wraps its hip pulley
    points = d.wrap_xpos.reshape(-1, 3)
    axes = []
    for t in range(m.ntendon):
        u = points[d.ten_wrapadr[t] + 1] - points[d.ten_wrapadr[t]]
        axes.append(tuple(float(v) for v in u / np.linalg.norm(u)))
    return _Inelastic(tuple(float(v) for v in m.tendon_lengthspring[:, 1]),
                      tuple((float(lo), float(hi)) for lo, hi in m.actuator_lengthrange), tuple(axes))


def rest_lengths(variant: str = "air") -> tuple[float, float, float]:
    """The springs' rest lengths (T0, T1, T2), m: the tendon lengths at the straight leg,
    as MuJoCo compiles them for the published spring (variants differ in the last bit)."""
    return _inelastic(variant).rest_lengths


def make_model(
    variant: str = "air",
    stiffness=0.0,
    *,
    body="leg",
    spring: str = "two_way",
    stiffness_poly=None,
    series_stiffness=None,
    tendon_damping: float | None = None,
    integrator: str = "Euler",
    timestep: float | None = None,
    limit_activation: bool = False,
) -> mujoco.MjModel:
    """Build a body's model: the leg (from the spec), or an MJCF body with springs added.

    Args:
      variant: the leg's ``air`` (chassis fixed, the foot never reaches the floor), ``walk``
        (chassis slides along x) or ``gantry`` (slides along x and, on a
        spring-damper, along z; 14 kg in all); the feedback leg's ``air`` and
        ``contact``. The other bodies have one model.
      stiffness: the parallel elastic element K, N/m: one number for all
        tendons, or one per tendon (the leg's T0, T1, T2).
      body: ``leg`` (the paper's), ``myoelbow``, ``motorfinger``, ``myofinger``,
        ``feedback_leg`` (:mod:`tendon_rl.envs.feedback_leg`) or an MJCF body
        (:func:`tendon_rl.envs.bodies.get`). On an MJCF body each actuated
        tendon gets the parallel spring and damper, rest length = its length at the
        body's reference posture (qpos0).
      spring: ``two_way`` (the paper's linear spring, pushing when shorter than the
        rest length) or ``tension_only`` (slack below the rest length).
      stiffness_poly: ``[b, c]``, the quadratic and cubic terms of a ``tension_only``
        spring: f = K·x + b·x² + c·x³ for a stretch x = L − L0 > 0.
      series_stiffness: None (the paper's inelastic tendons) or k, N/m (one or three):
        a compliant tendon in series between each muscle and the bone, on a slider
        whose displacement (``qpos[-3:]``) is its stretch. Use ``integrator="discrete"``
        at 100 Hz (README, "Series-elastic tendons"). The leg's only.
      tendon_damping: the parallel damper of each tendon, N·s/m; None: the body's own (the
        leg's and the MJCF bodies' 100, as published; the feedback leg's none).
      integrator: MuJoCo integrator; the published runs used ``Euler``.
        ``discrete`` stays stable at very high K.
      timestep: physics timestep, s; None: the body's own (the leg's 0.01, myo-sim's 0.002,
        the feedback leg's 0.005).
      limit_activation: clamp the muscle activations to [0, 1] (MuJoCo's ``actlimited``).
        Off in the published runs, where the Euler step at dt = the activation time
        constant (0.01 s) lets an activation reach 2.0 after one step at ctrl 1.
    """
    # (a default left out: the body's own, so that every interface builds the same model of it)
    own = {} if tendon_damping is None else {"tendon_damping": tendon_damping}
    return bodies.get(body).model(variant, stiffness, spring=spring, stiffness_poly=stiffness_poly,
                                  series_stiffness=series_stiffness, integrator=integrator, timestep=timestep,
                                  limit_activation=limit_activation, **own)
