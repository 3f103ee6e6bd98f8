"""Gather a sweep's runs into one table and report: ``python -m tendon_rl.gather DIR [--out OUT]``.

Finds every run directory under ``DIR`` (however its runs were launched: one by one, a
joblib or a Ray sweep, on one machine or several sharing ``DIR``) and writes into ``OUT``
(default ``DIR``):

* ``results.csv``: one value per row, the columns of ``tendon_rl.reproduce``
  (:data:`COLUMNS`): ``experiment`` = ``train_<algo>``; ``condition`` = the config fields
  that differ between the runs of that algorithm other than stiffness, seed and task
  (``"steps=20,algo.p_jump=0.01"``; "" when none do), after ``K=1000/2000/4000`` for a run
  with one stiffness per tendon (whose ``stiffness`` is then their mean); ``run`` = seed; ``step`` = 0 for a

  scalar, the 1-based index in a curve (a list: per episode, per epoch); ``joint`` = the
  key of a ``{"hip", "knee", "mean"}`` dict ("" otherwise; a nested dict's outer keys
  join the metric name, ``metric.key``). Booleans are 1.0 / 0.0; ``timing`` (machine
  speed, not a result), ids, None and anything not a finite number are left out.
* ``summary.csv``: n, mean, std, 95 % bootstrap CI per cell (:func:`tendon_rl.report.summarize`).
* ``report.md``: per algorithm, condition, task and metric, mean ± std [95 % CI] over the
  runs at each stiffness (a curve by its first and last value, its every step in
  summary.csv), the run directories that are incomplete (listed, never counted), and the
  figures: ``<experiment>_vs_stiffness.png`` (each scalar metric vs K with its CI) and
  ``<experiment>_curves.png`` (mean curve per K with its CI band) where there are curves.

A run directory is one holding ``metrics.json``, ``config.yaml`` or ``.hydra/``; it is
complete when its ``metrics.json`` is a whole train record (written last and atomically
by ``tendon_rl.train``). The same run found twice (equal ``config_hash``) counts once.
Every file is written to a temporary name and moved into place; no NaN reaches a file.
A ``DIR`` without a complete run is an error (exit code 2).
"""

from __future__ import annotations

import argparse
import io
import json
import math
import os
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import yaml

from tendon_rl import report as rp
from tendon_rl.commands import RENAMED
from tendon_rl import identity
from tendon_rl.config import NOT_IDENTITY
from tendon_rl.errors import ConfigError, one_line_errors
from tendon_rl.files import write_atomic

#: The columns of results.csv, as ``tendon_rl.reproduce`` writes them.
COLUMNS = list(rp.REQUIRED_COLUMNS)
#: Record fields that say which run it is, or how fast the machine was: not results.
NOT_METRICS = ("algo", "task", "stiffness", "seed", "num_envs", "run_id", "config_hash", "timing")
#: Config fields that are columns already, or say where a run goes / how it is watched.
NOT_CONDITION = ("stiffness", "seed", "task", *NOT_IDENTITY)
#: Most panels in one figure.
MAX_PANELS = 16


class GatherError(ConfigError):
    """Nothing to gather: the message names the directory."""


def _current_names(config: dict) -> dict:
    """A flattened config.yaml with renamed groups under their new names (``algo.locomotion.steps``
    recorded before the rename is ``algo.walk_search.steps``), so old and new runs of one condition pair."""
    old_to_new = {f"algo.{old}.": f"algo.{new}." for new, old in RENAMED.items()}
    return {next((new + k[len(old):] for old, new in old_to_new.items() if k.startswith(old)), k): v
            for k, v in config.items()}


@dataclass
class Run:
    path: Path
    record: dict
    config: dict  # flattened config.yaml ({} if there is none)


def _flatten(d: Any, prefix: str = "") -> dict:
    if not isinstance(d, dict):
        return {prefix: d} if prefix else {}
    out = {}
    for k, v in d.items():
        out.update(_flatten(v, f"{prefix}.{k}" if prefix else str(k)))
    return out


def _number(x) -> float | None:
    """``x`` as a finite float, or None (None, text, NaN, inf, lists...)."""
    if isinstance(x, bool):
        return float(x)
    if isinstance(x, (int, float)):
        try:
            return float(x) if math.isfinite(x) else None
        except OverflowError:  # an int too large for a float
            return None
    return None


def _stiffness(k) -> tuple[float, str] | None:
    """A record's stiffness as its rows hold it: (K, "") for a number; for one per tendon,
    their mean and the condition ``K=1000/2000/4000`` (values %g); None if it is neither."""
    if isinstance(k, list) and k and all(_number(v) is not None and not isinstance(v, bool) for v in k):
        return float(np.mean(k)), "K=" + "/".join(f"{float(v):g}" for v in k)
    x = _number(k)
    return None if x is None or isinstance(k, bool) else (x, "")


def _is_record(r) -> bool:
    return (isinstance(r, dict) and isinstance(r.get("algo"), str) and isinstance(r.get("config_hash"), str)
            and _stiffness(r.get("stiffness")) is not None and isinstance(r.get("seed"), int)
            and not isinstance(r.get("seed"), bool))


def find_runs(root: Path) -> tuple[list[Run], list[tuple[Path, str]], list[tuple[Path, Path]]]:
    """Under ``root``: the complete runs, the incomplete run directories (with why) and the
    duplicates (a directory holding the same run as another, which is counted)."""
    root = Path(root)
    dirs = set()
    for dirpath, dirnames, filenames in os.walk(root):
        dirnames[:] = sorted(d for d in dirnames if not d.startswith("."))
        if "metrics.json" in filenames or "config.yaml" in filenames or os.path.isdir(os.path.join(dirpath, ".hydra")):
            dirs.add(Path(dirpath))
    runs, incomplete, duplicates, seen = [], [], [], {}
    for d in sorted(dirs):
        path = d / identity.RUN_RECORD
        if not path.exists():
            incomplete.append((d, "no metrics.json (not run yet, running, failed or interrupted)"))
            continue
        try:
            record = identity.read(path)
        except (OSError, ValueError) as e:
            incomplete.append((d, f"metrics.json is unreadable ({e})"))
            continue
        if not _is_record(record):
            incomplete.append((d, "metrics.json is not a record of tendon_rl.train"))
            continue
        if record["config_hash"] in seen:
            duplicates.append((d, seen[record["config_hash"]]))
            continue
        seen[record["config_hash"]] = d
        config = {}
        if (d / "config.yaml").exists():
            try:
                config = _current_names(_flatten(yaml.safe_load((d / "config.yaml").read_text()) or {}))
            except (OSError, yaml.YAMLError):
                config = {}
        runs.append(Run(d, record, config))
    return runs, incomplete, duplicates


def _rel(p: Path, root: Path) -> str:
    try:
        return str(p.relative_to(root)) or "."
    except ValueError:
        return str(p)


def _conditions(runs: Sequence[Run]) -> list[str]:
    """Per run: the config fields that differ between runs of the same algorithm."""
    def fields(run):
        c = {k: v for k, v in run.config.items() if k.split(".")[0] not in NOT_CONDITION}
        if not c:  # no config.yaml: what the record says of the config
            c = {"num_envs": run.record.get("num_envs")}
        return c

    by_algo: dict[str, list[int]] = {}
    for i, run in enumerate(runs):
        by_algo.setdefault(run.record["algo"], []).append(i)
    conds = [""] * len(runs)
    for idx in by_algo.values():
        cfgs = [fields(runs[i]) for i in idx]
        keys = sorted(set().union(*cfgs))
        varying = [k for k in keys if len({json.dumps(c.get(k), sort_keys=True, default=str) for c in cfgs}) > 1]
        for i, c in zip(idx, cfgs):
            conds[i] = ",".join(f"{k}={_text(c.get(k, '-'))}" for k in varying)
    return conds


def _text(v) -> str:
    if isinstance(v, float) and v.is_integer():
        return str(int(v))
    return "null" if v is None else str(v)


def _rows(metric: str, value):
    """(metric, step, joint, value) of one record field; what is not a finite number is left out."""
    def curve(joint, values):
        for i, v in enumerate(values):
            x = _number(v)
            if x is not None:
                yield metric, i + 1, joint, x

    x = _number(value)
    if x is not None:
        yield metric, 0, "", x
    elif isinstance(value, list):
        yield from curve("", value)
    elif isinstance(value, dict):
        for k, v in value.items():
            x = _number(v)
            if isinstance(v, dict):
                yield from _rows(f"{metric}.{k}", v)
            elif x is not None:
                yield metric, 0, str(k), x
            elif isinstance(v, list):
                yield from curve(str(k), v)


def results_table(runs: Sequence[Run]) -> pd.DataFrame:
    """The tidy table (:data:`COLUMNS`) of ``runs``, validated, sorted."""
    rows = []
    for run, cond in zip(runs, _conditions(runs)):
        r = run.record
        k, per_tendon = _stiffness(r["stiffness"])
        cond = ",".join(c for c in (per_tendon, cond) if c)
        base = (f"train_{r['algo']}", cond, k, int(r["seed"]), str(r.get("task") or ""))

        for key, value in r.items():
            if key not in NOT_METRICS:
                for metric, step, joint, x in _rows(key, value):
                    rows.append((*base, step, joint, metric, x))
    df = pd.DataFrame(rows, columns=COLUMNS)
    if not len(df):
        return df
    df = rp.validate_results(df)
    return df.sort_values(["experiment", "condition", "task", "metric", "joint", "stiffness", "run", "step"],
                          kind="stable").reset_index(drop=True)


# --------------------------------------------------------------------------------------
# Report
# --------------------------------------------------------------------------------------

def _curve_ends(df: pd.DataFrame) -> pd.DataFrame:
    """Per run and curve (a metric with steps >= 1): its first and last value, at step 0."""
    c = df[df["step"] >= 1]
    if not len(c):
        return c
    keys = ["experiment", "condition", "stiffness", "run", "task", "joint", "metric"]
    c = c.sort_values("step")
    parts = []
    for which, pick in (("first", "first"), ("last", "last")):
        g = c.groupby(keys, sort=False).agg(value=("value", pick), step=("step", pick)).reset_index()
        g["metric"] = g["metric"] + f" ({which})"
        g["step"] = 0
        parts.append(g)
    return pd.concat(parts, ignore_index=True)[COLUMNS]


def _label(metric: str, joint: str) -> str:
    return f"{metric} [{joint}]" if joint else metric


def _figures(df: pd.DataFrame, summary: pd.DataFrame, out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    paths = []
    for exp in sorted(summary["experiment"].unique()):
        s = summary[summary["experiment"] == exp]
        ks = sorted(s["stiffness"].unique())
        pos = {k: i for i, k in enumerate(ks)}
        lines = sorted({(t, c) for t, c in zip(s["task"], s["condition"])})
        # Scalars vs stiffness (K on a categorical axis: sweeps are uneven)
        sc = s[s["step"] == 0]
        panels = sorted({(m, j) for m, j in zip(sc["metric"], sc["joint"])})[:MAX_PANELS]
        if panels:
            ncol = min(4, len(panels))
            nrow = math.ceil(len(panels) / ncol)
            fig, axes = plt.subplots(nrow, ncol, figsize=(3.6 * ncol, 2.9 * nrow), squeeze=False)
            for ax, (m, j) in zip(axes.flat, panels):
                for li, (task, cond) in enumerate(lines):
                    g = sc[(sc["metric"] == m) & (sc["joint"] == j) & (sc["task"] == task)
                           & (sc["condition"] == cond)].sort_values("stiffness")
                    if not len(g):
                        continue
                    x = np.array([pos[k] for k in g["stiffness"]]) + 0.08 * (li - (len(lines) - 1) / 2)
                    err = np.vstack([g["mean"] - g["ci_lo"], g["ci_hi"] - g["mean"]]).clip(min=0)
                    ax.errorbar(x, g["mean"], yerr=err, marker="o", ms=4, capsize=3, lw=1.2,
                                label=", ".join(p for p in (task, cond) if p) or None)
                ax.set_xticks(range(len(ks)), [rp.fk(k) for k in ks], rotation=45 if len(ks) > 5 else 0)
                ax.set_title(_label(m, j), fontsize=9)
                ax.set_xlabel("K (N/m)", fontsize=8)
                ax.grid(alpha=0.3)
            for ax in list(axes.flat)[len(panels):]:
                ax.set_visible(False)
            handles, labels = axes.flat[0].get_legend_handles_labels()
            if len(lines) > 1 and handles:
                fig.legend(handles, labels, loc="lower center", ncol=min(len(labels), 3), fontsize=8,
                           bbox_to_anchor=(0.5, -0.02 - 0.03 * math.ceil(len(labels) / 3)))
            fig.suptitle(f"{exp}: mean over runs and 95% bootstrap CI per stiffness")
            fig.tight_layout()
            paths.append(rp.save_fig(fig, out / f"{exp}_vs_stiffness.png"))
        # Curves: a panel per curve (and task and condition), one line per K
        cu = s[s["step"] >= 1]
        curves = sorted(set(zip(cu["metric"], cu["joint"], cu["task"], cu["condition"])))[:MAX_PANELS]
        if curves:
            ncol = min(3, len(curves))
            nrow = math.ceil(len(curves) / ncol)
            fig, axes = plt.subplots(nrow, ncol, figsize=(4.5 * ncol, 3.2 * nrow), squeeze=False)
            colors = rp.k_colors(ks)
            for ax, (m, j, task, cond) in zip(axes.flat, curves):
                g0 = cu[(cu["metric"] == m) & (cu["joint"] == j) & (cu["task"] == task) & (cu["condition"] == cond)]
                for k in ks:
                    g = g0[g0["stiffness"] == k].sort_values("step")
                    if len(g):
                        ax.plot(g["step"], g["mean"], color=colors[k], lw=1.4, label=f"K = {rp.fk(k)}")
                        ax.fill_between(g["step"], g["ci_lo"], g["ci_hi"], color=colors[k], alpha=0.2, lw=0)
                ax.set_title(_label(m, j) + "".join(f", {p}" for p in (task, cond) if p), fontsize=9)
                ax.set_xlabel("step (episode, epoch...)", fontsize=8)
                ax.xaxis.set_major_locator(matplotlib.ticker.MaxNLocator(integer=True))
                ax.grid(alpha=0.3)
            for ax in list(axes.flat)[len(curves):]:
                ax.set_visible(False)
            axes.flat[0].legend(fontsize=7, title="stiffness (N/m)", title_fontsize=7)
            fig.suptitle(f"{exp}: mean curve over runs and 95% bootstrap CI band per stiffness")
            fig.tight_layout()
            paths.append(rp.save_fig(fig, out / f"{exp}_curves.png"))
    return paths


def write_report(df: pd.DataFrame, runs: Sequence[Run], incomplete: Sequence[tuple[Path, str]], root: Path,
                 out: Path, duplicates: Sequence[tuple[Path, Path]] = (), n_boot: int = 2000, level: float = 0.95,
                 seed: int = 0) -> list[Path]:
    """``summary.csv``, the figures and ``report.md`` (last) into ``out``; returns their paths."""
    summary = rp.summarize(df, n_boot=n_boot, level=level, seed=seed)
    written = [out / "summary.csv"]
    write_atomic(written[0], summary.to_csv(index=False).encode())
    figs = _figures(df, summary, out)
    written += figs
    ends = _curve_ends(df)
    table = pd.concat([df[df["step"] == 0], ends], ignore_index=True) if len(ends) else df[df["step"] == 0]
    cells = rp.summarize(table, n_boot=n_boot, level=level, seed=seed) if len(table) else summary.iloc[:0]

    lines = [f"# Sweep results: {root}", "",
             (f"Gathered by `tendon_rl.gather` from {len(runs)} complete run(s) ({len(df)} values in "
              f"[results.csv](results.csv)); mean ± std [{level:.0%} percentile bootstrap CI, {n_boot} "
              f"resamples, seed {seed}] over runs (seeds), std with ddof = 1 (0 for a single run)."), ""]
    lines += ["## What was run", ""]
    for exp in sorted(df["experiment"].unique()):
        e = df[df["experiment"] == exp]
        lines += [f"- `{exp}`: {e['run'].nunique()} seed(s) ({', '.join(str(s) for s in sorted(e['run'].unique()))}), "
                  f"K = {', '.join(rp.fk(k) for k in sorted(e['stiffness'].unique()))} N/m, "
                  f"task(s) {', '.join(sorted(e['task'].unique()))}"
                  + (f", conditions: {'; '.join(f'`{c}`' for c in sorted(e['condition'].unique()))}"
                     if (e["condition"] != "").any() else "")]
    lines += [""]
    lines += ["## Incomplete runs (not counted)", ""]
    if incomplete:
        lines += rp.md_table(["run directory", "why"], [[f"`{_rel(p, root)}`", why] for p, why in incomplete])
    else:
        lines += ["None: every run directory found has a complete metrics.json."]
    lines += [""]
    if duplicates:
        lines += ["## The same run twice (counted once)", ""]
        lines += rp.md_table(["run directory", "the same run as (counted)"],
                              [[f"`{_rel(p, root)}`", f"`{_rel(q, root)}`"] for p, q in duplicates]) + [""]
    lines += [f"## Results (mean ± std [{level:.0%} bootstrap CI] over runs, per stiffness)", ""]
    if (df["step"] >= 1).any():
        lines += [("A curve (a list: per episode, epoch...) is shown by each run's first and last value; "
                   "its every step is in [summary.csv](summary.csv)."), ""]
    for exp in sorted(cells["experiment"].unique()):
        e = cells[cells["experiment"] == exp]
        for cond in sorted(e["condition"].unique()):
            for task in sorted(e[e["condition"] == cond]["task"].unique()):
                g = e[(e["condition"] == cond) & (e["task"] == task)]
                head = f"### {exp}, task {task}" + (f", `{cond}`" if cond else "")
                rows = [[r.metric, r.joint or "-", rp.fk(r.stiffness), int(r.n), rp.cell(r._asdict())]
                        for r in g.sort_values(["metric", "joint", "stiffness"]).itertuples(index=False)]
                lines += [head, ""] + rp.md_table(["metric", "joint", "K (N/m)", "n", "value"], rows) + [""]
    lines += ["## Figures", ""]
    for p in figs:
        what = ("each scalar metric against stiffness: mean over runs with its 95% bootstrap CI"
                if p.stem.endswith("_vs_stiffness") else
                "each curve's mean over runs per stiffness with its 95% bootstrap CI band")
        lines += [f"![{p.stem}]({p.name})", "", f"*{p.name}: {what}*", ""]
    if not figs:
        lines += ["No figure: no numeric metric.", ""]
    text = "\n".join(lines)
    report = out / "report.md"
    write_atomic(report, text.encode("utf-8"))
    return written + [report]


@dataclass
class Gathered:
    paths: list[Path]  # written, report.md last
    runs: list[Run]
    incomplete: list[tuple[Path, str]]
    duplicates: list[tuple[Path, Path]]


def gather(root: str | os.PathLike, out: str | os.PathLike | None = None) -> Gathered:
    """Write ``results.csv``, ``summary.csv``, figures and ``report.md`` of the runs under
    ``root`` into ``out`` (default ``root``).

    Raises :class:`GatherError` if ``root`` holds no complete run."""
    root = Path(root)
    if not root.is_dir():
        raise GatherError(f"{root} is not a directory")
    runs, incomplete, duplicates = find_runs(root)
    if not runs:
        why = f" ({len(incomplete)} incomplete run directories)" if incomplete else ""
        raise GatherError(f"no complete run (a metrics.json of tendon_rl.train) under {root}{why}")
    try:
        df = results_table(runs)
    except ValueError as e:  # two runs that nothing in their records or configs tells apart
        raise GatherError(f"the runs under {root} do not make one table: {e}") from None
    if not len(df):
        raise GatherError(f"the runs under {root} have no numeric metric")
    out = Path(out) if out is not None else root
    out.mkdir(parents=True, exist_ok=True)
    path = out / "results.csv"
    buf = io.StringIO()
    df.to_csv(buf, index=False)
    write_atomic(path, buf.getvalue().encode())
    return Gathered([path] + write_report(df, runs, incomplete, root, out, duplicates), runs, incomplete, duplicates)


def main(argv: Sequence[str] | None = None) -> None:
    ap = argparse.ArgumentParser(prog="python -m tendon_rl.gather",
                                 description="Gather the runs under DIR into results.csv and report.md.")
    ap.add_argument("dir", type=Path, help="a sweep's out directory (searched recursively for metrics.json)")
    ap.add_argument("--out", type=Path, default=None, help="where to write (default: DIR)")
    args = ap.parse_args(argv)
    with one_line_errors("tendon_rl.gather", "files are written whole, so none is half-written",
                         args.out or args.dir):
        g = gather(args.dir, args.out)
    print(f"tendon_rl.gather: {len(g.runs)} complete runs"
          + (f" ({len(g.incomplete)} incomplete run directories, listed in the report)" if g.incomplete else "")
          + f" -> {g.paths[0]}, {g.paths[-1]}")


if __name__ == "__main__":
    main()
