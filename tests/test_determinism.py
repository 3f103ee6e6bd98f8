"""Same config and seed, the same numbers bit for bit: a run trained alone with
``python -m tendon_rl.train`` gives exactly what it gives inside a batch of
``python -m tendon_rl.reproduce`` (run i of an experiment has seed ``seed * 1e6 + i``)."""

from helpers import config
from helpers import reproduce_config as composed

from tendon_rl.reproduce import reproduce
from tendon_rl.train import run

G2P = {"babbling_samples": 1200, "babbling_discard": 200, "epochs": 2, "attempt_samples": 400}


def reproduce_config(*overrides):
    return composed(*overrides, "progress=false")


def test_g2p_alone_equals_g2p_in_a_batch_bit_for_bit(tmp_path):
    batch = reproduce(reproduce_config("experiment=stiffness_sweep", "runs=2", "stiffness=[0,7000,20000]",
                                       f"out={tmp_path / 'batch'}", *(f"g2p.{k}={v}" for k, v in G2P.items())))
    alone = run(config("algo=g2p", "stiffness=7000", "seed=1", *(f"algo.{k}={v}" for k, v in G2P.items())),
                tmp_path / "alone")
    mine = batch[(batch.stiffness == 7000) & (batch.run == 1)]
    for task in ("cyclical", "p2p"):
        rmse = mine[(mine.metric == "rmse") & (mine.task == task)].set_index("joint")["value"].to_dict()
        assert rmse == alone[f"rmse_{task}"]  # equal floats, not close ones
    train_mse = mine[mine.metric == "train_mse"].sort_values("step")["value"].tolist()
    assert train_mse == alone["train_mse"]


def test_ppo_alone_equals_ppo_in_a_batch_bit_for_bit(tmp_path):
    batch = reproduce(reproduce_config("experiment=locomotion_ppo", "runs=2", "stiffness=[0,5000]",
                                       "ppo.total_steps=2048", f"out={tmp_path / 'batch'}"))
    alone = run(config("algo=ppo", "stiffness=5000", "seed=1", "algo.total_steps=2048"), tmp_path / "alone")
    mine = batch[(batch.stiffness == 5000) & (batch.run == 1) & (batch.metric == "displacement")]
    assert len(mine) == 2 and mine.sort_values("step")["value"].tolist() == alone["displacement"]
    other = batch[(batch.stiffness == 0) & (batch.run == 1) & (batch.metric == "displacement")]
    assert other["value"].tolist() != alone["displacement"]  # a real difference would show
