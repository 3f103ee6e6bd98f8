"""What a search found, from its rows alone: the best of each generation scored again on shared
fresh seeds and the best of those, the grid's best uniform K,
the held-out comparison with paired bootstrap CIs (``summary.json``), ``report.md`` and
the figures.

Everything here is a function of ``results.csv`` (and the config): a resumed search,
whose rows are the same, gets the same summary byte for byte.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from tendon_rl.codesign.config import tendons
from tendon_rl.codesign.evaluation import DIVERGED_RMSE, condition, stiffness_of_condition, walk_objective
from tendon_rl.files import write_atomic
from tendon_rl.report.fmt import md_table, num
from tendon_rl.report.plots import pyplot, save_fig
from tendon_rl.report.stats import bootstrap_ci, paired_bootstrap_ci

N_BOOT, LEVEL, BOOT_SEED = 2000, 0.95, 0
SEARCH, GRID, RESCORE, HELDOUT = "codesign", "codesign_grid", "codesign_rescore", "codesign_heldout"
FIGURES = ("best_so_far.png", "candidates.png", "heldout.png")


def _per_run(results: pd.DataFrame, experiment: str, metric: str) -> pd.DataFrame:
    r = results[(results.experiment == experiment) & (results.metric == metric)]
    return r[r.joint == "mean"] if metric == "rmse" else r


def objective_table(results: pd.DataFrame, experiment: str) -> pd.DataFrame:
    """Per evaluated (generation, candidate), in the order evaluated: its ``objective`` (the mean
    RMSE over runs and joints, rad; or the walk objective), its runs and its stiffness
    ``k0, k1, ...`` (one column per tendon)."""
    keys = ["step", "condition"]
    if (results.metric == "success").any():
        rate = _per_run(results, experiment, "success").groupby(keys, sort=False)["value"]
        distance = _per_run(results, experiment, "distance").groupby(keys, sort=False)["value"].mean()
        t = rate.agg(rate="mean", runs="size").join(distance.rename("distance")).reset_index()
        t["objective"] = walk_objective(t.rate.to_numpy(), t.distance.to_numpy(), t.runs.to_numpy())
    else:
        r = _per_run(results, experiment, "rmse")
        t = r.groupby(keys, sort=False)["value"].agg(objective="mean", runs="size").reset_index()
    ks = np.array([stiffness_of_condition(c) for c in t.condition]).reshape(len(t), -1)
    return t.assign(**{f"k{i}": ks[:, i] for i in range(ks.shape[1])})


def k_columns(t: pd.DataFrame) -> list[str]:
    """The stiffness columns of an :func:`objective_table`, one per tendon, in order."""
    return [c for c in t.columns if c[0] == "k" and c[1:].isdigit()]


def joints_words(results: pd.DataFrame) -> str:
    """The joints an RMSE is the mean of, in words: the leg's "both joints"."""
    n = results[(results.metric == "rmse") & (results.joint != "mean")].joint.nunique()
    return "both joints" if n == 2 else "the joint" if n == 1 else f"all {n} joints"


def _candidate(t: pd.DataFrame, i) -> dict:
    b = t.loc[i]
    return {"stiffness": [float(b[k]) for k in k_columns(t)], "generation": int(b.step),
            "training_mean": float(b.objective), "condition": str(b.condition)}


def best_trained(results: pd.DataFrame) -> dict:
    """The searched candidate of lowest training objective (the first evaluated, on a tie).
    Its generation's seeds may have been easy ones: :func:`best_candidate` is the one tested."""
    t = objective_table(results, SEARCH)
    return _candidate(t, t.objective.idxmin())


def generation_bests(results: pd.DataFrame) -> list[dict]:
    """The best candidate of each generation (lowest objective on that generation's seeds, the
    first on a tie), in generation order; a K already listed is not listed again."""
    t = objective_table(results, SEARCH)
    out: dict[str, dict] = {}
    for _, part in t.groupby("step", sort=True):
        c = _candidate(t, part.objective.idxmin())
        out.setdefault(c["condition"], c)
    return list(out.values())


def rescored(results: pd.DataFrame) -> list[dict]:
    """:func:`generation_bests`, each with its ``rescore_mean``: the objective on the shared
    fresh seeds of the re-scoring (``step`` of those rows: the candidate's generation)."""
    again = objective_table(results, RESCORE).set_index("condition").objective
    return [c | {"rescore_mean": float(again[c["condition"]])} for c in generation_bests(results)]


def best_candidate(results: pd.DataFrame) -> dict:
    """The candidate the held-out test evaluates: of the best of each generation, the one of
    lowest objective when all were scored again on the same fresh seeds (the first, on a tie)."""
    candidates = rescored(results)
    return min(candidates, key=lambda c: c["rescore_mean"])  # (min keeps the first of equals)


def best_grid(results: pd.DataFrame) -> dict:
    """The uniform K of the grid of lowest objective on generation 0's seeds."""
    t = objective_table(results, GRID)
    b = t.loc[t.objective.idxmin()]
    return {"stiffness": float(b.k0), "training_mean": float(b.objective), "condition": str(b.condition)}


def heldout_values(results: pd.DataFrame, stiffness, metric: str = "rmse") -> np.ndarray:
    """The held-out runs' ``metric`` (rmse: the mean of the joints) of one stiffness vector, in run order."""
    r = _per_run(results, HELDOUT, metric)
    return r[r.condition == condition(stiffness)].sort_values("run")["value"].to_numpy(float)


def measures(cfg) -> dict:
    """What the held-out test reports, by objective: its metric and how it is written."""
    if cfg.objective == "walk":
        return {"success": "success rate", "distance": "distance walked (m)"}
    return {"rmse": "mean RMSE (rad)"}


def _mean_ci(values: np.ndarray) -> dict:
    lo, hi = bootstrap_ci(values, n_boot=N_BOOT, level=LEVEL, seed=BOOT_SEED)
    return {"mean": float(values.mean()), "ci": [lo, hi]}


def _diff(a: np.ndarray, b: np.ndarray) -> dict:
    lo, hi = paired_bootstrap_ci(a, b, n_boot=N_BOOT, level=LEVEL, seed=BOOT_SEED)
    return {"mean": float((a - b).mean()), "ci": [lo, hi]}


def summarize(results: pd.DataFrame, cfg) -> dict:
    """``summary.json``: the best candidate (chosen by re-scoring, :func:`best_candidate`), the
    re-scores, and the held-out comparison, each a mean with its
    bootstrap CI over the held-out runs. All three intervals draw the same resamples of the
    runs (one seed, equal sizes), so they are paired, as are the differences' intervals."""
    best, grid = best_candidate(results), best_grid(results)
    n_tendons = len(best["stiffness"])
    ks = {"best": best["stiffness"], "grid_best": [grid["stiffness"]] * n_tendons, "k0": [0.0] * n_tendons}
    metric, *more = measures(cfg)
    values = {name: heldout_values(results, k, metric) for name, k in ks.items()}
    h = {name: _mean_ci(v) for name, v in values.items()}
    for m in more:  # walk: the distance too
        other = {name: heldout_values(results, k, m) for name, k in ks.items()}
        for name, v in other.items():
            h[name][m] = _mean_ci(v)
        h[f"best_minus_grid_best_{m}"] = _diff(other["best"], other["grid_best"])
        h[f"best_minus_k0_{m}"] = _diff(other["best"], other["k0"])
    h["grid_best"] = {"stiffness": grid["stiffness"], **h["grid_best"]}
    grid_table = objective_table(results, GRID)
    return {
        "objective": cfg.objective, "optimizer": "cma" if cfg.optimizer == "cma" else f"optuna-{cfg.sampler}",
        "unit": ("success rate of the walk search (higher is better; distance in m)" if cfg.objective == "walk"
                 else f"rad: RMSE of the attempt, mean over runs and {joints_words(results)} (lower is better)"),
        "best": {k: best[k] for k in ("stiffness", "generation", "training_mean", "rescore_mean")},
        "rescore": {"runs": int(cfg.rescore_runs),
                    "seeds": "the same fresh seeds for every candidate: none of a generation's, none held out",
                    "candidates": [{k: c[k] for k in ("generation", "stiffness", "training_mean", "rescore_mean")}
                                   for c in rescored(results)]},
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

def objective_label(cfg) -> str:
    return ("walk objective: -(success rate + a distance term < 1/runs)" if cfg.objective == "walk"
            else "mean RMSE (rad)")


def _best_so_far(t: pd.DataFrame, label: str, path: Path) -> None:
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6, 3.8))
    n = np.arange(1, len(t) + 1)
    ax.scatter(n, t.objective, s=12, c="0.6", label="candidate (its generation's seeds)")
    ax.step(n, np.minimum.accumulate(t.objective.to_numpy()), where="post", color="C3", label="best so far")
    ax.set(xlabel="evaluations (candidates scored)", ylabel=label, title="search (lower is better)")
    ax.legend()
    save_fig(fig, path)


def _candidates(t: pd.DataFrame, best: dict, label: str, names, path: Path) -> None:
    """Pairs of tendons' K, coloured by objective: every pair of up to three tendons (the
    leg's), else each tendon against the next; one tendon: its K against the objective."""
    plt = pyplot()
    m = len(names)
    pairs = ([(0, 1), (0, 2), (1, 2)][:m * (m - 1) // 2] if m <= 3 else [(i, i + 1) for i in range(m - 1)])
    if m == 1:
        fig, ax = plt.subplots(figsize=(6, 4), constrained_layout=True)
        sc = ax.scatter(t.k0, t.objective, c=t.objective, cmap="viridis_r", s=18)
        ax.scatter([best["stiffness"][0]], [t.objective.min()], marker="*", s=200, facecolor="none",
                   edgecolor="C3", label="best")
        ax.set(xlabel=f"K of {names[0]} (N/m)", ylabel=label)
        axes = [ax]
    else:
        fig, axes = plt.subplots(1, len(pairs), figsize=(4.7 * len(pairs), 4), constrained_layout=True,
                                 squeeze=False)
        axes = axes[0]
    for ax, (a, b) in zip(axes, pairs):
        sc = ax.scatter(t[f"k{a}"], t[f"k{b}"], c=t.objective, cmap="viridis_r", s=18)
        ax.scatter([best["stiffness"][a]], [best["stiffness"][b]], marker="*", s=200,
                   facecolor="none", edgecolor="C3", label="best")
        ax.set(xlabel=f"K of {names[a]} (N/m)", ylabel=f"K of {names[b]} (N/m)")
    axes[0].legend(loc="best")
    fig.colorbar(sc, ax=axes, label=label)
    save_fig(fig, path)


def _heldout(results: pd.DataFrame, summary: dict, metric: str, label: str, path: Path) -> None:
    plt = pyplot()
    h = summary["heldout"]
    stat = {n: (h[n][metric] if metric in h[n] else h[n]) for n in ("best", "grid_best", "k0")}
    names = {"best": "best candidate\n" + condition(summary["best"]["stiffness"]),
             "grid_best": f"best uniform K\n{h['grid_best']['stiffness']:g}", "k0": "K = 0"}
    m = len(summary["best"]["stiffness"])
    ks = {"best": summary["best"]["stiffness"], "grid_best": [h["grid_best"]["stiffness"]] * m, "k0": [0.0] * m}
    fig, ax = plt.subplots(figsize=(6, 4))
    values = np.array([heldout_values(results, ks[n], metric) for n in names])
    ax.plot(np.arange(3), values, color="0.8", lw=0.8, zorder=1)  # one line per held-out run (paired)
    for i, n in enumerate(names):
        m, (lo, hi) = stat[n]["mean"], stat[n]["ci"]
        ax.errorbar([i], [m], yerr=[[m - lo], [hi - m]], fmt="o", color="C0", capsize=5, zorder=2)
    ax.set_xticks(range(3), list(names.values()))
    ax.set(ylabel=label, title=f"held-out, {h['runs']} runs: mean and {LEVEL:.0%} bootstrap CI")
    save_fig(fig, path)


# --- report --------------------------------------------------------------------------

def _ci(d: dict) -> str:
    return f"{num(d['mean'])} [{num(d['ci'][0])}, {num(d['ci'][1])}]"


def _verdict(name: str, d: dict, higher_better: bool = False) -> str:
    lo, hi = (-d["ci"][1], -d["ci"][0]) if higher_better else d["ci"]
    if hi < 0:
        return f"the best candidate is better than {name} (CI of the difference below 0)"
    if lo > 0:
        return f"the best candidate is worse than {name} (CI of the difference above 0)"
    return f"no difference from {name} is resolved (the CI of the difference holds 0)"


def write_report(out: Path, results: pd.DataFrame, summary: dict, timing: dict, cfg) -> None:
    """``report.md`` and the figures into ``out``."""
    t = objective_table(results, SEARCH)
    label, shown, names = objective_label(cfg), measures(cfg), tendons(cfg)
    _best_so_far(t, label, out / FIGURES[0])
    _candidates(t, summary["best"], label, names, out / FIGURES[1])
    _heldout(results, summary, list(shown)[-1], list(shown.values())[-1], out / FIGURES[2])
    h, b = summary["heldout"], summary["best"]
    diverged = int(((results.metric == "diverged")).sum())
    searcher = "CMA-ES (the cma package)" if cfg.optimizer == "cma" else f"Optuna's {cfg.sampler} sampler"
    walk = cfg.objective == "walk"
    lines = [f"# Co-design: the tendons' stiffness for G2P's {'walk search' if walk else cfg.objective + ' attempt'}",
             "",
             f"{searcher} over K of {', '.join(names)} in [{cfg.range[0]:g}, {cfg.range[1]:g}] N/m: "
             f"{cfg.generations} generations x {cfg.popsize} candidates = {summary['evaluations']} evaluations, "
             f"each {cfg.runs} G2P runs ("
             + ("Experiment 3's protocol: babble, fit the map, the walk search" if cfg.objective == "walk" else
                f"Experiment 1's protocol: babble, fit the map, one {cfg.objective} attempt")
             + "). The candidates of a generation share its seeds (common random numbers); the seeds "
             "change every generation, and none is a held-out seed. Objective: "
             + ("the success rate, then the mean distance (walk_objective), lower is better"
                if cfg.objective == "walk" else f"the attempt's RMSE, mean over runs and {joints_words(results)} "
                "(rad, lower is better)")
             + (f"; {diverged} run(s) diverged"
                + (f", each counted as {DIVERGED_RMSE:.4g} rad." if cfg.objective != "walk" else ".")
                if diverged else "."), "",
             "## Held-out test", "",
             f"{h['runs']} held-out runs (run i is Experiment {3 if walk else 1}'s run i with seed={cfg.seed}), the "
             "same runs for "
             "all three; mean [95 % paired bootstrap CI]:", ""]
    for i, (metric, words) in enumerate(shown.items()):
        def of(name):
            return h[name] if i == 0 else h[name][metric]
        suffix = "" if i == 0 else f"_{metric}"
        lines += md_table(["", f"K (N/m, {'/'.join(names)})", f"held-out {words}"], [
            ["best candidate", condition(b["stiffness"]).removeprefix("K="), _ci(of("best"))],
            ["best uniform K of the grid", f"{h['grid_best']['stiffness']:g} (all)", _ci(of("grid_best"))],
            ["K = 0", "/".join("0" * len(names)), _ci(of("k0"))],
            ["best - grid best", "", _ci(h[f"best_minus_grid_best{suffix}"])],
            ["best - K = 0", "", _ci(h[f"best_minus_k0{suffix}"])]])
        higher = metric != "rmse"
        lines += ["", f"In {words}, {_verdict('the best uniform K', h[f'best_minus_grid_best{suffix}'], higher)}, "
                  f"and {_verdict('K = 0', h[f'best_minus_k0{suffix}'], higher)}.", ""]
    r = summary["rescore"]
    lines += ["## Re-scoring the best of each generation", "",
              f"Each generation's best was measured on that generation's {cfg.runs} seeds, some easier than "
              f"others. Before the held-out test, the best of each generation was scored again on the same "
              f"{r['runs']} fresh seeds (none of a generation's, none held out); the lowest of these is the best "
              "candidate.", ""]
    lines += md_table(["generation", "K (N/m)", f"{label}, its generation's seeds",
                       f"{label}, the {r['runs']} shared seeds", ""],
                      [[c["generation"], condition(c["stiffness"]).removeprefix("K="), num(c["training_mean"]),
                        num(c["rescore_mean"]), "best" if c["stiffness"] == b["stiffness"] else ""]
                       for c in r["candidates"]])
    lines += ["",
              f"The best candidate was found in generation {b['generation']} with a training objective of "
              f"{num(b['training_mean'])} and re-scored at {num(b['rescore_mean'])} (chosen as the lowest of "
              f"{len(r['candidates'])} noisy estimates, so still optimistic; the held-out value is the one to "
              "compare).", "",
              f"## The uniform grid on the training seeds ({summary['grid']['runs']} runs: generation 0's seeds)", ""]
    lines += md_table(["K (N/m)", label], [[k, num(v)] for k, v in summary["grid"]["objective"].items()])
    lines += ["", "## Generations", ""]
    rows = []
    for g, part in t.groupby("step", sort=True):
        so_far = t[t.step <= g].objective.min()
        tm = timing.get(str(g), {})
        rows.append([g, len(part), num(part.objective.min()), num(part.objective.mean()), num(so_far),
                     f"{tm.get('physics_s', float('nan')):.1f}", f"{tm.get('training_s', float('nan')):.1f}"])
    lines += md_table(["generation", "candidates", "best", "mean", "best so far", "physics (s)", "training (s)"],
                      rows)
    lines += ["", "(physics: babbling and the attempts, all of the generation's runs in one batched simulation; "
              "training: the ensemble fit of their inverse maps; generation 0 also scores the grid"
              + "".join(f"; the {words} batch: physics {timing[key]['physics_s']:.1f} s, training "
                        f"{timing[key]['training_s']:.1f} s" for key, words in (("rescore", "re-scoring"),
                                                                                ("heldout", "held-out"))
                        if key in timing) + ".)", "",
              "## Figures", "", "- `best_so_far.png`: each candidate's objective and the best so far, against "
              "evaluations", "- `candidates.png`: the candidates in K space (pairs of tendons), coloured by "
              "objective", "- `heldout.png`: the held-out comparison (grey: one line per held-out run)", ""]
    write_atomic(out / "report.md", "\n".join(lines))
