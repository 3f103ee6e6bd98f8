"""The command line: a real Hydra composition and real runs, as a user types them."""

import json

import pytest
import yaml
from omegaconf import OmegaConf

from tendon_rl import algos
from tendon_rl.errors import ConfigError
from tendon_rl.train import run, validate

from helpers import cli, config, umask  # noqa: E402






def test_composition_defaults_and_overrides():
    cfg = config("task=cyclical", "stiffness=5000", "seed=3", "model.integrator=discrete")
    assert (cfg.task, cfg.stiffness, cfg.seed, cfg.model.integrator) == ("cyclical", 5000.0, 3, "discrete")
    assert algos.registry.of(cfg).name == "random"
    assert cfg.algo.p_jump == 0.01 and cfg.wandb.mode == "disabled"


@pytest.mark.parametrize("override, message", [
    ("stifness=5", "stifness"),
    ("algo.num_envs=1.5", "num_envs"),
    ("num_envs=2", "num_envs"),  # an option of the algorithms that read it: algo.num_envs
    ("model.timestep=0.005", "timestep"),  # removed: the tasks are defined at the published 0.01 s
])
def test_composition_errors(override, message):
    with pytest.raises(Exception) as e:
        config(override)
    text = str(e.value) + str(e.value.__cause__)
    assert message in text


@pytest.mark.parametrize("override, message", [
    ("stiffness=-1", "stiffness must be a finite number >= 0 (N/m); got -1.0"),
    ("stiffness=inf", "stiffness must be a finite number >= 0"),
    ("task=swim", "task must be one of babble, cyclical, p2p, walk, locomotion; got 'swim'"),
    ("stiffness=nan", "stiffness must be a finite number >= 0 (N/m); got nan"),
    # (a number or a list, so a word is refused by its rule, no longer by Hydra's type)
    ("stiffness=abc", "stiffness must be a finite number >= 0 (N/m); got 'abc'"),
    ("algo.num_envs=0", "algo.num_envs must be an integer >= 1; got 0"),
    ("algo.steps=0", "algo.steps must be an integer >= 1; got 0"),
    ("model.tendon_damping=-1", "model.tendon_damping must be a finite number >= 0 (N·s/m); got -1.0"),
    ("wandb.mode=cloud", "wandb.mode must be one of disabled, offline, online"),
    ("algo=nope", "algo must be one of g2p, ppo, random, sac; got 'nope'"),
])
def test_validation_names_the_field(override, message):
    with pytest.raises(ConfigError) as e:
        validate(config("task=babble", override))  # (an unknown algo is refused before composing)
    assert message in str(e.value)


def test_run_writes_metrics_and_resolved_config(tmp_path):
    cfg = config("task=walk", "stiffness=4000", "algo.num_envs=2", "algo.steps=150", "seed=1")
    record = run(cfg, tmp_path)
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics == record
    assert (metrics["algo"], metrics["task"], metrics["stiffness"], metrics["steps"]) == ("random", "walk", 4000.0, 300)
    assert metrics["episodes"] == 0 and metrics["episode_return_mean"] is None  # 150 < 1290 steps
    saved = yaml.safe_load((tmp_path / "config.yaml").read_text())
    assert saved["stiffness"] == 4000.0 and saved["algo"]["p_jump"] == 0.01
    assert not list(tmp_path.glob("*.tmp"))


def test_same_seed_same_numbers(tmp_path):
    a = run(config("task=p2p", "algo.steps=200", "seed=5", "algo.num_envs=2"), tmp_path / "a")
    b = run(config("task=p2p", "algo.steps=200", "seed=5", "algo.num_envs=2"), tmp_path / "b")
    c = run(config("task=p2p", "algo.steps=200", "seed=6", "algo.num_envs=2"), tmp_path / "c")
    drop = lambda r: {k: v for k, v in r.items() if k != "timing"}  # noqa: E731
    assert drop(a) == drop(b)
    assert a["mean_reward"] != c["mean_reward"]


def test_cli_runs_a_task_and_prints_one_line(tmp_path):
    p = cli(tmp_path, "task=cyclical", "stiffness=5000", "seed=0")
    assert p.returncode == 0, p.stderr
    lines = p.stdout.strip().splitlines()
    assert len(lines) == 1 and "task=cyclical" in lines[0] and "episodes=1" in lines[0]
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["steps"] == 3000 and metrics["episodes"] == 1 and metrics["diverged_episodes"] == 0
    assert metrics["episode_return_mean"] < 0  # minus the squared tracking error
    assert OmegaConf.load(tmp_path / "config.yaml").task == "cyclical"


@pytest.mark.parametrize("value, shown", [("-1", "-1.0"), ("inf", "inf"), ("nan", "nan")])
def test_cli_bad_value_is_one_line_naming_the_field(tmp_path, value, shown):
    p = cli(tmp_path / "run", f"stiffness={value}")
    assert p.returncode == 2
    assert p.stderr.strip() == f"tendon_rl.train: error: stiffness must be a finite number >= 0 (N/m); got {shown}"
    assert not (tmp_path / "run").exists()  # the run directory Hydra made is not left behind


def test_help_documents_every_field_with_its_unit():
    import subprocess
    import sys

    from helpers import ROOT

    from tendon_rl.experiments import EXPERIMENTS

    for command, args in (("tendon_rl.train", ["algo=ppo"]), ("tendon_rl.reproduce", ["experiment=adaptation"])):
        p = subprocess.run([sys.executable, "-m", command, *args, "--help"], capture_output=True, text=True,
                           cwd=ROOT, timeout=120)
        assert p.returncode == 0, p.stderr
        lines = p.stdout.splitlines()
        fields = dict(line.split(None, 1) for line in lines if line.startswith("  "))
        if command == "tendon_rl.train":
            assert fields["stiffness=0"].startswith("parallel tendon stiffness K [N/m]")
            assert fields["algo.rollout=256"].startswith("steps per run between updates")
            assert "[steps]; an integer >= 1" in fields["algo.rollout=256"]
            # every algorithm, with its default task; the chosen one's fields only
            assert {"g2p", "ppo", "random", "sac"} <= set(fields) and fields["g2p"].endswith("Default task: air.")
            assert "algo=NAME --help shows NAME's fields" in p.stdout and "Fields of algo=ppo" in p.stdout
            assert not [f for f in fields if f.startswith("algo.p_jump=")]  # random's and g2p's, not ppo's
        else:
            assert {"stiffness_sweep", "adaptation", "locomotion_g2p", "locomotion_ppo"} <= set(fields)
            assert fields["g2p.babbling_samples=18000"].endswith("[samples]; an integer >= 1")
            # every experiment with what it has; the chosen experiment's own fields, not another's
            listed = [line.split("fields: ", 1)[1] for line in lines if line.strip().startswith("fields: ")]
            assert len(listed) == len(EXPERIMENTS) and listed[:4] == [
                "the common ones, g2p.*", "the common ones, g2p.* (with its own g2p.adaptation_refinements)",
                "the common ones, g2p.*, walk_search.*", "the common ones, checkpoint_s, ppo.*"]
            assert "experiment=NAME --help shows NAME's fields" in p.stdout
            assert fields["g2p.adaptation_refinements=5"].startswith("refinement rounds after the change")
            assert not [f for f in fields if f.startswith(("ppo.", "walk_search.", "checkpoint_s"))]
        assert all(doc.strip() for doc in fields.values())  # every field says what it is


def test_cli_unknown_algo_lists_the_available_ones(tmp_path):
    p = cli(tmp_path / "run", "algo=nope")
    assert p.returncode == 2
    assert p.stderr.strip() == "tendon_rl.train: error: algo must be one of g2p, ppo, random, sac; got 'nope'"
    assert not (tmp_path / "run").exists()


def test_g2p_run_writes_rmses_figures_and_rerun_recordings(tmp_path):
    import numpy as np

    from tendon_rl import targets
    from tendon_rl.recording import read_scalars

    cfg = config("algo=g2p", "stiffness=7000", "seed=0", "algo.babbling_samples=800", "algo.epochs=2",
                 "algo.attempt_samples=300")
    with umask(0o027):
        record = run(cfg, tmp_path)
    # Every file the run wrote (JSON, YAML, PNG, .rrd) is whole and has the user's mode.
    assert {p.name: oct(p.stat().st_mode & 0o777) for p in tmp_path.iterdir()} == {
        name: "0o640" for name in ("metrics.json", "config.yaml", "training_mse.png", "attempt_cyclical.png",
                                   "attempt_p2p.png", "attempt_cyclical.rrd", "attempt_p2p.rrd")}
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics == record and metrics["algo"] == "g2p" and len(metrics["train_mse"]) == 2
    assert metrics["task"] == "air" and metrics["run_id"].startswith("air-k7000-s0-")  # what the run did
    for task in ("cyclical", "p2p"):
        assert set(metrics[f"rmse_{task}"]) == {"hip", "knee", "mean"}
        assert 0 < metrics[f"rmse_{task}"]["mean"] < 3
        assert (tmp_path / f"attempt_{task}.png").stat().st_size > 0
    t, hip_target = read_scalars(tmp_path / "attempt_cyclical.rrd", "joints/hip/target")
    np.testing.assert_allclose(hip_target.ravel(), targets.cyclical(300)[:, 0], atol=1e-6)
    np.testing.assert_allclose(t, np.arange(300) * 0.01, atol=1e-9)
    _, hip = read_scalars(tmp_path / "attempt_cyclical.rrd", "joints/hip/achieved")
    rmse = np.sqrt(np.mean((hip.ravel()[75:] - targets.cyclical(300)[75:, 0]) ** 2))
    assert rmse == pytest.approx(metrics["rmse_cyclical"]["hip"], rel=1e-4)


def test_g2p_refuses_the_ppo_task(tmp_path):
    with pytest.raises(ConfigError, match="algo=g2p: task must be one of air, walk"):
        run(config("algo=g2p", "task=locomotion"), tmp_path)


def test_g2p_walk_searches_and_records_the_best_attempt(tmp_path):
    from tendon_rl.recording import read_scalars, summarize

    cfg = config("algo=g2p", "task=walk", "stiffness=4000", "algo.babbling_samples=3000", "algo.epochs=5",
                 "algo.walk_search.max_exploration=4", "algo.walk_search.exploitation=2")
    metrics = run(cfg, tmp_path)
    assert 1 <= metrics["exploration_attempts"] <= 4 and metrics["success"] == (metrics["reward"] >= 3.0)
    if "features" in metrics:
        t, x = read_scalars(tmp_path / "best_walk.rrd", "scalars/chassis_x")
        assert len(t) == 1290 and x.ravel()[-1] == pytest.approx(metrics["reward"], abs=1e-9)
        assert "/world/contacts" in summarize(tmp_path / "best_walk.rrd")["entities"]


def test_wandb_offline_writes_a_local_run_and_needs_no_network(tmp_path, monkeypatch):
    monkeypatch.delenv("WANDB_MODE", raising=False)
    cfg = config("algo=g2p", "algo.babbling_samples=600", "algo.epochs=1", "algo.attempt_samples=200",
                 "wandb.mode=offline")
    run(cfg, tmp_path)
    runs = list((tmp_path / "wandb").glob("offline-run-*"))
    assert len(runs) == 1 and list(runs[0].glob("*.wandb"))


def test_ppo_is_one_command_on_its_own_task(tmp_path):
    from tendon_rl.recording import read_scalars

    cfg = config("algo=ppo", "stiffness=5000", "algo.total_steps=1024")
    assert cfg.task is None  # the algorithm's own task: locomotion
    metrics = run(cfg, tmp_path)
    assert metrics["task"] == "locomotion" and metrics["episodes"] == 1
    assert metrics["displacement_m"][0] == pytest.approx(5 * metrics["displacement"][0])  # 0.01 return vs 0.05 return
    assert (tmp_path / "checkpoint.pt").exists()
    t, x = read_scalars(tmp_path / "eval_episode.rrd", "scalars/chassis_x")
    assert len(t) == 1000 and x.ravel()[-1] - x.ravel()[0] == pytest.approx(metrics["eval_displacement_m"], abs=1e-6)
