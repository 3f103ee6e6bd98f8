"""``algo=ppo``: one PPO run (a batch of one of :class:`~tendon_rl.algos.ppo.trainer.PPO`)
on the ``locomotion`` task, then one deterministic evaluation episode recorded to rerun.

``python -m tendon_rl.train algo=ppo stiffness=5000 seed=3`` is run 3 of
``python -m tendon_rl.reproduce experiment=locomotion_ppo`` at K = 5000.
"""

from __future__ import annotations

import numpy as np
import torch

from tendon_rl.algos.ppo.config import PPOConfig
from tendon_rl.algos.ppo.trainer import PPO
from tendon_rl.algos.registry import register
from tendon_rl.errors import ConfigError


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


register("ppo", PPOConfig, run, task="locomotion")
