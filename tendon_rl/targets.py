"""Reference joint-angle trajectories of the tracking tasks, sampled at the control rate.

Sample i is the posture wanted after control step i. Columns are the body's joints
(the leg's: hip, knee), radians.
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


# The share of each joint's range a sinusoidal target spans (centred in the range).
SPAN = 0.8
LEG_RANGES = ((-np.pi / 3, np.pi / 3), (-np.pi / 2, 0.0))  # hip, knee


def sinusoids(ranges, n_samples: int, dt: float) -> np.ndarray:
    """The cyclical target of a body other than the leg: one sinusoid per joint at
    :data:`CYCLICAL_FREQUENCY`, spanning the middle :data:`SPAN` of its range
    (``ranges``: ``[n, 2]``). As the leg's knee leads its hip by a quarter cycle, the
    joints of a chain share one quarter cycle: joint j leads the first by
    (pi / 2) j / (n - 1). (A finger's pip and dip, flexed by one tendon, cannot move
    in antiphase: a shift of 2 pi j / n would ask them to.)"""
    r = np.asarray(ranges, dtype=np.float64)
    n = len(r)
    t = np.arange(n_samples) * dt
    phase = 2 * np.pi * CYCLICAL_FREQUENCY * t[:, None] + np.pi / 2 * np.arange(n) / max(n - 1, 1)
    return r.mean(axis=1) + 0.5 * SPAN * (r[:, 1] - r[:, 0]) * np.sin(phase)


def point_to_point(rng, n_levels: int = 10, hold: int = 300, ranges=LEG_RANGES) -> np.ndarray:
    """Point-to-point target: ``n_levels`` postures drawn uniformly within each joint's
    range (``ranges``, the leg's: hip in [-pi/3, pi/3], knee in [-pi/2, 0]), each held
    ``hold`` samples. ``rng`` is a numpy Generator or RandomState."""
    levels = [rng.uniform(lo, hi, size=n_levels) for lo, hi in ranges]
    return np.repeat(np.stack(levels, axis=1), hold, axis=0)


def p2p_target(seed: int, n_samples: int, levels: int, salt: int = 0, ranges=LEG_RANGES) -> np.ndarray:
    """The point-to-point target of a G2P run seeded ``seed`` (``salt`` tells apart several per run)."""
    rng = np.random.default_rng([seed, seeding.TARGETS, salt])
    return point_to_point(rng, n_levels=levels, hold=n_samples // levels, ranges=ranges)


def kinematics(angles: np.ndarray, dt: float = 0.01) -> np.ndarray:
    """The 3n-vector per sample (q, dq, ddq of the first joint, then of the next: the leg's
    hip, then knee) of ``[..., T, n]`` angles.

    Velocity and acceleration are central finite differences of the angle trace
    (one-sided at the ends, as ``numpy.gradient``), not the simulator's qvel/qacc.
    """
    q = np.asarray(angles, dtype=np.float64)
    dq = np.gradient(q, dt, axis=-2)
    ddq = np.gradient(dq, dt, axis=-2)
    return np.stack([q, dq, ddq], axis=-1).reshape(*q.shape[:-1], 3 * q.shape[-1])


def rmse(target: np.ndarray, achieved: np.ndarray, skip: float = 0.25) -> np.ndarray:
    """RMSE per joint of ``[..., T, n]`` traces, ignoring the first ``skip`` of the samples."""
    start = int(round(skip * target.shape[-2]))
    err = np.asarray(achieved)[..., start:, :] - np.asarray(target)[..., start:, :]
    return np.sqrt(np.mean(err**2, axis=-2))
