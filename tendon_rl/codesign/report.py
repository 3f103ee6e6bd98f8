"""What a search found, from its rows alone: the best candidate, the grid's best uniform K,
the held-out comparison with paired bootstrap CIs (``summary.json``), ``report.md`` and
the figures.

Everything here is a function of ``results.csv`` (and the config): a resumed search,
whose rows are the same, gets the same summary byte for byte.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from tendon_rl.codesign.evaluation import DIVERGED_RMSE, condition, stiffness_of_condition
from tendon_rl.files import write_atomic
from tendon_rl.report.fmt import md_table, num
from tendon_rl.report.plots import pyplot, save_fig
from tendon_rl.report.stats import bootstrap_ci, paired_bootstrap_ci

N_BOOT, LEVEL, BOOT_SEED = 2000, 0.95, 0
SEARCH, GRID, HELDOUT = "codesign", "codesign_grid", "codesign_heldout"
FIGURES = ("best_so_far.png", "candidates.png", "heldout.png")


def objective_table(results: pd.DataFrame, experiment: str) -> pd.DataFrame:
    """Per evaluated (generation, candidate), in the order evaluated: its mean RMSE over runs
    and both joints (``objective``, rad), its runs and its stiffness ``k0, k1, k2``."""
    r = results[(results.experiment == experiment) & (results.metric == "rmse") & (results.joint == "mean")]
    t = r.groupby(["step", "condition"], sort=False)["value"].agg(objective="mean", runs="size").reset_index()
    ks = np.array([stiffness_of_condition(c) for c in t.condition]).reshape(len(t), 3)
    return t.assign(k0=ks[:, 0], k1=ks[:, 1], k2=ks[:, 2])


def best_candidate(results: pd.DataFrame) -> dict:
    """The searched candidate of lowest objective (the first evaluated, on a tie)."""
    t = objective_table(results, SEARCH)
    b = t.loc[t.objective.idxmin()]
    return {"stiffness": [float(b.k0), float(b.k1), float(b.k2)], "generation": int(b.step),
            "training_mean": float(b.objective), "condition": str(b.condition)}


def best_grid(results: pd.DataFrame) -> dict:
    """The uniform K of the grid of lowest objective on generation 0's seeds."""
    t = objective_table(results, GRID)
    b = t.loc[t.objective.idxmin()]
    return {"stiffness": float(b.k0), "training_mean": float(b.objective), "condition": str(b.condition)}


def heldout_values(results: pd.DataFrame, stiffness) -> np.ndarray:
    """The held-out runs' mean RMSE (both joints) of one stiffness vector, in run order."""
    r = results[(results.experiment == HELDOUT) & (results.metric == "rmse") & (results.joint == "mean")
                & (results.condition == condition(stiffness))]
    return r.sort_values("run")["value"].to_numpy(float)


def _mean_ci(values: np.ndarray) -> dict:
    lo, hi = bootstrap_ci(values, n_boot=N_BOOT, level=LEVEL, seed=BOOT_SEED)
    return {"mean": float(values.mean()), "ci": [lo, hi]}


def _diff(a: np.ndarray, b: np.ndarray) -> dict:
    lo, hi = paired_bootstrap_ci(a, b, n_boot=N_BOOT, level=LEVEL, seed=BOOT_SEED)
    return {"mean": float((a - b).mean()), "ci": [lo, hi]}


def summarize(results: pd.DataFrame, cfg) -> dict:
    """``summary.json``: the best candidate, and the held-out comparison, each a mean with its
    bootstrap CI over the held-out runs. All three intervals draw the same resamples of the
    runs (one seed, equal sizes), so they are paired, as are the differences' intervals."""
    best, grid = best_candidate(results), best_grid(results)
    values = {"best": heldout_values(results, best["stiffness"]),
              "grid_best": heldout_values(results, [grid["stiffness"]] * 3),
              "k0": heldout_values(results, [0.0] * 3)}
    h = {name: _mean_ci(v) for name, v in values.items()}
    h["grid_best"] = {"stiffness": grid["stiffness"], **h["grid_best"]}
    grid_table = objective_table(results, GRID)
    return {
        "objective": cfg.objective, "optimizer": cfg.optimizer if cfg.optimizer == "cma" else f"optuna-{cfg.sampler}",
        "unit": "rad: RMSE of the attempt, mean over runs and both joints (lower is better)",
        "best": {k: best[k] for k in ("stiffness", "generation", "training_mean")},
        "heldout": {"runs": int(cfg.heldout_runs), **h,
                    "best_minus_grid_best": _diff(values["best"], values["grid_best"]),
                    "best_minus_k0": _diff(values["best"], values["k0"]),
                    "ci": f"{LEVEL:.0%} percentile bootstrap over the held-out runs (scipy.stats.bootstrap, "
                          f"{N_BOOT} resamples, seed {BOOT_SEED}), paired: the same resamples of the runs for all"},
        "grid": {"runs": int(cfg.runs), "seeds": "generation 0's",
                 "objective": {f"{k:g}": float(v) for k, v in zip(grid_table.k0, grid_table.objective)}},
        "evaluations": int(cfg.generations * cfg.popsize), "generations": int(cfg.generations),
        "popsize": int(cfg.popsize), "runs": int(cfg.runs),
    }


# --- figures -------------------------------------------------------------------------

def _best_so_far(t: pd.DataFrame, path: Path) -> None:
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6, 3.8))
    n = np.arange(1, len(t) + 1)
    ax.scatter(n, t.objective, s=12, c="0.6", label="candidate (its generation's seeds)")
    ax.step(n, np.minimum.accumulate(t.objective.to_numpy()), where="post", color="C3", label="best so far")
    ax.set(xlabel="evaluations (candidates scored)", ylabel="mean RMSE (rad)", title="search")
    ax.legend()
    save_fig(fig, path)


def _candidates(t: pd.DataFrame, best: dict, path: Path) -> None:
    plt = pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(13, 4))
    for ax, (a, b) in zip(axes, [("k0", "k1"), ("k0", "k2"), ("k1", "k2")]):
        sc = ax.scatter(t[a], t[b], c=t.objective, cmap="viridis_r", s=18)
        ax.scatter([best["stiffness"][int(a[1])]], [best["stiffness"][int(b[1])]], marker="*", s=200,
                   facecolor="none", edgecolor="C3", label="best")
        ax.set(xlabel=f"K of T{a[1]} (N/m)", ylabel=f"K of T{b[1]} (N/m)")
    axes[0].legend(loc="best")
    fig.colorbar(sc, ax=axes, label="mean RMSE (rad)")
    save_fig(fig, path)


def _heldout(results: pd.DataFrame, summary: dict, path: Path) -> None:
    plt = pyplot()
    h = summary["heldout"]
    names = {"best": "best candidate\n" + condition(summary["best"]["stiffness"]),
             "grid_best": f"best uniform K\n{h['grid_best']['stiffness']:g}", "k0": "K = 0"}
    ks = {"best": summary["best"]["stiffness"], "grid_best": [h["grid_best"]["stiffness"]] * 3, "k0": [0.0] * 3}
    fig, ax = plt.subplots(figsize=(6, 4))
    values = np.array([heldout_values(results, ks[n]) for n in names])
    ax.plot(np.arange(3), values, color="0.8", lw=0.8, zorder=1)  # one line per held-out run (paired)
    for i, n in enumerate(names):
        lo, hi = h[n]["ci"]
        ax.errorbar([i], [h[n]["mean"]], yerr=[[h[n]["mean"] - lo], [hi - h[n]["mean"]]], fmt="o", color="C0",
                    capsize=5, zorder=2)
    ax.set_xticks(range(3), list(names.values()))
    ax.set(ylabel="mean RMSE (rad)", title=f"held-out, {h['runs']} runs: mean and {LEVEL:.0%} bootstrap CI")
    save_fig(fig, path)


# --- report --------------------------------------------------------------------------

def _ci(d: dict) -> str:
    return f"{num(d['mean'])} [{num(d['ci'][0])}, {num(d['ci'][1])}]"


def _verdict(name: str, d: dict) -> str:
    lo, hi = d["ci"]
    if hi < 0:
        return f"the best candidate is better than {name} (CI of the difference below 0)"
    if lo > 0:
        return f"the best candidate is worse than {name} (CI of the difference above 0)"
    return f"no difference from {name} is resolved (the CI of the difference holds 0)"


def write_report(out: Path, results: pd.DataFrame, summary: dict, timing: dict, cfg) -> None:
    """``report.md`` and the figures into ``out``."""
    t = objective_table(results, SEARCH)
    _best_so_far(t, out / FIGURES[0])
    _candidates(t, summary["best"], out / FIGURES[1])
    _heldout(results, summary, out / FIGURES[2])
    h, b = summary["heldout"], summary["best"]
    diverged = int(((results.metric == "diverged")).sum())
    lines = [f"# Co-design: tendon stiffness for G2P's {cfg.objective} attempt", "",
             f"{summary['optimizer']} over K of T0, T1, T2 in [{cfg.range[0]:g}, {cfg.range[1]:g}] N/m: "
             f"{cfg.generations} generations x {cfg.popsize} candidates = {summary['evaluations']} evaluations, "
             f"each {cfg.runs} G2P runs (Experiment 1's protocol: babble, fit the map, one {cfg.objective} "
             "attempt). The candidates of a generation share its seeds (common random numbers); the seeds "
             "change every generation, and none is a held-out seed. Objective: the attempt's RMSE, mean over "
             "runs and both joints (rad, lower is better)"
             + (f"; a diverged run counts as {DIVERGED_RMSE:.4g} rad ({diverged} run(s) diverged)." if diverged
                else "."), "",
             "## Held-out test", "",
             f"{h['runs']} held-out runs (run i is Experiment 1's run i with seed={cfg.seed}), the same runs for "
             "all three; mean [95 % paired bootstrap CI]:", ""]
    lines += md_table(["", "K (N/m, T0/T1/T2)", "held-out mean RMSE (rad)"], [
        ["best candidate", condition(b["stiffness"]).removeprefix("K="), _ci(h["best"])],
        ["best uniform K of the grid", f"{h['grid_best']['stiffness']:g} (all)", _ci(h["grid_best"])],
        ["K = 0", "0/0/0", _ci(h["k0"])],
        ["best - grid best", "", _ci(h["best_minus_grid_best"])],
        ["best - K = 0", "", _ci(h["best_minus_k0"])]])
    lines += ["", f"So {_verdict('the best uniform K', h['best_minus_grid_best'])}, and "
              f"{_verdict('K = 0', h['best_minus_k0'])}.", "",
              f"The best candidate was found in generation {b['generation']} with a training mean of "
              f"{num(b['training_mean'])} rad (on that generation's {cfg.runs} seeds: selected as the lowest of "
              "many noisy estimates, so optimistic; the held-out value is the one to compare).", "",
              f"## The uniform grid on the training seeds ({summary['grid']['runs']} runs: generation 0's seeds)", ""]
    lines += md_table(["K (N/m)", "mean RMSE (rad)"], [[k, num(v)] for k, v in summary["grid"]["objective"].items()])
    lines += ["", "## Generations", ""]
    rows = []
    for g, part in t.groupby("step", sort=True):
        so_far = t[t.step <= g].objective.min()
        tm = timing.get(str(g), {})
        rows.append([g, len(part), num(part.objective.min()), num(part.objective.mean()), num(so_far),
                     f"{tm.get('physics_s', float('nan')):.1f}", f"{tm.get('training_s', float('nan')):.1f}"])
    lines += md_table(["generation", "candidates", "best", "mean", "best so far", "physics (s)", "training (s)"],
                      rows)
    lines += ["", "(physics: babbling and the attempt, all of the generation's runs in one batched simulation; "
              "training: the ensemble fit of their inverse maps; generation 0 also scores the grid.)", "",
              "## Figures", "", "- `best_so_far.png`: each candidate's objective and the best so far, against "
              "evaluations", "- `candidates.png`: the candidates in K space (pairs of tendons), coloured by "
              "objective", "- `heldout.png`: the held-out comparison (grey: one line per held-out run)", ""]
    write_atomic(out / "report.md", "\n".join(lines))
