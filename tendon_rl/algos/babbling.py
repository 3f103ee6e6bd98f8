"""Motor babbling: independent piecewise-constant random activations of the muscles.

Each muscle starts at 0; at every sample, with probability ``p_jump`` (0.01: a level
lasts 1 s on average at 100 Hz) it jumps to a new level drawn from U(0, 1).
"""

from __future__ import annotations

import numpy as np
import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase

P_JUMP = 0.01


def babbling_signal(rng: np.random.Generator, n_samples: int, n_muscles: int = 3,
                    p_jump: float = P_JUMP) -> np.ndarray:
    """``[n_samples, n_muscles]`` activations in [0, 1) from the generator ``rng``."""
    jumps = rng.random((n_samples, n_muscles)) < p_jump
    levels = rng.random((n_samples, n_muscles))
    # Index of the latest jump at or before each sample (-1 before the first).
    last = np.maximum.accumulate(np.where(jumps, np.arange(n_samples)[:, None], -1), axis=0)
    held = np.take_along_axis(levels, np.maximum(last, 0), axis=0)
    return np.where(last >= 0, held, 0.0)


def streams(seed: int, n: int, stream: int) -> list[np.random.Generator]:
    """``n`` independent generators for purpose ``stream`` of a run seeded ``seed``."""
    return [np.random.default_rng(s) for s in np.random.SeedSequence([seed, stream]).spawn(n)]


class BabblingPolicy(TensorDictModuleBase):
    """A TorchRL policy playing a babbling signal per environment of a batch.

    Each of the ``num_envs`` environments gets its own random stream; a new episode
    (``is_init``, from TorchRL's ``InitTracker``, or the first call) draws a fresh
    ``horizon``-sample signal for it from that stream, so environment i babbles exactly
    ``babbling_signal(streams(seed, num_envs, 1)[i], horizon)`` in its first episode.
    """

    in_keys = ["is_init"]
    out_keys = ["action"]

    def __init__(self, num_envs: int, horizon: int, seed: int = 0, n_muscles: int = 3,
                 p_jump: float = P_JUMP):
        super().__init__()
        self.rngs = streams(seed, num_envs, stream=1)
        self.horizon, self.n_muscles, self.p_jump = horizon, n_muscles, p_jump
        self.signals = np.zeros((num_envs, horizon, n_muscles))
        self.t = np.full(num_envs, -1)  # -1: no episode yet

    def forward(self, td: TensorDictBase) -> TensorDictBase:
        init = td.get("is_init", None)
        new = self.t < 0
        if init is not None:
            new |= init.reshape(-1).numpy()
        for i in np.flatnonzero(new | (self.t >= self.horizon)):
            self.signals[i] = babbling_signal(self.rngs[i], self.horizon, self.n_muscles, self.p_jump)
            self.t[i] = 0
        action = self.signals[np.arange(len(self.t)), self.t]
        self.t += 1
        td.set("action", torch.as_tensor(action, dtype=torch.float32))
        return td
