"""The search over the stiffness of the body's m actuated tendons (the leg's three): CMA-ES of
the ``cma`` package, or an Optuna sampler, both through ask/tell. Neither is written here.

Both search the scaled space [0, 1]^m (x = 0: the range's low end, 1: its high end), so one
step size suits every range. A searcher is what it was asked and told (its
:attr:`~Search.history`, numbers only) given its seed: after every generation the history
is written to the out as JSON, and a resumed search is a fresh searcher of the same seed
told the same generations again (:meth:`~Search.replay`, which checks that each generation
asks the same candidates), so it goes on exactly as the uninterrupted one would. Nothing is
unpickled: a state file cannot run code.
"""

from __future__ import annotations

import math

import numpy as np

from tendon_rl import seeding


def params(m: int) -> tuple[str, ...]:
    """Optuna's names of the scaled stiffness of the m tendons (the leg's x0, x1, x2: T0, T1, T2)."""
    return tuple(f"x{i}" for i in range(m))


def stiffness_of(x, low: float, high: float) -> list[float]:
    """The stiffness (N/m, one per tendon) of a point of the scaled space, to 6 significant
    digits (0.1 N/m at 10^4): the value its ``K=k0/k1/k2`` condition names is the one simulated."""
    return [float(f"{low + float(np.clip(v, 0.0, 1.0)) * (high - low):g}") for v in x]


class Normal:
    """cma's normal deviates from a generator of its own. cma's default draws from numpy's
    global state, which a resumed process would not have; this one starts from the seed."""

    def __init__(self, seed: int):
        self.rng = np.random.default_rng([seed, seeding.CODESIGN, 1])

    def __call__(self, lam: int, n: int) -> np.ndarray:
        return self.rng.standard_normal((lam, n))


class Search:
    """Ask/tell, remembered: :attr:`history` holds each generation's candidates and values."""

    def __init__(self):
        self.history: list[dict] = []  # {"asked": [[x, ...] per candidate], "told": [value, ...]}
        self._candidates = None

    def ask(self) -> np.ndarray:
        """The next generation's candidates ``[popsize, m]`` in the scaled space."""
        self._candidates = self._ask()
        return self._candidates

    def tell(self, values) -> None:
        """The objective of each candidate :meth:`ask` gave, in its order (lower is better)."""
        told = [float(v) for v in values]
        self._tell(told)
        self.history.append({"asked": self._candidates.tolist(), "told": told})
        self._candidates = None

    def replay(self, history: list[dict]) -> None:
        """Tell this fresh searcher the generations of ``history`` again, as they were told:
        ``ValueError`` if a generation's candidates are not the ones it held (another seed,
        config or library version)."""
        for g, generation in enumerate(history):
            if self.ask().tolist() != generation["asked"]:
                raise ValueError(f"generation {g} asks other candidates than the ones it held "
                                 "(another version of the optimiser?)")
            self.tell(generation["told"])


class CMASearch(Search):
    """CMA-ES (``cma.CMAEvolutionStrategy``) from the middle of the range, bounded to it."""

    def __init__(self, popsize: int, sigma0: float, seed: int, m: int):
        import cma

        super().__init__()
        # seed=nan: cma leaves numpy's global state alone (the deviates are Normal's).
        opts = {"popsize": popsize, "bounds": [0.0, 1.0], "seed": math.nan, "randn": Normal(seed),
                "verbose": -9, "verb_log": 0, "verb_disp": 0}
        self.es = cma.CMAEvolutionStrategy([0.5] * m, sigma0, opts)
        self._asked = None

    def _ask(self) -> np.ndarray:
        self._asked = self.es.ask()
        return np.array(self._asked, dtype=np.float64)

    def _tell(self, values: list[float]) -> None:
        self.es.tell(self._asked, values)
        self._asked = None


class OptunaSearch(Search):
    """An Optuna study (in memory) with its CmaEsSampler or TPESampler."""

    def __init__(self, popsize: int, sigma0: float, seed: int, sampler: str, m: int):
        import logging

        # Hydra's logging shows INFO: without this, importing optuna's storages logs alembic's plugins.
        logging.getLogger("alembic").setLevel(logging.WARNING)
        import optuna  # (heavy: imported only for optimizer=optuna)

        super().__init__()
        optuna.logging.set_verbosity(optuna.logging.WARNING)
        s = int(np.random.default_rng([seed, seeding.CODESIGN, 2]).integers(2**31))
        self.params = params(m)
        if sampler == "cmaes":
            chosen = optuna.samplers.CmaEsSampler(x0={p: 0.5 for p in self.params}, sigma0=sigma0, seed=s,
                                                  n_startup_trials=0, warn_independent_sampling=False)
        else:
            chosen = optuna.samplers.TPESampler(seed=s, multivariate=True, warn_independent_sampling=False)
        self.popsize = popsize
        self.study = optuna.create_study(direction="minimize", sampler=chosen)
        self.space = {p: optuna.distributions.UniformDistribution(0.0, 1.0) for p in self.params}
        self._asked = []

    def _ask(self) -> np.ndarray:
        self._asked = [self.study.ask(self.space) for _ in range(self.popsize)]
        return np.array([[t.params[p] for p in self.params] for t in self._asked], dtype=np.float64)

    def _tell(self, values: list[float]) -> None:
        for trial, v in zip(self._asked, values, strict=True):
            self.study.tell(trial, v)
        self._asked = []


def make_search(cfg, m: int):
    """The searcher ``cfg.optimizer`` names over ``m`` tendons, seeded from ``cfg.seed``."""
    if cfg.optimizer == "cma":
        return CMASearch(cfg.popsize, cfg.sigma0, cfg.seed, m)
    return OptunaSearch(cfg.popsize, cfg.sigma0, cfg.seed, cfg.sampler, m)
