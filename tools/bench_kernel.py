"""What G2P's fixed-order kernel costs: one epoch of the inverse maps' training with the
ensemble's ``"exact"`` kernel (G2P's) against ``"blas"`` (batched matrix products, whose
numbers depend on the batch), on the same data, in alternating pairs, on one torch thread
(as G2P trains). Prints the median time of each and the ratio per ensemble size; the last
lines are ``exact/blas fit@E: X``.

    python tools/bench_kernel.py [--members 1 225] [--pairs 3] [--samples 17800]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
import torch
from tensordict import TensorDict

from tendon_rl.algos.ensemble import torch_generator
from tendon_rl.algos.g2p.inverse_map import InverseMapTrainer, make_inverse_map


def epoch(members: int, samples: int, kernel: str) -> float:
    """Seconds for one epoch of ``members`` maps (the published protocol's minibatches of 32)."""
    rngs = [np.random.default_rng(i) for i in range(members)]
    inverse_map = make_inverse_map([torch_generator(r) for r in rngs])
    inverse_map.module.kernel = kernel
    trainer = InverseMapTrainer(inverse_map, [np.random.default_rng(i) for i in range(members)])
    g = torch.Generator().manual_seed(0)
    data = TensorDict(kinematics=torch.randn(members, samples, 6, generator=g),
                      activation=torch.rand(members, samples, 3, generator=g), batch_size=[members, samples])
    start = time.perf_counter()
    trainer.fit(data, 1)
    return time.perf_counter() - start


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--members", type=int, nargs="+", default=[1, 225], help="ensemble sizes (runs in one fit)")
    p.add_argument("--pairs", type=int, default=3, help="alternating (exact, blas) measurements per size")
    p.add_argument("--samples", type=int, default=17800, help="samples per map (the published babbling's)")
    args = p.parse_args()
    for members in args.members:
        times = {"exact": [], "blas": []}
        for _ in range(args.pairs):
            for kernel in times:
                times[kernel].append(epoch(members, args.samples, kernel))
        exact, blas = (statistics.median(times[k]) for k in ("exact", "blas"))
        print(f"epoch@{members}: exact {exact:.2f} s, blas {blas:.2f} s (medians of {args.pairs})")
        print(f"exact/blas fit@{members}: {exact / blas:.2f}")


if __name__ == "__main__":
    main()
