"""PPO's collection: one rollout of a group of runs, stepped in one loop over their batched env.

TorchRL's ``Collector`` builds, validates, moves and stacks TensorDicts at every step
(the step, ``step_mdp``, the partial reset, the trajectory): at 45 runs that was about
half of a collection step, for the same transitions. Here the trainer steps the env's
numpy core (:meth:`~tendon_rl.envs.batched.TendonLegEnv.advance`), the actor's network
once for all the group's runs, writes each step into tensors allocated once per rollout, and hands
the update one TensorDict: the Collector's batch over ``ProbabilisticActor``, bit for
bit (tested), without its per-step dispatch. The env stays the public interface
(``ppo.envs``, TorchRL's); this loop is what training steps.
"""

from __future__ import annotations

import numpy as np
import torch
from tensordict import TensorDict
from torch import distributions as D

from tendon_rl.algos.ensemble import ACTIVATIONS, EnsembleMLP
from tendon_rl.algos.ppo.policy import NoiseStream, StateIndependentScale
from tendon_rl.envs import tasks as T


class Rollouts:
    """Rollouts of ``env``'s simulations (one per run) under the actor of those runs: its
    ``mlp`` -> loc, its ``scale`` and its noise stream; observing ``keys`` concatenated
    in that order."""

    def __init__(self, env, mlp: EnsembleMLP, scale: StateIndependentScale, noise: NoiseStream,
                 keys: tuple[str, ...]):
        self.env, self.mlp, self.scale, self.noise, self.keys = env, mlp, scale, noise, keys
        self.obs = None

    def _observation(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        # float64 -> float32 rounds each value as the env's TensorDict does, then CatTensors
        return np.concatenate([obs[k] for k in self.keys], axis=1, dtype=np.float32)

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
        obs = self.obs.numpy()
        observation = np.empty((R, steps, obs.shape[-1]), np.float32)
        next_observation = np.empty_like(observation)
        actions = env.action_spec.shape[-1]
        loc, action = np.empty((R, steps, actions), np.float32), np.empty((R, steps, actions), np.float32)
        reward = np.empty((R, steps, 1), np.float32)
        done = np.empty((R, steps, 3), bool)  # done, terminated, truncated
        with torch.no_grad():
            # The parameters hold still during a rollout.
            layers = [(w.detach(), b.detach()) for w, b in zip(self.mlp.weights, self.mlp.biases)]
            std = self.scale.log_std.exp()
            for t in range(steps):
                observation[:, t] = obs
                mean = _forward(self.mlp, layers, torch.from_numpy(obs))
                a = (mean + std * self.noise(mean.shape)).numpy()
                loc[:, t], action[:, t] = mean.numpy(), a
                if not np.isfinite(a).all():
                    T.check_action(a, clip=True, layout=env.layout)  # raises, naming the problem
                o, r, d = env.advance(a)
                obs = self._observation(o)
                next_observation[:, t] = obs
                reward[:, t, 0], done[:, t] = r, d
                ended = np.flatnonzero(d[:, 0])
                if len(ended):
                    obs = self._observation(env.restart(ended))
            loc, action = torch.from_numpy(loc), torch.from_numpy(action)
            scale = std[:, None].expand_as(loc)
            log_prob = D.Normal(loc, scale, validate_args=False).log_prob(action).sum(-1)
        obs = torch.from_numpy(obs)
        done = torch.from_numpy(done)
        observation, next_observation, reward = map(torch.from_numpy, (observation, next_observation, reward))
        self.obs = obs
        flags = done.split(1, dim=-1)
        nxt = dict(zip(("done", "terminated", "truncated"), flags), observation=next_observation, reward=reward,
                   diverged=flags[1])  # a diverged simulation is the one that terminated
        return TensorDict({"observation": observation, "action": action, "loc": loc, "scale": scale,
                           "action_log_prob": log_prob, "next": TensorDict(nxt, batch_size=[R, steps])},
                          batch_size=[R, steps])


def _forward(mlp: EnsembleMLP, layers: list, x: torch.Tensor) -> torch.Tensor:
    """``mlp(x)`` for ``x`` ``[E, n_in]``: its products, bias additions and activations
    (``einsum`` computes ``bmm``), without einsum's parsing and the module's dispatch,
    which were most of a step's network time for one run (bit for bit: tested with
    the Collector over the actor, which calls ``mlp``)."""
    last = len(layers) - 1
    x = x[:, None]
    for i, (w, b) in enumerate(layers):
        if w.shape[-1] == 1:  # as EnsembleMLP: a product and a row sum for one output column
            x = (x * w.transpose(1, 2)).sum(-1, keepdim=True) + b
        else:
            x = torch.bmm(x, w) + b
        x = ACTIVATIONS[mlp.output if i == last else mlp.activation](x)
    return x[:, 0]
