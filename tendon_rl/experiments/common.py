"""What the in-air experiments share: run seeds, targets, result rows."""

from __future__ import annotations

import numpy as np

from tendon_rl import seeding, targets

JOINT_NAMES = ("hip", "knee")


def run_seed(seed: int, run: int) -> int:
    """Seed of Monte Carlo run ``run`` of an experiment seeded ``seed``.

    Run i has the same seed at every stiffness (paired runs), and
    ``python -m tendon_rl.train ... seed=run_seed(0, i)`` repeats it alone.
    """
    return seed * 1_000_000 + run


def p2p_target(seed: int, n_samples: int, levels: int, salt: int = 0) -> np.ndarray:
    """The point-to-point target of a run (``salt`` tells apart several per run)."""
    rng = np.random.default_rng([seed, seeding.TARGETS, salt])
    return targets.point_to_point(rng, n_levels=levels, hold=n_samples // levels)


def rmse_rows(base: dict, task: str, rmse: np.ndarray, step: int = 0) -> list[dict]:
    """Rows of one run's RMSE ``[2]`` (hip, knee) and their mean."""
    values = dict(zip(JOINT_NAMES, rmse)) | {"mean": float(np.mean(rmse))}
    return [dict(base, task=task, step=step, joint=j, metric="rmse", value=float(v)) for j, v in values.items()]


def curve_rows(base: dict, curves: dict) -> list[dict]:
    """Rows of one run's training and validation MSE per epoch."""
    return [dict(base, task="", joint="", step=e + 1, metric=m, value=float(v))
            for m in ("train_mse", "val_mse") for e, v in enumerate(curves[m])]
