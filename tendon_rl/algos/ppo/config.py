"""PPO's options (``algo=ppo``, ``reproduce``'s ``ppo.*``)."""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class PPOConfig:
    """PPO with the classic baseline defaults: the published agent of the paper."""

    total_steps: int = 500_000  # control steps per run (500 episodes of 1000 steps)
    rollout: int = 256  # steps per run between updates (one env per run)
    epochs: int = 4  # passes over each rollout
    minibatch: int = 64  # samples per run per minibatch
    lr: float = 1e-3  # Adam learning rate, annealed linearly to 0 if anneal
    adam_eps: float = 1e-5  # Adam epsilon
    clip: float = 0.2  # clip range of the ratio (and of the value), annealed linearly to 0 if anneal
    anneal: bool = True  # anneal lr and clip linearly to 0 over the run
    entropy: float = 0.01  # entropy bonus coefficient
    value_coef: float = 0.5  # value loss coefficient (on baselines' 0.5 (v - R)^2)
    max_grad_norm: float = 0.5  # gradient-norm clipping, per run
    gamma: float = 0.99  # discount
    lmbda: float = 0.95  # GAE lambda
    hidden: list[int] = field(default_factory=lambda: [64, 64])  # tanh hidden layers of actor and critic
    log_std_init: float = 0.0  # state-independent log standard deviation at the start
