"""The leg of the kinematic-feedback study (Marjaninejad, Urbina-Meléndez, Valero-Cuevas,
arXiv 1907.04539) as a :class:`~tendon_rl.envs.bodies.Body`: ``body=feedback_leg``.

Its MJCF text is built here from the facts of its spec (``shared/spec/feedback_leg.md``,
sections 1.1-1.2), never copied from a file. It is the paper's leg's geometry with another
simulation: a 5 ms Euler step, joint friction 3 N·m (the paper's leg: 30), no tendon
damper, MuJoCo muscles of 6000 N named T_M0, T_M1, T_M2 on the tendons of the same names,
joints ``Hip`` and ``Knee``. Its variants:

- ``air`` (the study's v0): the chassis welded to the world; with the knee straight the
  foot is about 7 cm above the floor, so nothing touches;
- ``contact`` (v2): the chassis 0.3 m lower, on a frictional x slider (``rootx``) and a
  frictional z slider on a spring-damper (``rootz``); the foot is pressed into the floor.

Rules that are its own:

- its control period is its physics step (0.005 s): one ``mj_step`` per control step;
- its controls are muscle activations in [0, 1], used as they are (like the paper leg's);
- its cyclical target is the study's fixed task (:func:`tendon_rl.feedback_targets.cyclical`
  with every feature 1, a 2.5 s loop), its postures within hip ±pi/3, knee [-pi/2, 0];
- stiffness K (N/m) is a parallel spring on each of its tendons, at rest at the tendon's
  length with both joints at 0 (the straight leg: MuJoCo's spring reference, not qpos0,
  whose knee is at its ref -pi/4), as on the paper's leg of the same geometry and as
  MuJoCo puts it where the study's file is given a tendon stiffness; K = 0, its own, puts
  no spring in the model;
- it has no tendon damper (the study's): ``tendon_damping`` adds one to each tendon where
  it is given (``model.tendon_damping``; ``body=feedback_leg`` sets it to 0), whatever K.
"""

from __future__ import annotations

import copy
import functools
import math
from dataclasses import dataclass

import mujoco
import numpy as np

from tendon_rl import feedback_targets
from tendon_rl.envs.bodies import Parts, qpos_addresses, refuse_mjcf_fields
from tendon_rl.envs.model import (INTEGRATORS, SPRINGS, _positive, check_choice, check_stiffness,
                                  check_stiffness_poly, check_tendon_stiffness)

VARIANTS = ("air", "contact")  # the study's v0 and v2
JOINTS = ("Hip", "Knee")
TENDONS = ("T_M0", "T_M1", "T_M2")  # muscle T_Mi pulls tendon T_Mi
PARTS = Parts(JOINTS, TENDONS, TENDONS)
PHYSICS_DT = 0.005  # s: the study's 200 Hz
MUSCLE_FORCE = 6000.0  # N, every muscle's peak isometric force (the final dataset's, V8)
# What its tracking targets span (the study's point-to-point draws): the joints' ranges.
TARGET_RANGES = ((-math.pi / 3, math.pi / 3), (-math.pi / 2, 0.0))  # Hip, Knee, rad
CAMERA = "track"  # side-on, following the centre of mass
# The closed loop's published gains (Hip, Knee): P in 1/s, I in 1/s² (spec section 6).
FEEDBACK_GAINS = ((10.0, 15.0), (2.0, 6.0))


@dataclass(frozen=True)
class _Variant:
    chassis_z: float  # m, the chassis body's origin in the world
    sliders: str  # its joints' MJCF


_VARIANTS = {
    "air": _Variant(0.10, ""),
    # The z slider's springdamper: time constant 0.01 s, damping ratio 10, compiled from the
    # effective mass at qpos0 (611.95 N/m, 1223.91 N·s/m in MuJoCo 4.2), at rest at rootz = 0.
    "contact": _Variant(-0.20, '<joint name="rootx" type="slide" axis="1 0 0" limited="false" damping="0" '
                               'frictionloss="10" stiffness="0" armature="0"/>\n'
                               '<joint name="rootz" type="slide" axis="0 0 1" limited="false" damping="0" '
                               'frictionloss="5" springdamper="0.01 10"/>\n'),
}

# Each tendon's path: the origin site on the chassis, then wraps around the joint
# cylinders on the side of the named side-site.
_PATHS = {
    "T_M0": '<site site="S_M0"/><geom geom="Hip" sidesite="S_J0_0"/><site site="S_L0_3"/>'
            '<geom geom="Knee" sidesite="S_J1_1"/><site site="S_L1_1"/>',
    "T_M1": '<site site="S_M1"/><geom geom="Hip" sidesite="S_J0_1"/><site site="S_L0_1"/>',
    "T_M2": '<site site="S_M2"/><geom geom="Hip" sidesite="S_J0_0"/><site site="S_L0_2"/>'
            '<geom geom="Knee" sidesite="S_J1_0"/><site site="S_L1_0"/>',
}
# Every muscle parameter but the force is MuJoCo's default; as a <general> (for
# limit_activation: the <muscle> shortcut has no actlimited) these are what it compiles to.
_MUSCLE_PRM = f"0.75 1.05 {MUSCLE_FORCE!r} 200 0.5 1.6 1.5 1.3 1.2"


def model_xml(variant: str = "air", stiffness=0.0, *, spring: str = "two_way", stiffness_poly=None,
              series_stiffness=None, tendon_damping: float = 0.0, integrator: str = "Euler",
              timestep: float | None = None, limit_activation: bool = False) -> str:
    """MJCF text of the feedback leg.

    Args:
      variant: ``air`` (v0, chassis welded) or ``contact`` (v2, chassis on x and z sliders).
      stiffness: the parallel spring of each tendon, N/m: one K for all three or one per
        tendon (T_M0, T_M1, T_M2); 0 (the study's): no spring.
      spring: ``two_way`` (pushes when shorter than its rest length) or ``tension_only``.
      stiffness_poly: ``[b, c]`` of a ``tension_only`` spring (N/m², N/m³).
      series_stiffness: must be None (the paper leg's series tendons are its own).
      tendon_damping: the parallel damper of each tendon, N·s/m; 0 (the study's): none.
      integrator: MuJoCo integrator; the study's is Euler.
      timestep: physics timestep, s; None: the study's 0.005.
      limit_activation: clamp the muscle activations to [0, 1] (MuJoCo's ``actlimited``).
    """
    if not isinstance(limit_activation, (bool, np.bool_)):
        raise ValueError(f"limit_activation must be True or False; got {limit_activation!r}")
    check_choice("variant", variant, VARIANTS)
    check_choice("spring", spring, SPRINGS)
    check_choice("integrator", integrator, INTEGRATORS)
    if series_stiffness is not None:
        raise ValueError("series_stiffness is the leg's (sliders built into its model); body=feedback_leg has "
                         "the parallel spring only: series_stiffness=null")
    ks = check_tendon_stiffness(stiffness, tendons=TENDONS)
    poly = check_stiffness_poly(stiffness_poly)
    if poly is not None and spring != "tension_only":
        raise ValueError("stiffness_poly needs spring=tension_only (the polynomial acts only when stretched)")
    damping = check_stiffness(tendon_damping, "tendon_damping")
    dt = PHYSICS_DT if timestep is None else _positive("timestep", timestep)
    v = _VARIANTS[variant]

    def elastic(i: int) -> str:
        # No attribute where there is nothing: at K = 0 the model has no spring, and without a
        # springlength MuJoCo puts the rest length at the tendon's length at the spring
        # reference (every joint at 0: the straight leg), where K set at runtime rests too.
        words = ""
        if ks[i] > 0 or poly is not None:
            b2, c3 = poly or (0.0, 0.0)
            words += f' stiffness="{ks[i]!r} {b2!r} {c3!r}"'
        if spring == "tension_only":
            words += f' springlength="0 {rest_lengths()[i]!r}"'
        if damping > 0:
            words += f' damping="{damping!r}"'
        return words

    tendons = "".join(f'<spatial name="{t}" width="0.01"{elastic(i)}>\n{_PATHS[t]}\n</spatial>\n'
                      for i, t in enumerate(TENDONS))
    if limit_activation:
        muscle = ('<general name="{t}" tendon="{t}" ctrllimited="true" ctrlrange="0 1" dyntype="muscle" '
                  f'gaintype="muscle" biastype="muscle" dynprm="0.01 0.04 0" gainprm="{_MUSCLE_PRM}" '
                  f'biasprm="{_MUSCLE_PRM}" actlimited="true" actrange="0 1"/>\n')
    else:
        muscle = f'<muscle name="{{t}}" tendon="{{t}}" ctrllimited="true" ctrlrange="0 1" force="{MUSCLE_FORCE!r}"/>\n'
    muscles = "".join(muscle.format(t=t) for t in TENDONS)
    # The joints: hinges about y, limited, damping 1 N·m·s/rad, frictionloss 3 N·m. The knee's
    # ref is -45 deg: qpos0 is the drawn pose, the shank at 45 deg forward.
    hinge = 'type="hinge" axis="0 1 0" limited="true" damping="1" frictionloss="3"'
    return f"""<mujoco model="feedback_leg_{variant}">
<compiler angle="radian"/>
<option timestep="{dt!r}" integrator="{integrator}" solver="Newton" iterations="50" tolerance="1e-10" gravity="0 0 -9.81"/>
<worldbody>
<light pos="0 -3 3" dir="0 1 -1"/>
<geom name="floor" type="plane" pos="0 0 -0.5" size="0 0 0.05" rgba="0.8 0.8 0.8 1"/>
<body name="Chassis" pos="0 0 {v.chassis_z!r}">
{v.sliders}<camera name="{CAMERA}" mode="trackcom" pos="0 -4 0.6" xyaxes="1 0 0 0 0 1"/>
<geom name="Chassis_frame" type="box" size="0.5 0.3 0.25" pos="0 0 1.7" zaxis="0 1 0" mass="0.1" rgba="0.5 0.5 0.6 0.4"/>
<site name="S_M0" pos="0.4 0 1.8"/><site name="S_M2" pos="0.4 0 1.5"/><site name="S_M1" pos="-0.4 0 1.5"/>
<body name="Thigh" pos="0 0 0.5">
<joint name="Hip" {hinge} range="{-math.pi / 3!r} {math.pi / 3!r}"/>
<geom name="Hip" type="cylinder" size="0.1 0.05" zaxis="0 1 0" mass="0.3" rgba="0.3 0.3 0.3 1"/>
<geom name="L0" type="capsule" size="0.045" fromto="0 0 0 0 0 -0.5" density="1000" rgba="0.8 0.5 0.3 1"/>
<site name="S_J0_0" pos="-0.15 0 0"/><site name="S_J0_1" pos="0.15 0 0"/>
<site name="S_L0_0" pos="-0.05 0 -0.1"/><site name="S_L0_1" pos="0.05 0 -0.1"/>
<site name="S_L0_2" pos="-0.1 0 -0.25"/><site name="S_L0_3" pos="0 0 -0.25"/>
<body name="Shank" pos="0 0 -0.5">
<joint name="Knee" {hinge} range="{-math.pi / 2!r} 0" ref="{-math.pi / 4!r}"/>
<geom name="Knee" type="cylinder" size="0.1 0.05" zaxis="0 1 0" mass="0.3" rgba="0.3 0.3 0.3 1"/>
<geom name="L1" type="capsule" size="0.045" fromto="0 0 0 0.34 0 -0.34" density="1000" rgba="0.8 0.5 0.3 1"/>
<site name="S_J1_0" pos="-0.15 0 0"/><site name="S_J1_1" pos="0.15 0 0"/>
<site name="S_L1_0" pos="-0.05 0 -0.1"/><site name="S_L1_1" pos="0.05 0 -0.1"/>
</body>
</body>
</body>
</worldbody>
<tendon>
{tendons}</tendon>
<actuator>
{muscles}</actuator>
</mujoco>
"""


@functools.cache
def rest_lengths() -> tuple[float, float, float]:
    """The springs' rest lengths (T_M0, T_M1, T_M2), m: the tendons' lengths at the straight
    leg (hip 0, knee 0: MuJoCo's spring reference), as MuJoCo compiles them (the same in both
    variants: the chassis carries every origin site). At qpos0 (knee -pi/4) T_M0 is 0.1 pi/4
    shorter and T_M2 as much longer."""
    m = _compile(model_xml("air"))
    return tuple(float(v) for v in m.tendon_lengthspring[:, 1])


@functools.lru_cache(maxsize=32)
def _compile(xml: str) -> mujoco.MjModel:
    # MuJoCo finds each muscle's lengthrange by simulating the leg (~0.1 s): a model of the
    # same text is compiled once, and each caller gets its own copy.
    return mujoco.MjModel.from_xml_string(xml)


@dataclass(frozen=True)
class FeedbackLeg:
    """The kinematic-feedback study's leg (Hip, Knee; muscles T_M0, T_M1, T_M2), 5 ms steps."""

    name: str = "feedback_leg"
    numerics: int = 1
    variants = VARIANTS
    scales_controls = False  # its controls are muscle activations in [0, 1]
    policy_sees_target = True
    published = False  # the published protocols (adaptation, locomotion, elasticity) are the paper leg's
    camera = CAMERA
    feedback_gains = FEEDBACK_GAINS  # closed-loop G2P's default (tendon_rl.algos.g2p.feedback)

    def xml(self, variant: str = "air", stiffness=0.0, **options) -> str:
        return model_xml(variant, stiffness, **options)

    def model(self, variant: str = "air", stiffness=0.0, **options) -> mujoco.MjModel:
        return copy.copy(_compile(self.xml(variant, stiffness, **options)))

    def parts(self, model: mujoco.MjModel | None = None) -> Parts:
        return PARTS

    def target_range(self, joints, joint_range) -> np.ndarray:
        return np.array(TARGET_RANGES, dtype=np.float64)

    def cyclical_target(self, samples: int, dt: float, target_range) -> np.ndarray:
        # The study's fixed task (every feature 1, one loop per 2.5 s), sampled every dt s.
        cycle = feedback_targets.cyclical_cycle(np.ones(feedback_targets.FEATURES), dt=dt)
        return np.resize(cycle, (int(samples), cycle.shape[1])) if samples else np.zeros((0, 2))

    def control_dt(self, timestep: float) -> float:
        return float(timestep)

    def chassis(self, model: mujoco.MjModel) -> np.ndarray:
        return qpos_addresses(model, ("rootx", "rootz"))

    def series(self, model: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray]:
        return np.zeros(0, dtype=int), np.zeros(0)


def make(path=None, joints=None, tendons=None, actuators=None, reach=None) -> FeedbackLeg:
    """The feedback leg of a body config: it takes none of the MJCF bodies' fields."""
    refuse_mjcf_fields("feedback_leg", "body=feedback_leg's are Hip, Knee and T_M0, T_M1, T_M2",
                       "the MJCF bodies; body=feedback_leg's targets span hip ±pi/3, knee [-pi/2, 0]",
                       path, joints, tendons, actuators, reach)
    return FeedbackLeg()
