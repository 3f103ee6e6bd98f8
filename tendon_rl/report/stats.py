"""Statistics over runs: scipy's bootstrap, binomial and Wilcoxon tests, and rliable's
aggregate metrics for learning curves.

Every interval is a function of its inputs and a seed: the same table gives the same report.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np
import pandas as pd
from rliable import metrics as rliable_metrics
from scipy import stats

from tendon_rl.report.fmt import ci_text, p_text
from tendon_rl.report.schema import CELL_KEYS, validate_results


def _as_1d(values) -> np.ndarray:
    arr = np.asarray(values, dtype=float).ravel()
    if arr.size == 0:
        raise ValueError("need at least one value")
    if not np.all(np.isfinite(arr)):
        raise ValueError("values must be finite (no NaN/inf)")
    return arr


def _check(level: float, n_boot: int) -> None:
    if not 0.0 < level < 1.0:
        raise ValueError(f"level must be in (0, 1), got {level}")
    if n_boot < 1:
        raise ValueError(f"n_boot must be >= 1, got {n_boot}")


def _percentile(samples: tuple, statistic, n_boot: int, level: float, seed: int, paired: bool = False):
    """scipy's percentile bootstrap, resampling each sample independently unless ``paired``."""
    res = stats.bootstrap(samples, statistic, n_resamples=n_boot, confidence_level=level, method="percentile",
                          paired=paired, vectorized=True, rng=np.random.default_rng(seed))
    return res.confidence_interval.low, res.confidence_interval.high


def _mean(x, axis=-1):
    return np.mean(x, axis=axis)


def bootstrap_ci(values, n_boot: int = 2000, level: float = 0.95, seed: int = 0) -> tuple[float, float]:
    """Percentile bootstrap confidence interval of the mean (``scipy.stats.bootstrap``).

    Draws ``n_boot`` resamples with ``numpy.random.default_rng(seed)``, so the result is a
    function of the inputs and the seed. One value (or all values equal) gives
    ``(mean, mean)``: there is nothing to resample.
    """
    arr = _as_1d(values)
    _check(level, n_boot)
    mean = float(arr.mean())
    if arr.size == 1 or np.all(arr == arr[0]):
        return mean, mean
    lo, hi = _percentile((arr,), _mean, n_boot, level, seed)
    return float(lo), float(hi)


def paired_bootstrap_ci(a, b, n_boot: int = 2000, level: float = 0.95, seed: int = 0) -> tuple[float, float]:
    """Percentile bootstrap CI of the mean paired difference ``a - b`` (same length, paired by position)."""
    a, b = _as_1d(a), _as_1d(b)
    if a.shape != b.shape:
        raise ValueError(f"paired samples must have the same length, got {a.size} and {b.size}")
    return bootstrap_ci(a - b, n_boot=n_boot, level=level, seed=seed)


def unpaired_bootstrap_ci(a, b, n_boot: int = 2000, level: float = 0.95, seed: int = 0) -> tuple[float, float]:
    """Percentile bootstrap CI of ``mean(a) - mean(b)`` for two independent samples.

    Each resample draws ``a`` and ``b`` separately, with replacement and at their own
    sizes (``scipy.stats.bootstrap`` with ``paired=False``). Both samples constant gives ``(d, d)``.
    """
    a, b = _as_1d(a), _as_1d(b)
    _check(level, n_boot)
    d = float(a.mean() - b.mean())
    if np.all(a == a[0]) and np.all(b == b[0]):
        return d, d
    lo, hi = _percentile((a, b), lambda x, y, axis=-1: x.mean(axis) - y.mean(axis), n_boot, level, seed)
    return float(lo), float(hi)


def paired_ratio_ci(a, b, n_boot: int = 2000, level: float = 0.95, seed: int = 0) -> tuple[float, float, float]:
    """``mean(a) / mean(b)`` of paired samples (same length, paired by position) and its
    percentile bootstrap CI, the pairs resampled together (``scipy.stats.bootstrap``,
    ``paired=True``). One pair, or constant samples: ``(r, r, r)``. Raises ``ValueError``
    when ``mean(b)`` is 0, or when resamples of ``b`` have mean 0 (a ratio with no bound)."""
    a, b = _as_1d(a), _as_1d(b)
    if a.shape != b.shape:
        raise ValueError(f"paired samples must have the same length, got {a.size} and {b.size}")
    _check(level, n_boot)
    if b.mean() == 0:
        raise ValueError("the denominator's mean is 0")
    point = float(a.mean() / b.mean())
    if a.size == 1 or (np.all(a == a[0]) and np.all(b == b[0])):
        return point, point, point
    with np.errstate(divide="ignore", invalid="ignore"):
        lo, hi = _percentile((a, b), lambda x, y, axis=-1: x.mean(axis) / y.mean(axis), n_boot, level, seed,
                             paired=True)
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise ValueError("resamples of the denominator have mean 0: the ratio has no bound")
    return point, float(lo), float(hi)


def wilson_ci(successes: int, n: int, level: float = 0.95) -> tuple[float, float]:

    """Wilson score interval of the proportion ``successes / n`` (``scipy.stats.binomtest``).

    Needs integer counts with ``n >= 1`` and ``0 <= successes <= n``. The interval lies
    in [0, 1] and, unlike the normal (Wald) interval, has a width at 0 or n successes
    (3 of 4: about [0.3006, 0.9544]; 0 of n starts at exactly 0, n of n ends at 1).
    """
    if not 0.0 < level < 1.0:
        raise ValueError(f"level must be in (0, 1), got {level}")
    if float(n) != int(n) or float(successes) != int(successes):
        raise ValueError(f"counts must be integers, got {successes} of {n}")
    n, successes = int(n), int(successes)
    if n < 1:
        raise ValueError(f"need at least one trial, got n = {n}")
    if not 0 <= successes <= n:
        raise ValueError(f"successes must be in [0, n], got {successes} of {n}")
    ci = stats.binomtest(successes, n).proportion_ci(confidence_level=level, method="wilson")
    return float(ci.low), float(ci.high)


def wilcoxon_p(diffs) -> tuple[float, str]:
    """Two-sided Wilcoxon signed-rank p-value of paired differences, and a note.

    With fewer than 2 pairs, or all differences zero, the test is undefined: returns
    ``(1.0, reason)``. Never returns NaN.
    """
    d = np.asarray(diffs, dtype=float).ravel()
    if d.size < 2:
        return 1.0, f"p set to 1: n = {d.size} < 2 pairs"
    if np.all(d == 0):
        return 1.0, "p set to 1: all differences are zero"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            p = float(stats.wilcoxon(d).pvalue)
        except ValueError as exc:  # e.g. too few non-zero differences
            return 1.0, f"p set to 1: Wilcoxon test undefined ({exc})"
    if not math.isfinite(p):
        return 1.0, "p set to 1: Wilcoxon test undefined"
    return p, ""


def spearman(x, y) -> tuple[float, float, str]:
    """Spearman rho and p; (0, 1, note) where undefined (constant input), never NaN."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    if x.size < 3:
        return 0.0, 1.0, "undefined with fewer than 3 points (set to rho = 0, p = 1)"
    if np.all(y == y[0]) or np.all(x == x[0]):
        return 0.0, 1.0, "undefined for constant input (set to rho = 0, p = 1)"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = stats.spearmanr(x, y)
    rho, p = float(res.statistic), float(res.pvalue)
    if not (math.isfinite(rho) and math.isfinite(p)):
        return 0.0, 1.0, "undefined (set to rho = 0, p = 1)"
    return rho, p, ""


def summarize(df: pd.DataFrame, n_boot: int = 2000, level: float = 0.95, seed: int = 0) -> pd.DataFrame:
    """Per cell (experiment, condition, stiffness, task, joint, metric, step): statistics over runs.

    Columns: the cell keys, then ``n`` (runs), ``mean``, ``std`` (ddof = 1; 0 when
    n = 1), ``ci_lo``, ``ci_hi`` (percentile bootstrap of the mean, see
    :func:`bootstrap_ci`; ``(mean, mean)`` when n = 1). Contains no NaN.
    """
    df = validate_results(df)
    rows = []
    for key, g in df.groupby(list(CELL_KEYS), sort=True):
        v = g["value"].to_numpy(dtype=float)
        n = v.size
        std = float(v.std(ddof=1)) if n > 1 else 0.0
        lo, hi = bootstrap_ci(v, n_boot=n_boot, level=level, seed=seed)
        rows.append((*key, n, float(v.mean()), std, lo, hi))
    out = pd.DataFrame(rows, columns=list(CELL_KEYS) + ["n", "mean", "std", "ci_lo", "ci_hi"])
    return out.reset_index(drop=True)


def paired(a: pd.Series, b: pd.Series) -> tuple[np.ndarray, np.ndarray]:
    """Values of two run-indexed series on the runs both have, in run order."""
    common = a.index.intersection(b.index).sort_values()
    return a.loc[common].to_numpy(float), b.loc[common].to_numpy(float)


@dataclass
class Diff:
    """A run-paired comparison ``a - b``: means, the bootstrap CI of the mean difference, Wilcoxon p."""

    n: int
    mean_a: float
    mean_b: float
    mean_diff: float
    ci_lo: float
    ci_hi: float
    p: float
    note: str

    def text(self) -> str:
        """'[lo, hi] (n = N, Wilcoxon p = P; note)', the CI left out at n = 1."""
        return (f"{ci_text(self.ci_lo, self.ci_hi, self.n)} (n = {self.n}, Wilcoxon {p_text(self.p)}"
                + (f"; {self.note}" if self.note else "") + ")")


def compare(a: np.ndarray, b: np.ndarray, n_boot: int, level: float, seed: int) -> Diff:
    """The run-paired comparison of ``a`` and ``b`` (equal length, paired by position)."""
    if a.size == 0:
        raise ValueError("no paired runs")
    d = a - b
    lo, hi = bootstrap_ci(d, n_boot=n_boot, level=level, seed=seed)
    p, note = wilcoxon_p(d)
    return Diff(a.size, float(a.mean()), float(b.mean()), float(d.mean()), lo, hi, p, note)


# --------------------------------------------------------------------------------------
# rliable's aggregate metrics (Agarwal et al. 2021, "Deep RL at the edge of the statistical
# precipice"). rliable.metrics gives the estimators. Its bootstrap (rliable.library) cannot
# run here: it needs the `arch` package, whose 7.x fails to import under pandas 3 and
# whose 8.x refuses the `random_state` keyword rliable 1.2 passes. Its stratified bootstrap
# resamples the runs of each task independently; with one task per K, that is scipy's
# bootstrap over runs (two samples: each resampled on its own), done here with a seed.
# --------------------------------------------------------------------------------------

def iqm_ci(values, n_boot: int = 2000, level: float = 0.95, seed: int = 0) -> tuple[float, float, float]:
    """Interquartile mean of one K's runs (rliable's ``aggregate_iqm``: the mean of the
    middle 50 %, the 25 % trimmed mean) and its stratified-bootstrap percentile CI.
    ``(iqm, iqm, iqm)`` for a single value or constant values."""
    arr = _as_1d(values)
    _check(level, n_boot)
    point = float(rliable_metrics.aggregate_iqm(arr[:, None]))
    if arr.size == 1 or np.all(arr == arr[0]):
        return point, point, point
    lo, hi = _percentile((arr,), lambda x, axis=-1: stats.trim_mean(x, 0.25, axis=axis), n_boot, level, seed)
    return point, float(lo), float(hi)


def probability_of_improvement(x, y, n_boot: int = 2000, level: float = 0.95,
                               seed: int = 0) -> tuple[float, float, float]:
    """P(X > Y) of a run at one K over a run at another (rliable's ``probability_of_improvement``,
    the Mann-Whitney U statistic over all pairs, ties counting 1/2), with the percentile CI
    of the two samples resampled independently (rliable's stratified independent bootstrap)."""
    x, y = _as_1d(x), _as_1d(y)
    _check(level, n_boot)
    point = float(rliable_metrics.probability_of_improvement(x[:, None], y[:, None]))

    def poi(a, b, axis=-1):  # the same statistic, vectorised over resamples
        gt = (a[..., :, None] > b[..., None, :]).mean(axis=(-2, -1))
        eq = (a[..., :, None] == b[..., None, :]).mean(axis=(-2, -1))
        return gt + 0.5 * eq

    if (np.all(x == x[0]) and np.all(y == y[0])) or x.size == 1 and y.size == 1:
        return point, point, point
    lo, hi = _percentile((x, y), poi, n_boot, level, seed)
    return point, float(lo), float(hi)


def performance_profile(values, taus, n_boot: int = 2000, level: float = 0.95,
                        seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """rliable's score distribution: the fraction of runs whose score is above each ``tau``,
    with its pointwise percentile bootstrap band (runs resampled)."""
    arr = _as_1d(values)
    taus = np.asarray(taus, float)
    _check(level, n_boot)
    profile = (arr[:, None] > taus).mean(axis=0)
    if arr.size == 1 or np.all(arr == arr[0]):
        return profile, profile.copy(), profile.copy()
    lo, hi = _percentile((arr,), lambda x, axis=-1: (x[..., None] > taus).mean(axis=-2).T, n_boot, level, seed)
    return profile, np.asarray(lo, float), np.asarray(hi, float)
