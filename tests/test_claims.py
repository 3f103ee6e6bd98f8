"""Each claim rule at its edge: a confidence interval that touches 0, a rate exactly at its
minimum. The tables are built by hand so that a bound is exactly 0 whatever the bootstrap
draws: most paired differences are 0 and one is not, so more than 2.5 % of the resamples
miss it and have mean 0."""

import numpy as np
import pandas as pd

from tendon_rl.report import FAILS, HOLDS, evaluate_claims, paired_bootstrap_ci

RUNS = 20
KS = (0.0, 5000.0, 20000.0)  # below, inside and above the mid-range


def _row(experiment, stiffness, run, metric, value, task="", step=0, joint="", condition=""):
    return dict(experiment=experiment, condition=condition, stiffness=stiffness, run=run, task=task, step=step,
                joint=joint, metric=metric, value=float(value))


def _check(df, claim, check):
    (c,) = [c for c in evaluate_claims(pd.DataFrame(df), n_boot=500) if c.id == claim]
    (k,) = [k for k in c.checks if k.name == check]
    return k


def _sweep(rmse):
    """Stiffness-sweep rows of the cyclical task, ``rmse[k](run)`` at each K."""
    return [_row("stiffness_sweep", k, r, "rmse", rmse[k](r), task="cyclical", joint=j)
            for k in KS for r in range(RUNS) for j in ("hip", "knee", "mean")]


def test_claim2_needs_the_ci_entirely_below_0_not_touching_it():
    # Mid-range minus lowest K: 0 for 19 runs, -0.5 for one: mean < 0, CI [x, 0].
    touching = {0.0: lambda r: 0.2 + 0.5 * (r == 0), 5000.0: lambda r: 0.2, 20000.0: lambda r: 0.6 + 0.01 * r}
    mid = np.full(RUNS, 0.2)
    assert paired_bootstrap_ci(mid, [touching[0.0](r) for r in range(RUNS)], n_boot=500)[1] == 0.0
    assert _check(_sweep(touching), "2", "2a").verdict == FAILS
    below = touching | {0.0: lambda r: 0.3 + 0.01 * r}
    assert _check(_sweep(below), "2", "2a").verdict == HOLDS


def _adaptation(changed_minus_unchanged):
    rows = []
    for r in range(RUNS):
        for cond in ("A_A", "A_B", "B_B", "B_A"):
            value = 0.1 + (changed_minus_unchanged(r) if cond == "A_B" else 0.0)
            for step in (0, 1):
                rows += [_row("adaptation", 7000.0 if cond[2] == "A" else 1000.0, r, "rmse", value + 0.1 * (step == 0),
                              task="cyclical", step=step, joint=j, condition=cond) for j in ("hip", "knee", "mean")]
    return rows


def test_claim3_counts_a_ci_touching_0_as_containing_it():
    # A_B minus B_B: 0 for 19 runs, +1 for one: CI [0, x], and |mean| = 50 % of B_B's, far outside 10 %.
    assert _check(_adaptation(lambda r: 1.0 * (r == 0)), "3", "3a").verdict == HOLDS
    assert _check(_adaptation(lambda r: 1.0 + 0.01 * r), "3", "3a").verdict == FAILS


def _ppo(displacement):
    return [_row("locomotion_ppo", k, r, "displacement", displacement[k](r), task="locomotion", step=e)
            for k in KS for r in range(RUNS) for e in range(1, 11)]


def test_claim5_needs_the_ci_entirely_above_0_not_touching_it():
    # Mid-range minus lowest K: 0 for 19 runs, +3 for one: mean > 0, CI [0, x].
    touching = {0.0: lambda r: 5.0 - 3.0 * (r == 0), 5000.0: lambda r: 5.0, 20000.0: lambda r: 1.0 + 0.01 * r}
    assert _check(_ppo(touching), "5", "5a").verdict == FAILS
    assert _check(_ppo(touching), "5", "5b").verdict == FAILS
    above = touching | {0.0: lambda r: 2.0 + 0.01 * r}
    assert _check(_ppo(above), "5", "5a").verdict == HOLDS
    assert _check(_ppo(above), "5", "5b").verdict == HOLDS


def _locomotion(successes):
    rows = []
    for k in KS:
        for r in range(4):
            ok = r < successes[k]
            rows += [_row("locomotion_g2p", k, r, "success", ok, task="walk"),
                     _row("locomotion_g2p", k, r, "exploration_attempts", 5, task="walk"),
                     _row("locomotion_g2p", k, r, "reward", 3.5 if ok else 1.0, task="walk"),
                     _row("locomotion_g2p", k, r, "energy", 100.0 + r, task="walk")]
    return rows


def test_claim4_accepts_a_success_rate_exactly_at_its_minimum():
    at_minimum = _check(_locomotion({0.0: 2, 5000.0: 4, 20000.0: 0}), "4", "4a")
    assert "is >= 0.5" in at_minimum.rule and at_minimum.verdict == HOLDS  # 2/4 = 0.5
    assert _check(_locomotion({0.0: 1, 5000.0: 4, 20000.0: 0}), "4", "4a").verdict == FAILS  # 1/4 < 0.5
    assert _check(_locomotion({0.0: 4, 5000.0: 4, 20000.0: 4}), "4", "4a").verdict == FAILS  # not lower at high K
