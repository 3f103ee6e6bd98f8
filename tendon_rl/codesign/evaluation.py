"""Scoring candidates: many stiffness vectors x the same runs, as one G2P batch.

A candidate is a stiffness per actuated tendon of the body (the leg's T0, T1, T2). All candidates of a call share the
same run seeds (common random numbers: run r babbles the same activations and gets the
same p2p target at every K), and all C x R (candidate, run) pairs babble in one batched
simulation, train as one ensemble and attempt in one batch, Experiment 1's protocol
(:mod:`tendon_rl.experiments.stiffness_sweep`). A run's numbers do not depend on the
batch: a candidate scored alone with the same seeds gives the same numbers.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from tendon_rl import seeding
from tendon_rl.experiments.common import rmse_rows
from tendon_rl.seeding import run_seed

# What a run counts as once its simulation diverged: an error of pi rad, above what any
# attempt that stays in the joints' range can make (hip and knee span 2pi/3 and pi/2; the
# elbow 2.27 rad, the fingers' joints less).
DIVERGED_RMSE = math.pi
# Training seeds are drawn from [2^62, 2^63), held-out seeds are seed * 1e6 + i with
# seed <= 1e12: the two never coincide.
TRAINING_SEEDS = (2**62, 2**63)


def training_seeds(seed: int, generation: int, runs: int) -> list[int]:
    """The ``runs`` seeds every candidate of ``generation`` uses (new each generation)."""
    return _distinct(np.random.default_rng([seed, seeding.CODESIGN, 0, generation]), runs)


def _distinct(rng, runs: int) -> list[int]:
    """``runs`` distinct seeds of ``rng`` in TRAINING_SEEDS (a repeat is a 2^-62 event)."""
    out: list[int] = []
    while len(out) < runs:
        s = int(rng.integers(*TRAINING_SEEDS))
        if s not in out:
            out.append(s)
    return out


def rescore_seeds(seed: int, runs: int) -> list[int]:
    """The ``runs`` seeds on which the best candidate of each generation is scored again:
    from a stream of their own, in the training seeds' range (so never a held-out seed)."""
    return _distinct(np.random.default_rng([seed, seeding.CODESIGN, 3]), runs)


def heldout_seeds(seed: int, runs: int) -> list[int]:
    """Held-out run i is run i of Experiment 1 with this seed (the same babbling and targets)."""
    return [run_seed(seed, i) for i in range(runs)]


def walk_objective(rate, distance, runs: int):
    """The walk objective of a candidate's success ``rate`` and mean ``distance`` (m) over its
    ``runs``: the rate first, then the distance, as one number to minimise,
    -(rate + (1/2 + arctan(distance) / pi) / runs). The distance term is below 1/runs, the
    step between two success rates, so it orders only candidates of equal rate."""
    return -(rate + (0.5 + np.arctan(distance) / np.pi) / runs)


@dataclass
class Scores:
    """Per candidate and run ``[C, R, ...]``: the RMSE (rad; per joint of ``joints``, the leg's
    hip, knee; DIVERGED_RMSE where a run diverged) in the air, or walk ``success`` and
    ``distance`` (m); divergence ``[C, R]``; and where the time went."""

    rmse: np.ndarray | None
    diverged: np.ndarray
    physics_s: float  # babbling and the attempts (the simulation, with its collectors)
    training_s: float  # the ensemble fit of the inverse maps
    success: np.ndarray | None = None
    distance: np.ndarray | None = None
    joints: tuple[str, ...] = ("hip", "knee")

    @property
    def objective(self) -> np.ndarray:
        """Per candidate, lower is better: the mean RMSE over its runs and joints (rad), or
        :func:`walk_objective`."""
        if self.rmse is None:
            return walk_objective(self.success.mean(-1), self.distance.mean(-1), self.success.shape[-1])
        return self.rmse.mean(axis=(1, 2))

    def part(self, candidates: slice) -> "Scores":
        """The scores of some of the candidates (the times are the whole batch's)."""
        def cut(a):
            return None if a is None else a[candidates]
        return Scores(cut(self.rmse), self.diverged[candidates], self.physics_s, self.training_s,
                      cut(self.success), cut(self.distance), self.joints)


def task_targets(objective: str, seeds: list[int], g2p) -> np.ndarray:
    """The attempt's target ``[N, T, n]`` (rad) of each run, as Experiment 1 draws it on the
    body of ``g2p`` (a :class:`~tendon_rl.algos.g2p.core.G2P`)."""
    c = g2p.cfg
    if objective == "cyclical":
        target = g2p.cyclical_target(c.attempt_samples)
        return np.broadcast_to(target, (len(seeds), *target.shape))
    return np.stack([g2p.p2p_target(s, c.attempt_samples, c.p2p_levels) for s in seeds])


def score(cfg, stiffness: list[list[float]], seeds: list[int]) -> Scores:
    """Every candidate of ``stiffness`` (``[C][m]``, N/m) with every seed, one G2P batch."""
    from tendon_rl.algos.common import body_options  # (torch: imported when the work starts)
    from tendon_rl.algos.g2p.core import G2P

    C, R = len(stiffness), len(seeds)
    ks = [list(map(float, stiffness[c])) for c in range(C) for _ in range(R)]
    run_seeds = [s for _ in range(C) for s in seeds]
    start = time.perf_counter()
    g2p = G2P(cfg.g2p, run_seeds, progress=False, **cfg.model, **body_options(cfg))
    g2p.babble(ks)
    babbled = time.perf_counter()
    g2p.fit()
    fitted = time.perf_counter()
    if cfg.objective == "walk":
        from tendon_rl.algos.g2p.locomotion import search

        found = search(g2p, ks, cfg.walk_search)
        done = time.perf_counter()
        return Scores(None, g2p.diverged.reshape(C, R), (babbled - start) + (done - fitted), fitted - babbled,
                      success=found["success"].astype(float).reshape(C, R),
                      distance=np.where(g2p.diverged, 0.0, found["reward"]).reshape(C, R))
    attempt = g2p.attempt(task_targets(cfg.objective, run_seeds, g2p), ks, f"{cfg.objective} attempts")
    err = g2p.rmse(attempt)
    done = time.perf_counter()
    diverged = g2p.diverged | ~np.isfinite(err).all(axis=1)
    err = np.where(diverged[:, None], DIVERGED_RMSE, err)
    joints = g2p.layout.joints
    return Scores(err.reshape(C, R, len(joints)), diverged.reshape(C, R),
                  physics_s=(babbled - start) + (done - fitted), training_s=fitted - babbled, joints=joints)


def condition(k) -> str:
    """The ``condition`` of a per-tendon stiffness: ``K=k0/k1/...`` (values %g)."""
    return "K=" + "/".join(f"{float(v):g}" for v in k)


def stiffness_of_condition(text: str) -> list[float]:
    return [float(v) for v in text.removeprefix("K=").split("/")]


def rows(experiment: str, task: str, stiffness: list[list[float]], scores: Scores, step: int,
         runs: list[int]) -> list[dict]:
    """Result rows (the shared columns) of scored candidates: per run, the RMSE of each joint
    and their mean (or walk ``success`` and ``distance``), and a ``diverged`` row where a run diverged. ``stiffness`` is the mean of
    the tendons' values, ``condition`` names them all."""
    out = []
    for c, k in enumerate(stiffness):
        for r, run in enumerate(runs):
            base = dict(experiment=experiment, condition=condition(k), stiffness=float(np.mean(k)), run=run)
            if scores.rmse is None:
                out += [dict(base, task=task, step=step, joint="", metric=m, value=float(v[c, r]))
                        for m, v in (("success", scores.success), ("distance", scores.distance))]
            else:
                out += rmse_rows(base, task, scores.rmse[c, r], step=step, joints=scores.joints)
            if scores.diverged[c, r]:
                out.append(dict(base, task=task, step=step, joint="", metric="diverged", value=1.0))
    return out
