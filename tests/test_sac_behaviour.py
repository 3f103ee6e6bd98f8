"""SAC learns: a short seeded run of :func:`tendon_rl.algos.sac.train` (the real actor,
twin critics, SACLoss, SoftUpdate, replay buffer and Collector) on a one-step task
whose best action is known must end far above acting at random."""

import numpy as np
import torch
from tensordict import TensorDict
from torchrl.data import Binary, Bounded, Composite, Unbounded
from torchrl.envs import EnvBase, RewardSum, TransformedEnv

from tendon_rl.algos.common import NullLogger, single_threaded
from tendon_rl.algos.configs import SACConfig
from tendon_rl.algos.sac import train

BEST = 0.8  # the best activation of every muscle
N, N_OBS, N_ACT = 64, 4, 3
# Uniform activations on [0, 1]: E(a - 0.8)^2 = Var a + (E a - 0.8)^2 = 1/12 + 0.09 per muscle.
RANDOM_RETURN = -N_ACT * (1 / 12 + (0.5 - BEST) ** 2)  # -0.52


class OneStep(EnvBase):
    """N simulations of a one-step episode: reward -|a - 0.8|^2 whatever the observation,
    the done side as the tendon_rl envs give it (``diverged`` beside ``done``)."""

    def __init__(self, seed: int):
        super().__init__(batch_size=torch.Size([N]))
        self.observation_spec = Composite(observation=Unbounded(shape=(N, N_OBS)), shape=(N,))
        self.action_spec = Bounded(low=0.0, high=1.0, shape=(N, N_ACT))
        self.reward_spec = Unbounded(shape=(N, 1))
        self.done_spec = Composite({k: Binary(n=1, shape=(N, 1), dtype=torch.bool)
                                    for k in ("done", "terminated", "truncated", "diverged")}, shape=(N,))
        self._set_seed(seed)

    def _set_seed(self, seed):
        self.rng = torch.Generator().manual_seed(int(seed))

    def _flags(self, done: bool) -> dict:
        return {k: torch.full((N, 1), v) for k, v in
                (("done", done), ("terminated", done), ("truncated", False), ("diverged", False))}

    def _reset(self, td=None):
        return TensorDict(observation=torch.randn(N, N_OBS, generator=self.rng), **self._flags(False),
                          batch_size=self.batch_size)

    def _step(self, td):
        reward = -((td["action"] - BEST) ** 2).sum(-1, keepdim=True)
        return TensorDict(observation=torch.randn(N, N_OBS, generator=self.rng), reward=reward,
                          **self._flags(True), batch_size=self.batch_size)


def test_a_short_seeded_sac_run_learns_an_easy_task():
    """From a start at random (return -0.52 by the formula above), 816 gradient steps must
    bring the mean return of the last 10 episodes, sampled from the stochastic policy, above
    -0.25 (seed 0 gives -0.13, seeds 1-5 -0.04 to -0.11; with the actor and critics frozen,
    -0.47 to -0.70)."""
    torch.manual_seed(0)
    a = SACConfig(hidden=[64, 64], lr=1e-3, batch_size=128, buffer_size=20_000, num_envs=N, alpha_init=0.1,
                  total_frames=8 * 512, frames_per_batch=512, init_random_frames=512, utd_ratio=0.2)
    env = TransformedEnv(OneStep(seed=0), RewardSum())
    with single_threaded():  # as run() trains
        _, metrics = train(env, a, NullLogger())
    # Every step ends an episode; 102 gradient steps after each batch, from the first on (512 random frames).
    assert metrics["episodes"] == 8 * 512 and metrics["gradient_steps"] == 8 * round(512 * 0.2)
    assert metrics["diverged_episodes"] == 0
    assert metrics["episode_return_mean"] > RANDOM_RETURN + 0.27, metrics
