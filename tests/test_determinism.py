"""Same config and seed, the same numbers bit for bit: a run trained alone with
``python -m tendon_rl.train`` gives exactly what it gives inside a batch of
``python -m tendon_rl.reproduce`` (run i of an experiment has seed ``seed * 1e6 + i``)."""

import json
import os
import subprocess
import sys

import pandas as pd
import pytest
from helpers import config
from helpers import reproduce_config as composed

from tendon_rl.reproduce import reproduce
from tendon_rl.train import run

G2P = {"babbling_samples": 1200, "babbling_discard": 200, "epochs": 2, "attempt_samples": 400}


def reproduce_config(*overrides):
    return composed(*overrides, "progress=false")


def _command(module, args, threads):
    env = dict(os.environ, MUJOCO_GL="disable", WANDB_MODE="disabled", OMP_NUM_THREADS=str(threads),
               MKL_NUM_THREADS=str(threads))
    p = subprocess.run([sys.executable, "-m", module, *args], capture_output=True, text=True, env=env, timeout=600)
    assert p.returncode == 0, p.stderr[-2000:]


@pytest.mark.threads_set
def test_train_repeats_run_i_of_an_experiment_on_any_thread_count(tmp_path):
    """The README's promise, through the command line: run i at K = 7000 of
    ``reproduce experiment=stiffness_sweep runs=3 "stiffness=[0,7000]"`` (one batch of six,
    on the machine's threads) is ``train algo=g2p stiffness=7000 seed=i`` alone, on one
    thread and on several: every RMSE (3 runs x 2 tasks x hip, knee, mean) and every epoch's MSE."""
    cores = max(2, os.cpu_count() or 1)
    _command("tendon_rl.reproduce", ["experiment=stiffness_sweep", "runs=3", "stiffness=[0,7000]", "progress=false",
                                     f"out={tmp_path / 'batch'}", *(f"g2p.{k}={v}" for k, v in G2P.items())], cores)
    batch = pd.read_csv(tmp_path / "batch" / "results.csv")
    for seed, threads in zip(range(3), (1, cores, 1)):
        _command("tendon_rl.train", ["algo=g2p", "stiffness=7000", f"seed={seed}", f"out={tmp_path / 'alone'}",
                                     *(f"algo.{k}={v}" for k, v in G2P.items())], threads)
        (record,) = (tmp_path / "alone" / "g2p").glob(f"air-k7000-s{seed}-*/metrics.json")
        alone = json.loads(record.read_text())
        mine = batch[(batch.stiffness == 7000) & (batch.run == seed)]
        for task in ("cyclical", "p2p"):
            rmse = mine[(mine.metric == "rmse") & (mine.task == task)].set_index("joint")["value"].to_dict()
            assert set(rmse) == {"hip", "knee", "mean"}
            assert rmse == alone[f"rmse_{task}"], (seed, task)  # equal floats, not close ones
        assert mine[mine.metric == "train_mse"].sort_values("step")["value"].tolist() == alone["train_mse"]
    other = batch[(batch.stiffness == 0) & (batch.run == 0) & (batch.metric == "rmse")]["value"].tolist()
    assert other != mine[mine.metric == "rmse"]["value"].tolist()  # a real difference would show


def test_ppo_alone_equals_ppo_in_a_batch_bit_for_bit(tmp_path):
    batch = reproduce(reproduce_config("experiment=locomotion_ppo", "runs=2", "stiffness=[0,5000]",
                                       "ppo.total_steps=2048", f"out={tmp_path / 'batch'}"))
    alone = run(config("algo=ppo", "stiffness=5000", "seed=1", "algo.total_steps=2048"), tmp_path / "alone")
    mine = batch[(batch.stiffness == 5000) & (batch.run == 1) & (batch.metric == "displacement")]
    assert len(mine) == 2 and mine.sort_values("step")["value"].tolist() == alone["displacement"]
    other = batch[(batch.stiffness == 0) & (batch.run == 1) & (batch.metric == "displacement")]
    assert other["value"].tolist() != alone["displacement"]  # a real difference would show
