"""Typed configuration of a run, registered in Hydra's ConfigStore.

Every field is typed and documented, so ``stiffness=abc`` or a misspelt key is an error
at composition; :func:`validate` then checks the values (``stiffness=-1``) before any
work starts, with a message naming the field and what is allowed.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field
from typing import Any

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING, DictConfig, OmegaConf

from tendon_rl.envs.model import (INTEGRATORS, SPRINGS, check_series_stiffness, check_stiffness,
                                  check_stiffness_poly)
from tendon_rl.errors import ConfigError
from tendon_rl.envs.tasks import TASKS


@dataclass
class ModelConfig:
    """Physical and numerical options of the leg (published values by default)."""

    tendon_damping: float = 100.0  # parallel damper of each tendon, N·s/m
    integrator: str = "Euler"  # MuJoCo integrator: Euler (published), implicit, implicitfast, RK4, discrete
    timestep: float = 0.01  # physics timestep, s
    limit_activation: bool = False  # clamp muscle activations to [0, 1]; the published runs reach 2 (README)
    spring: str = "two_way"  # parallel spring: two_way (published; pushes when short) | tension_only (slack when short)
    stiffness_poly: Any = None  # [b, c] quadratic, cubic terms of a tension_only spring, N/m², N/m³; null: linear
    series_stiffness: Any = None  # N/m (one or three): a tendon in series with each muscle (use integrator=discrete); null: inelastic


# Model options added after runs were recorded: at these defaults they stay out of a
# run's identity, so the runs and experiments recorded before them keep their identity.
NEW_MODEL_DEFAULTS = {"limit_activation": False, "spring": "two_way", "stiffness_poly": None,
                      "series_stiffness": None}


def model_identity(model: dict) -> dict:
    """The ``model`` part of an identity: the options of :data:`NEW_MODEL_DEFAULTS` only when set."""
    return {k: v for k, v in model.items() if not (k in NEW_MODEL_DEFAULTS and v == NEW_MODEL_DEFAULTS[k])}


@dataclass
class WandbConfig:
    """Metrics to Weights & Biases; never needs a network unless mode=online."""

    mode: str = "disabled"  # disabled | offline | online
    project: str = "tendon_rl"


@dataclass
class TrainConfig:
    """One run of an algorithm on one task of the leg."""

    task: str | None = None  # babble | cyclical | p2p | walk | locomotion; None: the algorithm's own
    stiffness: float = 0.0  # parallel tendon stiffness K, N/m (>= 0)
    seed: int = 0  # seeds every random stream of the run
    num_envs: int = 1  # simulations stepped together in one batch
    steps: int | None = None  # control steps per simulation; None: one episode of the task
    out: str = "runs"  # runs go to <out>/<algo>/<run id>; a completed run there is not run again
    checkpoint_s: float = 60.0  # seconds between checkpoints of a resumable algorithm (PPO)
    model: ModelConfig = field(default_factory=ModelConfig)
    wandb: WandbConfig = field(default_factory=WandbConfig)
    algo: Any = MISSING  # the algorithm's own config, chosen with algo=<name>


# Fields that say where a run goes or how it is watched, not what it computes.
NOT_IDENTITY = ("out", "checkpoint_s", "wandb", "hydra")


def identity(cfg: DictConfig) -> dict:
    """What a run computes: its resolved config without where it goes or how it is logged.

    ``task`` is filled in with the algorithm's default, so naming the default task or
    leaving it out is the same run."""
    from tendon_rl.algos import registry

    data = {}
    for key in cfg:
        if key not in NOT_IDENTITY:  # (not resolving hydra's node: its run dir names this id)
            value = cfg[key]
            data[key] = OmegaConf.to_container(value, resolve=True) if isinstance(value, DictConfig) else value
    if isinstance(data.get("model"), dict):
        data["model"] = model_identity(data["model"])
    data["algo_name"] = registry.of(cfg).name
    if data.get("task") is None:
        data["task"] = registry.of(cfg).task
    return data


def config_hash(cfg: DictConfig) -> str:
    """A digest of :func:`identity`: equal for the same run, different for any other."""
    text = json.dumps(identity(cfg), sort_keys=True, allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()


def run_id(cfg: DictConfig) -> str:
    """The run's directory name: readable for the fields a sweep varies, unique by digest:
    ``<task>-k<stiffness>-s<seed>-<digest>``."""
    data = identity(cfg)
    return f"{data['task']}-k{data['stiffness']:g}-s{data['seed']}-{config_hash(cfg)[:10]}"


def _choice(name: str, value, allowed) -> None:
    if value not in allowed:
        raise ConfigError(f"{name} must be one of {', '.join(allowed)}; got {value!r}")


def _at_least(name: str, value, low: int) -> None:
    if value is None or isinstance(value, bool) or int(value) != value or value < low:
        raise ConfigError(f"{name} must be an integer >= {low}; got {value!r}")


def validate(cfg: DictConfig) -> None:
    """Raise :class:`ConfigError` naming the first field whose value is not allowed.

    ``cfg.task`` must be set by then (see :func:`tendon_rl.train.run`)."""
    _choice("task", cfg.task, tuple(TASKS))
    try:
        check_stiffness(cfg.stiffness)
    except ValueError as e:
        raise ConfigError(str(e)) from None
    _at_least("num_envs", cfg.num_envs, 1)
    _at_least("seed", cfg.seed, 0)
    if not (math.isfinite(cfg.checkpoint_s) and cfg.checkpoint_s >= 0):
        raise ConfigError(f"checkpoint_s must be a finite number of seconds >= 0; got {cfg.checkpoint_s!r}")
    if cfg.steps is not None:
        _at_least("steps", cfg.steps, 1)
    validate_model(cfg.model)
    _choice("wandb.mode", cfg.wandb.mode, ("disabled", "offline", "online"))


def validate_model(model: DictConfig) -> None:
    """Check the model options of a config (``model.*``)."""
    _choice("model.integrator", model.integrator, INTEGRATORS)
    if not (math.isfinite(model.timestep) and model.timestep > 0):
        raise ConfigError(f"model.timestep must be a finite number > 0 (s); got {model.timestep!r}")
    if not (math.isfinite(model.tendon_damping) and model.tendon_damping >= 0):
        raise ConfigError(f"model.tendon_damping must be a finite number >= 0 (N·s/m); got {model.tendon_damping!r}")
    _choice("model.spring", model.spring, SPRINGS)
    try:
        check_stiffness_poly(model.stiffness_poly, "model.stiffness_poly")
        check_series_stiffness(model.series_stiffness, "model.series_stiffness")
    except ValueError as e:
        raise ConfigError(str(e)) from None
    if model.stiffness_poly is not None and model.spring != "tension_only":
        raise ConfigError("model.stiffness_poly needs model.spring=tension_only (the polynomial acts only when stretched)")


ConfigStore.instance().store(name="train_schema", node=TrainConfig)
