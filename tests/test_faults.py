"""The rows of the README's fault table that no other test file covers: what happens to
a run or an experiment when its input, its files or its disk go wrong."""

import json
import os
import resource
import signal
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from tendon_rl.errors import ConfigError
from tendon_rl.reproduce import reproduce

ROOT = Path(__file__).resolve().parent.parent
ENV = dict(os.environ, MUJOCO_GL="disable", WANDB_MODE="disabled")
TINY_G2P = ["g2p.babbling_samples=1200", "g2p.babbling_discard=200", "g2p.epochs=2", "g2p.attempt_samples=400",
            "progress=false"]


def cli(module, *args, preexec_fn=None):
    return subprocess.run([sys.executable, "-m", module, *args], cwd=ROOT, env=ENV, text=True, capture_output=True,
                          timeout=300, check=False, preexec_fn=preexec_fn)


def test_a_completed_run_is_not_run_again(tmp_path):
    first = cli("tendon_rl.train", f"out={tmp_path}", "algo.steps=20", "stiffness=2000")
    assert first.returncode == 0, first.stderr
    (metrics,) = tmp_path.rglob("metrics.json")
    before = metrics.stat().st_mtime_ns
    again = cli("tendon_rl.train", f"out={tmp_path}", "algo.steps=20", "stiffness=2000.0", "task=babble")  # same run
    assert again.returncode == 0 and "is complete; not run again" in again.stderr
    assert metrics.stat().st_mtime_ns == before and again.stdout == first.stdout
    other = cli("tendon_rl.train", f"out={tmp_path}", "algo.steps=20", "stiffness=2001")
    assert other.returncode == 0 and "not run again" not in other.stderr
    assert len(list(tmp_path.rglob("metrics.json"))) == 2


def test_a_damaged_metrics_file_is_not_taken_as_complete(tmp_path):
    assert cli("tendon_rl.train", f"out={tmp_path}", "algo.steps=20").returncode == 0
    (metrics,) = tmp_path.rglob("metrics.json")
    good = json.loads(metrics.read_text())
    metrics.write_text(metrics.read_text()[:40])  # truncated
    p = cli("tendon_rl.train", f"out={tmp_path}", "algo.steps=20")
    assert p.returncode == 0 and "metrics.json is unreadable" in p.stderr and "running again" in p.stderr
    redone = json.loads(metrics.read_text())
    assert {k: v for k, v in redone.items() if k != "timing"} == {k: v for k, v in good.items() if k != "timing"}


def test_an_output_path_that_is_not_a_directory_is_refused(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    p = cli("tendon_rl.train", f"out={blocker / 'runs'}", "algo.steps=20")
    assert p.returncode == 1 and "Not a directory" in p.stderr and str(blocker) in p.stderr
    assert blocker.read_text() == "not a directory"


def _file_size_limit(limit):
    """A full disk, as the process sees it: writes past ``limit`` bytes fail (EFBIG)."""
    def apply():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    return apply


def test_a_full_disk_stops_with_a_message_and_leaves_no_partial_file(tmp_path):
    args = ["experiment=stiffness_sweep", "runs=1", "stiffness=[0,7000]", f"out={tmp_path}", *TINY_G2P]
    p = cli("tendon_rl.reproduce", *args, preexec_fn=_file_size_limit(20_000))  # results fit, figures do not
    assert p.returncode == 1
    assert "tendon_rl.reproduce: error: could not write" in p.stderr and "File too large" in p.stderr
    assert not list(tmp_path.rglob("*.tmp")) and not list(tmp_path.rglob(".*.tmp"))
    for png in tmp_path.glob("*.png"):  # whatever is there is whole
        assert png.read_bytes().endswith(b"IEND\xaeB`\x82")
    # With room again, the same command completes, from the batches already written.
    p = cli("tendon_rl.reproduce", *args)
    assert p.returncode == 0 and "(1 of 1 batches were complete already)" in p.stdout
    assert (tmp_path / "report.md").exists() and (tmp_path / "fig3_rmse.png").exists()


def test_a_figure_that_fails_half_written_leaves_the_file_as_it_was(tmp_path):
    """Every PNG (G2P's, PPO's, the report's) goes through write_figure: a write that fails
    half-way (a full disk) leaves the file as it was and no temporary file."""
    path = tmp_path / "fig.png"
    path.write_bytes(b"the figure before")
    script = ("import matplotlib; matplotlib.use('Agg'); import matplotlib.pyplot as plt, sys; "
              "from tendon_rl.files import write_figure; fig, ax = plt.subplots(); ax.plot(range(100)); "
              "write_figure(sys.argv[1], fig, dpi=100)")
    p = subprocess.run([sys.executable, "-c", script, str(path)], cwd=ROOT, env=ENV, text=True, capture_output=True,
                       timeout=120, preexec_fn=_file_size_limit(4000))  # a PNG of it is ~20 kB
    assert p.returncode == 1 and "File too large" in p.stderr
    assert path.read_bytes() == b"the figure before" and [f.name for f in tmp_path.iterdir()] == ["fig.png"]


def test_an_out_holding_another_config_is_refused_and_more_runs_reuse_the_finished_ones(tmp_path):
    base = ["experiment=stiffness_sweep", "stiffness=[0]", "runs_per_batch=1", f"out={tmp_path}", *TINY_G2P]
    reproduce(config_of(*base, "runs=2"))
    with pytest.raises(ConfigError, match=r"holds stiffness_sweep results of another config \(differs in: g2p\)"):
        reproduce(config_of(*base, "runs=2", "g2p.epochs=3"))
    p = cli("tendon_rl.reproduce", *base, "runs=3")
    assert p.returncode == 0 and "(2 of 3 batches were complete already)" in p.stdout
    assert sorted(pd.read_csv(tmp_path / "results.csv")["run"].unique()) == [0, 1, 2]


def test_a_diverging_stiffness_in_the_middle_of_a_batch_is_flagged_not_averaged(tmp_path):
    out = reproduce(config_of("experiment=stiffness_sweep", "runs=2", "stiffness=[0,1000000,7000]",
                              f"out={tmp_path}", *TINY_G2P))
    diverged = out[out.metric == "diverged"]
    assert set(diverged.stiffness) == {1e6} and len(diverged) == 2
    assert not (out[out.stiffness == 1e6].metric == "rmse").any()
    assert (out[out.stiffness != 1e6].metric == "rmse").sum() == 2 * 2 * 2 * 3  # K x runs x tasks x joints
    assert out.value.notna().all()
    report = (tmp_path / "report.md").read_text()
    assert "nan" not in report.lower() and "diverged" in report


@pytest.mark.parametrize("arg, message", [
    ("runz=3", "Could not override 'runz'"),
    ("runs=abc", "Value 'abc' of type 'str' could not be converted to Integer"),
])
def test_misspelt_keys_and_wrong_types_are_composition_errors(tmp_path, arg, message):
    p = cli("tendon_rl.reproduce", arg, f"out={tmp_path / 'x'}")
    assert p.returncode == 1 and message in p.stderr
    assert not (tmp_path / "x").exists()


from helpers import reproduce_config as config_of  # noqa: E402


def test_a_truncated_results_file_is_refused_by_the_report(tmp_path):
    reproduce(config_of("experiment=stiffness_sweep", "runs=1", "stiffness=[0,7000]", f"out={tmp_path}", *TINY_G2P))
    text = (tmp_path / "results.csv").read_text()
    cut = tmp_path / "cut.csv"
    cut.write_text(text[: text.index("\n", len(text) // 2) + 8])  # stops in the middle of a row
    p = cli("tendon_rl.report", str(cut), str(tmp_path / "report"))
    assert p.returncode == 2 and p.stderr.startswith(f"python -m tendon_rl.report: error: {cut}: ")
    assert "NaN" in p.stderr and "row(s)" in p.stderr
    assert not (tmp_path / "report").exists() or not any((tmp_path / "report").iterdir())
