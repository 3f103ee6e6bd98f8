"""Typed configuration of a run of ``python -m tendon_rl.train``, registered in Hydra's ConfigStore.

Every field is typed, documented and carries its rule (:mod:`tendon_rl.fields`), so
``stiffness=abc`` or a misspelt key is an error at composition, and :func:`validate`
checks the values (``stiffness=-1``) before any work starts, with a message naming the
field and what is allowed. ``model.*`` is shared with ``reproduce``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING, DictConfig, ListConfig, OmegaConf

from tendon_rl.envs import bodies
from tendon_rl.envs.model import (INTEGRATORS, SPRINGS, TENDON_STIFFNESS, check_series_stiffness,
                                  check_stiffness_poly, check_tendon_stiffness, tendon_stiffness_words)
from tendon_rl.envs.tasks import TASKS
from tendon_rl.errors import ConfigError
from tendon_rl.fields import Rule, check, integer, number, one_of, option

SECONDS = number(0.0, words="a finite number of seconds >= 0")


def stiffness_value(k):
    """A run's ``stiffness`` as it computes and records it: a number as a float (every
    tendon), a list as a list of floats (one per tendon); anything else as it is, for
    :data:`STIFFNESS` to refuse. (A float, so that ``stiffness=5000`` stays the run it was
    when the field took only numbers: the same identity and run id.)"""
    def one(v):
        return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else v
    if isinstance(k, (list, tuple, ListConfig)):
        return [one(v) for v in k]
    return one(k)


def stiffness_text(k, sep: str = "-") -> str:
    """A run's stiffness in a name: ``7000``, or per tendon ``1000-2000-4000`` (``sep`` between)."""
    k = stiffness_value(k)
    return sep.join(f"{v:g}" for v in k) if isinstance(k, list) else f"{k:g}"


def _stiffness_error(k, tendons=None) -> str | None:
    """The model's message for a stiffness it refuses (None: allowed), one value per tendon
    of ``tendons`` (a body's; None: any number of values, the count is the body's to check)."""
    k = stiffness_value(k)
    words = TENDON_STIFFNESS if tendons is None else tendon_stiffness_words(tendons)
    if isinstance(k, bool) or isinstance(k, list) and any(isinstance(v, bool) for v in k):
        return f"stiffness must be {words}; got {k!r}"
    if tendons is None and isinstance(k, list) and len(k):
        if any(isinstance(v, (list, tuple, ListConfig)) for v in k):
            return None  # (not one value per tendon: TrainConfig's check says so, counting the body's tendons)
        tendons = [""] * len(k)  # the values only; TrainConfig's check counts them against the body's tendons
    try:
        check_tendon_stiffness(k, "stiffness", **({} if tendons is None else {"tendons": tuple(tendons)}))
    except ValueError as e:
        return str(e)
    except TypeError:  # (a dict, say: no length)
        return f"stiffness must be {words}; got {k!r}"
    return None


# train's stiffness: one K for every tendon, or one per tendon (the model's rule and words).
STIFFNESS = Rule(lambda k: _stiffness_error(k) is None, TENDON_STIFFNESS, "[1,2]", message=_stiffness_error)


def body_tendons(c) -> tuple[str, ...]:
    """The tendons of a body config, in order (each carries a spring): the leg's T0, T1, T2."""
    return body_of(c).parts().tendons

@dataclass
class ModelConfig:
    """Physical and numerical options of the leg (published values by default)."""

    tendon_damping: float = option(100.0, "parallel damper of each tendon (body=feedback_leg sets 0: the "
                                   "study's has none)", unit="N·s/m",
                                   rule=number(0.0, words="a finite number >= 0 (N·s/m)"))
    integrator: str = option("Euler", "MuJoCo integrator (Euler: published)", rule=one_of(*INTEGRATORS))
    limit_activation: bool = option(False, "clamp muscle activations to [0, 1]; the published runs reach 2 (README)")
    spring: str = option("two_way", "parallel spring: two_way (published; pushes when short), tension_only "
                         "(slack when short)", rule=one_of(*SPRINGS))
    stiffness_poly: Any = option(None, "[b, c]: quadratic and cubic terms of a tension_only spring; null: linear",
                                 unit="N/m², N/m³")
    series_stiffness: Any = option(None, "a tendon in series with each muscle, one value or three (use "
                                   "integrator=discrete); null: inelastic", unit="N/m")
    sensor_delay: int = option(0, "sensory delay of an env's observations (PPO's, SAC's): every entry but the "
                               "target shows what it was this many control steps before; 0: none. G2P's closed "
                               "loop has its own (algo.feedback.delay)", unit="control steps", rule=integer(0))

    CHECKS = (lambda c: _elastic(c),)


def _elastic(c) -> str | None:
    """The rules of the elastic options, which the model's own checks state."""
    def plain(v):
        return OmegaConf.to_container(v) if isinstance(v, ListConfig) else v
    try:
        check_stiffness_poly(plain(c.stiffness_poly), "stiffness_poly")
        check_series_stiffness(plain(c.series_stiffness), "series_stiffness")
    except ValueError as e:
        return str(e)
    if c.stiffness_poly is not None and c.spring != "tension_only":
        return "stiffness_poly needs model.spring=tension_only (the polynomial acts only when stretched)"
    return None


@dataclass
class BodyConfig:
    """The body (``body=NAME`` picks one): the paper's leg, myo-sim's elbow or fingers, or
    ``body=mjcf body.path=FILE``. Its parts, if not named, are found from the model."""

    name: str = option(bodies.DEFAULT, "the body (another package's: its tendon_rl.bodies entry point)",
                       rule=one_of(*bodies.names()))
    path: str | None = option(None, "body=mjcf: the MJCF file of a model with tendons and actuators")
    joints: Any = option(None, "the joints tracked, by name; null: every hinge and slide joint")
    tendons: Any = option(None, "the tendons carrying the springs, by name (one per actuator); null: those "
                          "the actuators pull")
    actuators: Any = option(None, "the actuators an action drives, by name; null: all")
    reach: Any = option(None, "the range the tracking targets of named joints span, {joint: [low, high]} (e.g. what "
                        "the body can reach); null: the joints' ranges (motorfinger: what it reaches at 500 N/m)")

    CHECKS = (lambda c: _body(c),)


def body_of(c):
    """The :class:`~tendon_rl.envs.bodies.Body` a body config names."""
    def plain(v):
        return OmegaConf.to_container(v) if isinstance(v, (ListConfig, DictConfig)) else v
    return bodies.get({k: plain(c[k] if isinstance(c, DictConfig) else getattr(c, k))
                       for k in ("name", *bodies.FIELDS)})


def body_numerics(c) -> int:
    """The version of the numbers of the body a body config names (:attr:`Body.numerics`),
    for a run's identity; 1 where the config names no body (its check says why, after the
    run is named)."""
    try:
        return body_of(c).numerics
    except ValueError:
        return 1


def _body(c) -> None:
    """The body's own checks, its model's parts included (a missing part: one line); raised
    here, as the messages name their field (body.path, body=NAME) themselves."""
    try:
        body_of(c).parts()
    except ValueError as e:
        raise ConfigError(str(e)) from None


@dataclass
class WandbConfig:
    """Metrics to Weights & Biases; never needs a network unless mode=online."""

    mode: str = option("disabled", "where metrics go", rule=one_of("disabled", "offline", "online"))
    project: str = option("tendon_rl", "wandb project")


@dataclass
class TrainConfig:
    """One run of an algorithm on one task of a body (the leg by default)."""

    # A stiffness per tendon has one value per tendon of the body (the leg's three).
    CHECKS = (lambda c: _stiffness_error(c.stiffness, body_tendons(c.body)),)

    task: str | None = option(None, f"what the algorithm runs on: a task ({', '.join(TASKS)}) or what the "
                              "algorithm names (g2p: air, walk); null: the algorithm's own")
    # (Any: a number or a list, which the rule checks before any work.)
    stiffness: Any = option(0.0, "parallel tendon stiffness K", unit="N/m", rule=STIFFNESS)

    seed: int = option(0, "seeds every random stream of the run", rule=integer(0))
    out: str = option("runs", "runs go to <out>/<algo>/<run id>; a completed run there is not run again")
    checkpoint_s: float = option(60.0, "time between checkpoints of a resumable algorithm (PPO)", unit="s",
                                 rule=SECONDS)
    objective: str | None = option(None, "a sweeper's objective: the path of a number in metrics.json (e.g. "
                                   "rmse_cyclical.mean), which the run returns (hydra/sweeper=optuna minimises "
                                   "it); null: none")
    model: ModelConfig = field(default_factory=ModelConfig)
    body: BodyConfig = field(default_factory=BodyConfig)  # body=NAME picks one of the body group
    wandb: WandbConfig = field(default_factory=WandbConfig)
    algo: Any = MISSING  # the algorithm's own config, chosen with algo=<name>


# Fields that say where a run goes or how it is watched (objective: the number a sweeper
# reads from its record), not what it computes.
NOT_IDENTITY = ("out", "checkpoint_s", "objective", "wandb", "hydra")


def validate(cfg: DictConfig) -> None:
    """Raise :class:`~tendon_rl.errors.ConfigError` naming the first field of the whole
    config (the algorithm's options too) whose value is not allowed; the task is the
    algorithm's to check (:func:`tendon_rl.train.validate`)."""
    check(cfg, TrainConfig)


ConfigStore.instance().store(name="train_schema", node=TrainConfig)
for _name in bodies.names():
    if _name in bodies.MODEL_DEFAULTS:  # (its group sets model.* too: it is placed at the config's root)
        ConfigStore.instance().store(group="body", name=_name, package="_global_",
                                     node={"body": BodyConfig(name=_name), "model": bodies.MODEL_DEFAULTS[_name]})
    else:
        ConfigStore.instance().store(group="body", name=_name, node=BodyConfig(name=_name))
