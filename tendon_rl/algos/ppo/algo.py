"""``algo=ppo``: one PPO run (a batch of one of :class:`~tendon_rl.algos.ppo.trainer.PPO`)
on the ``locomotion`` task, then one deterministic evaluation episode recorded to rerun.

``python -m tendon_rl.train algo=ppo stiffness=5000 seed=3`` is run 3 of
``python -m tendon_rl.reproduce experiment=locomotion_ppo`` at K = 5000.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import torch

from tendon_rl.algos.common import body_options, logger, model_options, tracking_evaluation
from tendon_rl.algos.ppo.trainer import PPO
from tendon_rl.config import stiffness_text, stiffness_value
from tendon_rl.files import write_figure


def evaluate(ppo: PPO) -> dict[str, np.ndarray]:
    """One deterministic episode (the policy's mean action) of the first run, from a reset."""
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        td = ppo.env.rollout(1000, ppo.actor, break_when_any_done=False)
    nxt = td["next"]
    return {"qpos": torch.cat([nxt["chassis_pos"], nxt["joint_pos"]], -1)[0].numpy(),
            "action": td["action"][0].clamp(0, 1).numpy(), "reward": nxt["reward"][0, :, 0].numpy()}


def learning_curve(path: Path, displacement_m: list[float], diverged: list[bool], title: str) -> None:
    """The run's displacement per episode (m), diverged episodes marked, as a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.5))
    episodes = np.arange(1, len(displacement_m) + 1)
    ax.plot(episodes, displacement_m, lw=1)
    bad = np.asarray(diverged, dtype=bool)
    if bad.any():
        ax.plot(episodes[bad], np.asarray(displacement_m)[bad], "rx", label="diverged")
        ax.legend()
    ax.set(xlabel="episode", ylabel="chassis displacement (m)", title=title)
    fig.tight_layout()
    try:
        write_figure(path, fig, dpi=120)
    finally:
        plt.close(fig)


def run(cfg, run_dir: Path) -> dict:
    """``algo=ppo``: train one run (K = ``stiffness``, ``seed``) on the ``locomotion`` task.

    Besides the metrics: ``checkpoint.pt``, ``learning_curve.png`` and the evaluation
    episode ``eval_episode.rrd`` in ``run_dir``. ``seconds`` counts every process that
    worked on the training, up to its last checkpoint."""
    from tendon_rl.envs import make_model
    from tendon_rl.recording import record_trajectory

    began = time.perf_counter()
    k, name = stiffness_value(cfg.stiffness), stiffness_text(cfg.stiffness)  # a number, or one per tendon
    if cfg.task != "locomotion":
        return _tracking(cfg, run_dir, k, name, began)
    with logger(cfg, run_dir, name=f"ppo_k{name}_s{cfg.seed}") as log:
        ppo = PPO(cfg.algo, [k], [cfg.seed], **cfg.model)

        def log_update(update, logs):
            ep = ppo.episodes.returns[0]
            log.log(logs | ({"train/displacement": 0.01 * ep[-1]} if ep else {}), step=update)

        returns = ppo.train(log=log_update, checkpoint=run_dir / "checkpoint.pt",
                            checkpoint_every_s=cfg.checkpoint_s)[0]
        diverged = ppo.episodes.diverged[0]
        ev = evaluate(ppo)
        record_trajectory(run_dir / "eval_episode.rrd", make_model("gantry", k, **model_options(cfg)),
                          ev["qpos"], dt=ppo.control_dt, activation=ev["action"], contacts=True,
                          extra_scalars={"chassis_x": ev["qpos"][:, 0], "reward": ev["reward"]},
                          name=f"tendon_rl_ppo_k{name}_s{cfg.seed}")
        metrics = {"episodes": len(returns),
                   "displacement": [0.01 * r for r in returns],
                   "displacement_m": [r * ppo.control_dt for r in returns],
                   "eval_displacement_m": float(ev["qpos"][-1, 0] - ev["qpos"][0, 0])}
        metrics["final_displacement"] = metrics["displacement"][-1] if returns else None
        metrics["diverged_episodes"] = int(sum(diverged))
        learning_curve(run_dir / "learning_curve.png", metrics["displacement_m"], diverged,
                       f"PPO, K = {stiffness_text(k, '/')} N/m, seed {cfg.seed}")
        log.summary({"eval/displacement_m": metrics["eval_displacement_m"]})
    metrics["seconds"] = ppo.seconds_before + time.perf_counter() - began
    return metrics


def _tracking(cfg, run_dir: Path, k, name: str, began: float) -> dict:
    """``algo=ppo task=cyclical|p2p``: PPO on a tracking task of the run's body (reward:
    minus the squared joint-angle error of each step), then one deterministic episode,
    whose RMSE per joint (ignoring its first 25 %, as G2P's) and that of holding the
    initial posture on the same target are recorded."""
    with logger(cfg, run_dir, name=f"ppo_{cfg.task}_k{name}_s{cfg.seed}") as log:
        ppo = PPO(cfg.algo, [k], [cfg.seed], task=cfg.task, **cfg.model, **body_options(cfg))
        returns = ppo.train(log=lambda update, logs: log.log(logs, step=update), checkpoint=run_dir / "checkpoint.pt",
                            checkpoint_every_s=cfg.checkpoint_s)[0]
        ev = tracking_evaluation(ppo.env, ppo.actor, record=run_dir / "eval_episode.rrd",
                                 name=f"tendon_rl_ppo_{cfg.task}_k{name}_s{cfg.seed}")
        metrics = {"episodes": len(returns), "episode_return": [float(r) for r in returns],
                   "final_return": float(returns[-1]) if returns else None,
                   "eval_return": ev["eval_return"],
                   "diverged_episodes": int(sum(ppo.episodes.diverged[0])),
                   "eval_rmse": ev["eval_rmse"], "baseline_rmse": ev["baseline_rmse"]}
        log.summary({"eval/rmse": metrics["eval_rmse"]["mean"]})
    metrics["seconds"] = ppo.seconds_before + time.perf_counter() - began
    return metrics


def summary(record: dict) -> str:
    """``train``'s line for a PPO run: what it trained, the last episode's and the
    evaluation's displacement and the time, each with its unit."""
    if "eval_rmse" in record:  # a tracking task
        return (f"ppo on {record['task']}, K = {stiffness_text(record['stiffness'], '/')} N/m, seed {record['seed']}: "
                f"{record['episodes']} "
                f"episodes in {record['timing']['seconds']:.1f} s; evaluation RMSE {record['eval_rmse']['mean']:.4g} "
                f"rad (holding still: {record['baseline_rmse']['mean']:.4g} rad); "
                f"{record['diverged_episodes']} diverged episodes")
    def metres(x):
        return "none" if x is None else f"{x:.3f} m"

    last = record["displacement_m"][-1] if record["displacement_m"] else None
    paper = record["final_displacement"]
    paper = "" if paper is None else f" ({paper:.4g} as the paper's 0.01 x return)"
    seconds = record["timing"]["seconds"]
    return (f"ppo, K = {stiffness_text(record['stiffness'], '/')} N/m, seed {record['seed']}: "
            f"{record['episodes']} episodes in {seconds:.1f} s; last episode's displacement {metres(last)}{paper}, "
            f"evaluation episode's {metres(record['eval_displacement_m'])}; {record['diverged_episodes']} "
            "diverged episodes")
