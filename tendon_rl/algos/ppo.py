"""PPO from TorchRL parts, for a batch of independent runs trained at once.

A run is (stiffness, seed) with one environment, as in the published agent. All runs
step in one batched simulation; their actors and critics are ensembles (one member per
run, :class:`~tendon_rl.algos.ensemble.EnsembleMLP`); TorchRL's ``Collector``,
``GAE`` and ``ClipPPOLoss`` do the work. Nothing mixes runs: every loss term is summed
over runs (each run's mean, as alone), advantages are normalised per run, gradient
norms clipped per run, minibatches shuffled and actions sampled from each run's own
stream, and Adam is elementwise, so each run learns exactly as it would alone.
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import asdict, dataclass, field, is_dataclass
from pathlib import Path

import numpy as np
import torch
from omegaconf import OmegaConf
from tensordict import TensorDict
from tensordict.nn import TensorDictModule, TensorDictModuleBase, TensorDictSequential
from torch import distributions as D
from torch import nn
from torchrl.collectors import Collector
from torchrl.envs import CatTensors, TransformedEnv
from torchrl.envs.utils import ExplorationType, exploration_type
from torchrl.modules import ProbabilisticActor, ValueOperator
from torchrl.objectives import ClipPPOLoss
from torchrl.objectives.value import GAE
from tqdm import tqdm

from tendon_rl import seeding
from tendon_rl.algos.ensemble import EnsembleMLP
from tendon_rl.errors import ConfigError
from tendon_rl.files import atomic_path

CHECKPOINT_FORMAT = "tendon_rl.ppo/1"


class CheckpointError(ConfigError):
    """A checkpoint that cannot be resumed; the message names the file and what to do."""


# The published agent's observation: qpos and qvel of the gantry body, in that order.
OBSERVATION = ("chassis_pos", "joint_pos", "chassis_vel", "joint_vel")


@dataclass
class PPOConfig:
    """PPO with the classic baseline defaults: the published agent of the paper."""

    total_steps: int = 500_000  # control steps per run (500 episodes of 1000 steps)
    rollout: int = 256  # steps per run between updates (one env per run)
    epochs: int = 4  # passes over each rollout
    minibatch: int = 64  # samples per run per minibatch
    lr: float = 1e-3  # Adam learning rate, annealed linearly to 0 if anneal
    adam_eps: float = 1e-5  # Adam epsilon
    clip: float = 0.2  # clip range of the ratio (and of the value), annealed linearly to 0 if anneal
    anneal: bool = True  # anneal lr and clip linearly to 0 over the run
    entropy: float = 0.01  # entropy bonus coefficient
    value_coef: float = 0.5  # value loss coefficient (on baselines' 0.5 (v - R)^2)
    max_grad_norm: float = 0.5  # gradient-norm clipping, per run
    gamma: float = 0.99  # discount
    lmbda: float = 0.95  # GAE lambda
    hidden: list[int] = field(default_factory=lambda: [64, 64])  # tanh hidden layers of actor and critic
    log_std_init: float = 0.0  # state-independent log standard deviation at the start


class NoiseStream:
    """Standard normal noise ``[R, A]`` per call, row r from run r's own generator.

    Each run draws ``block`` calls' worth at a time (one generator call per run per
    block, not per step), so run r's noise sequence is the same in any batch."""

    def __init__(self, generators: list[torch.Generator], block: int):
        self.generators, self.block = generators, block
        self._buffer, self._next = None, block

    def __call__(self, shape: torch.Size) -> torch.Tensor:
        R, actions = shape[0], shape[-1]
        if len(shape) != 2 or R != len(self.generators):
            return torch.stack([torch.randn(shape[1:], generator=g) for g in self.generators])
        if self._buffer is None or self._next == self.block or self._buffer.shape[-1] != actions:
            self._buffer = torch.stack([torch.randn(self.block, actions, generator=g) for g in self.generators])
            self._next = 0
        self._next += 1
        return self._buffer[:, self._next - 1]

    def state_dict(self) -> dict:
        return {"generators": [g.get_state() for g in self.generators], "buffer": self._buffer, "next": self._next}

    def load_state_dict(self, state: dict) -> None:
        for g, st in zip(self.generators, state["generators"]):
            g.set_state(st)
        self._buffer, self._next = state["buffer"], state["next"]


class RunNormal(D.Independent):
    """A diagonal Normal over ``[R, *B, A]`` whose samples for run r come from run r's
    stream (:class:`NoiseStream`), so a run's exploration noise does not depend on the
    other runs."""

    def __init__(self, loc, scale, noise: NoiseStream | None = None):
        super().__init__(D.Normal(loc, scale), 1)
        self.noise = noise

    def rsample(self, sample_shape=torch.Size()):
        loc, scale = self.base_dist.loc, self.base_dist.scale
        if self.noise is None or sample_shape:
            return super().rsample(sample_shape)
        return loc + scale * self.noise(loc.shape)

    def sample(self, sample_shape=torch.Size()):
        with torch.no_grad():
            return self.rsample(sample_shape)

    @property
    def deterministic_sample(self):
        return self.base_dist.loc


class StateIndependentScale(nn.Module):
    """Per-run log standard deviations ``[R, A]``: ``loc -> (loc, scale)``."""

    def __init__(self, runs: int, actions: int, log_std_init: float):
        super().__init__()
        self.log_std = nn.Parameter(torch.full((runs, actions), float(log_std_init)))

    def forward(self, loc):
        std = self.log_std.exp().reshape(loc.shape[0], *[1] * (loc.dim() - 2), loc.shape[-1])
        return loc, std.expand_as(loc)


class CollectionPolicy(TensorDictModuleBase):
    """The actor's sampling step for a collector, in one module: ``observation`` ->
    ``loc``, ``scale``, ``action``, ``action_log_prob``.

    The same operations as :class:`ProbabilisticActor` over :class:`RunNormal` (so the
    same numbers, bit for bit: tested), without the per-step dispatch of its tensordict
    modules, which cost about a tenth of a collection step.
    """

    in_keys = ["observation"]  # noqa: RUF012
    out_keys = ["loc", "scale", "action", "action_log_prob"]  # noqa: RUF012

    def __init__(self, mlp: EnsembleMLP, scale: StateIndependentScale, noise: NoiseStream):
        super().__init__()
        self.mlp, self.scale, self.noise = mlp, scale, noise

    def forward(self, td: TensorDict) -> TensorDict:
        loc, scale = self.scale(self.mlp(td.get("observation")))
        # As ProbabilisticActor: sample when exploring; otherwise (its default, as in a
        # collector's trial call while it is built) the mean, drawing no noise.
        action = loc + scale * self.noise(loc.shape) if exploration_type() == ExplorationType.RANDOM else loc
        log_prob = D.Normal(loc, scale, validate_args=False).log_prob(action).sum(-1)
        td.update({"loc": loc, "scale": scale, "action": action, "action_log_prob": log_prob})
        return td


def per_run_clip_(params, max_norm: float) -> torch.Tensor:
    """Clip each run's gradient norm (over all its parameters) to ``max_norm``; its norms ``[R]``."""
    grads = [p.grad for p in params if p.grad is not None]
    norms = torch.sqrt(sum(g.pow(2).reshape(g.shape[0], -1).sum(1) for g in grads))
    factor = (max_norm / (norms + 1e-6)).clamp(max=1.0)
    for g in grads:
        g.mul_(factor.reshape(-1, *[1] * (g.dim() - 1)))
    return norms


class PPO:
    """PPO for runs at ``stiffness`` (one per run) with ``seeds`` (one per run)."""

    def __init__(self, cfg: PPOConfig, stiffness, seeds, **model_options):
        from tendon_rl.envs import make_env

        self.cfg, self.seeds = cfg, list(seeds)
        R = self.runs = len(self.seeds)
        rngs = seeding.generators(self.seeds, R, seeding.POLICY)
        self.generators = {k: [seeding.torch_generator(r) for r in rngs] for k in ("init", "noise", "shuffle")}
        self.noise = NoiseStream(self.generators["noise"], cfg.rollout)
        # The Gaussian policy's actions are clipped to the muscles' range on their way
        # to the simulation, as in the published agent (its log-probabilities are not).
        env = make_env("locomotion", stiffness=stiffness, num_envs=R, seed=self.seeds, clip_actions=True,
                       **model_options)
        self.control_dt = env.control_dt
        self.env = TransformedEnv(env, CatTensors(list(OBSERVATION), "observation", del_keys=False, sort=False))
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
        self.collection_policy = CollectionPolicy(mlp, scale, self.noise)  # the actor, sampling
        self.critic = ValueOperator(EnsembleMLP(init, (*sizes, 1), "tanh", None, "orthogonal", 1.0),
                                    in_keys=["observation"])
        self.gae = GAE(gamma=cfg.gamma, lmbda=cfg.lmbda, value_network=self.critic, average_gae=False)
        # Per-sample terms (reduction "none"): each run's mean, summed over runs, so every
        # run's gradient is exactly what it would be alone. Value loss as baselines:
        # value_coef * 0.5 * max((v - R)^2, (v_clipped - R)^2).
        self.loss = ClipPPOLoss(self.actor, self.critic, clip_epsilon=cfg.clip, entropy_coeff=cfg.entropy,
                                critic_coeff=cfg.value_coef * 0.5, loss_critic_type="l2", clip_value=True,
                                normalize_advantage=False, reduction="none")
        self.params = list(self.actor.parameters()) + list(self.critic.parameters())
        self.optimizer = torch.optim.Adam(self.params, lr=cfg.lr, eps=cfg.adam_eps)
        self.updates = math.ceil(cfg.total_steps / cfg.rollout)
        self.episodes: list[list[float]] = [[] for _ in range(R)]  # returns of finished episodes
        self._running = np.zeros(R)

    def _anneal(self, update: int) -> None:
        frac = 1.0 - update / self.updates if self.cfg.anneal else 1.0
        for group in self.optimizer.param_groups:
            group["lr"] = self.cfg.lr * frac
        self.loss.clip_epsilon.fill_(self.cfg.clip * frac)

    def _record_episodes(self, batch: TensorDict) -> None:
        reward = batch["next", "reward"][..., 0].numpy().astype(np.float64)
        done = batch["next", "done"][..., 0].numpy()
        for t in range(reward.shape[1]):
            self._running += reward[:, t]
            for r in np.flatnonzero(done[:, t]):
                self.episodes[r].append(float(self._running[r]))
                self._running[r] = 0.0

    def update(self, batch: TensorDict, update: int) -> dict[str, float]:
        """One PPO update of every run on its rollout ``[R, rollout]``."""
        c, R = self.cfg, self.runs
        self._anneal(update)
        with torch.no_grad():
            self.gae(batch)
        n = batch.shape[1]
        rows = torch.arange(R)[:, None]
        logs = {"loss_objective": 0.0, "loss_critic": 0.0, "loss_entropy": 0.0, "grad_norm": 0.0}
        steps = 0
        for _ in range(c.epochs):
            order = torch.stack([torch.randperm(n, generator=g) for g in self.generators["shuffle"]])
            for start in range(0, n, c.minibatch):
                mb = batch[rows, order[:, start:start + c.minibatch]]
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
        """Train every run for ``total_steps``; episode returns per run.

        With ``checkpoint``, the whole state (networks, Adam, every random stream, the
        simulations mid-episode, the returns so far) is saved there atomically every
        ``checkpoint_every_s`` seconds and at the end, and a checkpoint found there is
        resumed: a run interrupted and resumed is bit for bit the run uninterrupted.
        """
        # Tiny tensors and MuJoCo's own threads: torch's intra-op threads would only
        # spin against the simulation (measured: tanh of 45 x 64 values took 7 ms).
        threads = torch.get_num_threads()
        torch.set_num_threads(1)
        try:
            return self._train(progress, log, checkpoint, checkpoint_every_s)
        finally:
            torch.set_num_threads(threads)

    def _identity(self) -> dict:
        cfg = asdict(self.cfg) if is_dataclass(self.cfg) else OmegaConf.to_container(self.cfg, resolve=True)
        return {"config": cfg, "seeds": [int(s) for s in self.seeds],
                "stiffness": self.env.base_env.stiffness.tolist()}

    def state_dict(self, update: int) -> dict:
        """Everything a resumed run needs, after ``update`` updates."""
        return {"format": CHECKPOINT_FORMAT, "identity": self._identity(), "update": update,
                "actor": self.actor.state_dict(), "critic": self.critic.state_dict(),
                "optimizer": self.optimizer.state_dict(), "noise": self.noise.state_dict(),
                "shuffle": [g.get_state() for g in self.generators["shuffle"]],
                "env": self.env.base_env.get_state(), "episodes": self.episodes, "running": self._running.copy()}

    def save(self, path: Path, update: int) -> None:
        """Write the checkpoint after ``update`` updates atomically: whole or not there."""
        with atomic_path(path) as tmp:
            torch.save(self.state_dict(update), tmp)

    def load(self, path: Path) -> dict:
        """The checkpoint at ``path``, checked to be this batch's; :class:`CheckpointError` if not."""
        try:
            state = torch.load(path, weights_only=False)
            if not isinstance(state, dict) or state.get("format") != CHECKPOINT_FORMAT:
                raise ValueError("not a tendon_rl PPO checkpoint")
        except Exception as e:  # truncated, corrupted or foreign: never half-used
            raise CheckpointError(f"{path} is not a readable checkpoint ({type(e).__name__}: {e}); "
                                  "delete it to start this training over") from None
        if state["identity"] != self._identity():
            raise CheckpointError(f"{path} is the checkpoint of another training (config, seeds or stiffness "
                                  "differ); delete it or choose another output directory")
        return state

    def _restore(self, state: dict) -> None:
        self.actor.load_state_dict(state["actor"])
        self.critic.load_state_dict(state["critic"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.noise.load_state_dict(state["noise"])
        for g, st in zip(self.generators["shuffle"], state["shuffle"]):
            g.set_state(st)
        self.episodes = [list(e) for e in state["episodes"]]
        self._running = np.array(state["running"])

    def _train(self, progress, log, checkpoint, every_s):
        c, R = self.cfg, self.runs
        state = self.load(checkpoint) if checkpoint is not None and Path(checkpoint).exists() else None
        first = 0 if state is None else state["update"]
        if state is not None:
            print(f"PPO: resuming {checkpoint} after update {first} of {self.updates}", file=sys.stderr)
        if state is not None:
            self.env.base_env.set_state(state["env"])  # the collector's first reset resumes it
        left = self.updates - first
        collector = None
        if left:
            collector = Collector(self.env, self.collection_policy, frames_per_batch=R * c.rollout,
                                  total_frames=R * c.rollout * left, auto_register_policy_transforms=False)
        if state is not None:
            self._restore(state)  # after the collector: its trial call of the policy drew noise
        batches = iter(collector) if collector is not None else iter(())
        start = saved = time.perf_counter()
        with tqdm(total=self.updates, initial=first, desc=f"PPO ({R} runs)", unit="update",
                  disable=not progress, leave=False) as bar:
            for update in range(first, self.updates):
                t0 = time.perf_counter()
                with torch.no_grad():
                    batch = next(batches)
                t1 = time.perf_counter()
                self._record_episodes(batch)
                logs = self.update(batch, update)
                logs |= {"time/collect": t1 - t0, "time/update": time.perf_counter() - t1,
                         "time/fps": R * c.rollout * (update + 1 - first) / (time.perf_counter() - start)}
                if log is not None:
                    log(update, logs)
                bar.update(1)
                done = [e[-1] for e in self.episodes if e]
                if done:
                    bar.set_postfix(displacement=f"{0.01 * np.mean(done):.2f}")
                if checkpoint is not None and time.perf_counter() - saved >= every_s:
                    self.save(Path(checkpoint), update + 1)
                    saved = time.perf_counter()
        if collector is not None:
            collector.shutdown()
        if checkpoint is not None and (state is None or left):
            self.save(Path(checkpoint), self.updates)
        return self.episodes


def evaluate(ppo: PPO, run: int = 0) -> dict[str, np.ndarray]:
    """One deterministic episode (the policy's mean action) of ``run`` on a fresh env."""
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        td = ppo.env.rollout(1000, ppo.actor, break_when_any_done=False)
    nxt = td["next"]
    return {"qpos": torch.cat([nxt["chassis_pos"], nxt["joint_pos"]], -1)[run].numpy(),
            "action": td["action"][run].clamp(0, 1).numpy(), "reward": nxt["reward"][run, :, 0].numpy()}


def run(cfg, run_dir) -> dict:
    """``algo=ppo``: train one run (K = ``stiffness``, ``seed``) on the ``locomotion`` task."""
    from tendon_rl import tracking
    from tendon_rl.envs import make_model
    from tendon_rl.recording import record_trajectory

    if cfg.task != "locomotion":
        raise ConfigError(f"algo=ppo trains on task=locomotion (the gantry body); got task={cfg.task!r}")
    c = cfg.algo
    for name in ("total_steps", "rollout", "epochs", "minibatch"):
        if getattr(c, name) < 1:
            raise ConfigError(f"algo.{name} must be an integer >= 1; got {getattr(c, name)!r}")
    if c.rollout % c.minibatch:
        raise ConfigError(f"algo.rollout ({c.rollout}) must be a multiple of algo.minibatch ({c.minibatch})")
    for name in ("lr", "adam_eps", "max_grad_norm"):
        if not getattr(c, name) > 0:
            raise ConfigError(f"algo.{name} must be > 0; got {getattr(c, name)!r}")
    wandb_run = tracking.start(cfg, run_dir, name=f"ppo_k{cfg.stiffness:g}_s{cfg.seed}")
    ppo = PPO(c, [cfg.stiffness], [cfg.seed], **cfg.model)

    def log(update, logs):
        if wandb_run is not None:
            ep = ppo.episodes[0]
            wandb_run.log(logs | ({"train/displacement": 0.01 * ep[-1]} if ep else {}), step=update)

    returns = ppo.train(log=log, checkpoint=run_dir / "checkpoint.pt", checkpoint_every_s=cfg.checkpoint_s)[0]
    ev = evaluate(ppo)
    record_trajectory(run_dir / "eval_episode.rrd", make_model("gantry", cfg.stiffness, **cfg.model), ev["qpos"],
                      dt=ppo.control_dt, activation=ev["action"], contacts=True,
                      extra_scalars={"chassis_x": ev["qpos"][:, 0], "reward": ev["reward"]},
                      name=f"tendon_rl_ppo_k{cfg.stiffness:g}_s{cfg.seed}")
    metrics = {"episodes": len(returns),
               "displacement": [0.01 * r for r in returns],
               "displacement_m": [r * ppo.control_dt for r in returns],
               "eval_displacement_m": float(ev["qpos"][-1, 0] - ev["qpos"][0, 0])}
    metrics["final_displacement"] = metrics["displacement"][-1] if returns else None
    if wandb_run is not None:
        wandb_run.summary.update({"eval/displacement_m": metrics["eval_displacement_m"]})
        wandb_run.finish()
    return metrics


def _register():
    from tendon_rl.algos.registry import register

    register("ppo", PPOConfig, run, task="locomotion")


_register()
