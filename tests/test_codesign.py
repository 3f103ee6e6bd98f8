"""``python -m tendon_rl.codesign``: bad input, common random numbers, the summary against
its own rows, resuming after ``kill -9``, and train's Optuna sweeper."""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import yaml
from hydra import compose, initialize_config_dir
from scipy import stats

from helpers import ROOT, reproduce_config
from tendon_rl.codesign.command import codesign
from tendon_rl.codesign.evaluation import heldout_seeds, rescore_seeds, score, training_seeds, walk_objective
from tendon_rl.commands import CONFIG_DIR
from tendon_rl.errors import ConfigError
from tendon_rl.report import read_results

TINY = ["g2p.babbling_samples=300", "g2p.babbling_discard=50", "g2p.epochs=1", "g2p.attempt_samples=100",
        "grid=[0,7000]", "rescore_runs=2", "progress=false"]
SEARCH = ["generations=2", "popsize=3", "runs=2", "heldout_runs=3", *TINY]
ENV = dict(os.environ, MUJOCO_GL="disable", WANDB_MODE="disabled", PYTHONPATH=str(ROOT))


def config(*overrides):
    with initialize_config_dir(config_dir=CONFIG_DIR, version_base=None):
        return compose("codesign", overrides=list(overrides))


@pytest.mark.parametrize("overrides, message", [
    (["popsize=1"], "popsize must be an integer >= 2; got 1"),
    (["range=[5000,1000]"], "range must have low < high (an empty or inverted range searches nothing); "
                            "got [5000.0, 1000.0]"),
    (["range=[3000,3000]"], "range must have low < high"),
    (["range=[-1,3000]"], "range must start at a stiffness >= 0 (N/m); got [-1.0, 3000.0]"),
    (["range=[0,1,2]"], "range must be two finite numbers [low, high] (N/m)"),
    (["objective=walkk"], "objective must be one of p2p, cyclical, walk; got 'walkk'"),
    (["optimizer=nevergrad"], "optimizer must be one of cma, optuna; got 'nevergrad'"),
    (["runs=0"], "runs must be an integer >= 1; got 0"),
    (["heldout_runs=0"], "heldout_runs must be an integer >= 1; got 0"),
    (["generations=0"], "generations must be an integer >= 1; got 0"),
    (["sigma0=0"], "sigma0 must be a number in (0, 1]"),
    (["grid=[]"], "grid must be a non-empty list"),
    (["seed=-1"], "seed must be an integer in [0, 1e12]; got -1"),
    (["g2p.epochs=0"], "g2p.epochs must be an integer >= 1; got 0"),
    (["model.spring=loose"], "model.spring must be one of two_way, tension_only"),
])
def test_bad_input_is_refused_before_any_work(tmp_path, overrides, message):
    out = tmp_path / "out"
    with pytest.raises(ConfigError) as e:
        codesign(config(*TINY, *overrides, f"out={out}"))
    assert message in str(e.value)
    assert not out.exists()


def test_cli_error_is_one_line(tmp_path):
    p = subprocess.run([sys.executable, "-m", "tendon_rl.codesign", "popsize=1", f"out={tmp_path / 'x'}"],
                       capture_output=True, text=True, cwd=ROOT, env=ENV, timeout=120)
    assert p.returncode == 2
    assert p.stderr.strip() == "tendon_rl.codesign: error: popsize must be an integer >= 2; got 1"


def test_common_random_numbers_within_a_generation_and_a_candidate_alone_is_the_same():
    cfg = config(*TINY)
    seeds = training_seeds(0, 0, 2)
    ks = [[1000.0, 15000.0, 300.0], [1000.0, 15000.0, 300.0], [20000.0, 0.0, 7000.0]]
    together = score(cfg, ks, seeds)
    assert together.rmse.shape == (3, 2, 2) and np.isfinite(together.rmse).all()
    np.testing.assert_array_equal(together.rmse[0], together.rmse[1])  # equal K, same seeds: same numbers
    assert not np.array_equal(together.rmse[0], together.rmse[2])
    assert not np.array_equal(together.rmse[0, 0], together.rmse[0, 1])  # the runs differ
    alone = score(cfg, [ks[2]], seeds)
    np.testing.assert_array_equal(alone.rmse[0], together.rmse[2])
    np.testing.assert_array_equal(together.objective, together.rmse.mean(axis=(1, 2)))
    # New seeds every generation; none is a held-out seed (seed * 1e6 + i).
    gens = [training_seeds(0, g, 4) for g in range(3)]
    assert gens[0] == training_seeds(0, 0, 4) and len({s for g in gens for s in g}) == 12
    assert not {s for g in gens for s in g} & set(heldout_seeds(0, 100)) and all(s >= 2**62 for s in gens[0])
    # The re-scoring's seeds are fresh too: distinct, none a generation's or a held-out one.
    again = rescore_seeds(0, 8)
    assert len(set(again)) == 8 and again[:3] == rescore_seeds(0, 3) and again != rescore_seeds(1, 8)
    assert not set(again) & ({s for g in gens for s in g} | set(heldout_seeds(0, 100)))


def _grid_and_heldout_are_experiment_1(results, cfg, tmp_path):
    """The held-out K = 0 runs are Experiment 1's runs with this seed, number for number."""
    from tendon_rl.experiments import stiffness_sweep

    sweep = reproduce_config("runs=3", "stiffness=[0]", f"out={tmp_path / 'sweep'}",
                             *[o for o in TINY if o.startswith(("g2p.", "progress"))])
    theirs = [r for r in stiffness_sweep.run(sweep, range(3)) if r["task"] == cfg.objective]
    ours = results[(results.experiment == "codesign_heldout") & (results.condition == "K=0/0/0")]
    assert len(ours) == len(theirs) == 9
    for r in theirs:
        mine = ours[(ours.run == r["run"]) & (ours.joint == r["joint"])].value
        assert mine.item() == r["value"]


def test_a_search_writes_its_summary_from_its_rows_and_resumes_after_kill_9(tmp_path):
    killed, whole = tmp_path / "killed", tmp_path / "whole"
    cmd = [sys.executable, "-m", "tendon_rl.codesign", *SEARCH, f"out={killed}"]
    p = subprocess.Popen(cmd, cwd=ROOT, env=ENV, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    timing = killed / "timing.json"
    deadline = time.monotonic() + 240
    while p.poll() is None and time.monotonic() < deadline:
        if timing.exists() and "0" in json.loads(timing.read_text()):  # generation 1 of 2 is complete
            os.kill(p.pid, signal.SIGKILL)
            break
        time.sleep(0.01)
    p.wait(timeout=60)
    assert p.returncode == -signal.SIGKILL and not (killed / "summary.json").exists()
    first = (killed / "generations" / "gen-0000.csv").stat().st_mtime_ns
    summary = codesign(config(*SEARCH, f"out={killed}"))  # the same command, resumed
    assert (killed / "generations" / "gen-0000.csv").stat().st_mtime_ns == first  # not computed again
    codesign(config(*SEARCH, f"out={whole}"))
    assert (killed / "summary.json").read_bytes() == (whole / "summary.json").read_bytes()
    assert (killed / "results.csv").read_bytes() == (whole / "results.csv").read_bytes()

    # The summary's shape, and each number from results.csv's rows.
    cfg = config(*SEARCH)
    assert set(summary) >= {"best", "heldout", "evaluations"} and summary["evaluations"] == 6
    assert len(summary["best"]["stiffness"]) == 3 and set(summary["heldout"]) >= {"best", "grid_best", "k0"}
    assert summary == json.loads((whole / "summary.json").read_text())
    df = read_results(whole / "results.csv")
    search = df[(df.experiment == "codesign") & (df.joint == "mean") & (df.metric == "rmse")]
    assert len(search) == 2 * 3 * 2 and sorted(set(search.step)) == [0, 1]
    objective = search.groupby(["step", "condition"]).value.mean()
    best = "K=" + "/".join(f"{k:g}" for k in summary["best"]["stiffness"])
    # The best of each generation, scored again on the same fresh seeds: the best of those is tested.
    generation_best = objective.groupby(level="step").idxmin().tolist()
    rescored = df[(df.experiment == "codesign_rescore") & (df.joint == "mean") & (df.metric == "rmse")]
    again = rescored.groupby(["step", "condition"]).value.mean()
    assert sorted(again.index) == sorted(generation_best) and rescored.groupby("condition").size().eq(2).all()
    assert len(set(rescored.groupby("run").value.size())) == 1  # every candidate on the same runs
    assert again.idxmin() == (summary["best"]["generation"], best)
    assert summary["best"]["rescore_mean"] == again.min()
    assert summary["best"]["training_mean"] == objective[(summary["best"]["generation"], best)]
    assert objective.groupby(level="step").min()[summary["best"]["generation"]] == summary["best"]["training_mean"]
    assert [(c["generation"], "K=" + "/".join(f"{k:g}" for k in c["stiffness"]), c["rescore_mean"])
            for c in summary["rescore"]["candidates"]] == [(g, c, again[(g, c)]) for g, c in generation_best]
    assert "## Re-scoring the best of each generation" in (whole / "report.md").read_text()
    grid = df[(df.experiment == "codesign_grid") & (df.joint == "mean")].groupby("stiffness").value.mean()
    assert summary["heldout"]["grid_best"]["stiffness"] == grid.idxmin() and set(grid.index) == {0.0, 7000.0}
    held = df[(df.experiment == "codesign_heldout") & (df.joint == "mean")]
    k = summary["heldout"]["grid_best"]["stiffness"]
    values = [held[held.condition == c].sort_values("run").value.to_numpy()
              for c in (best, f"K={k:g}/{k:g}/{k:g}", "K=0/0/0")]
    assert all(len(v) == 3 for v in values)
    ref = stats.bootstrap(values, lambda a, b, c, axis=-1: np.stack([a.mean(axis), b.mean(axis), c.mean(axis)]),
                          paired=True, vectorized=True, n_resamples=2000, method="percentile",
                          rng=np.random.default_rng(0)).confidence_interval
    for i, name in enumerate(("best", "grid_best", "k0")):
        assert summary["heldout"][name]["mean"] == pytest.approx(values[i].mean(), rel=1e-12)
        assert summary["heldout"][name]["ci"] == pytest.approx([ref.low[i], ref.high[i]], rel=1e-12)
    diff = stats.bootstrap((values[0] - values[2],), np.mean, n_resamples=2000, method="percentile",
                           rng=np.random.default_rng(0)).confidence_interval
    assert summary["heldout"]["best_minus_k0"]["ci"] == pytest.approx([diff.low, diff.high], rel=1e-12)
    for name in ("report.md", "best_so_far.png", "candidates.png", "heldout.png"):
        assert (whole / name).stat().st_size > 0
    _grid_and_heldout_are_experiment_1(df, cfg, tmp_path)

    # Another config in the same out is refused, naming what differs.
    with pytest.raises(ConfigError, match=r"holds a search of another config \(differs in: popsize\)"):
        codesign(config(*SEARCH, "popsize=4", f"out={whole}"))
    # So is a search written before re-scoring (no numerics, no rescore_runs): its best is chosen otherwise.
    record = json.loads((whole / "codesign.json").read_text())
    for key in ("numerics", "rescore_runs"):
        del record["identity"][key]
    (whole / "codesign.json").write_text(json.dumps(record))
    with pytest.raises(ConfigError, match=r"another config \(differs in: numerics, rescore_runs\)"):
        codesign(config(*SEARCH, f"out={whole}"))


def _as_killed_after_generation_0(whole, out):
    """``out``: ``whole``'s out as it was when generation 0 of 2 had been written (and the
    search state after it), as ``kill -9`` then would leave it."""
    (out / "generations").mkdir(parents=True)
    (out / "codesign.json").write_bytes((whole / "codesign.json").read_bytes())
    (out / "generations" / "gen-0000.csv").write_bytes((whole / "generations" / "gen-0000.csv").read_bytes())
    state = json.loads((whole / "state.json").read_text())
    assert state["generation"] == 1 and len(state["history"]) == 2  # numbers only: candidates and values
    (out / "state.json").write_text(json.dumps({**state, "generation": 0, "history": state["history"][:1]}))
    timing = json.loads((whole / "timing.json").read_text())
    (out / "timing.json").write_text(json.dumps({"0": timing["0"]}))


@pytest.mark.parametrize("sampler", ["tpe", "cmaes"])
def test_optuna_optimizer_gives_the_same_outputs_and_resumes_to_them(tmp_path, sampler):
    args = ["optimizer=optuna", f"sampler={sampler}", "generations=2", "popsize=2", "runs=1", "heldout_runs=2",
            *TINY, "grid=[0]"]
    out = tmp_path / "optuna"
    summary = codesign(config(*args, f"out={out}"))
    assert summary["optimizer"] == f"optuna-{sampler}" and summary["evaluations"] == 4
    df = read_results(out / "results.csv")
    assert len(df[(df.experiment == "codesign") & (df.joint == "mean")]) == 4
    # Resumed after generation 0, a fresh study told generation 0 again goes on as the whole one did.
    resumed = tmp_path / "resumed"
    _as_killed_after_generation_0(out, resumed)
    codesign(config(*args, f"out={resumed}"))
    for name in ("state.json", "summary.json", "results.csv"):
        assert (resumed / name).read_bytes() == (out / name).read_bytes(), name


def test_walk_scores_the_success_rate_then_the_distance(tmp_path):
    # Lexicographic: a higher rate wins whatever the distances; at equal rates, the longer walk.
    f = walk_objective(np.array([0.5, 0.75, 0.75, 1.0]), np.array([1e6, -3.0, 2.0, -1e6]), 4)
    assert list(np.argsort(f)) == [3, 2, 1, 0]
    out = tmp_path / "walk"
    summary = codesign(config("objective=walk", "generations=1", "popsize=2", "runs=2", "heldout_runs=2", *TINY,
                              "grid=[0]", "walk_search.max_exploration=3", "walk_search.exploitation=1",
                              "walk_search.steps=2", "walk_search.threshold=0.05", f"out={out}"))
    df = read_results(out / "results.csv")
    runs = df[df.experiment == "codesign"].pivot_table(index="condition", columns="metric", values="value")
    assert set(df[df.experiment == "codesign"].metric) <= {"success", "distance", "diverged"} and len(runs) == 2
    assert set(runs.success) <= {0.0, 0.5, 1.0}
    best = runs.sort_values(["success", "distance"], ascending=False).index[0]
    assert best == "K=" + "/".join(f"{k:g}" for k in summary["best"]["stiffness"])
    held = df[(df.experiment == "codesign_heldout") & (df.metric == "success") & (df.condition == best)]
    assert summary["heldout"]["best"]["mean"] == held.value.mean() and "distance" in summary["heldout"]["k0"]


def test_train_sweeps_any_field_with_the_optuna_sweeper(tmp_path, monkeypatch):
    """A tiny study (2 trials of random activations over stiffness, maximising the mean reward), run in
    this process as the command line runs it."""
    from hydra.core.global_hydra import GlobalHydra

    from tendon_rl import train

    out = tmp_path / "study"
    monkeypatch.setattr(sys, "argv", [
        "tendon_rl.train", "-m", "hydra/sweeper=optuna", "hydra/launcher=basic", "hydra.sweeper.n_trials=2",
        "hydra.sweeper.sampler.seed=0", "hydra.sweeper.direction=maximize", "algo=random", "task=cyclical",
        "algo.steps=20", "stiffness=interval(0,20000)", "objective=mean_reward", f"out={out}"])
    try:
        train.main()
    finally:
        GlobalHydra.instance().clear()
    runs = [json.loads(m.read_text()) for m in sorted((out / "random").glob("*/metrics.json"))]
    assert len(runs) == 2 and len({r["stiffness"] for r in runs}) == 2
    assert all(0 <= r["stiffness"] <= 20000 for r in runs)
    study = yaml.safe_load((out / "optimization_results.yaml").read_text())
    best = max(runs, key=lambda r: r["mean_reward"])
    assert study["best_value"] == best["mean_reward"] and len({r["mean_reward"] for r in runs}) == 2
    assert study["best_params"]["stiffness"] == best["stiffness"]


def test_a_search_on_another_body_sets_one_stiffness_per_tendon_and_names_them(tmp_path):
    """myo-sim's elbow: six tendons, one joint. Its held-out K = 0 runs are Experiment 1's on
    the elbow, number for number; the leg's identity names no body, the elbow's does."""
    from tendon_rl.codesign.command import identity
    from tendon_rl.experiments import stiffness_sweep

    out = tmp_path / "elbow"
    elbow = ["body=myoelbow", "objective=cyclical", "generations=1", "popsize=2", "runs=1", "heldout_runs=2",
             *TINY, "grid=[0]"]
    summary = codesign(config(*elbow, f"out={out}"))
    tendons = ["TRIlong_tendon", "TRIlat_tendon", "TRImed_tendon", "BIClong_tendon", "BICshort_tendon", "BRA_tendon"]
    assert len(summary["best"]["stiffness"]) == 6
    assert all(0 <= k <= 20000 for k in summary["best"]["stiffness"])
    df = read_results(out / "results.csv")
    assert set(df[df.metric == "rmse"].joint) == {"r_elbow_flex", "mean"}
    assert all(len(c.split("/")) == 6 for c in df.condition)
    assert "K=0/0/0/0/0/0" in set(df.condition)
    report = (out / "report.md").read_text()
    assert f"over K of {', '.join(tendons)} in [0, 20000] N/m" in report and f"K (N/m, {'/'.join(tendons)})" in report
    sweep = reproduce_config("body=myoelbow", "runs=2", "stiffness=[0]", f"out={tmp_path / 'sweep'}",
                             *[o for o in TINY if o.startswith(("g2p.", "progress"))])
    theirs = [r for r in stiffness_sweep.run(sweep, range(2)) if r["task"] == "cyclical" and r["metric"] == "rmse"]
    ours = df[(df.experiment == "codesign_heldout") & (df.condition == "K=0/0/0/0/0/0")]
    assert len(ours) == len(theirs) == 4
    for r in theirs:
        assert ours[(ours.run == r["run"]) & (ours.joint == r["joint"])].value.item() == r["value"]
    assert "body" not in identity(config(*SEARCH)) and identity(config(*elbow))["body"]["name"] == "myoelbow"
    with pytest.raises(ConfigError, match=r"holds a search of another config \(differs in: body\)"):
        codesign(config(*elbow, "body=myofinger", f"out={out}"))


def test_walk_is_the_legs_and_an_unknown_body_is_one_line(tmp_path):
    with pytest.raises(ConfigError, match="^objective=walk is the leg's .*; body=myoelbow has p2p, cyclical$"):
        codesign(config("body=myoelbow", "objective=walk", *TINY, f"out={tmp_path / 'w'}"))
    assert not (tmp_path / "w").exists()
    p = subprocess.run([sys.executable, "-m", "tendon_rl.codesign", "body=elbow", f"out={tmp_path / 'x'}"],
                       capture_output=True, text=True, cwd=ROOT, env=ENV, timeout=120)
    assert p.returncode == 2 and len(p.stderr.strip().splitlines()) == 1, p.stderr
    assert p.stderr.startswith("tendon_rl.codesign: error: body must be one of leg, myoelbow") and "'elbow'" in p.stderr
