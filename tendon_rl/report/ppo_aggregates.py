"""rliable's aggregate metrics of the PPO learning curves (Agarwal et al. 2021): per K the
interquartile mean (IQM) with its stratified-bootstrap CI, the performance profile, and the
probability of improvement between K values, each pair once.

The scores are per complete run (a displacement at every episode): the final displacement
(mean over the last 10 % of the episodes, the claim 5a quantity) and the mean displacement
over all episodes (the area under the learning curve / E, claim 5b). Runs are not paired here:
rliable compares the distributions of runs.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from tendon_rl.report.experiment import Context, Figure
from tendon_rl.report.fmt import ci_text, fk, md_table, num
from tendon_rl.report.plots import k_colors, pyplot, save_fig
from tendon_rl.report.stats import iqm_ci, performance_profile, probability_of_improvement

#: (name in the tables, column of the PPO runs table, what it is)
SCORES = (("last10_displacement", "last10", "final displacement (mean of the last 10% of the episodes)"),
          ("auc_displacement", "auc", "mean displacement over all episodes (area under the curve / E)"))
IQM_COLUMNS = ["score", "stiffness", "n", "iqm", "ci_lo", "ci_hi"]
IMPROVEMENT_COLUMNS = ["score", "a", "b", "n_a", "n_b", "p_a_over_b", "ci_lo", "ci_hi"]
#: Points of the performance profile's score axis.
PROFILE_POINTS = 101


def _scores(runs: pd.DataFrame, col: str) -> dict[float, np.ndarray]:
    """Per K, the score of each complete run (K without one left out)."""
    c = runs[runs["complete"].astype(bool)]
    out = {float(k): g[col].to_numpy(float) for k, g in c.groupby("stiffness", sort=True)}
    return {k: v for k, v in out.items() if v.size}


def tables(runs: pd.DataFrame, n_boot: int, level: float, seed: int) -> dict[str, pd.DataFrame]:
    """``ppo_iqm.csv`` (:data:`IQM_COLUMNS`: IQM per score and K) and ``ppo_improvement.csv``
    (:data:`IMPROVEMENT_COLUMNS`: P(a run at K = a scores higher than one at K = b), a < b)."""
    iqm, poi = [], []
    for name, col, _ in SCORES:
        by_k = _scores(runs, col)
        for k, v in by_k.items():
            point, lo, hi = iqm_ci(v, n_boot=n_boot, level=level, seed=seed)
            iqm.append((name, k, v.size, point, lo, hi))
        ks = list(by_k)
        for i, a in enumerate(ks):
            for b in ks[i + 1:]:
                point, lo, hi = probability_of_improvement(by_k[a], by_k[b], n_boot=n_boot, level=level, seed=seed)
                poi.append((name, a, b, by_k[a].size, by_k[b].size, point, lo, hi))
    return {"ppo_iqm.csv": pd.DataFrame(iqm, columns=IQM_COLUMNS),
            "ppo_improvement.csv": pd.DataFrame(poi, columns=IMPROVEMENT_COLUMNS)}


def section(tables_: dict[str, pd.DataFrame], level: float) -> list[str]:
    """The report's lines on the IQM and the probability of improvement."""
    iqm, poi = tables_["ppo_iqm.csv"], tables_["ppo_improvement.csv"]
    if not len(iqm):
        return []
    lines = [f"Aggregate metrics (rliable): interquartile mean (IQM: the mean of the middle 50% of the "
             f"complete runs) with its {level:.0%} stratified-bootstrap percentile CI, and the probability "
             f"of improvement P(a > b) that a run at K = a scores higher than one at K = b (ties count "
             f"1/2), with its {level:.0%} CI (each K's runs resampled independently). Scores: "
             + "; ".join(f"{name} = {what}" for name, _, what in SCORES) + ".", ""]
    rows = []
    for k in sorted(iqm["stiffness"].unique()):
        g = iqm[iqm["stiffness"] == k].set_index("score")
        row = [fk(k), int(g["n"].max())]
        for name, _, _ in SCORES:
            r = g.loc[name]
            row.append(f"{num(r['iqm'])} {ci_text(r['ci_lo'], r['ci_hi'], int(r['n']))}")
        rows.append(row)
    lines += md_table(["K (N/m)", "complete runs"] + [f"IQM {name}" for name, _, _ in SCORES], rows) + [""]
    if len(poi):
        first = poi[poi["score"] == SCORES[0][0]].reset_index(drop=True)
        rows = []
        for i, x in first.iterrows():
            row = [fk(x["a"]), fk(x["b"]), f"{int(x['n_a'])}, {int(x['n_b'])}"]
            for name, _, _ in SCORES:
                y = poi[(poi["score"] == name) & (poi["a"] == x["a"]) & (poi["b"] == x["b"])].iloc[0]
                ci = "" if y["n_a"] == y["n_b"] == 1 else f" [{num(y['ci_lo'], 3)}, {num(y['ci_hi'], 3)}]"
                row.append(f"{num(y['p_a_over_b'], 3)}{ci}")
            rows.append(row)
        lines += ["Probability of improvement, each pair of K values once (P(b > a) = 1 - P(a > b)):", ""]
        lines += md_table(["a (N/m)", "b (N/m)", "runs (a, b)"] + [f"P(a > b), {name}" for name, _, _ in SCORES],
                          rows) + [""]
    return lines


def figures(runs: pd.DataFrame, ctx: Context, out_dir: Path) -> list[Figure]:
    """``fig6_performance_profile.png``: rliable's performance profile of the final displacement,
    the fraction of runs at each K scoring above tau, with its pointwise bootstrap band."""
    name, col, what = SCORES[0]
    by_k = _scores(runs, col)
    if not by_k:
        return []
    plt = pyplot()
    from rliable import plot_utils  # with seaborn: imported only to draw this figure

    allv = np.concatenate(list(by_k.values()))
    lo, hi = float(allv.min()), float(allv.max())
    pad = 0.05 * (hi - lo) if hi > lo else 1.0
    taus = np.linspace(lo - pad, hi + pad, PROFILE_POINTS)
    labels = {k: f"K = {fk(k)}" for k in by_k}
    colors = k_colors(list(by_k))
    profiles, cis = {}, {}
    for k, v in by_k.items():
        p, p_lo, p_hi = performance_profile(v, taus, n_boot=ctx.n_boot, level=ctx.level, seed=ctx.seed)
        profiles[labels[k]], cis[labels[k]] = p, np.vstack([p_lo, p_hi])
    fig, ax = plt.subplots(figsize=(7, 4.5))
    plot_utils.plot_performance_profiles(profiles, taus, performance_profile_cis=cis, ax=ax,
                                         colors={labels[k]: colors[k] for k in by_k},
                                         xlabel=r"final displacement $\tau$ (0.01 × episode return)",
                                         ylabel=r"fraction of runs with score $> \tau$",
                                         labelsize="medium", ticklabelsize="medium")
    ax.legend(title="stiffness (N/m)", fontsize=8, title_fontsize=8, loc="upper right")
    ax.set_title(f"PPO performance profiles ({ctx.level:.0%} bootstrap band)", fontsize=10)
    caption = (f"Fig. 6 (rliable): performance profile per K of the {what}: the fraction of complete runs "
               f"scoring above tau, with its pointwise {ctx.level:.0%} bootstrap band")
    return [Figure(save_fig(fig, out_dir / "fig6_performance_profile.png"), caption)]
