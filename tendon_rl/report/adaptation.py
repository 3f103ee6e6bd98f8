"""Experiment 2, adaptation to a stiffness change (paper Fig. 4; claim 3).

Rows: ``rmse`` per task and joint at ``step`` = attempt 0..5, ``condition`` in ``A_A, A_B,
B_A, B_B`` (babbled on, runs on); ``stiffness`` is the stiffness the map runs on.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from tendon_rl.report.claims import Check, Claim, untestable, verdict
from tendon_rl.report.experiment import COMPARISON_COLUMNS, Context, ExperimentReport, Figure
from tendon_rl.report.fmt import JOINT_ORDER, TASK_ORDER, cell, ci_text, fk, md_table, num, ordered, p_cell, pct
from tendon_rl.report.plots import pyplot, save_fig
from tendon_rl.report.schema import rmse_mean_joint
from tendon_rl.report.stats import compare, paired, summarize

NAME = "adaptation"
CONDITION_ORDER = ("A_A", "A_B", "B_B", "B_A")
#: The pairs compared: (changed, unchanged) running on the same stiffness.
PAIRS = (("A_B", "B_B"), ("B_A", "A_A"))
#: Claim 3: the changed map is "about" the unchanged one if |difference| is at most this
#: fraction of the unchanged map's mean error (or the paired CI contains 0).
ADAPTATION_TOLERANCE = 0.10


def _claim3(ctx: Context) -> Claim:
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
    r = rmse_mean_joint(ctx.df, NAME)
    if not len(r):
        reason = "no rmse rows in the adaptation experiment"
        return Claim("3", statement, "Fig. 4", [untestable("3a", st_a, rule_a, reason),
                                                  untestable("3b", st_b, rule_b, reason, decisive=False)])
    ev_a, ev_b = [], []
    tested_a = tested_b = 0
    ok_a = ok_b = True
    for task in ordered(r["task"].unique(), TASK_ORDER):
        t = r[r["task"] == task]
        steps = sorted(t["step"].unique())
        first, last = steps[0], steps[-1]
        s = t[t["step"] == last]
        for ca, cb in PAIRS:
            a, b = paired(s[s["condition"] == ca].set_index("run")["value"],
                          s[s["condition"] == cb].set_index("run")["value"])
            if a.size == 0:
                ev_a.append(f"{task}, {ca} vs {cb}: not testable (no paired runs at attempt {int(last)})")
                continue
            tested_a += 1
            c = compare(a, b, ctx.n_boot, ctx.level, ctx.seed)
            ci0 = c.n > 1 and c.ci_lo <= 0 <= c.ci_hi
            rel = abs(c.mean_diff) / abs(c.mean_b) if c.mean_b != 0 else (0.0 if c.mean_diff == 0 else math.inf)
            within = ci0 or rel <= tol
            ok_a &= within
            rel_txt = pct(rel) if math.isfinite(rel) else "unbounded (unchanged mean is 0)"
            ci_word = ("yes" if ci0 else "no") if c.n > 1 else "no CI at n = 1"
            ev_a.append(f"{task}, attempt {int(last)}: {ca} {num(c.mean_a)} vs {cb} {num(c.mean_b)}; "
                        f"difference {num(c.mean_diff)} {c.text()}; "
                        f"CI contains 0: {ci_word}; |difference| = {rel_txt} of {cb}: "
                        f"{'within tolerance' if within else 'outside tolerance'}")
        for ca in ("A_B", "B_A"):
            sc = t[t["condition"] == ca]
            a, b = paired(sc[sc["step"] == last].set_index("run")["value"],
                          sc[sc["step"] == first].set_index("run")["value"])
            if a.size == 0 or first == last:
                ev_b.append(f"{task}, {ca}: not testable (needs attempts {int(first)} and a later one)")
                continue
            tested_b += 1
            c = compare(a, b, ctx.n_boot, ctx.level, ctx.seed)
            dec = c.mean_a < c.mean_b
            ok_b &= dec
            ev_b.append(f"{task}, {ca}: attempt {int(first)} {num(c.mean_b)} -> attempt {int(last)} "
                        f"{num(c.mean_a)}; change {num(c.mean_diff)} {c.text()}: "
                        f"{'decreased' if dec else 'did not decrease'}")
    conds = ", ".join(ordered(r["condition"].unique(), CONDITION_ORDER))
    if tested_a:
        chk_a = Check("3a", st_a, rule_a, verdict(ok_a), ev_a)
    else:
        chk_a = untestable("3a", st_a, rule_a, f"no changed/unchanged pair of conditions with paired runs "
                           f"(conditions present: {conds})")
    if tested_b:
        chk_b = Check("3b", st_b, rule_b, verdict(ok_b), ev_b, decisive=False)
    else:
        chk_b = untestable("3b", st_b, rule_b, f"no changed condition with a first and a later attempt "
                           f"(conditions present: {conds})", decisive=False)
    return Claim("3", statement, "Fig. 4", [chk_a, chk_b])


class Adaptation(ExperimentReport):
    name = NAME
    condition_order = CONDITION_ORDER
    condition_meaning = "first letter: babbled on, second: runs on"

    def comparisons(self, ctx: Context) -> pd.DataFrame | None:
        """Per task and attempt, RMSE (joint mean): ``A_B`` vs ``B_B`` (both run on B) and
        ``B_A`` vs ``A_A`` (both run on A), on the runs both have."""
        adapt = rmse_mean_joint(ctx.df, NAME)
        if not len(adapt):
            return None
        rows = []
        for task in ordered(adapt["task"].unique(), TASK_ORDER):
            t = adapt[adapt["task"] == task]
            for step in sorted(t["step"].unique()):
                s = t[t["step"] == step]
                for ca, cb in PAIRS:
                    a, b = paired(s[s["condition"] == ca].set_index("run")["value"],
                                  s[s["condition"] == cb].set_index("run")["value"])
                    if a.size == 0:
                        continue
                    c = compare(a, b, ctx.n_boot, ctx.level, ctx.seed)
                    rows.append([NAME, task, "mean", int(step), ca, cb, c.n, c.mean_a, c.mean_b,
                                 c.mean_diff, c.ci_lo, c.ci_hi, c.p, c.note])
        return pd.DataFrame(rows, columns=COMPARISON_COLUMNS)

    def comparison_section(self, c: pd.DataFrame) -> list[str]:
        lines = []
        for task in ordered(c["task"].unique(), TASK_ORDER):
            g = c[c["task"] == task]
            lines += [f"{task}: changed vs unchanged stiffness, per attempt", ""]
            rows = [[int(x.step), f"{x.a} vs {x.b}", x.n, num(x.mean_a), num(x.mean_b), num(x.mean_diff),
                     ci_text(x.ci_lo, x.ci_hi, x.n), p_cell(x.p_wilcoxon), x.note or ""]
                    for x in g.itertuples(index=False)]
            lines += md_table(["attempt", "a vs b", "n", "mean a", "mean b", "a - b", "95% CI",
                               "Wilcoxon p", "note"], rows) + [""]
        return lines

    def claims(self, ctx: Context) -> list[Claim]:
        return [_claim3(ctx)]

    def section(self, ctx: Context, e: pd.DataFrame) -> tuple[list[str], tuple[str, ...]]:
        lines = []
        r = e[e["metric"] == "rmse"]
        if len(r):
            steps = sorted(r["step"].unique())
            lines += ["RMSE (rad) per condition and attempt (the stiffness column is the one the "
                      "map runs on):", ""]
            for task in ordered(r["task"].unique(), TASK_ORDER):
                for joint in ordered(r[r["task"] == task]["joint"].unique(), JOINT_ORDER):
                    rows = []
                    for cond in ordered(r["condition"].unique(), CONDITION_ORDER):
                        g = r[(r["task"] == task) & (r["joint"] == joint) & (r["condition"] == cond)]
                        if not len(g):
                            continue
                        g = g.set_index("step")
                        ks = "/".join(fk(k) for k in sorted(g["stiffness"].unique()))
                        rows.append([cond, ks, int(g["n"].max())]
                                    + [cell(g.loc[s]) if s in g.index else "-" for s in steps])
                    lines += [f"{task}, joint {joint}:", ""]
                    lines += md_table(["condition", "runs on K (N/m)", "n"]
                                      + [f"attempt {s}" for s in steps], rows) + [""]
        return lines, ("rmse",)

    def figures(self, ctx: Context, out_dir: Path) -> list[Figure]:
        s4 = rmse_mean_joint(ctx.df, NAME)
        if not len(s4):
            return []
        plt = pyplot()
        s4sum = summarize(s4)
        conds = ordered(s4sum["condition"].unique(), CONDITION_ORDER)
        style = {"A_A": ("tab:blue", "-", "o"), "A_B": ("tab:orange", "--", "s"),
                 "B_B": ("tab:green", "-", "^"), "B_A": ("tab:red", "--", "D")}
        kmap = s4.groupby("condition")["stiffness"].first()
        figs = []
        for task in ordered(s4sum["task"].unique(), TASK_ORDER):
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
                            label=f"{cond} (runs on K = {fk(kmap[cond])} N/m)")
            ax.set_xlabel("attempt (0 = babbled map, then one refinement per attempt)")
            ax.set_ylabel("RMSE (rad), mean of hip and knee")
            ax.set_title(f"{task}: adaptation to a stiffness change (mean, 95% CI)")
            ax.set_xticks(sorted(t["step"].unique()))
            ax.legend(title="condition (babbled on _ runs on)", fontsize=8, title_fontsize=8)
            ax.grid(alpha=0.3)
            figs.append(Figure(save_fig(fig, out_dir / f"fig4_adaptation_{task}.png"),
                               f"Fig. 4: adaptation, {task} task: RMSE (joint mean) per attempt and "
                               "condition (mean, 95% CI)"))
        return figs


REPORT = Adaptation()
