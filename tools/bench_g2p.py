"""Time the full Experiment 1 (9 stiffness values x 50 runs) batched, against G2P one
run at a time on a small subset, in one process.

The batched path is what ``python -m tendon_rl.reproduce experiment=stiffness_sweep``
runs (one batched simulation, one vectorised ensemble, one batch of attempts). The
sequential path runs the same G2P code as a batch of one, run after run; its time per
run times 450 estimates a one-at-a-time Experiment 1. Prints both and the implied
speed-up; the last line is ``speedup: X``.

    python tools/bench_g2p.py [--runs 50] [--sequential 2]
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("MUJOCO_GL", "disable")

from hydra import compose, initialize_config_dir  # noqa: E402

from tendon_rl.commands import CONFIG_DIR  # noqa: E402
from tendon_rl.experiments import stiffness_sweep  # noqa: E402
from tendon_rl.reproduce import resolve  # noqa: E402


def config(*overrides):
    with initialize_config_dir(config_dir=CONFIG_DIR, version_base=None):
        return resolve(compose("reproduce", overrides=["progress=false", *overrides]))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--runs", type=int, default=50, help="Monte Carlo runs per stiffness (published: 50)")
    p.add_argument("--sequential", type=int, default=2, help="runs timed one at a time")
    args = p.parse_args()
    cfg = config(f"runs={args.runs}")
    total = args.runs * len(cfg.stiffness)
    print(f"Experiment 1: {len(cfg.stiffness)} stiffness values x {args.runs} runs = {total} runs, {os.cpu_count()} CPUs")

    t = time.perf_counter()
    for i in range(args.sequential):
        k = cfg.stiffness[i % len(cfg.stiffness)]
        stiffness_sweep.run(config("runs=1", f"stiffness=[{k}]", f"seed={i}"), range(1))
    per_run = (time.perf_counter() - t) / args.sequential
    print(f"one run at a time: {per_run:.1f} s per run (mean of {args.sequential}) "
          f"-> {per_run * total / 60:.1f} min estimated for {total} runs")

    t = time.perf_counter()
    rows = stiffness_sweep.run(cfg, range(cfg.runs))
    batched = time.perf_counter() - t
    print(f"batched: {batched:.1f} s for {total} runs ({batched / 60:.2f} min; {len(rows)} result rows)")
    print(f"speedup: {per_run * total / batched:.1f}")


if __name__ == "__main__":
    main()
