"""PPO's collection: one rollout of every run, stepped in one loop over the batched env.

TorchRL's ``Collector`` builds, validates, moves and stacks TensorDicts at every step
(the step, ``step_mdp``, the partial reset, the trajectory): at 45 runs that was about
half of a collection step, for the same transitions. Here the trainer steps the env's
numpy core (:meth:`~tendon_rl.envs.batched.TendonLegEnv.advance`), the actor's network
once for all runs, writes each step into tensors allocated once per rollout, and hands
the update one TensorDict: the Collector's batch over ``ProbabilisticActor``, bit for
bit (tested), without its per-step dispatch. The env stays the public interface
(``ppo.env``, TorchRL's); this loop is what training steps.
"""

from __future__ import annotations

import numpy as np
import torch
from tensordict import TensorDict
from torch import distributions as D

from tendon_rl.algos.ensemble import EnsembleMLP
from tendon_rl.algos.ppo.policy import NoiseStream, StateIndependentScale
from tendon_rl.envs import tasks as T


class Rollouts:
    """Rollouts of ``env``'s simulations (one per run) under the actor (``mlp`` -> loc,
    ``scale``, noise from ``noise``), observing ``keys`` concatenated in that order."""

    def __init__(self, env, mlp: EnsembleMLP, scale: StateIndependentScale, noise: NoiseStream,
                 keys: tuple[str, ...]):
        self.env, self.mlp, self.scale, self.noise, self.keys = env, mlp, scale, noise, keys
        self.obs = None

    def _observation(self, obs: dict[str, np.ndarray]) -> torch.Tensor:
        # float64 -> float32 rounds each value as the env's TensorDict does, then CatTensors
        return torch.from_numpy(np.concatenate([obs[k] for k in self.keys], axis=1, dtype=np.float32))

    def start(self) -> None:
        """A full reset, as a collector makes when it starts: new episodes, or the state
        that ``env.set_state`` left for it (a resumed training)."""
        td = self.env.reset()
        self.obs = torch.cat([td[k] for k in self.keys], -1)

    def collect(self, steps: int) -> TensorDict:
        """``steps`` control steps of every run: ``[runs, steps]``, with TorchRL's keys
        (``observation``, ``action``, ``action_log_prob``, ``loc``, ``scale``; under
        ``next``: ``observation``, ``reward``, ``done``, ``terminated``, ``truncated``,
        ``diverged``). A simulation whose episode ends starts the next one at once; its
        ``next`` observation is the end's, the following step's the new start's."""
        env, R = self.env, self.env.num_envs
        obs = self.obs
        observation = torch.empty(R, steps, obs.shape[-1])
        next_observation = torch.empty_like(observation)
        actions = env.action_spec.shape[-1]
        loc, action = torch.empty(R, steps, actions), torch.empty(R, steps, actions)
        reward = torch.empty(R, steps, 1)
        done = torch.empty(R, steps, 3, dtype=torch.bool)  # done, terminated, truncated
        reward_np, done_np = reward.numpy(), done.numpy()
        with torch.no_grad():
            std = self.scale.log_std.exp()  # the parameters hold still during a rollout
            for t in range(steps):
                observation[:, t] = obs
                mean = self.mlp(obs)
                a = mean + std * self.noise(mean.shape)
                loc[:, t], action[:, t] = mean, a
                if not torch.isfinite(a).all():
                    T.check_action(a.numpy(), clip=True)  # raises, naming the problem
                o, r, d = env.advance(a.numpy())
                obs = self._observation(o)
                next_observation[:, t] = obs
                reward_np[:, t, 0], done_np[:, t] = r, d
                ended = np.flatnonzero(d[:, 0])
                if len(ended):
                    obs = self._observation(env.restart(ended))
            scale = std[:, None].expand_as(loc)
            log_prob = D.Normal(loc, scale, validate_args=False).log_prob(action).sum(-1)
        self.obs = obs
        flags = done.split(1, dim=-1)
        nxt = dict(zip(("done", "terminated", "truncated"), flags), observation=next_observation, reward=reward,
                   diverged=flags[1])  # a diverged simulation is the one that terminated
        return TensorDict({"observation": observation, "action": action, "loc": loc, "scale": scale,
                           "action_log_prob": log_prob, "next": TensorDict(nxt, batch_size=[R, steps])},
                          batch_size=[R, steps])
