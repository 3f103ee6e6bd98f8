"""Random streams of runs, derived only from seeds: a run's numbers never depend on
which other runs share its batch.

Each purpose has its own stream number, so adding a use of randomness in one place
does not shift the numbers drawn in another.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

ENV = 0  # reset noise, the env's own point-to-point targets
BABBLING = 1  # babbling activations
MAP = 2  # inverse-map initialisation, train/validation splits, minibatch shuffling
TARGETS = 3  # G2P task targets
SEARCH = 4  # G2P locomotion feature search
POLICY = 5  # RL policies (PPO, SAC)
CODESIGN = 6  # the co-design search: each generation's training seeds, the optimiser's sampling


def run_seed(seed: int, run: int) -> int:
    """Seed of Monte Carlo run ``run`` of an experiment seeded ``seed``.

    Run i has the same seed at every stiffness (paired runs), and
    ``python -m tendon_rl.train ... seed=run_seed(0, i)`` repeats it alone.
    """
    return seed * 1_000_000 + run


def generators(seed: int | Sequence[int], n: int, stream: int) -> list[np.random.Generator]:
    """``n`` independent numpy generators for ``stream``.

    ``seed`` is one seed for the batch (its streams spawned, one per member) or one seed
    per member; member i's stream then depends only on ``seed[i]`` and ``stream``.
    """
    if isinstance(seed, (int, np.integer)):
        return [np.random.default_rng(s) for s in np.random.SeedSequence([int(seed), stream]).spawn(n)]
    seeds = [int(s) for s in seed]
    if len(seeds) != n:
        raise ValueError(f"seed must be one integer or a list of {n} integers (one per member); got {len(seeds)}")
    return [np.random.default_rng([s, stream]) for s in seeds]
