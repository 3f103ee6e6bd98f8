"""Sweeps that survive: killed or interrupted part-way, the same command goes on from
what was complete, recomputes nothing finished, and ends with the uninterrupted numbers."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest
import torch

ROOT = Path(__file__).resolve().parent.parent
ENV = dict(os.environ, MUJOCO_GL="disable", WANDB_MODE="disabled")
TINY_G2P = ["g2p.babbling_samples=1200", "g2p.babbling_discard=200", "g2p.epochs=2", "g2p.attempt_samples=400"]


def _as_at_a_terminal():
    # A shell without job control starts background jobs with SIGINT ignored, and Python
    # then never turns it into KeyboardInterrupt: give the command the terminal's default.
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def start(module, *args):
    return subprocess.Popen([sys.executable, "-m", module, *args], cwd=ROOT, env=ENV, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, preexec_fn=_as_at_a_terminal)


def finish(proc, timeout=300):
    out, err = proc.communicate(timeout=timeout)
    return proc.returncode, out, err


def wait_for(predicate, proc, timeout=120):
    t = time.monotonic()
    while not predicate():
        if proc.poll() is not None:
            raise AssertionError(f"the process ended (rc {proc.returncode}) before it could be interrupted: "
                                 f"{proc.stderr.read()[-2000:]}")
        if time.monotonic() - t > timeout:
            proc.kill()
            raise AssertionError("timed out waiting")
        time.sleep(0.02)


def test_a_killed_experiment_resumes_without_recomputing_and_gives_the_same_results(tmp_path):
    args = ["experiment=stiffness_sweep", "runs=6", "stiffness=[0,7000]", "progress=false", *TINY_G2P]
    whole = start("tendon_rl.reproduce", *args, "runs_per_batch=6", f"out={tmp_path / 'whole'}")
    assert finish(whole)[0] == 0

    out = tmp_path / "killed"
    batches = out / "batches"
    proc = start("tendon_rl.reproduce", *args, "runs_per_batch=1", f"out={out}")
    wait_for(lambda: len(list(batches.glob("*.sha256"))) >= 2, proc)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert not (out / "results.csv").exists()
    kept = {p.name: p.stat().st_mtime_ns for p in batches.glob("*.csv") if p.with_suffix(".sha256").exists()}
    assert 2 <= len(kept) < 6 and not list(out.rglob("*.tmp"))  # only whole batches are there

    rc, stdout, _ = finish(start("tendon_rl.reproduce", *args, "runs_per_batch=1", f"out={out}"))
    assert rc == 0 and f"({len(kept)} of 6 batches were complete already)" in stdout
    assert {p.name: p.stat().st_mtime_ns for p in batches.glob("*.csv") if p.name in kept} == kept  # not redone
    assert len(list(batches.glob("*.csv"))) == 6
    assert (out / "results.csv").read_bytes() == (tmp_path / "whole" / "results.csv").read_bytes()


def test_a_killed_ppo_experiment_resumes_from_its_checkpoint(tmp_path):
    args = ["experiment=locomotion_ppo", "runs=1", "stiffness=[0,5000]", "ppo.total_steps=3072", "progress=false"]
    assert finish(start("tendon_rl.reproduce", *args, f"out={tmp_path / 'whole'}"))[0] == 0

    out = tmp_path / "killed"
    ckpt = out / "batches" / "runs-00000-00000.pt"
    proc = start("tendon_rl.reproduce", *args, "checkpoint_s=0", f"out={out}")
    wait_for(ckpt.exists, proc)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert not (out / "results.csv").exists()

    rc, _, stderr = finish(start("tendon_rl.reproduce", *args, f"out={out}"))
    assert rc == 0, stderr
    assert "PPO: resuming" in stderr and "of 12" in stderr
    assert (out / "results.csv").read_bytes() == (tmp_path / "whole" / "results.csv").read_bytes()


def test_ctrl_c_stops_a_run_cleanly_and_the_same_command_resumes_it(tmp_path):
    args = ["algo=ppo", "stiffness=5000", "algo.total_steps=6144", "checkpoint_s=0"]
    whole = start("tendon_rl.train", *args, f"out={tmp_path / 'whole'}")
    assert finish(whole)[0] == 0
    (expected,) = (tmp_path / "whole").rglob("metrics.json")

    out = tmp_path / "interrupted"
    proc = start("tendon_rl.train", *args, f"out={out}")
    wait_for(lambda: any(out.rglob("checkpoint.pt")), proc)
    proc.send_signal(signal.SIGINT)
    rc, _, stderr = finish(proc)
    assert rc == 130 and "interrupted" in stderr and "runs it again" in stderr
    assert not any(out.rglob("metrics.json")) and not any(out.rglob("*.tmp"))

    assert "PPO: checkpoint saved after update" in stderr  # Ctrl-C saved the update under way
    (ckpt,) = out.rglob("checkpoint.pt")
    before = torch.load(ckpt, weights_only=True)["seconds"]

    rc, stdout, stderr = finish(start("tendon_rl.train", *args, f"out={out}"))
    assert rc == 0 and "PPO: resuming" in stderr, stderr
    (resumed,) = out.rglob("metrics.json")
    assert resumed.relative_to(out) == expected.relative_to(tmp_path / "whole")  # the same run id
    drop = lambda r: {k: v for k, v in r.items() if k != "timing"}  # noqa: E731
    record = json.loads(resumed.read_text())
    assert drop(record) == drop(json.loads(expected.read_text()))
    # The time of the whole training: the interrupted process's too, up to its checkpoint.
    assert record["timing"]["seconds"] > before > 0
    assert (resumed.parent / "learning_curve.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # The summary line names its quantities with their units.
    assert "K = 5000 N/m, seed 0: 6 episodes in " in stdout and f"{record['timing']['seconds']:.1f} s;" in stdout
    assert f"last episode's displacement {record['displacement_m'][-1]:.3f} m" in stdout


@pytest.mark.parametrize("damage", ["truncate", "garbage"])
def test_a_damaged_batch_file_is_refused_not_taken_as_complete(tmp_path, damage):
    args = ["experiment=stiffness_sweep", "runs=2", "runs_per_batch=1", "stiffness=[0]", "progress=false",
            *TINY_G2P, f"out={tmp_path}"]
    assert finish(start("tendon_rl.reproduce", *args))[0] == 0
    batch = tmp_path / "batches" / "runs-00001-00001.csv"
    text = batch.read_text()
    # Cut at a line end: what is left parses as results, only fewer.
    batch.write_text(text[: text.index("\n", len(text) // 2) + 1] if damage == "truncate" else "not,a\nfile\n")
    (tmp_path / "results.csv").unlink()
    rc, _, stderr = finish(start("tendon_rl.reproduce", *args))
    assert rc == 2 and "runs-00001-00001.csv is not the batch of results that was written" in stderr
    assert "delete it to compute that batch again" in stderr
    assert not (tmp_path / "results.csv").exists()


def test_ctrl_c_stops_an_experiment_keeping_its_completed_batches(tmp_path):
    args = ["experiment=stiffness_sweep", "runs=4", "runs_per_batch=1", "stiffness=[0]", "progress=false",
            *TINY_G2P, f"out={tmp_path}"]
    proc = start("tendon_rl.reproduce", *args)
    wait_for(lambda: any((tmp_path / "batches").glob("*.sha256")), proc)
    proc.send_signal(signal.SIGINT)
    rc, _, stderr = finish(proc)
    assert rc == 130 and "interrupted; the completed batches" in stderr and "Traceback" not in stderr
    kept = len(list((tmp_path / "batches").glob("*.sha256")))
    assert not (tmp_path / "results.csv").exists() and not list(tmp_path.rglob("*.tmp"))
    rc, stdout, _ = finish(start("tendon_rl.reproduce", *args))
    assert rc == 0 and f"({kept} of 4 batches were complete already)" in stdout


def test_a_batch_of_other_runs_is_not_taken_as_complete_when_the_batching_changes(tmp_path):
    """A batch is its runs: the same out asked with another runs_per_batch (not part of the
    identity: a run's numbers do not depend on its batch) computes the batches it lacks, keeps
    the one it has (runs 2-2), and ends with the same results.csv: each run's rows once, never
    a batch of other runs taken for one."""
    from helpers import reproduce_config
    from tendon_rl.reproduce import reproduce

    args = ["experiment=stiffness_sweep", "runs=3", "stiffness=[0]", "progress=false", *TINY_G2P, f"out={tmp_path}"]
    reproduce(reproduce_config(*args, "runs_per_batch=2"))
    first = (tmp_path / "results.csv").read_bytes()
    kept = (tmp_path / "batches" / "runs-00002-00002.csv").stat().st_mtime_ns
    reproduce(reproduce_config(*args, "runs_per_batch=1"))
    assert (tmp_path / "batches" / "runs-00002-00002.csv").stat().st_mtime_ns == kept
    rows = pd.read_csv(tmp_path / "results.csv")
    assert rows.groupby("run").size().nunique() == 1 and sorted(rows.run.unique()) == [0, 1, 2]
    assert (tmp_path / "results.csv").read_bytes() == first
