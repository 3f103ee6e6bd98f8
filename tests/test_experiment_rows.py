"""Experiment 1's rows for one run against a hand computation, and its Monte Carlo runs:
different from one another, each paired across K (run i has seed ``seed * 1e6 + i`` at
every K, as the README says)."""

import numpy as np
import pytest
from helpers import reproduce_config

from tendon_rl import targets
from tendon_rl.algos.g2p.core import G2P, G2PConfig
from tendon_rl.experiments import stiffness_sweep
from tendon_rl.targets import p2p_target
from tendon_rl.reproduce import resolve

SMALL = {"babbling_samples": 1200, "babbling_discard": 200, "epochs": 2, "attempt_samples": 400}
SEED = 3


@pytest.fixture(scope="module")
def rows():
    cfg = reproduce_config("experiment=stiffness_sweep", "stiffness=[0,7000]", f"seed={SEED}", "progress=false",
                           *(f"g2p.{k}={v}" for k, v in SMALL.items()))
    return stiffness_sweep.run(resolve(cfg), [0, 1])


def _value(rows, **match):
    (v,) = [r["value"] for r in rows if all(r[k] == x for k, x in match.items())]
    return v


def test_a_runs_rmse_rows_name_the_joint_and_task_they_were_computed_for(rows):
    i, k = 1, 7000.0
    g = G2P(G2PConfig(**SMALL), [SEED * 1_000_000 + i], progress=False)
    g.babble([k])
    g.fit()
    n = SMALL["attempt_samples"]
    for task, target in (("cyclical", targets.cyclical(n)), ("p2p", p2p_target(SEED * 1_000_000 + i, n, 10))):
        q = g.attempt(target[None], [k])["joint_pos"][0].numpy().astype(np.float64)  # columns: hip, knee
        skip = n // 4
        hand = {j: float(np.sqrt(np.mean((q[skip:, c] - target[skip:, c]) ** 2))) for c, j in enumerate(("hip", "knee"))}
        for joint, v in hand.items():
            assert _value(rows, stiffness=k, run=i, task=task, joint=joint, metric="rmse") == pytest.approx(v, rel=1e-6)
        assert _value(rows, stiffness=k, run=i, task=task, joint="mean", metric="rmse") == pytest.approx(
            (hand["hip"] + hand["knee"]) / 2, rel=1e-6)
    assert hand["hip"] != pytest.approx(hand["knee"], rel=1e-3)  # a swap would show


def test_monte_carlo_runs_differ_and_are_paired_across_k(rows):
    curve = lambda k, i: [r["value"] for r in rows if r["stiffness"] == k and r["run"] == i  # noqa: E731
                          and r["metric"] == "train_mse"]
    assert curve(7000.0, 0) != curve(7000.0, 1) and curve(0.0, 0) != curve(0.0, 1)
    # Paired: run 1 at K = 7000 is the run of seed seed * 1e6 + 1, as alone, as run 1 at K = 0 is.
    for k in (0.0, 7000.0):
        g = G2P(G2PConfig(**SMALL), [SEED * 1_000_000 + 1], progress=False)
        g.babble([k])
        assert g.fit()["train_mse"][0].tolist() == curve(k, 1)
