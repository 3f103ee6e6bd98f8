"""Experiment 1, the stiffness sweep (paper Figs. 2 and 3; claims 1 and 2).

Rows: ``train_mse`` / ``val_mse`` per epoch (``step`` = 1..20, ``task`` = ``joint`` = ""),
and ``rmse`` per task (``cyclical``, ``p2p``) and joint (``hip``, ``knee``, ``mean``) at
``step`` = 0; ``condition`` = "". A body other than the leg (``body=`` in the recorded
config) names its own joints, adds ``baseline_rmse`` rows (holding the initial posture),
and is tested only on the claims that apply to it (:func:`applicable`).
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from tendon_rl.report.claims import MID_RANGE, Check, Claim, mid_range_split, untestable, verdict
from tendon_rl.report.experiment import COMPARISON_COLUMNS, Context, ExperimentReport, Figure
from tendon_rl.report.fmt import JOINT_ORDER, TASK_ORDER, cell, ci_text, fk, md_table, num, ordered, p_cell, p_text, pct
from tendon_rl.report.plots import k_colors, pyplot, save_fig
from tendon_rl.report.schema import rmse_mean_joint
from tendon_rl.report.stats import compare, paired, spearman

NAME = "stiffness_sweep"
# The body the paper's claims were measured on, as a recorded config names it (the report
# reads records only: it asks no body, tendon_rl.envs being out of its reach).
PAPER_BODY = "leg"


def body_name(ctx: Context) -> str:
    """The body the sweep ran on, from its recorded config (the leg when none is recorded)."""
    body = (ctx.config or {}).get("body") or {}
    return body.get("name", PAPER_BODY) if isinstance(body, dict) else PAPER_BODY


def applicable(body: str) -> dict[str, str]:
    """Why each claim of the paper does not apply to ``body`` (empty: all apply)."""
    if body == PAPER_BODY:
        return {}
    return {"2": (f"not applicable to body={body}: its mid-range (2k-10k N/m) is the leg's, whose tendons wrap "
                  "10 cm pulleys on a 7.7 kg leg; the same K on another body's moment arms and masses is another "
                  "joint stiffness, so the range has no counterpart")}


def _claim1(ctx: Context) -> Claim:
    df = ctx.df
    statement = "Higher K starts with a larger training MSE but ends with a smaller one."
    rule = ("Over the K values in the table, take the mean (over runs) training MSE at the "
            "first and at the last epoch. HOLDS if the Spearman correlation between K and "
            "that mean is > 0 at the first epoch and < 0 at the last epoch, AND the highest K "
            "has a larger mean than the lowest K at the first epoch and a smaller one at the "
            "last epoch. p-values and paired CIs are reported, not required.")
    t = df[(df["experiment"] == NAME) & (df["metric"] == "train_mse")]
    ks = sorted(t["stiffness"].unique()) if len(t) else []
    steps = sorted(t["step"].unique()) if len(t) else []
    if not len(t):
        chk = untestable("1", statement, rule, "no train_mse rows in the stiffness sweep")
    elif len(ks) < 3:
        chk = untestable("1", statement, rule, f"needs at least 3 stiffness values, the table has {len(ks)}")
    elif len(steps) < 2:
        chk = untestable("1", statement, rule, f"needs at least 2 epochs, the table has {len(steps)}")
    else:
        first, last = steps[0], steps[-1]
        ev, ok = [], True
        for label, step, want in (("first", first, +1), ("last", last, -1)):
            s = t[t["step"] == step]
            means = s.groupby("stiffness")["value"].mean().reindex(ks)
            present = means.dropna()
            rho, p, note = spearman(present.index.to_numpy(), present.to_numpy())
            sign_ok = rho > 0 if want > 0 else rho < 0
            lo_k, hi_k = ks[0], ks[-1]
            a, b = paired(s[s["stiffness"] == hi_k].set_index("run")["value"],
                          s[s["stiffness"] == lo_k].set_index("run")["value"])
            if a.size == 0:
                ends_ok = False
                ends_txt = f"no run has both K = {fk(lo_k)} and K = {fk(hi_k)} at this epoch"
            else:
                c = compare(a, b, ctx.n_boot, ctx.level, ctx.seed)
                ends_ok = c.mean_diff > 0 if want > 0 else c.mean_diff < 0
                ends_txt = (f"K = {fk(hi_k)} minus K = {fk(lo_k)}: {num(c.mean_diff)} "
                            f"{ci_text(c.ci_lo, c.ci_hi, c.n)} (n = {c.n}, Wilcoxon {p_text(c.p)})"
                            + (f"; {c.note}" if c.note else ""))
            ok &= bool(sign_ok and ends_ok)
            want_txt = "> 0" if want > 0 else "< 0"
            ev.append(f"{label} epoch ({int(step)}): Spearman rho(K, mean train MSE) = {num(rho, 3)} "
                      f"({p_text(p)}{'; ' + note if note else ''}), required {want_txt}: "
                      f"{'yes' if sign_ok else 'no'}; {ends_txt}, required {want_txt}: "
                      f"{'yes' if ends_ok else 'no'}")
            ev.append(f"{label} epoch ({int(step)}) mean train MSE by K: "
                      + ", ".join(f"{fk(k)}: {num(v)}" for k, v in present.items()))
        chk = Check("1", statement, rule, verdict(ok), ev)
    return Claim("1", statement, "Fig. 2", [chk])


def _claim2(ctx: Context) -> Claim:
    statement = ("Mid-range K (about 2k-10k N/m) gives lower RMSE than K = 0 or very high K; "
                 "the effect is stronger for point-to-point.")
    lo_mid, hi_mid = MID_RANGE
    rule_a = (f"Per task, RMSE of the joint mean. Mid-range = the K values in the table within "
              f"[{fk(lo_mid)}, {fk(hi_mid)}] N/m; each run's mid-range RMSE is its mean over "
              f"those K. Requires a lowest K below {fk(lo_mid)} and a highest K above "
              f"{fk(hi_mid)}. HOLDS if, for every task, the mean mid-range RMSE is lower than "
              f"at the lowest K and lower than at the highest K, with the run-paired 95% "
              f"bootstrap CI of both differences (mid minus end) entirely below 0.")
    rule_b = ("Relative improvement of mid-range over the lowest K, "
              "(mean RMSE at lowest K - mean mid-range RMSE) / mean RMSE at lowest K, "
              "is larger for p2p than for cyclical. Requires both tasks.")
    st_a = "Mid-range K gives lower RMSE than the lowest and the highest K (every task)."
    st_b = "The improvement is stronger for point-to-point than for cyclical."
    r = rmse_mean_joint(ctx.df, NAME)
    ks = sorted(r["stiffness"].unique()) if len(r) else []
    reason = ""
    if not len(r):
        reason = "no rmse rows in the stiffness sweep"
    elif len(ks) < 3:
        reason = f"needs at least 3 stiffness values, the table has {len(ks)}"
    else:
        k_lo, k_hi, mid, reason = mid_range_split(ks, lo_mid, hi_mid)
    if reason:
        return Claim("2", statement, "Fig. 3", [untestable("2a", st_a, rule_a, reason),
                                                  untestable("2b", st_b, rule_b, reason)])

    ev_a, ok_a, rel = [f"mid-range K: {', '.join(fk(k) for k in mid)} N/m; lowest K {fk(k_lo)}, "
                       f"highest K {fk(k_hi)}"], True, {}
    single = []
    for task in ordered(r["task"].unique(), TASK_ORDER):
        t = r[r["task"] == task]
        wide = t.pivot_table(index="run", columns="stiffness", values="value", aggfunc="first")
        need = [k_lo, k_hi] + mid
        wide = wide[[k for k in need if k in wide.columns]].dropna()
        if len(wide) == 0 or not all(k in wide.columns for k in need):
            ev_a.append(f"{task}: no run has RMSE at all of these K values; counted as failing")
            ok_a = False
            continue
        midv = wide[mid].mean(axis=1).to_numpy()
        if len(wide) == 1:  # one run: a "CI entirely below 0" would be the run itself, [d, d]
            single.append(task)
            low = float(wide[k_lo].iloc[0])
            rel[task] = (low - float(midv[0])) / low if low != 0 else 0.0
            ev_a.append(f"{task}: 1 run has RMSE at all of these K values; no confidence interval")
            continue
        task_ok = True
        for end_name, k_end in (("lowest", k_lo), ("highest", k_hi)):
            c = compare(midv, wide[k_end].to_numpy(), ctx.n_boot, ctx.level, ctx.seed)
            good = c.mean_diff < 0 and c.ci_hi < 0
            task_ok &= good
            ev_a.append(f"{task}: mid-range {num(c.mean_a)} vs K = {fk(k_end)} ({end_name}) "
                        f"{num(c.mean_b)}; paired difference {num(c.mean_diff)} {c.text()}: "
                        f"{'lower' if good else 'not lower'}")
            if end_name == "lowest":
                rel[task] = (c.mean_b - c.mean_a) / c.mean_b if c.mean_b != 0 else 0.0
        ok_a &= task_ok
    if single and ok_a:
        chk_a = untestable("2a", st_a, rule_a, f"needs at least 2 runs with RMSE at every K compared (its rule is "
                           f"a confidence interval); {', '.join(single)}: 1 run")
    else:
        chk_a = Check("2a", st_a, rule_a, verdict(ok_a), ev_a)
    if "p2p" in rel and "cyclical" in rel:
        chk_b = Check("2b", st_b, rule_b, verdict(rel["p2p"] > rel["cyclical"]),
                      [f"relative improvement vs K = {fk(k_lo)}: p2p {pct(rel['p2p'])}, "
                       f"cyclical {pct(rel['cyclical'])}"])
    else:
        chk_b = untestable("2b", st_b, rule_b, "needs RMSE for both the cyclical and the p2p task, "
                           f"the table has: {', '.join(sorted(r['task'].unique()))}")
    return Claim("2", statement, "Fig. 3", [chk_a, chk_b])


class StiffnessSweep(ExperimentReport):
    name = NAME

    def comparisons(self, ctx: Context) -> pd.DataFrame:
        """Per task, RMSE (joint mean): every K against the lowest K in the table (K = 0 in the
        published sweep), and every other K against the highest: the lowest against the highest
        appears once (``a`` = "K=<k>", ``b`` = "K=<ref>"). Only runs present in both."""
        rows = []
        sweep = rmse_mean_joint(ctx.df, NAME)
        if not len(sweep):
            return None
        ks = sorted(sweep["stiffness"].unique())
        for task in ordered(sweep["task"].unique(), TASK_ORDER):
            t = sweep[sweep["task"] == task]
            by_k = {k: t[t["stiffness"] == k].set_index("run")["value"] for k in ks}
            done = set()
            for ref in dict.fromkeys([ks[0], ks[-1]]):
                for k in ks:
                    if k == ref or frozenset((k, ref)) in done:
                        continue
                    done.add(frozenset((k, ref)))
                    a, b = paired(by_k[k], by_k[ref])
                    if a.size == 0:
                        continue
                    c = compare(a, b, ctx.n_boot, ctx.level, ctx.seed)
                    rows.append([NAME, task, "mean", 0, f"K={fk(k)}", f"K={fk(ref)}", c.n, c.mean_a,
                                 c.mean_b, c.mean_diff, c.ci_lo, c.ci_hi, c.p, c.note])
        return pd.DataFrame(rows, columns=COMPARISON_COLUMNS)

    def comparison_section(self, c: pd.DataFrame) -> list[str]:
        lines = []
        for task in ordered(c["task"].unique(), TASK_ORDER):
            for ref in c[c["task"] == task]["b"].unique():
                g = c[(c["task"] == task) & (c["b"] == ref)]
                lines += [f"{task}: each K against {ref.replace('K=', 'K = ')} N/m", ""]
                rows = [[x.a, x.n, num(x.mean_a), num(x.mean_b), num(x.mean_diff),
                         ci_text(x.ci_lo, x.ci_hi, x.n), p_cell(x.p_wilcoxon), x.note or ""]
                        for x in g.itertuples(index=False)]
                lines += md_table(["a", "n", "mean a", f"mean b ({ref})", "a - b", "95% CI",
                                   "Wilcoxon p", "note"], rows) + [""]
        return lines

    def claims(self, ctx: Context) -> list[Claim]:
        skip = applicable(body_name(ctx))
        if "2" in skip:
            claim2 = _claim2(ctx)
            claim2 = Claim("2", claim2.statement, claim2.figure,
                           [untestable(c.name, c.statement, c.rule, skip["2"]) for c in claim2.checks])
            return [_claim1(ctx), claim2]
        return [_claim1(ctx), _claim2(ctx)]

    def section(self, ctx: Context, e: pd.DataFrame) -> tuple[list[str], tuple[str, ...]]:
        lines = []
        body = body_name(ctx)
        if body != PAPER_BODY:
            lines += [f"Body: {body}. Claim 1 (how K shapes learning the inverse map) applies to any body and is "
                      f"tested; claim 2 is {applicable(body)['2']}.", ""]
        for metric, title in (("rmse", "RMSE (rad) per stiffness and task, ignoring the first 25% of samples:"),
                              ("baseline_rmse", "Baseline: RMSE (rad) of holding the initial posture on the same "
                               "targets (what an attempt has to beat):")):
            r = e[e["metric"] == metric]
            if not len(r):
                continue
            joints = ordered(r["joint"].unique(), JOINT_ORDER)
            lines += [title, ""]
            rows = []
            for k in sorted(r["stiffness"].unique()):
                for task in ordered(r["task"].unique(), TASK_ORDER):
                    g = r[(r["stiffness"] == k) & (r["task"] == task)].set_index("joint")
                    if not len(g):
                        continue
                    n = int(g["n"].max())
                    rows.append([fk(k), task, n] + [cell(g.loc[j]) if j in g.index else "-" for j in joints])
            lines += md_table(["K (N/m)", "task", "n"] + [f"RMSE {j}" for j in joints], rows) + [""]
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
                row = [fk(k), int(g["n"].max())]
                for m, s in cols:
                    c = g[(g["metric"] == m) & (g["step"] == s)]
                    row.append(cell(c.iloc[0]) if len(c) else "-")
                rows.append(row)
            lines += md_table(["K (N/m)", "n"] + [f"{m} epoch {s}" for m, s in cols], rows) + [""]
        return lines, ("rmse", "baseline_rmse", "train_mse", "val_mse")

    def figures(self, ctx: Context, out_dir: Path) -> list[Figure]:
        plt = pyplot()
        import matplotlib.ticker

        figs = []
        s2 = ctx.summary[(ctx.summary["experiment"] == NAME) & (ctx.summary["metric"] == "train_mse")]
        if len(s2):
            ks = sorted(s2["stiffness"].unique())
            colors = k_colors(ks)
            fig, ax = plt.subplots(figsize=(7, 4.5))
            for k in ks:
                g = s2[s2["stiffness"] == k].sort_values("step")
                ax.plot(g["step"], g["mean"], color=colors[k], lw=1.8, marker="o", ms=3, label=f"K = {fk(k)}")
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
            figs.append(Figure(save_fig(fig, out_dir / "fig2_training_mse.png"),
                               "Fig. 2: training MSE of the inverse map per epoch, per K (mean, 95% CI)"))

        r3 = rmse_mean_joint(ctx.df, NAME)
        if len(r3):
            tasks = ordered(r3["task"].unique(), TASK_ORDER)
            ks = sorted(r3["stiffness"].unique())
            colors = k_colors(ks)
            fig, axes = plt.subplots(1, len(tasks), figsize=(max(5.0, 0.55 * len(ks) + 2) * len(tasks), 4.5),
                                     squeeze=False)
            # the joints the rows name (the leg's: hip and knee)
            rows = ctx.df[(ctx.df["experiment"] == NAME) & (ctx.df["metric"] == "rmse")]
            joints = [str(j) for j in rows["joint"].unique() if j != "mean"]
            for ax, task in zip(axes[0], tasks):
                t = r3[r3["task"] == task]
                data = [t[t["stiffness"] == k]["value"].to_numpy() for k in ks]
                pos = [i for i, d in enumerate(data) if d.size]
                bp = ax.boxplot([data[i] for i in pos], positions=pos, widths=0.6, patch_artist=True,
                                medianprops={"color": "black"})
                for patch, i in zip(bp["boxes"], pos):
                    patch.set_facecolor(colors[ks[i]])
                    patch.set_alpha(0.7)
                ax.set_xticks(range(len(ks)), [fk(k) for k in ks], rotation=45)
                ax.set_xlabel("tendon stiffness K (N/m)")
                ax.set_ylabel(f"RMSE (rad), mean of {' and '.join(joints)}" if len(joints) <= 2
                              else "RMSE (rad), mean of the joints")
                ax.set_title(f"{task}: tracking error per K")
                ax.grid(alpha=0.3, axis="y")
            fig.tight_layout()
            figs.append(Figure(save_fig(fig, out_dir / "fig3_rmse.png"),
                               "Fig. 3: RMSE (joint mean) per K, box plots over runs, one panel per task"))
        return figs


REPORT = StiffnessSweep()
