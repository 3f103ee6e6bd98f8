"""The tendon leg as a gymnasium env: one simulation, the dm_control domain underneath.

    import gymnasium, tendon_rl
    env = gymnasium.make("tendon_rl/TendonLegLocomotion-v0", stiffness=5000)
    env = gymnasium.make("tendon_rl/TendonLegCyclical-v0", body="myoelbow", stiffness=500)
    obs, info = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())

:class:`TendonLegGymEnv` steps :func:`tendon_rl.envs.domain.load`'s environment, so a
task means here exactly what it means there (same physics, reset, observation,
reward and episode length). Observations are the domain's named entries, each a float32
``Box`` (so that normalisers such as stable-baselines3's ``VecNormalize`` take them).
``info["diverged"]`` says whether the simulation diverged; ``terminated`` is an episode
ended by divergence,
``truncated`` one ended by the task's time limit (the dm_control env ends it: no
gymnasium ``TimeLimit`` is added on top).

The ids ``tendon_rl/TendonLeg<Task>-v0`` are registered by :func:`register`, which
``import tendon_rl`` calls; it only records strings, the physics is imported when an
env is made.
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

# gymnasium id -> task of tendon_rl.envs.tasks.TASKS
ENV_IDS: dict[str, str] = {
    "tendon_rl/TendonLegBabble-v0": "babble",
    "tendon_rl/TendonLegCyclical-v0": "cyclical",
    "tendon_rl/TendonLegP2P-v0": "p2p",
    "tendon_rl/TendonLegWalk-v0": "walk",
    "tendon_rl/TendonLegLocomotion-v0": "locomotion",
}

ENTRY_POINT = "tendon_rl.envs.gym:TendonLegGymEnv"
# gymnasium.make_vec(id, num_envs=N, vectorization_mode="vector_entry_point"): N
# simulations in one mujoco.batch (tendon_rl.envs.vector).
VECTOR_ENTRY_POINT = "tendon_rl.envs.vector:make"


def register() -> None:
    """Register the ids of :data:`ENV_IDS` with gymnasium; ids already there are kept."""
    for env_id, task in ENV_IDS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point=ENTRY_POINT, vector_entry_point=VECTOR_ENTRY_POINT,
                               kwargs={"task": task})


class TendonLegGymEnv(gymnasium.Env):
    """A task of :data:`tendon_rl.envs.tasks.TASKS` as a gymnasium env.

    Args:
      task: babble, cyclical, p2p, walk or locomotion.
      stiffness: the parallel tendon stiffness K, N/m.
      body: ``leg`` (the paper's), ``myoelbow``, ``motorfinger``, ``myofinger`` or an MJCF
        body (:func:`tendon_rl.envs.bodies.get`); walk and locomotion are the leg's.
      render_mode: None or ``"rgb_array"`` (needs a MuJoCo GL backend).
      model_options: the model options of :func:`tendon_rl.envs.model.make_model`
        (``tendon_damping``, ``integrator``, ``timestep``).

    ``reset(seed=s)`` reseeds the task's random stream (reset noise, point-to-point
    targets) with ``np.random.RandomState(s)``, as ``domain.load(task, random=s)`` does.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 100}

    def __init__(self, task: str, stiffness: float = 0.0, render_mode: str | None = None, body="leg",
                 **model_options):
        from tendon_rl.envs import domain  # the physics, imported only when an env is made

        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of {', '.join(self.metadata['render_modes'])}; "
                             f"got {render_mode!r}")
        if render_mode is not None:
            from tendon_rl.envs.rendering import check_gl

            check_gl()  # no GL backend: say what to set now, not at the first render()
        self._env = domain.load(task, stiffness, random=None, body=body, **model_options)
        self.task_name = task
        self.render_mode = render_mode
        self.metadata = {**self.metadata,
                         "render_fps": int(round(1.0 / self._env.control_timestep()))}
        self._closed = False
        self._episode_over = True  # step() before the first reset() is an error

        spec = self._env.observation_spec()
        # in the domain's order (not sorted), the order the observations come in
        self.observation_space = spaces.Dict(
            {k: spaces.Box(-np.inf, np.inf, shape=s.shape, dtype=np.float32) for k, s in spec.items()},
            sort_keys=False)
        # the body's action rules (its actuators' control ranges), which every interface asks
        self.action_rules = self.physics.layout.action_rules
        self.action_space = spaces.Box(self.action_rules.low, self.action_rules.high, shape=(self.action_rules.size,),
                                       dtype=np.float32)

    # access to what is underneath --------------------------------------------
    @property
    def dm_env(self):
        """The dm_control ``control.Environment`` this env steps."""
        return self._env

    @property
    def physics(self):
        """The :class:`tendon_rl.envs.domain.Physics` of the simulation."""
        return self._env.physics

    # gymnasium API -------------------------------------------------------------
    def _observation(self, observation: dict) -> dict[str, np.ndarray]:
        return {k: np.asarray(v, dtype=np.float32) for k, v in observation.items()}

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        if seed is not None:
            # base.Task keeps its stream in ``_random`` (read through ``task.random``).
            self._env.task._random = np.random.RandomState(seed)
        time_step = self._env.reset()
        self._episode_over = False
        return self._observation(time_step.observation), {"diverged": False}

    def step(self, action):
        if self._episode_over:
            raise gymnasium.error.ResetNeeded(
                "the episode is over (or never started): call reset() before step()")
        # The task checks the action (the body's rules: shape, NaN/Inf -> ValueError) before
        # touching the state.
        time_step = self._env.step(np.asarray(action))
        obs = self._observation(time_step.observation)
        diverged = bool(self.physics.diverged)
        # A diverged episode ends with discount 0 (terminated); one that reached the
        # time limit ends with discount 1 (truncated).
        terminated = diverged or (time_step.last() and time_step.discount == 0.0)
        truncated = time_step.last() and not terminated
        self._episode_over = time_step.last()
        # Controls outside their actuator's range (the leg's activations outside [0, 1]) are
        # clipped by MuJoCo (gymnasium's Box convention); info says when that happened.
        clipped = bool(self.action_rules.clipped(np.asarray(action)))
        return obs, float(time_step.reward), bool(terminated), bool(truncated), {"diverged": diverged,
                                                                                  "action_clipped": clipped}

    def render(self):
        if self.render_mode == "rgb_array":
            return self._env.physics.render(height=480, width=640, camera_id=self.physics.body.camera)
        return None

    def close(self):
        if not self._closed:
            self._closed = True
            self._env.close()
            if self.render_mode is not None:
                self._env.physics.free()  # releases its rendering contexts
