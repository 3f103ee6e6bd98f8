"""A body from another package: the README's "Adding a body" package, installed by pip as
written there, registers through the ``tendon_rl.bodies`` entry point with no edit to
tendon_rl, shows in ``--help`` and runs with ``body=NAME`` in train, reproduce and codesign.

pip installs it into a directory of its own (``--target``), put on PYTHONPATH of the
commands run here, so that this environment, which other tests share, is left as it was."""

import csv
import json
import os
import re
import subprocess
import sys

import pytest

from helpers import ROOT

README = (ROOT / "README.md").read_text()
NAME = "elbow2"  # the README package's body
G2P_TINY = ("babbling_samples=600", "babbling_discard=100", "epochs=1", "attempt_samples=200", "refine_epochs=1")


def readme_block(first_line: str) -> str:
    """The README's code block that starts with ``first_line`` (the package's files, as written there)."""
    return next(b for b in re.findall(r"```\w+\n(.*?)```", README, re.S) if b.startswith(first_line))


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    """Where pip installed ``my_body_pkg`` (no network, no dependencies: tendon_rl is here)."""
    root = tmp_path_factory.mktemp("body_plugin")
    pkg = root / "my_body_pkg"
    (pkg / "my_body_pkg").mkdir(parents=True)
    (pkg / "pyproject.toml").write_text(readme_block("# my_body_pkg/pyproject.toml"))
    (pkg / "my_body_pkg" / "__init__.py").write_text(readme_block("# my_body_pkg/__init__.py"))
    out = subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--disable-pip-version-check", "--no-deps",
                          "--no-build-isolation", "--no-index", "--target", str(root / "site"), str(pkg)],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stdout + out.stderr
    (entry_points,) = (root / "site").glob("my_body_pkg-*.dist-info/entry_points.txt")
    assert f"{NAME} = my_body_pkg:make" in entry_points.read_text()
    return root / "site"


def command(site, cwd, *args):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(site), str(ROOT)]), MUJOCO_GL="disable",
               WANDB_MODE="disabled")
    return subprocess.run([sys.executable, "-m", *args], capture_output=True, text=True, cwd=cwd, env=env,
                          timeout=600)


def test_the_readme_body_shows_in_help_and_trains_with_g2p(site, tmp_path):
    p = command(site, tmp_path, "tendon_rl.train", "--help")
    assert p.returncode == 0, p.stderr
    assert f"one of leg, myoelbow, motorfinger, myofinger, mjcf, feedback_leg, {NAME}" in p.stdout
    p = command(site, tmp_path, "tendon_rl.train", "algo=g2p", f"body={NAME}", "stiffness=500",
                *(f"algo.{o}" for o in G2P_TINY), "out=runs")
    assert p.returncode == 0, p.stderr
    (record_file,) = (tmp_path / "runs" / "g2p").glob("*/metrics.json")
    record = json.loads(record_file.read_text())
    # the elbow's one joint, driven by the two muscles the package names
    assert set(record["rmse_cyclical"]) == {"r_elbow_flex", "mean"} and record["rmse_p2p"]["mean"] > 0
    assert f"name: {NAME}" in (record_file.parent / "config.yaml").read_text()
    # its options are checked as any body's, in one line
    p = command(site, tmp_path, "tendon_rl.train", "algo=g2p", f"body={NAME}", "body.actuators=[BRA]")
    assert p.returncode != 0 and "body=elbow2 is its own model and muscles" in p.stderr


def test_the_readme_body_runs_in_reproduce_and_codesign(site, tmp_path):
    p = command(site, tmp_path, "tendon_rl.reproduce", "experiment=stiffness_sweep", f"body={NAME}",
                "runs=1", "stiffness=[0,500]", *(f"g2p.{o}" for o in G2P_TINY), "out=sweep")
    assert p.returncode == 0, p.stderr
    with open(tmp_path / "sweep" / "results.csv") as f:
        rows = list(csv.DictReader(f))
    assert {r["stiffness"] for r in rows} == {"0.0", "500.0"}
    assert {r["joint"] for r in rows if r["metric"] == "rmse"} == {"r_elbow_flex", "mean"}
    p = command(site, tmp_path, "tendon_rl.codesign", f"body={NAME}", "objective=cyclical", "generations=1",
                "popsize=2", "runs=1", "rescore_runs=1", "heldout_runs=1", "grid=[0]", "progress=false",
                *(f"g2p.{o}" for o in G2P_TINY), "out=search")
    assert p.returncode == 0, p.stderr
    assert f'"name": "{NAME}"' in (tmp_path / "search" / "codesign.json").read_text()
    # a name no package registers is refused in one line, naming the registered ones
    p = command(site, tmp_path, "tendon_rl.train", "algo=g2p", "body=nobody")
    assert p.returncode != 0
    assert f"body must be one of leg, myoelbow, motorfinger, myofinger, mjcf, feedback_leg, {NAME}; got 'nobody'" in p.stderr
