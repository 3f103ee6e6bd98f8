"""tendon_rl installed as a user installs it (``pip install .``, not editable): every
command runs from any directory, its configs coming with the package."""

import os
import subprocess
import sys

import pytest

from helpers import ROOT


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """The package built from this checkout and installed into a directory of its own."""
    target = tmp_path_factory.mktemp("site")
    p = subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "--no-build-isolation", "--no-index",
                        "--target", str(target), "-q", "--disable-pip-version-check", str(ROOT)],
                       capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stdout + p.stderr
    assert (target / "tendon_rl" / "configs" / "train.yaml").exists()
    return target


def test_every_command_runs_from_any_directory(installed, tmp_path):
    env = dict(os.environ, PYTHONPATH=str(installed), MUJOCO_GL="disable", WANDB_MODE="disabled")

    def command(*args):
        return subprocess.run([sys.executable, *args], capture_output=True, text=True, cwd=tmp_path,
                              env=env, timeout=300)

    p = command("-m", "tendon_rl.train", "task=cyclical", "algo.steps=20", "out=runs")
    assert p.returncode == 0, p.stderr
    assert str(installed) in command("-c", "import tendon_rl; print(tendon_rl.__file__)").stdout  # not the checkout
    assert len(list((tmp_path / "runs" / "random").glob("cyclical-k0-s0-*/metrics.json"))) == 1
    p = command("-m", "tendon_rl.reproduce", "experiment=adaptation", "--cfg", "job")
    assert p.returncode == 0 and "adaptation_refinements: 5" in p.stdout, p.stderr
    p = command("-m", "tendon_rl.codesign", "objective=cyclical", "--cfg", "job")
    assert p.returncode == 0 and "objective: cyclical" in p.stdout and "popsize: 8" in p.stdout, p.stderr
    for module in ("tendon_rl.gather", "tendon_rl.view", "tendon_rl.report"):
        p = command("-m", module, "--help")
        assert p.returncode == 0 and p.stdout.startswith("usage:"), (module, p.stderr)
