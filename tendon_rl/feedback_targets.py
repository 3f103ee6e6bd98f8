"""The tasks and the error measure of the kinematic-feedback study (arXiv 1907.04539), as
pure functions of their parameters (and a random stream where they draw).

Targets are joint-angle series ``[samples, 2]`` (columns Hip, Knee; rad), sample i being
the posture wanted after step i of ``dt`` s (the study's 0.005). Their kinematics
(position, velocity, acceleration per joint) are :func:`tendon_rl.targets.kinematics`:
numpy's gradient, applied twice, as the study computes them.

- :func:`cyclical`: the 10-feature closed loop, smoothed by a forward-backward moving
  average and repeated 10 times (the fixed task: every feature 1);
- :func:`period_sweep`: the fixed loop at 50 cycle periods from 0.5 to 10 s;
- :func:`point_to_point`: 10 postures, each held 2.5 s;
- :func:`rmse` and :func:`error`: the per-joint RMSE over every sample, and their mean.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.signal import filtfilt

from tendon_rl import targets

FEATURES = 10  # values per cyclical task: one radius per point of its loop
CYCLE_PERIOD = 2.5  # s, of the cyclical tasks but the period sweep
CYCLES = 10  # loops per cyclical task
DT = 0.005  # s, the study's sample period
HOLD = 2.5  # s, each point-to-point posture
LEVELS = 10  # postures per point-to-point task
RANGES = ((-math.pi / 3, math.pi / 3), (-math.pi / 2, 0.0))  # Hip, Knee, rad: what the postures span
# The cycle periods of the sweep (experiment 1), s.
SWEEP_PERIODS = np.linspace(0.5, 10.0, 50)


def _positive(name: str, value) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        v = float("nan")
    if not (math.isfinite(v) and v > 0):
        raise ValueError(f"{name} must be a finite number > 0 (s); got {value!r}")
    return v


def _count(name: str, value) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ValueError(f"{name} must be an integer >= 1; got {value!r}")
    return int(value)


def _features(features) -> np.ndarray:
    f = np.asarray(features, dtype=np.float64)
    if f.shape != (FEATURES,) or not np.isfinite(f).all():
        raise ValueError(f"features must be {FEATURES} finite numbers (the study draws them from U[0, 1)); "
                         f"got shape {f.shape}")
    return f


def segment_samples(period: float = CYCLE_PERIOD, dt: float = DT) -> int:
    """L, the samples of each of a loop's 10 straight segments: round(period / 10 / dt)
    (50 for 2.5 s at 5 ms); also the length of the moving average."""
    n = round(_positive("period", period) / FEATURES / _positive("dt", dt))
    if n < 2:
        raise ValueError(f"period must span at least 2 samples per segment (period >= {2 * FEATURES * dt:g} s "
                         f"at dt={dt:g} s); got {period!r}")
    return n


def loop_points(features) -> np.ndarray:
    """The loop's 10 corners ``[10, 2]`` (Hip, Knee), rad: at angles theta_j = linspace(0,
    2 pi 10/11, 10) (so the closing segment is shorter), hip = f sin(theta) pi/3 and
    knee = (f cos(theta) - 1) pi/4."""
    f = _features(features)
    theta = np.linspace(0.0, 2 * np.pi * FEATURES / (FEATURES + 1), FEATURES)
    return np.stack([f * np.sin(theta) * np.pi / 3, (f * np.cos(theta) - 1) * np.pi / 4], axis=1)


def raw_cycle(features, period: float = CYCLE_PERIOD, dt: float = DT) -> np.ndarray:
    """The unsmoothed closed loop ``[10 L, 2]``: each of the 10 segments (the last back to the
    first corner) is L samples including both its ends, so every corner appears twice."""
    n = segment_samples(period, dt)
    p = loop_points(features)
    closed = np.concatenate([p, p[:1]])
    return np.concatenate([np.linspace(closed[k], closed[k + 1], n) for k in range(FEATURES)])


def cyclical_cycle(features, period: float = CYCLE_PERIOD, dt: float = DT) -> np.ndarray:
    """One smoothed loop ``[10 L - 1, 2]`` (499 samples for 2.5 s at 5 ms): three copies of the
    raw loop joined (the first two without their last sample), filtered forward and backward
    by a length-L moving average (``scipy.signal.filtfilt``, its default odd padding), and
    samples 10 L to 20 L - 2 of it kept, so that copies of the loop join smoothly.

    Those are the authors' indices (``feat_to_positions_fcn``): the middle copy from its second
    sample, through the first sample of the third copy, which is the middle copy's first one
    again. One sample earlier (the middle copy as joined) is another loop, shifted by a sample:
    the authors' ``results/withdynamics_desired.csv`` (seed 0's first random task) holds these
    postures to 6e-16 rad (its velocities and accelerations to 9e-12), and is 0.012 rad from
    the shifted ones."""
    raw = raw_cycle(features, period, dt)
    n = segment_samples(period, dt)
    joined = np.concatenate([raw[:-1], raw[:-1], raw])
    smooth = filtfilt(np.ones(n) / n, [1.0], joined, axis=0)
    m = len(raw)
    return smooth[m:2 * m - 1]


def cyclical(features, period: float = CYCLE_PERIOD, dt: float = DT, cycles: int = CYCLES) -> np.ndarray:
    """A cyclical task ``[cycles (10 L - 1), 2]``: the smoothed loop of ``features`` repeated
    ``cycles`` times (4990 samples, 24.95 s, for the study's 2.5 s at 5 ms)."""
    return np.tile(cyclical_cycle(features, period, dt), (_count("cycles", cycles), 1))


def random_features(rng) -> np.ndarray:
    """A random cyclical task's features: 10 draws of U[0, 1) from ``rng`` (a numpy
    RandomState draws what the study's ``np.random.rand(10)`` does; or a Generator)."""
    return rng.random(FEATURES)


def period_sweep(periods=SWEEP_PERIODS, dt: float = DT) -> list[np.ndarray]:
    """The cycle-period sweep's targets (experiment 1): the fixed loop (every feature 1) at
    each period of ``periods`` (s), each repeated 10 times: 10 (10 L - 1) samples, L =
    round(period / 10 / dt) (4.95 s to 99.95 s for the study's 0.5 to 10 s)."""
    try:
        ts = np.asarray(periods, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise ValueError(f"periods must be cycle periods, s, each a finite number > 0; got {periods!r}") from None
    ones = np.ones(FEATURES)
    return [cyclical(ones, float(t), dt) for t in ts]


def point_to_point(rng, dt: float = DT, hold: float = HOLD, levels: int = LEVELS) -> np.ndarray:
    """A point-to-point task ``[levels round(hold / dt), 2]`` (5000 samples, 25 s): ``levels``
    postures, each held ``hold`` s as an exact step. ``rng`` (RandomState or Generator) draws
    the hip's postures from U[-pi/3, pi/3], then the knee's from U[-pi/2, 0]."""
    n = round(_positive("hold", hold) / _positive("dt", dt))
    if n < 1:
        raise ValueError(f"hold must be at least one sample of dt={dt:g} s; got {hold!r}")
    return targets.point_to_point(rng, n_levels=_count("levels", levels), hold=n, ranges=RANGES)


def rmse(target, achieved) -> np.ndarray:
    """RMSE per joint, rad, of ``[..., samples, joints]`` series over every sample (none is
    dropped): sqrt(mean_i (target_i - achieved_i)^2)."""
    t, a = np.asarray(target, dtype=np.float64), np.asarray(achieved, dtype=np.float64)
    if t.shape != a.shape or t.ndim < 2 or not t.shape[-2]:
        raise ValueError(f"target and achieved must be series of the same shape [..., samples, joints]; "
                         f"got {t.shape} and {a.shape}")
    return np.sqrt(np.mean((t - a) ** 2, axis=-2))


def error(target, achieved) -> np.ndarray:
    """The study's stored error of a run, rad: the mean over the joints of :func:`rmse`
    (0.5 (RMSE_hip + RMSE_knee))."""
    return rmse(target, achieved).mean(axis=-1)
