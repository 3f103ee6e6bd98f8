"""The tendon leg as a dm_control suite-style domain.

    from tendon_rl.envs import domain
    env = domain.SUITE["cyclical"](stiffness=7000)
    env = domain.load("locomotion", stiffness=5000, random=0)
    env = domain.SUITE["locomotion"](stiffness=5000, time_limit=10.0, random=0,
                                     environment_kwargs={"control_timestep": 0.02,
                                                         "flat_observation": True})

Each factory takes what dm_control's suite factories take (``time_limit`` in seconds,
``random``, ``environment_kwargs`` for ``control.Environment``) and the physical
parameters (``stiffness=`` and the model options of :func:`tendon_rl.envs.model.make_model`),
and returns a ``control.Environment``. The
tasks' logic lives in :mod:`tendon_rl.envs.tasks`, shared with the other interfaces.
"""

from __future__ import annotations

import collections
import dataclasses
import functools
import math

import numpy as np
from dm_control.rl import control
from dm_control.suite import base
from dm_control.utils import containers
from dm_env import specs
from dm_control import mujoco as dm_mujoco

from tendon_rl.envs import bodies, rendering
from tendon_rl.envs import tasks as T
from tendon_rl.envs.model import check_tendon_stiffness, make_model, model_xml

SUITE = containers.TaggedTasks()


def get_model_and_assets(variant: str = "air", stiffness: float = 0.0, **options):
    """MJCF text of the leg and its (no) assets."""
    return model_xml(variant, stiffness, **options), {}


class Physics(dm_mujoco.Physics):
    """The leg's physics, with named accessors.

    A step whose MuJoCo warnings rise (a diverging simulation; MuJoCo then resets the
    state) does not raise: it sets :attr:`diverged`, and the task ends the episode
    (discount 0). Divergence is not an observation: normalisers and flat observations
    see only real-valued entries.
    """

    diverged = False
    body = bodies.get()  # the leg; load() sets another body's

    def step(self, nstep: int = 1) -> None:
        warned = False
        try:
            super().step(nstep)
        except control.PhysicsError:
            warned = True
        d = self.data
        self.diverged = self.diverged or bool(
            T.diverged(self.layout, d.qpos[None], d.qvel[None], np.array([warned]))[0])

    def after_reset(self):
        self.diverged = False
        super().after_reset()

    def _make_rendering_contexts(self):
        # dm_control makes its GL context here. Without a backend MuJoCo raises, and
        # a second try aborts the process: ask first, and remember a failure.
        rendering.check_gl()
        try:
            super()._make_rendering_contexts()
        except Exception as e:
            raise rendering.failed(e) from e

    # Copies (physics.copy(), pickle, copy.deepcopy of an env) continue the trajectory.
    # dm_control restores MjData and runs forward with actuation disabled, which leaves
    # the muscles' velocity and force at zero, and the (legacy) next step integrates with
    # them: recompute everything with actuation on, and carry the divergence flag.
    def _reload_from_data(self, data):
        super()._reload_from_data(data)
        self.forward()

    def copy(self, share_model: bool = False) -> "Physics":
        new = super().copy(share_model=share_model)
        new.diverged, new.body = self.diverged, self.body
        return new

    def __getstate__(self):
        return {"data": super().__getstate__(), "diverged": self.diverged, "body": self.body}

    def __setstate__(self, state):
        self.body = state.get("body", bodies.get())
        super().__setstate__(state["data"])
        self.diverged = state["diverged"]

    @functools.cached_property
    def layout(self) -> T.Layout:
        return T.Layout.of(self.model.ptr, self.body)

    @property
    def stiffness(self) -> np.ndarray:
        """Parallel tendon stiffness K of each tendon, N/m (writable)."""
        return self.named.model.tendon_stiffness[list(self.layout.tendon_names)]

    def set_stiffness(self, stiffness) -> None:
        """K, N/m: one number for the body's tendons, or one per tendon (the leg's T0, T1, T2)."""
        names = list(self.layout.tendon_names)
        self.named.model.tendon_stiffness[names] = check_tendon_stiffness(stiffness, tendons=names)

    def joint_angles(self) -> np.ndarray:
        return self.named.data.qpos[list(self.layout.joints)].copy()

    def joint_velocities(self) -> np.ndarray:
        return self.named.data.qvel[list(self.layout.joints)].copy()

    def tendon_lengths(self) -> np.ndarray:
        return self.named.data.ten_length[list(self.layout.tendon_names)].copy()

    def activations(self) -> np.ndarray:
        return self.data.act.copy()

    def chassis_x(self) -> float:
        """Forward position of the chassis, m (0 for the fixed ``air`` body)."""
        layout = self.layout
        return float(self.data.qpos[layout.chassis[0]]) if len(layout.chassis) else 0.0

    def observe(self) -> dict[str, np.ndarray]:
        """The named observation entries shared with the other interfaces (no target)."""
        m, d = self.model, self.data
        obs = T.observe(self.layout, d.qpos[None], d.qvel[None], d.act[None], d.ten_length[None],
                        d.ten_velocity[None], d.actuator_force[None], m.tendon_stiffness[self.layout.tendons],
                        ctrl=d.ctrl[None])
        return {k: v[0] for k, v in obs.items()}

    def tendon_forces(self) -> np.ndarray:
        """Total tension of each tendon (muscle + spring + damper), N."""
        return self.observe()["tendon_force"]


class LegTask(base.Task):
    """A task of :data:`tendon_rl.envs.tasks.TASKS` as a dm_control Task."""

    flat_observation = False  # set by load(): the spec is then dm_control's flat one

    def __init__(self, task: T.Task, random=None):
        self.spec = task
        self._target = None
        self._step = 0
        self._x_before = 0.0
        super().__init__(random=random)

    def initialize_episode(self, physics: Physics):
        qpos, qvel = T.initial_state(physics.model.ptr, self.spec, self.random)
        physics.data.qpos[:] = qpos
        physics.data.qvel[:] = qvel
        physics.data.act[:] = 0.0
        physics.data.ctrl[:] = 0.0
        self._target = self.spec.target(self.random, physics.layout, physics.timestep() * self.spec.n_sub_steps)
        super().initialize_episode(physics)
        # After super(): base.Task.initialize_episode calls after_step, which counts a step.
        self._step = 0

    def before_step(self, action, physics: Physics):
        layout = physics.layout
        rules = layout.action_rules
        a = rules.check(action, shape=(rules.size,))  # the body's rules, before anything changes
        self._x_before = physics.chassis_x()
        # the body's actuators, in its order (the leg's: all of them); any others rest
        physics.data.ctrl[:] = 0.0
        physics.data.ctrl[layout.actuators] = a

    def action_spec(self, physics: Physics):
        """Each actuator's control range, named by the body's actuators in action order
        (tab-separated, as dm_control's composer names one)."""
        rules = physics.layout.action_rules
        return specs.BoundedArray((rules.size,), np.float64, rules.ctrlrange[:, 0], rules.ctrlrange[:, 1],
                                  name="\t".join(rules.names))

    def after_step(self, physics: Physics):
        self._step += 1

    def observation_spec(self, physics: Physics):
        """The spec of :meth:`get_observation`, declared rather than inferred.

        dm_control infers a spec from ``get_observation`` when a task does not declare
        one; before the first reset a tracking task has no target yet, so the inferred
        spec would lack ``target`` (and TorchRL's wrapper, which reads the spec at
        construction, would then fail on the first reset).
        """
        obs = collections.OrderedDict(
            (k, specs.Array(shape, np.float64, name=k))
            for k, shape in T.observation_shapes(physics.layout, self.spec).items())
        if self.flat_observation:  # dm_control flattens the observations, not a declared spec
            size = sum(int(np.prod(a.shape)) for a in obs.values())
            return collections.OrderedDict(
                [(control.FLAT_OBSERVATION_KEY,
                  specs.Array((size,), np.float64, name=control.FLAT_OBSERVATION_KEY))])
        return obs

    def _target_at(self, step: int) -> np.ndarray:
        return self._target[min(step, len(self._target) - 1)]

    def get_observation(self, physics: Physics):
        obs = collections.OrderedDict(physics.observe())
        if self._target is not None:
            obs["target"] = self._target_at(self._step)
        return obs

    def get_reward(self, physics: Physics) -> float:
        if physics.diverged:
            return 0.0
        obs = {k: v[None] for k, v in physics.observe().items()}
        target = None if self._target is None else self._target_at(self._step - 1)[None]
        return float(self.spec.reward(np.array([self._x_before]), obs, target,
                                      physics.timestep() * self.spec.n_sub_steps)[0])

    def get_termination(self, physics: Physics):
        return 0.0 if physics.diverged else None


def load(task: str, stiffness=0.0, time_limit: float | None = None, random=None,
         environment_kwargs: dict | None = None, body="leg", **options) -> control.Environment:
    """A dm_control environment of ``task`` (see :data:`SUITE`), by the suite's conventions.

    Args:
      stiffness, options: the model's parameters (:func:`tendon_rl.envs.model.make_model`).
      body: ``leg`` (the paper's), ``myoelbow``, ``motorfinger``, ``myofinger`` or an MJCF
        body (:func:`tendon_rl.envs.bodies.get`); the leg's walk and locomotion tasks are its own.
      time_limit: episode length in seconds, as in dm_control's suite; None: the task's own
        (its number of control steps, whatever the control timestep); ``float("inf")``: none.
      random: the task's random stream: a seed, a ``np.random.RandomState`` or None.
      environment_kwargs: keywords of ``control.Environment``: ``control_timestep`` (s,
        a multiple of the physics timestep) or ``n_sub_steps`` (default: the task's action
        repeat), ``flat_observation``, ``legacy_step``.
    """
    b = bodies.get(body)
    spec = T.get_task(task, b)
    env_kwargs = dict(environment_kwargs or {})
    if "time_limit" in env_kwargs:
        raise TypeError("give time_limit as load()'s own keyword (seconds), not in environment_kwargs")
    xml = b.xml(spec.variant, stiffness, **options)
    if xml is not None:
        physics = Physics.from_xml_string(xml, {})
    else:
        physics = Physics.from_model(dm_mujoco.wrapper.MjModel(make_model(stiffness=stiffness, body=b, **options)))
    physics.body = b
    skip = bodies.frame_skip(b, physics.timestep())
    if skip != 1:  # its control period: several physics steps, as in the batched env
        spec = dataclasses.replace(spec, n_sub_steps=spec.n_sub_steps * skip)
    if "control_timestep" in env_kwargs and "n_sub_steps" in env_kwargs:
        raise ValueError("Both n_sub_steps and control_timestep were supplied.")
    if "control_timestep" in env_kwargs:
        n_sub_steps = control.compute_n_steps(env_kwargs.pop("control_timestep"), physics.timestep())
    else:
        n_sub_steps = int(env_kwargs.pop("n_sub_steps", spec.n_sub_steps))
    control_dt = physics.timestep() * n_sub_steps
    steps = spec.time_limit
    if time_limit is not None:
        try:
            t = float(time_limit)
        except (TypeError, ValueError):
            t = float("nan")
        if not t > 0:  # NaN too
            raise ValueError(f"time_limit must be a number of seconds > 0 (or inf); got {time_limit!r}")
        # dm_control ends an episode at the first step >= time_limit / control timestep.
        steps = None if t == float("inf") else max(1, math.ceil(t / control_dt - 1e-9))
    # The task in the control steps asked for: its targets and reward follow them.
    spec = dataclasses.replace(spec, n_sub_steps=n_sub_steps, time_limit=steps or spec.time_limit)
    leg_task = LegTask(spec, random=random)
    leg_task.flat_observation = bool(env_kwargs.get("flat_observation", False))
    # Half a step short of the limit, so that float rounding of time_limit /
    # control_timestep cannot add or drop a step.
    return control.Environment(
        physics, leg_task, time_limit=float("inf") if steps is None else (steps - 0.5) * control_dt,
        n_sub_steps=n_sub_steps, **env_kwargs)


def _factory(name: str):
    def factory(stiffness=0.0, time_limit: float | None = None, random=None,
                environment_kwargs: dict | None = None, body="leg", **options):
        return load(name, stiffness, time_limit=time_limit, random=random,
                    environment_kwargs=environment_kwargs, body=body, **options)
    factory.__name__ = name
    factory.__doc__ = (f"{T.TASKS[name].description}. Keywords: those of dm_control's suite factories "
                       "(time_limit in s, random, environment_kwargs) and the model's (see load).")
    return factory


for _name in T.TASKS:
    SUITE.add("benchmarking" if _name != "babble" else "data")(_factory(_name))
