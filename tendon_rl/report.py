"""Statistics, figures and a Markdown report from a tidy results table.

The experiments (``shared/spec/experiments.md``) write one value per row, with the
columns of :data:`REQUIRED_COLUMNS`::

    experiment, condition, stiffness, run, task, step, joint, metric, value

* ``stiffness_sweep`` (paper Figs. 2 and 3): ``train_mse`` / ``val_mse`` per epoch
  (``step`` = 1..20, ``task`` = ``joint`` = ""), and ``rmse`` per task (``cyclical``,
  ``p2p``) and joint (``hip``, ``knee``, ``mean``) at ``step`` = 0; ``condition`` = "".
* ``adaptation`` (paper Fig. 4): ``rmse`` per task and joint at ``step`` = attempt
  0..5, ``condition`` in ``A_A, A_B, B_A, B_B`` (babbled on, runs on); ``stiffness`` is
  the stiffness the map runs on.
* ``locomotion_g2p`` (paper Fig. 5): ``task`` = "walk", ``condition`` = ``joint`` = "",
  ``step`` = 0; per K and run: ``success`` (1.0 / 0.0: the best features, re-run, reach
  3 m), ``exploration_attempts`` (1..100), ``reward`` (final chassis x, m) and ``energy``
  (sum of activation squared over the attempt) of that re-run, present only for runs that
  found features with a positive reward; a run whose simulation diverged has a single
  ``diverged`` row (value 1.0).
* ``locomotion_ppo`` (paper Fig. 6): ``task`` = "locomotion", ``condition`` = ``joint`` =
  "", ``step`` = episode 1..E (the same episodes for every run); per K, run and episode
  ``displacement`` (0.01 x the episode return, 0.2 x the real 50-s displacement) and
  ``displacement_m`` (real chassis displacement over the episode, m); a run whose
  simulation diverged has a ``diverged`` row (value 1.0, step 0) and may have fewer
  episodes.

Runs are paired: run *i* used the same random streams at every stiffness and in every
condition, so comparisons between stiffness values (or conditions) are made run by run.

Public functions:

* :func:`read_results`, :func:`validate_results`: load / check a table (dtypes, NaN).
* :func:`bootstrap_ci`, :func:`paired_bootstrap_ci`, :func:`unpaired_bootstrap_ci`,
  :func:`wilson_ci`, :func:`wilcoxon_p`: statistics.
* :func:`summarize`: n, mean, std, 95 % CI per cell.
* :func:`locomotion_summary`: per K of the locomotion experiment, the success rate (Wilson
  CI) and reward / energy over the successful runs only.
* :func:`ppo_summary`: per K of the PPO experiment, the last-episode and last-10%
  displacement, the area under the learning curve, the share of runs reaching
  displacement 9 (Wilson CI) and their first such episode, the diverged runs.
* :func:`paired_comparisons`: each K against the lowest and highest K; changed against
  unchanged stiffness in the adaptation experiment.
* :func:`evaluate_claims`: the paper's claims 1-5 as HOLDS / DOES NOT HOLD /
  NOT TESTABLE, with the rule and the numbers behind each verdict.
* :func:`make_figures`, :func:`write_report`: PNG figures and ``report.md``.

Command line: ``python -m tendon_rl.report results.csv OUT_DIR [--title TITLE]``.
"""

from __future__ import annotations

import argparse
import io
import math
import os
import re
import sys
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from statistics import NormalDist
from typing import Iterable, Sequence

import numpy as np
import pandas as pd

from tendon_rl.files import write_atomic

# --------------------------------------------------------------------------------------
# Table layout
# --------------------------------------------------------------------------------------

REQUIRED_COLUMNS: tuple[str, ...] = (
    "experiment", "condition", "stiffness", "run", "task", "step", "joint", "metric", "value",
)
STRING_COLUMNS: tuple[str, ...] = ("experiment", "condition", "task", "joint", "metric")
INT_COLUMNS: tuple[str, ...] = ("run", "step")
FLOAT_COLUMNS: tuple[str, ...] = ("stiffness", "value")
#: The cell of :func:`summarize`: everything but ``run`` and ``value``.
CELL_KEYS: tuple[str, ...] = ("experiment", "condition", "stiffness", "task", "joint", "metric", "step")
#: What identifies one row; a table may hold each key once.
ROW_KEYS: tuple[str, ...] = CELL_KEYS + ("run",)

SWEEP = "stiffness_sweep"
ADAPTATION = "adaptation"
LOCOMOTION = "locomotion_g2p"
PPO = "locomotion_ppo"
EXPERIMENT_ORDER = (SWEEP, ADAPTATION, LOCOMOTION, PPO)
#: Metrics of the locomotion experiment, one value per (stiffness, run).
LOCOMOTION_METRICS = ("success", "exploration_attempts", "reward", "energy", "diverged")
#: Columns of :func:`locomotion_summary`.
LOCOMOTION_COLUMNS = ["stiffness", "quantity", "n", "mean", "std", "ci_lo", "ci_hi", "ci_method"]
#: Distance (m) a successful G2P run reaches (drawn in Fig. 5b).
LOCOMOTION_THRESHOLD = 3.0
#: Claim 4a: "succeeds" at a K = a success rate of at least this.
LOCOMOTION_MIN_RATE = 0.5
#: Claim 4b: a K enters the energy comparison with at least this many successful runs.
LOCOMOTION_MIN_SUCCESSES = 3
#: Metrics of the PPO experiment: per (stiffness, run, episode) ``displacement`` (0.01 x the
#: episode return) and ``displacement_m`` (real chassis displacement, m); ``diverged`` at step 0.
PPO_METRICS = ("displacement", "displacement_m", "diverged")
#: Columns of :func:`ppo_summary`.
PPO_COLUMNS = ["stiffness", "quantity", "n", "mean", "std", "median", "ci_lo", "ci_hi", "ci_method"]
#: Fig. 6b: the displacement (0.01 x episode return) whose first episode is reported.
PPO_THRESHOLD = 9.0
#: "Final" PPO performance: the mean over this last fraction of the episodes (at least one).
PPO_LAST_FRACTION = 0.10
#: Claim 5: at least this many runs complete at every K compared (paired by run).
PPO_MIN_RUNS = 2
TASK_ORDER = ("cyclical", "p2p")
JOINT_ORDER = ("hip", "knee", "mean")
CONDITION_ORDER = ("A_A", "A_B", "B_B", "B_A")
#: The range of K the paper calls "mid-range" (claim 2), N/m, both ends included.
MID_RANGE = (2000.0, 10000.0)
#: Claim 3: the changed map is "about" the unchanged one if |difference| is at most this
#: fraction of the unchanged map's mean error (or the paired CI contains 0).
ADAPTATION_TOLERANCE = 0.10

HOLDS, FAILS, NOT_TESTABLE = "HOLDS", "DOES NOT HOLD", "NOT TESTABLE"


def _rows_text(index: Iterable, limit: int = 8) -> str:
    idx = list(index)
    shown = ", ".join(str(i) for i in idx[:limit])
    return shown + (f", ... ({len(idx)} in all)" if len(idx) > limit else "")


def validate_results(df: pd.DataFrame) -> pd.DataFrame:
    """Check a results table and return a normalised copy.

    Returns a copy holding exactly :data:`REQUIRED_COLUMNS` (extra columns are dropped)
    with ``stiffness``/``value`` float, ``run``/``step`` int and the other columns str.

    Raises ``ValueError`` naming the problem when: columns are missing; the table is
    empty; a string column holds NaN/None (an empty field must be ""); a numeric column
    holds something that is not a number, NaN, +-inf or an empty field (the message names the column,
    the metrics concerned and the row indices); ``run``/``step`` are not integers; or a
    (experiment, condition, stiffness, run, task, step, joint, metric) key repeats.
    """
    if not isinstance(df, pd.DataFrame):
        raise ValueError(f"expected a pandas DataFrame, got {type(df).__name__}")
    missing = [c for c in REQUIRED_COLUMNS if c not in df.columns]
    if missing:
        raise ValueError(
            f"results table is missing required column(s): {', '.join(missing)} "
            f"(required: {', '.join(REQUIRED_COLUMNS)})")
    if len(df) == 0:
        raise ValueError("results table has no rows")
    out = df.loc[:, list(REQUIRED_COLUMNS)].copy()

    metric_text = out["metric"].astype(object)

    for col in STRING_COLUMNS:
        bad = out[col].isna()
        if bad.any():
            raise ValueError(
                f"column {col!r} has {int(bad.sum())} NaN/None value(s) at row(s) "
                f"{_rows_text(out.index[bad])}; empty fields must be the empty string \"\" "
                f"(read CSVs with read_results, or pandas.read_csv(..., keep_default_na=False))")
        out[col] = out[col].astype(str)

    for col in FLOAT_COLUMNS + INT_COLUMNS:
        raw = out[col]
        num = pd.to_numeric(raw, errors="coerce")
        not_number = num.isna() & ~_is_nan_like(raw)
        if not_number.any():
            raise ValueError(
                f"column {col!r} has value(s) that are not numbers at row(s) "
                f"{_rows_text(out.index[not_number])}: "
                f"{sorted(set(map(str, raw[not_number])))[:5]}")
        arr = num.to_numpy(dtype=float)
        bad = ~np.isfinite(arr)
        if bad.any():
            metrics = sorted(set(map(str, metric_text[bad])))
            raise ValueError(
                f"column {col!r} has {int(bad.sum())} NaN/inf/missing value(s) "
                f"(metric(s): {', '.join(metrics)}; row(s): {_rows_text(out.index[bad])})")
        if col in INT_COLUMNS:
            frac = arr != np.round(arr)
            if frac.any():
                raise ValueError(
                    f"column {col!r} must hold integers; row(s) {_rows_text(out.index[frac])} do not")
            out[col] = arr.astype(np.int64)
        else:
            out[col] = arr.astype(np.float64)

    dup = out.duplicated(list(ROW_KEYS), keep=False)
    if dup.any():
        raise ValueError(
            f"{int(dup.sum())} rows repeat the key ({', '.join(ROW_KEYS)}) at row(s) "
            f"{_rows_text(out.index[dup])}; each value must appear once")
    return out


def _is_nan_like(s: pd.Series) -> pd.Series:
    """True where a raw entry is missing: float NaN/None, an empty field or the text 'nan'."""
    return s.isna() | s.astype(str).str.strip().str.lower().isin(["", "nan", "-nan", "+nan"])


def read_results(path: str | os.PathLike) -> pd.DataFrame:
    """Load a ``results.csv`` (as written by ``df.to_csv(index=False)``) and validate it.

    Empty fields stay empty strings (``keep_default_na=False``); ``stiffness`` and
    ``value`` become float, ``run`` and ``step`` int. The same checks as
    :func:`validate_results` apply (row numbers in messages are 0-based data rows).
    """
    df = pd.read_csv(path, dtype=str, keep_default_na=False)
    df.columns = [c.strip() for c in df.columns]
    return validate_results(df)


# --------------------------------------------------------------------------------------
# Statistics
# --------------------------------------------------------------------------------------

def _as_1d(values) -> np.ndarray:
    arr = np.asarray(values, dtype=float).ravel()
    if arr.size == 0:
        raise ValueError("need at least one value")
    if not np.all(np.isfinite(arr)):
        raise ValueError("values must be finite (no NaN/inf)")
    return arr


def bootstrap_ci(values, n_boot: int = 2000, level: float = 0.95, seed: int = 0) -> tuple[float, float]:
    """Percentile bootstrap confidence interval of the mean.

    Draws ``n_boot`` resamples (with replacement, same size) with
    ``numpy.random.default_rng(seed)``, so the result is a function of the inputs and the
    seed. One value (or all values equal) gives ``(mean, mean)``.
    """
    arr = _as_1d(values)
    if not 0.0 < level < 1.0:
        raise ValueError(f"level must be in (0, 1), got {level}")
    if n_boot < 1:
        raise ValueError(f"n_boot must be >= 1, got {n_boot}")
    mean = float(arr.mean())
    if arr.size == 1 or np.all(arr == arr[0]):
        return mean, mean
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, arr.size, size=(n_boot, arr.size))
    means = arr[idx].mean(axis=1)
    alpha = 1.0 - level
    lo, hi = np.quantile(means, [alpha / 2.0, 1.0 - alpha / 2.0])
    return float(lo), float(hi)


def paired_bootstrap_ci(a, b, n_boot: int = 2000, level: float = 0.95, seed: int = 0) -> tuple[float, float]:
    """Percentile bootstrap CI of the mean paired difference ``a - b`` (same length, paired by position)."""
    a, b = _as_1d(a), _as_1d(b)
    if a.shape != b.shape:
        raise ValueError(f"paired samples must have the same length, got {a.size} and {b.size}")
    return bootstrap_ci(a - b, n_boot=n_boot, level=level, seed=seed)


def unpaired_bootstrap_ci(a, b, n_boot: int = 2000, level: float = 0.95, seed: int = 0) -> tuple[float, float]:
    """Percentile bootstrap CI of ``mean(a) - mean(b)`` for two independent samples.

    Each of the ``n_boot`` resamples draws ``a`` and ``b`` separately, with replacement and
    at their own sizes (the samples may differ in length), with
    ``numpy.random.default_rng(seed)``. Both samples constant gives ``(d, d)``.
    """
    a, b = _as_1d(a), _as_1d(b)
    if not 0.0 < level < 1.0:
        raise ValueError(f"level must be in (0, 1), got {level}")
    if n_boot < 1:
        raise ValueError(f"n_boot must be >= 1, got {n_boot}")
    d = float(a.mean() - b.mean())
    if np.all(a == a[0]) and np.all(b == b[0]):
        return d, d
    rng = np.random.default_rng(seed)
    ma = a[rng.integers(0, a.size, size=(n_boot, a.size))].mean(axis=1)
    mb = b[rng.integers(0, b.size, size=(n_boot, b.size))].mean(axis=1)
    alpha = 1.0 - level
    lo, hi = np.quantile(ma - mb, [alpha / 2.0, 1.0 - alpha / 2.0])
    return float(lo), float(hi)


def wilson_ci(successes: int, n: int, level: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of the proportion ``successes / n``.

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
    z = NormalDist().inv_cdf(0.5 + level / 2.0)
    p = successes / n
    z2n = z * z / n
    centre = (p + z2n / 2.0) / (1.0 + z2n)
    half = z * math.sqrt(p * (1.0 - p) / n + z2n / (4.0 * n)) / (1.0 + z2n)
    lo = 0.0 if successes == 0 else max(0.0, centre - half)
    hi = 1.0 if successes == n else min(1.0, centre + half)
    return float(lo), float(hi)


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
    from scipy import stats

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            p = float(stats.wilcoxon(d).pvalue)
        except ValueError as exc:  # e.g. too few non-zero differences
            return 1.0, f"p set to 1: Wilcoxon test undefined ({exc})"
    if not math.isfinite(p):
        return 1.0, "p set to 1: Wilcoxon test undefined"
    return p, ""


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


def _spearman(x, y) -> tuple[float, float, str]:
    """Spearman rho and p; (0, 1, note) where undefined (constant input), never NaN."""
    from scipy import stats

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


# --------------------------------------------------------------------------------------
# Selections
# --------------------------------------------------------------------------------------

def _ordered(values: Iterable[str], order: Sequence[str]) -> list[str]:
    vals = set(values)
    return [v for v in order if v in vals] + sorted(vals - set(order))


def _rmse_mean_joint(df: pd.DataFrame, experiment: str) -> pd.DataFrame:
    """RMSE rows of one experiment for the joint mean.

    Uses the ``joint == "mean"`` rows; where a (condition, stiffness, run, task, step)
    has no such row but has both ``hip`` and ``knee``, their average is used.
    """
    r = df[(df["experiment"] == experiment) & (df["metric"] == "rmse")]
    keys = ["condition", "stiffness", "run", "task", "step"]
    mean_rows = r[r["joint"] == "mean"]
    per_joint = r[r["joint"].isin(["hip", "knee"])]
    if len(per_joint):
        counts = per_joint.groupby(keys)["joint"].nunique()
        derived = per_joint.groupby(keys)["value"].mean()[counts == 2].reset_index()
        have = set(map(tuple, mean_rows[keys].itertuples(index=False, name=None)))
        derived = derived[[tuple(t) not in have for t in derived[keys].itertuples(index=False, name=None)]]
        if len(derived):
            derived = derived.assign(experiment=experiment, metric="rmse", joint="mean")
            mean_rows = pd.concat([mean_rows, derived[mean_rows.columns]], ignore_index=True)
    return mean_rows.reset_index(drop=True)


def _paired(a: pd.Series, b: pd.Series) -> tuple[np.ndarray, np.ndarray]:
    """Values of two run-indexed series on the runs both have, in run order."""
    common = a.index.intersection(b.index).sort_values()
    return a.loc[common].to_numpy(float), b.loc[common].to_numpy(float)


_RUN_COLUMNS = ["stiffness", "run", "diverged", "success", "exploration_attempts", "reward", "energy"]


def _locomotion_runs(df: pd.DataFrame) -> pd.DataFrame:
    """One row per (stiffness, run) of the locomotion experiment, in (stiffness, run) order.

    Columns: stiffness, run, ``diverged`` and ``success`` (bool; a diverged run is not
    successful), ``exploration_attempts``, ``reward``, ``energy`` (float, NaN where the run
    has no such row: internal only, every caller drops the NaN). A run counts when it has a
    ``success`` or a ``diverged`` row. Raises ``ValueError`` for a ``success`` value other
    than 0 or 1, or for a (stiffness, run, metric) given more than once.
    """
    e = df[(df["experiment"] == LOCOMOTION) & df["metric"].isin(LOCOMOTION_METRICS)]
    if not len(e):
        return pd.DataFrame(columns=_RUN_COLUMNS)
    bad = (e["metric"] == "success") & ~e["value"].isin([0.0, 1.0])
    if bad.any():
        raise ValueError(
            f"{LOCOMOTION}: 'success' must be 1.0 or 0.0; row(s) {_rows_text(e.index[bad])} hold "
            f"{sorted(set(e.loc[bad, 'value'].tolist()))[:5]}")
    dup = e.duplicated(["stiffness", "run", "metric"], keep=False)
    if dup.any():
        raise ValueError(
            f"{LOCOMOTION}: more than one value per (stiffness, run, metric) at row(s) "
            f"{_rows_text(e.index[dup])}")
    wide = e.pivot(index=["stiffness", "run"], columns="metric", values="value")
    wide = wide.reindex(columns=list(LOCOMOTION_METRICS))
    diverged = wide["diverged"].fillna(0.0).to_numpy() != 0
    counted = diverged | wide["success"].notna().to_numpy()
    out = pd.DataFrame({
        "stiffness": wide.index.get_level_values("stiffness").to_numpy(float),
        "run": wide.index.get_level_values("run").to_numpy(np.int64),
        "diverged": diverged,
        "success": (wide["success"].to_numpy() == 1.0) & ~diverged,
        "exploration_attempts": wide["exploration_attempts"].to_numpy(float),
        "reward": wide["reward"].to_numpy(float),
        "energy": wide["energy"].to_numpy(float),
    })
    return out[counted].sort_values(["stiffness", "run"]).reset_index(drop=True)


def locomotion_summary(df: pd.DataFrame, n_boot: int = 2000, level: float = 0.95, seed: int = 0) -> pd.DataFrame:
    """Per K of ``locomotion_g2p``: success rate, and reward / energy over successful runs.

    Long format, columns :data:`LOCOMOTION_COLUMNS`; one row per (stiffness, quantity):

    * ``success_rate``: ``n`` = runs at that K (a run with a ``success`` or ``diverged``
      row; a diverged run counts as not successful), ``mean`` = successful / n, ``std``
      of the 0/1 outcomes (ddof = 1; 0 when n = 1), Wilson score interval
      (:func:`wilson_ci`, ``ci_method`` = "wilson").
    * ``diverged_rate``: the same for the runs whose simulation diverged.
    * ``exploration_attempts``: over every run with a value (diverged runs have none).
    * ``reward_successful``, ``energy_successful``: over the successful runs only
      (success = 1) that have the value.

    The last three carry mean, std (ddof = 1) and the percentile bootstrap CI of the mean
    (:func:`bootstrap_ci`, ``ci_method`` = "bootstrap"); their row is absent where no run
    qualifies (e.g. no successful run at that K). Empty without locomotion rows. No NaN.
    """
    df = validate_results(df)
    runs = _locomotion_runs(df)
    rows = []
    for k, g in runs.groupby("stiffness", sort=True):
        n = len(g)
        for q in ("success", "diverged"):
            x = g[q].to_numpy(float)
            lo, hi = wilson_ci(int(x.sum()), n, level=level)
            rows.append((float(k), f"{q}_rate", n, float(x.mean()), float(x.std(ddof=1)) if n > 1 else 0.0,
                         lo, hi, "wilson"))
        for q, col, sel in (("exploration_attempts", "exploration_attempts", np.ones(n, bool)),
                            ("reward_successful", "reward", g["success"].to_numpy()),
                            ("energy_successful", "energy", g["success"].to_numpy())):
            v = g.loc[sel, col].dropna().to_numpy(float)
            if v.size == 0:
                continue
            lo, hi = bootstrap_ci(v, n_boot=n_boot, level=level, seed=seed)
            rows.append((float(k), q, int(v.size), float(v.mean()), float(v.std(ddof=1)) if v.size > 1 else 0.0,
                         lo, hi, "bootstrap"))
    return pd.DataFrame(rows, columns=LOCOMOTION_COLUMNS)


_PPO_RUN_COLUMNS = ["stiffness", "run", "diverged", "n_episodes", "complete", "reached", "first_episode",
                    "time_to_threshold", "last", "last_m", "last10", "last10_m", "auc"]


def _ppo_episodes(df: pd.DataFrame) -> list[int]:
    """The episode numbers (``step``) of the PPO ``displacement`` rows, ascending."""
    d = df[(df["experiment"] == PPO) & (df["metric"] == "displacement")]
    return sorted(int(s) for s in d["step"].unique())


def _ppo_last_window(n_episodes: int) -> int:
    """How many final episodes make up the last :data:`PPO_LAST_FRACTION` (at least 1; 0 without episodes)."""
    if n_episodes <= 0:
        return 0
    return max(1, math.ceil(n_episodes * PPO_LAST_FRACTION - 1e-9))


def _ppo_smoothing(n_episodes: int) -> int:
    """Window (episodes) of the centred moving average of Fig. 6a: about 2% of the episodes."""
    return max(1, round(n_episodes / 50))


def _ppo_runs(df: pd.DataFrame) -> pd.DataFrame:
    """One row per (stiffness, run) of the PPO experiment, in (stiffness, run) order.

    The episodes are those of the table's ``displacement`` rows (1..E). A run counts when
    it has a ``displacement`` or a ``diverged`` row. Columns: stiffness, run, ``diverged``
    (bool: a non-zero ``diverged`` row), ``n_episodes`` (episodes with a displacement),
    ``complete`` (a displacement at every episode of the table), ``reached`` (some
    displacement >= :data:`PPO_THRESHOLD`), ``first_episode`` (the first such episode),
    ``time_to_threshold`` (``first_episode``, or E + 1 for a run that never reaches it:
    censored), and over complete runs only: ``last`` / ``last_m`` (displacement /
    displacement_m at episode E), ``last10`` / ``last10_m`` (mean over the last
    :data:`PPO_LAST_FRACTION` of the episodes) and ``auc`` (mean displacement over all
    episodes). Float columns are NaN where a run has no such value: internal only, every
    caller drops the NaN. Raises ``ValueError`` for a (stiffness, run, metric, step) given
    more than once.
    """
    e = df[(df["experiment"] == PPO) & df["metric"].isin(PPO_METRICS)]
    if not len(e):
        return pd.DataFrame(columns=_PPO_RUN_COLUMNS)
    dup = e.duplicated(["stiffness", "run", "metric", "step"], keep=False)
    if dup.any():
        raise ValueError(
            f"{PPO}: more than one value per (stiffness, run, metric, episode) at row(s) "
            f"{_rows_text(e.index[dup])}")
    eps = _ppo_episodes(e)
    keys = e[["stiffness", "run"]].drop_duplicates().sort_values(["stiffness", "run"])
    idx = pd.MultiIndex.from_frame(keys)
    n_runs, n_eps = len(idx), len(eps)

    def wide(metric: str) -> np.ndarray:
        m = e[e["metric"] == metric]
        if not len(m) or not n_eps:
            return np.full((n_runs, n_eps), np.nan)
        w = m.pivot(index=["stiffness", "run"], columns="step", values="value")
        return w.reindex(index=idx, columns=eps).to_numpy(float)

    disp, disp_m = wide("displacement"), wide("displacement_m")
    div = e[e["metric"] == "diverged"].groupby(["stiffness", "run"])["value"].max()
    diverged = div.reindex(idx).fillna(0.0).to_numpy() != 0
    have = np.isfinite(disp)
    n_have = have.sum(axis=1)
    complete = (n_have == n_eps) & (n_eps > 0)
    hit = have & (np.nan_to_num(disp, nan=-np.inf) >= PPO_THRESHOLD)
    reached = hit.any(axis=1)
    nan = np.full(n_runs, np.nan)
    last = last_m = last10 = last10_m = auc = first = nan
    if n_eps:
        first = np.where(reached, np.asarray(eps, float)[hit.argmax(axis=1)], np.nan)
        w = _ppo_last_window(n_eps)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            last = np.where(complete, disp[:, -1], np.nan)
            last10 = np.where(complete, disp[:, -w:].mean(axis=1), np.nan)
            auc = np.where(complete, disp.mean(axis=1), np.nan)
            last_m = np.where(complete, disp_m[:, -1], np.nan)
            last10_m = np.where(complete, disp_m[:, -w:].mean(axis=1), np.nan)  # NaN if one is missing
    censor = float(eps[-1] + 1) if n_eps else 1.0
    return pd.DataFrame({
        "stiffness": keys["stiffness"].to_numpy(float),
        "run": keys["run"].to_numpy(np.int64),
        "diverged": diverged,
        "n_episodes": n_have.astype(np.int64),
        "complete": complete,
        "reached": reached,
        "first_episode": first,
        "time_to_threshold": np.where(reached, first, censor),
        "last": last, "last_m": last_m, "last10": last10, "last10_m": last10_m, "auc": auc,
    }).reset_index(drop=True)


#: (quantity of :func:`ppo_summary`, column of :func:`_ppo_runs`) for the bootstrap rows.
_PPO_QUANTITIES = (
    ("first_episode_threshold", "first_episode"),
    ("last_displacement", "last"),
    ("last_displacement_m", "last_m"),
    ("last10_displacement", "last10"),
    ("last10_displacement_m", "last10_m"),
    ("auc_displacement", "auc"),
)


def ppo_summary(df: pd.DataFrame, n_boot: int = 2000, level: float = 0.95, seed: int = 0) -> pd.DataFrame:
    """Per K of ``locomotion_ppo``: divergence, the displacement-9 threshold and final displacement.

    Long format, columns :data:`PPO_COLUMNS`; one row per (stiffness, quantity). A run
    counts when it has a ``displacement`` or a ``diverged`` row; E = the last episode of
    the table; a run is *complete* with a displacement at every episode of the table.

    * ``diverged_rate``: ``n`` = runs at that K, ``mean`` = runs with a ``diverged`` row / n,
      Wilson score interval (:func:`wilson_ci`, ``ci_method`` = "wilson").
    * ``threshold_reached_rate``: the same for the runs whose displacement reaches
      :data:`PPO_THRESHOLD` in some episode.
    * ``first_episode_threshold``: the first episode whose displacement >= 9, over the runs
      that reach it (runs that never do are censored and left out; their number is n of
      ``threshold_reached_rate`` minus n of this row).
    * over complete runs: ``last_displacement`` and ``last_displacement_m`` (episode E),
      ``last10_displacement`` and ``last10_displacement_m`` (mean over the last 10% of the
      episodes, at least one), ``auc_displacement`` (mean displacement over all episodes:
      the area under the learning curve divided by E).

    The bootstrap rows carry mean, std (ddof = 1; 0 when n = 1), median and the percentile
    bootstrap CI of the mean (:func:`bootstrap_ci`, ``ci_method`` = "bootstrap"); such a
    row is absent where no run qualifies. Empty without PPO rows. No NaN.
    """
    df = validate_results(df)
    runs = _ppo_runs(df)
    rows = []
    for k, g in runs.groupby("stiffness", sort=True):
        n = len(g)
        for q, col in (("diverged_rate", "diverged"), ("threshold_reached_rate", "reached")):
            x = g[col].to_numpy(float)
            lo, hi = wilson_ci(int(x.sum()), n, level=level)
            rows.append((float(k), q, n, float(x.mean()), float(x.std(ddof=1)) if n > 1 else 0.0,
                         float(np.median(x)), lo, hi, "wilson"))
        for q, col in _PPO_QUANTITIES:
            v = g[col].dropna().to_numpy(float)
            if v.size == 0:
                continue
            lo, hi = bootstrap_ci(v, n_boot=n_boot, level=level, seed=seed)
            rows.append((float(k), q, int(v.size), float(v.mean()), float(v.std(ddof=1)) if v.size > 1 else 0.0,
                         float(np.median(v)), lo, hi, "bootstrap"))
    return pd.DataFrame(rows, columns=PPO_COLUMNS)


@dataclass
class _Diff:
    n: int
    mean_a: float
    mean_b: float
    mean_diff: float
    ci_lo: float
    ci_hi: float
    p: float
    note: str


def _compare(a: np.ndarray, b: np.ndarray, n_boot: int, level: float, seed: int) -> _Diff:
    if a.size == 0:
        raise ValueError("no paired runs")
    d = a - b
    lo, hi = bootstrap_ci(d, n_boot=n_boot, level=level, seed=seed)
    p, note = wilcoxon_p(d)
    return _Diff(a.size, float(a.mean()), float(b.mean()), float(d.mean()), lo, hi, p, note)


COMPARISON_COLUMNS = [
    "experiment", "task", "joint", "step", "a", "b", "n", "mean_a", "mean_b",
    "mean_diff", "ci_lo", "ci_hi", "p_wilcoxon", "note",
]


def paired_comparisons(df: pd.DataFrame, n_boot: int = 2000, level: float = 0.95, seed: int = 0) -> pd.DataFrame:
    """Run-paired comparisons of RMSE (joint mean); difference = ``a - b``.

    * stiffness_sweep, per task: every K against the lowest K in the table (K = 0 in the
      published sweep) and against the highest K (``a`` = "K=<k>", ``b`` = "K=<ref>").
    * adaptation, per task and attempt: ``A_B`` vs ``B_B`` (both run on B) and ``B_A`` vs
      ``A_A`` (both run on A).

    Only runs present in both ``a`` and ``b`` are used. Columns:
    :data:`COMPARISON_COLUMNS` (``p_wilcoxon`` is the Wilcoxon signed-rank p; ``note``
    says when it was set to 1 because the test is undefined). No NaN.
    """
    df = validate_results(df)
    rows = []
    sweep = _rmse_mean_joint(df, SWEEP)
    if len(sweep):
        ks = sorted(sweep["stiffness"].unique())
        for task in _ordered(sweep["task"].unique(), TASK_ORDER):
            t = sweep[sweep["task"] == task]
            by_k = {k: t[t["stiffness"] == k].set_index("run")["value"] for k in ks}
            for ref in dict.fromkeys([ks[0], ks[-1]]):
                for k in ks:
                    if k == ref:
                        continue
                    a, b = _paired(by_k[k], by_k[ref])
                    if a.size == 0:
                        continue
                    c = _compare(a, b, n_boot, level, seed)
                    rows.append([SWEEP, task, "mean", 0, f"K={_fk(k)}", f"K={_fk(ref)}", c.n, c.mean_a,
                                 c.mean_b, c.mean_diff, c.ci_lo, c.ci_hi, c.p, c.note])
    adapt = _rmse_mean_joint(df, ADAPTATION)
    if len(adapt):
        for task in _ordered(adapt["task"].unique(), TASK_ORDER):
            t = adapt[adapt["task"] == task]
            for step in sorted(t["step"].unique()):
                s = t[t["step"] == step]
                for ca, cb in (("A_B", "B_B"), ("B_A", "A_A")):
                    sa = s[s["condition"] == ca].set_index("run")["value"]
                    sb = s[s["condition"] == cb].set_index("run")["value"]
                    a, b = _paired(sa, sb)
                    if a.size == 0:
                        continue
                    c = _compare(a, b, n_boot, level, seed)
                    rows.append([ADAPTATION, task, "mean", int(step), ca, cb, c.n, c.mean_a, c.mean_b,
                                 c.mean_diff, c.ci_lo, c.ci_hi, c.p, c.note])
    return pd.DataFrame(rows, columns=COMPARISON_COLUMNS)


# --------------------------------------------------------------------------------------
# Claims
# --------------------------------------------------------------------------------------

@dataclass
class Check:
    """One testable part of a claim: the rule, its verdict and the numbers behind it."""

    name: str
    statement: str
    rule: str
    verdict: str
    evidence: list[str] = field(default_factory=list)
    reason: str = ""  # why NOT TESTABLE
    decisive: bool = True  # False: reported, but does not enter the claim's verdict


@dataclass
class Claim:
    """A claim of the paper with its checks. ``verdict``: HOLDS, DOES NOT HOLD or NOT TESTABLE."""

    id: str
    statement: str
    figure: str
    checks: list[Check]

    @property
    def verdict(self) -> str:
        """DOES NOT HOLD if a decisive check fails; NOT TESTABLE if none could be tested; else HOLDS."""
        dec = [c for c in self.checks if c.decisive]
        if any(c.verdict == FAILS for c in dec):
            return FAILS
        if all(c.verdict == NOT_TESTABLE for c in dec):
            return NOT_TESTABLE
        return HOLDS

    @property
    def untested(self) -> list[Check]:
        return [c for c in self.checks if c.decisive and c.verdict == NOT_TESTABLE]


def _untestable(name, statement, rule, reason, decisive=True) -> Check:
    return Check(name, statement, rule, NOT_TESTABLE, [], reason, decisive)


def _claim1(df: pd.DataFrame, n_boot: int, level: float, seed: int) -> Claim:
    statement = "Higher K starts with a larger training MSE but ends with a smaller one."
    rule = ("Over the K values in the table, take the mean (over runs) training MSE at the "
            "first and at the last epoch. HOLDS if the Spearman correlation between K and "
            "that mean is > 0 at the first epoch and < 0 at the last epoch, AND the highest K "
            "has a larger mean than the lowest K at the first epoch and a smaller one at the "
            "last epoch. p-values and paired CIs are reported, not required.")
    t = df[(df["experiment"] == SWEEP) & (df["metric"] == "train_mse")]
    ks = sorted(t["stiffness"].unique()) if len(t) else []
    steps = sorted(t["step"].unique()) if len(t) else []
    if not len(t):
        chk = _untestable("1", statement, rule, "no train_mse rows in the stiffness sweep")
    elif len(ks) < 3:
        chk = _untestable("1", statement, rule, f"needs at least 3 stiffness values, the table has {len(ks)}")
    elif len(steps) < 2:
        chk = _untestable("1", statement, rule, f"needs at least 2 epochs, the table has {len(steps)}")
    else:
        first, last = steps[0], steps[-1]
        ev, ok = [], True
        for label, step, want in (("first", first, +1), ("last", last, -1)):
            s = t[t["step"] == step]
            means = s.groupby("stiffness")["value"].mean().reindex(ks)
            present = means.dropna()
            rho, p, note = _spearman(present.index.to_numpy(), present.to_numpy())
            sign_ok = rho > 0 if want > 0 else rho < 0
            lo_k, hi_k = ks[0], ks[-1]
            a, b = _paired(s[s["stiffness"] == hi_k].set_index("run")["value"],
                           s[s["stiffness"] == lo_k].set_index("run")["value"])
            if a.size == 0:
                ends_ok = False
                ends_txt = f"no run has both K = {_fk(lo_k)} and K = {_fk(hi_k)} at this epoch"
            else:
                c = _compare(a, b, n_boot, level, seed)
                ends_ok = c.mean_diff > 0 if want > 0 else c.mean_diff < 0
                ends_txt = (f"K = {_fk(hi_k)} minus K = {_fk(lo_k)}: {_f(c.mean_diff)} "
                            f"[{_f(c.ci_lo)}, {_f(c.ci_hi)}] (n = {c.n}, Wilcoxon {_pv(c.p)})"
                            + (f"; {c.note}" if c.note else ""))
            ok &= bool(sign_ok and ends_ok)
            want_txt = "> 0" if want > 0 else "< 0"
            ev.append(f"{label} epoch ({int(step)}): Spearman rho(K, mean train MSE) = {_f(rho, 3)} "
                      f"({_pv(p)}{'; ' + note if note else ''}), required {want_txt}: "
                      f"{'yes' if sign_ok else 'no'}; {ends_txt}, required {want_txt}: "
                      f"{'yes' if ends_ok else 'no'}")
            ev.append(f"{label} epoch ({int(step)}) mean train MSE by K: "
                      + ", ".join(f"{_fk(k)}: {_f(v)}" for k, v in present.items()))
        chk = Check("1", statement, rule, HOLDS if ok else FAILS, ev)
    return Claim("1", statement, "Fig. 2", [chk])


def _claim2(df: pd.DataFrame, n_boot: int, level: float, seed: int) -> Claim:
    statement = ("Mid-range K (about 2k-10k N/m) gives lower RMSE than K = 0 or very high K; "
                 "the effect is stronger for point-to-point.")
    lo_mid, hi_mid = MID_RANGE
    rule_a = (f"Per task, RMSE of the joint mean. Mid-range = the K values in the table within "
              f"[{_fk(lo_mid)}, {_fk(hi_mid)}] N/m; each run's mid-range RMSE is its mean over "
              f"those K. Requires a lowest K below {_fk(lo_mid)} and a highest K above "
              f"{_fk(hi_mid)}. HOLDS if, for every task, the mean mid-range RMSE is lower than "
              f"at the lowest K and lower than at the highest K, with the run-paired 95% "
              f"bootstrap CI of both differences (mid minus end) entirely below 0.")
    rule_b = ("Relative improvement of mid-range over the lowest K, "
              "(mean RMSE at lowest K - mean mid-range RMSE) / mean RMSE at lowest K, "
              "is larger for p2p than for cyclical. Requires both tasks.")
    st_a = "Mid-range K gives lower RMSE than the lowest and the highest K (every task)."
    st_b = "The improvement is stronger for point-to-point than for cyclical."
    r = _rmse_mean_joint(df, SWEEP)
    ks = sorted(r["stiffness"].unique()) if len(r) else []
    reason = ""
    if not len(r):
        reason = "no rmse rows in the stiffness sweep"
    elif len(ks) < 3:
        reason = f"needs at least 3 stiffness values, the table has {len(ks)}"
    else:
        k_lo, k_hi = ks[0], ks[-1]
        mid = [k for k in ks if lo_mid <= k <= hi_mid and k not in (k_lo, k_hi)]
        if not k_lo < lo_mid:
            reason = f"the lowest K in the table ({_fk(k_lo)}) is not below the mid-range"
        elif not k_hi > hi_mid:
            reason = f"the highest K in the table ({_fk(k_hi)}) is not above the mid-range"
        elif not mid:
            reason = f"no K value in the mid-range [{_fk(lo_mid)}, {_fk(hi_mid)}]"
    if reason:
        return Claim("2", statement, "Fig. 3", [_untestable("2a", st_a, rule_a, reason),
                                                  _untestable("2b", st_b, rule_b, reason)])

    ev_a, ok_a, rel = [f"mid-range K: {', '.join(_fk(k) for k in mid)} N/m; lowest K {_fk(k_lo)}, "
                       f"highest K {_fk(k_hi)}"], True, {}
    for task in _ordered(r["task"].unique(), TASK_ORDER):
        t = r[r["task"] == task]
        wide = t.pivot_table(index="run", columns="stiffness", values="value", aggfunc="first")
        need = [k_lo, k_hi] + mid
        wide = wide[[k for k in need if k in wide.columns]].dropna()
        if len(wide) == 0 or not all(k in wide.columns for k in need):
            ev_a.append(f"{task}: no run has RMSE at all of these K values; counted as failing")
            ok_a = False
            continue
        midv = wide[mid].mean(axis=1).to_numpy()
        task_ok = True
        for end_name, k_end in (("lowest", k_lo), ("highest", k_hi)):
            c = _compare(midv, wide[k_end].to_numpy(), n_boot, level, seed)
            good = c.mean_diff < 0 and c.ci_hi < 0
            task_ok &= good
            ev_a.append(f"{task}: mid-range {_f(c.mean_a)} vs K = {_fk(k_end)} ({end_name}) "
                        f"{_f(c.mean_b)}; paired difference {_f(c.mean_diff)} "
                        f"[{_f(c.ci_lo)}, {_f(c.ci_hi)}] (n = {c.n}, Wilcoxon {_pv(c.p)}"
                        f"{'; ' + c.note if c.note else ''}): {'lower' if good else 'not lower'}")
            if end_name == "lowest":
                rel[task] = (c.mean_b - c.mean_a) / c.mean_b if c.mean_b != 0 else 0.0
        ok_a &= task_ok
    chk_a = Check("2a", st_a, rule_a, HOLDS if ok_a else FAILS, ev_a)
    if "p2p" in rel and "cyclical" in rel:
        ok_b = rel["p2p"] > rel["cyclical"]
        chk_b = Check("2b", st_b, rule_b, HOLDS if ok_b else FAILS,
                      [f"relative improvement vs K = {_fk(k_lo)}: p2p {_pct(rel['p2p'])}, "
                       f"cyclical {_pct(rel['cyclical'])}"])
    else:
        chk_b = _untestable("2b", st_b, rule_b, "needs RMSE for both the cyclical and the p2p task, "
                            f"the table has: {', '.join(sorted(r['task'].unique()))}")
    return Claim("2", statement, "Fig. 3", [chk_a, chk_b])


def _claim3(df: pd.DataFrame, n_boot: int, level: float, seed: int) -> Claim:
    statement = ("After a stiffness change the map adapts within 5 refinements to about the error "
                 "of a map that never saw a change.")
    tol = ADAPTATION_TOLERANCE
    rule_a = (f"Per task, RMSE of the joint mean at the last attempt. Pairs: A_B vs B_B (both run "
              f"on B) and B_A vs A_A (both run on A), paired by run. A pair is within tolerance if "
              f"the paired 95% bootstrap CI of (changed - unchanged) contains 0, or "
              f"|mean difference| <= {tol:.0%} of the unchanged condition's mean RMSE. HOLDS if "
              f"every pair present is within tolerance.")
    rule_b = ("In the changed conditions (A_B, B_A), the mean RMSE at the last attempt is lower "
              "than at attempt 0 (paired CI of last - first reported). Reported alongside; it "
              "does not enter the verdict.")
    st_a = "At the last attempt the changed maps are within tolerance of the unchanged maps."
    st_b = "The error of the changed maps decreased from attempt 0 to the last attempt."
    r = _rmse_mean_joint(df, ADAPTATION)
    if not len(r):
        reason = "no rmse rows in the adaptation experiment"
        return Claim("3", statement, "Fig. 4", [_untestable("3a", st_a, rule_a, reason),
                                                  _untestable("3b", st_b, rule_b, reason, decisive=False)])
    ev_a, ev_b = [], []
    tested_a = tested_b = 0
    ok_a = ok_b = True
    for task in _ordered(r["task"].unique(), TASK_ORDER):
        t = r[r["task"] == task]
        steps = sorted(t["step"].unique())
        first, last = steps[0], steps[-1]
        s = t[t["step"] == last]
        for ca, cb in (("A_B", "B_B"), ("B_A", "A_A")):
            sa = s[s["condition"] == ca].set_index("run")["value"]
            sb = s[s["condition"] == cb].set_index("run")["value"]
            a, b = _paired(sa, sb)
            if a.size == 0:
                ev_a.append(f"{task}, {ca} vs {cb}: not testable (no paired runs at attempt {int(last)})")
                continue
            tested_a += 1
            c = _compare(a, b, n_boot, level, seed)
            ci0 = c.ci_lo <= 0 <= c.ci_hi
            rel = abs(c.mean_diff) / abs(c.mean_b) if c.mean_b != 0 else (0.0 if c.mean_diff == 0 else math.inf)
            within = ci0 or rel <= tol
            ok_a &= within
            rel_txt = _pct(rel) if math.isfinite(rel) else "unbounded (unchanged mean is 0)"
            ev_a.append(f"{task}, attempt {int(last)}: {ca} {_f(c.mean_a)} vs {cb} {_f(c.mean_b)}; "
                        f"difference {_f(c.mean_diff)} [{_f(c.ci_lo)}, {_f(c.ci_hi)}] "
                        f"(n = {c.n}, Wilcoxon {_pv(c.p)}{'; ' + c.note if c.note else ''}); "
                        f"CI contains 0: {'yes' if ci0 else 'no'}; |difference| = {rel_txt} of {cb}: "
                        f"{'within tolerance' if within else 'outside tolerance'}")
        for ca in ("A_B", "B_A"):
            sc = t[t["condition"] == ca]
            s0 = sc[sc["step"] == first].set_index("run")["value"]
            s1 = sc[sc["step"] == last].set_index("run")["value"]
            a, b = _paired(s1, s0)
            if a.size == 0 or first == last:
                ev_b.append(f"{task}, {ca}: not testable (needs attempts {int(first)} and a later one)")
                continue
            tested_b += 1
            c = _compare(a, b, n_boot, level, seed)
            dec = c.mean_a < c.mean_b
            ok_b &= dec
            ev_b.append(f"{task}, {ca}: attempt {int(first)} {_f(c.mean_b)} -> attempt {int(last)} "
                        f"{_f(c.mean_a)}; change {_f(c.mean_diff)} [{_f(c.ci_lo)}, {_f(c.ci_hi)}] "
                        f"(n = {c.n}, Wilcoxon {_pv(c.p)}{'; ' + c.note if c.note else ''}): "
                        f"{'decreased' if dec else 'did not decrease'}")
    conds = ", ".join(_ordered(r["condition"].unique(), CONDITION_ORDER))
    if tested_a:
        chk_a = Check("3a", st_a, rule_a, HOLDS if ok_a else FAILS, ev_a)
    else:
        chk_a = _untestable("3a", st_a, rule_a, f"no changed/unchanged pair of conditions with paired runs "
                            f"(conditions present: {conds})")
    if tested_b:
        chk_b = Check("3b", st_b, rule_b, HOLDS if ok_b else FAILS, ev_b, decisive=False)
    else:
        chk_b = _untestable("3b", st_b, rule_b, f"no changed condition with a first and a later attempt "
                            f"(conditions present: {conds})", decisive=False)
    return Claim("3", statement, "Fig. 4", [chk_a, chk_b])


def _claim4(df: pd.DataFrame, n_boot: int, level: float, seed: int) -> Claim:
    statement = "G2P locomotion succeeds except at very high K; energy is lowest at mid-range K."
    lo_mid, hi_mid = MID_RANGE
    min_rate, min_succ = LOCOMOTION_MIN_RATE, LOCOMOTION_MIN_SUCCESSES
    rule_a = (f"Success rate per K = successful runs / runs at that K (a run whose simulation "
              f"diverged counts as not successful), with its {level:.0%} Wilson score interval. "
              f"Requires at least 3 K values and a highest K above {_fk(hi_mid)} N/m (the 'very "
              f"high' K). HOLDS if the success rate at every K below the highest K is >= "
              f"{min_rate:g}, AND the success rate at the highest K is lower than the highest "
              f"success rate among the other K values. Whether the Wilson intervals of the highest "
              f"K and of that best other K overlap is reported, not required.")
    rule_b = (f"Energy = sum of activation squared over the attempt, averaged over the successful "
              f"runs (success = 1) at each K only. A K is eligible with at least {min_succ} "
              f"successful runs that have an energy value. Requires at least 3 K values, a lowest "
              f"K below {_fk(lo_mid)} N/m that is eligible, and an eligible K in the mid-range "
              f"[{_fk(lo_mid)}, {_fk(hi_mid)}] N/m. HOLDS if the eligible K with the lowest mean "
              f"energy lies in the mid-range AND its mean energy is lower than at the lowest K, "
              f"with the {level:.0%} bootstrap CI of the difference (that K minus the lowest K) "
              f"entirely below 0. The CI is unpaired (each K's successful runs resampled "
              f"independently), because the sets of successful runs differ between K.")
    st_a = "Locomotion succeeds at every K below the highest K, and less often at the highest K."
    st_b = "Over successful runs, mean energy is lowest at a mid-range K (and lower than at the lowest K)."
    runs = _locomotion_runs(df)
    ks = sorted(runs["stiffness"].unique()) if len(runs) else []
    reason = ""
    if not len(runs):
        reason = f"no success or diverged rows in the {LOCOMOTION} experiment"
    elif len(ks) < 3:
        reason = f"needs at least 3 stiffness values, the table has {len(ks)}"
    if reason:
        return Claim("4", statement, "Fig. 5", [_untestable("4a", st_a, rule_a, reason),
                                                  _untestable("4b", st_b, rule_b, reason)])
    k_lo, k_hi = ks[0], ks[-1]
    by_k = {k: runs[runs["stiffness"] == k] for k in ks}

    # 4a
    if not k_hi > hi_mid:
        chk_a = _untestable("4a", st_a, rule_a,
                            f"the highest K in the table ({_fk(k_hi)}) is not above the mid-range")
    else:
        n = {k: len(g) for k, g in by_k.items()}
        s = {k: int(g["success"].sum()) for k, g in by_k.items()}
        rate = {k: s[k] / n[k] for k in ks}
        ci = {k: wilson_ci(s[k], n[k], level=level) for k in ks}
        div = {k: int(g["diverged"].sum()) for k, g in by_k.items()}
        ev = [f"success rate per K (successful / runs, {level:.0%} Wilson CI): " + ", ".join(
            f"{_fk(k)}: {s[k]}/{n[k]} = {_f(rate[k], 3)} [{_f(ci[k][0], 3)}, {_f(ci[k][1], 3)}]" for k in ks)]
        ev.append("diverged runs (counted as not successful): "
                  + (", ".join(f"K = {_fk(k)}: {d}" for k, d in div.items() if d) or "none"))
        below = [k for k in ks[:-1] if rate[k] < min_rate]
        ok1 = not below
        ev.append(f"every K below {_fk(k_hi)} has a success rate >= {min_rate:g}: "
                  + ("yes" if ok1 else "no (" + ", ".join(f"K = {_fk(k)}: {_f(rate[k], 3)}" for k in below) + ")"))
        best = max(ks[:-1], key=lambda k: rate[k])
        ok2 = rate[k_hi] < rate[best]
        overlap = ci[k_hi][1] >= ci[best][0] and ci[best][1] >= ci[k_hi][0]
        ev.append(f"highest K = {_fk(k_hi)}: {_f(rate[k_hi], 3)} vs the best other K = {_fk(best)}: "
                  f"{_f(rate[best], 3)}; lower: {'yes' if ok2 else 'no'}; their Wilson intervals "
                  f"{'overlap' if overlap else 'do not overlap'} (reported, not required)")
        chk_a = Check("4a", st_a, rule_a, HOLDS if ok1 and ok2 else FAILS, ev)

    # 4b
    energy = {k: g.loc[g["success"].to_numpy(), "energy"].dropna().to_numpy(float) for k, g in by_k.items()}
    eligible = [k for k in ks if energy[k].size >= min_succ]
    mid = [k for k in eligible if lo_mid <= k <= hi_mid]
    counts = ", ".join(f"{_fk(k)}: {energy[k].size}" for k in ks)
    if not k_lo < lo_mid:
        chk_b = _untestable("4b", st_b, rule_b,
                            f"the lowest K in the table ({_fk(k_lo)}) is not below the mid-range")
    elif k_lo not in eligible:
        chk_b = _untestable("4b", st_b, rule_b,
                            f"the lowest K ({_fk(k_lo)}) has {energy[k_lo].size} successful run(s) with an "
                            f"energy value, needs {min_succ}")
    elif not mid:
        chk_b = _untestable("4b", st_b, rule_b,
                            f"no mid-range K has {min_succ} or more successful runs with an energy value "
                            f"(per K: {counts})")
    else:
        means = {k: float(energy[k].mean()) for k in eligible}
        ev = ["mean energy over successful runs per eligible K: "
              + ", ".join(f"{_fk(k)}: {_f(means[k])} (n = {energy[k].size})" for k in eligible)]
        left = [k for k in ks if k not in eligible]
        if left:
            ev.append(f"not eligible (fewer than {min_succ} successful runs): "
                      + ", ".join(f"{_fk(k)} (n = {energy[k].size})" for k in left))
        k_min = min(eligible, key=lambda k: means[k])
        in_mid = lo_mid <= k_min <= hi_mid
        ev.append(f"lowest mean energy at K = {_fk(k_min)}; in the mid-range: {'yes' if in_mid else 'no'}")
        k_cmp = k_min if in_mid else min(mid, key=lambda k: means[k])
        d = means[k_cmp] - means[k_lo]
        lo, hi = unpaired_bootstrap_ci(energy[k_cmp], energy[k_lo], n_boot=n_boot, level=level, seed=seed)
        lower = d < 0 and hi < 0
        ev.append(f"{'' if in_mid else 'best mid-range '}K = {_fk(k_cmp)} minus K = {_fk(k_lo)} (lowest): "
                  f"{_f(d)} [{_f(lo)}, {_f(hi)}] (unpaired bootstrap, n = {energy[k_cmp].size} and "
                  f"{energy[k_lo].size}): {'lower' if lower else 'not lower'}")
        chk_b = Check("4b", st_b, rule_b, HOLDS if in_mid and lower else FAILS, ev)
    return Claim("4", statement, "Fig. 5", [chk_a, chk_b])


def _claim5(df: pd.DataFrame, n_boot: int, level: float, seed: int) -> Claim:
    statement = "PPO learns faster and reaches higher reward at mid-range K."
    lo_mid, hi_mid = MID_RANGE
    thr, min_runs = PPO_THRESHOLD, PPO_MIN_RUNS
    common = (f"Displacement = 0.01 x episode return, one value per episode; only complete runs (a "
              f"displacement at every episode of the table) enter, paired by run index. Mid-range = "
              f"the K values in the table within [{_fk(lo_mid)}, {_fk(hi_mid)}] N/m; each run's "
              f"mid-range value is its mean over those K. Requires at least 3 K values, a lowest K "
              f"below {_fk(lo_mid)} N/m, a highest K above {_fk(hi_mid)} N/m, a K in the mid-range "
              f"and at least {min_runs} runs complete at all of these K.")
    rule_a = (f"{common} Final displacement of a run = its mean displacement over the last "
              f"{PPO_LAST_FRACTION:.0%} of the episodes (at least one). HOLDS if the mean final "
              f"displacement at mid-range K is higher than at the lowest K and higher than at the "
              f"highest K, with the run-paired {level:.0%} bootstrap CI of both differences (mid "
              f"minus end) entirely above 0. The same comparison of the last-episode displacement "
              f"is reported, not required.")
    rule_b = (f"{common} Learning speed of a run = the area under its learning curve divided by "
              f"the number of episodes (its mean displacement over all episodes). HOLDS if the "
              f"mean of it at mid-range K is higher than at the lowest K and higher than at the "
              f"highest K, with the run-paired {level:.0%} bootstrap CI of both differences (mid "
              f"minus end) entirely above 0.")
    rule_c = (f"{common} Time to displacement {_fk(thr)} of a run = the first episode whose "
              f"displacement >= {_fk(thr)}, or E + 1 (E = the last episode) for a run that never "
              f"reaches it (censored: a lower bound of its time). HOLDS if the share of runs that "
              f"reach {_fk(thr)} at mid-range K (pooled over the mid-range K) is at least that at "
              f"the lowest and at the highest K, AND the mean time to {_fk(thr)} at mid-range K is "
              f"lower than at both (run-paired {level:.0%} bootstrap CIs reported). Reported "
              f"alongside; it does not enter the verdict.")
    st_a = "Mid-range K reaches a higher final displacement than the lowest and the highest K."
    st_b = "Mid-range K learns faster: a larger area under the learning curve than the lowest and the highest K."
    st_c = f"At mid-range K, at least as many runs reach displacement {_fk(thr)}, and sooner."
    runs = _ppo_runs(df)
    eps = _ppo_episodes(df)
    ks = sorted(runs["stiffness"].unique()) if len(runs) else []
    reason = ""
    if not len(runs):
        reason = f"no displacement or diverged rows in the {PPO} experiment"
    elif not eps:
        reason = f"no displacement rows in the {PPO} experiment (only diverged runs)"
    elif len(ks) < 3:
        reason = f"needs at least 3 stiffness values, the table has {len(ks)}"
    else:
        k_lo, k_hi = ks[0], ks[-1]
        mid = [k for k in ks if lo_mid <= k <= hi_mid and k not in (k_lo, k_hi)]
        need = [k_lo] + mid + [k_hi]
        c = runs[runs["complete"]]
        n_complete = c.groupby("stiffness")["run"].nunique().reindex(ks).fillna(0).astype(int)
        paired_runs = sorted(set.intersection(*(set(c.loc[c["stiffness"] == k, "run"]) for k in need)))
        if not k_lo < lo_mid:
            reason = f"the lowest K in the table ({_fk(k_lo)}) is not below the mid-range"
        elif not k_hi > hi_mid:
            reason = f"the highest K in the table ({_fk(k_hi)}) is not above the mid-range"
        elif not mid:
            reason = f"no K value in the mid-range [{_fk(lo_mid)}, {_fk(hi_mid)}]"
        elif len(paired_runs) < min_runs:
            reason = (f"needs at least {min_runs} runs complete at every K compared, the table has "
                      f"{len(paired_runs)} (complete runs per K: "
                      + ", ".join(f"{_fk(k)}: {int(n_complete[k])}" for k in need) + ")")
    if reason:
        return Claim("5", statement, "Fig. 6", [_untestable("5a", st_a, rule_a, reason),
                                                  _untestable("5b", st_b, rule_b, reason),
                                                  _untestable("5c", st_c, rule_c, reason, decisive=False)])

    sel = runs[runs["complete"] & runs["run"].isin(paired_runs)]

    def per_run(col: str) -> pd.DataFrame:
        return sel.pivot(index="run", columns="stiffness", values=col).loc[paired_runs, need]

    n_last = _ppo_last_window(len(eps))
    div = runs[runs["diverged"]].groupby("stiffness").size()
    incomplete = runs[~runs["complete"]].groupby("stiffness").size()
    head = [f"mid-range K: {', '.join(_fk(k) for k in mid)} N/m; lowest K {_fk(k_lo)}, highest K "
            f"{_fk(k_hi)}; {len(paired_runs)} runs complete at all of these K "
            f"(run ids {_rows_text(paired_runs)}); episodes {eps[0]}..{eps[-1]} ({len(eps)}), last "
            f"{PPO_LAST_FRACTION:.0%} = the last {n_last}",
            "diverged runs: " + (", ".join(f"K = {_fk(k)}: {int(d)}" for k, d in div.items()) or "none")
            + "; incomplete runs left out: "
            + (", ".join(f"K = {_fk(k)}: {int(d)}" for k, d in incomplete.items()) or "none")]

    def compare(col: str, label: str, want_higher: bool) -> tuple[bool, list[str]]:
        w = per_run(col)
        midv = w[mid].mean(axis=1).to_numpy()
        ok, ev = True, [f"{label}, mean over runs per K: "
                        + ", ".join(f"{_fk(k)}: {_f(w[k].mean())}" for k in need)]
        for end_name, k_end in (("lowest", k_lo), ("highest", k_hi)):
            d = _compare(midv, w[k_end].to_numpy(), n_boot, level, seed)
            good = (d.mean_diff > 0 and d.ci_lo > 0) if want_higher else (d.mean_diff < 0 and d.ci_hi < 0)
            ok &= good
            word = ("higher" if good else "not higher") if want_higher else ("lower" if good else "not lower")
            ev.append(f"{label}: mid-range {_f(d.mean_a)} vs K = {_fk(k_end)} ({end_name}) {_f(d.mean_b)}; "
                      f"paired difference {_f(d.mean_diff)} [{_f(d.ci_lo)}, {_f(d.ci_hi)}] (n = {d.n}, "
                      f"Wilcoxon {_pv(d.p)}{'; ' + d.note if d.note else ''}): {word}")
        return ok, ev

    ok_a, ev_a = compare("last10", f"final displacement (mean of the last {n_last} episodes)", True)
    _, ev_last = compare("last", f"last-episode displacement (episode {eps[-1]})", True)
    ev_a += [f"{e} (reported, not required)" for e in ev_last[1:]]
    chk_a = Check("5a", st_a, rule_a, HOLDS if ok_a else FAILS, head + ev_a)
    ok_b, ev_b = compare("auc", "mean displacement over all episodes (area under the learning curve / E)", True)
    chk_b = Check("5b", st_b, rule_b, HOLDS if ok_b else FAILS, head[:1] + ev_b)

    reach = per_run("reached").astype(bool)
    share = {"mid-range": float(reach[mid].to_numpy().mean()), "lowest": float(reach[k_lo].mean()),
             "highest": float(reach[k_hi].mean())}
    counts = {"mid-range": (int(reach[mid].to_numpy().sum()), reach[mid].size),
              "lowest": (int(reach[k_lo].sum()), len(reach)), "highest": (int(reach[k_hi].sum()), len(reach))}
    if not reach.to_numpy().any():
        chk_c = _untestable("5c", st_c, rule_c, f"no run reaches displacement {_fk(thr)} at the lowest, the "
                            f"mid-range or the highest K", decisive=False)
    else:
        ok_share = share["mid-range"] >= share["lowest"] and share["mid-range"] >= share["highest"]
        ev_c = [f"runs reaching {_fk(thr)}: " + ", ".join(
            f"{name} {r}/{n} = {_f(share[name], 3)}" for name, (r, n) in counts.items())
            + f"; mid-range at least both: {'yes' if ok_share else 'no'}"]
        w = per_run("time_to_threshold")
        midv = w[mid].mean(axis=1).to_numpy()
        ok_time = True
        for end_name, k_end in (("lowest", k_lo), ("highest", k_hi)):
            d = _compare(midv, w[k_end].to_numpy(), n_boot, level, seed)
            ok_time &= d.mean_diff < 0
            ev_c.append(f"time to {_fk(thr)} (censored at {eps[-1] + 1}): mid-range {_f(d.mean_a)} vs K = "
                        f"{_fk(k_end)} ({end_name}) {_f(d.mean_b)} episodes; paired difference "
                        f"{_f(d.mean_diff)} [{_f(d.ci_lo)}, {_f(d.ci_hi)}] (n = {d.n}, Wilcoxon {_pv(d.p)}"
                        f"{'; ' + d.note if d.note else ''}): {'sooner' if d.mean_diff < 0 else 'not sooner'}")
        chk_c = Check("5c", st_c, rule_c, HOLDS if ok_share and ok_time else FAILS, ev_c, decisive=False)
    return Claim("5", statement, "Fig. 6", [chk_a, chk_b, chk_c])


def evaluate_claims(df: pd.DataFrame, n_boot: int = 2000, level: float = 0.95, seed: int = 0) -> list[Claim]:
    """The paper's claims whose experiment is in the table.

    stiffness_sweep rows -> claims 1 (Fig. 2) and 2 (Fig. 3); adaptation rows -> claim 3
    (Fig. 4); locomotion_g2p rows -> claim 4 (Fig. 5); locomotion_ppo rows -> claim 5
    (Fig. 6). A claim whose data is incomplete is NOT TESTABLE, with the reason. The rules
    are in each :class:`Check`'s ``rule`` (and in report.md).
    """
    df = validate_results(df)
    exps = set(df["experiment"].unique())
    claims = []
    if SWEEP in exps:
        claims += [_claim1(df, n_boot, level, seed), _claim2(df, n_boot, level, seed)]
    if ADAPTATION in exps:
        claims.append(_claim3(df, n_boot, level, seed))
    if LOCOMOTION in exps:
        claims.append(_claim4(df, n_boot, level, seed))
    if PPO in exps:
        claims.append(_claim5(df, n_boot, level, seed))
    return claims


# --------------------------------------------------------------------------------------
# Formatting
# --------------------------------------------------------------------------------------

def _fk(k: float) -> str:
    """A stiffness as written in the report: 7000, 0, 12.5."""
    k = float(k)
    return str(int(k)) if k.is_integer() else f"{k:g}"


def _f(x: float, digits: int = 4) -> str:
    x = float(x)
    if not math.isfinite(x):  # never expected: inputs are validated
        raise RuntimeError(f"non-finite number {x!r} reached the report")
    return f"{x:.{digits}g}"


def _fp(p: float) -> str:
    return "< 1e-4" if p < 1e-4 else f"{p:.3g}"


def _pv(p: float) -> str:
    """A p-value in prose: 'p = 0.0312' or 'p < 1e-4'."""
    return "p < 1e-4" if p < 1e-4 else f"p = {p:.3g}"


def _pct(x: float) -> str:
    return f"{100 * x:.1f}%"


def _cell(row) -> str:
    return f"{_f(row['mean'])} ± {_f(row['std'], 3)} [{_f(row['ci_lo'])}, {_f(row['ci_hi'])}]"


def _md_table(header: Sequence[str], rows: Iterable[Sequence[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return lines


# --------------------------------------------------------------------------------------
# Figures
# --------------------------------------------------------------------------------------

def _save_fig(fig, path: Path) -> Path:
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=120, bbox_inches="tight")
    plt.close(fig)
    write_atomic(path, buf.getvalue())
    return path


def _k_colors(ks: Sequence[float]):
    import matplotlib

    cmap = matplotlib.colormaps["viridis"]
    n = len(ks)
    return {k: cmap(i / max(n - 1, 1) * 0.9) for i, k in enumerate(ks)}  # by rank: K is uneven


def make_figures(df: pd.DataFrame, out_dir: str | os.PathLike, summary: pd.DataFrame | None = None,
                 locomotion: pd.DataFrame | None = None) -> list[Path]:
    """Write the figures whose data is in the table; returns their paths.

    * ``fig2_training_mse.png``: mean training MSE per epoch, one line per K, shaded 95%
      bootstrap CI; log y-axis when all values are positive.
    * ``fig3_rmse.png``: one figure, one panel per task: box plots over runs of the RMSE
      (joint mean) per K.
    * ``fig4_adaptation_<task>.png``: per task, mean RMSE (joint mean) vs attempt per
      condition with 95% CI error bars.
    * ``fig5_locomotion.png``: three panels vs K (categorical axis): (a) success rate with
      Wilson CI, (b) reward and (c) energy, mean over the successful runs with bootstrap
      CI; a K without a successful run is left out of (b) and (c) and named in the panel.
    * ``fig6_ppo.png``: PPO locomotion, three panels: (a) mean displacement per episode, one
      line per K with its 95% bootstrap CI band (from ``summary``), both smoothed by a
      centred moving average over :func:`_ppo_smoothing` episodes (none below 75
      episodes); (b) box plot and points of the first episode whose displacement >= 9
      over the runs that reach it, with reached / runs per K; (c) box plot and points of
      the last-episode displacement over complete runs. A K without a value in (b) or
      (c) is named in the panel.

    ``summary`` (:func:`summarize`) and ``locomotion`` (:func:`locomotion_summary`) are
    computed with default settings when not given.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    import matplotlib.ticker  # noqa: F401  (matplotlib.ticker.MaxNLocator)
    import matplotlib.transforms  # matplotlib.transforms.blended_transform_factory in Figs. 5 and 6

    df = validate_results(df)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    summary = summarize(df) if summary is None else summary
    paths: list[Path] = []

    # Fig. 2
    s2 = summary[(summary["experiment"] == SWEEP) & (summary["metric"] == "train_mse")]
    if len(s2):
        ks = sorted(s2["stiffness"].unique())
        colors = _k_colors(ks)
        fig, ax = plt.subplots(figsize=(7, 4.5))
        for k in ks:
            g = s2[s2["stiffness"] == k].sort_values("step")
            ax.plot(g["step"], g["mean"], color=colors[k], lw=1.8, marker="o", ms=3, label=f"K = {_fk(k)}")
            ax.fill_between(g["step"], g["ci_lo"], g["ci_hi"], color=colors[k], alpha=0.2, lw=0)
        if (s2[["mean", "ci_lo", "ci_hi"]].to_numpy() > 0).all():
            ax.set_yscale("log")
        n_runs = int(s2["n"].max())
        ax.xaxis.set_major_locator(matplotlib.ticker.MaxNLocator(integer=True))
        ax.set_xlabel("epoch")
        ax.set_ylabel("training MSE (activation², mean over minibatches)")
        ax.set_title(f"Training MSE of the inverse map per epoch (mean over up to {n_runs} runs, 95% CI)")
        ax.legend(title="stiffness (N/m)", fontsize=8, title_fontsize=8, ncol=1 if len(ks) <= 10 else 2,
                  loc="center left", bbox_to_anchor=(1.01, 0.5))
        ax.grid(alpha=0.3, which="both")
        paths.append(_save_fig(fig, out_dir / "fig2_training_mse.png"))

    # Fig. 3
    r3 = _rmse_mean_joint(df, SWEEP)
    if len(r3):
        tasks = _ordered(r3["task"].unique(), TASK_ORDER)
        ks = sorted(r3["stiffness"].unique())
        colors = _k_colors(ks)
        fig, axes = plt.subplots(1, len(tasks), figsize=(max(5.0, 0.55 * len(ks) + 2) * len(tasks), 4.5),
                                 squeeze=False)
        for ax, task in zip(axes[0], tasks):
            t = r3[r3["task"] == task]
            data = [t[t["stiffness"] == k]["value"].to_numpy() for k in ks]
            pos = [i for i, d in enumerate(data) if d.size]
            bp = ax.boxplot([data[i] for i in pos], positions=pos, widths=0.6, patch_artist=True,
                            medianprops={"color": "black"})
            for patch, i in zip(bp["boxes"], pos):
                patch.set_facecolor(colors[ks[i]])
                patch.set_alpha(0.7)
            ax.set_xticks(range(len(ks)), [_fk(k) for k in ks], rotation=45)
            ax.set_xlabel("tendon stiffness K (N/m)")
            ax.set_ylabel("RMSE (rad), mean of hip and knee")
            ax.set_title(f"{task}: tracking error per K")
            ax.grid(alpha=0.3, axis="y")
        fig.tight_layout()
        paths.append(_save_fig(fig, out_dir / "fig3_rmse.png"))

    # Fig. 4
    s4 = _rmse_mean_joint(df, ADAPTATION)
    if len(s4):
        s4sum = summarize(s4)
        conds = _ordered(s4sum["condition"].unique(), CONDITION_ORDER)
        style = {"A_A": ("tab:blue", "-", "o"), "A_B": ("tab:orange", "--", "s"),
                 "B_B": ("tab:green", "-", "^"), "B_A": ("tab:red", "--", "D")}
        kmap = s4.groupby("condition")["stiffness"].first()
        for task in _ordered(s4sum["task"].unique(), TASK_ORDER):
            t = s4sum[s4sum["task"] == task]
            fig, ax = plt.subplots(figsize=(6.5, 4.5))
            for j, cond in enumerate(conds):
                g = t[t["condition"] == cond].sort_values("step")
                if not len(g):
                    continue
                color, ls, marker = style.get(cond, (None, "-", "o"))
                x = g["step"].to_numpy() + (j - (len(conds) - 1) / 2) * 0.06
                yerr = np.vstack([g["mean"] - g["ci_lo"], g["ci_hi"] - g["mean"]]).clip(min=0)
                ax.errorbar(x, g["mean"], yerr=yerr, color=color, ls=ls, marker=marker, capsize=3,
                            label=f"{cond} (runs on K = {_fk(kmap[cond])} N/m)")
            ax.set_xlabel("attempt (0 = babbled map, then one refinement per attempt)")
            ax.set_ylabel("RMSE (rad), mean of hip and knee")
            ax.set_title(f"{task}: adaptation to a stiffness change (mean, 95% CI)")
            ax.set_xticks(sorted(t["step"].unique()))
            ax.legend(title="condition (babbled on _ runs on)", fontsize=8, title_fontsize=8)
            ax.grid(alpha=0.3)
            paths.append(_save_fig(fig, out_dir / f"fig4_adaptation_{task}.png"))

    # Fig. 5
    loc = locomotion_summary(df) if locomotion is None else locomotion
    if len(loc):
        ks = sorted(loc["stiffness"].unique())
        xpos = {k: i for i, k in enumerate(ks)}  # by rank: K is uneven
        fig, axes = plt.subplots(1, 3, figsize=(3 * max(4.2, 0.45 * len(ks) + 2), 4.5))
        panels = (("success_rate", "(a) success rate (95% Wilson CI)", "success rate", "tab:blue"),
                  ("reward_successful", "(b) reward, successful runs (mean, 95% CI)",
                   "final chassis x (m)", "tab:green"),
                  ("energy_successful", "(c) energy, successful runs (mean, 95% CI)",
                   "energy (sum of activation² over the attempt)", "tab:orange"))
        for ax, (q, title, ylabel, color) in zip(axes, panels):
            g = loc[loc["quantity"] == q].sort_values("stiffness")
            if len(g):
                x = [xpos[k] for k in g["stiffness"]]
                yerr = np.vstack([g["mean"] - g["ci_lo"], g["ci_hi"] - g["mean"]]).clip(min=0)
                ax.errorbar(x, g["mean"], yerr=yerr, color=color, marker="o", capsize=3, ls="none")
                line = np.full(len(ks), np.nan)  # the line breaks at a K without a value
                line[x] = g["mean"].to_numpy()
                ax.plot(range(len(ks)), line, color=color, lw=1.5)
            if q == "success_rate":
                n = dict(zip(g["stiffness"], g["n"]))
                for k, m in zip(g["stiffness"], g["mean"]):
                    ax.annotate(f"{int(np.rint(m * n[k]))}/{int(n[k])}", (xpos[k], m), textcoords="offset points",
                                xytext=(4, -4), ha="left", va="top", fontsize=7)
                ax.set_ylim(-0.05, 1.12)
            else:
                blend = matplotlib.transforms.blended_transform_factory(ax.transData, ax.transAxes)
                for k in ks:
                    if k not in set(g["stiffness"]):  # marked where its point would be
                        ax.text(xpos[k], 0.5, "no successful run", transform=blend, rotation=90,
                                ha="center", va="center", fontsize=8, color="dimgrey")
                if q == "reward_successful":
                    ax.axhline(LOCOMOTION_THRESHOLD, color="grey", ls="--", lw=1,
                               label=f"success threshold ({_fk(LOCOMOTION_THRESHOLD)} m)")
                    ax.legend(fontsize=8, loc="lower right")
            ax.set_xticks(range(len(ks)), [_fk(k) for k in ks], rotation=45)
            ax.set_xlim(-0.5, len(ks) - 0.5)
            ax.set_xlabel("tendon stiffness K (N/m)")
            ax.set_ylabel(ylabel)
            ax.set_title(title, fontsize=10)
            ax.grid(alpha=0.3)
        fig.suptitle("G2P locomotion on the walk body per stiffness")
        fig.tight_layout()
        paths.append(_save_fig(fig, out_dir / "fig5_locomotion.png"))

    # Fig. 6
    pr = _ppo_runs(df)
    eps6 = _ppo_episodes(df)
    if len(pr) and eps6:
        ks = sorted(pr["stiffness"].unique())
        colors = _k_colors(ks)
        s6 = summary[(summary["experiment"] == PPO) & (summary["metric"] == "displacement")]
        if not len(s6):
            s6 = summarize(df[(df["experiment"] == PPO) & (df["metric"] == "displacement")])
        win = _ppo_smoothing(len(eps6))
        jitter = np.random.default_rng(0)  # fixed: the figure is a function of the table
        fig, axes = plt.subplots(1, 3, figsize=(3 * max(4.6, 0.45 * len(ks) + 2), 4.6))
        ax = axes[0]
        for k in ks:
            g = s6[s6["stiffness"] == k].groupby("step")[["mean", "ci_lo", "ci_hi"]].mean().sort_index()
            if not len(g):
                continue
            sm = g.rolling(win, center=True, min_periods=1).mean()
            ax.plot(sm.index, sm["mean"], color=colors[k], lw=1.6, label=f"K = {_fk(k)}")
            ax.fill_between(sm.index, sm["ci_lo"], sm["ci_hi"], color=colors[k], alpha=0.18, lw=0)
        ax.axhline(PPO_THRESHOLD, color="grey", ls="--", lw=1)
        ax.xaxis.set_major_locator(matplotlib.ticker.MaxNLocator(integer=True))
        ax.set_xlabel("episode")
        ax.set_ylabel("displacement (0.01 × episode return)")
        ax.set_title("(a) learning curve (mean over runs, 95% CI)\n"
                     + (f"moving average of {win} episodes" if win > 1 else "not smoothed"), fontsize=10)
        ax.legend(title="stiffness (N/m)", fontsize=7, title_fontsize=7, loc="lower right",
                  ncol=1 if len(ks) <= 6 else 2)
        ax.grid(alpha=0.3)

        for ax, col, sel_col, title, ylabel, empty in (
                (axes[1], "first_episode", "reached",
                 f"(b) first episode with displacement ≥ {_fk(PPO_THRESHOLD)}\n(top: runs reached / runs)",
                 "episode", f"no run reached {_fk(PPO_THRESHOLD)}"),
                (axes[2], "last", "complete", f"(c) last-episode displacement\n(episode {eps6[-1]}, complete runs)",
                 "displacement (0.01 × episode return)", "no complete run")):
            blend = matplotlib.transforms.blended_transform_factory(ax.transData, ax.transAxes)
            data = [pr.loc[(pr["stiffness"] == k) & pr[sel_col], col].to_numpy(float) for k in ks]
            pos = [i for i, d in enumerate(data) if d.size]
            if pos:
                bp = ax.boxplot([data[i] for i in pos], positions=pos, widths=0.6, patch_artist=True,
                                medianprops={"color": "black"}, showfliers=False)
                for patch, i in zip(bp["boxes"], pos):
                    patch.set_facecolor(colors[ks[i]])
                    patch.set_alpha(0.5)
                for i in pos:
                    x = i + jitter.uniform(-0.18, 0.18, data[i].size)
                    ax.scatter(x, data[i], s=10, color=colors[ks[i]], edgecolor="black", linewidth=0.4, zorder=3)
            for i, k in enumerate(ks):
                if not data[i].size:
                    ax.text(i, 0.5, empty, transform=blend, rotation=90, ha="center", va="center",
                            fontsize=8, color="dimgrey")
            if col == "first_episode":
                n_k = pr.groupby("stiffness").size()
                for i, k in enumerate(ks):
                    ax.text(i, 0.98, f"{data[i].size}/{int(n_k[k])}", transform=blend, ha="center", va="top",
                            fontsize=7)
                ax.set_ylim(0, (eps6[-1] + 1) * 1.12)
            else:
                ax.axhline(PPO_THRESHOLD, color="grey", ls="--", lw=1,
                           label=f"displacement {_fk(PPO_THRESHOLD)}")
                ax.legend(fontsize=8, loc="best")
            ax.set_xticks(range(len(ks)), [_fk(k) for k in ks], rotation=45)
            ax.set_xlim(-0.5, len(ks) - 0.5)
            ax.set_xlabel("tendon stiffness K (N/m)")
            ax.set_ylabel(ylabel)
            ax.set_title(title, fontsize=10)
            ax.grid(alpha=0.3, axis="y")
        fig.suptitle("PPO locomotion on the gantry per stiffness")
        fig.tight_layout()
        paths.append(_save_fig(fig, out_dir / "fig6_ppo.png"))
    return paths


# --------------------------------------------------------------------------------------
# Report
# --------------------------------------------------------------------------------------

def _what_was_run(df: pd.DataFrame) -> list[str]:
    lines = ["## What was run", ""]
    for exp in _ordered(df["experiment"].unique(), EXPERIMENT_ORDER):
        e = df[df["experiment"] == exp]
        runs = e["run"].nunique()
        ks = sorted(e["stiffness"].unique())
        lines.append(f"### {exp}")
        lines.append("")
        lines.append(f"- runs: {runs} (run ids {int(e['run'].min())}..{int(e['run'].max())}); "
                     f"{len(e)} values")
        lines.append(f"- stiffness values (N/m): {', '.join(_fk(k) for k in ks)}")
        conds = [c for c in _ordered(e["condition"].unique(), CONDITION_ORDER) if c]
        if conds:
            cmap = e.groupby("condition")["stiffness"].unique()
            lines.append("- conditions (first letter: babbled on, second: runs on): " + ", ".join(
                f"{c} (runs on K = {'/'.join(_fk(k) for k in sorted(cmap[c]))} N/m)" for c in conds))
        tasks = [t for t in _ordered(e["task"].unique(), TASK_ORDER) if t]
        if tasks:
            lines.append(f"- tasks: {', '.join(tasks)}")
        for m in sorted(e["metric"].unique()):
            em = e[e["metric"] == m]
            steps = sorted(em["step"].unique())
            n_cell = em.groupby(list(CELL_KEYS))["run"].nunique()
            step_txt = f"step {steps[0]}" if len(steps) == 1 else f"steps {steps[0]}..{steps[-1]}"
            lines.append(f"- metric `{m}`: {step_txt}; runs per cell {int(n_cell.min())}"
                         + ("" if n_cell.min() == n_cell.max() else f"..{int(n_cell.max())}"))
        lines.append("")
    return lines


def _locomotion_table(loc: pd.DataFrame, level: float) -> list[str]:
    """The per-K table of :func:`locomotion_summary` (``loc``)."""
    ks = sorted(loc["stiffness"].unique())
    lines = [f"G2P locomotion per K. Success rate = successful runs / runs at that K (a run whose "
             f"simulation diverged counts as not successful) with its {level:.0%} Wilson score "
             f"interval. Reward (final chassis x, m) and energy (sum of activation² over the "
             f"attempt) of the best features re-run: mean ± std [{level:.0%} bootstrap CI] over "
             f"the successful runs only (success = 1), n = their number. Exploration attempts: "
             f"mean ± std [{level:.0%} bootstrap CI] over all runs that have a value (diverged runs "
             f"have none).", ""]
    rows, none = [], []
    for k in ks:
        g = loc[loc["stiffness"] == k].set_index("quantity")
        sr, dr = g.loc["success_rate"], g.loc["diverged_rate"]
        n = int(sr["n"])
        n_succ = int(np.rint(sr["mean"] * n))
        if n_succ == 0:
            none.append(k)
        row = [_fk(k), n, n_succ, f"{_f(sr['mean'])} [{_f(sr['ci_lo'])}, {_f(sr['ci_hi'])}]"]
        for q in ("reward_successful", "energy_successful"):
            if q in g.index:
                row.append(f"{_cell(g.loc[q])} (n = {int(g.loc[q, 'n'])})")
            else:
                row.append("no successful run" if n_succ == 0 else "no value")
        row.append(_cell(g.loc["exploration_attempts"]) if "exploration_attempts" in g.index else "-")
        row.append(int(np.rint(dr["mean"] * n)))
        rows.append(row)
    lines += _md_table(["K (N/m)", "runs", "successful", f"success rate [{level:.0%} Wilson CI]",
                        "reward (m), successful runs", "energy, successful runs",
                        "exploration attempts, all runs", "diverged"], rows) + [""]
    if none:
        lines += [f"No successful run at K = {', '.join(_fk(k) for k in none)} N/m: no reward or "
                  f"energy there (left out of Fig. 5b and 5c).", ""]
    return lines


def _ppo_table(ppo: pd.DataFrame, episodes: Sequence[int], level: float) -> list[str]:
    """The per-K table of :func:`ppo_summary` (``ppo``); ``episodes`` of the table, ascending."""
    ks = sorted(ppo["stiffness"].unique())
    thr = _fk(PPO_THRESHOLD)
    n_last = _ppo_last_window(len(episodes))
    e_txt = f"episodes {episodes[0]}..{episodes[-1]}" if len(episodes) else "no episodes"
    lines = [f"PPO locomotion per K ({e_txt}). Displacement = 0.01 × episode return (0.2 × the real "
             f"50-s chassis displacement); displacement (m) = the real chassis displacement over the "
             f"episode. Runs = runs with a displacement or a diverged row; a run is complete with a "
             f"displacement at every episode of the table. Last-episode displacement, mean "
             f"displacement over the last {PPO_LAST_FRACTION:.0%} of the episodes (the last {n_last}) "
             f"and over all episodes (area under the learning curve / number of episodes): mean ± std "
             f"[{level:.0%} bootstrap CI] over the complete runs. Reached {thr}: runs whose "
             f"displacement is ≥ {thr} in some episode, with the {level:.0%} Wilson score interval "
             f"of the share. First episode with displacement ≥ {thr}: over the runs that reached it "
             f"only, the median, then mean ± std [{level:.0%} bootstrap CI]; a run that never "
             f"reaches {thr} is censored (it counts in the runs, not in the first-episode "
             f"statistics). ppo.csv also has the last-{PPO_LAST_FRACTION:.0%} mean in metres.", ""]
    rows, never = [], []
    for k in ks:
        g = ppo[ppo["stiffness"] == k].set_index("quantity")
        rr, dr = g.loc["threshold_reached_rate"], g.loc["diverged_rate"]
        n = int(rr["n"])
        n_reached = int(np.rint(rr["mean"] * n))
        n_complete = int(g.loc["last_displacement", "n"]) if "last_displacement" in g.index else 0
        if n_reached == 0:
            never.append(k)
        row = [_fk(k), n, n_complete, int(np.rint(dr["mean"] * n))]
        for q in ("last_displacement", "last_displacement_m", "last10_displacement", "auc_displacement"):
            if q in g.index:
                m = int(g.loc[q, "n"])
                row.append(_cell(g.loc[q]) + ("" if m == n_complete else f" (n = {m})"))
            else:
                row.append("no complete run" if n_complete == 0 else "no value")
        row.append(f"{n_reached}/{n} [{_f(rr['ci_lo'], 3)}, {_f(rr['ci_hi'], 3)}]")
        if "first_episode_threshold" in g.index:
            f = g.loc["first_episode_threshold"]
            row.append(f"median {_f(f['median'])}; {_cell(f)}")
        else:
            row.append(f"no run reached {thr}")
        rows.append(row)
    lines += _md_table(["K (N/m)", "runs", "complete", "diverged", "last-episode displacement",
                        "last-episode displacement (m)", f"displacement, last {n_last} episodes",
                        "displacement, all episodes", f"reached {thr} [{level:.0%} Wilson CI]",
                        f"first episode ≥ {thr}, runs that reached it"], rows) + [""]
    if never:
        lines += [f"No run reached displacement {thr} at K = {', '.join(_fk(k) for k in never)} N/m "
                  f"within {len(episodes)} episodes (censored; left out of Fig. 6b).", ""]
    return lines


def _summary_tables(summary: pd.DataFrame, locomotion: pd.DataFrame | None = None,
                    level: float = 0.95, ppo: pd.DataFrame | None = None,
                    ppo_episodes: Sequence[int] = ()) -> list[str]:
    lines = ["## Results (mean ± std [95% bootstrap CI] over runs)", ""]
    for exp in _ordered(summary["experiment"].unique(), EXPERIMENT_ORDER):
        e = summary[summary["experiment"] == exp]
        lines += [f"### {exp}", ""]
        if exp == SWEEP:
            r = e[e["metric"] == "rmse"]
            if len(r):
                joints = _ordered(r["joint"].unique(), JOINT_ORDER)
                lines += ["RMSE (rad) per stiffness and task, ignoring the first 25% of samples:", ""]
                rows = []
                for k in sorted(r["stiffness"].unique()):
                    for task in _ordered(r["task"].unique(), TASK_ORDER):
                        g = r[(r["stiffness"] == k) & (r["task"] == task)].set_index("joint")
                        if not len(g):
                            continue
                        n = int(g["n"].max())
                        rows.append([_fk(k), task, n] + [_cell(g.loc[j]) if j in g.index else "-" for j in joints])
                lines += _md_table(["K (N/m)", "task", "n"] + [f"RMSE {j}" for j in joints], rows) + [""]
            mse = e[e["metric"].isin(["train_mse", "val_mse"])]
            if len(mse):
                cols = []
                for m in ("train_mse", "val_mse"):
                    steps = sorted(mse[mse["metric"] == m]["step"].unique())
                    cols += [(m, s) for s in dict.fromkeys([steps[0], steps[-1]])] if steps else []
                lines += ["Map MSE at the first and last epoch:", ""]
                rows = []
                for k in sorted(mse["stiffness"].unique()):
                    g = mse[mse["stiffness"] == k]
                    row = [_fk(k), int(g["n"].max())]
                    for m, s in cols:
                        c = g[(g["metric"] == m) & (g["step"] == s)]
                        row.append(_cell(c.iloc[0]) if len(c) else "-")
                    rows.append(row)
                lines += _md_table(["K (N/m)", "n"] + [f"{m} epoch {s}" for m, s in cols], rows) + [""]
            other = e[~e["metric"].isin(["rmse", "train_mse", "val_mse"])]
        elif exp == ADAPTATION:
            r = e[e["metric"] == "rmse"]
            if len(r):
                steps = sorted(r["step"].unique())
                lines += ["RMSE (rad) per condition and attempt (the stiffness column is the one the "
                          "map runs on):", ""]
                for task in _ordered(r["task"].unique(), TASK_ORDER):
                    for joint in _ordered(r[r["task"] == task]["joint"].unique(), JOINT_ORDER):
                        rows = []
                        for cond in _ordered(r["condition"].unique(), CONDITION_ORDER):
                            g = r[(r["task"] == task) & (r["joint"] == joint) & (r["condition"] == cond)]
                            if not len(g):
                                continue
                            g = g.set_index("step")
                            ks = "/".join(_fk(k) for k in sorted(g["stiffness"].unique()))
                            rows.append([cond, ks, int(g["n"].max())]
                                        + [_cell(g.loc[s]) if s in g.index else "-" for s in steps])
                        lines += [f"{task}, joint {joint}:", ""]
                        lines += _md_table(["condition", "runs on K (N/m)", "n"]
                                           + [f"attempt {s}" for s in steps], rows) + [""]
            other = e[e["metric"] != "rmse"]
        elif exp == LOCOMOTION and locomotion is not None and len(locomotion):
            lines += _locomotion_table(locomotion, level)
            other = e[~e["metric"].isin(LOCOMOTION_METRICS)]
        elif exp == PPO and ppo is not None and len(ppo):
            lines += _ppo_table(ppo, ppo_episodes, level)
            other = e[~e["metric"].isin(PPO_METRICS)]
        else:
            other = e
        if len(other):
            rows = [[r_.condition or "-", _fk(r_.stiffness), r_.task or "-", r_.joint or "-", r_.metric,
                     int(r_.step), int(r_.n), _cell(r_._asdict())] for r_ in other.itertuples(index=False)]
            lines += _md_table(["condition", "K (N/m)", "task", "joint", "metric", "step", "n", "value"],
                               rows) + [""]
    return lines


def _comparison_tables(comp: pd.DataFrame) -> list[str]:
    lines = ["## Paired comparisons (RMSE of the joint mean, paired by run)", "",
             "Difference = a - b (negative: a has the lower error); 95% percentile bootstrap CI of "
             "the mean difference; two-sided Wilcoxon signed-rank p.", ""]
    if not len(comp):
        return lines + ["No comparisons: the table has no run-paired RMSE values.", ""]
    for exp in _ordered(comp["experiment"].unique(), EXPERIMENT_ORDER):
        c = comp[comp["experiment"] == exp]
        lines += [f"### {exp}", ""]
        if exp == SWEEP:
            for task in _ordered(c["task"].unique(), TASK_ORDER):
                for ref in c[c["task"] == task]["b"].unique():
                    g = c[(c["task"] == task) & (c["b"] == ref)]
                    lines += [f"{task}: each K against {ref.replace('K=', 'K = ')} N/m", ""]
                    rows = [[x.a, x.n, _f(x.mean_a), _f(x.mean_b), _f(x.mean_diff),
                             f"[{_f(x.ci_lo)}, {_f(x.ci_hi)}]", _fp(x.p_wilcoxon), x.note or ""]
                            for x in g.itertuples(index=False)]
                    lines += _md_table(["a", "n", "mean a", f"mean b ({ref})", "a - b", "95% CI",
                                        "Wilcoxon p", "note"], rows) + [""]
        else:
            for task in _ordered(c["task"].unique(), TASK_ORDER):
                g = c[c["task"] == task]
                lines += [f"{task}: changed vs unchanged stiffness, per attempt", ""]
                rows = [[int(x.step), f"{x.a} vs {x.b}", x.n, _f(x.mean_a), _f(x.mean_b), _f(x.mean_diff),
                         f"[{_f(x.ci_lo)}, {_f(x.ci_hi)}]", _fp(x.p_wilcoxon), x.note or ""]
                        for x in g.itertuples(index=False)]
                lines += _md_table(["attempt", "a vs b", "n", "mean a", "mean b", "a - b", "95% CI",
                                    "Wilcoxon p", "note"], rows) + [""]
    return lines


def _claims_section(claims: list[Claim]) -> list[str]:
    lines = ["## Claims of the paper", ""]
    if not claims:
        return lines + ["No claim concerns the experiments in this table.", ""]
    lines += ["Verdicts follow the rules stated with each claim; a check marked *supplementary* is "
              "reported but does not enter the verdict.", ""]
    for cl in claims:
        v = cl.verdict
        tail = ""
        if v == NOT_TESTABLE:
            tail = ": " + "; ".join(f"{c.name}: {c.reason}" for c in cl.untested)
        elif cl.untested:
            tail = " (" + "; ".join(f"part {c.name} not testable: {c.reason}" for c in cl.untested) + ")"
        lines += [f"### Claim {cl.id} ({cl.figure}): **{v}**{tail}", "", f"> {cl.statement}", ""]
        for c in cl.checks:
            sup = " *(supplementary)*" if not c.decisive else ""
            verdict = c.verdict if c.verdict != NOT_TESTABLE else f"not testable: {c.reason}"
            lines += [f"**{c.name}**{sup}: {c.statement} **{verdict}**", "", f"- Rule: {c.rule}"]
            lines += [f"- {e}" for e in c.evidence]
            lines.append("")
    return lines


def _ppo_caption(ppo: pd.DataFrame, episodes: Sequence[int], level: float) -> str:
    """Caption of ``fig6_ppo.png``."""
    thr = _fk(PPO_THRESHOLD)
    win = _ppo_smoothing(len(episodes))
    never = sorted(ppo.loc[(ppo["quantity"] == "threshold_reached_rate") & (ppo["mean"] == 0), "stiffness"])
    return (f"Fig. 6: PPO locomotion per K: (a) learning curve, displacement (0.01 × episode return) per "
            f"episode, mean over the runs with that episode and its {level:.0%} bootstrap CI band"
            + (f", both smoothed by a centred moving average over {win} episodes" if win > 1 else ", not smoothed")
            + f"; (b) first episode with displacement ≥ {thr}, box plot and points over the runs that "
            f"reached it, with reached / runs per K; (c) last-episode displacement over the complete runs"
            + (f"; no run reached {thr} at K = {', '.join(_fk(k) for k in never)} N/m" if never else ""))


def write_report(results: pd.DataFrame, out_dir: str | os.PathLike, title: str | None = None,
                 n_boot: int = 2000, level: float = 0.95, seed: int = 0) -> list[Path]:
    """Write ``report.md``, ``summary.csv``, ``comparisons.csv`` and the figures into ``out_dir``.

    With locomotion rows, also ``locomotion.csv`` (:func:`locomotion_summary`); with PPO
    rows, also ``ppo.csv`` (:func:`ppo_summary`) and a per-K PPO table (last-episode and
    last-10% displacement, area under the learning curve, the first episode reaching
    displacement 9 with the censored runs counted).
    ``report.md`` has: what was run (experiments, runs, stiffness values, conditions),
    tables of mean ± std [95% CI] per stiffness/condition, task and metric (for
    locomotion: success rate with Wilson CI, reward and energy over successful runs), the paired
    comparisons, the claims with verdicts and rules, and relative links to the figures.
    Every file is written to a temporary name in ``out_dir`` and moved into place with
    ``os.replace``; ``report.md`` is written last, so a complete report.md means the
    figures it links are there. Raises ``ValueError`` (naming the columns, metrics and
    rows) for missing columns or NaN/inf values. Returns the paths written.
    """
    df = validate_results(results)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    summary = summarize(df, n_boot=n_boot, level=level, seed=seed)
    comp = paired_comparisons(df, n_boot=n_boot, level=level, seed=seed)
    loc = locomotion_summary(df, n_boot=n_boot, level=level, seed=seed)
    ppo = ppo_summary(df, n_boot=n_boot, level=level, seed=seed)
    ppo_eps = _ppo_episodes(df)
    claims = evaluate_claims(df, n_boot=n_boot, level=level, seed=seed)
    figs = make_figures(df, out_dir, summary=summary, locomotion=loc)

    written: list[Path] = []
    tables = [("summary.csv", summary), ("comparisons.csv", comp)]
    if len(loc):
        tables.append(("locomotion.csv", loc))
    if len(ppo):
        tables.append(("ppo.csv", ppo))
    for name, table in tables:
        path = out_dir / name
        write_atomic(path, table.to_csv(index=False).encode())
        written.append(path)
    written += figs

    lines = [f"# {title or 'Results: tendon stiffness and learning'}", ""]
    lines += [f"Generated by `tendon_rl.report` from {len(df)} values; statistics over runs, "
              f"{level:.0%} percentile bootstrap CIs ({n_boot} resamples, seed {seed}); "
              f"std with ddof = 1 (0 for a single run).", ""]
    lines += _what_was_run(df)
    lines += _summary_tables(summary, locomotion=loc, level=level, ppo=ppo, ppo_episodes=ppo_eps)
    lines += _comparison_tables(comp)
    lines += _claims_section(claims)
    lines += ["## Figures", ""]
    no_success = sorted(loc.loc[(loc["quantity"] == "success_rate") & (loc["mean"] == 0), "stiffness"])
    captions = {
        "fig2_training_mse.png": "Fig. 2: training MSE of the inverse map per epoch, per K (mean, 95% CI)",
        "fig3_rmse.png": "Fig. 3: RMSE (joint mean) per K, box plots over runs, one panel per task",
        "fig5_locomotion.png": f"Fig. 5: G2P locomotion per K: (a) success rate ({level:.0%} Wilson CI), "
                               f"(b) reward and (c) energy, mean over the successful runs ({level:.0%} "
                               f"bootstrap CI)"
                               + (f"; no successful run at K = {', '.join(_fk(k) for k in no_success)} N/m, "
                                  "left out of (b) and (c)" if no_success else ""),
        "fig6_ppo.png": _ppo_caption(ppo, ppo_eps, level),
    }
    if not figs:
        lines.append("No figure: the table holds none of the experiments plotted here.")
    for p in figs:
        cap = captions.get(p.name, f"Fig. 4: adaptation, {p.stem.removeprefix('fig4_adaptation_')} "
                                   "task: RMSE (joint mean) per attempt and condition (mean, 95% CI)")
        lines += [f"![{cap}]({p.name})", "", f"*{cap}* ([{p.name}]({p.name}))", ""]
    extra = [f"[{n}]({n})" for n, t in (("locomotion.csv", loc), ("ppo.csv", ppo)) if len(t)]
    lines += ["Full tables: " + ", ".join(["[summary.csv](summary.csv)", "[comparisons.csv](comparisons.csv)"]
                                          + extra) + ".", ""]
    text = "\n".join(lines)
    if re.search(r"\b(nan|inf)\b", text, flags=re.IGNORECASE):  # a bug: inputs are validated
        raise RuntimeError("the report would contain NaN/inf; this is a bug in tendon_rl.report")
    report = out_dir / "report.md"
    write_atomic(report, text.encode("utf-8"))
    return written + [report]


def main(argv: Sequence[str] | None = None) -> None:
    """``python -m tendon_rl.report results.csv OUT_DIR [--title T]``: write the report."""
    ap = argparse.ArgumentParser(prog="python -m tendon_rl.report", description=main.__doc__)
    ap.add_argument("results", type=Path, help="results.csv (tidy table)")
    ap.add_argument("out_dir", type=Path, help="directory for report.md and the figures")
    ap.add_argument("--title", default=None)
    args = ap.parse_args(argv)
    os.environ.setdefault("MPLBACKEND", "Agg")
    try:
        written = write_report(read_results(args.results), args.out_dir, title=args.title)
    except (OSError, ValueError) as e:  # a damaged table or an unwritable out: one line, nothing half-written
        print(f"python -m tendon_rl.report: error: {args.results}: {e}", file=sys.stderr)
        raise SystemExit(2) from None
    for p in written:
        print(p)


if __name__ == "__main__":
    main()
