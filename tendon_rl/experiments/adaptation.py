"""Experiment 2 (paper Fig. 4): adapting to a change of stiffness.

Per run: babble on A and train map A; babble on B (same activations) and train map B.
Four conditions, each from its own copy of a babbled map (and its data, optimiser and
streams): A_A (babbled on A, run on A), A_B, B_B, B_A. Each makes attempt 0 with the
babbled map, then 5 rounds of [append attempt data -> refine 5 epochs -> new attempt] on
the same target, for the cyclical task and for a point-to-point target drawn per
condition. All runs (of one batch), conditions and tasks run as one batch.
"""

from __future__ import annotations

import numpy as np

from tendon_rl import targets
from tendon_rl.algos.g2p.core import G2P
from tendon_rl.experiments.common import rmse_rows
from tendon_rl.seeding import run_seed
from tendon_rl.targets import p2p_target

NAME = "adaptation"
CONDITIONS = ("A_A", "A_B", "B_A", "B_B")  # babbled on, run on
TASKS = ("cyclical", "p2p")


def run(cfg, runs, checkpoint=None) -> list[dict]:
    """Rows of Monte Carlo runs ``runs`` (indices), every condition and task."""
    c, runs = cfg.g2p, list(runs)
    R = len(runs)
    a, b = (float(k) for k in cfg.stiffness)
    seeds = [run_seed(cfg.seed, i) for i in runs]
    babbled = G2P(c, seeds + seeds, progress=cfg.progress, **cfg.model)
    babbled.babble([a] * R + [b] * R)
    babbled.fit()
    k_of = {"A": a, "B": b}
    members = [(task, cond, j) for task in TASKS for cond in CONDITIONS for j in range(R)]
    g2p = babbled.select([j + (R if cond[0] == "B" else 0) for _, cond, j in members])
    stiffness = [k_of[cond[2]] for _, cond, _ in members]
    n = c.attempt_samples
    goal = np.stack([targets.cyclical(n) if task == "cyclical"
                     else p2p_target(seeds[j], n, c.p2p_levels, salt=1 + CONDITIONS.index(cond))
                     for task, cond, j in members])
    rows = []
    for attempt in range(c.adaptation_refinements + 1):
        rec = g2p.attempt(goal, stiffness, f"attempt {attempt}")
        err = g2p.rmse(rec)
        for m, (task, cond, j) in enumerate(members):
            if not g2p.diverged[m]:
                base = dict(experiment=NAME, condition=cond, stiffness=stiffness[m], run=runs[j])
                rows += rmse_rows(base, task, err[m], step=attempt)
        if attempt < c.adaptation_refinements:
            g2p.refine(rec)
    for m, (task, cond, j) in enumerate(members):
        if g2p.diverged[m]:
            rows.append(dict(experiment=NAME, condition=cond, stiffness=stiffness[m], run=runs[j], task=task, step=0,
                             joint="", metric="diverged", value=1.0))
    return rows
