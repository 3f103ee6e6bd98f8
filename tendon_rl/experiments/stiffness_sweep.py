"""Experiment 1 (paper Figs. 2 and 3): how stiffness changes learning and accuracy.

For each K and each of R Monte Carlo runs (paired across K by seed): babble -> train
the map (20 epochs) -> a cyclical attempt -> a point-to-point attempt with the same,
unrefined map. All K x R runs (of one batch) babble in one batched simulation, train as one ensemble
and attempt in one batch. :func:`sweep` and :func:`rows` are this protocol for any model
options, which the elasticity experiment runs once per spring kind. On a body other than
the leg (``body=``) the targets are its own, the rows name its joints, and each run adds
``baseline_rmse`` rows: holding the initial posture on the same targets.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from tendon_rl.algos.common import body_options
from tendon_rl.algos.g2p.core import G2P
from tendon_rl.experiments.common import curve_rows, rmse_rows
from tendon_rl.seeding import run_seed

NAME = "stiffness_sweep"


@dataclass
class Sweep:
    """Experiment 1's protocol done for a batch: its runs (K, run index), their G2P batch,
    training curves and the two attempts (as :meth:`G2P.attempt` records them)."""

    members: list[tuple[float, int]]
    g2p: G2P
    curves: dict[str, np.ndarray]
    attempts: dict  # task -> recorded attempt
    goals: dict = field(default_factory=dict)  # task -> its targets [runs, T, joints] (for baselines)


def sweep(cfg, runs, **model_options) -> Sweep:
    """Monte Carlo runs ``runs`` (indices) at every stiffness of ``cfg`` on the body ``model_options``
    make (the leg unless they name another)."""
    c = cfg.g2p
    members = [(float(k), i) for k in cfg.stiffness for i in runs]
    stiffness = [k for k, _ in members]
    seeds = [run_seed(cfg.seed, i) for _, i in members]
    g2p = G2P(c, seeds, progress=cfg.progress, **model_options)
    g2p.babble(stiffness)
    curves = g2p.fit()
    n = c.attempt_samples
    cyclical = g2p.cyclical_target(n)
    goals = {"cyclical": np.broadcast_to(cyclical, (len(members), *cyclical.shape)),
             "p2p": np.stack([g2p.p2p_target(s, n, c.p2p_levels) for s in seeds])}
    attempts = {task: g2p.attempt(goal, stiffness, f"{task} attempts") for task, goal in goals.items()}
    return Sweep(members, g2p, curves, attempts, goals)


def rows(s: Sweep, experiment: str = NAME, condition: str = "") -> list[dict]:
    """Result rows of a :class:`Sweep`: a diverged run's one ``diverged`` row, else its MSE
    curves and each task's RMSE."""
    errors = {task: s.g2p.rmse(a) for task, a in s.attempts.items()}
    layout = s.g2p.layout
    # What holding the initial posture scores on the same targets: another body's scale of "good"
    # (the paper's body's rows are the published table's).
    baselines = {} if layout.body.published else {task: s.g2p.baseline_rmse(goal) for task, goal in s.goals.items()}
    out = []
    for m, (k, i) in enumerate(s.members):
        base = dict(experiment=experiment, condition=condition, stiffness=k, run=i)
        if s.g2p.diverged[m]:
            out.append(dict(base, task="", step=0, joint="", metric="diverged", value=1.0))
            continue
        out += curve_rows(base, {key: v[m] for key, v in s.curves.items()})
        for task, err in errors.items():
            out += rmse_rows(base, task, err[m], joints=layout.joints)
        for task, err in baselines.items():
            out += rmse_rows(base, task, err[m], joints=layout.joints, metric="baseline_rmse")
    return out


def run(cfg, runs, checkpoint=None) -> list[dict]:
    """Rows of Monte Carlo runs ``runs`` (indices) at every stiffness of ``cfg``."""
    return rows(sweep(cfg, runs, **cfg.model, **body_options(cfg)))
