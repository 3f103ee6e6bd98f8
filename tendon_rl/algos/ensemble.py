"""Ensembles of small independent networks in stacked parameters.

E networks of one shape run at once: member e reads ``x[e]`` and writes ``y[e]``. With a
loss summed over members and an elementwise optimiser (Adam), no gradient or statistic
mixes members, so each trains as it would alone; one member is a single network.

A member's numbers must not depend on E, on its place among the members, or on the
thread count. Batched matrix products (``bmm``, ``einsum``) do not give that: BLAS picks
its kernel, blocking and summation order by the batch's shape and threads, and measured
on one thread (MKL, AVX-512) a member's weight gradient already differed alone and in a
batch for layers 15 -> 5, 3 -> 15 and 15 -> 6 (the elbow's and the finger's maps), and
for 6 -> 15 (the leg's) with 7 samples. So the ``"exact"`` kernel (the default) writes
every sum out as elementwise operations in an order set by the layer's sizes alone:
products and additions, each exactly rounded wherever it runs (no fused multiply-add),
a weighted sum accumulated input by input, a sum over samples added pairwise in halves
(:func:`tree_sum`). ``"blas"`` keeps the batched products, for networks whose numbers were
recorded with them (PPO's: its shapes are checked alone and in a batch, on 1 and 2 threads,
by the suite).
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


def tree_sum(t: torch.Tensor, dim: int) -> torch.Tensor:
    """``t`` summed over ``dim`` (kept, of length 1) in an order set by that length alone:
    the first half added to the second, an odd last element carried, until one is left.
    Each addition is elementwise, so the sum of a slice is the same whatever else ``t``
    holds (torch's own reductions choose their order by the whole tensor's shape)."""
    n = t.shape[dim]
    while n > 1:
        h = n // 2
        s = t.narrow(dim, 0, h) + t.narrow(dim, h, h)
        t = torch.cat([s, t.narrow(dim, 2 * h, 1)], dim) if n % 2 else s
        n = t.shape[dim]
    return t


class _MemberLinear(torch.autograd.Function):
    """``x @ w + b`` per member (``x`` ``[E, B, I]``, ``w`` ``[E, I, O]``, ``b`` ``[E, 1, O]``)
    and its gradients, each sum written out in a fixed order (see the module's docstring):
    ``y = ((x_0 w_0 + x_1 w_1) + ...) + b`` input by input; the input's gradient output by
    output; the weight's and the bias's summed over samples by :func:`tree_sum`. (Computed
    with the samples last, ``[E, ., B]``, where each product is a vector times a scalar.)"""

    @staticmethod
    def forward(ctx, x, w, b):
        xt = x.transpose(1, 2).contiguous()  # [E, I, B]
        ctx.save_for_backward(xt, w)
        wt = w.transpose(1, 2)  # [E, O, I]
        yt = wt[:, :, 0, None] * xt[:, None, 0]
        term = torch.empty_like(yt)
        for i in range(1, w.shape[1]):
            yt += torch.mul(wt[:, :, i, None], xt[:, None, i], out=term)
        return yt.transpose(1, 2) + b

    @staticmethod
    def backward(ctx, grad):
        xt, w = ctx.saved_tensors
        gt = grad.transpose(1, 2).contiguous()  # [E, O, B]
        grad_x = None
        if ctx.needs_input_grad[0]:
            gxt = w[:, :, 0, None] * gt[:, None, 0]
            term = torch.empty_like(gxt)
            for o in range(1, w.shape[2]):
                gxt += torch.mul(w[:, :, o, None], gt[:, None, o], out=term)
            grad_x = gxt.transpose(1, 2)
        grad_w = tree_sum(xt[:, :, None, :] * gt[:, None, :, :], 3)[..., 0]
        return grad_x, grad_w, tree_sum(gt, 2).transpose(1, 2)


ACTIVATIONS = {"relu": torch.relu, "tanh": torch.tanh, "sigmoid": _Sigmoid.apply, None: lambda x: x}


def torch_generator(rng: np.random.Generator) -> torch.Generator:
    """A torch generator seeded from a numpy one (a member's stream, see :mod:`tendon_rl.seeding`)."""
    return torch.Generator().manual_seed(int(rng.integers(2**62)))


class EnsembleMLP(nn.Module):
    """E MLPs of layer sizes ``sizes``; ``[E, *B, sizes[0]] -> [E, *B, sizes[-1]]``.

    Each member's weights come from its own generator: ``init="glorot"`` (uniform, zero
    biases) or ``"orthogonal"`` (gain sqrt(2) for hidden layers, ``output_gain`` for the
    last, zero biases; the OpenAI-baselines initialisation). ``kernel``: ``"exact"`` or
    ``"blas"`` (see the module's docstring).
    """

    def __init__(self, generators: list[torch.Generator], sizes: tuple[int, ...], activation: str = "relu",
                 output: str | None = None, init: str = "glorot", output_gain: float = 1.0, kernel: str = "exact"):
        super().__init__()
        if activation not in ACTIVATIONS or output not in ACTIVATIONS:
            raise ValueError(f"activation and output must be one of {', '.join(map(str, ACTIVATIONS))}")
        if kernel not in ("exact", "blas"):
            raise ValueError(f"kernel must be exact or blas; got {kernel!r}")
        self.sizes, self.activation, self.output, self.kernel = tuple(sizes), activation, output, kernel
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
            if self.kernel == "exact":
                x = _MemberLinear.apply(x, w, b)
            elif w.shape[-1] == 1:
                # A product and a row sum: batched matrix products round a one-column output
                # differently for E members than for one, and a member must not depend on E.
                x = (x * w.transpose(1, 2)).sum(-1, keepdim=True) + b
            else:
                x = torch.einsum("ebi,eio->ebo", x, w) + b  # faster than baddbmm for tiny layers
            x = ACTIVATIONS[self.output if i == last else self.activation](x)
        return x.reshape(*shape[:-1], x.shape[-1])
