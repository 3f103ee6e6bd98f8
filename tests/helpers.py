"""What several test files use: a real Hydra composition of the train and reproduce
configs, as the command line gives them, and the train command run as a user runs it."""

import os
import subprocess
import sys
from contextlib import contextmanager
from pathlib import Path

from hydra import compose, initialize_config_dir

from tendon_rl import algos
from tendon_rl.commands import CONFIG_DIR, check_choices, renamed_overrides
from tendon_rl.experiments import EXPERIMENTS

ROOT = Path(__file__).resolve().parent.parent


def config(*overrides):
    """The composed train config with ``overrides``, as the command line would give it."""
    overrides = renamed_overrides(list(overrides), "algo.")
    check_choices(list(overrides), "algo", algos.names())
    with initialize_config_dir(config_dir=CONFIG_DIR, version_base=None):
        return compose("train", overrides=list(overrides))


def reproduce_config(*overrides):
    """The composed reproduce config with ``overrides``, as the command line would give it."""
    overrides = renamed_overrides(list(overrides))
    check_choices(list(overrides), "experiment", list(EXPERIMENTS))
    with initialize_config_dir(config_dir=CONFIG_DIR, version_base=None):
        return compose("reproduce", overrides=list(overrides))


def cli(run_dir, *args):
    """``python -m tendon_rl.train hydra.run.dir=run_dir *args`` in a subprocess."""
    env = dict(os.environ, MUJOCO_GL="disable", WANDB_MODE="disabled")
    return subprocess.run([sys.executable, "-m", "tendon_rl.train", f"hydra.run.dir={run_dir}", *args],
                          check=False, capture_output=True, text=True, cwd=ROOT, env=env, timeout=300)


@contextmanager
def umask(mask):
    """The process's umask set to ``mask`` for the block (files a run writes should follow it)."""
    before = os.umask(mask)
    try:
        yield
    finally:
        os.umask(before)


def mj_rollout(m, ctrl, edit=None):
    """qpos, qvel and act after each ``mj_step`` of ``m`` from its initial state under ``ctrl``
    [T, nu]; ``edit(m)`` first changes the model (a runtime K, say)."""
    import mujoco
    import numpy as np

    if edit:
        edit(m)
    d = mujoco.MjData(m)
    out = []
    for u in ctrl:
        d.ctrl[:] = u
        mujoco.mj_step(m, d)
        out.append(np.concatenate([d.qpos, d.qvel, d.act]))
    return np.array(out)


def env_steps(env, actions):
    """Step a TorchRL ``env`` through ``actions`` [T, N, 3] without resets; stacked ``next`` tds."""
    import torch

    td = env.reset()
    out = []
    for a in actions:
        td["action"] = torch.as_tensor(a, dtype=torch.float32)
        td = env.step(td)
        out.append(td["next"].clone())
        td = td["next"]
    return torch.stack(out, dim=1)
