"""``python -m tendon_rl.reproduce``: small real runs of the experiments, and bad input."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from tendon_rl.errors import ConfigError
from tendon_rl.report import read_results
from tendon_rl.reproduce import COLUMNS, reproduce

ROOT = Path(__file__).resolve().parent.parent
TINY = ["g2p.babbling_samples=800", "g2p.epochs=2", "g2p.refine_epochs=1", "g2p.attempt_samples=300",
        "progress=false"]


from helpers import reproduce_config as config, umask  # noqa: E402


def test_stiffness_sweep_writes_tidy_results_figures_and_report(tmp_path):
    out = tmp_path / "sweep"
    with umask(0o027):
        reproduce(config("experiment=stiffness_sweep", "runs=2", "stiffness=[0,7000,20000]", f"out={out}", *TINY))
    # Every file written (CSV, digests, JSON, PNG, Markdown) has the user's mode, and no temporary is left.
    written = {p.relative_to(out).as_posix(): oct(p.stat().st_mode & 0o777) for p in out.rglob("*") if p.is_file()}
    assert {"results.csv", "experiment.json", "report.md", "fig3_rmse.png", "batches/runs-00000-00001.csv",
            "batches/runs-00000-00001.sha256"} <= set(written)
    assert set(written.values()) == {"0o640"} and not [n for n in written if n.endswith(".tmp")]
    df = read_results(out / "results.csv")
    assert list(pd.read_csv(out / "results.csv").columns) == COLUMNS
    assert set(df.stiffness) == {0.0, 7000.0, 20000.0} and set(df.run) == {0, 1}
    rmse = df[df.metric == "rmse"]
    assert set(rmse.task) == {"cyclical", "p2p"} and set(rmse.joint) == {"hip", "knee", "mean"}
    assert len(rmse) == 3 * 2 * 2 * 3 and (rmse.step == 0).all() and (rmse.value > 0).all()
    curves = df[df.metric == "train_mse"]
    assert sorted(set(curves.step)) == [1, 2] and len(df[df.metric == "val_mse"]) == len(curves) == 12
    for name in ("report.md", "fig2_training_mse.png", "fig3_rmse.png"):
        assert (out / name).stat().st_size > 0
    report = (out / "report.md").read_text()
    assert "Claim 1" in report and "Claim 2" in report and "nan" not in report.lower()
    # Runs are paired: run i babbled the same at every K, so K alone explains the differences.
    first = (out / "results.csv").read_bytes()
    reproduce(config("experiment=stiffness_sweep", "runs=2", "stiffness=[0,7000,20000]", f"out={out}", *TINY))
    assert (out / "results.csv").read_bytes() == first  # same command, same numbers


def test_adaptation_writes_errors_per_attempt_and_condition(tmp_path):
    out = tmp_path / "adapt"
    reproduce(config("experiment=adaptation", "runs=1", "g2p.adaptation_refinements=2", f"out={out}", *TINY))
    df = read_results(out / "results.csv")
    assert set(df.condition) == {"A_A", "A_B", "B_A", "B_B"}
    assert sorted(set(df.step)) == [0, 1, 2]
    assert set(df.task) == {"cyclical", "p2p"}
    runs_on = df.groupby("condition").stiffness.first().to_dict()
    assert runs_on == {"A_A": 7000.0, "A_B": 1000.0, "B_A": 7000.0, "B_B": 1000.0}
    assert (out / "fig4_adaptation_cyclical.png").exists() and "Claim 3" in (out / "report.md").read_text()


@pytest.mark.parametrize("overrides, message", [
    (["runs=0"], "runs must be an integer >= 1; got 0"),
    (["stiffness=[]"], "stiffness must be a non-empty list"),
    (["stiffness=[0,-5]"], "stiffness values must be finite numbers >= 0"),
    (["stiffness=[0,inf]"], "stiffness values must be finite numbers >= 0"),
    (["experiment=adaptation", "stiffness=[1,2,3]"], "stiffness must have 2 values for adaptation"),
    (["experiment=nope"], "experiment must be one of stiffness_sweep, adaptation"),
    (["model.integrator=rk9"], "model.integrator must be one of"),
    (["g2p.epochs=0"], "g2p.epochs must be an integer >= 1; got 0"),
    (["runs_per_batch=0"], "runs_per_batch must be an integer >= 1; got 0"),
    (["experiment=locomotion_ppo", "checkpoint_s=-1"], "checkpoint_s must be a finite number of seconds >= 0; got -1.0"),
    (["g2p.val_fraction=1.5"], "g2p.val_fraction must be in [0, 1)"),
    (["experiment=locomotion_ppo", "ppo.rollout=100"], "ppo.rollout (100) must be a multiple of minibatch (64)"),
])
def test_bad_input_is_refused_before_any_work(tmp_path, overrides, message):
    out = tmp_path / "out"
    tiny = ["progress=false"] if "experiment=locomotion_ppo" in overrides else TINY  # PPO has no g2p.*
    with pytest.raises(ConfigError) as e:
        reproduce(config(*tiny, *overrides, f"out={out}"))
    assert message in str(e.value)
    assert not out.exists()


def test_an_unwritable_or_foreign_out_is_refused(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    with pytest.raises(ConfigError, match="is not a writable directory"):
        reproduce(config("runs=1", f"out={blocker / 'sub'}", *TINY))
    other = tmp_path / "adapt"
    reproduce(config("experiment=adaptation", "runs=1", "g2p.adaptation_refinements=0", f"out={other}", *TINY))
    before = (other / "results.csv").read_bytes()
    with pytest.raises(ConfigError, match="holds results of experiment 'adaptation'"):
        reproduce(config("experiment=stiffness_sweep", "runs=1", f"out={other}", *TINY))
    assert (other / "results.csv").read_bytes() == before


def test_cli_error_is_one_line(tmp_path):
    env = dict(os.environ, MUJOCO_GL="disable", WANDB_MODE="disabled")
    p = subprocess.run([sys.executable, "-m", "tendon_rl.reproduce", "runs=0", f"out={tmp_path / 'x'}"],
                       capture_output=True, text=True, cwd=ROOT, env=env, timeout=120)
    assert p.returncode == 2
    assert p.stderr.strip() == "tendon_rl.reproduce: error: runs must be an integer >= 1; got 0"


def test_locomotion_ppo_writes_displacement_per_episode(tmp_path):
    out = tmp_path / "ppo"
    reproduce(config("experiment=locomotion_ppo", "runs=2", "stiffness=[0,5000,20000]", "ppo.total_steps=2048",
                     f"out={out}", "progress=false"))
    df = read_results(out / "results.csv")
    assert set(df.metric) == {"displacement", "displacement_m"} and sorted(set(df.step)) == [1, 2]
    assert len(df) == 3 * 2 * 2 * 2
    d = df.pivot_table(index=["stiffness", "run", "step"], columns="metric", values="value")
    np.testing.assert_allclose(d["displacement_m"], 5 * d["displacement"])  # 0.05 s x return vs 0.01 x return
    assert (out / "fig6_ppo.png").stat().st_size > 0 and "Claim 5" in (out / "report.md").read_text()


def test_locomotion_g2p_writes_a_row_per_run_and_metric(tmp_path):
    out = tmp_path / "walk"
    reproduce(config("experiment=locomotion_g2p", "runs=2", "stiffness=[0,4000]", "g2p.babbling_samples=2000",
                     "g2p.epochs=3", "walk_search.max_exploration=3", "walk_search.exploitation=2", f"out={out}",
                     "progress=false"))
    df = read_results(out / "results.csv")
    assert set(df.metric) <= {"success", "reward", "energy", "exploration_attempts"}
    per_run = df[df.metric == "exploration_attempts"]
    assert len(per_run) == 4 and per_run.value.between(1, 3).all()
    assert (out / "fig5_locomotion.png").exists() and "Claim 4" in (out / "report.md").read_text()


def test_an_out_computed_before_g2p_numbers_changed_is_refused_not_mixed(tmp_path):
    """Issue 9's fix changed G2P's numbers for the same config, issue 15's (the value clip
    annealed) PPO's: an experiment out whose manifest predates it (no ``numerics`` in its
    identity) must not resume with old and new batches mixed."""
    from tendon_rl.reproduce import MANIFEST, identity, prepare_out

    for experiment in ("stiffness_sweep", "adaptation", "locomotion_g2p", "locomotion_ppo"):
        cfg = config(f"experiment={experiment}", f"out={tmp_path / experiment}")
        old = {k: v for k, v in identity(cfg).items() if k != "numerics"}
        out = tmp_path / experiment
        out.mkdir()
        (out / MANIFEST).write_text(json.dumps({"experiment": experiment, "identity": old}))
        with pytest.raises(ConfigError, match=r"another config \(differs in: numerics\)"):
            prepare_out(out, cfg)
