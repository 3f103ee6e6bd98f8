"""The tasks of the tendon leg, defined once for every interface.

The dm_control domain, the batched TorchRL env and the gymnasium env all take their
variant, episode length, action repeat, reset, observation and reward from here, so a
task means the same thing whichever way it is loaded. Everything works on arrays with a
leading simulation axis ``[N, ...]``; a single simulation is ``N = 1``.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import mujoco
import numpy as np

from tendon_rl import targets
from tendon_rl.envs import bodies
from tendon_rl.envs.actions import ActionRules
from tendon_rl.envs.model import TENDONS, check_choice

# Physics timestep of the published runs: 100 Hz.
PHYSICS_DT = 0.01


@dataclass(frozen=True)
class Task:
    """A task: which body, how long an episode is, what is observed and rewarded."""

    name: str
    variant: str
    time_limit: int  # control steps per episode
    n_sub_steps: int = 1  # physics steps per control step (action repeat)
    reset_noise: bool = False
    description: str = ""

    def target(self, rng, layout: "Layout", control_dt: float) -> np.ndarray | None:
        """The episode's joint-angle target, ``[time_limit, joints]``, or None if it has none
        (``layout``: the body's; ``control_dt``: its control period, s)."""
        return None

    def reward(self, x_before: np.ndarray, obs: dict, target_now: np.ndarray | None,
               control_dt: float) -> np.ndarray:
        """Reward of the step that ended in ``obs``; ``[N]``."""
        return np.zeros(len(obs["joint_pos"]))


@dataclass(frozen=True)
class Tracking(Task):
    """Follow a joint-angle target; reward is minus the squared angle error (rad^2)."""

    def target(self, rng, layout, control_dt) -> np.ndarray:
        # 10 postures over the episode (300 steps each in 3000); ceil: any length is covered
        hold = -(-self.time_limit // 10)
        if self.name == "cyclical":
            return layout.body.cyclical_target(self.time_limit, control_dt, layout.target_range)
        return targets.point_to_point(rng, n_levels=10, hold=hold, ranges=layout.target_range)

    def reward(self, x_before, obs, target_now, control_dt):
        return -np.sum((obs["joint_pos"] - target_now) ** 2, axis=1)


@dataclass(frozen=True)
class Walk(Task):
    """A G2P locomotion attempt: reward is the chassis forward position, m."""

    def reward(self, x_before, obs, target_now, control_dt):
        return obs["chassis_pos"][:, 0].copy()


@dataclass(frozen=True)
class Locomotion(Task):
    """The PPO task: reward is the chassis forward velocity, m/s, over the control step."""

    def reward(self, x_before, obs, target_now, control_dt):
        return (obs["chassis_pos"][:, 0] - x_before) / control_dt


TASKS: dict[str, Task] = {
    t.name: t
    for t in (
        Task("babble", "air", 18000,
             description="3 min in the air for motor babbling (no reward)"),
        Tracking("cyclical", "air", 3000,
                 description="30 s of the 0.7 Hz cyclical joint-angle target"),
        Tracking("p2p", "air", 3000,
                 description="30 s of 10 random postures, each held 3 s"),
        Walk("walk", "walk", 1290,
             description="10 steps of 1.29 s on the slider; reward = chassis x"),
        Locomotion("locomotion", "gantry", 1000, n_sub_steps=5, reset_noise=True,
                   description="PPO locomotion on the gantry: 20 Hz control, 50 s, reward = forward velocity"),
    )
}


def get_task(name: str, body=bodies.DEFAULT) -> Task:
    """The task ``name``, if ``body`` has its variant (the leg's walk and gantry are its own)."""
    check_choice("task", name, tuple(TASKS))
    b = bodies.get(body)
    if TASKS[name].variant not in b.variants:
        raise ValueError(f"task {name} is the leg's (its {TASKS[name].variant} variant); body={b.name} has "
                         f"{', '.join(tasks_of(b))}")
    return TASKS[name]


def tasks_of(body) -> tuple[str, ...]:
    """The tasks ``body`` runs: those of its variants."""
    variants = bodies.get(body).variants
    return tuple(t for t, task in TASKS.items() if task.variant in variants)


@dataclass(frozen=True)
class Layout:
    """Where a body's joints, actuated tendons, actuators (and the leg's chassis) sit in a
    model's arrays, and the constants of its springs."""

    leg: np.ndarray  # qpos (= qvel) indices of the tracked joints (the leg's hip, knee)
    chassis: np.ndarray  # indices of rootx (and rootz), possibly empty
    series: np.ndarray  # indices of the series tendons' stretches (sliders), possibly empty
    lengthspring: np.ndarray  # [m, 2] the parallel springs' dead band (lo = hi: two-way), m
    stiffness_poly: np.ndarray  # [m, 2] their quadratic and cubic terms
    damping: np.ndarray  # [m] the tendons' dampers, N·s/m
    series_stiffness: np.ndarray  # [len(series)] N/m
    body: bodies.Body  # whose layout it is
    joints: tuple[str, ...]  # names of the tracked joints
    tendon_names: tuple[str, ...]  # the tendon actuator i pulls, which carries its spring
    actuator_names: tuple[str, ...]
    tendons: np.ndarray  # tendon ids, [m]
    actuators: np.ndarray  # actuator ids, [m]
    gear: np.ndarray  # each actuator's gear: its tendon pulls with gear x actuator_force
    act: np.ndarray | None  # each actuator's activation in ``act``; None: motors (no state)
    joint_range: np.ndarray  # [n, 2], rad (m for a slide)
    target_range: np.ndarray  # [n, 2]: what the tracking targets span (bodies.target_range)
    ctrlrange: np.ndarray  # [m, 2]

    @classmethod
    def of(cls, model: mujoco.MjModel, body=bodies.DEFAULT) -> "Layout":
        b = bodies.get(body)
        p = b.parts(model)
        # (the leg's parallel springs' tendons come first, then the muscles' paths, if series)
        tendons = np.array([model.tendon(t).id for t in p.tendons])
        series, series_k = b.series(model)
        actuators = np.array([model.actuator(a).id for a in p.actuators])
        actadr = model.actuator_actadr[actuators]
        joint_ids = [model.joint(j).id for j in p.joints]
        return cls(bodies.qpos_addresses(model, p.joints), b.chassis(model), series, model.tendon_lengthspring[tendons].copy(),
                   model.tendon_stiffnesspoly[tendons].copy(), model.tendon_damping[tendons].copy(), series_k,
                   body=b, joints=p.joints, tendon_names=p.tendons, actuator_names=p.actuators,
                   tendons=tendons, actuators=actuators, gear=model.actuator_gear[actuators, 0].copy(),
                   act=None if (actadr < 0).any() else actadr,
                   joint_range=model.jnt_range[joint_ids].copy(),
                   target_range=b.target_range(p.joints, model.jnt_range[joint_ids].copy()),
                   ctrlrange=model.actuator_ctrlrange[actuators].copy())

    @functools.cached_property
    def action_rules(self) -> ActionRules:
        """The body's action rules (shape, range, clipping, the messages naming its
        actuators), which every interface asks."""
        return ActionRules(self.actuator_names, self.ctrlrange, muscles=self.act is not None)

    # How observe() picks the body's entries out of MuJoCo's arrays: a slice (a view, no
    # copy) where they are the first ones in order (the leg's), else the indices.
    @functools.cached_property
    def tendon_index(self) -> slice | np.ndarray:
        return _index(self.tendons)

    @functools.cached_property
    def actuator_index(self) -> slice | np.ndarray:
        return _index(self.actuators)

    @functools.cached_property
    def act_index(self) -> slice | np.ndarray | None:
        return None if self.act is None else _index(self.act)

    @functools.cached_property
    def unit_gear(self) -> bool:
        return bool((self.gear == 1.0).all())


def _index(ids: np.ndarray) -> slice | np.ndarray:
    return slice(0, len(ids)) if np.array_equal(ids, np.arange(len(ids))) else ids


def observation_shapes(layout: Layout, task: Task) -> dict[str, tuple[int, ...]]:
    """Names and per-simulation shapes of the observation entries (:func:`observation_names`
    names their elements by the body's joints, tendons and actuators)."""
    n, m = len(layout.leg), len(layout.tendons)
    shapes = {
        "joint_pos": (n,),  # joint angles (the leg's hip, knee), rad
        "joint_vel": (n,),  # rad/s
        "tendon_length": (m,),  # m
        "tendon_force": (m,),  # total tension (muscle + spring + damper), N
        "activation": (m,),  # muscle activations (a motor's: its control)
        "muscle_force": (m,),  # the muscles' (actuators') tension, N
        "spring_force": (m,),  # the parallel springs' tension, N (negative: a two-way spring pushing)
        "elastic_energy": (m,),  # stored in each tendon's springs (parallel + series), J
    }
    if len(layout.chassis):
        shapes["chassis_pos"] = (len(layout.chassis),)  # rootx (, rootz), m
        shapes["chassis_vel"] = (len(layout.chassis),)
    if isinstance(task, Tracking):
        shapes["target"] = (n,)  # the posture wanted after the next step
    return shapes


def observation_names(layout: Layout, task: Task) -> dict[str, tuple[str, ...]]:
    """What each element of each observation entry is, named from the model."""
    per = {"joint_pos": layout.joints, "joint_vel": layout.joints, "target": layout.joints,
           "activation": layout.actuator_names, "muscle_force": layout.actuator_names,
           "chassis_pos": ("rootx", "rootz"), "chassis_vel": ("rootx", "rootz")}
    return {k: tuple(per.get(k, layout.tendon_names)[:s[0]]) for k, s in observation_shapes(layout, task).items()}


def spring_tension(layout: Layout, stiffness, length) -> tuple[np.ndarray, np.ndarray]:
    """The parallel springs' tension, N, and stored energy, J, ``[N, 3]``, by MuJoCo's law:
    no force inside the dead band [lo, hi], else K·x + b·x² + c·x³ for x the length
    beyond it (lo = hi = L0 for the two-way spring)."""
    lo, hi = layout.lengthspring[:, 0], layout.lengthspring[:, 1]
    # The stretch past hi plus the compression past lo (at most one is nonzero, as lo <= hi;
    # fmax/fmin take 0 for NaN): the nested np.where of it, bit for bit, at half the cost.
    x = np.fmax(length - hi, 0.0) + np.fmin(length - lo, 0.0)
    tension = stiffness * x
    energy = 0.5 * stiffness * x * x
    if layout.stiffness_poly.any():
        b, c = layout.stiffness_poly[:, 0], layout.stiffness_poly[:, 1]
        tension = tension + b * x * x + c * x**3
        energy = energy + b * x**3 / 3 + c * x**4 / 4
    return tension, energy


def observe(layout: Layout, qpos, qvel, act, ten_length, ten_velocity, actuator_force,
            stiffness, ctrl=None) -> dict[str, np.ndarray]:
    """Named observation entries of N simulations from their MuJoCo state (no target).

    ``stiffness`` is K per actuated tendon, ``[N, m]`` or ``[m]`` (the leg's: more may be
    given, the first three are its springs'). An actuator's tendon pulls with
    ``-gear x actuator_force``; the parallel spring adds its tension (:func:`spring_tension`)
    and the damper ``b dL/dt``. With series-elastic tendons the lengths are the
    chassis-to-bone paths', and the stored energy includes the series springs' ½ k s².
    Motors have no activation state: their ``activation`` is the control they apply,
    ``ctrl`` clipped to its range as MuJoCo clips it (an out-of-range action is observed as
    the clipped action it steps as).
    """
    n, t = len(layout.tendons), layout.tendon_index
    length, velocity = ten_length[:, t], ten_velocity[:, t]
    muscle = -actuator_force[:, layout.actuator_index]
    if not layout.unit_gear:
        muscle = muscle * layout.gear
    spring, energy = spring_tension(layout, stiffness[..., :n], length)
    if len(layout.series):
        s = qpos[:, layout.series]
        energy = energy + 0.5 * layout.series_stiffness * s * s
    if layout.act is None:
        activation = np.clip(ctrl[:, layout.actuators], layout.ctrlrange[:, 0], layout.ctrlrange[:, 1])
    else:
        activation = np.array(act[:, layout.act_index])
    obs = {
        "joint_pos": qpos[:, layout.leg],
        "joint_vel": qvel[:, layout.leg],
        "tendon_length": np.array(length),
        "tendon_force": muscle + spring + layout.damping * velocity,
        "activation": activation,
        "muscle_force": np.array(muscle),
        "spring_force": spring,
        "elastic_energy": energy,
    }
    if len(layout.chassis):
        obs["chassis_pos"] = qpos[:, layout.chassis]
        obs["chassis_vel"] = qvel[:, layout.chassis]
    return obs


def energy_returned(elastic_energy) -> np.ndarray:
    """Energy the springs gave back to the leg over a trajectory, J: the sum of the
    decreases of their stored energy, ``[T, ...]`` -> ``[...]`` (per tendon). Over a
    cycle it equals the energy they took up, less what they still hold at its end."""
    e = np.asarray(elastic_energy, dtype=np.float64)
    return np.clip(e[:-1] - e[1:], 0.0, None).sum(axis=0)


def initial_state(model: mujoco.MjModel, task: Task, rng) -> tuple[np.ndarray, np.ndarray]:
    """qpos, qvel at the start of an episode: the initial pose, at rest, or noised.

    The locomotion reset is qpos0 + U(-0.1, 0.1) per coordinate and qvel ~ 0.1 N(0, 1).
    ``rng`` is a numpy Generator or RandomState.
    """
    qpos = model.qpos0.copy()
    qvel = np.zeros(model.nv)
    if task.reset_noise:
        qpos += rng.uniform(-0.1, 0.1, size=model.nq)
        qvel += 0.1 * rng.standard_normal(size=model.nv)
        # Series tendons start unstretched and at rest: noise there would be a jolt.
        series = Layout.of(model).series
        qpos[series], qvel[series] = 0.0, 0.0
    return qpos, qvel


# The leg's muscles, for a check without a layout: activations in [0, 1].
_LEG_ACTIONS = ActionRules(TENDONS, [[0.0, 1.0]] * len(TENDONS), muscles=True)


def check_action(action, shape: tuple[int, ...] | None = None, clip: bool = True,
                 layout: Layout | None = None) -> np.ndarray:
    """Actions as float64 of ``shape`` by ``layout``'s :attr:`Layout.action_rules` (the leg's
    muscles T0, T1, T2 when None): see :meth:`tendon_rl.envs.actions.ActionRules.check`."""
    return (_LEG_ACTIONS if layout is None else layout.action_rules).check(action, shape=shape, clip=clip)


def warning_count(warnings: np.ndarray) -> np.ndarray:
    """Total MuJoCo warnings per simulation from ``[N, mjNWARNING, 2]`` counters."""
    return np.einsum("iw->i", warnings[..., 1])


# A leg joint past +-pi has folded through itself: no real leg gets there. The
# published sweep (K <= 20000, Euler) stays within +-2.11 rad while babbling; K = 1e6
# with Euler chatters past it at its first step without MuJoCo raising a warning.
LEG_ANGLE_LIMIT = np.pi


def diverged(layout: Layout, qpos: np.ndarray, qvel: np.ndarray, warnings_rose: np.ndarray) -> np.ndarray:
    """Which of N simulations diverged in the last step, ``[N]`` bool.

    A simulation has diverged when MuJoCo warned (it then resets the state itself), its
    state is not finite, or a leg joint is past :data:`LEG_ANGLE_LIMIT`.
    """
    rose = np.asarray(warnings_rose, bool)
    # The per-simulation reductions below cost more than the rest of a batched step's numpy:
    # first rule out divergence for the whole batch at once (no warning, every leg joint
    # within the limit, every value too small for a simulation's sum of them to overflow;
    # NaN fails these comparisons), and reduce per simulation only when that fails.
    if (not rose.any() and np.abs(qpos[:, layout.leg]).max() <= LEG_ANGLE_LIMIT
            and np.abs(qpos).max() < 1e300 and np.abs(qvel).max() < 1e300):
        return np.zeros(len(qpos), dtype=bool)
    # max propagates NaN, and NaN <= limit is False: a non-finite angle counts as folded.
    folded = ~(np.abs(qpos[:, layout.leg]).max(axis=1) <= LEG_ANGLE_LIMIT)
    finite = np.isfinite(qpos.sum(axis=1) + qvel.sum(axis=1))
    return rose | folded | ~finite
