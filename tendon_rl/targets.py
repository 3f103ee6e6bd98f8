"""Reference joint-angle trajectories of the tracking tasks, sampled at the control rate.

Sample i is the posture wanted after control step i. Columns are (hip, knee), radians.
"""

from __future__ import annotations

import numpy as np

CYCLICAL_FREQUENCY = 0.7  # Hz: 21 cycles in 30 s


def cyclical(n_samples: int = 3000, dt: float = 0.01) -> np.ndarray:
    """The cyclical target: an ellipse in joint space with semi-axes pi/3 (hip), pi/4 (knee)."""
    t = np.arange(n_samples) * dt
    phase = 2 * np.pi * CYCLICAL_FREQUENCY * t
    hip = (np.pi / 3) * np.sin(phase)
    knee = -(np.pi / 4) * (1 - np.cos(phase))
    return np.stack([hip, knee], axis=1)


def point_to_point(rng, n_levels: int = 10, hold: int = 300) -> np.ndarray:
    """Point-to-point target: ``n_levels`` postures drawn uniformly, each held ``hold`` samples.

    Hip in [-pi/3, pi/3], knee in [-pi/2, 0]. ``rng`` is a numpy Generator or RandomState.
    """
    hip = rng.uniform(-np.pi / 3, np.pi / 3, size=n_levels)
    knee = rng.uniform(-np.pi / 2, 0.0, size=n_levels)
    return np.repeat(np.stack([hip, knee], axis=1), hold, axis=0)
