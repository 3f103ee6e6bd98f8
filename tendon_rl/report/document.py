"""The report of a results table: ``report.md``, its tables and figures, from every
registered experiment's parts (:mod:`tendon_rl.report.registry`)."""

from __future__ import annotations

import os
import re
from collections.abc import Mapping
from pathlib import Path

import pandas as pd

from tendon_rl.files import write_atomic
from tendon_rl.report.claims import Claim, claims_section
from tendon_rl.report.experiment import COMPARISON_COLUMNS, Context, ExperimentReport, Figure
from tendon_rl.report.fmt import TASK_ORDER, cell, fk, md_table, ordered
from tendon_rl.report.registry import REPORTS
from tendon_rl.report.schema import CELL_KEYS, validate_results

_BY_NAME = {r.name: r for r in REPORTS}


def _present(names) -> list[tuple[str, ExperimentReport]]:
    """The experiments among ``names``, registered ones first in their order, with their parts
    (an unregistered experiment gets the generic parts only)."""
    return [(n, _BY_NAME.get(n, ExperimentReport())) for n in ordered(names, [r.name for r in REPORTS])]


def _context(df, n_boot, level, seed, config=None) -> Context:
    return Context(validate_results(df), n_boot, level, seed, dict(config or {}))


def paired_comparisons(df: pd.DataFrame, n_boot: int = 2000, level: float = 0.95, seed: int = 0) -> pd.DataFrame:
    """Every experiment's run-paired comparisons, :data:`COMPARISON_COLUMNS`, difference = ``a - b``
    (see each experiment's ``comparisons``). No NaN."""
    return _comparisons(_context(df, n_boot, level, seed))


def _comparisons(ctx: Context) -> pd.DataFrame:
    parts = [c for _, r in _present(ctx.df["experiment"].unique()) if (c := r.comparisons(ctx)) is not None]
    parts = [c for c in parts if len(c)]
    if not parts:
        return pd.DataFrame(columns=COMPARISON_COLUMNS)
    return pd.concat(parts, ignore_index=True)[COMPARISON_COLUMNS]


def evaluate_claims(df: pd.DataFrame, n_boot: int = 2000, level: float = 0.95, seed: int = 0) -> list[Claim]:
    """The paper's claims whose experiment is in the table.

    stiffness_sweep rows -> claims 1 (Fig. 2) and 2 (Fig. 3); adaptation rows -> claim 3
    (Fig. 4); locomotion_g2p rows -> claim 4 (Fig. 5); locomotion_ppo rows -> claim 5
    (Fig. 6). A claim whose data is incomplete is NOT TESTABLE, with the reason. The rules
    are in each :class:`Check`'s ``rule`` (and in report.md).
    """
    return _claims(_context(df, n_boot, level, seed))


def _claims(ctx: Context) -> list[Claim]:
    return [c for _, r in _present(ctx.df["experiment"].unique()) for c in r.claims(ctx)]


def _summaries(ctx: Context) -> None:
    for _, r in _present(ctx.df["experiment"].unique()):
        ctx.tables.update(r.summaries(ctx))


def make_figures(df: pd.DataFrame, out_dir: str | os.PathLike, summary: pd.DataFrame | None = None,
                 config: Mapping | None = None) -> list[Path]:
    """Write the figures whose data is in the table (each experiment's, see its module); returns
    their paths. ``summary`` (:func:`summarize`) is computed with default settings when not given."""
    ctx = _context(df, 2000, 0.95, 0, config)
    if summary is not None:
        ctx.summary = summary
    _summaries(ctx)
    return [f.path for f in _figures(ctx, Path(out_dir))]


def _figures(ctx: Context, out_dir: Path) -> list[Figure]:
    out_dir.mkdir(parents=True, exist_ok=True)
    return [f for _, r in _present(ctx.df["experiment"].unique()) for f in r.figures(ctx, out_dir)]


def _what_was_run(df: pd.DataFrame) -> list[str]:
    lines = ["## What was run", ""]
    for exp, r in _present(df["experiment"].unique()):
        e = df[df["experiment"] == exp]
        runs = e["run"].nunique()
        ks = sorted(e["stiffness"].unique())
        lines.append(f"### {exp}")
        lines.append("")
        lines.append(f"- runs: {runs} (run ids {int(e['run'].min())}..{int(e['run'].max())}); "
                     f"{len(e)} values")
        lines.append(f"- stiffness values (N/m): {', '.join(fk(k) for k in ks)}")
        conds = [c for c in ordered(e["condition"].unique(), r.condition_order) if c]
        if conds:
            cmap = e.groupby("condition")["stiffness"].unique()
            meaning = f" ({r.condition_meaning})" if r.condition_meaning else ""
            lines.append(f"- conditions{meaning}: " + ", ".join(
                f"{c} (runs on K = {'/'.join(fk(k) for k in sorted(cmap[c]))} N/m)" for c in conds))
        tasks = [t for t in ordered(e["task"].unique(), TASK_ORDER) if t]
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


def _results(ctx: Context) -> list[str]:
    lines = ["## Results (mean ± std [95% bootstrap CI] over runs)", ""]
    summary = ctx.summary
    for exp, r in _present(summary["experiment"].unique()):
        e = summary[summary["experiment"] == exp]
        lines += [f"### {exp}", ""]
        own, shown = r.section(ctx, e)
        lines += own
        other = e[~e["metric"].isin(shown)]
        if len(other):
            rows = [[r_.condition or "-", fk(r_.stiffness), r_.task or "-", r_.joint or "-", r_.metric,
                     int(r_.step), int(r_.n), cell(r_._asdict())] for r_ in other.itertuples(index=False)]
            lines += md_table(["condition", "K (N/m)", "task", "joint", "metric", "step", "n", "value"],
                              rows) + [""]
    return lines


def _comparison_section(comp: pd.DataFrame) -> list[str]:
    lines = ["## Paired comparisons (RMSE of the joint mean, paired by run)", "",
             "Difference = a - b (negative: a has the lower error); 95% percentile bootstrap CI of "
             "the mean difference; two-sided Wilcoxon signed-rank p.", ""]
    if not len(comp):
        return lines + ["No comparisons: the table has no run-paired RMSE values.", ""]
    for exp, r in _present(comp["experiment"].unique()):
        lines += [f"### {exp}", ""] + r.comparison_section(comp[comp["experiment"] == exp])
    return lines


def write_report(results: pd.DataFrame, out_dir: str | os.PathLike, title: str | None = None,
                 n_boot: int = 2000, level: float = 0.95, seed: int = 0,
                 config: Mapping | None = None) -> list[Path]:
    """Write ``report.md``, ``summary.csv``, ``comparisons.csv``, each experiment's own tables
    (``locomotion.csv``, ``ppo.csv``, ...) and the figures into ``out_dir``.

    ``config``: the config the experiment recorded (``experiment.json``'s ``config``), for
    what the table does not say, such as the walk-success threshold drawn in Fig. 5.
    ``report.md`` has: what was run (experiments, runs, stiffness values, conditions),
    each experiment's results (mean ± std [95% CI] per stiffness/condition, task and
    metric, and its own tables), the paired comparisons, the claims with verdicts and
    rules, and relative links to the figures with their captions. Every file is written
    whole (:func:`tendon_rl.files.write_atomic`); ``report.md`` last, so a complete
    report.md means the figures it links are there. Raises ``ValueError`` (naming the
    columns, metrics and rows) for missing columns or NaN/inf values. Returns the paths written.
    """
    ctx = _context(results, n_boot, level, seed, config)
    df = ctx.df
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    _summaries(ctx)
    comp = _comparisons(ctx)
    claims = _claims(ctx)
    figs = _figures(ctx, out_dir)

    written: list[Path] = []
    tables = [("summary.csv", ctx.summary), ("comparisons.csv", comp)]
    tables += [(name, t) for name, t in ctx.tables.items() if len(t)]
    for name, table in tables:
        path = out_dir / name
        write_atomic(path, table.to_csv(index=False).encode())
        written.append(path)
    written += [f.path for f in figs]

    lines = [f"# {title or 'Results: tendon stiffness and learning'}", ""]
    lines += [f"Generated by `tendon_rl.report` from {len(df)} values; statistics over runs, "
              f"{level:.0%} percentile bootstrap CIs ({n_boot} resamples, seed {seed}); "
              f"std with ddof = 1 (0 for a single run).", ""]
    lines += _what_was_run(df)
    lines += _results(ctx)
    lines += _comparison_section(comp)
    lines += claims_section(claims)
    lines += ["## Figures", ""]
    if not figs:
        lines.append("No figure: the table holds none of the experiments plotted here.")
    for f in figs:
        lines += [f"![{f.caption}]({f.path.name})", "", f"*{f.caption}* ([{f.path.name}]({f.path.name}))", ""]
    lines += ["Full tables: " + ", ".join(f"[{name}]({name})" for name, _ in tables) + ".", ""]
    text = "\n".join(lines)
    if re.search(r"\b(nan|inf)\b", text, flags=re.IGNORECASE):  # a bug: inputs are validated
        raise RuntimeError("the report would contain NaN/inf; this is a bug in tendon_rl.report")
    report = out_dir / "report.md"
    write_atomic(report, text.encode("utf-8"))
    return written + [report]
