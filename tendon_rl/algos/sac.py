"""``algo=sac``: Soft Actor-Critic, composed from TorchRL parts.

The batched env of the task (``num_envs`` simulations), its named observations
concatenated into ``observation`` (``CatTensors``), a TanhNormal actor on [0, 1]
activations, twin Q critics, ``SACLoss`` with ``SoftUpdate`` target critics, a
``ReplayBuffer`` on a ``LazyTensorStorage`` and a ``Collector`` that acts at random for
the first ``init_random_frames`` frames. Its options (:class:`SACConfig`) are in
:mod:`tendon_rl.algos.configs` and it registers in :mod:`tendon_rl.algos`.

    python -m tendon_rl.train algo=sac task=locomotion algo.total_frames=50000

SAC is here to show that composition, not to reproduce a figure; the defaults are modest.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import torch
from omegaconf import DictConfig
from tensordict.nn import NormalParamExtractor, TensorDictModule
from torch import nn
from torchrl.collectors import Collector
from torchrl.data import LazyTensorStorage, ReplayBuffer
from torchrl.envs import CatTensors, Compose, RewardSum, TransformedEnv
from torchrl.modules import MLP, ProbabilisticActor, TanhNormal, ValueOperator
from torchrl.objectives import SACLoss, SoftUpdate
from tqdm import tqdm

from tendon_rl import seeding
from tendon_rl.algos.common import body_options, logger, single_threaded, tracking_evaluation
from tendon_rl.algos.configs import SACConfig  # noqa: F401  (its options; registered in tendon_rl.algos)
from tendon_rl.config import stiffness_text, stiffness_value
from tendon_rl.envs import make_env
from tendon_rl.envs.tasks import Tracking

# Observation entries the policy sees: the chassis and joints where the body has a
# chassis (locomotion, walk), else the joints, tendons and muscle activations.
CHASSIS_KEYS = ("chassis_pos", "chassis_vel", "joint_pos", "joint_vel")
AIR_KEYS = ("joint_pos", "joint_vel", "tendon_length", "activation")
LAST_EPISODES = 10  # episode_return_mean is over at most this many last finished episodes


def observation_keys(env) -> list[str]:
    """The observation entries the policy sees on ``env`` (see :data:`CHASSIS_KEYS`)."""
    present = set(env.observation_spec.keys())
    keys = CHASSIS_KEYS if "chassis_pos" in present else AIR_KEYS
    if env.layout.body.policy_sees_target:
        keys += ("target",)
    return [k for k in keys if k in present]


def make_modules(env, hidden) -> tuple[ProbabilisticActor, ValueOperator]:
    """The TanhNormal actor on the action bounds and one Q critic on (observation, action)."""
    spec = env.action_spec_unbatched  # [3]; the batched spec [N, 3] would give SACLoss a target entropy of -3N
    n_obs = env.observation_spec_unbatched["observation"].shape[-1]
    n_act = spec.shape[-1]
    net = nn.Sequential(MLP(in_features=n_obs, out_features=2 * n_act, num_cells=list(hidden),
                            activation_class=nn.ReLU),
                        NormalParamExtractor())
    actor = ProbabilisticActor(
        TensorDictModule(net, in_keys=["observation"], out_keys=["loc", "scale"]),
        in_keys=["loc", "scale"], spec=spec, distribution_class=TanhNormal,
        distribution_kwargs={"low": spec.space.low, "high": spec.space.high},
        return_log_prob=False)
    qvalue = ValueOperator(MLP(in_features=n_obs + n_act, out_features=1, num_cells=list(hidden),
                               activation_class=nn.ReLU),
                           in_keys=["observation", "action"])
    return actor, qvalue


def _finite(x) -> float | None:
    x = float(x)
    return x if math.isfinite(x) else None


def run(cfg: DictConfig, run_dir: Path) -> dict:
    name = f"sac_{cfg.task}_k{stiffness_text(cfg.stiffness)}_s{cfg.seed}"
    with single_threaded(), logger(cfg, run_dir, name=name) as log:
        metrics = _train(cfg, log, run_dir)
        log.summary({f"eval/{k}": v for k, v in metrics.items() if v is not None})
        return metrics


def _train(cfg: DictConfig, log, run_dir: Path) -> dict:
    a = cfg.algo
    rng = seeding.generators(cfg.seed, 1, seeding.POLICY)[0]
    # Network init, action sampling, random frames and buffer sampling use torch's global generator.
    torch.manual_seed(int(rng.integers(2**62)))

    # One run's K in each of its simulations (a flat list of three would be one K per simulation).
    base = make_env(cfg.task, stiffness=[stiffness_value(cfg.stiffness)], num_envs=cfg.algo.num_envs, seed=cfg.seed,
                    **cfg.model, **body_options(cfg))
    keys = observation_keys(base)
    env = TransformedEnv(base, Compose(CatTensors(keys, "observation", sort=False), RewardSum()))
    actor, metrics = train(env, a, log, desc=f"sac on {cfg.task}")
    if isinstance(base.task, Tracking):  # how well it tracks, against holding still
        # (keeping the joints and target, which the training env's CatTensors consumes)
        seen = TransformedEnv(base, CatTensors(keys, "observation", sort=False, del_keys=False))
        metrics |= tracking_evaluation(seen, actor, record=run_dir / "eval_episode.rrd",
                                       name=f"tendon_rl_sac_{cfg.task}_k{stiffness_text(cfg.stiffness)}_s{cfg.seed}")
    return metrics


def train(env, a, log, desc: str = "sac") -> tuple[ProbabilisticActor, dict]:
    """SAC on ``env`` with the options ``a`` (:class:`SACConfig`), from torch's global generator:
    the trained actor and the run's metrics.

    ``env``: a TorchRL env with an ``observation`` entry, ``("next", "diverged")`` beside its
    reward and ``RewardSum``'s ``episode_reward``. Its own module so that a test can train on
    a task whose best action is known.
    """
    actor, qvalue = make_modules(env, a.hidden)
    with torch.no_grad():  # initialise any lazy shapes and check the wiring once
        td = env.fake_tensordict()
        actor(td)
        qvalue(td)

    loss = SACLoss(actor, qvalue, num_qvalue_nets=2, alpha_init=a.alpha_init,
                   action_spec=env.action_spec_unbatched)
    loss.make_value_estimator(gamma=a.gamma)  # SACLoss(gamma=...) is an error in TorchRL 0.15
    target_update = SoftUpdate(loss, tau=a.tau)
    optimisers = [
        torch.optim.Adam(loss.actor_network_params.flatten_keys().values(), lr=a.lr),
        torch.optim.Adam(loss.qvalue_network_params.flatten_keys().values(), lr=a.lr),
        torch.optim.Adam([loss.log_alpha], lr=a.lr),
    ]
    buffer = ReplayBuffer(storage=LazyTensorStorage(a.buffer_size), batch_size=a.batch_size)
    collector = Collector(env, actor, frames_per_batch=a.frames_per_batch, total_frames=a.total_frames,
                          init_random_frames=a.init_random_frames, auto_register_policy_transforms=False)
    updates_per_batch = max(1, round(a.frames_per_batch * a.utd_ratio))

    returns, diverged, frames, updates, last = [], 0, 0, 0, None
    start = time.perf_counter()
    with tqdm(total=a.total_frames, unit="frame", desc=desc, leave=False) as bar:
        for batch in collector:
            done = batch["next", "done"]
            returns += batch["next", "episode_reward"][done].tolist()
            diverged += int(batch["next", "diverged"][done].sum())
            buffer.extend(batch.reshape(-1))
            frames += batch.numel()
            bar.update(batch.numel())
            if frames < a.init_random_frames or len(buffer) < a.batch_size:
                continue
            for _ in range(updates_per_batch):
                out = loss(buffer.sample())
                # The actor loss sees detached critic parameters: one backward serves all three.
                (out["loss_actor"] + out["loss_qvalue"] + out["loss_alpha"]).backward()
                for opt in optimisers:
                    opt.step()
                    opt.zero_grad(set_to_none=True)
                target_update.step()
                updates += 1
            last = out.detach()
            log.log({f"train/{k}": float(last[k]) for k in ("loss_actor", "loss_qvalue", "loss_alpha", "alpha")}
                    | {"train/episodes": len(returns)}, step=frames)
            bar.set_postfix(q=f"{last['loss_qvalue'].item():.3g}", alpha=f"{last['alpha'].item():.3g}")
    collector.shutdown()
    elapsed = time.perf_counter() - start
    tail = returns[-LAST_EPISODES:]
    losses = {k: None if last is None else _finite(last[k])
              for k in ("loss_actor", "loss_qvalue", "loss_alpha", "alpha", "entropy")}
    return actor, {
        "episodes": len(returns),
        "episode_return_mean": float(np.mean(tail)) if tail else None,
        "diverged_episodes": diverged,
        "frames": frames,
        "frames_per_second": frames / elapsed,
        "gradient_steps": updates,
        **losses,
    }

