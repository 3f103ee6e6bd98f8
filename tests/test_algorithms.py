"""Algorithms as modules: ``algo=sac`` composed from TorchRL parts, and an algorithm from
another package, installed with pip, that registers itself through the
``tendon_rl.algos`` entry point without any edit to tendon_rl."""

import json
import math
import re
import subprocess
import sys

import pytest

from tendon_rl import algos
from tendon_rl.errors import ConfigError
from tendon_rl.train import run

from helpers import ROOT, cli, config  # noqa: E402
TINY_SAC = ("algo=sac", "task=locomotion", "algo.total_frames=600", "algo.frames_per_batch=200",
            "algo.init_random_frames=200", "algo.batch_size=32", "algo.hidden=[64,64]")






def numbers(record: dict) -> dict:
    return {k: v for k, v in record.items() if isinstance(v, (int, float)) and not isinstance(v, bool)}


def test_sac_runs_and_writes_finite_metrics(tmp_path):
    cfg = config(*TINY_SAC)
    assert algos.registry.of(cfg).name == "sac"
    record = run(cfg, tmp_path)
    saved = json.loads((tmp_path / "metrics.json").read_text())
    assert saved == record and saved["algo"] == "sac"
    assert saved["frames"] == 600 and saved["gradient_steps"] > 0
    assert saved["episodes"] == 0 and saved["episode_return_mean"] is None  # 600 < one 1000-step episode
    for key in ("loss_actor", "loss_qvalue", "loss_alpha", "alpha", "entropy"):
        assert isinstance(saved[key], float), key
    assert saved["timing"]["frames_per_second"] > 0
    assert all(math.isfinite(v) for v in numbers(saved).values())


def test_sac_counts_finished_episodes(tmp_path):
    # Two simulations, one 1000-step locomotion episode each.
    cfg = config("algo=sac", "task=locomotion", "algo.num_envs=2", "algo.total_frames=2000",
                 "algo.frames_per_batch=500", "algo.init_random_frames=1000", "algo.batch_size=32",
                 "algo.hidden=[32]", "algo.utd_ratio=0.02")
    record = run(cfg, tmp_path)
    assert record["episodes"] == 2 and math.isfinite(record["episode_return_mean"])
    assert record["gradient_steps"] == 3 * 10  # after batches 2, 3, 4 (from 1000 frames on)


@pytest.mark.parametrize("override, message", [
    ("algo.lr=-1", "algo.lr must be a finite number > 0; got -1.0"),
    ("algo.tau=0", "algo.tau must be a number in (0, 1]"),
    ("algo.gamma=1.5", "algo.gamma must be a number in [0, 1]"),
    ("algo.hidden=[]", "algo.hidden must be a non-empty list"),
    ("algo.buffer_size=8", "algo.buffer_size must be an integer >= 32"),
    ("algo.frames_per_batch=201", "algo.frames_per_batch must be a multiple of num_envs=2"),
    ("algo.total_frames=100", "algo.total_frames must be an integer >= 200"),
    ("algo.utd_ratio=0", "algo.utd_ratio must be a finite number > 0"),
])
def test_sac_rejects_bad_values(tmp_path, override, message):
    cfg = config(*TINY_SAC, "algo.num_envs=2", override)
    with pytest.raises(ConfigError, match=re.escape(message)):
        run(cfg, tmp_path)
    assert not (tmp_path / "metrics.json").exists()


README = (ROOT / "README.md").read_text()


def readme_block(first_line: str) -> str:
    """The README's code block that starts with ``first_line`` (the plugin's files, as written there)."""
    return next(b for b in re.findall(r"```\w+\n(.*?)```", README, re.S) if b.startswith(first_line))


def pip(*args):
    return subprocess.run([sys.executable, "-m", "pip", *args, "-q", "--disable-pip-version-check"],
                          check=False, capture_output=True, text=True, timeout=300)


@pytest.fixture(scope="module")
def installed_plugin(tmp_path_factory):
    """``my_algo_pkg`` built and installed into this environment by pip (no network), then removed."""
    pkg_dir = tmp_path_factory.mktemp("plugin") / "my_algo_pkg"
    (pkg_dir / "my_algo_pkg").mkdir(parents=True)
    (pkg_dir / "pyproject.toml").write_text(readme_block("# my_algo_pkg/pyproject.toml"))
    (pkg_dir / "my_algo_pkg" / "__init__.py").write_text(readme_block("# my_algo_pkg/__init__.py"))
    try:
        out = pip("install", "--no-deps", "--no-build-isolation", "--no-index", str(pkg_dir))
        assert out.returncode == 0, out.stdout + out.stderr
        yield pkg_dir
    finally:
        out = pip("uninstall", "-y", "my_algo_pkg")
        assert out.returncode == 0, out.stdout + out.stderr


def test_external_package_registers_an_algorithm(installed_plugin, tmp_path):
    out = cli(tmp_path, "algo=mine", "algo.steps=50", "algo.num_envs=2")  # the README's command, on 2 envs
    assert out.returncode == 0, out.stderr
    record = json.loads((tmp_path / "metrics.json").read_text())
    assert record["algo"] == "mine" and record["steps"] == 50 and record["num_envs"] == 2
    assert record["task"] == "locomotion"
    assert math.isfinite(record["mean_chassis_x"])
    assert "steps=50" in out.stdout

    listed = cli(tmp_path / "nope", "algo=nope")
    assert listed.returncode == 2
    available = listed.stderr.split("algo must be one of", 1)[1].split(";")[0].replace(",", " ").split()
    assert {"mine", "sac", "random", "g2p"} <= set(available), listed.stderr


@pytest.mark.parametrize("args, curve", [(("algo=random", "algo.steps=200"), "train/mean_reward"),
                                         (TINY_SAC, "train/loss_qvalue")], ids=["random", "sac"])
def test_every_algorithm_logs_to_wandb_when_asked(tmp_path, monkeypatch, args, curve):
    """One logger for all: random and SAC write an offline wandb run holding their curve
    and their final metrics, as G2P and PPO do."""
    monkeypatch.delenv("WANDB_MODE", raising=False)
    run(config(*args, "wandb.mode=offline"), tmp_path)
    (offline,) = (tmp_path / "wandb").glob("offline-run-*/*.wandb")
    data = offline.read_bytes()  # wandb's protobuf records: the metric names are there as text
    for key in (curve, "eval/episodes", "eval/diverged_episodes"):
        assert key.encode() in data, key
