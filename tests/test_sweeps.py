"""Sweeps through the real command line: in parallel with joblib (the default launcher), on a
Ray cluster (``hydra/launcher=ray``, a real one started on loopback) and a local Ray
instance, and gathered into one results.csv and report (real runs and files, no mocks)."""

import contextlib
import json
import math
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd
import pytest

from tendon_rl.gather import COLUMNS, find_runs, gather, results_table

ROOT = Path(__file__).resolve().parent.parent
# Ray on one machine, loopback only (its single-node mode), and no usage statistics sent.
ENV = dict(os.environ, MUJOCO_GL="disable", WANDB_MODE="disabled", RAY_USAGE_STATS_ENABLED="0",
           RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER="0")
SWEEP = ("task=cyclical", "algo.steps=300", "stiffness=0,2000", "seed=0,1")
N_RUNS = 4


def command(module, *args, timeout=240):
    return subprocess.run([sys.executable, "-m", module, *args], check=False, capture_output=True,
                          text=True, cwd=ROOT, env=ENV, timeout=timeout)


def sweep(out, *args):
    return command("tendon_rl.train", "-m", f"out={out}", *SWEEP, *args)


def records(out):
    """run id -> metrics.json record without the machine's timing."""
    recs = [json.loads(p.read_text()) for p in sorted(Path(out).rglob("metrics.json"))]
    return {r["run_id"]: {k: v for k, v in r.items() if k != "timing"} for r in recs}


def summaries(stdout):
    return [line for line in stdout.splitlines() if line.startswith("algo=random, task=cyclical")]


@pytest.fixture(scope="module", autouse=True)
def ray_env():
    """Ray's files (sessions, sockets, the current cluster's address) in a directory of this
    module's own, short enough for the sockets' paths, removed after; and the token that
    Ray's clusters authenticate with (required by default), in the environment rather than
    in ~/.ray/auth_token."""
    path = tempfile.mkdtemp(prefix="tr-ray-")
    ENV.update(RAY_TMPDIR=path, RAY_AUTH_TOKEN=secrets.token_hex(32))
    yield path
    shutil.rmtree(path, ignore_errors=True)


@pytest.fixture(scope="module")
def joblib_sweep(tmp_path_factory):
    out = tmp_path_factory.mktemp("joblib")
    return out, sweep(out)


def test_joblib_sweep_runs_in_parallel_and_skips_completed_runs(joblib_sweep):
    out, p = joblib_sweep
    assert p.returncode == 0, p.stderr[-3000:]
    assert "Joblib.Parallel(n_jobs=-1" in p.stdout  # the default launcher, one process per core
    files = sorted(out.glob("random/*/metrics.json"))
    assert len(files) == N_RUNS
    assert {(r["stiffness"], r["seed"]) for r in records(out).values()} == {(0, 0), (0, 1), (2000, 0), (2000, 1)}
    lines = summaries(p.stdout)  # each job's one-line summary, as a single run prints it
    assert len(lines) == N_RUNS and all(" -> " in line for line in lines)
    before = {f: (f.stat().st_mtime_ns, f.read_bytes()) for f in files}

    again = sweep(out)
    assert again.returncode == 0, again.stderr[-3000:]
    assert again.stderr.count("is complete; not run again") == N_RUNS
    assert {f: (f.stat().st_mtime_ns, f.read_bytes()) for f in files} == before  # nothing recomputed


@pytest.fixture(scope="module")
def ray_cluster(tmp_path_factory):
    """A real Ray cluster (head node) on loopback: 2 CPUs, no dashboard; stopped after.
    (Ray comes with the test extra: pip install -e '.[test]'.)"""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    log = tmp_path_factory.mktemp("ray") / "ray_start.log"
    ray = Path(sys.executable).with_name("ray")
    with open(log, "w") as fh:
        head = subprocess.Popen([str(ray), "start", "--head", "--node-ip-address=127.0.0.1", f"--port={port}",
                                 "--num-cpus=2", "--include-dashboard=false", "--disable-usage-stats", "--block"],
                                stdout=fh, stderr=subprocess.STDOUT, env=ENV, start_new_session=True)
    try:
        deadline = time.monotonic() + 90
        while "Ray runtime started" not in log.read_text():
            assert head.poll() is None and time.monotonic() < deadline, log.read_text()[-3000:]
            time.sleep(0.5)
        yield f"127.0.0.1:{port}"
    finally:
        # the head and all it started are in its own process group: ask, then make sure
        for sig, wait in ((signal.SIGTERM, 2), (signal.SIGKILL, 10)):
            with contextlib.suppress(ProcessLookupError):
                os.killpg(head.pid, sig)
            with contextlib.suppress(subprocess.TimeoutExpired):
                head.wait(timeout=wait)


def test_ray_cluster_sweep_gives_the_joblib_sweeps_results(joblib_sweep, ray_cluster, tmp_path):
    jout, jp = joblib_sweep
    assert jp.returncode == 0
    out = tmp_path / "ray"
    p = sweep(out, "hydra/launcher=ray", f"hydra.launcher.address={ray_cluster}")
    assert p.returncode == 0, p.stderr[-3000:]
    assert "Connected to Ray cluster" in p.stderr
    assert len(summaries(p.stdout)) == N_RUNS  # each job's summary, printed by the driver
    assert records(out) == records(jout)  # the same runs, directories and numbers
    assert sorted(d.name for d in out.glob("random/*")) == sorted(d.name for d in jout.glob("random/*"))
    g_ray, g_job = gather(out, tmp_path / "g_ray"), gather(jout, tmp_path / "g_job")
    assert pd.read_csv(g_ray.paths[0]).equals(pd.read_csv(g_job.paths[0]))


def test_local_ray_instance_skips_completed_runs_and_reports_errors(joblib_sweep, tmp_path):
    jout, jp = joblib_sweep
    assert jp.returncode == 0
    out = tmp_path / "sweep"
    shutil.copytree(jout, out)
    # address=null: a local instance of its own, started for the sweep and stopped after it
    p = command("tendon_rl.train", "-m", f"out={out}", "task=cyclical", "algo.steps=300", "stiffness=0,2000,-1",
                "seed=0", "hydra/launcher=ray", "hydra.launcher.local_cpus=2")
    assert "Started a local Ray instance" in p.stderr
    assert p.returncode == 2, p.stderr[-3000:]  # as a single run with stiffness=-1 exits
    assert p.stderr.count("is complete; not run again") == 2
    assert p.stderr.count("tendon_rl.train: error: stiffness must be a finite number >= 0") == 1
    assert records(out) == records(jout)


def test_gather_writes_the_table_report_and_figure(joblib_sweep, tmp_path):
    jout, jp = joblib_sweep
    assert jp.returncode == 0
    sweep_dir = tmp_path / "sweep"
    shutil.copytree(jout, sweep_dir)
    # a run that has not finished (no metrics.json) and one whose metrics.json is not a record
    unfinished = sweep_dir / "random" / "cyclical-k7000-s0-0123456789"
    (unfinished / ".hydra").mkdir(parents=True)
    (unfinished / "config.yaml").write_text("stiffness: 7000.0\nseed: 0\n")
    broken = sweep_dir / "random" / "cyclical-k7000-s1-9876543210"
    broken.mkdir()
    (broken / "metrics.json").write_text('{"algo": "random", "stiffness": 7000.0')
    out = tmp_path / "gathered"
    p = command("tendon_rl.gather", str(sweep_dir), "--out", str(out), timeout=120)
    assert p.returncode == 0, p.stderr
    assert f"{N_RUNS} complete runs (2 incomplete" in p.stdout

    text = (out / "results.csv").read_text()
    assert "nan" not in text.lower() and "inf" not in text.lower()
    df = pd.read_csv(out / "results.csv", keep_default_na=False)
    assert list(df.columns) == COLUMNS
    expected = set()
    for rec in records(jout).values():
        for k, v in rec.items():
            if k not in ("algo", "task", "stiffness", "seed", "num_envs", "run_id", "config_hash") and v is not None:
                expected.add(("train_random", "", float(rec["stiffness"]), rec["seed"], "cyclical", 0, "", k, float(v)))
    assert set(df.itertuples(index=False, name=None)) == expected and len(df) == len(expected)
    assert 7000.0 not in set(df["stiffness"])  # the incomplete runs are not counted
    assert not {"seconds", "steps_per_second", "episode_return_mean", "run_id"} & set(df["metric"])

    report = (out / "report.md").read_text()
    assert "## Incomplete runs (not counted)" in report
    assert "cyclical-k7000-s0-0123456789" in report and "cyclical-k7000-s1-9876543210" in report
    assert "| mean_reward | - | 2000 | 2 |" in report and "| n |" in report
    assert not any(w in report.lower().split() for w in ("nan", "inf"))
    png = out / "train_random_vs_stiffness.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and f"]({png.name})" in report
    assert not list(out.glob(".*.tmp"))


def test_gather_turns_records_into_tidy_rows(tmp_path):
    """Dicts (joints, nested), curves, booleans; None, text and NaN left out; the config field
    that differs between runs becomes the condition; the same run found twice counts once."""
    def run(name, seed, steps, **metrics):
        d = tmp_path / "g2p" / name
        d.mkdir(parents=True)
        (d / "config.yaml").write_text(f"task: babble\nstiffness: 2000.0\nseed: {seed}\nsteps: {steps}\n"
                                       f"out: {tmp_path}\nalgo:\n  epochs: 2\n")
        rec = {"algo": "g2p", "task": "babble", "stiffness": 2000.0, "seed": seed, "num_envs": 1,
               "run_id": name, "config_hash": f"h{name}", **metrics, "timing": {"seconds": 1.5}}
        (d / "metrics.json").write_text(json.dumps(rec))
        return d

    run("a", 0, 10, diverged=False, train_mse=[0.5, 0.25], rmse_cyclical={"hip": 0.1, "knee": 0.3, "mean": 0.2},
        nested={"p2p": {"hip": 1.0}}, note="text", missing=None, bad=float("nan"))
    run("b", 1, 20, diverged=True, train_mse=[0.4, None, 0.2], rmse_cyclical={"hip": 0.2, "knee": 0.4, "mean": 0.3},
        nested={"p2p": {"hip": 2.0}}, note="text", missing=None, bad=float("nan"))
    dup = tmp_path / "copy"
    shutil.copytree(tmp_path / "g2p" / "a", dup / "a")
    runs, incomplete, duplicates = find_runs(tmp_path)
    assert len(runs) == 2 and not incomplete
    assert [(p.name, q.name) for p, q in duplicates] == [("a", "a")]
    df = results_table(runs)
    got = {tuple(r) for r in df[["condition", "run", "step", "joint", "metric", "value"]].itertuples(index=False)}
    assert got == {
        ("steps=10", 0, 0, "", "diverged", 0.0), ("steps=20", 1, 0, "", "diverged", 1.0),
        ("steps=10", 0, 1, "", "train_mse", 0.5), ("steps=10", 0, 2, "", "train_mse", 0.25),
        ("steps=20", 1, 1, "", "train_mse", 0.4), ("steps=20", 1, 3, "", "train_mse", 0.2),
        ("steps=10", 0, 0, "hip", "rmse_cyclical", 0.1), ("steps=10", 0, 0, "knee", "rmse_cyclical", 0.3),
        ("steps=10", 0, 0, "mean", "rmse_cyclical", 0.2), ("steps=20", 1, 0, "hip", "rmse_cyclical", 0.2),
        ("steps=20", 1, 0, "knee", "rmse_cyclical", 0.4), ("steps=20", 1, 0, "mean", "rmse_cyclical", 0.3),
        ("steps=10", 0, 0, "hip", "nested.p2p", 1.0), ("steps=20", 1, 0, "hip", "nested.p2p", 2.0),
    }
    assert set(df["experiment"]) == {"train_g2p"} and set(df["task"]) == {"babble"}
    g = gather(tmp_path, tmp_path / "out")
    assert all(math.isfinite(v) for v in pd.read_csv(g.paths[0])["value"])
    assert (tmp_path / "out" / "train_g2p_curves.png").exists()
    report = (tmp_path / "out" / "report.md").read_text()
    assert "train_mse (last)" in report and "## The same run twice (counted once)" in report


def test_gather_of_a_directory_without_a_complete_run_is_an_error(tmp_path):
    (tmp_path / "random" / "cyclical-k0-s0-0000000000" / ".hydra").mkdir(parents=True)
    p = command("tendon_rl.gather", str(tmp_path), timeout=120)
    assert p.returncode == 2
    assert p.stderr.strip().splitlines() == [
        (f"tendon_rl.gather: error: no complete run (a metrics.json of tendon_rl.train) under {tmp_path} "
         "(1 incomplete run directories)")]
    assert not (tmp_path / "results.csv").exists() and not (tmp_path / "report.md").exists()


def test_gather_pairs_a_walk_search_recorded_under_its_old_name_with_a_new_one(tmp_path):
    """A run written before ``locomotion`` became ``walk_search`` differs from a new one only
    in its threshold, and the condition names that option once, by its new name."""
    for name, group, threshold in (("old", "locomotion", 2.5), ("new", "walk_search", 3.0)):
        d = tmp_path / "g2p" / name
        d.mkdir(parents=True)
        (d / "config.yaml").write_text(f"task: walk\nstiffness: 2000.0\nseed: 0\nalgo:\n  {group}:\n"
                                       f"    threshold: {threshold}\n    steps: 10\n")
        (d / "metrics.json").write_text(json.dumps({"algo": "g2p", "task": "walk", "stiffness": 2000.0, "seed": 0,
                                                    "run_id": name, "config_hash": f"h{name}", "reward": 1.0}))
    runs, _, _ = find_runs(tmp_path)
    assert set(results_table(runs)["condition"]) == {"algo.walk_search.threshold=2.5",
                                                     "algo.walk_search.threshold=3"}
