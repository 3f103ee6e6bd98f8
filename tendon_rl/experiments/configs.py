"""The options of each experiment of the paper: its own typed config with its published
defaults and only the parts it uses (``experiment=NAME`` picks one, a Hydra config group,
so an option of another experiment is a composition error). Free of torch, like
:mod:`tendon_rl.algos.configs`: composing and checking cost no heavy import.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from tendon_rl.algos.configs import G2PConfig, PPOConfig, WalkSearchConfig
from tendon_rl.config import SECONDS, BodyConfig, ModelConfig
from tendon_rl.envs.model import PUBLISHED_STIFFNESS
from tendon_rl.fields import integer, number, option


def stiffness_values(meaning: str = "the stiffness values swept, N/m", count: int | None = None):
    """The rule of an experiment's ``stiffness`` list: finite values >= 0, distinct, or
    exactly ``count`` of them (whose ``meaning`` the message says)."""
    def rule(c) -> str | None:
        ks = list(c.stiffness)
        if not ks:
            return f"stiffness must be a non-empty list ({meaning}); got []"
        for k in ks:
            if not (isinstance(k, (int, float)) and not isinstance(k, bool) and math.isfinite(k) and k >= 0):
                return f"stiffness values must be finite numbers >= 0 (N/m); got {k!r}"
        if count is not None and len(ks) != count:
            return f"stiffness must have {count} values for {c.experiment} ({meaning}); got {len(ks)}"
        if count is None and len(set(ks)) != len(ks):
            return f"stiffness values must be distinct; got {ks}"
        return None
    return rule


def _published():
    return list(PUBLISHED_STIFFNESS)


@dataclass
class ExperimentConfig:
    """What every experiment has: its runs, stiffness values, seed and where it writes."""

    CHECKS = (stiffness_values(),)

    experiment: str = option("stiffness_sweep", "the experiment (experiment=NAME picks it)")
    runs: int = option(50, "Monte Carlo runs, paired across stiffness", rule=integer(1))
    stiffness: list[float] = option(doc="stiffness values", unit="N/m", factory=_published)
    out: str = option("results/stiffness_sweep", "output directory")
    seed: int = option(0, "run i uses seed * 1e6 + i, paired across stiffness", rule=integer(0))
    runs_per_batch: int = option(25, "Monte Carlo runs (each at every K) computed together; no effect on the "
                                 "numbers", rule=integer(1))
    progress: bool = option(True, "progress bars")
    model: ModelConfig = field(default_factory=ModelConfig)
    body: BodyConfig = field(default_factory=BodyConfig)  # body=NAME: the leg's, or another (stiffness_sweep)


@dataclass
class StiffnessSweepConfig(ExperimentConfig):
    """Experiment 1 (paper Figs. 2 and 3): babble, train, a cyclical and a p2p attempt at each K."""

    g2p: G2PConfig = field(default_factory=G2PConfig)


@dataclass
class AdaptationG2PConfig(G2PConfig):
    """G2P's options, and the refinement rounds of the adaptation experiment."""

    adaptation_refinements: int = option(5, "refinement rounds after the change of stiffness", rule=integer(0))


@dataclass
class AdaptationConfig(ExperimentConfig):
    """Experiment 2 (paper Fig. 4): a map babbled at A, run and refined at B (and the other three)."""

    CHECKS = (stiffness_values("[A, B]: the stiffness before and after the change, N/m", count=2),)

    experiment: str = option("adaptation", "the experiment (experiment=NAME picks it)")
    stiffness: list[float] = option(doc="[A, B]: the stiffness before and after the change", unit="N/m",
                                    factory=lambda: [7000.0, 1000.0])
    out: str = option("results/adaptation", "output directory")
    g2p: AdaptationG2PConfig = field(default_factory=AdaptationG2PConfig)


@dataclass
class LocomotionG2PConfig(ExperimentConfig):
    """Experiment 3 (paper Fig. 5): G2P's walk search with a babbled map, on the walk body."""

    CHECKS = (*ExperimentConfig.CHECKS,
              lambda c: ("g2p.feedback is the air attempts' closed loop; the walk search plays its attempts open loop"
                         if c.g2p.feedback.enabled else None))

    experiment: str = option("locomotion_g2p", "the experiment (experiment=NAME picks it)")
    runs: int = option(100, "Monte Carlo runs, paired across stiffness", rule=integer(1))
    out: str = option("results/locomotion_g2p", "output directory")
    g2p: G2PConfig = field(default_factory=G2PConfig)
    walk_search: WalkSearchConfig = field(default_factory=WalkSearchConfig)


@dataclass
class LocomotionPPOConfig(ExperimentConfig):
    """Experiment 4 (paper Fig. 6): the published PPO agent on the gantry body."""

    experiment: str = option("locomotion_ppo", "the experiment (experiment=NAME picks it)")
    out: str = option("results/locomotion_ppo", "output directory")
    # PPO checkpoints within its batch, so a batch may be large.
    runs_per_batch: int = option(50, "Monte Carlo runs (each at every K) trained together; no effect on the "
                                 "numbers", rule=integer(1))
    checkpoint_s: float = option(60.0, "time between checkpoints of a PPO batch", unit="s", rule=SECONDS)
    ppo: PPOConfig = field(default_factory=PPOConfig)


#: The tendons the elasticity experiment compares: the paper's parallel spring that pushes
#: when short, one that is slack when short, and the paper's spring with series-elastic
#: tendons between the muscles and the bones (which need MuJoCo's discrete integrator).
SPRING_KINDS = ("two_way", "tension_only", "series")


def _kinds(c) -> str | None:
    kinds = list(c.kinds)
    if not kinds or any(k not in SPRING_KINDS for k in kinds) or len(set(kinds)) != len(kinds):
        return f"kinds must be a non-empty list of distinct spring kinds among {', '.join(SPRING_KINDS)}; got {kinds}"
    for name, default in (("spring", "two_way"), ("stiffness_poly", None), ("series_stiffness", None)):
        if c.model[name] != default:
            return (f"model.{name} is chosen per spring kind by kinds= in the elasticity experiment "
                    f"(series_stiffness= for the series kind); leave it at {default}")
    return None


@dataclass
class ElasticityConfig(ExperimentConfig):
    """Experiment 1's protocol on real tendons: each spring kind (two-way, tension-only, series-elastic) x K."""

    CHECKS = (stiffness_values(), _kinds)

    experiment: str = option("elasticity", "the experiment (experiment=NAME picks it)")
    out: str = option("results/elasticity", "output directory")
    kinds: list[str] = option(doc=f"spring kinds compared ({', '.join(SPRING_KINDS)}); the condition column",
                              factory=lambda: list(SPRING_KINDS))
    # Zajac (1989): a tendon stretches about 3.3 % at the muscle's peak isometric force. The
    # paths here are 1.2-2.1 m and the peak force 6000 N: 6000 / (0.033 x 1.2..2.1 m) =
    # 0.9e5..1.5e5 N/m. Stable at 100 Hz with the discrete integrator (tools/series_stability.py).
    series_stiffness: float = option(1e5, "stiffness of the series-elastic tendons of the series kind (about "
                                     "3.3 % stretch at peak isometric force)", unit="N/m",
                                     rule=number(0.0, low_open=True))
    g2p: G2PConfig = field(default_factory=G2PConfig)
