"""N simulations of a task as one gymnasium ``VectorEnv``, stepped in C threads by ``mujoco.batch``.

    import gymnasium, tendon_rl
    envs = gymnasium.make_vec("tendon_rl/TendonLegLocomotion-v0", num_envs=64,
                              vectorization_mode="vector_entry_point", stiffness=5000)
    obs, infos = envs.reset(seed=0)
    obs, rewards, terminations, truncations, infos = envs.step(envs.action_space.sample())

It is the fast path for gymnasium-style training loops (CleanRL, or SB3 through
:mod:`tendon_rl.envs.sb3`): one ``mujoco.batch`` step of all N simulations instead of N
dm_control envs stepped one after another in Python. Sub-environment ``i`` behaves
exactly as the single env ``gymnasium.make(id)`` in a ``SyncVectorEnv`` would (tested
step for step): the same spaces, observations, rewards, ``terminated`` (divergence),
``truncated`` (the task's time limit, or ``max_episode_steps``), ``infos``
(``diverged``, ``action_clipped``, each with its ``_key`` mask), seeds (``reset(seed=s)``
seeds sub-environment ``i`` with ``s + i``; a list gives one seed each) and autoreset
(``autoreset_mode``: ``NEXT_STEP`` by default, ``SAME_STEP`` or ``DISABLED``, as
gymnasium's vector envs).

Stiffness is a number or one value per sub-environment, so one vector env can hold a
sweep. The physics and task logic are the batched TorchRL env's
(:class:`tendon_rl.envs.batched.TendonLegEnv`, with clipped actions as gymnasium's Box
convention wants); only the gymnasium conventions are added here.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from tendon_rl.envs import tasks as T
from tendon_rl.envs.batched import TendonLegEnv


def single_spaces(task: T.Task, layout: T.Layout) -> tuple[spaces.Dict, spaces.Box]:
    """The observation and action spaces of one simulation, as the single gymnasium env's."""
    obs = spaces.Dict({k: spaces.Box(-np.inf, np.inf, shape=s, dtype=np.float32)
                       for k, s in T.observation_shapes(layout, task).items()}, sort_keys=False)
    rules = layout.action_rules  # each actuator's control range, in the body's actuator order
    return obs, spaces.Box(rules.low, rules.high, shape=(rules.size,), dtype=np.float32)


class TendonLegVectorEnv(VectorEnv):
    """``num_envs`` simulations of ``task`` as a gymnasium ``VectorEnv``.

    Args:
      task: babble, cyclical, p2p, walk or locomotion.
      num_envs: number of sub-environments, >= 1.
      stiffness: K in N/m, a number or one value per sub-environment.
      autoreset_mode: an ``AutoresetMode`` or its value (``"NextStep"``, ``"SameStep"``,
        ``"Disabled"``).
      max_episode_steps: end episodes (``truncated``) after this many steps, as
        ``gymnasium.make(..., max_episode_steps=)`` does; None: the task's time limit.
      render_mode: None (the vector env does not render; a ``sync`` vector env of
        ``render_mode="rgb_array"`` envs does).
      nthread: ``mujoco.batch`` threads (default: one per CPU, at most ``num_envs``).
      model_options: ``body`` and the model options of :func:`tendon_rl.envs.model.make_model`.
    """

    def __init__(self, task: str, num_envs: int = 1, stiffness=0.0,
                 autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP,
                 max_episode_steps: int | None = None, render_mode: str | None = None,
                 nthread: int | None = None, **model_options):
        if render_mode is not None:
            raise ValueError(f"render_mode must be None for the vector env (got {render_mode!r}); to render, "
                             "use vectorization_mode='sync' with render_mode='rgb_array'")
        try:
            mode = AutoresetMode(autoreset_mode)
        except ValueError:
            raise ValueError(f"autoreset_mode must be one of {', '.join(m.value for m in AutoresetMode)}; "
                             f"got {autoreset_mode!r}") from None
        if max_episode_steps is not None and (isinstance(max_episode_steps, bool) or not
                                              isinstance(max_episode_steps, (int, np.integer)) or max_episode_steps < 1):
            raise ValueError(f"max_episode_steps must be None or an integer >= 1; got {max_episode_steps!r}")
        self._core = TendonLegEnv(task, stiffness=stiffness, num_envs=num_envs, nthread=nthread,
                                  clip_actions=True, **model_options)
        self.task = self._core.task
        self.num_envs = n = self._core.num_envs
        self.autoreset_mode = mode
        self.max_episode_steps = max_episode_steps
        self.render_mode = None
        self.metadata = {"autoreset_mode": mode, "render_modes": [],
                         "render_fps": int(round(1.0 / self._core.control_dt))}
        self.single_observation_space, self.single_action_space = single_spaces(self.task, self._core.layout)
        self.observation_space = batch_space(self.single_observation_space, n)
        self.action_space = batch_space(self.single_action_space, n)
        # One stream per sub-environment, the single env's: a RandomState, seeded by
        # reset(seed=...), from the OS until then (as dm_control's random=None).
        self._core.set_streams(np.arange(n), [np.random.RandomState() for _ in range(n)])
        self.action_rules = self._core.action_rules  # the body's (shape, range, clipping)
        self._autoreset = np.zeros(n, dtype=bool)
        self._started = False

    @property
    def stiffness(self) -> np.ndarray:
        """Per-sub-environment K, N/m (read-only; :meth:`set_stiffness` changes it)."""
        return self._core.stiffness

    def set_stiffness(self, stiffness) -> None:
        """Change K at runtime, a number or one value per sub-environment."""
        self._core.set_stiffness(stiffness)

    # gymnasium VectorEnv -----------------------------------------------------
    def _observations(self, obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        return {k: np.asarray(obs[k], dtype=np.float32) for k in self.single_observation_space}

    def _seeds(self, seed) -> list:
        if seed is None:
            return [None] * self.num_envs
        if isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            return [int(seed) + i for i in range(self.num_envs)]
        seeds = list(seed)
        if len(seeds) != self.num_envs:
            raise ValueError(f"seed must be None, an integer or a list of num_envs={self.num_envs} seeds; "
                             f"got {len(seeds)} seeds")
        return seeds

    def reset(self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None):
        seeds = self._seeds(seed)
        super().reset(seed=seeds[0])
        mask = np.ones(self.num_envs, dtype=bool)
        if options is not None and "reset_mask" in options:
            mask = options["reset_mask"]
            if not (isinstance(mask, np.ndarray) and mask.dtype == np.bool_ and mask.shape == (self.num_envs,)
                    and mask.any()):
                raise ValueError(f"options['reset_mask'] must be a numpy bool array of shape ({self.num_envs},) "
                                 f"with at least one True; got {mask!r}")
            if not self._started:
                raise ValueError("options['reset_mask'] needs a first reset() of every sub-environment")
        ids = np.flatnonzero(mask)
        seeded = [i for i in ids if seeds[i] is not None]
        self._core.set_streams(seeded, [np.random.RandomState(seeds[i]) for i in seeded])
        fresh = self._observations(self._core.restart(ids))
        self._autoreset[ids] = False
        self._started = True
        if mask.all():
            self._obs = fresh
        else:
            for k, v in self._obs.items():
                v[ids] = fresh[k][ids]
        return {k: v.copy() for k, v in self._obs.items()}, {"diverged": np.zeros(self.num_envs, dtype=bool),
                                                             "_diverged": mask.copy()}

    def step(self, actions):
        if not self._started:
            raise ValueError("call reset() before step()")
        # A wrong shape, NaN or Inf: a ValueError naming the body's actuators, before the state changes.
        a = self.action_rules.check(actions, shape=self.action_space.shape)
        if self.autoreset_mode == AutoresetMode.DISABLED and self._autoreset.any():
            raise ValueError(f"sub-environments {np.flatnonzero(self._autoreset).tolist()} ended their episode; "
                             "with autoreset_mode=Disabled, reset them (reset(options={'reset_mask': ...})) "
                             "before stepping")
        clipped = self.action_rules.clipped(a)  # out of the actuators' control ranges
        obs, reward, done = self._core.advance(a)
        obs = self._observations(obs)
        terminated, truncated = done[:, 1].copy(), done[:, 2].copy()
        if self.max_episode_steps is not None:
            truncated |= self._core.episode_steps >= self.max_episode_steps  # as gymnasium's TimeLimit
        diverged = self._core.diverged.copy()
        stepped = np.ones(self.num_envs, dtype=bool)
        infos: dict[str, Any] = {}
        if self.autoreset_mode == AutoresetMode.NEXT_STEP and self._autoreset.any():
            # Those that ended last step start again instead: the reset observation,
            # reward 0, not done; their action is not used (their step is overwritten).
            stepped = ~self._autoreset
            self._restart(np.flatnonzero(self._autoreset), obs)
            reward[~stepped] = 0.0
            terminated[~stepped] = truncated[~stepped] = diverged[~stepped] = False
        elif self.autoreset_mode == AutoresetMode.SAME_STEP and (terminated | truncated).any():
            # Those that end now start again at once; what they ended with goes in infos.
            ended = terminated | truncated
            final_obs = np.full(self.num_envs, None, dtype=object)
            for i in np.flatnonzero(ended):
                final_obs[i] = {k: v[i].copy() for k, v in obs.items()}
            infos.update(final_obs=final_obs, _final_obs=ended.copy(),
                         final_info={"diverged": diverged & ended, "_diverged": ended.copy(),
                                     "action_clipped": clipped & ended, "_action_clipped": ended.copy()},
                         _final_info=ended.copy())
            self._restart(np.flatnonzero(ended), obs)
            stepped, diverged[ended] = ~ended, False
        infos.update(diverged=diverged, _diverged=np.ones(self.num_envs, dtype=bool))
        if stepped.any():
            infos.update(action_clipped=clipped & stepped, _action_clipped=stepped)
        self._autoreset = terminated | truncated
        self._obs = obs
        return {k: v.copy() for k, v in obs.items()}, reward.astype(np.float64), terminated, truncated, infos

    def _restart(self, ids: np.ndarray, obs: dict[str, np.ndarray]) -> None:
        """Reset sub-environments ``ids`` (their streams go on) and put their first
        observation into ``obs``."""
        fresh = self._observations(self._core.restart(ids))
        for k, v in obs.items():
            v[ids] = fresh[k][ids]

    def render(self):
        return None


def make(num_envs: int = 1, **kwargs) -> TendonLegVectorEnv:
    """The ``vector_entry_point`` of the registered ids: ``gymnasium.make_vec`` calls it
    with ``num_envs`` and the id's kwargs (``task``) plus the caller's."""
    return TendonLegVectorEnv(num_envs=num_envs, **kwargs)
