"""The typed config of ``python -m tendon_rl.codesign``: every field with its documentation,
unit and rule (:mod:`tendon_rl.fields`), checked before any work. Free of torch, like the
other commands' configs, so that composing, checking and ``--help`` cost no heavy import.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from hydra.core.config_store import ConfigStore

from tendon_rl.algos.configs import G2PConfig, WalkSearchConfig
from tendon_rl.config import BodyConfig, ModelConfig, body_of, body_tendons
from tendon_rl.envs.model import PUBLISHED_STIFFNESS
from tendon_rl.fields import Rule, integer, number, one_of, option

# What a candidate is scored on: G2P in the air, Experiment 1's protocol (babble, fit the map,
# one attempt), the mean RMSE over the runs and the body's joints, lower is better; or G2P's
# walk search (Experiment 3's protocol, the leg's): the success rate, then the distance walked.
OBJECTIVES = ("p2p", "cyclical", "walk")
OPTIMIZERS = ("cma", "optuna")
SAMPLERS = ("cmaes", "tpe")


def _finite(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


# Held-out seeds are seed * 1e6 + i; up to 1e12 they stay below the training seeds (2^62).
SEED = Rule(lambda v: isinstance(v, int) and not isinstance(v, bool) and 0 <= v <= 10**12,
            "an integer in [0, 1e12]", "-1")


def _range_rule(c) -> str | None:
    r = list(c.range)
    if len(r) != 2 or not all(_finite(v) for v in r):
        return f"range must be two finite numbers [low, high] (N/m); got {r!r}"
    if r[0] < 0:
        return f"range must start at a stiffness >= 0 (N/m); got {r!r}"
    if r[0] >= r[1]:
        return f"range must have low < high (an empty or inverted range searches nothing); got {r!r}"
    return None


def _grid_rule(c) -> str | None:
    ks = list(c.grid)
    if not ks:
        return "grid must be a non-empty list of uniform stiffness values (N/m); got []"
    if not all(_finite(k) and k >= 0 for k in ks) or len(set(ks)) != len(ks):
        return f"grid values must be distinct finite numbers >= 0 (N/m); got {ks!r}"
    return None


def _walk_rule(c) -> str | None:
    if c.objective == "walk" and "walk" not in body_of(c.body).variants:
        return f"objective=walk is the leg's (its walk variant); body={body_of(c.body).name} has p2p, cyclical"
    if c.objective == "walk" and c.g2p.feedback.enabled:
        return "g2p.feedback is the air attempts' closed loop; objective=walk's search plays its attempts open loop"
    return None


def tendons(cfg) -> tuple[str, ...]:
    """The tendons whose stiffness a search of ``cfg`` sets, in order: the body's actuated
    tendons (the leg's T0, T1, T2)."""
    return body_tendons(cfg.body)


@dataclass
class CodesignConfig:
    """A population search over the stiffness of each actuated tendon of the body (the leg's
    T0, T1, T2), G2P learning the controller of each candidate; then the best one, the best
    uniform K of the grid and K = 0 on held-out seeds."""

    objective: str = option("p2p", "what a candidate is scored on: the mean RMSE (all joints, all runs) of "
                            "G2P's p2p or cyclical attempt, lower is better; walk: G2P's walk search, the "
                            "success rate, then the distance", rule=one_of(*OBJECTIVES))
    optimizer: str = option("cma", "cma: CMA-ES of the cma package; optuna: an Optuna sampler (see sampler)",
                            rule=one_of(*OPTIMIZERS))
    sampler: str = option("cmaes", "optimizer=optuna only: its CmaEsSampler or TPESampler", rule=one_of(*SAMPLERS))
    generations: int = option(8, "generations of the search (popsize candidates each)", rule=integer(1))
    popsize: int = option(8, "candidates per generation", rule=integer(2))
    runs: int = option(4, "G2P runs per candidate, the same seeds for every candidate of a generation "
                       "(common random numbers), new ones each generation", rule=integer(1))
    rescore_runs: int = option(8, "runs on which the best candidate of each generation is scored again, the "
                               "same fresh seeds for all (none a generation's or held-out); the best of these "
                               "goes to the held-out test", rule=integer(1))
    heldout_runs: int = option(16, "held-out runs (seeds of no generation) evaluating the best candidate, "
                               "the best grid K and K = 0", rule=integer(1))
    range: list[float] = option(doc="[low, high]: the stiffness searched, each tendon", unit="N/m",
                                factory=lambda: [0.0, 20000.0])
    sigma0: float = option(0.3, "initial step size, a fraction of the range", rule=number(0.0, 1.0, low_open=True))
    grid: list[float] = option(doc="uniform K (all tendons) evaluated on generation 0's seeds; the best goes "
                               "to the held-out test", unit="N/m", factory=lambda: list(PUBLISHED_STIFFNESS))
    seed: int = option(0, "seeds the optimiser and every run: held-out run i is Experiment 1's run i "
                       "(seed * 1e6 + i)", rule=SEED)
    out: str = option("results/codesign", "output directory; the same command there resumes a search")
    progress: bool = option(True, "progress lines on stderr")
    g2p: G2PConfig = field(default_factory=G2PConfig)
    walk_search: WalkSearchConfig = field(default_factory=WalkSearchConfig)
    model: ModelConfig = field(default_factory=ModelConfig)
    body: BodyConfig = field(default_factory=BodyConfig)  # body=NAME picks one of the body group

    CHECKS = (_range_rule, _grid_rule, _walk_rule)


# Options that change where results go or how they are computed and shown, not the numbers.
NOT_IDENTITY = ("out", "progress")

ConfigStore.instance().store(name="codesign_schema", node=CodesignConfig)

