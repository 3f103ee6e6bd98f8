"""N simulations of the leg as one TorchRL env, stepped in C threads by ``mujoco.batch``.

    env = make_env("locomotion", stiffness=[0, 2000, 7000], num_envs=3, seed=0)
    td = env.rollout(1000)

Stiffness is a scalar or one value per simulation, so one batch can hold a whole
sweep. Observations are named entries (see :func:`tendon_rl.envs.tasks.observation_shapes`).
``diverged`` (torch.bool) is a done-side entry, next to ``done``, ``terminated`` and
``truncated``: a simulation that diverges ends its episode (``terminated``) with
``diverged`` set, while the others go on.
"""

from __future__ import annotations

import copy
import dataclasses
import os

import mujoco
import numpy as np
import torch
from mujoco import batch as mjbatch
from tensordict import TensorDict
from torchrl.data import Binary, Bounded, Composite, Unbounded
from torchrl.envs import EnvBase

from tendon_rl import seeding
from tendon_rl.envs import bodies
from tendon_rl.envs import tasks as T
from tendon_rl.envs.delay import NOW, SensorDelay, check_delay
from tendon_rl.envs.model import TENDONS, check_stiffness, check_tendon_stiffness, make_model

_VEL = mujoco.mjtStage.mjSTAGE_VEL.value
_NONE = mujoco.mjtStage.mjSTAGE_NONE.value


def _stiffness_per_sim(stiffness, num_envs: int, tendons=TENDONS) -> np.ndarray:
    """K per simulation and tendon, ``[num_envs, m]``, from a number (everywhere), a list
    of num_envs numbers (one per simulation), m numbers (one per tendon of the body, the
    leg's T0, T1, T2, every simulation; when num_envs is m, a flat list is one per
    simulation), or ``[num_envs][m]`` (each simulation its own)."""
    values = np.asarray(stiffness, dtype=object)
    n = len(tendons)
    count = "three" if n == 3 else str(n)
    message = (f"stiffness must be a number or a list of num_envs={num_envs} numbers, or {count} numbers "
               f"({', '.join(tendons)}), or num_envs lists of {count}")
    if values.ndim == 2 and values.shape[1] == n and values.shape[0] in (1, num_envs):
        k = np.array([check_tendon_stiffness(list(row), tendons=tendons) for row in values], dtype=np.float64)
    elif values.ndim <= 1 and values.size in (1, num_envs):
        k = np.array([check_stiffness(v) for v in np.atleast_1d(values)], dtype=np.float64)[:, None]
    elif values.ndim == 1 and values.size == n:
        k = np.array(check_tendon_stiffness(list(values), tendons=tendons), dtype=np.float64)[None]
    else:
        raise ValueError(f"{message}; got shape {values.shape}")
    return np.broadcast_to(k, (num_envs, n)).copy()


class TendonLegEnv(EnvBase):
    """``num_envs`` independent simulations of one task, ``batch_size=[num_envs]``.

    Each simulation has its own random stream (reset noise, point-to-point targets),
    spawned from ``seed``, or from ``seed[i]`` alone when a seed per simulation is given
    (then a simulation behaves the same in any batch); actions hold one control per
    actuator of the body (the leg's muscle activations, in [0, 1]), by the body's rules
    (:attr:`action_rules`): one outside its actuator's control range is an error, unless
    ``clip_actions`` (then it is clipped to that range, as in the published runs).
    ``sensor_delay``: the observations' delay, in control steps (:mod:`tendon_rl.envs.delay`).
    """

    def __init__(self, task: str, stiffness=0.0, num_envs: int = 1, seed=None,
                 nthread: int | None = None, device="cpu", clip_actions: bool = False, body="leg",
                 sensor_delay: int = 0, **model_options):
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs must be an integer >= 1; got {num_envs!r}")
        sensor_delay = check_delay(sensor_delay)
        self.body = bodies.get(body)
        self.task = T.get_task(task, self.body)
        # What a copy is built from (see __reduce__); the seed is filled in below.
        self._init_args = dict(task=task, stiffness=stiffness, num_envs=num_envs, nthread=nthread,
                               device=device, clip_actions=clip_actions, body=self.body, sensor_delay=sensor_delay,
                               **model_options)
        self.clip_actions = bool(clip_actions)
        self.num_envs = n = int(num_envs)
        super().__init__(device=device, batch_size=torch.Size([n]))
        self.model = make_model(self.task.variant, 0.0, body=self.body, **model_options)
        self.layout = T.Layout.of(self.model, self.body)
        k = _stiffness_per_sim(stiffness, n, self.layout.tendon_names)
        # A body whose physics steps faster than its control holds each action for several steps.
        skip = bodies.frame_skip(self.body, self.model.opt.timestep)
        if skip != 1:
            self.task = dataclasses.replace(self.task, n_sub_steps=self.task.n_sub_steps * skip)
        self.control_dt = self.model.opt.timestep * self.task.n_sub_steps
        if nthread is None:
            nthread = min(n, os.cpu_count() or 1)
        # persistent: each simulation keeps its MjData, so the velocity stage that
        # makes tendon lengths and velocities current after a step costs nothing.
        self.sim = mjbatch.Batch(self.model, n, nthread=nthread, persistent=True)
        # K of the parallel springs (the leg's muscles' own paths, with series tendons,
        # have none): a view where they are the model's first tendons, else written through _set_k.
        self._tendon_stiffness = self.sim.expand("tendon_stiffness")
        self._stiffness = self._tendon_stiffness[:, self.layout.tendon_index]
        self._set_k(k)
        # The actuators an action drives (None: all of the model's, in order).
        acts = self.layout.actuators
        self._ctrl_ids = None if np.array_equal(acts, np.arange(self.model.nu)) else acts
        # the body's action rules (shape, range, clipping), which every interface asks
        self.action_rules = self.layout.action_rules
        self._state = {f: self.sim.bind(f) for f in ("qpos", "qvel", "act", "ctrl")}
        self._derived = {f: self.sim.bind(f) for f in ("ten_length", "ten_velocity", "actuator_force")}
        self._steps = np.zeros(n, dtype=np.int64)
        self._warnings = np.zeros(n)
        self._diverged = np.zeros(n, dtype=bool)
        self._targets = None
        self._resuming = None  # the observation set_state left for the next reset
        self._delay = SensorDelay(sensor_delay, n) if sensor_delay else None
        self._seed_streams(seed)
        self._make_specs()
        self._reset_sims(np.arange(n))

    def _set_k(self, k: np.ndarray) -> None:
        self._stiffness[:] = k
        if not isinstance(self.layout.tendon_index, slice):
            self._tendon_stiffness[:, self.layout.tendons] = k

    @property
    def stiffness(self) -> np.ndarray:
        """Per-simulation K, N/m: ``[num_envs]`` when each simulation's tendons
        share one, else ``[num_envs, m]`` (read-only; use :meth:`set_stiffness`)."""
        k = self.tendon_stiffness
        return k[:, 0] if (k == k[:, :1]).all() else k

    @property
    def tendon_stiffness(self) -> np.ndarray:
        """K per simulation and tendon (the leg's T0, T1, T2), N/m ``[num_envs, m]`` (read-only)."""
        out = self._stiffness.view()
        out.flags.writeable = False
        return out

    def set_stiffness(self, stiffness) -> None:
        """Change K at runtime: any of the shapes the constructor takes."""
        self._set_k(_stiffness_per_sim(stiffness, self.num_envs, self.layout.tendon_names))

    # specs ---------------------------------------------------------------
    def _make_specs(self):
        n = self.num_envs
        shapes = T.observation_shapes(self.layout, self.task)
        if self._delay is not None:
            shapes[NOW] = shapes["joint_pos"]
        self._obs_keys = list(shapes)
        self._obs_sizes = [s[0] for s in shapes.values()]
        self.observation_spec = Composite(
            {k: Unbounded(shape=(n, *s), dtype=torch.float32) for k, s in shapes.items()},
            shape=(n,),
        )
        # each actuator's control range, as the body's rules hold it in float32
        m, rules = self.action_rules.size, self.action_rules
        self.action_spec = Bounded(low=torch.from_numpy(rules.low.copy()).expand(n, m),
                                   high=torch.from_numpy(rules.high.copy()).expand(n, m),
                                   shape=(n, m), dtype=torch.float32)
        # What each step draws against, read once: a spec lookup costs about as much as the check.
        self._action_shape = tuple(self.action_spec.shape)
        self._action_low, self._action_high = self.action_spec.space.low, self.action_spec.space.high
        self._action_span = self._action_high - self._action_low
        # [0, 1) is the draw itself: no affine map (it would give the same numbers, slower)
        self._unit_actions = rules.common == (0.0, 1.0)
        self.reward_spec = Unbounded(shape=(n, 1), dtype=torch.float32)
        self.done_spec = Composite(
            {k: Binary(n=1, shape=(n, 1), dtype=torch.bool)
             for k in ("done", "terminated", "truncated", "diverged")},
            shape=(n,),
        )

    # seeding -------------------------------------------------------------
    def _seed_streams(self, seed) -> None:
        # No seed: fresh OS entropy, as gymnasium and TorchRL do, so unseeded copies are
        # never silently the same; ``self.seed`` keeps what was drawn, to repeat the run.
        if seed is None:
            seed = int(np.random.SeedSequence().entropy)
        self._rngs = seeding.generators(seed, self.num_envs, seeding.ENV)
        self.seed = seed
        self._init_args["seed"] = seed

    def _set_seed(self, seed) -> None:
        """``env.set_seed(s)`` (TorchRL's EnvBase: it returns the next seed, which a
        ParallelEnv hands to its next worker) puts the env where ``make_env(..., seed=s)``
        starts: new streams, and every simulation at the start of an episode drawn from them."""
        self._seed_streams(seed)
        self._resuming = None
        self._reset_sims(np.arange(self.num_envs))

    def set_streams(self, ids, streams) -> None:
        """Give simulations ``ids`` the random ``streams`` (one ``np.random.Generator`` or
        ``RandomState`` each), which their resets draw from from now on (reset noise,
        point-to-point targets). The gymnasium vector env gives each sub-environment the
        single env's ``RandomState(seed)`` this way. Nothing is reset: :meth:`restart` them."""
        ids = np.asarray(ids, dtype=np.int64).reshape(-1)
        streams = list(streams)
        if len(streams) != len(ids):
            raise ValueError(f"streams must hold one random stream per simulation of ids ({len(ids)}); "
                             f"got {len(streams)}")
        if len(ids) and not (0 <= ids.min() and ids.max() < self.num_envs):
            raise ValueError(f"ids must be simulations of this env, 0 to {self.num_envs - 1}; got {ids.tolist()}")
        for i, stream in zip(ids, streams):
            if not isinstance(stream, (np.random.Generator, np.random.RandomState)):
                raise ValueError(f"streams must be numpy Generators or RandomStates; got {type(stream).__name__}")
            self._rngs[i] = stream

    @property
    def episode_steps(self) -> np.ndarray:
        """Control steps each simulation has taken in its episode, ``[num_envs]`` int64 (read-only)."""
        out = self._steps.view()
        out.flags.writeable = False
        return out

    @property
    def diverged(self) -> np.ndarray:
        """Which simulations diverged in their episode, ``[num_envs]`` bool (read-only): such an
        episode ends, terminated; a reset clears it."""
        out = self._diverged.view()
        out.flags.writeable = False
        return out

    # simulation ----------------------------------------------------------
    def _reset_sims(self, ids: np.ndarray) -> None:
        ids = np.asarray(ids, dtype=np.int32)
        self.sim.reset(ids, stage=_NONE)
        qpos, qvel = self._state["qpos"], self._state["qvel"]
        targets = []
        for i in ids:
            qpos[i], qvel[i] = T.initial_state(self.model, self.task, self._rngs[i])
            targets.append(self.task.target(self._rngs[i], self.layout, self.control_dt))
        self._state["act"][ids] = 0.0
        self._state["ctrl"][ids] = 0.0
        if targets and targets[0] is not None:
            if self._targets is None:
                self._targets = np.zeros((self.num_envs, *targets[0].shape))
            self._targets[ids] = np.stack(targets)
        self.sim.forward(ids, stage=_VEL)
        self._steps[ids] = 0
        self._diverged[ids] = False
        self._warnings[ids] = T.warning_count(self.sim.warning[ids])
        if self._delay is not None:
            self._delay.start(ids, self._present())

    def restart(self, ids: np.ndarray) -> dict[str, np.ndarray]:
        """Start new episodes in simulations ``ids`` (each from its own stream, as a
        reset does); the observation entries of every simulation after it, in numpy.
        With :meth:`advance`, the step loop of a trainer that needs no TensorDict per step."""
        self._reset_sims(ids)
        return self._observation()

    def _observation(self) -> dict[str, np.ndarray]:
        """The observation entries as the simulations' sensors report them now."""
        obs = self._present()
        return obs if self._delay is None else self._delay.sensed(self._steps, obs)

    def _present(self) -> dict[str, np.ndarray]:
        """The observation entries of the simulations' present state."""
        d, s = self._derived, self._state
        obs = T.observe(self.layout, s["qpos"], s["qvel"], s["act"], d["ten_length"],
                        d["ten_velocity"], d["actuator_force"], self._stiffness, ctrl=s["ctrl"])
        if self._targets is not None:
            obs["target"] = self._target_at(self._steps)
        return obs

    def _target_at(self, steps: np.ndarray) -> np.ndarray:
        """Each simulation's target posture at its step ``steps`` (the last one past the end)."""
        return self._targets[np.arange(self.num_envs), np.minimum(steps, self._targets.shape[1] - 1)]

    def _tensordict(self, obs: dict, done: np.ndarray, **extra) -> TensorDict:
        """Observation entries and done flags ``[N, 3]`` (done, terminated, truncated)."""
        # Each entry its own contiguous tensor: as cheap to make as views of one buffer,
        # and stacking a trajectory of them (rollout, collectors) is several times faster.
        out = {k: torch.from_numpy(obs[k].astype(np.float32)) for k in self._obs_keys}
        flags = np.empty((4, self.num_envs, 1), dtype=bool)
        flags[:3, :, 0], flags[3, :, 0] = done.T, self._diverged
        out.update(zip(("done", "terminated", "truncated", "diverged"), torch.from_numpy(flags)), **extra)
        # The entries are built right here with the env's batch size, on the CPU:
        # skip TensorDict's validation of them (a measurable share of a step). With the
        # env's device set, TorchRL's step puts it under "next" without copying it.
        return TensorDict._new_unsafe(out, batch_size=self.batch_size, device=self.device)

    def play(self, activations: np.ndarray, record=(), ids=None) -> tuple[dict[str, np.ndarray], np.ndarray]:
        """Play ``[n, T, m]`` activations (controls) open-loop from a fresh episode start, in C.

        ``ids`` picks the n simulations (sorted; default all ``num_envs``); the others
        are left as they are.

        Each simulation is reset (as at an episode start), then ``mujoco.batch`` steps it
        through its T control samples (each held ``n_sub_steps`` physics steps) without
        returning to Python. Returns the recorded MjData fields after every control
        sample (``qpos`` always), ``{name: [num_envs, T, ...]}``, and which diverged (a
        diverged simulation's records are not to be used). The env is reset afterwards.
        """
        a = self.action_rules.check(activations)
        ids = np.arange(self.num_envs) if ids is None else np.asarray(ids, dtype=np.int32)
        n, steps = a.shape[0], a.shape[1]
        if n != len(ids):
            raise ValueError(f"activations must have one row per simulation played ({len(ids)}); got {n}")
        self._reset_sims(ids)
        before = T.warning_count(self.sim.warning[ids])
        clipped = self.action_rules.clip(a)
        if self._ctrl_ids is not None:
            full = np.zeros((*a.shape[:2], self.model.nu))
            full[..., self._ctrl_ids] = clipped
            clipped = full
        control = np.repeat(clipped, self.task.n_sub_steps, axis=1)
        record = tuple(dict.fromkeys(("qpos", *record)))
        out = self.sim.rollout(steps * self.task.n_sub_steps, control=control, record=record, ids=ids)
        out = {k: v[:, self.task.n_sub_steps - 1::self.task.n_sub_steps] for k, v in out.items()}
        # As in a step: MuJoCo warned, or a leg joint went past the limit (NaN included).
        folded = ~(np.abs(out["qpos"][..., self.layout.leg]).max(axis=(1, 2)) <= T.LEG_ANGLE_LIMIT)
        diverged = (T.warning_count(self.sim.warning[ids]) > before) | folded
        self._reset_sims(ids)
        return out, diverged

    # saving and resuming ---------------------------------------------------
    def get_state(self) -> dict:
        """Everything the simulations' futures depend on: MuJoCo's integration state of
        every simulation (warm start included), steps, divergence flags, targets, stiffness
        and random streams. :meth:`set_state` in a fresh env continues bit for bit."""
        # The observation as last returned (a tendon force is the step's, not the state's).
        state = {"sim": self.sim.state.copy(), "observation": self._observation(),
                 "steps": self._steps.copy(), "diverged": self._diverged.copy(),
                 "targets": None if self._targets is None else self._targets.copy(),
                 "stiffness": self.stiffness.copy(), "rngs": [_rng_state(r) for r in self._rngs]}
        if self._delay is not None:  # what the sensors have yet to report
            state["sensed"] = self._delay.get_state()
        return state

    def set_state(self, state: dict) -> None:
        """Continue from :meth:`get_state`'s ``state``. The next full reset (the one a
        collector makes when it starts) returns this state's observation instead of
        starting new episodes; later resets are resets."""
        self._restore(state)
        self._resuming = {k: np.array(v) for k, v in state["observation"].items()}

    def __reduce__(self):
        # mujoco.batch.Batch does not pickle: a copy (pickle, copy.deepcopy, a ParallelEnv
        # or collector worker) is a new env of the same arguments given this one's state,
        # so it steps on bit for bit, mid-episode, and its resets draw the same streams.
        return (_copy_of, (self._init_args, self.get_state(), self._resuming, self._rngs))

    def forward(self, *args, **kwargs) -> "TendonLegEnv":
        """``env()`` is a copy of ``env``. TorchRL's ParallelEnv and SerialEnv call what
        they are given to make each worker's env (an EnvBase is a callable module), so
        ``ParallelEnv(2, env)`` gets two copies; ``set_seed`` then gives them distinct streams."""
        if args or kwargs:
            raise TypeError("calling the env makes a copy of it; it takes no arguments")
        return copy.deepcopy(self)

    def _restore(self, state: dict) -> None:
        if state["sim"].shape != self.sim.state.shape:
            raise ValueError(f"state holds {state['sim'].shape[0]} simulations of {state['sim'].shape[1]} "
                             f"values; this env has {self.sim.state.shape[0]} of {self.sim.state.shape[1]}")
        if ("sensed" in state) != (self._delay is not None):
            raise ValueError(f"state is of an env {'with' if 'sensed' in state else 'without'} a sensor delay; this "
                             f"env has sensor_delay={0 if self._delay is None else self._delay.delay}")
        if self._delay is not None:
            if next(iter(state["sensed"].values())).shape[1] != self._delay.slots:
                raise ValueError(f"state is of an env of another sensor delay; this env has "
                                 f"sensor_delay={self._delay.delay}")
            self._delay.set_state(state["sensed"])
        self.sim.state[:] = state["sim"]
        self._steps[:], self._diverged[:] = state["steps"], state["diverged"]
        self._targets = None if state["targets"] is None else state["targets"].copy()
        self._set_k(_stiffness_per_sim(state["stiffness"], self.num_envs, self.layout.tendon_names))
        for r, st in zip(self._rngs, state["rngs"]):
            _set_rng_state(r, st)
        self.sim.forward(np.arange(self.num_envs, dtype=np.int32), stage=_VEL)
        self._warnings = T.warning_count(self.sim.warning)

    # EnvBase -------------------------------------------------------------
    def _reset(self, tensordict: TensorDict | None = None, **kwargs) -> TensorDict:
        mask = None if tensordict is None else tensordict.get("_reset", None)
        if self._resuming is not None and mask is None:
            obs, self._resuming = self._resuming, None  # the state set by set_state, as it was
            return self._tensordict(obs, np.zeros((self.num_envs, 3), dtype=bool))
        ids = np.arange(self.num_envs) if mask is None else np.flatnonzero(mask.reshape(-1).numpy())
        self._reset_sims(ids)
        return self._tensordict(self._observation(), np.zeros((self.num_envs, 3), dtype=bool))

    def _step(self, tensordict: TensorDict) -> TensorDict:
        action = tensordict.get("action").detach().cpu().numpy()
        if action.shape != self._action_shape:
            self.action_rules.check(action, shape=self._action_shape)  # raises
        if not (np.isfinite(action).all() if self.clip_actions else self.action_rules.in_range(action)):
            self.action_rules.check(action, clip=self.clip_actions)  # raises, naming the problem
        obs, reward, done = self.advance(action)
        return self._tensordict(obs, done, reward=torch.from_numpy(reward.astype(np.float32)[:, None]))

    def rand_action(self, tensordict: TensorDict | None = None) -> TensorDict:
        """TorchRL's random action (the policy of ``rollout()`` without one): the numbers
        the action spec's ``rand()`` draws from torch's generator, written as ``"action"``
        without building a TensorDict of them first (a large share of a step)."""
        action = torch.empty(self._action_shape).uniform_()
        if not self._unit_actions:  # the spec's affine map and clamps
            action = action * self._action_span + self._action_low
            action = torch.where(action > self._action_high, self._action_high, action)
            action = torch.where(action < self._action_low, self._action_low, action)
        if tensordict is None:
            return TensorDict._new_unsafe({"action": action}, batch_size=self.batch_size, device=self.device)
        tensordict.set("action", action)
        return tensordict

    def advance(self, action: np.ndarray) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray]:
        """One control step of every simulation with checked ``[num_envs, m]`` controls (one
        per actuator, :attr:`action_rules`), in numpy: the observation entries, the float64
        reward ``[num_envs]`` and the done
        flags ``[num_envs, 3]`` (done, terminated, truncated). The step of :meth:`step`,
        and of the gymnasium vector env (:mod:`tendon_rl.envs.vector`)."""
        s, chassis = self._state, self.layout.chassis
        x_before = s["qpos"][:, chassis[0]].copy() if len(chassis) else None
        if self._ctrl_ids is None:
            s["ctrl"][:] = action
        else:
            s["ctrl"][:, self._ctrl_ids] = action
        self.sim.step(nstep=self.task.n_sub_steps, stage=_VEL)
        # In place: assigning an attribute of a TorchRL EnvBase goes through its
        # __setattr__, which cost more than the rest of a one-simulation step.
        np.add(self._steps, 1, out=self._steps)
        warnings = T.warning_count(self.sim.warning)
        diverged = T.diverged(self.layout, s["qpos"], s["qvel"], warnings > self._warnings)
        self._warnings[:] = warnings
        np.logical_or(self._diverged, diverged, out=self._diverged)
        obs = self._present()
        target_now = None if self._targets is None else self._target_at(self._steps - 1)
        reward = self.task.reward(x_before, obs, target_now, self.control_dt)
        if diverged.any():
            # A diverged state says nothing about the policy: no reward, and no
            # non-finite value leaks out (MuJoCo has usually reset it already).
            reward = np.where(diverged, 0.0, reward)
            obs = {k: np.where(diverged.reshape(-1, *[1] * (v.ndim - 1)), np.nan_to_num(v, posinf=0.0, neginf=0.0), v)
                   for k, v in obs.items()}
        if self._delay is not None:
            self._delay.record(self._steps, obs)
            obs = self._delay.sensed(self._steps, obs)
        done = np.empty((self.num_envs, 3), dtype=bool)
        done[:, 1] = self._diverged
        done[:, 2] = (self._steps >= self.task.time_limit) & ~self._diverged
        done[:, 0] = done[:, 1] | done[:, 2]
        return obs, reward, done


def join_states(states: list[dict]) -> dict:
    """The :meth:`TendonLegEnv.get_state` states of envs of consecutive simulations as the
    state of one env of them all (``set_state`` of an env of every simulation continues
    them all); :func:`split_state` undoes it."""
    first = states[0]
    k = [np.asarray(s["stiffness"], dtype=np.float64) for s in states]
    if any(v.ndim == 2 for v in k):  # per tendon somewhere: [n, m] everywhere
        m = max(v.shape[1] for v in k if v.ndim == 2)
        k = [v if v.ndim == 2 else np.repeat(v[:, None], m, axis=1) for v in k]
    joined = {"sim": np.concatenate([s["sim"] for s in states]),
              "observation": {key: np.concatenate([s["observation"][key] for s in states])
                              for key in first["observation"]},
              "steps": np.concatenate([s["steps"] for s in states]),
              "diverged": np.concatenate([s["diverged"] for s in states]),
              "targets": None if first["targets"] is None else np.concatenate([s["targets"] for s in states]),
              "stiffness": np.concatenate(k), "rngs": [r for s in states for r in s["rngs"]]}
    if "sensed" in first:
        joined["sensed"] = {key: np.concatenate([s["sensed"][key] for s in states]) for key in first["sensed"]}
    return joined


def split_state(state: dict, rows: slice) -> dict:
    """The part of ``state`` (of an env of many simulations) of the simulations ``rows``."""
    part = {"sim": state["sim"][rows], "observation": {k: v[rows] for k, v in state["observation"].items()},
            "steps": state["steps"][rows], "diverged": state["diverged"][rows],
            "targets": None if state["targets"] is None else state["targets"][rows],
            "stiffness": np.asarray(state["stiffness"])[rows], "rngs": list(state["rngs"][rows])}
    if "sensed" in state:
        part["sensed"] = {k: v[rows] for k, v in state["sensed"].items()}
    return part


def _rng_state(rng) -> dict:
    # A Generator's (the env's own streams) or a RandomState's (the gymnasium vector env's)
    return rng.bit_generator.state if isinstance(rng, np.random.Generator) else rng.get_state(legacy=False)


def _set_rng_state(rng, state: dict) -> None:
    if isinstance(rng, np.random.Generator):
        rng.bit_generator.state = state
    else:
        rng.set_state(state)


def _copy_of(args: dict, state: dict, resuming: dict | None, rngs: list) -> TendonLegEnv:
    env = TendonLegEnv(**args)
    env._rngs = rngs  # the streams' kind (Generator or RandomState), their state set next
    env._restore(state)
    env._resuming = resuming
    return env


def make_env(task: str, stiffness=0.0, num_envs: int = 1, seed=None, **kwargs) -> TendonLegEnv:
    """The batched TorchRL env of ``task`` with ``num_envs`` simulations.

    Args:
      task: one of :data:`tendon_rl.envs.tasks.TASKS` (babble, cyclical, p2p, walk, locomotion;
        the last two are the leg's).
      stiffness: K in N/m: a number, one per simulation, three (one per tendon T0, T1,
        T2) or ``[num_envs][3]`` (see :func:`_stiffness_per_sim`).
      num_envs: number of simulations, >= 1.
      seed: an integer seeding every simulation's stream, or one integer per simulation;
        None (default): drawn from the OS (``env.seed`` says which), so that two unseeded
        envs differ. ``env.set_seed(s)`` reseeds, TorchRL's way: it returns the next seed,
        and a ``ParallelEnv``'s ``set_seed`` gives each worker its own.
      kwargs: ``nthread``, ``clip_actions`` (clip activations outside [0, 1] rather than
        refuse them), ``sensor_delay`` (observations this many control steps late, but the
        target; :mod:`tendon_rl.envs.delay`), ``body`` (``leg``, ``myoelbow``, ``motorfinger``, ``myofinger`` or an
        MJCF body, :func:`tendon_rl.envs.bodies.get`) and the model options of
        :func:`tendon_rl.envs.model.make_model`.
    """
    return TendonLegEnv(task, stiffness=stiffness, num_envs=num_envs, seed=seed, **kwargs)
