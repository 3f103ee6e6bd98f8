"""The paper's experiments by name: each module has ``NAME`` and ``run(cfg) -> rows``.

Defaults per experiment (runs and stiffness values) are the published protocol.
"""

from __future__ import annotations

from dataclasses import dataclass

from tendon_rl.envs.model import PUBLISHED_STIFFNESS


@dataclass(frozen=True)
class Experiment:
    name: str
    module: str  # where run(cfg) lives
    runs: int  # Monte Carlo runs by default
    stiffness: tuple[float, ...]  # stiffness values by default, N/m
    figure: str  # what it reproduces
    stiffness_meaning: str = "the stiffness values swept, N/m"
    stiffness_count: int | None = None  # exactly this many values, if fixed
    # Monte Carlo runs per batch by default: large enough that a batch's fixed costs (the
    # Python loops of babbling, training and attempts) stay small, small enough that a
    # killed experiment loses at most a few minutes. PPO checkpoints within its batch.
    runs_per_batch: int = 25


EXPERIMENTS = {
    e.name: e
    for e in (
        Experiment("stiffness_sweep", "tendon_rl.experiments.stiffness_sweep", 50, PUBLISHED_STIFFNESS,
                   "paper Figs. 2 and 3"),
        Experiment("adaptation", "tendon_rl.experiments.adaptation", 50, (7000.0, 1000.0),
                   "paper Fig. 4", stiffness_meaning="[A, B]: the stiffness before and after the change, N/m",
                   stiffness_count=2),
        Experiment("locomotion_g2p", "tendon_rl.experiments.locomotion_g2p", 100, PUBLISHED_STIFFNESS,
                   "paper Fig. 5"),
        Experiment("locomotion_ppo", "tendon_rl.experiments.locomotion_ppo", 50, PUBLISHED_STIFFNESS,
                   "paper Fig. 6", runs_per_batch=50),
    )
}
