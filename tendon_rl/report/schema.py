"""The results table: its columns, and the checks a table passes before anything is computed.

This is the one list of result columns; ``reproduce`` and ``gather`` write their tables
with it. One value per row::

    experiment, condition, stiffness, run, task, step, joint, metric, value

Runs are paired: run *i* used the same random streams at every stiffness and in every
condition, so comparisons between stiffness values (or conditions) are made run by run.
What each experiment writes is described in its module of this package.
"""

from __future__ import annotations

import os
from typing import Iterable

import numpy as np
import pandas as pd

REQUIRED_COLUMNS: tuple[str, ...] = (
    "experiment", "condition", "stiffness", "run", "task", "step", "joint", "metric", "value",
)
STRING_COLUMNS: tuple[str, ...] = ("experiment", "condition", "task", "joint", "metric")
INT_COLUMNS: tuple[str, ...] = ("run", "step")
FLOAT_COLUMNS: tuple[str, ...] = ("stiffness", "value")
#: The cell of :func:`tendon_rl.report.summarize`: everything but ``run`` and ``value``.
CELL_KEYS: tuple[str, ...] = ("experiment", "condition", "stiffness", "task", "joint", "metric", "step")
#: What identifies one row; a table may hold each key once.
ROW_KEYS: tuple[str, ...] = CELL_KEYS + ("run",)


def rows_text(index: Iterable, limit: int = 8) -> str:
    """Row numbers for a message: the first ``limit``, then how many in all."""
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
                f"{rows_text(out.index[bad])}; empty fields must be the empty string \"\" "
                f"(read CSVs with read_results, or pandas.read_csv(..., keep_default_na=False))")
        out[col] = out[col].astype(str)

    for col in FLOAT_COLUMNS + INT_COLUMNS:
        raw = out[col]
        num = pd.to_numeric(raw, errors="coerce")
        not_number = num.isna() & ~_is_nan_like(raw)
        if not_number.any():
            raise ValueError(
                f"column {col!r} has value(s) that are not numbers at row(s) "
                f"{rows_text(out.index[not_number])}: "
                f"{sorted(set(map(str, raw[not_number])))[:5]}")
        arr = num.to_numpy(dtype=float)
        bad = ~np.isfinite(arr)
        if bad.any():
            metrics = sorted(set(map(str, metric_text[bad])))
            raise ValueError(
                f"column {col!r} has {int(bad.sum())} NaN/inf/missing value(s) "
                f"(metric(s): {', '.join(metrics)}; row(s): {rows_text(out.index[bad])})")
        if col in INT_COLUMNS:
            frac = arr != np.round(arr)
            if frac.any():
                raise ValueError(
                    f"column {col!r} must hold integers; row(s) {rows_text(out.index[frac])} do not")
            out[col] = arr.astype(np.int64)
        else:
            out[col] = arr.astype(np.float64)

    dup = out.duplicated(list(ROW_KEYS), keep=False)
    if dup.any():
        raise ValueError(
            f"{int(dup.sum())} rows repeat the key ({', '.join(ROW_KEYS)}) at row(s) "
            f"{rows_text(out.index[dup])}; each value must appear once")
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


def rmse_mean_joint(df: pd.DataFrame, experiment: str) -> pd.DataFrame:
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
