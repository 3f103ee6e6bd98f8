"""The options of tendon_rl's own algorithms, each field with its documentation, unit and rule.

Kept apart from the algorithms' code, and free of torch, so that composing and checking a
command's config (and its ``--help``) costs no heavy import: an algorithm's module is
imported only when a run starts (:mod:`tendon_rl.algos.registry`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from tendon_rl.fields import Rule, integer, integers, number, option, optional

P_JUMP = 0.01  # probability per sample that a babbled muscle's level jumps (the published babbling)


def fraction(high_open: bool = True):
    return number(0.0, 1.0, high_open=high_open, words=f"in [0, 1{')' if high_open else ']'}")


POSITIVE = number(0.0, low_open=True)


@dataclass
class RandomConfig:
    """Random piecewise-constant activations (motor babbling)."""

    p_jump: float = option(P_JUMP, "probability per control step that a muscle's level jumps", rule=fraction(False))
    chunk: int = option(100, "control steps per simulation in one collected batch", unit="steps", rule=integer(1))
    num_envs: int = option(1, "simulations stepped together in one batch", rule=integer(1))
    steps: int | None = option(None, "control steps per simulation; null: one episode of the task", unit="steps",
                               rule=optional(integer(1)))


def _gains(v) -> bool:
    return (isinstance(v, (list, tuple)) or type(v).__name__ == "ListConfig") and len(v) > 0 and all(
        isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) and x >= 0 for x in v)


GAINS = Rule(lambda v: v is None or _gains(v), "null or a non-empty list of finite numbers >= 0, one per joint",
             "[]")


@dataclass
class FeedbackConfig:
    """Closed-loop G2P (the kinematic-feedback study, arXiv 1907.04539): the map is asked for
    the controls every control step, its velocity input corrected by each joint's angle error
    (P and I per joint); position and acceleration inputs are the target's. Off: open loop."""

    enabled: bool = option(False, "play the attempts closed loop; false: open loop (the paper's G2P)")
    p: Any = option(None, "proportional gain per joint, on the angle error; null: the body's published gains "
                    "(body=feedback_leg: 10, 15), required on every other body", unit="1/s", rule=GAINS)
    i: Any = option(None, "integral gain per joint, on the error's integral over the attempt (no reset); null: "
                    "the body's published gains (body=feedback_leg: 2, 6), required on every other body",
                    unit="1/s²", rule=GAINS)
    delay: int = option(0, "sensory delay d: step i's error is the target's minus the posture after step "
                        "i - 1 - d (no feedback before step d + 1)", unit="control steps", rule=integer(0))

    CHECKS = (lambda c: _open_loop(c),)


def _open_loop(c) -> str | None:
    """Gains or a delay given with the loop open would be ignored: refused instead."""
    if c.enabled:
        return None
    given = next((name for name, off in (("p", None), ("i", None), ("delay", 0)) if getattr(c, name) != off), None)
    return given and f"{given} is the closed loop's: set enabled=true too (open loop takes no gains or delay)"


@dataclass
class G2PConfig:
    """G2P (motor babbling -> inverse map -> refinement), the published protocol by default."""

    babbling_samples: int = option(18000, "babbling length (3 min at 100 Hz)", unit="samples", rule=integer(1))
    babbling_discard: int = option(200, "first babbled samples left out (2 s)", unit="samples", rule=integer(0))
    p_jump: float = option(P_JUMP, "probability per sample that a babbled muscle level jumps", rule=fraction(False))
    hidden: int = option(15, "hidden units of the inverse map (6 -> hidden -> 3)", rule=integer(1))
    lr: float = option(0.01, "Adam learning rate", rule=POSITIVE)
    batch_size: int = option(32, "minibatch size", unit="samples", rule=integer(1))
    epochs: int = option(20, "epochs of the first training", rule=integer(1))
    val_fraction: float = option(0.2, "random validation share of each split", rule=fraction())
    refine_epochs: int = option(5, "epochs of each refinement", rule=integer(0))
    refine_drop: float = option(0.2, "share of an attempt's first samples left out of refinement", rule=fraction())
    rmse_skip: float = option(0.25, "share of an attempt's first samples the error ignores", rule=fraction())
    attempt_samples: int = option(3000, "length of an attempt (30 s)", unit="samples", rule=integer(1))
    p2p_levels: int = option(10, "postures of a point-to-point target, each held attempt_samples / p2p_levels",
                             rule=integer(1))
    feedback: FeedbackConfig = field(default_factory=FeedbackConfig)

    CHECKS = (
        lambda c: (f"babbling_discard must be < babbling_samples ({c.babbling_samples}); got {c.babbling_discard}"
                   if c.babbling_discard >= c.babbling_samples else None),
        lambda c: (f"attempt_samples ({c.attempt_samples}) must be a multiple of p2p_levels ({c.p2p_levels})"
                   if c.attempt_samples % c.p2p_levels else None),
    )


@dataclass
class WalkSearchConfig:
    """G2P's locomotion search on the ``walk`` body, the published protocol by default."""

    steps: int = option(10, "step cycles per attempt (129 samples each)", rule=integer(1))
    threshold: float = option(3.0, "an attempt this far ends exploration (and a run succeeds)", unit="m",
                              rule=number())
    max_exploration: int = option(100, "exploration attempts before a run fails", rule=integer(1))
    exploitation: int = option(16, "exploitation attempts after the threshold is reached", rule=integer(0))
    sigma_top: float = option(6.0, "exploitation sigma = max((sigma_top - best) / sigma_scale, sigma_min)",
                              unit="m", rule=number())
    sigma_scale: float = option(100.0, "divisor of the exploitation sigma", unit="m", rule=POSITIVE)
    sigma_min: float = option(0.01, "smallest exploitation sigma", rule=number(0.0))


@dataclass
class G2PAlgoConfig(G2PConfig):
    """G2P: in the air (task babble, cyclical or p2p: both attempts follow babbling), or
    walking (task=walk: the locomotion search with the babbled map)."""

    walk_search: WalkSearchConfig = field(default_factory=WalkSearchConfig)


@dataclass
class PPOConfig:
    """PPO with the classic baseline defaults: the published agent of the paper."""

    total_steps: int = option(500_000, "control steps per run (500 episodes of 1000 steps)", unit="steps",
                              rule=integer(1))
    rollout: int = option(256, "steps per run between updates (one env per run)", unit="steps", rule=integer(1))
    epochs: int = option(4, "passes over each rollout", rule=integer(1))
    minibatch: int = option(64, "samples per run per minibatch", unit="steps", rule=integer(1))
    lr: float = option(1e-3, "Adam learning rate, annealed linearly to 0 if anneal", rule=POSITIVE)
    adam_eps: float = option(1e-5, "Adam epsilon", rule=POSITIVE)
    clip: float = option(0.2, "clip range of the ratio (and of the value), annealed linearly to 0 if anneal",
                         rule=number(0.0))
    anneal: bool = option(True, "anneal lr and clip linearly to 0 over the run")
    entropy: float = option(0.01, "entropy bonus coefficient", rule=number(0.0))
    value_coef: float = option(0.5, "value loss coefficient (on baselines' 0.5 (v - R)^2)", rule=number(0.0))
    max_grad_norm: float = option(0.5, "gradient-norm clipping, per run", rule=POSITIVE)
    gamma: float = option(0.99, "discount per control step", rule=number(0.0, 1.0))
    lmbda: float = option(0.95, "GAE lambda", rule=number(0.0, 1.0))
    hidden: list[int] = option(doc="tanh hidden layers of actor and critic", factory=lambda: [64, 64],
                               rule=integers(1))
    log_std_init: float = option(0.0, "state-independent log standard deviation at the start", rule=number())

    CHECKS = (
        lambda c: (f"rollout ({c.rollout}) must be a multiple of minibatch ({c.minibatch})"
                   if c.rollout % c.minibatch else None),
    )


@dataclass
class SACConfig:
    """Soft Actor-Critic (twin Q critics, learned temperature) on any task."""

    hidden: list[int] = option(doc="hidden layer widths of the actor and of each critic", factory=lambda: [256, 256],
                               rule=integers(1))
    lr: float = option(3e-4, "Adam learning rate of the actor, the critics and the temperature", rule=POSITIVE)
    batch_size: int = option(256, "transitions sampled from the buffer per gradient step", rule=integer(1))
    buffer_size: int = option(100_000, "replay buffer capacity (oldest overwritten)", unit="transitions",
                              rule=integer(1))
    gamma: float = option(0.99, "discount factor per control step", rule=number(0.0, 1.0))
    tau: float = option(0.005, "Polyak factor of the target critics' soft update", rule=number(0.0, 1.0, low_open=True))
    alpha_init: float = option(1.0, "initial entropy temperature (then learned)", rule=POSITIVE)
    num_envs: int = option(1, "simulations stepped together in one batch", rule=integer(1))
    total_frames: int = option(20_000, "transitions collected over the run, all simulations together",
                               rule=integer(1))
    frames_per_batch: int = option(1000, "transitions per collector batch (a multiple of num_envs)", rule=integer(1))
    utd_ratio: float = option(0.25, "gradient steps per collected transition (update-to-data ratio)", rule=POSITIVE)
    init_random_frames: int = option(5000, "first transitions taken with uniform random actions; training starts "
                                     "after them", rule=integer(0))

    CHECKS = (
        lambda c: (f"buffer_size must be an integer >= {c.batch_size} (batch_size); got {c.buffer_size}"
                   if c.buffer_size < c.batch_size else None),
        lambda c: (f"frames_per_batch must be a multiple of num_envs={c.num_envs}; got {c.frames_per_batch}"
                   if c.frames_per_batch % c.num_envs else None),
        lambda c: (f"total_frames must be an integer >= {c.frames_per_batch} (frames_per_batch); got {c.total_frames}"
                   if c.total_frames < c.frames_per_batch else None),
    )
