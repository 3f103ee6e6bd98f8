"""Experiment 4 (paper Fig. 6): PPO locomotion across stiffness.

Per K and run (paired across K by seed): the published PPO agent trained on the
``gantry`` body for 500 episodes. All K x runs train at once in one process: one
batched simulation, ensembles of per-run networks (:class:`~tendon_rl.algos.ppo.PPO`).
"""

from __future__ import annotations

from tendon_rl.algos.ppo import PPO
from tendon_rl.seeding import run_seed

NAME = "locomotion_ppo"


def run(cfg, runs, checkpoint=None) -> list[dict]:
    """Rows of Monte Carlo runs ``runs`` (indices) at every stiffness of ``cfg``; training
    resumes from ``checkpoint`` if there is one there, and saves it there as it goes."""
    members = [(float(k), i) for k in cfg.stiffness for i in runs]
    ppo = PPO(cfg.ppo, [k for k, _ in members], [run_seed(cfg.seed, i) for _, i in members], **cfg.model)
    returns = ppo.train(progress=cfg.progress, checkpoint=checkpoint, checkpoint_every_s=cfg.checkpoint_s)
    rows = []
    for (k, i), episodes, diverged in zip(members, returns, ppo.episodes.diverged):
        base = dict(experiment=NAME, condition="", stiffness=k, run=i, task="locomotion", joint="")
        # As G2P's: a run whose simulation diverged gets a diverged row; its diverged
        # episodes (cut short, reward 0 after the divergence) have no displacement.
        if any(diverged):
            rows.append(dict(base, step=0, metric="diverged", value=1.0))
        for e, (ret, bad) in enumerate(zip(episodes, diverged), start=1):
            if not bad:
                rows.append(dict(base, step=e, metric="displacement", value=0.01 * ret))
                rows.append(dict(base, step=e, metric="displacement_m", value=ret * ppo.control_dt))
    return rows
