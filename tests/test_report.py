"""tendon_rl.report on synthetic tidy tables of known structure (real files, no mocks)."""

import os
import subprocess
import sys
from pathlib import Path

os.environ.setdefault("MPLBACKEND", "Agg")

import numpy as np
import pandas as pd
import pytest

from tendon_rl import report as rp

ROOT = str(Path(__file__).resolve().parent.parent)

KS = [0.0, 500.0, 1000.0, 2000.0, 4000.0, 7000.0, 10000.0, 15000.0, 20000.0]
PNG = b"\x89PNG\r\n\x1a\n"
N_RUNS = 10


def row(**kw):
    base = dict(experiment="stiffness_sweep", condition="", stiffness=0.0, run=0, task="", step=0,
                joint="", metric="rmse", value=0.0)
    base.update(kw)
    return base


def sweep_table(n_runs=N_RUNS, ks=KS, rmse_mode="mid", mse_mode="cross", epochs=20, seed=0,
                tasks=("cyclical", "p2p")):
    """A paired stiffness sweep.

    rmse_mode: "mid" (mid-range K better, much more so for p2p: claim 2 holds),
    "increasing" (error grows with K: claim 2a fails), "cyc_stronger" (mid-range better,
    but relatively more for cyclical: 2b fails). mse_mode: "cross" (high K starts higher and
    ends lower: claim 1 holds) or "parallel" (high K is lower throughout: claim 1 fails).
    """
    rng = np.random.default_rng(seed)
    run_effect = rng.normal(0, 0.02, n_runs)  # shared by every K: runs are paired
    rows = []
    base = {"cyclical": 0.20, "p2p": 0.30}
    drop = {"mid": {"cyclical": 0.02, "p2p": 0.12}, "cyc_stronger": {"cyclical": 0.08, "p2p": 0.03}}
    for r in range(n_runs):
        for i, k in enumerate(ks):
            frac = i / max(len(ks) - 1, 1)
            if mse_mode == "cross":
                start, end = 0.05 * (1 + frac), 0.02 * (1 - 0.5 * frac)
            else:
                start, end = 0.05 * (1 - 0.5 * frac), 0.02 * (1 - 0.5 * frac)
            for e in range(1, epochs + 1):
                m = start * (end / start) ** ((e - 1) / max(epochs - 1, 1)) * (1 + 0.01 * rng.normal())
                rows.append(row(stiffness=k, run=r, step=e, metric="train_mse", value=m))
                rows.append(row(stiffness=k, run=r, step=e, metric="val_mse", value=1.1 * m))
            for task in tasks:
                if rmse_mode == "increasing":
                    mean = base[task] + 0.1 * frac
                else:
                    mean = base[task] - drop[rmse_mode][task] * (2000 <= k <= 10000)
                mean += run_effect[r] + 0.003 * rng.normal()
                rows.append(row(stiffness=k, run=r, task=task, joint="hip", value=mean + 0.01))
                rows.append(row(stiffness=k, run=r, task=task, joint="knee", value=mean - 0.01))
                rows.append(row(stiffness=k, run=r, task=task, joint="mean", value=mean))
    return pd.DataFrame(rows)


def adaptation_table(n_runs=N_RUNS, adapts=True, seed=1, tasks=("cyclical", "p2p")):
    """Adaptation runs: changed conditions start at 0.3; with adapts they decay to the
    unchanged maps' 0.1 by attempt 5, otherwise they stay at 0.3."""
    rng = np.random.default_rng(seed)
    run_effect = rng.normal(0, 0.01, n_runs)
    k_of = {"A": 7000.0, "B": 1000.0}
    rows = []
    for r in range(n_runs):
        for cond in ("A_A", "A_B", "B_B", "B_A"):
            changed = cond[0] != cond[2]
            for task in tasks:
                for att in range(6):
                    if not changed:
                        mean = 0.1
                    elif adapts:
                        mean = 0.1 + 0.2 * (1 - att / 5)
                    else:
                        mean = 0.3
                    mean += run_effect[r] + 0.002 * rng.normal()
                    for joint, v in (("hip", mean + 0.01), ("knee", mean - 0.01), ("mean", mean)):
                        rows.append(row(experiment="adaptation", condition=cond, stiffness=k_of[cond[2]],
                                        run=r, task=task, step=att, joint=joint, value=v))
    return pd.DataFrame(rows)


def claims_by_id(df):
    return {c.id: c for c in rp.evaluate_claims(df, n_boot=500)}


# ----------------------------------------------------------------------------- statistics

def test_bootstrap_ci_deterministic_and_covers_true_mean():
    x = np.random.default_rng(123).normal(1.5, 1.0, 2000)
    ci = rp.bootstrap_ci(x, seed=7)
    assert ci == rp.bootstrap_ci(x, seed=7)
    assert ci != rp.bootstrap_ci(x, seed=8)
    lo, hi = ci
    assert lo < 1.5 < hi and lo < x.mean() < hi
    assert hi - lo == pytest.approx(2 * 1.96 / np.sqrt(2000), rel=0.15)
    assert rp.bootstrap_ci([3.0]) == (3.0, 3.0)
    assert rp.bootstrap_ci([2.0, 2.0, 2.0]) == (2.0, 2.0)
    with pytest.raises(ValueError):
        rp.bootstrap_ci([])
    with pytest.raises(ValueError):
        rp.bootstrap_ci([1.0, np.nan])


def test_paired_bootstrap_is_bootstrap_of_differences():
    rng = np.random.default_rng(0)
    a = rng.normal(0, 1, 50)
    b = a - 0.5 + rng.normal(0, 0.01, 50)  # strongly paired: the difference is tight
    assert rp.paired_bootstrap_ci(a, b, seed=3) == rp.bootstrap_ci(a - b, seed=3)
    lo, hi = rp.paired_bootstrap_ci(a, b)
    assert 0.49 < lo < 0.5 < hi < 0.51
    with pytest.raises(ValueError, match="same length"):
        rp.paired_bootstrap_ci(a, b[:-1])


def test_wilcoxon_p_never_nan():
    assert rp.wilcoxon_p(np.zeros(10)) == (1.0, "p set to 1: all differences are zero")
    p, note = rp.wilcoxon_p([0.3])
    assert p == 1.0 and "n = 1" in note
    p, note = rp.wilcoxon_p(np.linspace(0.1, 1.0, 12))
    assert 0 < p < 0.01 and note == ""


def test_summarize_counts_means_stds():
    df = sweep_table(n_runs=6)
    s = rp.summarize(df, n_boot=200)
    assert not s.isna().any().any()
    cell = s[(s.stiffness == 4000) & (s.task == "p2p") & (s.joint == "mean") & (s.metric == "rmse")]
    assert len(cell) == 1
    v = df[(df.stiffness == 4000) & (df.task == "p2p") & (df.joint == "mean") & (df.metric == "rmse")]["value"]
    assert cell.n.iloc[0] == 6
    assert cell["mean"].iloc[0] == pytest.approx(v.mean())
    assert cell["std"].iloc[0] == pytest.approx(v.std(ddof=1))
    assert cell.ci_lo.iloc[0] <= cell["mean"].iloc[0] <= cell.ci_hi.iloc[0]
    # 9 K x (20 epochs x 2 metrics + 2 tasks x 3 joints)
    assert len(s) == 9 * (40 + 6)

    one = rp.summarize(df[df.run == 0], n_boot=200)
    assert (one.n == 1).all() and (one["std"] == 0).all()
    assert (one.ci_lo == one["mean"]).all() and (one.ci_hi == one["mean"]).all()


def test_paired_comparisons_structure_and_signs():
    comp = rp.paired_comparisons(pd.concat([sweep_table(), adaptation_table()]), n_boot=300)
    assert not comp.isna().any().any()
    sw = comp[comp.experiment == "stiffness_sweep"]
    # each task: 8 K against K = 0 and the 7 others against K = 20000: K = 0 vs 20000 once
    assert len(sw) == 2 * 15
    assert set(sw.b) == {"K=0", "K=20000"}
    for task, g in sw.groupby("task"):
        pairs = [frozenset((a, b)) for a, b in zip(g.a, g.b)]
        assert len(set(pairs)) == len(pairs) == 15, task  # no pair as both a vs b and b vs a
        assert ("K=20000", "K=0") in set(zip(g.a, g.b)) and ("K=0", "K=20000") not in set(zip(g.a, g.b))
    mid = sw[(sw.task == "p2p") & (sw.b == "K=0") & (sw.a == "K=4000")].iloc[0]
    assert mid.n == N_RUNS and mid.mean_diff == pytest.approx(-0.12, abs=0.01) and mid.ci_hi < 0
    assert mid.p_wilcoxon < 0.01
    ad = comp[comp.experiment == "adaptation"]
    assert len(ad) == 2 * 6 * 2 and set(zip(ad.a, ad.b)) == {("A_B", "B_B"), ("B_A", "A_A")}
    first = ad[(ad.task == "cyclical") & (ad.step == 0) & (ad.a == "A_B")].iloc[0]
    assert first.mean_diff == pytest.approx(0.2, abs=0.01)


# ----------------------------------------------------------------------------- claims

def test_claims_hold_on_a_table_built_to_agree_with_the_paper():
    claims = claims_by_id(pd.concat([sweep_table(), adaptation_table()]))
    assert set(claims) == {"1", "2", "3"}
    assert claims["1"].verdict == rp.HOLDS
    assert claims["2"].verdict == rp.HOLDS
    assert [c.verdict for c in claims["2"].checks] == [rp.HOLDS, rp.HOLDS]
    assert claims["3"].verdict == rp.HOLDS
    assert [c.verdict for c in claims["3"].checks] == [rp.HOLDS, rp.HOLDS]  # 3b: error decreased


def test_claim1_fails_when_high_k_is_lower_throughout():
    assert claims_by_id(sweep_table(mse_mode="parallel"))["1"].verdict == rp.FAILS


def test_claim2_fails_when_error_grows_with_k_or_p2p_gains_less():
    c = claims_by_id(sweep_table(rmse_mode="increasing"))["2"]
    assert c.verdict == rp.FAILS and c.checks[0].verdict == rp.FAILS
    c = claims_by_id(sweep_table(rmse_mode="cyc_stronger"))["2"]
    assert c.verdict == rp.FAILS
    assert [k.verdict for k in c.checks] == [rp.HOLDS, rp.FAILS]


def test_claim3_fails_when_changed_maps_do_not_adapt():
    c = claims_by_id(adaptation_table(adapts=False))["3"]
    assert c.verdict == rp.FAILS
    assert [k.verdict for k in c.checks] == [rp.FAILS, rp.FAILS]


def test_claims_only_for_present_experiments_and_not_testable_when_data_lacks():
    assert set(claims_by_id(sweep_table(n_runs=3))) == {"1", "2"}
    assert set(claims_by_id(adaptation_table(n_runs=3))) == {"3"}
    one_k = claims_by_id(sweep_table(n_runs=3, ks=[7000.0]))
    assert one_k["1"].verdict == rp.NOT_TESTABLE and one_k["2"].verdict == rp.NOT_TESTABLE
    assert "at least 3 stiffness values" in one_k["2"].checks[0].reason
    no_high = claims_by_id(sweep_table(n_runs=3, ks=[0.0, 2000.0, 4000.0, 7000.0]))
    assert no_high["2"].verdict == rp.NOT_TESTABLE and "highest K" in no_high["2"].checks[0].reason
    # one task only: 2a decides, 2b is not testable
    one_task = claims_by_id(sweep_table(n_runs=5, tasks=("p2p",)))["2"]
    assert one_task.verdict == rp.HOLDS and one_task.checks[1].verdict == rp.NOT_TESTABLE
    # one run: 2a's rule is a confidence interval, which one run does not give; 2b compares means
    one_run = claims_by_id(sweep_table(n_runs=1))["2"]
    assert one_run.checks[0].verdict == rp.NOT_TESTABLE and "needs at least 2 runs" in one_run.checks[0].reason
    assert one_run.checks[1].verdict == rp.HOLDS and one_run.verdict == rp.HOLDS
    assert claims_by_id(sweep_table(n_runs=1, rmse_mode="cyc_stronger"))["2"].checks[1].verdict == rp.FAILS
    only_aa = adaptation_table(n_runs=3)
    only_aa = only_aa[only_aa.condition == "A_A"]
    assert claims_by_id(only_aa)["3"].verdict == rp.NOT_TESTABLE


# ----------------------------------------------------------------------------- report & io

def test_write_report_files_figures_and_text(tmp_path):
    df = pd.concat([sweep_table(), adaptation_table()], ignore_index=True)
    out = tmp_path / "rep"
    paths = rp.write_report(df, out, title="Synthetic check", n_boot=300)
    names = {p.name for p in paths}
    figs = {"fig2_training_mse.png", "fig3_rmse.png", "fig4_adaptation_cyclical.png", "fig4_adaptation_p2p.png"}
    assert figs | {"report.md", "summary.csv", "comparisons.csv"} == names
    for p in paths:
        assert p.exists() and p.stat().st_size > 0
    for f in figs:
        data = (out / f).read_bytes()
        assert data[:8] == PNG and len(data) > 5000
    assert not [p for p in out.iterdir() if p.name.endswith(".tmp")]  # no temporary left
    text = (out / "report.md").read_text()
    assert text.startswith("# Synthetic check")
    assert "nan" not in text.lower()
    assert "inf" not in text.lower().replace("info", "")
    for k in KS:
        assert f"| {int(k)} |" in text  # a row of the table per stiffness
    for f in figs:
        assert f"]({f})" in text  # linked by relative path
    for section in ("## What was run", "## Results", "## Paired comparisons", "## Claims of the paper"):
        assert section in text
    assert "### Claim 1 (Fig. 2): **HOLDS**" in text
    assert "### Claim 2 (Fig. 3): **HOLDS**" in text
    assert "### Claim 3 (Fig. 4): **HOLDS**" in text
    assert "A_B (runs on K = 1000 N/m)" in text
    summary = pd.read_csv(out / "summary.csv", keep_default_na=False)
    assert len(summary) and "nan" not in (out / "summary.csv").read_text().lower()


def test_write_report_not_testable_and_failing(tmp_path):
    df = sweep_table(n_runs=1, ks=[0.0, 7000.0], rmse_mode="increasing")  # one run: std 0, CI (mean, mean)
    paths = rp.write_report(df, tmp_path, n_boot=100)
    text = (tmp_path / "report.md").read_text()
    assert "nan" not in text.lower()
    assert "**NOT TESTABLE**" in text and "not testable: needs at least 3 stiffness values" in text
    assert "p set to 1" in text  # n = 1 pair: Wilcoxon undefined, reported as 1
    # n = 1: the value alone, no spread or interval shown as if it meant something
    v = df[(df.stiffness == 7000) & (df.task == "p2p") & (df.joint == "mean") & (df.metric == "rmse")].value.item()
    line = next(ln for ln in text.splitlines() if ln.startswith("| 7000 | p2p |"))
    assert line.endswith(f"| {v:.4g} (n = 1) |") and " ± " not in line and "[" not in line
    comp = next(ln for ln in text.splitlines() if ln.startswith("| K=7000 |"))
    assert "(n = 1, no CI)" in comp and not [ln for ln in text.splitlines() if ln.startswith("|") and " ± " in ln]
    assert {p.name for p in paths} >= {"report.md", "fig2_training_mse.png", "fig3_rmse.png"}


def test_read_results_round_trips_csv(tmp_path):
    df = pd.concat([sweep_table(n_runs=2), adaptation_table(n_runs=2)], ignore_index=True)
    path = tmp_path / "results.csv"
    df.to_csv(path, index=False)
    back = rp.read_results(path)
    assert list(back.columns) == list(rp.REQUIRED_COLUMNS)
    assert back["stiffness"].dtype == np.float64 and back["value"].dtype == np.float64
    assert back["run"].dtype == np.int64 and back["step"].dtype == np.int64
    assert not back.isna().any().any()
    assert (back.loc[back.metric == "train_mse", "task"] == "").all()
    assert (back.loc[back.experiment == "stiffness_sweep", "condition"] == "").all()
    assert set(back["joint"]) == {"", "hip", "knee", "mean"}
    pd.testing.assert_frame_equal(back, rp.validate_results(df), check_exact=False, rtol=1e-12)


def test_missing_columns_and_nan_raise(tmp_path):
    df = sweep_table(n_runs=2)
    with pytest.raises(ValueError, match="missing required column.*joint, metric"):
        rp.write_report(df.drop(columns=["joint", "metric"]), tmp_path)
    bad = df.copy()
    bad.loc[4, "value"] = np.nan  # a train_mse row
    bad.loc[7, "value"] = np.inf  # a val_mse row
    with pytest.raises(ValueError, match=r"'value' has 2 NaN/inf.*metric\(s\): train_mse, val_mse; row\(s\): 4, 7"):
        rp.write_report(bad, tmp_path)
    assert not (tmp_path / "report.md").exists()
    bad = df.copy()
    bad.loc[3, "task"] = np.nan
    with pytest.raises(ValueError, match="'task'.*NaN.*keep_default_na"):
        rp.summarize(bad)
    # NaN written to a CSV comes back as NaN and is refused, naming the metric
    bad = df.copy()
    idx = bad.index[bad.metric == "rmse"][0]
    bad.loc[idx, "value"] = np.nan
    path = tmp_path / "bad.csv"
    bad.to_csv(path, index=False)
    with pytest.raises(ValueError, match=rf"'value' has 1 NaN/inf.*rmse.*row\(s\): {idx}"):
        rp.read_results(path)
    path.write_text("experiment,condition,stiffness\nstiffness_sweep,,0\n")
    with pytest.raises(ValueError, match="run, task, step, joint, metric, value"):
        rp.read_results(path)
    dup = pd.concat([df, df.iloc[[0]]], ignore_index=True)
    with pytest.raises(ValueError, match="repeat the key"):
        rp.validate_results(dup)


# ----------------------------------------------------------------------------- locomotion (claim 4)

LOCO_KS = [0.0, 1000.0, 4000.0, 7000.0, 20000.0]
#: successful runs (of 8) per K, and mean energy of the successful runs: claim 4 holds
LOCO_SUCCESS = {0.0: 8, 1000.0: 7, 4000.0: 8, 7000.0: 7, 20000.0: 2}
LOCO_ENERGY = {0.0: 50.0, 1000.0: 45.0, 4000.0: 30.0, 7000.0: 34.0, 20000.0: 60.0}


def locomotion_table(n_runs=8, ks=LOCO_KS, success=None, energy=None, diverged=None, seed=2):
    """G2P locomotion rows: per K the first ``success[k]`` runs succeed (reward 3.5..5 m,
    energy ~ N(energy[k], 2)); of the others, odd runs found something short of 3 m
    (reward and energy rows, success 0) and even runs found nothing (success 0 only); the
    last ``diverged[k]`` runs diverged (a single diverged row)."""
    success = {**LOCO_SUCCESS, **(success or {})}
    energy = {**LOCO_ENERGY, **(energy or {})}
    diverged = diverged or {}
    rng = np.random.default_rng(seed)
    rows = []
    for k in ks:
        for r in range(n_runs):
            base = {"experiment": "locomotion_g2p", "stiffness": k, "run": r, "task": "walk"}
            if r >= n_runs - diverged.get(k, 0):
                rows.append(row(**base, metric="diverged", value=1.0))
                continue
            ok = r < success.get(k, n_runs)
            rows.append(row(**base, metric="success", value=float(ok)))
            rows.append(row(**base, metric="exploration_attempts", value=float(5 + r if ok else 100)))
            if ok or r % 2:
                rows.append(row(**base, metric="reward", value=rng.uniform(3.5, 5.0) if ok else 1.5))
                rows.append(row(**base, metric="energy",
                                value=energy.get(k, 40.0) + 2 * rng.normal() if ok else 5.0))
    return pd.DataFrame(rows)


def test_wilson_and_unpaired_bootstrap():
    lo, hi = rp.wilson_ci(3, 4)
    assert lo == pytest.approx(0.3006, abs=1e-4) and hi == pytest.approx(0.9544, abs=1e-4)
    assert rp.wilson_ci(0, 5)[0] == 0.0 and rp.wilson_ci(5, 5)[1] == 1.0
    assert rp.wilson_ci(0, 5)[1] == pytest.approx(0.4345, abs=1e-4)
    for bad in ((1, 0), (5, 4), (-1, 4), (1.5, 4)):
        with pytest.raises(ValueError):
            rp.wilson_ci(*bad)
    rng = np.random.default_rng(0)
    a, b = rng.normal(0, 1, 400), rng.normal(1, 1, 300)  # different sizes: unpaired
    lo, hi = rp.unpaired_bootstrap_ci(a, b, seed=1)
    assert (lo, hi) == rp.unpaired_bootstrap_ci(a, b, seed=1)
    assert lo < a.mean() - b.mean() < hi < 0
    assert hi - lo == pytest.approx(2 * 1.96 * np.sqrt(1 / 400 + 1 / 300), rel=0.2)
    assert rp.unpaired_bootstrap_ci([2.0, 2.0], [1.0]) == (1.0, 1.0)


def test_locomotion_summary_hand_made_case():
    df = locomotion_table(n_runs=4, ks=[0.0], success={0.0: 3})
    loc = rp.locomotion_summary(df, n_boot=200).set_index("quantity")
    assert not loc.isna().any().any()
    sr = loc.loc["success_rate"]
    assert sr.n == 4 and sr["mean"] == 0.75 and sr.ci_method == "wilson"
    assert (sr.ci_lo, sr.ci_hi) == pytest.approx(rp.wilson_ci(3, 4))
    succ = df[(df.run < 3)]
    for q, m in (("reward_successful", "reward"), ("energy_successful", "energy")):
        v = succ[succ.metric == m]["value"]
        assert loc.loc[q, "n"] == 3 and loc.loc[q, "mean"] == pytest.approx(v.mean())  # run 3 (1.5 m) left out
    assert loc.loc["exploration_attempts", "n"] == 4
    assert loc.loc["exploration_attempts", "mean"] == pytest.approx((5 + 6 + 7 + 100) / 4)
    assert loc.loc["diverged_rate", "mean"] == 0


def test_claim4_holds_on_a_table_built_to_agree_with_the_paper():
    c = claims_by_id(locomotion_table())["4"]
    assert c.figure == "Fig. 5"
    assert [k.verdict for k in c.checks] == [rp.HOLDS, rp.HOLDS] and c.verdict == rp.HOLDS
    ev = " ".join(c.checks[0].evidence)
    assert "20000: 2/8 = 0.25" in ev and "best other K = 0: 1" in ev
    assert "lowest mean energy at K = 4000; in the mid-range: yes" in " ".join(c.checks[1].evidence)


def test_claim4_fails_when_success_collapses_at_mid_k_or_energy_is_lowest_at_k0():
    c = claims_by_id(locomotion_table(success={4000.0: 2}))["4"]
    assert c.verdict == rp.FAILS and c.checks[0].verdict == rp.FAILS
    assert "no (K = 4000: 0.25)" in " ".join(c.checks[0].evidence)
    c = claims_by_id(locomotion_table(success={20000.0: 8}))["4"]  # high K succeeds as well
    assert c.checks[0].verdict == rp.FAILS
    c = claims_by_id(locomotion_table(energy={0.0: 20.0}))["4"]
    assert c.verdict == rp.FAILS and [k.verdict for k in c.checks] == [rp.HOLDS, rp.FAILS]
    assert "lowest mean energy at K = 0; in the mid-range: no" in " ".join(c.checks[1].evidence)
    # mid-range lowest, but not clearly below K = 0: the unpaired CI reaches 0
    c = claims_by_id(locomotion_table(energy={0.0: 30.5, 1000.0: 40.0}))["4"]
    assert c.checks[1].verdict == rp.FAILS and "not lower" in c.checks[1].evidence[-1]


def test_claim4_not_testable_when_data_lacks():
    c = claims_by_id(locomotion_table(n_runs=4, ks=[0.0, 4000.0]))["4"]
    assert c.verdict == rp.NOT_TESTABLE and "at least 3 stiffness values" in c.checks[0].reason
    c = claims_by_id(locomotion_table(n_runs=4, ks=[0.0, 2000.0, 7000.0]))["4"]
    assert c.checks[0].verdict == rp.NOT_TESTABLE and "highest K" in c.checks[0].reason
    assert c.checks[1].verdict == rp.HOLDS and c.verdict == rp.HOLDS
    c = claims_by_id(locomotion_table(n_runs=4, success={0.0: 2}))["4"]  # 2 of 4: rate 0.5, 2 energies
    assert c.checks[1].verdict == rp.NOT_TESTABLE and "lowest K (0) has 2 successful" in c.checks[1].reason
    assert c.checks[0].verdict == rp.HOLDS and c.verdict == rp.HOLDS  # 4a decides
    c = claims_by_id(locomotion_table(ks=[0.0, 1000.0, 20000.0]))["4"]
    assert c.checks[1].verdict == rp.NOT_TESTABLE and "no mid-range K" in c.checks[1].reason


def test_write_report_locomotion_section_figure_and_no_successful_run(tmp_path):
    df = locomotion_table(success={20000.0: 0}, diverged={20000.0: 3})
    paths = rp.write_report(df, tmp_path, n_boot=200)
    assert {p.name for p in paths} == {"report.md", "summary.csv", "comparisons.csv", "locomotion.csv",
                                       "fig5_locomotion.png"}
    data = (tmp_path / "fig5_locomotion.png").read_bytes()
    assert data[:8] == PNG and len(data) > 5000
    text = (tmp_path / "report.md").read_text()
    assert "nan" not in text.lower() and "inf" not in text.lower().replace("info", "")
    assert "nan" not in (tmp_path / "locomotion.csv").read_text().lower()
    line = next(ln for ln in text.splitlines() if ln.startswith("| 20000 |"))
    cells = [x.strip() for x in line.strip("|").split("|")]
    assert cells[:4] == ["20000", "8", "0", "0 [0, 0.3244]"]  # Wilson upper bound of 0/8
    assert cells[4] == cells[5] == "no successful run" and cells[-1] == "3"
    line = next(ln for ln in text.splitlines() if ln.startswith("| 1000 |"))
    assert "| 8 | 7 | 0.875 [" in line and "(n = 7)" in line
    assert "No successful run at K = 20000 N/m" in text
    one = locomotion_table(n_runs=4, ks=[0.0], success={0.0: 1})
    rp.write_report(one, tmp_path / "one", n_boot=50)
    line = next(ln for ln in (tmp_path / "one/report.md").read_text().splitlines() if ln.startswith("| 0 |"))
    energy = one[(one.run == 0) & (one.metric == "energy")].value.item()
    assert f"| {energy:.4g} (n = 1) |" in line and line.count("(n = 1)") == 2  # reward and energy, once each
    assert "no successful run at K = 20000 N/m, left out of (b) and (c)" in text  # caption
    assert "](fig5_locomotion.png)" in text
    assert "### Claim 4 (Fig. 5): **HOLDS**" in text
    assert "diverged runs (counted as not successful): K = 20000: 3" in text
    assert "| reward |" not in text  # no generic table for the locomotion metrics
    loc = pd.read_csv(tmp_path / "locomotion.csv", keep_default_na=False)
    assert not ((loc.stiffness == 20000) & loc.quantity.isin(["reward_successful", "energy_successful"])).any()


def test_write_report_locomotion_with_other_experiments(tmp_path):
    df = pd.concat([sweep_table(n_runs=3), locomotion_table(n_runs=4)], ignore_index=True)
    names = {p.name for p in rp.write_report(df, tmp_path, n_boot=100)}
    assert {"fig2_training_mse.png", "fig3_rmse.png", "fig5_locomotion.png", "locomotion.csv"} <= names
    text = (tmp_path / "report.md").read_text()
    assert text.index("### stiffness_sweep") < text.index("### locomotion_g2p")
    assert "### Claim 4 (Fig. 5)" in text and "### Claim 2 (Fig. 3)" in text
    bad = locomotion_table(n_runs=2)
    bad.loc[bad.metric == "success", "value"] = 0.5
    with pytest.raises(ValueError, match="'success' must be 1.0 or 0.0"):
        rp.locomotion_summary(bad)


# ----------------------------------------------------------------------------- PPO locomotion (claim 5)

PPO_KS = [0.0, 2000.0, 7000.0, 20000.0]
#: plateau and time constant (episodes) of the learning curve per K: mid-range K learns
#: faster and higher (claim 5 holds); K = 0 and 20000 stay below displacement 9.
PPO_PLATEAU = {0.0: 8.0, 2000.0: 12.0, 7000.0: 12.5, 20000.0: 7.0}
PPO_TAU = {0.0: 12.0, 2000.0: 5.0, 7000.0: 5.0, 20000.0: 15.0}


def ppo_row(**kw):
    return row(experiment="locomotion_ppo", task="locomotion", **kw)


def ppo_table(n_runs=3, ks=PPO_KS, episodes=30, plateau=None, tau=None, diverged=None, seed=3):
    """PPO learning curves: displacement = plateau[k] * (1 - exp(-episode / tau[k])) + a
    run effect shared by every K (paired runs) + noise; displacement_m = 5 x displacement.
    ``diverged[k] = (n, kept)``: the last n runs at K diverged after ``kept`` episodes
    (a diverged row at step 0, only the first ``kept`` episodes)."""
    plateau = {**PPO_PLATEAU, **(plateau or {})}
    tau = {**PPO_TAU, **(tau or {})}
    diverged = diverged or {}
    rng = np.random.default_rng(seed)
    run_effect = rng.normal(0, 0.3, n_runs)
    rows = []
    for k in ks:
        n_div, kept = diverged.get(k, (0, episodes))
        for r in range(n_runs):
            last = episodes
            if r >= n_runs - n_div:
                rows.append(ppo_row(stiffness=k, run=r, metric="diverged", value=1.0))
                last = kept
            for ep in range(1, last + 1):
                v = plateau[k] * (1 - np.exp(-ep / tau[k])) + run_effect[r] + 0.2 * rng.normal()
                rows.append(ppo_row(stiffness=k, run=r, step=ep, metric="displacement", value=v))
                rows.append(ppo_row(stiffness=k, run=r, step=ep, metric="displacement_m", value=5 * v))
    return pd.DataFrame(rows)


def ppo_hand_made():
    """K = 7000, 20 episodes: run 0 displacement = episode (reaches 9 at episode 9), run 1 =
    0.4 x episode (never reaches 9), run 2 = 3 x episode for episodes 1..4, then diverged
    (reaches 9 at episode 3; incomplete)."""
    rows = []
    for r, scale, n_ep in ((0, 1.0, 20), (1, 0.4, 20), (2, 3.0, 4)):
        for ep in range(1, n_ep + 1):
            rows.append(ppo_row(stiffness=7000.0, run=r, step=ep, metric="displacement", value=scale * ep))
            rows.append(ppo_row(stiffness=7000.0, run=r, step=ep, metric="displacement_m", value=5 * scale * ep))
    rows.append(ppo_row(stiffness=7000.0, run=2, metric="diverged", value=1.0))
    return pd.DataFrame(rows)


def test_ppo_summary_hand_made_case():
    s = rp.ppo_summary(ppo_hand_made(), n_boot=200)
    assert list(s.columns) == rp.PPO_COLUMNS and not s.isna().any().any()
    s = s.set_index("quantity")
    assert s.loc["diverged_rate", "n"] == 3 and s.loc["diverged_rate", "mean"] == pytest.approx(1 / 3)
    rr = s.loc["threshold_reached_rate"]
    assert rr.n == 3 and rr["mean"] == pytest.approx(2 / 3) and rr.ci_method == "wilson"
    assert (rr.ci_lo, rr.ci_hi) == pytest.approx(rp.wilson_ci(2, 3))
    fe = s.loc["first_episode_threshold"]  # runs 0 (episode 9) and 2 (episode 3); run 1 censored
    assert fe.n == 2 and fe["mean"] == 6 and fe["median"] == 6 and fe["std"] == pytest.approx(np.sqrt(18))
    # complete runs 0 and 1 only; the last 10% of 20 episodes = the last 2
    expect = {"last_displacement": (20, 8), "last_displacement_m": (100, 40), "last10_displacement": (19.5, 7.8),
              "last10_displacement_m": (97.5, 39), "auc_displacement": (10.5, 4.2)}
    for q, (a, b) in expect.items():
        assert s.loc[q, "n"] == 2 and s.loc[q, "mean"] == pytest.approx((a + b) / 2), q
        assert s.loc[q, "std"] == pytest.approx(abs(a - b) / np.sqrt(2)), q
        assert (s.loc[q, "ci_lo"], s.loc[q, "ci_hi"]) == pytest.approx((min(a, b), max(a, b))), q
    assert rp.ppo_summary(sweep_table(n_runs=2), n_boot=50).empty


def test_claim5_holds_on_a_table_built_to_agree_with_the_paper():
    c = claims_by_id(ppo_table())["5"]
    assert c.figure == "Fig. 6" and c.verdict == rp.HOLDS
    assert [k.verdict for k in c.checks] == [rp.HOLDS, rp.HOLDS, rp.HOLDS]
    assert [k.decisive for k in c.checks] == [True, True, False]
    ev = " ".join(c.checks[0].evidence)
    assert "mid-range K: 2000, 7000 N/m; lowest K 0, highest K 20000; 3 runs" in ev
    assert "last 10% = the last 3" in ev and "(reported, not required)" in ev
    assert "runs reaching 9: mid-range 6/6 = 1, lowest 0/3 = 0, highest 0/3 = 0" in c.checks[2].evidence[0]


def test_claim5_fails_when_reward_is_highest_at_k0():
    c = claims_by_id(ppo_table(plateau={0.0: 14.0}, tau={0.0: 3.0}))["5"]
    assert c.verdict == rp.FAILS
    assert [k.verdict for k in c.checks] == [rp.FAILS, rp.FAILS, rp.FAILS]
    assert "K = 0 (lowest)" in c.checks[0].evidence[3] and c.checks[0].evidence[3].endswith("not higher")
    # mid-range better than K = 0 but not than the highest K: still fails
    c = claims_by_id(ppo_table(plateau={20000.0: 13.0}, tau={20000.0: 4.0}))["5"]
    assert c.verdict == rp.FAILS and c.checks[0].verdict == rp.FAILS


def test_claim5_not_testable_when_data_lacks():
    for kw, why in ((dict(ks=[0.0, 20000.0]), "at least 3 stiffness values"),
                    (dict(ks=[0.0, 2000.0, 7000.0]), "highest K in the table (7000) is not above"),
                    (dict(ks=[2000.0, 7000.0, 20000.0]), "lowest K in the table (2000) is not below"),
                    (dict(n_runs=1), "needs at least 2 runs complete at every K compared, the table has 1"),
                    (dict(diverged={20000.0: (2, 10)}), "the table has 1 (complete runs per K: 0: 3, 2000: 3, "
                                                        "7000: 3, 20000: 1)")):
        c = claims_by_id(ppo_table(**kw))["5"]
        assert c.verdict == rp.NOT_TESTABLE, kw
        assert all(k.verdict == rp.NOT_TESTABLE and why in k.reason for k in c.checks), (kw, c.checks[0].reason)
    c = claims_by_id(ppo_table(ks=[0.0, 1000.0, 20000.0], plateau={1000.0: 9.0}, tau={1000.0: 9.0}))["5"]
    assert c.verdict == rp.NOT_TESTABLE and "no K value in the mid-range" in c.checks[0].reason
    only_div = ppo_table(diverged={k: (3, 0) for k in PPO_KS})  # every run diverged at once: no episode
    c = claims_by_id(only_div)["5"]
    assert c.verdict == rp.NOT_TESTABLE and "no displacement rows" in c.checks[0].reason


def test_write_report_ppo_section_figure_and_censored_k(tmp_path):
    df = ppo_table(diverged={20000.0: (1, 12)})  # one run at K = 20000 diverged after 12 episodes
    paths = rp.write_report(df, tmp_path, n_boot=200)
    assert {p.name for p in paths} == {"report.md", "summary.csv", "comparisons.csv", "ppo.csv", "fig6_ppo.png",
                                       "ppo_iqm.csv", "ppo_improvement.csv", "fig6_performance_profile.png"}
    for fig in ("fig6_ppo.png", "fig6_performance_profile.png"):
        data = (tmp_path / fig).read_bytes()
        assert data[:8] == PNG and len(data) > 5000
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]
    text = (tmp_path / "report.md").read_text()
    assert "nan" not in text.lower() and "inf" not in text.lower().replace("info", "")
    assert "nan" not in (tmp_path / "ppo.csv").read_text().lower()
    line = next(ln for ln in text.splitlines() if ln.startswith("| 20000 |"))
    cells = [x.strip() for x in line.strip("|").split("|")]
    assert cells[:4] == ["20000", "3", "2", "1"]  # runs, complete, diverged
    assert cells[-2].startswith("0/3 [0, ") and cells[-1] == "no run reached 9"
    line = next(ln for ln in text.splitlines() if ln.startswith("| 2000 |"))
    assert "| 3/3 [" in line and "| median " in line
    assert "No run reached displacement 9 at K = 0, 20000 N/m within 30 episodes" in text
    assert "no run reached 9 at K = 0, 20000 N/m" in text  # caption
    assert "](fig6_ppo.png)" in text and "[ppo.csv](ppo.csv)" in text
    assert "### Claim 5 (Fig. 6): **HOLDS**" in text  # 2 runs complete at every K
    assert "diverged runs: K = 20000: 1; incomplete runs left out: K = 20000: 1" in text
    assert "| displacement |" not in text  # no generic per-episode table
    ppo = pd.read_csv(tmp_path / "ppo.csv", keep_default_na=False)
    assert list(ppo.columns) == rp.PPO_COLUMNS
    assert not ((ppo.stiffness == 20000) & (ppo.quantity == "first_episode_threshold")).any()
    assert ppo.loc[(ppo.stiffness == 20000) & (ppo.quantity == "last_displacement"), "n"].item() == 2


def test_write_report_ppo_hand_made_table_and_other_experiments(tmp_path):
    df = pd.concat([locomotion_table(n_runs=3), ppo_hand_made(),
                    ppo_table(n_runs=2, ks=[20000.0], episodes=20, diverged={20000.0: (2, 0)})],
                   ignore_index=True)
    names = {p.name for p in rp.write_report(df, tmp_path, n_boot=200)}
    assert {"fig5_locomotion.png", "fig6_ppo.png", "locomotion.csv", "ppo.csv"} <= names
    text = (tmp_path / "report.md").read_text()
    assert "nan" not in text.lower() and "inf" not in text.lower().replace("info", "")
    assert text.index("### locomotion_g2p") < text.index("### locomotion_ppo")
    lo, hi = rp.wilson_ci(2, 3)
    line = next(ln for ln in text.splitlines() if ln.startswith("| 7000 |") and "median" in ln)
    assert line == ("| 7000 | 3 | 2 | 1 | 14 ± 8.49 [8, 20] | 70 ± 42.4 [40, 100] | 13.65 ± 8.27 [7.8, 19.5] "
                    f"| 7.35 ± 4.45 [4.2, 10.5] | 2/3 [{lo:.3g}, {hi:.3g}] | median 6; 6 ± 4.24 [3, 9] |")
    line = next(ln for ln in text.splitlines() if ln.startswith("| 20000 |") and "no complete run" in ln)
    assert line.startswith("| 20000 | 2 | 0 | 2 | no complete run |")
    assert "### Claim 4 (Fig. 5)" in text and "### Claim 5 (Fig. 6): **NOT TESTABLE**" in text
    assert (tmp_path / "fig6_ppo.png").read_bytes()[:8] == PNG
    bad = ppo_hand_made()
    extra = bad.iloc[[0]].assign(task="other")  # same (K, run, metric, episode), another task
    with pytest.raises(ValueError, match="more than one value per \\(stiffness, run, metric, episode\\)"):
        rp.ppo_summary(pd.concat([bad, extra], ignore_index=True))


# ----------------------------------------------------------------------------- rliable aggregates (PPO)

def test_iqm_against_a_hand_computation_and_rliable():
    from rliable import metrics
    from scipy import stats

    x = np.array([9.0, 1.0, 5.0, 3.0, 7.0, 2.0, 8.0, 100.0])
    point, lo, hi = rp.iqm_ci(x, n_boot=500, seed=4)
    assert point == pytest.approx(np.mean([3.0, 5.0, 7.0, 8.0]))  # sorted 1 2 | 3 5 7 8 | 9 100
    assert lo <= point <= hi and hi < 100
    assert (point, lo, hi) == rp.iqm_ci(x, n_boot=500, seed=4) != rp.iqm_ci(x, n_boot=500, seed=5)
    ten = np.arange(10.0) ** 2
    assert rp.iqm_ci(ten, n_boot=50)[0] == pytest.approx(np.sort(ten)[2:8].mean())  # 25% of 10: 2 cut each end
    assert rp.iqm_ci([4.0, 4.0])[1:] == (4.0, 4.0) and rp.iqm_ci([3.0]) == (3.0, 3.0, 3.0)
    # the interval is scipy's bootstrap of rliable's own estimator, resample for resample
    ref = stats.bootstrap((x,), lambda s: metrics.aggregate_iqm(s[:, None]), vectorized=False, n_resamples=500,
                          method="percentile", rng=np.random.default_rng(4)).confidence_interval
    assert (lo, hi) == pytest.approx((ref.low, ref.high), rel=1e-12)


def test_probability_of_improvement_and_performance_profile_against_hand_computations():
    from rliable import metrics
    from scipy import stats

    x, y = np.array([1.0, 2.0, 3.0]), np.array([2.0, 2.0, 0.0])
    # 9 pairs: x > y in 5 (1>0, 2>0, 3>2, 3>2, 3>0), tied in 2 (2 = 2 twice)
    point, lo, hi = rp.probability_of_improvement(x, y, n_boot=400, seed=2)
    assert point == pytest.approx((5 + 0.5 * 2) / 9)
    assert 0 <= lo <= point <= hi <= 1
    ref = stats.bootstrap((x, y), lambda a, b: metrics.probability_of_improvement(a[:, None], b[:, None]),
                          vectorized=False, paired=False, n_resamples=400, method="percentile",
                          rng=np.random.default_rng(2)).confidence_interval
    assert (lo, hi) == pytest.approx((ref.low, ref.high), rel=1e-12)
    assert rp.probability_of_improvement(y, x, n_boot=50)[0] == pytest.approx(1 - point)
    assert rp.probability_of_improvement([5.0, 6.0], [1.0, 2.0, 3.0], n_boot=50) == (1.0, 1.0, 1.0)

    scores = np.array([0.5, 2.0, 4.0, 9.0])
    taus = [0.0, 2.0, 3.0, 10.0]
    prof, plo, phi = rp.performance_profile(scores, taus, n_boot=300, seed=1)
    np.testing.assert_array_equal(prof, [1.0, 0.5, 0.5, 0.0])  # fraction of runs strictly above tau
    assert (plo <= prof).all() and (prof <= phi).all() and phi[-1] == 0 and plo[0] == 1


def test_ppo_report_has_the_rliable_aggregates_of_the_complete_runs(tmp_path):
    from scipy import stats

    df = ppo_table(n_runs=4, diverged={20000.0: (1, 12)})
    rp.write_report(df, tmp_path, n_boot=300)
    text = (tmp_path / "report.md").read_text()
    assert "Aggregate metrics (rliable): interquartile mean" in text
    d = df[df.metric == "displacement"]
    final = d[d.step > 27].groupby(["stiffness", "run"]).value.mean()  # the last 3 of 30 episodes
    iqm = pd.read_csv(tmp_path / "ppo_iqm.csv")
    assert list(iqm.columns) == ["score", "stiffness", "n", "iqm", "ci_lo", "ci_hi"]
    for k in PPO_KS:
        runs = final.loc[k]  # run 3 at 20000 diverged after 12 episodes: not complete, no final value
        assert len(runs) == (3 if k == 20000 else 4)
        row = iqm[(iqm.score == "last10_displacement") & (iqm.stiffness == k)].iloc[0]
        assert row.n == len(runs) and row.iqm == pytest.approx(stats.trim_mean(runs.to_numpy(), 0.25))
        assert row.ci_lo <= row.iqm <= row.ci_hi
        assert f"| {int(k)} | {len(runs)} | {row.iqm:.4g} [{row.ci_lo:.4g}, {row.ci_hi:.4g}] |" in text
    poi = pd.read_csv(tmp_path / "ppo_improvement.csv")
    assert len(poi) == 2 * 6  # 4 K values: 6 pairs, each once, per score
    assert set(zip(poi.a, poi.b)) == {(a, b) for i, a in enumerate(PPO_KS) for b in PPO_KS[i + 1:]}
    mid_vs_0 = poi[(poi.score == "last10_displacement") & (poi.a == 0) & (poi.b == 2000)].iloc[0]
    assert mid_vs_0.p_a_over_b == 0.0  # every mid-range run ends above every K = 0 run
    assert "| 0 | 2000 | 4, 4 | 0 [0, 0] |" in text
    assert "fig6_performance_profile.png" in text and "Fig. 6 (rliable): performance profile" in text
    again = tmp_path / "again"
    rp.write_report(df, again, n_boot=300)
    assert (again / "report.md").read_text() == text  # seeded: the same table, the same report


def test_fig5_draws_the_configured_success_threshold(tmp_path):
    from tendon_rl.report.locomotion_g2p import success_threshold

    assert success_threshold({"locomotion": {"threshold": 2.5, "exploitation": 16}, "g2p": {"epochs": 3}}) == 2.5
    assert success_threshold({"walk_search": {"threshold": 2.5, "exploitation": 16}, "g2p": {"epochs": 3}}) == 2.5
    assert success_threshold({"g2p": {"epochs": 3}}) is None and success_threshold({}) is None
    df = locomotion_table(n_runs=4)
    rp.write_report(df, tmp_path / "a", n_boot=50, config={"locomotion": {"threshold": 2.5}, "runs": 4})
    assert "dashed: the success threshold the experiment was run with, 2.5 m" in (tmp_path / "a/report.md").read_text()
    rp.write_report(df, tmp_path / "b", n_boot=50)
    assert "the success threshold was not recorded, none drawn" in (tmp_path / "b/report.md").read_text()
    # the command reads the record reproduce leaves beside results.csv
    df.to_csv(tmp_path / "results.csv", index=False)
    (tmp_path / "experiment.json").write_text('{"experiment": "locomotion_g2p", "config": {"locomotion": '
                                              '{"threshold": 4.0}}}')
    p = subprocess.run([sys.executable, "-m", "tendon_rl.report", str(tmp_path / "results.csv"), str(tmp_path / "c")],
                       capture_output=True, text=True, env={**os.environ, "PYTHONPATH": ROOT})
    assert p.returncode == 0, p.stderr
    assert "run with, 4 m" in (tmp_path / "c/report.md").read_text()


def test_the_report_command_fails_in_one_line_with_the_common_exit_codes(tmp_path):
    """A missing or damaged input is a bad value (2), an out that cannot be written a failed write (1)."""
    locomotion_table(n_runs=3).to_csv(tmp_path / "results.csv", index=False)
    (tmp_path / "taken").write_text("a file, not a directory")

    def report(*args):
        return subprocess.run([sys.executable, "-m", "tendon_rl.report", *map(str, args)],
                              capture_output=True, text=True, env={**os.environ, "PYTHONPATH": ROOT})

    missing = report(tmp_path / "none.csv", tmp_path / "a")
    assert missing.returncode == 2 and missing.stderr.startswith(f"python -m tendon_rl.report: error: {tmp_path / 'none.csv'}: ")
    assert len(missing.stderr.splitlines()) == 1 and not (tmp_path / "a").exists()
    unwritable = report(tmp_path / "results.csv", tmp_path / "taken")
    assert unwritable.returncode == 1, unwritable.stderr
    assert unwritable.stderr == f"python -m tendon_rl.report: error: could not write {tmp_path / 'taken'}: File exists\n"


def test_the_report_command_imports_no_simulation_or_learning(tmp_path):
    df = pd.concat([sweep_table(n_runs=2, epochs=3), locomotion_table(n_runs=3), ppo_table(n_runs=2, episodes=5)])
    df.to_csv(tmp_path / "results.csv", index=False)
    # what the package itself imports (its gymnasium ids) is not the report's
    code = ("import runpy, sys; import tendon_rl; before = set(sys.modules); "
            "sys.argv = ['report', sys.argv[1], sys.argv[2]]; "
            "runpy.run_module('tendon_rl.report', run_name='__main__'); "
            "print(sorted(m for m in sys.modules if m.split('.')[0] in ('torch', 'mujoco', 'torchrl', 'dm_control') "
            "or m not in before and m.startswith(('tendon_rl.envs', 'tendon_rl.algos', 'tendon_rl.experiments'))))")
    p = subprocess.run([sys.executable, "-c", code, str(tmp_path / "results.csv"), str(tmp_path / "out")],
                       capture_output=True, text=True, env={**os.environ, "PYTHONPATH": ROOT})
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip().splitlines()[-1] == "[]"
    assert (tmp_path / "out" / "fig6_performance_profile.png").exists() and (tmp_path / "out" / "report.md").exists()
