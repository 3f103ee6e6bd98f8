"""Ensembles of small independent networks in stacked parameters.

E networks of one shape run as batched matrix products: member e reads ``x[e]`` and
writes ``y[e]``. With a loss summed over members and an elementwise optimiser (Adam),
no gradient or statistic mixes members, so each trains as it would alone; one member
is a single network.
"""

from __future__ import annotations

import math

import numpy as np
import torch
from torch import nn



class _Sigmoid(torch.autograd.Function):
    """1 / (1 + exp(-x)), rounded the same wherever x sits in its tensor.

    ``torch.sigmoid`` computes a tensor's elements in SIMD blocks and the few left over
    (at its end, and at each thread's share's end) with scalar code that rounds
    differently, so a member's outputs would depend on how many members (runs) share
    the tensor. ``exp`` treats the left-over elements with the same SIMD code, and
    ``+``, ``/`` and sigmoid's gradient (``grad * (1 - y) * y``) are exactly rounded.
    """

    @staticmethod
    def forward(ctx, x):
        y = 1 / (1 + torch.exp(-x))  # exp overflowing to inf gives exactly 0
        ctx.save_for_backward(y)
        return y

    @staticmethod
    def backward(ctx, grad):
        (y,) = ctx.saved_tensors
        return torch.ops.aten.sigmoid_backward(grad, y)


ACTIVATIONS = {"relu": torch.relu, "tanh": torch.tanh, "sigmoid": _Sigmoid.apply, None: lambda x: x}


def torch_generator(rng: np.random.Generator) -> torch.Generator:
    """A torch generator seeded from a numpy one (a member's stream, see :mod:`tendon_rl.seeding`)."""
    return torch.Generator().manual_seed(int(rng.integers(2**62)))


class EnsembleMLP(nn.Module):
    """E MLPs of layer sizes ``sizes``; ``[E, *B, sizes[0]] -> [E, *B, sizes[-1]]``.

    Each member's weights come from its own generator: ``init="glorot"`` (uniform, zero
    biases) or ``"orthogonal"`` (gain sqrt(2) for hidden layers, ``output_gain`` for the
    last, zero biases; the OpenAI-baselines initialisation).
    """

    def __init__(self, generators: list[torch.Generator], sizes: tuple[int, ...], activation: str = "relu",
                 output: str | None = None, init: str = "glorot", output_gain: float = 1.0):
        super().__init__()
        if activation not in ACTIVATIONS or output not in ACTIVATIONS:
            raise ValueError(f"activation and output must be one of {', '.join(map(str, ACTIVATIONS))}")
        self.sizes, self.activation, self.output = tuple(sizes), activation, output
        self.weights = nn.ParameterList()
        self.biases = nn.ParameterList()
        last = len(sizes) - 2
        for i, (fan_in, fan_out) in enumerate(zip(sizes[:-1], sizes[1:])):
            ws = []
            for g in generators:
                if init == "glorot":
                    bound = math.sqrt(6.0 / (fan_in + fan_out))
                    ws.append((torch.rand(fan_in, fan_out, generator=g) * 2 - 1) * bound)
                elif init == "orthogonal":
                    w = torch.empty(fan_out, fan_in)
                    nn.init.orthogonal_(w, gain=output_gain if i == last else math.sqrt(2), generator=g)
                    ws.append(w.T.contiguous())
                else:
                    raise ValueError(f"init must be glorot or orthogonal; got {init!r}")
            self.weights.append(nn.Parameter(torch.stack(ws)))
            self.biases.append(nn.Parameter(torch.zeros(len(generators), 1, fan_out)))

    @property
    def members(self) -> int:
        return self.weights[0].shape[0]

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        shape = x.shape
        x = x.reshape(shape[0], -1, shape[-1])
        last = len(self.weights) - 1
        for i, (w, b) in enumerate(zip(self.weights, self.biases)):
            if w.shape[-1] == 1:
                # A product and a row sum: batched matrix products round a one-column output
                # differently for E members than for one, and a member must not depend on E.
                x = (x * w.transpose(1, 2)).sum(-1, keepdim=True) + b
            else:
                x = torch.einsum("ebi,eio->ebo", x, w) + b  # faster than baddbmm for tiny layers
            x = ACTIVATIONS[self.output if i == last else self.activation](x)
        return x.reshape(*shape[:-1], x.shape[-1])
