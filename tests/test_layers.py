"""The package's layers, as import-linter checks them (the contracts in pyproject.toml):
commands -> experiments -> algorithms -> envs -> base utilities, a report that imports no
simulation, and no import cycle, lazy imports and package ``__init__``s counted."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

from helpers import ROOT

LINT = str(Path(sys.executable).with_name("lint-imports"))


def lint(root: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(root))
    return subprocess.run([LINT, "--config", str(root / "pyproject.toml")], capture_output=True, text=True,
                          cwd=root, env=env, timeout=300)


def test_the_layers_hold():
    p = lint(ROOT)
    assert p.returncode == 0, p.stdout + p.stderr
    assert "Contracts: 3 kept, 0 broken." in p.stdout


def test_an_import_up_the_layers_or_round_a_cycle_breaks_a_contract(tmp_path):
    shutil.copytree(ROOT / "tendon_rl", tmp_path / "tendon_rl", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(ROOT / "pyproject.toml", tmp_path)
    model = tmp_path / "tendon_rl" / "envs" / "model.py"
    text = model.read_text()
    # A lazy import, as the cycle between config and the algorithm registry once hid.
    model.write_text(text + "\n\ndef _later():\n    from tendon_rl.algos import registry  # noqa: F401\n")
    p = lint(tmp_path)
    assert p.returncode == 1
    assert "commands -> experiments -> algorithms -> envs -> base utilities BROKEN" in p.stdout
    assert "tendon_rl.envs.model -> tendon_rl.algos.registry" in p.stdout
    # codesign is a command: the layers below it may not use it.
    sweep = tmp_path / "tendon_rl" / "experiments" / "stiffness_sweep.py"
    model.write_text(text)
    sweep_text = sweep.read_text()
    sweep.write_text(sweep_text + "\n\ndef _later():\n    from tendon_rl.codesign import search  # noqa: F401\n")
    p = lint(tmp_path)
    assert p.returncode == 1
    assert "tendon_rl.experiments.stiffness_sweep -> tendon_rl.codesign.search" in p.stdout
    sweep.write_text(sweep_text)
    report = tmp_path / "tendon_rl" / "report.py"
    report = report if report.exists() else report.with_suffix("") / "__init__.py"  # a module or a package
    model.write_text(text)
    report.write_text(report.read_text() + "\nimport torch  # noqa: E402,F401\n")
    p = lint(tmp_path)
    assert p.returncode == 1 and "it imports no simulation, algorithm or experiment BROKEN" in p.stdout
