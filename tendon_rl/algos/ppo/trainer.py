"""PPO's batched trainer: many independent runs learn at once, each as it would alone.

A run is (stiffness, seed) with one environment, as in the published agent. All runs
step in one batched simulation; their actors and critics are ensembles (one member per
run, :class:`~tendon_rl.algos.ensemble.EnsembleMLP`). The trainer's own step loop
collects (:mod:`.rollout`: TorchRL's ``Collector`` over ``ProbabilisticActor``, bit for
bit, without a TensorDict per step); TorchRL's ``GAE`` and ``ClipPPOLoss`` update. Nothing mixes runs: every loss term is summed
over runs (each run's mean, as alone), advantages are normalised per run, gradient
norms clipped per run, minibatches shuffled and actions sampled from each run's own
stream, and Adam is elementwise, so each run learns exactly as it would alone.
"""

from __future__ import annotations

import math
import signal
import sys
import threading
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import torch
from tensordict.nn import TensorDictModule, TensorDictSequential
from torchrl.envs import CatTensors, TransformedEnv
from torchrl.modules import ProbabilisticActor, ValueOperator
from torchrl.objectives import ClipPPOLoss
from torchrl.objectives.value import GAE
from tqdm import tqdm

from tendon_rl import seeding
from tendon_rl.algos.common import Episodes, single_threaded
from tendon_rl.algos.configs import PPOConfig
from tendon_rl.algos.ensemble import EnsembleMLP, torch_generator
from tendon_rl.algos.ppo import checkpoint as checkpoint_
from tendon_rl.algos.ppo.policy import NoiseStream, RunNormal, StateIndependentScale
from tendon_rl.algos.ppo.rollout import Rollouts

# The published agent's observation: qpos and qvel of the gantry body, in that order.
OBSERVATION = ("chassis_pos", "joint_pos", "chassis_vel", "joint_vel")
# A tracking task's (cyclical, p2p, on any body): the joints and the posture wanted next.
TRACKING_OBSERVATION = ("joint_pos", "joint_vel", "target")


def per_run_clip_(params, max_norm: float) -> torch.Tensor:
    """Clip each run's gradient norm (over all its parameters) to ``max_norm``; its norms ``[R]``."""
    grads = [p.grad for p in params if p.grad is not None]
    norms = torch.sqrt(sum(g.pow(2).reshape(g.shape[0], -1).sum(1) for g in grads))
    factor = (max_norm / (norms + 1e-6)).clamp(max=1.0)
    for g in grads:
        g.mul_(factor.reshape(-1, *[1] * (g.dim() - 1)))
    return norms


class PPO:
    """PPO for runs at ``stiffness`` (one per run) with ``seeds`` (one per run), on the
    ``locomotion`` task (the published agent) or a tracking task of any body
    (``model_options``' ``body``), with its per-step reward."""

    def __init__(self, cfg: PPOConfig, stiffness, seeds, task: str = "locomotion", **model_options):
        from tendon_rl.envs import make_env

        self.cfg, self.seeds = cfg, list(seeds)
        R = self.runs = len(self.seeds)
        rngs = seeding.generators(self.seeds, R, seeding.POLICY)
        self.generators = {k: [torch_generator(r) for r in rngs] for k in ("init", "noise", "shuffle")}
        self.noise = NoiseStream(self.generators["noise"], cfg.rollout)
        # The Gaussian policy's actions are clipped to the muscles' range on their way
        # to the simulation, as in the published agent (its log-probabilities are not).
        env = make_env(task, stiffness=stiffness, num_envs=R, seed=self.seeds, clip_actions=True,
                       **model_options)
        self.control_dt, self.task = env.control_dt, task
        keys = OBSERVATION if task == "locomotion" else TRACKING_OBSERVATION
        self.env = TransformedEnv(env, CatTensors(list(keys), "observation", del_keys=False, sort=False))
        n_obs, n_act = self.env.observation_spec["observation"].shape[-1], env.action_spec.shape[-1]
        sizes = [n_obs, *cfg.hidden]
        init = self.generators["init"]
        mlp = EnsembleMLP(init, (*sizes, n_act), "tanh", None, "orthogonal", 0.01)
        scale = StateIndependentScale(R, n_act, cfg.log_std_init)
        actor_net = TensorDictSequential(
            TensorDictModule(mlp, in_keys=["observation"], out_keys=["loc"]),
            TensorDictModule(scale, in_keys=["loc"], out_keys=["loc", "scale"]))
        self.actor = ProbabilisticActor(actor_net, in_keys=["loc", "scale"], distribution_class=RunNormal,
                                        distribution_kwargs={"noise": self.noise},
                                        return_log_prob=True, spec=env.action_spec)
        self.rollouts = Rollouts(env, mlp, scale, self.noise, keys)  # the actor, sampling
        self.critic = ValueOperator(EnsembleMLP(init, (*sizes, 1), "tanh", None, "orthogonal", 1.0),
                                    in_keys=["observation"])
        self.gae = GAE(gamma=cfg.gamma, lmbda=cfg.lmbda, value_network=self.critic, average_gae=False)
        # Per-sample terms (reduction "none"): each run's mean, summed over runs, so every
        # run's gradient is exactly what it would be alone. Value loss as baselines:
        # value_coef * 0.5 * max((v - R)^2, (v_clipped - R)^2).
        self.loss = ClipPPOLoss(self.actor, self.critic, clip_epsilon=cfg.clip, entropy_coeff=cfg.entropy,
                                critic_coeff=cfg.value_coef * 0.5, loss_critic_type="l2", clip_value=True,
                                normalize_advantage=False, reduction="none", functional=False)
        self.params = list(self.actor.parameters()) + list(self.critic.parameters())
        self.optimizer = torch.optim.Adam(self.params, lr=cfg.lr, eps=cfg.adam_eps, foreach=True)
        self.updates = math.ceil(cfg.total_steps / cfg.rollout)
        self.episodes = Episodes(R)  # every run's finished episodes
        self.seconds_before = 0.0  # training seconds of the processes before a resume, up to their checkpoint

    # What the loss reads of a batch (GAE's outputs included)
    LOSS_KEYS = ("observation", "action", "action_log_prob", "advantage", "value_target", "state_value")

    def _anneal(self, update: int) -> None:
        # baselines' cliprange anneals both clips: the ratio's and the value's. TorchRL's
        # clip_value is a buffer of its own, copied from clip_epsilon only when the loss
        # is built, so it must be set here too (it stayed at 0.2 before numerics 2).
        frac = 1.0 - update / self.updates if self.cfg.anneal else 1.0
        for group in self.optimizer.param_groups:
            group["lr"] = self.cfg.lr * frac
        self.loss.clip_epsilon.fill_(self.cfg.clip * frac)
        self.loss.clip_value.fill_(self.cfg.clip * frac)

    def update(self, batch: TensorDict, update: int) -> dict[str, float]:
        """One PPO update of every run on its rollout ``[R, rollout]``."""
        c, R = self.cfg, self.runs
        self._anneal(update)
        with torch.no_grad():
            self.gae(batch)
        n = batch.shape[1]
        rows = torch.arange(R)[:, None]
        data = batch.select(*self.LOSS_KEYS)
        logs = {"loss_objective": 0.0, "loss_critic": 0.0, "loss_entropy": 0.0, "grad_norm": 0.0}
        steps = 0
        for _ in range(c.epochs):
            order = torch.stack([torch.randperm(n, generator=g) for g in self.generators["shuffle"]])
            shuffled = data[rows, order]  # one gather per epoch; its minibatches are slices
            for start in range(0, n, c.minibatch):
                mb = shuffled[:, start:start + c.minibatch]
                adv = mb["advantage"]
                mb["advantage"] = (adv - adv.mean(1, keepdim=True)) / (adv.std(1, keepdim=True) + 1e-8)
                out = self.loss(mb)
                terms = {k: out[k].reshape(R, -1).mean(1) for k in ("loss_objective", "loss_critic", "loss_entropy")}
                total = sum(t.sum() for t in terms.values())
                self.optimizer.zero_grad(set_to_none=True)
                total.backward()
                norms = per_run_clip_(self.params, c.max_grad_norm)
                self.optimizer.step()
                for k, t in terms.items():
                    logs[k] += float(t.detach().mean())
                logs["grad_norm"] += float(norms.mean())
                steps += 1
        return {f"train/{k}": v / steps for k, v in logs.items()}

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
        with single_threaded():
            return self._train(progress, log, checkpoint, checkpoint_every_s)

    def _train(self, progress, log, checkpoint, every_s):
        c, R = self.cfg, self.runs
        began = time.perf_counter()
        state = checkpoint_.load(self, checkpoint) if checkpoint is not None and Path(checkpoint).exists() else None
        first = 0 if state is None else state["update"]
        if state is not None:
            print(f"PPO: resuming {checkpoint} after update {first} of {self.updates}", file=sys.stderr)
            self.env.base_env.set_state(state["env"])  # the collector's first reset resumes it
        left = self.updates - first
        if left:
            self.rollouts.start()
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
                t0 = time.perf_counter()
                batch = self.rollouts.collect(c.rollout)
                t1 = time.perf_counter()
                self.episodes.add(batch)
                logs = self.update(batch, update)
                logs |= {"time/collect": t1 - t0, "time/update": time.perf_counter() - t1,
                         "time/fps": frames * (update + 1 - first) / (time.perf_counter() - start)}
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
