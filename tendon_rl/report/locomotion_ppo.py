"""Experiment 4, PPO locomotion on the gantry (paper Fig. 6; claim 5).

Rows: ``task`` = "locomotion", ``condition`` = ``joint`` = "", ``step`` = episode 1..E (the
same episodes for every run); per K, run and episode ``displacement`` (0.01 x the episode
return, 0.2 x the real 50-s displacement) and ``displacement_m`` (real chassis
displacement over the episode, m); a run whose simulation diverged has a ``diverged`` row
(value 1.0, step 0) and may have fewer episodes.

Besides the paper's statistics, the learning curves are compared the way the field now
expects (rliable, Agarwal et al. 2021): the interquartile mean with stratified-bootstrap
CIs, performance profiles and the probability of improvement between K values
(:mod:`tendon_rl.report.ppo_aggregates`).
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path
from typing import Sequence

import numpy as np
import pandas as pd

from tendon_rl.report import ppo_aggregates
from tendon_rl.report.claims import MID_RANGE, Check, Claim, mid_range_split, untestable, verdict
from tendon_rl.report.experiment import Context, ExperimentReport, Figure
from tendon_rl.report.fmt import cell, fk, md_table, num, p_text
from tendon_rl.report.plots import k_colors, pyplot, save_fig
from tendon_rl.report.schema import rows_text, validate_results
from tendon_rl.report.stats import bootstrap_ci, compare, summarize, wilson_ci

NAME = "locomotion_ppo"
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

_RUN_COLUMNS = ["stiffness", "run", "diverged", "n_episodes", "complete", "reached", "first_episode",
                "time_to_threshold", "last", "last_m", "last10", "last10_m", "auc"]


def episodes(df: pd.DataFrame) -> list[int]:
    """The episode numbers (``step``) of the PPO ``displacement`` rows, ascending."""
    d = df[(df["experiment"] == NAME) & (df["metric"] == "displacement")]
    return sorted(int(s) for s in d["step"].unique())


def last_window(n_episodes: int) -> int:
    """How many final episodes make up the last :data:`PPO_LAST_FRACTION` (at least 1; 0 without episodes)."""
    if n_episodes <= 0:
        return 0
    return max(1, math.ceil(n_episodes * PPO_LAST_FRACTION - 1e-9))


def _smoothing(n_episodes: int) -> int:
    """Window (episodes) of the centred moving average of Fig. 6a: about 2% of the episodes."""
    return max(1, round(n_episodes / 50))


def runs_table(df: pd.DataFrame) -> pd.DataFrame:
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
    e = df[(df["experiment"] == NAME) & df["metric"].isin(PPO_METRICS)]
    if not len(e):
        return pd.DataFrame(columns=_RUN_COLUMNS)
    dup = e.duplicated(["stiffness", "run", "metric", "step"], keep=False)
    if dup.any():
        raise ValueError(
            f"{NAME}: more than one value per (stiffness, run, metric, episode) at row(s) "
            f"{rows_text(e.index[dup])}")
    eps = episodes(e)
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
        w = last_window(n_eps)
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


#: (quantity of :func:`ppo_summary`, column of :func:`runs_table`) for the bootstrap rows.
_QUANTITIES = (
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
    runs = runs_table(df)
    rows = []
    for k, g in runs.groupby("stiffness", sort=True):
        n = len(g)
        for q, col in (("diverged_rate", "diverged"), ("threshold_reached_rate", "reached")):
            x = g[col].to_numpy(float)
            lo, hi = wilson_ci(int(x.sum()), n, level=level)
            rows.append((float(k), q, n, float(x.mean()), float(x.std(ddof=1)) if n > 1 else 0.0,
                         float(np.median(x)), lo, hi, "wilson"))
        for q, col in _QUANTITIES:
            v = g[col].dropna().to_numpy(float)
            if v.size == 0:
                continue
            lo, hi = bootstrap_ci(v, n_boot=n_boot, level=level, seed=seed)
            rows.append((float(k), q, int(v.size), float(v.mean()), float(v.std(ddof=1)) if v.size > 1 else 0.0,
                         float(np.median(v)), lo, hi, "bootstrap"))
    return pd.DataFrame(rows, columns=PPO_COLUMNS)


def _claim5(ctx: Context) -> Claim:
    df, n_boot, level, seed = ctx.df, ctx.n_boot, ctx.level, ctx.seed
    statement = "PPO learns faster and reaches higher reward at mid-range K."
    lo_mid, hi_mid = MID_RANGE
    thr, min_runs = PPO_THRESHOLD, PPO_MIN_RUNS
    common = (f"Displacement = 0.01 x episode return, one value per episode; only complete runs (a "
              f"displacement at every episode of the table) enter, paired by run index. Mid-range = "
              f"the K values in the table within [{fk(lo_mid)}, {fk(hi_mid)}] N/m; each run's "
              f"mid-range value is its mean over those K. Requires at least 3 K values, a lowest K "
              f"below {fk(lo_mid)} N/m, a highest K above {fk(hi_mid)} N/m, a K in the mid-range "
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
    rule_c = (f"{common} Time to displacement {fk(thr)} of a run = the first episode whose "
              f"displacement >= {fk(thr)}, or E + 1 (E = the last episode) for a run that never "
              f"reaches it (censored: a lower bound of its time). HOLDS if the share of runs that "
              f"reach {fk(thr)} at mid-range K (pooled over the mid-range K) is at least that at "
              f"the lowest and at the highest K, AND the mean time to {fk(thr)} at mid-range K is "
              f"lower than at both (run-paired {level:.0%} bootstrap CIs reported). Reported "
              f"alongside; it does not enter the verdict.")
    st_a = "Mid-range K reaches a higher final displacement than the lowest and the highest K."
    st_b = "Mid-range K learns faster: a larger area under the learning curve than the lowest and the highest K."
    st_c = f"At mid-range K, at least as many runs reach displacement {fk(thr)}, and sooner."
    runs = runs_table(df)
    eps = episodes(df)
    ks = sorted(runs["stiffness"].unique()) if len(runs) else []
    reason = ""
    if not len(runs):
        reason = f"no displacement or diverged rows in the {NAME} experiment"
    elif not eps:
        reason = f"no displacement rows in the {NAME} experiment (only diverged runs)"
    elif len(ks) < 3:
        reason = f"needs at least 3 stiffness values, the table has {len(ks)}"
    else:
        k_lo, k_hi, mid, reason = mid_range_split(ks, lo_mid, hi_mid)
        need = [k_lo] + mid + [k_hi]
        c = runs[runs["complete"]]
        n_complete = c.groupby("stiffness")["run"].nunique().reindex(ks).fillna(0).astype(int)
        paired_runs = sorted(set.intersection(*(set(c.loc[c["stiffness"] == k, "run"]) for k in need)))
        if not reason and len(paired_runs) < min_runs:
            reason = (f"needs at least {min_runs} runs complete at every K compared, the table has "
                      f"{len(paired_runs)} (complete runs per K: "
                      + ", ".join(f"{fk(k)}: {int(n_complete[k])}" for k in need) + ")")
    if reason:
        return Claim("5", statement, "Fig. 6", [untestable("5a", st_a, rule_a, reason),
                                                  untestable("5b", st_b, rule_b, reason),
                                                  untestable("5c", st_c, rule_c, reason, decisive=False)])

    sel = runs[runs["complete"] & runs["run"].isin(paired_runs)]

    def per_run(col: str) -> pd.DataFrame:
        return sel.pivot(index="run", columns="stiffness", values=col).loc[paired_runs, need]

    n_last = last_window(len(eps))
    div = runs[runs["diverged"]].groupby("stiffness").size()
    incomplete = runs[~runs["complete"]].groupby("stiffness").size()
    head = [f"mid-range K: {', '.join(fk(k) for k in mid)} N/m; lowest K {fk(k_lo)}, highest K "
            f"{fk(k_hi)}; {len(paired_runs)} runs complete at all of these K "
            f"(run ids {rows_text(paired_runs)}); episodes {eps[0]}..{eps[-1]} ({len(eps)}), last "
            f"{PPO_LAST_FRACTION:.0%} = the last {n_last}",
            "diverged runs: " + (", ".join(f"K = {fk(k)}: {int(d)}" for k, d in div.items()) or "none")
            + "; incomplete runs left out: "
            + (", ".join(f"K = {fk(k)}: {int(d)}" for k, d in incomplete.items()) or "none")]

    def against_ends(col: str, label: str, want_higher: bool) -> tuple[bool, list[str]]:
        w = per_run(col)
        midv = w[mid].mean(axis=1).to_numpy()
        ok, ev = True, [f"{label}, mean over runs per K: "
                        + ", ".join(f"{fk(k)}: {num(w[k].mean())}" for k in need)]
        for end_name, k_end in (("lowest", k_lo), ("highest", k_hi)):
            d = compare(midv, w[k_end].to_numpy(), n_boot, level, seed)
            good = (d.mean_diff > 0 and d.ci_lo > 0) if want_higher else (d.mean_diff < 0 and d.ci_hi < 0)
            ok &= good
            word = ("higher" if good else "not higher") if want_higher else ("lower" if good else "not lower")
            ev.append(f"{label}: mid-range {num(d.mean_a)} vs K = {fk(k_end)} ({end_name}) {num(d.mean_b)}; "
                      f"paired difference {num(d.mean_diff)} [{num(d.ci_lo)}, {num(d.ci_hi)}] (n = {d.n}, "
                      f"Wilcoxon {p_text(d.p)}{'; ' + d.note if d.note else ''}): {word}")
        return ok, ev

    ok_a, ev_a = against_ends("last10", f"final displacement (mean of the last {n_last} episodes)", True)
    _, ev_last = against_ends("last", f"last-episode displacement (episode {eps[-1]})", True)
    ev_a += [f"{e} (reported, not required)" for e in ev_last[1:]]
    chk_a = Check("5a", st_a, rule_a, verdict(ok_a), head + ev_a)
    ok_b, ev_b = against_ends("auc", "mean displacement over all episodes (area under the learning curve / E)", True)
    chk_b = Check("5b", st_b, rule_b, verdict(ok_b), head[:1] + ev_b)

    reach = per_run("reached").astype(bool)
    share = {"mid-range": float(reach[mid].to_numpy().mean()), "lowest": float(reach[k_lo].mean()),
             "highest": float(reach[k_hi].mean())}
    counts = {"mid-range": (int(reach[mid].to_numpy().sum()), reach[mid].size),
              "lowest": (int(reach[k_lo].sum()), len(reach)), "highest": (int(reach[k_hi].sum()), len(reach))}
    if not reach.to_numpy().any():
        chk_c = untestable("5c", st_c, rule_c, f"no run reaches displacement {fk(thr)} at the lowest, the "
                            f"mid-range or the highest K", decisive=False)
    else:
        ok_share = share["mid-range"] >= share["lowest"] and share["mid-range"] >= share["highest"]
        ev_c = [f"runs reaching {fk(thr)}: " + ", ".join(
            f"{name} {r}/{n} = {num(share[name], 3)}" for name, (r, n) in counts.items())
            + f"; mid-range at least both: {'yes' if ok_share else 'no'}"]
        w = per_run("time_to_threshold")
        midv = w[mid].mean(axis=1).to_numpy()
        ok_time = True
        for end_name, k_end in (("lowest", k_lo), ("highest", k_hi)):
            d = compare(midv, w[k_end].to_numpy(), n_boot, level, seed)
            ok_time &= d.mean_diff < 0
            ev_c.append(f"time to {fk(thr)} (censored at {eps[-1] + 1}): mid-range {num(d.mean_a)} vs K = "
                        f"{fk(k_end)} ({end_name}) {num(d.mean_b)} episodes; paired difference "
                        f"{num(d.mean_diff)} [{num(d.ci_lo)}, {num(d.ci_hi)}] (n = {d.n}, Wilcoxon {p_text(d.p)}"
                        f"{'; ' + d.note if d.note else ''}): {'sooner' if d.mean_diff < 0 else 'not sooner'}")
        chk_c = Check("5c", st_c, rule_c, verdict(ok_share and ok_time), ev_c, decisive=False)
    return Claim("5", statement, "Fig. 6", [chk_a, chk_b, chk_c])




def _table(ppo: pd.DataFrame, episodes: Sequence[int], level: float) -> list[str]:
    """The per-K table of :func:`ppo_summary` (``ppo``); ``episodes`` of the table, ascending."""
    ks = sorted(ppo["stiffness"].unique())
    thr = fk(PPO_THRESHOLD)
    n_last = last_window(len(episodes))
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
        row = [fk(k), n, n_complete, int(np.rint(dr["mean"] * n))]
        for q in ("last_displacement", "last_displacement_m", "last10_displacement", "auc_displacement"):
            if q in g.index:
                m = int(g.loc[q, "n"])
                row.append(cell(g.loc[q]) + ("" if m in (1, n_complete) else f" (n = {m})"))
            else:
                row.append("no complete run" if n_complete == 0 else "no value")
        row.append(f"{n_reached}/{n} [{num(rr['ci_lo'], 3)}, {num(rr['ci_hi'], 3)}]")
        if "first_episode_threshold" in g.index:
            f = g.loc["first_episode_threshold"]
            row.append(f"median {num(f['median'])}; {cell(f)}")
        else:
            row.append(f"no run reached {thr}")
        rows.append(row)
    lines += md_table(["K (N/m)", "runs", "complete", "diverged", "last-episode displacement",
                        "last-episode displacement (m)", f"displacement, last {n_last} episodes",
                        "displacement, all episodes", f"reached {thr} [{level:.0%} Wilson CI]",
                        f"first episode ≥ {thr}, runs that reached it"], rows) + [""]
    if never:
        lines += [f"No run reached displacement {thr} at K = {', '.join(fk(k) for k in never)} N/m "
                  f"within {len(episodes)} episodes (censored; left out of Fig. 6b).", ""]
    return lines


def _caption(ppo: pd.DataFrame, episodes: Sequence[int], level: float) -> str:
    """Caption of ``fig6_ppo.png``."""
    thr = fk(PPO_THRESHOLD)
    win = _smoothing(len(episodes))
    never = sorted(ppo.loc[(ppo["quantity"] == "threshold_reached_rate") & (ppo["mean"] == 0), "stiffness"])
    return (f"Fig. 6: PPO locomotion per K: (a) learning curve, displacement (0.01 × episode return) per "
            f"episode, mean over the runs with that episode and its {level:.0%} bootstrap CI band"
            + (f", both smoothed by a centred moving average over {win} episodes" if win > 1 else ", not smoothed")
            + f"; (b) first episode with displacement ≥ {thr}, box plot and points over the runs that "
            f"reached it, with reached / runs per K; (c) last-episode displacement over the complete runs"
            + (f"; no run reached {thr} at K = {', '.join(fk(k) for k in never)} N/m" if never else ""))


def _figure(ctx: Context, out_dir: Path) -> list[Figure]:
    """Fig. 6: (a) mean displacement per episode, one line per K with its 95% bootstrap CI band,
    both smoothed by a centred moving average over :func:`_smoothing` episodes (none below 75
    episodes); (b) box plot and points of the first episode whose displacement >= 9 over the
    runs that reach it, with reached / runs per K; (c) box plot and points of the last-episode
    displacement over complete runs. A K without a value in (b) or (c) is named in the panel."""
    df, summary = ctx.df, ctx.summary
    pr = runs_table(df)
    eps6 = episodes(df)
    if not (len(pr) and eps6):
        return []
    plt = pyplot()
    import matplotlib.ticker
    import matplotlib.transforms

    ks = sorted(pr["stiffness"].unique())
    colors = k_colors(ks)
    s6 = summary[(summary["experiment"] == NAME) & (summary["metric"] == "displacement")]
    if not len(s6):
        s6 = summarize(df[(df["experiment"] == NAME) & (df["metric"] == "displacement")])
    win = _smoothing(len(eps6))
    jitter = np.random.default_rng(0)  # fixed: the figure is a function of the table
    fig, axes = plt.subplots(1, 3, figsize=(3 * max(4.6, 0.45 * len(ks) + 2), 4.6))
    ax = axes[0]
    for k in ks:
        g = s6[s6["stiffness"] == k].groupby("step")[["mean", "ci_lo", "ci_hi"]].mean().sort_index()
        if not len(g):
            continue
        sm = g.rolling(win, center=True, min_periods=1).mean()
        ax.plot(sm.index, sm["mean"], color=colors[k], lw=1.6, label=f"K = {fk(k)}")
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
             f"(b) first episode with displacement ≥ {fk(PPO_THRESHOLD)}\n(top: runs reached / runs)",
             "episode", f"no run reached {fk(PPO_THRESHOLD)}"),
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
                       label=f"displacement {fk(PPO_THRESHOLD)}")
            ax.legend(fontsize=8, loc="best")
        ax.set_xticks(range(len(ks)), [fk(k) for k in ks], rotation=45)
        ax.set_xlim(-0.5, len(ks) - 0.5)
        ax.set_xlabel("tendon stiffness K (N/m)")
        ax.set_ylabel(ylabel)
        ax.set_title(title, fontsize=10)
        ax.grid(alpha=0.3, axis="y")
    fig.suptitle("PPO locomotion on the gantry per stiffness")
    fig.tight_layout()
    return [Figure(save_fig(fig, out_dir / "fig6_ppo.png"), _caption(ctx.tables["ppo.csv"], eps6, ctx.level))]


class LocomotionPPO(ExperimentReport):
    name = NAME

    def summaries(self, ctx: Context) -> dict[str, pd.DataFrame]:
        runs = runs_table(ctx.df)
        return {"ppo.csv": ppo_summary(ctx.df, n_boot=ctx.n_boot, level=ctx.level, seed=ctx.seed),
                **ppo_aggregates.tables(runs, ctx.n_boot, ctx.level, ctx.seed)}

    def claims(self, ctx: Context) -> list[Claim]:
        return [_claim5(ctx)]

    def section(self, ctx: Context, e: pd.DataFrame) -> tuple[list[str], tuple[str, ...]]:
        ppo = ctx.tables["ppo.csv"]
        if not len(ppo):
            return [], ()
        return (_table(ppo, episodes(ctx.df), ctx.level) + ppo_aggregates.section(ctx.tables, ctx.level),
                PPO_METRICS)

    def figures(self, ctx: Context, out_dir: Path) -> list[Figure]:
        return _figure(ctx, out_dir) + ppo_aggregates.figures(runs_table(ctx.df), ctx, out_dir)


REPORT = LocomotionPPO()
