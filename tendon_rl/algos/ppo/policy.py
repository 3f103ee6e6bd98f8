"""The PPO policy's parts: per-run noise, a per-run Gaussian and its learned scale.

Every piece keeps runs apart: run r's exploration noise comes from run r's own stream,
so a run samples the same actions in any batch.
"""

from __future__ import annotations

import torch
from torch import distributions as D
from torch import nn


class NoiseStream:
    """Standard normal noise ``[R, A]`` per call, row r from run r's own generator.

    Each run draws ``block`` calls' worth at a time (one generator call per run per
    block, not per step), so run r's noise sequence is the same in any batch."""

    def __init__(self, generators: list[torch.Generator], block: int):
        self.generators, self.block = generators, block
        self._buffer, self._next = None, block

    def __call__(self, shape: torch.Size) -> torch.Tensor:
        R, actions = shape[0], shape[-1]
        if len(shape) != 2 or R != len(self.generators):
            return torch.stack([torch.randn(shape[1:], generator=g) for g in self.generators])
        if self._buffer is None or self._next == self.block or self._buffer.shape[-1] != actions:
            self._buffer = torch.stack([torch.randn(self.block, actions, generator=g) for g in self.generators])
            self._next = 0
        self._next += 1
        return self._buffer[:, self._next - 1]

    def state_dict(self) -> dict:
        return {"generators": [g.get_state() for g in self.generators], "buffer": self._buffer, "next": self._next}

    def load_state_dict(self, state: dict) -> None:
        for g, st in zip(self.generators, state["generators"]):
            g.set_state(st)
        self._buffer, self._next = state["buffer"], state["next"]


class RunNormal(D.Independent):
    """A diagonal Normal over ``[R, *B, A]`` whose samples for run r come from run r's
    stream (:class:`NoiseStream`), so a run's exploration noise does not depend on the
    other runs."""

    def __init__(self, loc, scale, noise: NoiseStream | None = None):
        super().__init__(D.Normal(loc, scale), 1)
        self.noise = noise

    def rsample(self, sample_shape=torch.Size()):
        loc, scale = self.base_dist.loc, self.base_dist.scale
        if self.noise is None or sample_shape:
            return super().rsample(sample_shape)
        return loc + scale * self.noise(loc.shape)

    def sample(self, sample_shape=torch.Size()):
        with torch.no_grad():
            return self.rsample(sample_shape)

    @property
    def deterministic_sample(self):
        return self.base_dist.loc


class StateIndependentScale(nn.Module):
    """Per-run log standard deviations ``[R, A]``: ``loc -> (loc, scale)``."""

    def __init__(self, runs: int, actions: int, log_std_init: float):
        super().__init__()
        self.log_std = nn.Parameter(torch.full((runs, actions), float(log_std_init)))

    def forward(self, loc):
        std = self.log_std.exp().reshape(loc.shape[0], *[1] * (loc.dim() - 2), loc.shape[-1])
        return loc, std.expand_as(loc)
