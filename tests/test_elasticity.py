"""``python -m tendon_rl.reproduce experiment=elasticity`` (issue 12): Experiment 1's protocol
per spring kind. Its two_way rows are Experiment 1's, bit for bit; at K = 0 the parallel
kinds are the same leg; the springs' work per cycle; its report and bad options."""

import numpy as np
import pandas as pd
import pytest
from helpers import reproduce_config as config
from tensordict import TensorDict

from tendon_rl.errors import ConfigError
from tendon_rl.experiments import elasticity, stiffness_sweep
from tendon_rl.report import read_results
from tendon_rl.reproduce import COLUMNS, reproduce, resolve
from tendon_rl.targets import CYCLICAL_FREQUENCY

TINY = ["runs=2", "stiffness=[0,7000]", "g2p.babbling_samples=300", "g2p.babbling_discard=0", "g2p.epochs=2",
        "g2p.attempt_samples=200", "progress=false"]
KEYS = ["stiffness", "run", "task", "step", "joint", "metric"]


@pytest.fixture(scope="module")
def out(tmp_path_factory):
    out = tmp_path_factory.mktemp("elasticity")
    reproduce(config("experiment=elasticity", *TINY, f"out={out}"))
    return out


@pytest.fixture(scope="module")
def results(out):
    return read_results(out / "results.csv")


def kind(df, name):
    return df[df["condition"] == name].drop(columns=["experiment", "condition"]).sort_values(KEYS).reset_index(drop=True)


def test_its_two_way_rows_are_experiment_1s_bit_for_bit(results):
    sweep = pd.DataFrame(stiffness_sweep.run(resolve(config("experiment=stiffness_sweep", *TINY)), range(2)),
                         columns=COLUMNS)
    ours = kind(results[results["metric"] != "spring_work"], "two_way")
    theirs = sweep.drop(columns=["experiment", "condition"]).sort_values(KEYS).reset_index(drop=True)
    assert len(ours) == len(theirs) == 2 * 2 * (2 * 2 + 2 * 3)  # K x runs x (2 curves x 2 epochs + 2 tasks x 3)
    assert ours[KEYS].equals(theirs[KEYS].astype(ours[KEYS].dtypes))
    assert ours["value"].to_numpy().tobytes() == theirs["value"].to_numpy(np.float64).tobytes()


def test_at_k0_the_parallel_kinds_are_one_leg_and_the_series_kind_another(results):
    at0 = results[results["stiffness"] == 0]
    two_way, tension_only, series = (kind(at0, k) for k in ("two_way", "tension_only", "series"))
    assert two_way.equals(tension_only)  # every value, spring_work (0) included
    assert not np.array_equal(two_way["value"], series["value"])  # series tendons remain at K = 0
    work = results[results["metric"] == "spring_work"].set_index(["condition", "stiffness", "run"])["value"]
    assert (work.loc[["two_way", "tension_only"], 0.0] == 0).all()
    assert (work.loc["series", 0.0] > 0).all() and (work.loc[:, 7000.0] > 0).all()
    assert set(results["condition"]) == {"two_way", "tension_only", "series"}
    assert len(work) == 3 * 2 * 2 and (results[results["metric"] == "spring_work"]["task"] == "cyclical").all()


def test_spring_work_is_the_energy_given_back_per_cycle():
    """A store that fills and empties E0 once per cycle gives back E0 per cycle; the first
    rmse_skip share of the attempt is left out."""
    dt, skip = 0.01, 500
    n = skip + 1000 + 1  # then 7 whole cycles of 0.7 Hz, from an empty store to an empty store
    phase = ((np.arange(n) - skip) * dt * CYCLICAL_FREQUENCY) % 1.0
    e0 = 3.0
    energy = e0 * 2 * np.minimum(phase, 1 - phase)  # a triangle 0 -> E0 -> 0 each cycle
    energy[:skip] = 50.0  # the part the RMSE ignores: anything
    per_tendon = np.stack([energy, 2 * energy, 0 * energy], axis=-1)[None]  # [1, T, 3]
    attempt = TensorDict(elastic_energy=per_tendon.astype(np.float32), batch_size=[1, n])
    s = stiffness_sweep.Sweep([(0.0, 0)], None, {}, {"cyclical": attempt})
    work = elasticity.spring_work(s, skip / n, dt)
    np.testing.assert_allclose(work, [3 * e0], rtol=0.02)  # E0 + 2 E0 + 0 per cycle (sampled peaks: -1.4 %)


def test_the_report_retests_claims_per_kind_and_compares_with_two_way(out):
    report = (out / "report.md").read_text()
    for k in ("two_way", "tension_only", "series"):
        assert f"### Claim 1 ({k})" in report and f"### Claim 2 ({k})" in report
    assert "two_way and tension_only give the same 20 values, bit for bit" in report
    comp = pd.read_csv(out / "comparisons.csv", keep_default_na=False)
    at0 = comp[comp["a"] == "tension_only K=0"]
    assert len(at0) == 2 and (at0["mean_diff"] == 0).all() and set(comp["b"]) == {"two_way K=0", "two_way K=7000"}
    for name in ("elasticity_rmse.png", "elasticity_training_mse.png"):
        assert (out / name).stat().st_size > 0
    assert "nan" not in report.lower()


@pytest.mark.parametrize("override, message", [
    ("kinds=[two_way,springy]", "kinds must be a non-empty list of distinct spring kinds among two_way, "
                                "tension_only, series; got ['two_way', 'springy']"),
    ("kinds=[]", "kinds must be a non-empty list"),
    ("kinds=[series,series]", "kinds must be a non-empty list of distinct"),
    ("series_stiffness=0", "series_stiffness must be a finite number > 0; got 0.0"),
    ("model.spring=tension_only", "model.spring is chosen per spring kind by kinds="),
    ("model.series_stiffness=1e5", "model.series_stiffness is chosen per spring kind by kinds="),
])
def test_bad_options_are_one_line_naming_the_field(override, message):
    with pytest.raises(ConfigError) as e:
        resolve(config("experiment=elasticity", override))
    assert str(e.value).startswith(message) and "\n" not in str(e.value)


def test_the_share_of_a_benefit_is_a_ratio_of_paired_means_with_a_bootstrap_ci():
    from tendon_rl.report.stats import paired_ratio_ci

    b = np.array([0.1, 0.3, 0.2, 0.4, 0.25])
    assert paired_ratio_ci(0.5 * b, b) == (0.5, 0.5, 0.5)  # every resample: exactly a half
    a = np.array([0.05, 0.2, 0.05, 0.3, 0.1])
    r, lo, hi = paired_ratio_ci(a, b, n_boot=500, seed=1)
    assert r == pytest.approx(a.sum() / b.sum(), rel=1e-12) and lo < r < hi
    idx = np.random.default_rng(1).integers(0, 5, (4000, 5))  # a bootstrap written here, resampling pairs
    ref = np.percentile(a[idx].mean(1) / b[idx].mean(1), [2.5, 97.5])
    assert abs(lo - ref[0]) < 0.05 and abs(hi - ref[1]) < 0.05
    with pytest.raises(ValueError, match="denominator's mean is 0"):
        paired_ratio_ci(a, np.array([1.0, -1.0, 0.0, 0.5, -0.5]))


def test_a_batch_goes_on_from_its_completed_kinds(out, results):
    """Each kind's rows are kept as it completes; a rerun of the batch reads them, not recomputing
    (a value changed in the kept file comes back changed)."""
    kept = sorted(p.name for p in (out / "batches").glob("runs-00000-00001-*.csv"))
    assert kept == ["runs-00000-00001-series.csv", "runs-00000-00001-tension_only.csv",
                    "runs-00000-00001-two_way.csv"]
    path = out / "batches" / "runs-00000-00001-series.csv"
    edited = pd.read_csv(path, keep_default_na=False)
    edited.loc[0, "value"] = 123.5
    edited.to_csv(path, index=False)
    rows = pd.DataFrame(elasticity.run(resolve(config("experiment=elasticity", *TINY)), range(2),
                                       checkpoint=out / "batches" / "runs-00000-00001.pt"), columns=COLUMNS)
    order = ["condition", *KEYS]
    ours = rows.sort_values(order).reset_index(drop=True)
    theirs = results.sort_values(order).reset_index(drop=True)
    assert ours[order].astype(str).equals(theirs[order].astype(str))
    changed = ours["value"].to_numpy() != theirs["value"].to_numpy()
    assert changed.sum() == 1 and ours["value"][changed].tolist() == [123.5]


def test_a_share_of_an_unresolved_benefit_is_marked_not_interpretable():
    """two_way's own benefit (RMSE at K = 0 minus the mid-range mean) straddling 0 makes any
    kind's share of it meaningless: the table says so next to the ratio; a resolved one has no note."""
    from tendon_rl.report.elasticity import NAME, mid_range_gains
    from tendon_rl.report.experiment import Context

    rng = np.random.default_rng(0)
    rows = []
    for task, two_way_gain in (("p2p", 0.2), ("cyclical", 0.0)):
        for run in range(12):
            noise = rng.normal(0, 0.05)
            for kind, gain in (("two_way", two_way_gain + noise), ("tension_only", 0.1 + rng.normal(0, 0.02))):
                for k, v in ((0.0, 0.5 + gain), (2000.0, 0.5), (7000.0, 0.5), (20000.0, 0.6)):
                    rows.append(dict(experiment=NAME, condition=kind, stiffness=k, run=run, task=task, step=0,
                                     joint="mean", metric="rmse", value=v))
    g = mid_range_gains(Context(pd.DataFrame(rows), n_boot=500)).set_index(["task", "kind"])
    assert g.loc[("cyclical", "two_way"), "gain_lo"] < 0 < g.loc[("cyclical", "two_way"), "gain_hi"]
    assert g.loc[("cyclical", "tension_only"), "note"].startswith("not interpretable: two_way's own benefit")
    assert g.loc[("p2p", "two_way"), "gain_lo"] > 0 and g.loc[("p2p", "tension_only"), "note"] == ""
    assert g.loc[("p2p", "tension_only"), "ratio"] == pytest.approx(0.5, abs=0.1)
