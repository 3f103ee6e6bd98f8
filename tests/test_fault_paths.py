"""Fault paths the README claims: divergence seen through MuJoCo's warnings (not only a
folded joint), a batch without its digest computed again, and the same numbers after
Ctrl-C of an experiment."""

import signal

import numpy as np
import pandas as pd
from helpers import reproduce_config
from test_resume import TINY_G2P, finish, start, wait_for

from tendon_rl.envs import make_model, tasks
from tendon_rl.reproduce import reproduce


def test_a_mujoco_warning_alone_flags_a_divergence():
    model = make_model("air", 0.0)
    qpos, qvel = np.zeros((3, model.nq)), np.zeros((3, model.nv))
    qpos[2, 0] = 3.5  # past pi: folded
    flagged = tasks.diverged(tasks.Layout.of(model), qpos, qvel, np.array([True, False, False]))
    assert flagged.tolist() == [True, False, True]  # simulation 0: finite and within +-pi, but MuJoCo warned


def _args(out):
    return ["experiment=stiffness_sweep", "runs=2", "runs_per_batch=1", "stiffness=[0]", "progress=false",
            *TINY_G2P, f"out={out}"]


def _reproduce(args):
    return reproduce(reproduce_config(*args))


def test_a_batch_without_its_digest_is_computed_again(tmp_path):
    _reproduce(_args(tmp_path))
    whole = (tmp_path / "results.csv").read_bytes()
    batch = tmp_path / "batches" / "runs-00000-00000.csv"
    rows = pd.read_csv(batch)
    rows["value"] = 0.5  # as if the process died writing it: not the batch's numbers
    rows.to_csv(batch, index=False)
    batch.with_suffix(".sha256").unlink()
    _reproduce(_args(tmp_path))
    assert (tmp_path / "results.csv").read_bytes() == whole
    assert batch.with_suffix(".sha256").exists()


def test_ctrl_c_of_an_experiment_then_the_same_command_gives_the_uninterrupted_numbers(tmp_path):
    _reproduce(_args(tmp_path / "whole"))
    args = _args(tmp_path / "cut")
    proc = start("tendon_rl.reproduce", *args)
    wait_for(lambda: any((tmp_path / "cut" / "batches").glob("*.sha256")), proc)
    proc.send_signal(signal.SIGINT)
    rc, _, stderr = finish(proc)
    assert rc == 130, stderr
    rc, _, stderr = finish(start("tendon_rl.reproduce", *args))
    assert rc == 0, stderr
    assert (tmp_path / "cut" / "results.csv").read_bytes() == (tmp_path / "whole" / "results.csv").read_bytes()
