"""Experiment 1 (paper Figs. 2 and 3): how stiffness changes learning and accuracy.

For each K and each of R Monte Carlo runs (paired across K by seed): babble -> train
the map (20 epochs) -> a cyclical attempt -> a point-to-point attempt with the same,
unrefined map. All K x R runs (of one batch) babble in one batched simulation, train as one ensemble
and attempt in one batch.
"""

from __future__ import annotations

import numpy as np

from tendon_rl import targets
from tendon_rl.algos.g2p.core import G2P
from tendon_rl.experiments.common import curve_rows, rmse_rows
from tendon_rl.seeding import run_seed
from tendon_rl.targets import p2p_target

NAME = "stiffness_sweep"


def run(cfg, runs, checkpoint=None) -> list[dict]:
    """Rows of Monte Carlo runs ``runs`` (indices) at every stiffness of ``cfg``."""
    c = cfg.g2p
    members = [(float(k), i) for k in cfg.stiffness for i in runs]
    stiffness = [k for k, _ in members]
    seeds = [run_seed(cfg.seed, i) for _, i in members]
    g2p = G2P(c, seeds, progress=cfg.progress, **cfg.model)
    g2p.babble(stiffness)
    curves = g2p.fit()
    n = c.attempt_samples
    cyclical = np.broadcast_to(targets.cyclical(n), (len(members), n, 2))
    p2p = np.stack([p2p_target(s, n, c.p2p_levels) for s in seeds])
    errors = {"cyclical": g2p.rmse(g2p.attempt(cyclical, stiffness, "cyclical attempts")),
              "p2p": g2p.rmse(g2p.attempt(p2p, stiffness, "p2p attempts"))}
    rows = []
    for m, (k, i) in enumerate(members):
        base = dict(experiment=NAME, condition="", stiffness=k, run=i)
        if g2p.diverged[m]:
            rows.append(dict(base, task="", step=0, joint="", metric="diverged", value=1.0))
            continue
        rows += curve_rows(base, {key: v[m] for key, v in curves.items()})
        for task, err in errors.items():
            rows += rmse_rows(base, task, err[m])
    return rows
