"""Experiment 3 (paper Fig. 5): G2P locomotion across stiffness.

Per K and run (paired across K by seed): babble in the air (3 min), train the map (20
epochs), then the exploration/exploitation search on the ``walk`` body with that map,
unrefined. All runs babble, train and search together; each search round is one
batched open-loop rollout.
"""

from __future__ import annotations

import numpy as np

from tendon_rl.algos.g2p.core import G2P
from tendon_rl.algos.g2p.locomotion import search
from tendon_rl.seeding import run_seed

NAME = "locomotion_g2p"
METRICS = ("success", "reward", "energy", "exploration_attempts")


def run(cfg, runs, checkpoint=None) -> list[dict]:
    """Rows of Monte Carlo runs ``runs`` (indices) at every stiffness of ``cfg``."""
    members = [(float(k), i) for k in cfg.stiffness for i in runs]
    stiffness = [k for k, _ in members]
    g2p = G2P(cfg.g2p, [run_seed(cfg.seed, i) for _, i in members], progress=cfg.progress, **cfg.model)
    g2p.babble(stiffness)
    g2p.fit()
    found = search(g2p, stiffness, cfg.walk_search)
    rows = []
    for m, (k, i) in enumerate(members):
        base = dict(experiment=NAME, condition="", stiffness=k, run=i, task="walk", step=0, joint="")
        if g2p.diverged[m]:
            rows.append(dict(base, metric="diverged", value=1.0))
            continue
        # A run that never walked forward has no best features: no reward or energy to report.
        has_features = bool(np.isfinite(found["features"][m]).all())
        rows += [dict(base, metric=name, value=float(found[name][m])) for name in METRICS
                 if has_features or name in ("success", "exploration_attempts")]
    return rows
