"""Every registered config (train's with each algorithm, reproduce's with each experiment):
each field documented, its defaults allowed, and each rule refusing what it says, with
the one-line error naming the field, as the command checks the whole config before work."""

import dataclasses

import pytest
from omegaconf import OmegaConf

from tendon_rl import algos
from tendon_rl.errors import ConfigError
from tendon_rl.experiments import EXPERIMENTS
from tendon_rl.fields import _config_type, _hints
from tendon_rl.reproduce import resolve
from tendon_rl.train import validate

from helpers import config, reproduce_config

CONFIGS = [("train", f"algo={name}") for name in algos.names()] + \
          [("reproduce", f"experiment={name}") for name in EXPERIMENTS]


def compose(command, *overrides):
    return config(*overrides) if command == "train" else reproduce_config(*overrides)


def check(command, cfg):
    return validate(cfg) if command == "train" else resolve(cfg)


def fields_of(cfg, prefix=""):
    """(dotted name, field) of every leaf field of a composed config."""
    kind = OmegaConf.get_type(cfg)
    hints = _hints(kind)
    for f in dataclasses.fields(kind):
        sub = _config_type(cfg[f.name], hints.get(f.name))
        if sub is not None:
            yield from fields_of(cfg[f.name], f"{prefix}{f.name}.")
        else:
            yield f"{prefix}{f.name}", f


def leaves(command, choice):
    cfg = compose(command, choice)
    root = [(n, f) for n, f in fields_of(cfg.algo, "algo.")] if command == "train" else []
    if command == "train":
        from tendon_rl.config import TrainConfig
        hints = _hints(TrainConfig)
        for f in dataclasses.fields(TrainConfig):
            if f.name != "algo":
                sub = _config_type(cfg[f.name], hints.get(f.name))
                root += list(fields_of(cfg[f.name], f"{f.name}.")) if sub else [(f.name, f)]
        return cfg, root
    return cfg, list(fields_of(cfg))


@pytest.mark.parametrize("command, choice", CONFIGS)
def test_every_field_is_documented_and_every_rule_refuses_with_the_field_named(command, choice):
    cfg, fields = leaves(command, choice)
    check(command, cfg)  # the defaults are allowed
    assert len(fields) >= 5
    ruled = 0
    for name, f in fields:
        assert f.metadata.get("doc", "").strip() or name == "algo", f"{choice}: {name} has no documentation"
        rule = f.metadata.get("rule")
        if rule is None:
            continue
        ruled += 1
        bad = compose(command, choice, f"{name}={rule.refused}")
        with pytest.raises(ConfigError) as e:
            check(command, bad)
        assert str(e.value).startswith(f"{name} must be {rule.allowed}; got "), (name, str(e.value))
    assert ruled >= 3


@pytest.mark.parametrize("name", list(EXPERIMENTS))
def test_an_experiment_shows_and_takes_only_its_own_options(name):
    cfg = reproduce_config(f"experiment={name}")
    own = {f.name for f in dataclasses.fields(EXPERIMENTS[name].config)}
    assert set(cfg) == own and cfg.experiment == name
    others = {"g2p": "g2p.epochs=3", "ppo": "ppo.rollout=128", "walk_search": "locomotion.steps=3",
              "checkpoint_s": "checkpoint_s=5"}
    for key, override in others.items():
        if key in own:
            reproduce_config(f"experiment={name}", override)
        else:
            with pytest.raises(Exception, match=f"Could not override '{key}"):
                reproduce_config(f"experiment={name}", override)
    if "g2p" in own and name != "adaptation":  # the refinement rounds are adaptation's alone
        with pytest.raises(Exception, match="Could not override 'g2p.adaptation_refinements'"):
            reproduce_config(f"experiment={name}", "g2p.adaptation_refinements=2")


@pytest.mark.parametrize("old, new", [("locomotion.threshold=2.5", "walk_search.threshold=2.5"),
                                      ("locomotion.steps=4", "walk_search.steps=4"),
                                      ("++locomotion.exploitation=5", "++walk_search.exploitation=5")])
def test_the_walk_search_keeps_its_old_override_name_and_its_identity(old, new):
    from tendon_rl.reproduce import identity
    from tendon_rl.train import config_hash, run_id

    a, b = (reproduce_config("experiment=locomotion_g2p", o) for o in (old, new))
    assert a == b and a.walk_search != reproduce_config("experiment=locomotion_g2p").walk_search
    # an identity keeps the recorded name, so an out written before the rename goes on
    assert identity(a) == identity(b) and "locomotion" in identity(a) and "walk_search" not in identity(a)
    t, u = (config("algo=g2p", "task=walk", f"algo.{o.lstrip('+')}") for o in (old, new))
    assert t == u and run_id(t) == run_id(u) and config_hash(t) == config_hash(u)
    assert run_id(t) != run_id(config("algo=g2p", "task=walk"))
    # the PPO task and the G2P experiment keep their names: they are in run ids and results
    assert reproduce_config("experiment=locomotion_g2p", "walk_search.steps=3").experiment == "locomotion_g2p"
    assert run_id(config("algo=ppo")).startswith("locomotion-k0-s0-")


def test_the_command_line_takes_the_old_walk_search_name():
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent
    p = subprocess.run([sys.executable, "-m", "tendon_rl.reproduce", "experiment=locomotion_g2p",
                        "locomotion.threshold=2.5", "--cfg", "job"], capture_output=True, text=True, cwd=root,
                       env={**__import__("os").environ, "PYTHONPATH": str(root)}, timeout=120)
    assert p.returncode == 0, p.stderr
    shown = OmegaConf.create(p.stdout)
    assert shown.walk_search.threshold == 2.5 and "locomotion" not in shown


def test_a_ppo_run_computed_before_its_numbers_changed_is_not_taken_for_the_run():
    """PPO's value-clip fix (numerics 2) changed what the same config computes: its runs carry
    the version in their identity, so a run directory from before gets a different id; so do
    G2P's (numerics 2: every sum in a fixed order); an algorithm at version 1 (sac) keeps the
    identity it always had, with no such field."""
    from tendon_rl import identity as identity_
    from tendon_rl.train import NOT_IDENTITY, identity, run_id

    ppo = config("algo=ppo", "stiffness=5000")
    assert identity(ppo)["numerics"] == 2
    before = dict(identity(ppo))
    del before["numerics"]
    assert run_id(ppo).split("-")[-1] != identity_.digest(before)[:10]
    g2p = config("algo=g2p", "stiffness=5000")
    assert identity(g2p)["numerics"] == 2
    sac = config("algo=sac", "stiffness=5000")
    assert "numerics" not in identity(sac)
    assert identity(sac) == identity_.of(sac, NOT_IDENTITY, algo_name="sac", task="locomotion", stiffness=5000.0)
