"""PPO's batched trainer: many independent runs learn at once, each as it would alone.

A run is (stiffness, seed) with one environment, as in the published agent. The runs
are split into contiguous groups; each group's runs step in one batched simulation of
their own, and their actors and critics are ensembles (one member per run,
:class:`~tendon_rl.algos.ensemble.EnsembleMLP`). The trainer's own step loop collects
(:mod:`.rollout`: TorchRL's ``Collector`` over ``ProbabilisticActor``, bit for bit,
without a TensorDict per step); TorchRL's ``GAE`` and ``ClipPPOLoss`` update
(:mod:`.learner`). The groups collect and update at once, each on a thread of its own
(MuJoCo and torch release the GIL), so that one group's Python and network work runs
beside another's physics instead of leaving a core idle. Nothing mixes runs: every loss term is summed
over runs (each run's mean, as alone), advantages are normalised per run, gradient
norms clipped per run, minibatches shuffled and actions sampled from each run's own
stream, and Adam is elementwise, so each run learns exactly as it would alone.
"""

from __future__ import annotations

import math
import os
import signal
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import torch
from tensordict import TensorDict
from torchrl.envs import CatTensors, TransformedEnv
from tqdm import tqdm

from tendon_rl import seeding
from tendon_rl.algos.common import Episodes, single_threaded
from tendon_rl.algos.configs import PPOConfig
from tendon_rl.algos.ensemble import torch_generator
from tendon_rl.algos.ppo import checkpoint as checkpoint_
from tendon_rl.algos.ppo.learner import Learner
from tendon_rl.algos.ppo.rollout import Rollouts
from tendon_rl.envs.batched import join_states, split_state

# The published agent's observation: qpos and qvel of the gantry body, in that order.
OBSERVATION = ("chassis_pos", "joint_pos", "chassis_vel", "joint_vel")
# A tracking task's (cyclical, p2p, on any body): the joints and the posture wanted next.
TRACKING_OBSERVATION = ("joint_pos", "joint_vel", "target")


def default_groups(runs: int) -> int:
    """How many groups (update threads) a batch of ``runs`` gets: one per core, each of at
    least :data:`MIN_GROUP` runs (smaller groups gain less from a thread than it costs)."""
    return max(1, min(os.cpu_count() or 1, runs // MIN_GROUP))


MIN_GROUP = 32


class PPO:
    """PPO for runs at ``stiffness`` (one per run) with ``seeds`` (one per run), on the
    ``locomotion`` task (the published agent) or a tracking task of any body
    (``model_options``' ``body``), with its per-step reward.

    The runs are collected and updated in ``groups`` contiguous groups at once, one thread
    each, with an env each (``envs``; default :func:`default_groups`); the grouping changes no
    number."""

    def __init__(self, cfg: PPOConfig, stiffness, seeds, task: str = "locomotion", groups: int | None = None,
                 **model_options):
        from tendon_rl.envs import make_env

        self.cfg, self.seeds = cfg, list(seeds)
        R = self.runs = len(self.seeds)
        groups = default_groups(R) if groups is None else groups
        if not 1 <= groups <= R:
            raise ValueError(f"groups must be between 1 and the number of runs ({R}); got {groups}")
        rngs = seeding.generators(self.seeds, R, seeding.POLICY)
        generators = {k: [torch_generator(r) for r in rngs] for k in ("init", "noise", "shuffle")}
        bounds = np.linspace(0, R, groups + 1).round().astype(int)
        self.groups = [slice(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:])]
        # Each group steps simulations of its own (an env of its runs: a simulation's
        # stream comes from its run's seed alone, so it is the same in any group), on the
        # cores shared out among the groups, which collect and update at once.
        if len(self.groups) > 1:
            model_options.setdefault("nthread", max(1, (os.cpu_count() or 1) // len(self.groups)))
        per_run = (list(stiffness) if np.ndim(stiffness) >= 1 and len(stiffness) == R else [stiffness] * R)
        keys = OBSERVATION if task == "locomotion" else TRACKING_OBSERVATION
        self.envs = []
        for rows in self.groups:
            # The Gaussian policy's actions are clipped to the muscles' range on their way
            # to the simulation, as in the published agent (its log-probabilities are not).
            env = make_env(task, stiffness=per_run[rows], num_envs=rows.stop - rows.start, seed=self.seeds[rows],
                           clip_actions=True, **model_options)
            self.envs.append(TransformedEnv(env, CatTensors(list(keys), "observation", del_keys=False, sort=False)))
        self.control_dt, self.task = env.control_dt, task
        n_obs, n_act = self.envs[0].observation_spec["observation"].shape[-1], env.action_spec.shape[-1]
        self.updates = math.ceil(cfg.total_steps / cfg.rollout)
        # Built group after group, each run's generators draw in the same order as alone:
        # its actor's layers, then its critic's.
        self.learners = [Learner(cfg, {k: g[rows] for k, g in generators.items()}, n_obs, n_act,
                                 e.base_env.action_spec, self.updates) for rows, e in zip(self.groups, self.envs)]
        self.collectors = [Rollouts(e.base_env, lr.mlp, lr.scale, lr.noise, keys)
                           for e, lr in zip(self.envs, self.learners)]
        self.episodes = Episodes(R)  # every run's finished episodes
        self.seconds_before = 0.0  # training seconds of the processes before a resume, up to their checkpoint
        self._pool = None

    def _one(self, name: str):
        if len(self.learners) > 1:
            where = {"env": "envs[g]", "rollouts": "collectors[g]"}.get(name, f"learners[g].{name}")
            raise AttributeError(f"PPO.{name} is a group's: this PPO has {len(self.learners)} groups "
                                 f"(PPO.{where}; groups=1 gives one)")
        held = {"env": self.envs, "rollouts": self.collectors}
        return held[name][0] if name in held else getattr(self.learners[0], name)

    @property
    def stiffness(self) -> np.ndarray:
        """Every run's K, N/m: ``[runs]``, or ``[runs, m]`` when a run's tendons differ (as the env's)."""
        k = np.concatenate([e.base_env.tendon_stiffness for e in self.envs])
        return k[:, 0] if (k == k[:, :1]).all() else k

    def env_state(self) -> dict:
        """The simulations' state, every run's, as one env's (:meth:`TendonLegEnv.get_state`)."""
        return join_states([e.base_env.get_state() for e in self.envs])

    def set_env_state(self, state: dict) -> None:
        """:meth:`env_state`'s ``state`` set in the groups' envs (whatever grouping saved it)."""
        for rows, e in zip(self.groups, self.envs):
            e.base_env.set_state(split_state(state, rows))

    # One group's parts, as PPO had before groups: its env (TorchRL's, of its runs), its
    # rollouts, actor, critic, loss, GAE, Adam and parameters.
    env = property(lambda self: self._one("env"))
    rollouts = property(lambda self: self._one("rollouts"))
    actor = property(lambda self: self._one("actor"))
    critic = property(lambda self: self._one("critic"))
    loss = property(lambda self: self._one("loss"))
    gae = property(lambda self: self._one("gae"))
    optimizer = property(lambda self: self._one("optimizer"))
    params = property(lambda self: self._one("params"))

    def run_parameters(self) -> list[torch.Tensor]:
        """Every run's parameters, ``[R, ...]`` per tensor (the groups' joined; a copy)."""
        return [torch.cat([p.detach() for p in ps]) for ps in zip(*(lr.params for lr in self.learners))]

    def _anneal(self, update: int) -> None:
        for lr in self.learners:
            lr.anneal(update)

    def update(self, batch: TensorDict, update: int) -> dict[str, float]:
        """One PPO update of every run on its rollout ``[R, rollout]``, group after group
        (:meth:`train` updates each group on its own thread, after its own rollout)."""
        one = len(self.learners) == 1  # then the batch itself (GAE writes its outputs into it)
        return self._runs_mean([lr.update(batch if one else batch[rows], update)
                                for rows, lr in zip(self.groups, self.learners)])

    def _runs_mean(self, parts: list[dict[str, float]]) -> dict[str, float]:
        """The groups' logs (each the mean over its runs) as the mean over every run."""
        return {f"train/{k}": sum(lr.runs / self.runs * p[k] for lr, p in zip(self.learners, parts)) for k in parts[0]}

    def _group_iteration(self, g: int, update: int) -> tuple[TensorDict, dict, float, float]:
        """Group g's rollout and update: its batch, its losses and the seconds of each."""
        t0 = time.perf_counter()
        batch = self.collectors[g].collect(self.cfg.rollout)
        t1 = time.perf_counter()
        logs = self.learners[g].update(batch, update)
        return batch, logs, t1 - t0, time.perf_counter() - t1

    def _iteration(self, update: int) -> tuple[dict, dict[str, float]]:
        """Every group's rollout and update, the groups at once on the pool's threads (each
        group's collection next to another's update, where their times differ): every
        run's transitions (``next``'s reward, done and diverged) and the logs of :meth:`update`,
        with each group's mean seconds of collecting and updating."""
        if len(self.learners) == 1:
            parts = [self._group_iteration(0, update)]
        else:
            parts = [f.result() for f in [self._pool.submit(self._group_iteration, g, update)
                                          for g in range(len(self.learners))]]
        nxt = (parts[0][0]["next"] if len(parts) == 1 else
               {k: torch.cat([p[0]["next", k] for p in parts]) for k in ("reward", "done", "diverged")})
        logs = self._runs_mean([p[1] for p in parts])
        logs["time/collect"] = sum(p[2] for p in parts) / len(parts)
        logs["time/update"] = sum(p[3] for p in parts) / len(parts)
        return {"next": nxt}, logs

    def train(self, progress: bool = True, log=None, checkpoint: Path | None = None,
              checkpoint_every_s: float = 60.0) -> list[list[float]]:
        """Train every run for ``total_steps``; episode returns per run (see :attr:`episodes`).

        With ``checkpoint``, the whole state (networks, Adam, every random stream, the
        simulations mid-episode, the episodes so far) is saved there atomically every
        ``checkpoint_every_s`` seconds, at the end, and on Ctrl-C (after the update under
        way, then ``KeyboardInterrupt``; a second Ctrl-C stops at once), and a checkpoint
        found there is resumed: a run interrupted and resumed is bit for bit the run
        uninterrupted. ``log(update, metrics)``, if given, is called after each update.
        """
        with single_threaded(), ThreadPoolExecutor(len(self.learners)) as self._pool:
            try:
                return self._train(progress, log, checkpoint, checkpoint_every_s)
            finally:
                self._pool = None

    def _train(self, progress, log, checkpoint, every_s):
        c, R = self.cfg, self.runs
        began = time.perf_counter()
        state = checkpoint_.load(self, checkpoint) if checkpoint is not None and Path(checkpoint).exists() else None
        first = 0 if state is None else state["update"]
        if state is not None:
            print(f"PPO: resuming {checkpoint} after update {first} of {self.updates}", file=sys.stderr)
            self.set_env_state(state["env"])  # the collectors' first reset resumes it
        left = self.updates - first
        if left:
            for rollouts in self.collectors:
                rollouts.start()
        if state is not None:
            checkpoint_.restore(self, state)

        def save(updates_done: int) -> None:
            checkpoint_.save(self, Path(checkpoint), updates_done, self.seconds_before + time.perf_counter() - began)

        start = saved = time.perf_counter()
        frames = R * c.rollout  # env steps of one update, all runs together
        desc = f"PPO ({R} runs)" if R > 1 else "PPO"
        with tqdm(total=frames * self.updates, initial=frames * first, desc=desc, unit="step", unit_scale=True,
                  disable=not progress, leave=False) as bar, interrupt_deferred() as interrupted:
            for update in range(first, self.updates):
                batch, logs = self._iteration(update)
                self.episodes.add(batch)
                logs["time/fps"] = frames * (update + 1 - first) / (time.perf_counter() - start)
                if log is not None:
                    log(update, logs)
                bar.update(frames)
                last = [r[-1] for r in self.episodes.returns if r]
                if last and self.task == "locomotion":  # the runs' latest episodes, in metres
                    bar.set_postfix(displacement=f"{np.mean(last) * self.control_dt:.2f} m")
                elif last:  # a tracking task's return: minus the squared errors of its steps
                    bar.set_postfix(episode_return=f"{np.mean(last):.4g}")
                if checkpoint is not None and (interrupted() or time.perf_counter() - saved >= every_s):
                    save(update + 1)
                    saved = time.perf_counter()
                if interrupted():
                    if checkpoint is not None:
                        print(f"PPO: checkpoint saved after update {update + 1} of {self.updates} in {checkpoint}",
                              file=sys.stderr)
                    raise KeyboardInterrupt
        if checkpoint is not None and (state is None or left):
            save(self.updates)
        return self.episodes.returns


@contextmanager
def interrupt_deferred():
    """Within the block, Ctrl-C (SIGINT) only sets a flag, read by calling the yielded
    function, so that the training stops between updates, where its state is whole; a
    second Ctrl-C interrupts at once. Where Python does not own SIGINT (not the main
    thread, or SIGINT ignored or handled by someone else) nothing changes."""
    pressed = []
    if (threading.current_thread() is not threading.main_thread()
            or signal.getsignal(signal.SIGINT) is not signal.default_int_handler):
        yield lambda: False
        return

    def handler(signum, frame):
        pressed.append(signum)
        signal.signal(signal.SIGINT, signal.default_int_handler)
        print("PPO: interrupted; stopping after this update (Ctrl-C again to stop at once)", file=sys.stderr)

    signal.signal(signal.SIGINT, handler)
    try:
        yield lambda: bool(pressed)
    finally:
        signal.signal(signal.SIGINT, signal.default_int_handler)
