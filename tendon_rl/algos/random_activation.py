"""``algo=random``: babble random activations on a task, and measure what happens.

The policy is :func:`~tendon_rl.algos.babbling.babbling_policy` (each simulation
replays its own babbling signal from the start of every episode); a TorchRL
``Collector`` drives it on the batched env. A baseline for any task, and the quickest check that a
task, a stiffness and the machinery work.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from omegaconf import DictConfig
from torchrl.collectors import Collector
from torchrl.envs import StepCounter, TransformedEnv
from tqdm import tqdm

from tendon_rl.algos.babbling import babbling_policy
from tendon_rl.algos.common import Episodes, body_options, logger
from tendon_rl.config import stiffness_text, stiffness_value
from tendon_rl.envs import make_env
from tendon_rl.envs.tasks import get_task


def run(cfg: DictConfig, run_dir: Path) -> dict:
    task = get_task(cfg.task)
    steps = cfg.algo.steps or task.time_limit
    n = cfg.algo.num_envs
    env = TransformedEnv(
        # One run's K in each of its simulations (a flat list of three would be one K per simulation).
        make_env(cfg.task, stiffness=[stiffness_value(cfg.stiffness)], num_envs=n, seed=cfg.seed, **cfg.model,
                 **body_options(cfg)),
        StepCounter())
    layout = env.base_env.layout
    policy = babbling_policy(n, horizon=task.time_limit, seed=cfg.seed, p_jump=cfg.algo.p_jump,
                             ranges=layout.ctrlrange if layout.body.scales_controls else None)
    # The largest chunk that divides the run, so the collector gathers exactly n * steps.
    chunk = max(d for d in range(1, min(cfg.algo.chunk, steps) + 1) if steps % d == 0)
    collector = Collector(env, policy, frames_per_batch=n * chunk, total_frames=n * steps,
                          auto_register_policy_transforms=False)
    episodes, total_reward, frames = Episodes(n), 0.0, 0
    start = time.perf_counter()
    with logger(cfg, run_dir, name=f"random_{cfg.task}_k{stiffness_text(cfg.stiffness)}_s{cfg.seed}") as log, \
            tqdm(total=n * steps, unit="step", desc=f"random on {cfg.task}", leave=False) as bar:
        for batch in collector:
            episodes.add(batch)
            total_reward += batch["next", "reward"][..., 0].numpy().astype(np.float64).sum()
            frames += n * chunk
            bar.update(n * chunk)
            log.log({"train/mean_reward": total_reward / frames}, step=frames)
        collector.shutdown()
        elapsed = time.perf_counter() - start
        returns = episodes.in_order
        metrics = {
            "episodes": len(returns),
            "episode_return_mean": float(np.mean(returns)) if returns else None,
            "mean_reward": total_reward / frames,
            "diverged_episodes": int(sum(map(sum, episodes.diverged))),
            "steps": frames,
            "steps_per_second": frames / elapsed,
        }
        log.summary({f"eval/{k}": v for k, v in metrics.items() if v is not None})
    return metrics

