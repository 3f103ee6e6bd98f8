"""The spring options on the command line (issue 12): typed ``model.*`` fields, checked
before any work, part of a run's identity only when set."""

import json

import pytest
from helpers import cli, config

from tendon_rl.config import validate
from tendon_rl.errors import ConfigError
from tendon_rl.train import config_hash, run


@pytest.mark.parametrize("override, message", [
    ("model.spring=one_way", "model.spring must be one of two_way, tension_only; got 'one_way'"),
    ("model.stiffness_poly=[1,2,3]", "model.stiffness_poly must be two finite numbers >= 0 [b, c]"),
    ("model.stiffness_poly=[1,-2]", "model.stiffness_poly must be two finite numbers >= 0"),
    ("model.stiffness_poly=[1,2]", "model.stiffness_poly needs model.spring=tension_only"),
    ("model.series_stiffness=0", "model.series_stiffness must be None (inelastic) or a finite number > 0"),
    ("model.series_stiffness=[1,2]", "model.series_stiffness must be None (inelastic) or a finite number > 0"),
])
def test_bad_spring_options_name_the_field(override, message):
    with pytest.raises(ConfigError) as e:
        validate(config("task=babble", override))
    assert message in str(e.value) and "\n" not in str(e.value)


def test_spring_options_are_in_the_identity_only_when_set():
    base = config_hash(config("task=babble"))
    assert config_hash(config("task=babble", "model.spring=two_way")) == base  # the default, as before
    kinds = [config_hash(config("task=babble", *o)) for o in (
        ["model.spring=tension_only"],
        ["model.spring=tension_only", "model.stiffness_poly=[1e4,1e6]"],
        ["model.series_stiffness=1e5", "model.integrator=discrete"])]
    assert len({base, *kinds}) == 4


def test_a_run_uses_the_spring_options(tmp_path):
    cfg = config("task=babble", "algo=random", "stiffness=5000", "algo.steps=100", "model.spring=tension_only",
                 "model.stiffness_poly=[2e4,1e6]")
    run(cfg, tmp_path)
    assert "spring: tension_only" in (tmp_path / "config.yaml").read_text()
    assert json.loads((tmp_path / "metrics.json").read_text())["config_hash"] == config_hash(cfg)


def test_cli_takes_the_spring_options_and_refuses_bad_ones(tmp_path):
    p = cli(tmp_path / "a", "algo=random", "task=babble", "algo.steps=50", "model.series_stiffness=1e5",
            "model.integrator=discrete")
    assert p.returncode == 0, p.stderr
    assert "series_stiffness: 100000.0" in (tmp_path / "a" / "config.yaml").read_text()
    p = cli(tmp_path / "b", "model.spring=slack")
    assert p.returncode == 2 and p.stderr.strip().count("\n") == 0
    assert "model.spring must be one of two_way, tension_only" in p.stderr


def test_g2p_recordings_hold_each_tendons_spring_force_muscle_force_and_energy(tmp_path):
    import numpy as np

    from tendon_rl.recording import read_scalars

    cfg = config("algo=g2p", "stiffness=7000", "seed=0", "algo.babbling_samples=800", "algo.epochs=2",
                 "algo.attempt_samples=300", "model.spring=tension_only", "model.series_stiffness=1e5",
                 "model.integrator=discrete")
    run(cfg, tmp_path)
    path = tmp_path / "attempt_cyclical.rrd"
    t, spring = read_scalars(path, "scalars/spring_force")
    _, muscle = read_scalars(path, "scalars/muscle_force")
    _, energy = read_scalars(path, "scalars/elastic_energy")
    assert spring.shape == muscle.shape == energy.shape == (300, 3)
    np.testing.assert_allclose(t, np.arange(300) * 0.01, atol=1e-9)
    assert (spring >= 0).all() and (muscle >= 0).all() and (energy >= 0).all()  # a tension-only spring pulls
    assert (spring == 0).any() and spring.max() > 10 and energy.max() > 0.01  # slack and taut
