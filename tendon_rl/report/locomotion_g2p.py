"""Experiment 3, G2P locomotion on the walk body (paper Fig. 5; claim 4).

Rows: ``task`` = "walk", ``condition`` = ``joint`` = "", ``step`` = 0; per K and run:
``success`` (1.0 / 0.0: the best features, re-run, reach the configured threshold, 3 m by
default), ``exploration_attempts`` (1..100), ``reward`` (final chassis x, m) and ``energy``
(sum of activation squared over the attempt) of that re-run, present only for runs that
found features with a positive reward; a run whose simulation diverged has a single
``diverged`` row (value 1.0).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np
import pandas as pd

from tendon_rl.report.claims import MID_RANGE, Check, Claim, untestable, verdict
from tendon_rl.report.experiment import Context, ExperimentReport, Figure
from tendon_rl.report.fmt import cell, fk, md_table, num
from tendon_rl.report.plots import pyplot, save_fig
from tendon_rl.report.schema import rows_text, validate_results
from tendon_rl.report.stats import bootstrap_ci, unpaired_bootstrap_ci, wilson_ci

NAME = "locomotion_g2p"
#: Metrics of the locomotion experiment, one value per (stiffness, run).
LOCOMOTION_METRICS = ("success", "exploration_attempts", "reward", "energy", "diverged")
#: Columns of :func:`locomotion_summary`.
LOCOMOTION_COLUMNS = ["stiffness", "quantity", "n", "mean", "std", "ci_lo", "ci_hi", "ci_method"]
#: Claim 4a: "succeeds" at a K = a success rate of at least this.
LOCOMOTION_MIN_RATE = 0.5
#: Claim 4b: a K enters the energy comparison with at least this many successful runs.
LOCOMOTION_MIN_SUCCESSES = 3

_RUN_COLUMNS = ["stiffness", "run", "diverged", "success", "exploration_attempts", "reward", "energy"]


def success_threshold(config: Mapping) -> float | None:
    """The walk distance (m) a run had to reach to succeed, as the experiment recorded it: the one
    ``threshold`` among the config's sections (the walk search's); None if it recorded none."""
    found = [v["threshold"] for v in config.values() if isinstance(v, Mapping) and "threshold" in v]
    return float(found[0]) if len(found) == 1 else None


def _runs(df: pd.DataFrame) -> pd.DataFrame:
    """One row per (stiffness, run) of the locomotion experiment, in (stiffness, run) order.

    Columns: stiffness, run, ``diverged`` and ``success`` (bool; a diverged run is not
    successful), ``exploration_attempts``, ``reward``, ``energy`` (float, NaN where the run
    has no such row: internal only, every caller drops the NaN). A run counts when it has a
    ``success`` or a ``diverged`` row. Raises ``ValueError`` for a ``success`` value other
    than 0 or 1, or for a (stiffness, run, metric) given more than once.
    """
    e = df[(df["experiment"] == NAME) & df["metric"].isin(LOCOMOTION_METRICS)]
    if not len(e):
        return pd.DataFrame(columns=_RUN_COLUMNS)
    bad = (e["metric"] == "success") & ~e["value"].isin([0.0, 1.0])
    if bad.any():
        raise ValueError(
            f"{NAME}: 'success' must be 1.0 or 0.0; row(s) {rows_text(e.index[bad])} hold "
            f"{sorted(set(e.loc[bad, 'value'].tolist()))[:5]}")
    dup = e.duplicated(["stiffness", "run", "metric"], keep=False)
    if dup.any():
        raise ValueError(
            f"{NAME}: more than one value per (stiffness, run, metric) at row(s) "
            f"{rows_text(e.index[dup])}")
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
    runs = _runs(df)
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


def _claim4(ctx: Context) -> Claim:
    level = ctx.level
    statement = "G2P locomotion succeeds except at very high K; energy is lowest at mid-range K."
    lo_mid, hi_mid = MID_RANGE
    min_rate, min_succ = LOCOMOTION_MIN_RATE, LOCOMOTION_MIN_SUCCESSES
    rule_a = (f"Success rate per K = successful runs / runs at that K (a run whose simulation "
              f"diverged counts as not successful), with its {level:.0%} Wilson score interval. "
              f"Requires at least 3 K values and a highest K above {fk(hi_mid)} N/m (the 'very "
              f"high' K). HOLDS if the success rate at every K below the highest K is >= "
              f"{min_rate:g}, AND the success rate at the highest K is lower than the highest "
              f"success rate among the other K values. Whether the Wilson intervals of the highest "
              f"K and of that best other K overlap is reported, not required.")
    rule_b = (f"Energy = sum of activation squared over the attempt, averaged over the successful "
              f"runs (success = 1) at each K only. A K is eligible with at least {min_succ} "
              f"successful runs that have an energy value. Requires at least 3 K values, a lowest "
              f"K below {fk(lo_mid)} N/m that is eligible, and an eligible K in the mid-range "
              f"[{fk(lo_mid)}, {fk(hi_mid)}] N/m. HOLDS if the eligible K with the lowest mean "
              f"energy lies in the mid-range AND its mean energy is lower than at the lowest K, "
              f"with the {level:.0%} bootstrap CI of the difference (that K minus the lowest K) "
              f"entirely below 0. The CI is unpaired (each K's successful runs resampled "
              f"independently), because the sets of successful runs differ between K.")
    st_a = "Locomotion succeeds at every K below the highest K, and less often at the highest K."
    st_b = "Over successful runs, mean energy is lowest at a mid-range K (and lower than at the lowest K)."
    runs = _runs(ctx.df)
    ks = sorted(runs["stiffness"].unique()) if len(runs) else []
    reason = ""
    if not len(runs):
        reason = f"no success or diverged rows in the {NAME} experiment"
    elif len(ks) < 3:
        reason = f"needs at least 3 stiffness values, the table has {len(ks)}"
    if reason:
        return Claim("4", statement, "Fig. 5", [untestable("4a", st_a, rule_a, reason),
                                                  untestable("4b", st_b, rule_b, reason)])
    k_lo, k_hi = ks[0], ks[-1]
    by_k = {k: runs[runs["stiffness"] == k] for k in ks}

    if not k_hi > hi_mid:
        chk_a = untestable("4a", st_a, rule_a, f"the highest K in the table ({fk(k_hi)}) is not above the mid-range")
    else:
        n = {k: len(g) for k, g in by_k.items()}
        s = {k: int(g["success"].sum()) for k, g in by_k.items()}
        rate = {k: s[k] / n[k] for k in ks}
        ci = {k: wilson_ci(s[k], n[k], level=level) for k in ks}
        div = {k: int(g["diverged"].sum()) for k, g in by_k.items()}
        ev = [f"success rate per K (successful / runs, {level:.0%} Wilson CI): " + ", ".join(
            f"{fk(k)}: {s[k]}/{n[k]} = {num(rate[k], 3)} [{num(ci[k][0], 3)}, {num(ci[k][1], 3)}]" for k in ks)]
        ev.append("diverged runs (counted as not successful): "
                  + (", ".join(f"K = {fk(k)}: {d}" for k, d in div.items() if d) or "none"))
        below = [k for k in ks[:-1] if rate[k] < min_rate]
        ok1 = not below
        ev.append(f"every K below {fk(k_hi)} has a success rate >= {min_rate:g}: "
                  + ("yes" if ok1 else "no (" + ", ".join(f"K = {fk(k)}: {num(rate[k], 3)}" for k in below) + ")"))
        best = max(ks[:-1], key=lambda k: rate[k])
        ok2 = rate[k_hi] < rate[best]
        overlap = ci[k_hi][1] >= ci[best][0] and ci[best][1] >= ci[k_hi][0]
        ev.append(f"highest K = {fk(k_hi)}: {num(rate[k_hi], 3)} vs the best other K = {fk(best)}: "
                  f"{num(rate[best], 3)}; lower: {'yes' if ok2 else 'no'}; their Wilson intervals "
                  f"{'overlap' if overlap else 'do not overlap'} (reported, not required)")
        chk_a = Check("4a", st_a, rule_a, verdict(ok1 and ok2), ev)

    energy = {k: g.loc[g["success"].to_numpy(), "energy"].dropna().to_numpy(float) for k, g in by_k.items()}
    eligible = [k for k in ks if energy[k].size >= min_succ]
    mid = [k for k in eligible if lo_mid <= k <= hi_mid]
    counts = ", ".join(f"{fk(k)}: {energy[k].size}" for k in ks)
    if not k_lo < lo_mid:
        chk_b = untestable("4b", st_b, rule_b, f"the lowest K in the table ({fk(k_lo)}) is not below the mid-range")
    elif k_lo not in eligible:
        chk_b = untestable("4b", st_b, rule_b,
                           f"the lowest K ({fk(k_lo)}) has {energy[k_lo].size} successful run(s) with an "
                           f"energy value, needs {min_succ}")
    elif not mid:
        chk_b = untestable("4b", st_b, rule_b,
                           f"no mid-range K has {min_succ} or more successful runs with an energy value "
                           f"(per K: {counts})")
    else:
        means = {k: float(energy[k].mean()) for k in eligible}
        ev = ["mean energy over successful runs per eligible K: "
              + ", ".join(f"{fk(k)}: {num(means[k])} (n = {energy[k].size})" for k in eligible)]
        left = [k for k in ks if k not in eligible]
        if left:
            ev.append(f"not eligible (fewer than {min_succ} successful runs): "
                      + ", ".join(f"{fk(k)} (n = {energy[k].size})" for k in left))
        k_min = min(eligible, key=lambda k: means[k])
        in_mid = lo_mid <= k_min <= hi_mid
        ev.append(f"lowest mean energy at K = {fk(k_min)}; in the mid-range: {'yes' if in_mid else 'no'}")
        k_cmp = k_min if in_mid else min(mid, key=lambda k: means[k])
        d = means[k_cmp] - means[k_lo]
        lo, hi = unpaired_bootstrap_ci(energy[k_cmp], energy[k_lo], n_boot=ctx.n_boot, level=level, seed=ctx.seed)
        lower = d < 0 and hi < 0
        ev.append(f"{'' if in_mid else 'best mid-range '}K = {fk(k_cmp)} minus K = {fk(k_lo)} (lowest): "
                  f"{num(d)} [{num(lo)}, {num(hi)}] (unpaired bootstrap, n = {energy[k_cmp].size} and "
                  f"{energy[k_lo].size}): {'lower' if lower else 'not lower'}")
        chk_b = Check("4b", st_b, rule_b, verdict(in_mid and lower), ev)
    return Claim("4", statement, "Fig. 5", [chk_a, chk_b])


def _table(loc: pd.DataFrame, level: float) -> list[str]:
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
        row = [fk(k), n, n_succ, f"{num(sr['mean'])} [{num(sr['ci_lo'])}, {num(sr['ci_hi'])}]"]
        for q in ("reward_successful", "energy_successful"):
            if q in g.index:
                m = int(g.loc[q, "n"])
                row.append(cell(g.loc[q]) + (f" (n = {m})" if m > 1 else ""))  # cell() says n = 1 itself
            else:
                row.append("no successful run" if n_succ == 0 else "no value")
        row.append(cell(g.loc["exploration_attempts"]) if "exploration_attempts" in g.index else "-")
        row.append(int(np.rint(dr["mean"] * n)))
        rows.append(row)
    lines += md_table(["K (N/m)", "runs", "successful", f"success rate [{level:.0%} Wilson CI]",
                       "reward (m), successful runs", "energy, successful runs",
                       "exploration attempts, all runs", "diverged"], rows) + [""]
    if none:
        lines += [f"No successful run at K = {', '.join(fk(k) for k in none)} N/m: no reward or "
                  f"energy there (left out of Fig. 5b and 5c).", ""]
    return lines


class LocomotionG2P(ExperimentReport):
    name = NAME

    def summaries(self, ctx: Context) -> dict[str, pd.DataFrame]:
        return {"locomotion.csv": locomotion_summary(ctx.df, n_boot=ctx.n_boot, level=ctx.level, seed=ctx.seed)}

    def claims(self, ctx: Context) -> list[Claim]:
        return [_claim4(ctx)]

    def section(self, ctx: Context, e: pd.DataFrame) -> tuple[list[str], tuple[str, ...]]:
        loc = ctx.tables["locomotion.csv"]
        if not len(loc):
            return [], ()
        return _table(loc, ctx.level), LOCOMOTION_METRICS

    def figures(self, ctx: Context, out_dir: Path) -> list[Figure]:
        loc = ctx.tables["locomotion.csv"]
        if not len(loc):
            return []
        plt = pyplot()
        import matplotlib.transforms

        level = ctx.level
        threshold = success_threshold(ctx.config)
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
                if q == "reward_successful" and threshold is not None:
                    ax.axhline(threshold, color="grey", ls="--", lw=1,
                               label=f"success threshold ({fk(threshold)} m)")
                    ax.legend(fontsize=8, loc="lower right")
            ax.set_xticks(range(len(ks)), [fk(k) for k in ks], rotation=45)
            ax.set_xlim(-0.5, len(ks) - 0.5)
            ax.set_xlabel("tendon stiffness K (N/m)")
            ax.set_ylabel(ylabel)
            ax.set_title(title, fontsize=10)
            ax.grid(alpha=0.3)
        fig.suptitle("G2P locomotion on the walk body per stiffness")
        fig.tight_layout()
        no_success = sorted(loc.loc[(loc["quantity"] == "success_rate") & (loc["mean"] == 0), "stiffness"])
        caption = (f"Fig. 5: G2P locomotion per K: (a) success rate ({level:.0%} Wilson CI), "
                   f"(b) reward and (c) energy, mean over the successful runs ({level:.0%} bootstrap CI)"
                   + (f"; no successful run at K = {', '.join(fk(k) for k in no_success)} N/m, "
                      "left out of (b) and (c)" if no_success else "")
                   + (f"; dashed: the success threshold the experiment was run with, {fk(threshold)} m"
                      if threshold is not None else "; the success threshold was not recorded, none drawn"))
        return [Figure(save_fig(fig, out_dir / "fig5_locomotion.png"), caption)]


REPORT = LocomotionG2P()
