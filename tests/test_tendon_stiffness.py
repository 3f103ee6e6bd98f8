"""``python -m tendon_rl.train stiffness=[K0,K1,K2]``: one K per tendon (T0, T1, T2) on the
command line (issue 12). A number keeps the runs it had (identity, run id, record); a list
is always per tendon, reaches the model of every algorithm, and shows in the run id."""

import json

import pytest
from helpers import config

from tendon_rl.config import validate
from tendon_rl.errors import ConfigError
from tendon_rl.train import config_hash, identity, run, run_id

# Each algorithm's cheapest run that still reaches its model. random and SAC step 3
# simulations: a flat list of three is one K per simulation in make_env, so it must not
# reach make_env as such.
ALGOS = {
    "random": ("algo=random", "task=cyclical", "algo.steps=30", "algo.num_envs=3"),
    "sac": ("algo=sac", "task=locomotion", "algo.num_envs=3", "algo.total_frames=60", "algo.frames_per_batch=30",
            "algo.init_random_frames=30", "algo.batch_size=8", "algo.hidden=[8]"),
    "g2p": ("algo=g2p", "algo.babbling_samples=200", "algo.babbling_discard=0", "algo.epochs=1",
            "algo.attempt_samples=40"),
    "g2p_walk": ("algo=g2p", "task=walk", "algo.babbling_samples=200", "algo.babbling_discard=0", "algo.epochs=1",
                 "algo.walk_search.max_exploration=1", "algo.walk_search.exploitation=0",
                 "algo.walk_search.steps=1"),
    "ppo": ("algo=ppo", "algo.total_steps=64", "algo.rollout=64", "algo.minibatch=32", "algo.hidden=[8]"),
}
NOT_NUMBERS = ("stiffness", "run_id", "config_hash", "timing")


def numbers(record):
    return {k: v for k, v in record.items() if k not in NOT_NUMBERS}


# The dearest runs (G2P's figures and recordings, PPO's evaluation episode) skip [K, K, K]:
# G2P in the air shares the walk's path to the model, PPO the random algorithm's.
UNIFORM_TOO = ("random", "sac", "g2p_walk")


@pytest.mark.parametrize("name", list(ALGOS))
def test_a_list_is_per_tendon_in_every_algorithm(tmp_path, name):
    """[K, K, K] computes what K does (another run, the same numbers); [K, K1, K2] differs from K,
    so the second and third values reach the model."""
    args = ALGOS[name]
    one = run(config(*args, "stiffness=4000"), tmp_path / "one")
    other = run(config(*args, "stiffness=[4000,500,20000]"), tmp_path / "other")
    assert numbers(other) != numbers(one)
    assert (one["stiffness"], other["stiffness"]) == (4000.0, [4000.0, 500.0, 20000.0])
    if name in UNIFORM_TOO:
        same = run(config(*args, "stiffness=[4000,4000,4000]"), tmp_path / "same")
        assert numbers(same) == numbers(one)
        assert same["stiffness"] == [4000.0] * 3 and same["config_hash"] != one["config_hash"]


def test_a_number_keeps_its_run_and_a_list_names_its_values():
    """stiffness=5000 is the run it was when the field held only floats: 5000.0 in its identity
    (so the digest and run id stay), whichever way the number is written."""
    five = config("stiffness=5000")
    assert json.dumps(identity(five), sort_keys=True).count('"stiffness": 5000.0') == 1
    assert config_hash(five) == config_hash(config("stiffness=5000.0"))
    assert run_id(five).startswith("babble-k5000-s0-")
    per_tendon = config("stiffness=[1000,2000,4000]")
    assert identity(per_tendon)["stiffness"] == [1000.0, 2000.0, 4000.0]
    assert run_id(per_tendon).startswith("babble-k1000-2000-4000-s0-")
    assert run_id(config("stiffness=[2.5,0,1e4]")).startswith("babble-k2.5-0-10000-s0-")
    assert config_hash(config("stiffness=[5000,5000,5000]")) != config_hash(five)


@pytest.mark.parametrize("override, message", [
    ("stiffness=[1000,2000]", "stiffness must be a number or three numbers (T0, T1, T2), each finite and >= 0 (N/m); "
                              "got 2 values"),
    ("stiffness=[1,2,3,4]", "stiffness must be a number or three numbers (T0, T1, T2), each finite and >= 0 (N/m); "
                            "got 4 values"),
    ("stiffness=[]", "stiffness must be a number or three numbers (T0, T1, T2), each finite and >= 0 (N/m); "
                     "got 0 values"),
    ("stiffness=[1000,-1,2000]", "stiffness must be a finite number >= 0 (N/m); got -1.0"),
    ("stiffness=[1000,inf,2000]", "stiffness must be a finite number >= 0 (N/m); got inf"),
    ("stiffness=[1000,nan,2000]", "stiffness must be a finite number >= 0 (N/m); got nan"),
    ("stiffness=[1000,abc,2000]", "stiffness must be a finite number >= 0 (N/m); got 'abc'"),
    ("stiffness=abc", "stiffness must be a finite number >= 0 (N/m); got 'abc'"),
    ("stiffness=true", "stiffness must be a number or three numbers (T0, T1, T2)"),
    ("stiffness=[[1,2,3]]", "stiffness must be a number or three numbers (T0, T1, T2), each finite and >= 0 (N/m); "
                            "got 1 values"),
])
def test_a_bad_stiffness_is_one_line_naming_the_field(override, message):
    with pytest.raises(ConfigError) as e:
        validate(config(override))
    assert str(e.value).startswith(message) and "\n" not in str(e.value)


def test_gather_shows_a_stiffness_per_tendon(tmp_path):
    """A per-tendon run's rows: stiffness = the mean of its values, condition K=k0/k1/k2."""
    from tendon_rl.gather import gather

    args = ("algo=random", "task=cyclical", "algo.steps=20")
    for k in ("7000", "[1000,2000,4000]"):
        run(config(*args, f"stiffness={k}"), tmp_path / "random" / k)
    import pandas as pd

    gather(tmp_path)
    df = pd.read_csv(tmp_path / "results.csv", keep_default_na=False)
    cells = set(zip(df["condition"], df["stiffness"]))
    assert cells == {("", 7000.0), ("K=1000/2000/4000", 7000.0 / 3)}
    assert "K=1000/2000/4000" in (tmp_path / "report.md").read_text()
