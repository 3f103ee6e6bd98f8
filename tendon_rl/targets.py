"""Reference joint-angle trajectories of the tracking tasks, sampled at the control rate.

Sample i is the posture wanted after control step i. Columns are (hip, knee), radians.
"""

from __future__ import annotations

import numpy as np

from tendon_rl import seeding

JOINT_NAMES = ("hip", "knee")  # the columns of every target and joint trace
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


def p2p_target(seed: int, n_samples: int, levels: int, salt: int = 0) -> np.ndarray:
    """The point-to-point target of a G2P run seeded ``seed`` (``salt`` tells apart several per run)."""
    rng = np.random.default_rng([seed, seeding.TARGETS, salt])
    return point_to_point(rng, n_levels=levels, hold=n_samples // levels)


def kinematics(angles: np.ndarray, dt: float = 0.01) -> np.ndarray:
    """The 6-vector per sample (q, dq, ddq of hip, then of knee) of ``[..., T, 2]`` angles.

    Velocity and acceleration are central finite differences of the angle trace
    (one-sided at the ends, as ``numpy.gradient``), not the simulator's qvel/qacc.
    """
    q = np.asarray(angles, dtype=np.float64)
    dq = np.gradient(q, dt, axis=-2)
    ddq = np.gradient(dq, dt, axis=-2)
    return np.stack([q[..., 0], dq[..., 0], ddq[..., 0], q[..., 1], dq[..., 1], ddq[..., 1]], axis=-1)


def rmse(target: np.ndarray, achieved: np.ndarray, skip: float = 0.25) -> np.ndarray:
    """RMSE per joint of ``[..., T, 2]`` traces, ignoring the first ``skip`` of the samples."""
    start = int(round(skip * target.shape[-2]))
    err = np.asarray(achieved)[..., start:, :] - np.asarray(target)[..., start:, :]
    return np.sqrt(np.mean(err**2, axis=-2))
