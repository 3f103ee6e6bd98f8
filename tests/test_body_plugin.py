"""A body from another package: it registers through the ``tendon_rl.bodies`` entry point,
with no edit to tendon_rl, shows in ``train --help`` and runs with ``body=NAME`` in train,
reproduce and codesign. The package is installed the way pip leaves one (its module and
a ``.dist-info`` naming the entry point) in a directory on PYTHONPATH: what
``importlib.metadata`` reads, without pip's minutes."""

import json
import os
import subprocess
import sys

import pytest

from helpers import ROOT

PACKAGE = {
    "twotendon_body/__init__.py": '''"""A body of two tendons: tests/data/two_tendons.xml of tendon_rl's checkout."""
from tendon_rl.envs.mjcf_body import from_file

MODEL = {model!r}


def make(path=None, **fields):
    if path:
        raise ValueError("body.path: twotendon is its own model")
    return from_file("twotendon", MODEL, **fields)
''',
    "twotendon_body-0.1.dist-info/METADATA": "Metadata-Version: 2.1\nName: twotendon-body\nVersion: 0.1\n",
    "twotendon_body-0.1.dist-info/entry_points.txt": "[tendon_rl.bodies]\ntwotendon = twotendon_body:make\n",
}
TINY_G2P = ("algo=g2p", "body=twotendon", "stiffness=100", "algo.babbling_samples=600", "algo.babbling_discard=100",
            "algo.epochs=1", "algo.attempt_samples=200", "algo.refine_epochs=1")


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    root = tmp_path_factory.mktemp("site")
    for name, text in PACKAGE.items():
        (root / name).parent.mkdir(parents=True, exist_ok=True)
        (root / name).write_text(text.format(model=str(ROOT / "tests" / "data" / "two_tendons.xml")))
    return root


def command(site, cwd, *args):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(site), str(ROOT)]), MUJOCO_GL="disable",
               WANDB_MODE="disabled")
    return subprocess.run([sys.executable, "-m", *args], capture_output=True, text=True, cwd=cwd, env=env,
                          timeout=600)


def test_a_body_of_another_package_shows_in_help_and_trains(site, tmp_path):
    p = command(site, tmp_path, "tendon_rl.train", "--help")
    assert p.returncode == 0, p.stderr
    assert "one of leg, myoelbow, motorfinger, myofinger, mjcf, twotendon" in p.stdout
    p = command(site, tmp_path, "tendon_rl.train", *TINY_G2P, "out=runs")
    assert p.returncode == 0, p.stderr
    (run_dir,) = [f.parent for f in (tmp_path / "runs" / "g2p").glob("*/metrics.json")]
    record = json.loads((run_dir / "metrics.json").read_text())
    assert set(record["rmse_cyclical"]) == {"hinge", "mean"} and record["rmse_p2p"]["mean"] > 0
    assert "name: twotendon" in (run_dir / "config.yaml").read_text()


def test_a_body_of_another_package_runs_in_reproduce_and_codesign(site, tmp_path):
    p = command(site, tmp_path, "tendon_rl.reproduce", "experiment=stiffness_sweep", "body=twotendon",
                "runs=1", "stiffness=[0,100]", "g2p.babbling_samples=600", "g2p.babbling_discard=100",
                "g2p.epochs=1", "g2p.attempt_samples=200", "g2p.refine_epochs=1", "out=sweep")
    assert p.returncode == 0, p.stderr
    assert (tmp_path / "sweep").is_dir()
    p = command(site, tmp_path, "tendon_rl.codesign", "body=twotendon", "objective=cyclical", "--cfg", "job")
    assert p.returncode == 0 and "name: twotendon" in p.stdout, p.stderr
    # A name no package registers is refused in one line, naming the registered ones.
    p = command(site, tmp_path, "tendon_rl.train", "algo=g2p", "body=nobody")
    assert p.returncode != 0 and "body must be one of leg, myoelbow, motorfinger, myofinger, mjcf, twotendon" in p.stderr
