"""Loading an out never runs code: a file planted in place of a PPO checkpoint or of the
co-design search's state, which would run code when unpickled, is refused in one line naming
it, runs nothing, and leaves the out's other files as they were."""

import json
import os
import pickle
import subprocess
import sys

import pytest
import torch

from helpers import ROOT, cli
from test_codesign import TINY, config
from tendon_rl.algos.ppo import PPO, CheckpointError, PPOConfig
from tendon_rl.algos.ppo.checkpoint import FORMAT
from tendon_rl.codesign.command import codesign
from tendon_rl.errors import ConfigError

ENV = dict(os.environ, MUJOCO_GL="disable", WANDB_MODE="disabled", PYTHONPATH=str(ROOT))
SEARCH = ["generations=1", "popsize=2", "runs=1", "heldout_runs=2", *TINY, "grid=[0]"]


class RunsCode:
    """Unpickled, it runs a shell command that creates ``marker``."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return (os.system, (f"touch '{self.marker}'",))


def _plants(marker):
    """A raw pickle, and a torch file (zip) that names the checkpoint format, each running code when loaded."""
    raw = pickle.dumps(RunsCode(marker))
    pickle.loads(raw)  # the plant is real: unpickled, it runs
    assert marker.exists()
    marker.unlink()
    return raw


def _files(out):
    return {p.relative_to(out): p.read_bytes() for p in sorted(out.rglob("*")) if p.is_file()}


@pytest.mark.parametrize("how", ["pickle", "torch.save"])
def test_a_planted_checkpoint_that_would_run_code_is_refused_and_runs_nothing(tmp_path, how):
    marker = tmp_path / "MARKER"
    raw = _plants(marker)
    ckpt = tmp_path / "checkpoint.pt"
    if how == "pickle":
        ckpt.write_bytes(raw)
    else:
        torch.save({"format": FORMAT, "update": 1, "payload": RunsCode(marker)}, ckpt)
    with pytest.raises(CheckpointError) as e:
        PPO(PPOConfig(total_steps=512, rollout=256), [0.0], [0]).train(progress=False, checkpoint=ckpt)
    message = str(e.value)
    assert "\n" not in message and str(ckpt) in message and "is not a readable checkpoint" in message
    assert "which only a load that runs code could read; it was not run" in message
    if how == "torch.save":
        assert "posix.system" in message  # what it holds, named
    assert not marker.exists()


def test_an_older_format_checkpoint_is_refused_in_one_line(tmp_path):
    ckpt = tmp_path / "checkpoint.pt"
    torch.save({"format": "tendon_rl.ppo/1", "update": 1}, ckpt)  # (plain: loadable, but not this format)
    with pytest.raises(CheckpointError, match=r"checkpoint.pt is not a readable checkpoint \(of format "
                                              r"'tendon_rl.ppo/1', not 'tendon_rl.ppo/2'\); delete it"):
        PPO(PPOConfig(total_steps=512, rollout=256), [0.0], [0]).train(progress=False, checkpoint=ckpt)


def test_train_refuses_a_planted_checkpoint_in_its_run_directory_and_leaves_the_run_as_it_was(tmp_path):
    run = tmp_path / "run"
    args = ["algo=ppo", "stiffness=5000", "algo.total_steps=512", "algo.rollout=256"]
    assert cli(run, *args).returncode == 0
    (run / "metrics.json").unlink()  # as if killed before the end: the next command resumes the checkpoint
    marker = tmp_path / "MARKER"
    (run / "checkpoint.pt").write_bytes(_plants(marker))
    before = _files(run)
    done = cli(run, *args)
    assert done.returncode == 2, done.stderr
    line = done.stderr.strip().splitlines()[-1]
    assert f"{run / 'checkpoint.pt'} is not a readable checkpoint" in line, done.stderr
    assert not marker.exists() and not any(tmp_path.rglob("MARKER"))
    assert _files(run) == before


@pytest.fixture(scope="module")
def searched(tmp_path_factory):
    """A complete small co-design out, and its files."""
    out = tmp_path_factory.mktemp("codesign") / "out"
    codesign(config(*SEARCH, f"out={out}"))
    return out, _files(out)


@pytest.mark.parametrize("where", ["state.json", "state.pkl"])
def test_a_planted_search_state_that_would_run_code_is_refused_and_runs_nothing(tmp_path, searched, where):
    """In place of the JSON state, or as the pickled state older versions wrote (never loaded)."""
    import shutil

    out = tmp_path / "out"
    shutil.copytree(searched[0], out)
    marker = tmp_path / "MARKER"
    (out / where).write_bytes(_plants(marker))
    before = _files(out)
    with pytest.raises(ConfigError) as e:
        codesign(config(*SEARCH, f"out={out}"))
    assert "\n" not in str(e.value) and f"{out / where} is" in str(e.value)
    assert not marker.exists() and _files(out) == before

    # The command line: one line naming the file, exit 2, nothing run, nothing changed.
    done = subprocess.run([sys.executable, "-m", "tendon_rl.codesign", *SEARCH, f"out={out}"], cwd=ROOT, env=ENV,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and str(out / where) in lines[0], done.stderr
    assert not marker.exists() and _files(out) == before


def test_a_search_state_that_asks_other_candidates_is_refused(tmp_path, searched):
    import shutil

    out = tmp_path / "out"
    shutil.copytree(searched[0], out)
    state = json.loads((out / "state.json").read_text())
    state["history"][0]["asked"][0][0] += 1e-9  # not what this seed's optimiser asks
    (out / "state.json").write_text(json.dumps(state))
    with pytest.raises(ConfigError, match=r"state.json is unreadable \(ValueError: generation 0 asks other "
                                          r"candidates than the ones it held"):
        codesign(config(*SEARCH, f"out={out}"))
