"""The elasticity experiment (issue 12): Experiment 1's protocol for each spring kind.

Rows: Experiment 1's (:mod:`~tendon_rl.report.stiffness_sweep`) with ``condition`` = the
spring kind (``two_way``, ``tension_only``, ``series``), and ``spring_work`` (``task`` =
cyclical, ``joint`` = "", ``step`` = 0): the energy the springs give back per cycle of the
cyclical attempt, J. The report re-tests claims 1 and 2 on each kind (Experiment 1's own
rules, on that kind's rows), compares each kind with ``two_way`` run by run at every K,
asks how much of the mid-range benefit remains, and plots RMSE and MSE per kind.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pandas as pd

from tendon_rl.report import stiffness_sweep
from tendon_rl.report.claims import MID_RANGE, Claim, mid_range_split
from tendon_rl.report.experiment import COMPARISON_COLUMNS, Context, ExperimentReport, Figure
from tendon_rl.report.fmt import TASK_ORDER, ci_text, fk, md_table, num, ordered, p_cell
from tendon_rl.report.plots import k_colors, pyplot, save_fig
from tendon_rl.report.schema import rmse_mean_joint
from tendon_rl.report.stats import bootstrap_ci, compare, paired, paired_ratio_ci

NAME = "elasticity"
#: The kinds in the order they are shown; the first is the paper's, the reference.
KINDS = ("two_way", "tension_only", "series")
REFERENCE = "two_way"
#: Kinds whose only elastic element is the parallel spring: at K = 0 they are the same leg.
PARALLEL = ("two_way", "tension_only")
WHAT = {"two_way": "the paper's parallel spring, pushing when the tendon is short",
        "tension_only": "a parallel spring slack below its rest length (cannot push)",
        "series": "the paper's spring plus series-elastic tendons (integrator discrete)"}
KIND_COLORS = {"two_way": "tab:blue", "tension_only": "tab:orange", "series": "tab:green"}


def _kinds(df: pd.DataFrame) -> list[str]:
    return ordered(df[df["experiment"] == NAME]["condition"].unique(), KINDS)


def _as_sweep(ctx: Context, kind: str) -> Context:
    """One kind's rows as an Experiment 1 table, for Experiment 1's claims."""
    rows = ctx.df[(ctx.df["experiment"] == NAME) & (ctx.df["condition"] == kind)]
    rows = rows.assign(experiment=stiffness_sweep.NAME, condition="")
    return Context(rows.reset_index(drop=True), ctx.n_boot, ctx.level, ctx.seed, ctx.config)


def mid_range_gains(ctx: Context) -> pd.DataFrame:
    """Per kind and task: the mid-range benefit, RMSE at the lowest K (0) minus the run's mean RMSE
    over the mid-range K (positive: mid-range is better), and its share of ``two_way``'s on the
    same runs: (kind's mean gain) / (two_way's mean gain), with paired bootstrap CIs.

    Columns: task, kind, n, gain, gain_lo, gain_hi, ratio, ratio_lo, ratio_hi, note (ratio
    NaN-free: empty note means the ratio is defined and interpretable; a note says why not, e.g.
    when ``two_way``'s own benefit CI includes 0). Empty if the K grid has no mid-range."""
    r = rmse_mean_joint(ctx.df, NAME)
    cols = ["task", "kind", "n", "gain", "gain_lo", "gain_hi", "ratio", "ratio_lo", "ratio_hi", "note"]
    if not len(r):
        return pd.DataFrame(columns=cols)
    ks = sorted(r["stiffness"].unique())
    k_lo, _, mid, reason = mid_range_split(ks, *MID_RANGE) if len(ks) >= 3 else (None, None, [], "few K")
    if reason:
        return pd.DataFrame(columns=cols)
    out = []
    for task in ordered(r["task"].unique(), TASK_ORDER):
        gains = {}
        for kind in _kinds(ctx.df):
            t = r[(r["task"] == task) & (r["condition"] == kind)]
            wide = t.pivot_table(index="run", columns="stiffness", values="value", aggfunc="first")
            if not all(k in wide.columns for k in [k_lo, *mid]):
                continue
            wide = wide[[k_lo, *mid]].dropna()
            gains[kind] = wide[k_lo] - wide[mid].mean(axis=1)
        ref = gains.get(REFERENCE)
        cis = {kind: bootstrap_ci(g.to_numpy(), ctx.n_boot, ctx.level, ctx.seed) if len(g) else (0.0, 0.0)
               for kind, g in gains.items()}
        for kind, g in gains.items():
            lo, hi = cis[kind]
            row = [task, kind, len(g), float(g.mean()), lo, hi, 0.0, 0.0, 0.0, ""]
            if ref is None:
                row[-1] = f"no {REFERENCE} rows"
            else:
                a, b = paired(g, ref)
                try:
                    row[6:9] = paired_ratio_ci(a, b, ctx.n_boot, ctx.level, ctx.seed)
                except ValueError as e:
                    row[-1] = f"ratio undefined: {e}"
                ref_lo, ref_hi = cis[REFERENCE]
                if not row[-1] and kind != REFERENCE and ref_lo <= 0.0 <= ref_hi:
                    # A share of a benefit that may be 0 (or negative) has no meaning, whatever its CI.
                    row[-1] = (f"not interpretable: {REFERENCE}'s own benefit is not resolved "
                               f"(its CI [{num(ref_lo)}, {num(ref_hi)}] includes 0)")
            out.append(row)
    return pd.DataFrame(out, columns=cols)


def _k_by_kind(summary: pd.DataFrame, kinds) -> list[list[str]]:
    """A table's rows of summary rows: one per K, its mean [CI] for each kind ("-" if none)."""
    rows = []
    for k in sorted(summary["stiffness"].unique()):
        row = [fk(k)]
        for kind in kinds:
            g = summary[(summary["stiffness"] == k) & (summary["condition"] == kind)]
            row.append(_mean_ci(g.iloc[0]) if len(g) else "-")
        rows.append(row)
    return rows


def _share(x) -> str:
    """A kind's share of the reference's benefit, as the report shows it: the ratio and its CI,
    with the note when it is not interpretable; only the note when there is no ratio."""
    ratio = f"{num(x.ratio, 3)} {ci_text(x.ratio_lo, x.ratio_hi, x.n, 3)}"
    if not x.note:
        return ratio
    return f"{ratio} ({x.note})" if x.note.startswith("not interpretable") else x.note


def k0_identity(df: pd.DataFrame) -> str:
    """Whether the parallel kinds give the same values at K = 0, where none has a spring."""
    e = df[(df["experiment"] == NAME) & (df["stiffness"] == 0) & (df["metric"] != "spring_work")]
    kinds = [k for k in PARALLEL if k in set(e["condition"])]
    if len(kinds) < 2:
        return ""
    keys = ["stiffness", "run", "task", "step", "joint", "metric"]
    a = e[e["condition"] == kinds[0]].set_index(keys)["value"]
    b = e[e["condition"] == kinds[1]].set_index(keys)["value"]
    common = a.index.intersection(b.index)
    diff = float(np.abs(a.loc[common] - b.loc[common]).max()) if len(common) else 0.0
    same = diff == 0 and len(common) == len(a) == len(b)
    return (f"At K = 0 no kind has a parallel spring: {kinds[0]} and {kinds[1]} give "
            + (f"the same {len(common)} values, bit for bit." if same else
               f"different values (largest difference {num(diff)} over {len(common)} shared values)")
            + " The series kind is another leg even at K = 0: its series tendons and their integrator remain.")


class Elasticity(ExperimentReport):
    name = NAME
    condition_order = KINDS
    condition_meaning = "the spring kind"

    def summaries(self, ctx: Context) -> dict[str, pd.DataFrame]:
        return {"elasticity_mid_range.csv": mid_range_gains(ctx)}

    def comparisons(self, ctx: Context) -> pd.DataFrame | None:
        """Per task and K, RMSE (joint mean): each kind against ``two_way`` at the same K, on the
        runs both have (``a`` = "<kind> K=<k>", ``b`` = "two_way K=<k>")."""
        r = rmse_mean_joint(ctx.df, NAME)
        if not len(r) or REFERENCE not in set(r["condition"]):
            return None
        rows = []
        for task in ordered(r["task"].unique(), TASK_ORDER):
            t = r[r["task"] == task]
            for kind in [k for k in _kinds(ctx.df) if k != REFERENCE]:
                for k in sorted(t["stiffness"].unique()):
                    at = t[t["stiffness"] == k]
                    a, b = paired(at[at["condition"] == kind].set_index("run")["value"],
                                  at[at["condition"] == REFERENCE].set_index("run")["value"])
                    if a.size == 0:
                        continue
                    c = compare(a, b, ctx.n_boot, ctx.level, ctx.seed)
                    rows.append([NAME, task, "mean", 0, f"{kind} K={fk(k)}", f"{REFERENCE} K={fk(k)}", c.n,
                                 c.mean_a, c.mean_b, c.mean_diff, c.ci_lo, c.ci_hi, c.p, c.note])
        return pd.DataFrame(rows, columns=COMPARISON_COLUMNS)

    def comparison_section(self, c: pd.DataFrame) -> list[str]:
        lines = []
        for task in ordered(c["task"].unique(), TASK_ORDER):
            g0 = c[c["task"] == task]
            for kind in ordered({a.split(" K=")[0] for a in g0["a"]}, KINDS):
                g = g0[g0["a"].str.startswith(f"{kind} K=")]
                lines += [f"{task}: {kind} against {REFERENCE} at the same K (negative: {kind} tracks better)", ""]
                rows = [[x.a.split("K=")[1], x.n, num(x.mean_a), num(x.mean_b), num(x.mean_diff),
                         ci_text(x.ci_lo, x.ci_hi, x.n), p_cell(x.p_wilcoxon), x.note or ""]
                        for x in g.itertuples(index=False)]
                lines += md_table(["K (N/m)", "n", f"mean {kind}", f"mean {REFERENCE}", "difference", "95% CI",
                                   "Wilcoxon p", "note"], rows) + [""]
        return lines

    def claims(self, ctx: Context) -> list[Claim]:
        """Claims 1 and 2 of each kind, by Experiment 1's rules on that kind's rows alone."""
        out = []
        for kind in _kinds(ctx.df):
            for cl in stiffness_sweep.REPORT.claims(_as_sweep(ctx, kind)):
                out.append(dataclasses.replace(cl, id=f"{cl.id} ({kind})",
                                               statement=f"With {kind} tendons ({WHAT.get(kind, kind)}): "
                                                         f"{cl.statement}"))
        return out

    def section(self, ctx: Context, e: pd.DataFrame) -> tuple[list[str], tuple[str, ...]]:
        lines = [f"- {k}: {WHAT.get(k, k)}" for k in _kinds(ctx.df)] + [""]
        same = k0_identity(ctx.df)
        lines += [same, ""] if same else []
        verdicts = {}
        for cl in self.claims(ctx):
            kind = cl.id.split("(")[1].rstrip(")")
            for c in cl.checks:
                verdicts.setdefault(kind, {})[f"claim {c.name}"] = c.verdict
        if verdicts:
            cols = list(next(iter(verdicts.values())))
            lines += ["The paper's claims per kind (Experiment 1's rules on each kind's rows; details under "
                      "Claims):", ""]
            lines += md_table(["kind"] + cols, [[k] + [v.get(c, "-") for c in cols] for k, v in verdicts.items()])
            lines += [""]
        kinds = ordered(e["condition"].unique(), KINDS)
        r = summary_rmse(ctx)
        if len(r):
            lines += ["RMSE (rad, mean of hip and knee): mean over runs [95% bootstrap CI], per kind and K:", ""]
            for task in ordered(r["task"].unique(), TASK_ORDER):
                t = r[r["task"] == task]
                lines += [f"{task} (n = {int(t['n'].max())} runs per cell):", ""]
                lines += md_table(["K (N/m)"] + list(kinds), _k_by_kind(t, kinds)) + [""]
        gains = ctx.tables.get("elasticity_mid_range.csv")
        if gains is not None and len(gains):
            lines += ["How much of the mid-range benefit remains: the benefit is each run's RMSE at the "
                      f"lowest K minus its mean RMSE over the mid-range K [{fk(MID_RANGE[0])}, "
                      f"{fk(MID_RANGE[1])}] N/m (positive: mid-range tracks better); the share is the "
                      f"kind's mean benefit over {REFERENCE}'s on the same runs, with a run-paired bootstrap CI.",
                      ""]
            rows = [[x.task, x.kind, x.n, f"{num(x.gain)} {ci_text(x.gain_lo, x.gain_hi, x.n)}", _share(x)]
                    for x in gains.itertuples(index=False)]
            lines += md_table(["task", "kind", "n", "benefit (rad) [95% CI]", f"share of {REFERENCE}'s [95% CI]"],
                              rows) + [""]
        w = e[e["metric"] == "spring_work"]
        if len(w):
            lines += ["Work done by the springs per cycle of the cyclical attempt (energy they give back "
                      "to the leg, parallel and series springs, J per cycle; mean [95% CI]):", ""]
            lines += md_table(["K (N/m)"] + list(kinds), _k_by_kind(w, kinds)) + [""]
        for kind in kinds:  # Experiment 1's table of the map's MSE, per kind
            mse = e[(e["condition"] == kind) & e["metric"].isin(["train_mse", "val_mse"])]
            if len(mse):
                lines += [f"{kind}:", ""] + stiffness_sweep.REPORT.section(ctx, mse)[0]
        return lines, ("rmse", "train_mse", "val_mse", "spring_work")

    def figures(self, ctx: Context, out_dir: Path) -> list[Figure]:
        figs = []
        r = summary_rmse(ctx)
        plt = pyplot()
        import matplotlib.ticker  # (loaded by pyplot(): its integer epoch ticks)
        if len(r):
            tasks = ordered(r["task"].unique(), TASK_ORDER)
            ks = sorted(r["stiffness"].unique())
            pos = {k: i for i, k in enumerate(ks)}
            kinds = ordered(r["condition"].unique(), KINDS)
            fig, axes = plt.subplots(1, len(tasks), figsize=(max(5.0, 0.55 * len(ks) + 2) * len(tasks), 4.5),
                                     squeeze=False)
            for ax, task in zip(axes[0], tasks):
                for j, kind in enumerate(kinds):
                    g = r[(r["task"] == task) & (r["condition"] == kind)].sort_values("stiffness")
                    x = np.array([pos[k] for k in g["stiffness"]]) + 0.08 * (j - (len(kinds) - 1) / 2)
                    yerr = np.vstack([g["mean"] - g["ci_lo"], g["ci_hi"] - g["mean"]]).clip(min=0)
                    ax.errorbar(x, g["mean"], yerr=yerr, marker="o", ms=4, capsize=3, label=kind,
                                color=KIND_COLORS.get(kind))
                ax.set_xticks(range(len(ks)), [fk(k) for k in ks], rotation=45)
                ax.set_xlabel("parallel stiffness K (N/m)")
                ax.set_ylabel("RMSE (rad), mean of hip and knee")
                ax.set_title(f"{task}: tracking error per K and spring kind")
                ax.grid(alpha=0.3)
                ax.legend(title="spring kind", fontsize=8, title_fontsize=8)
            fig.tight_layout()
            figs.append(Figure(save_fig(fig, out_dir / "elasticity_rmse.png"),
                               "RMSE (joint mean) against K per spring kind, one panel per task (mean, 95% CI)"))
        s = ctx.summary[(ctx.summary["experiment"] == NAME) & (ctx.summary["metric"] == "train_mse")]
        if len(s):
            kinds = ordered(s["condition"].unique(), KINDS)
            ks = sorted(s["stiffness"].unique())
            colors = k_colors(ks)
            fig, axes = plt.subplots(1, len(kinds), figsize=(5.0 * len(kinds), 4.2), squeeze=False, sharey=True)
            for ax, kind in zip(axes[0], kinds):
                for k in ks:
                    g = s[(s["condition"] == kind) & (s["stiffness"] == k)].sort_values("step")
                    ax.plot(g["step"], g["mean"], color=colors[k], lw=1.5, marker="o", ms=2, label=f"K = {fk(k)}")
                    ax.fill_between(g["step"], g["ci_lo"], g["ci_hi"], color=colors[k], alpha=0.2, lw=0)
                ax.set_title(f"{kind}: training MSE per epoch")
                ax.xaxis.set_major_locator(matplotlib.ticker.MaxNLocator(integer=True))
                ax.set_xlabel("epoch")
                ax.grid(alpha=0.3, which="both")
            if (s[["mean", "ci_lo", "ci_hi"]].to_numpy() > 0).all():
                axes[0][0].set_yscale("log")
            axes[0][0].set_ylabel("training MSE (activation², mean over minibatches)")
            axes[0][-1].legend(title="stiffness (N/m)", fontsize=7, title_fontsize=7, loc="center left",
                               bbox_to_anchor=(1.01, 0.5))
            fig.tight_layout()
            figs.append(Figure(save_fig(fig, out_dir / "elasticity_training_mse.png"),
                               "Training MSE of the inverse map per epoch, per K, one panel per spring kind "
                               "(mean, 95% CI)"))
        return figs


def summary_rmse(ctx: Context) -> pd.DataFrame:
    """The summary (mean, CI per kind, K and task) of the joint-mean RMSE."""
    return ctx.summary[(ctx.summary["experiment"] == NAME) & (ctx.summary["metric"] == "rmse")
                       & (ctx.summary["joint"] == "mean")]


def _mean_ci(row) -> str:
    return f"{num(row['mean'])} {ci_text(row['ci_lo'], row['ci_hi'], int(row['n']))}"


REPORT = Elasticity()
