"""G2P locomotion (Experiment 3, paper Fig. 5): a babbled map walks the ``walk`` body.

Ten features in [0.4, 0.9] shape one step cycle in joint space; the babbled map turns
ten repeats of its kinematics into activations, played open-loop; the reward is where
the chassis ends up. A search explores random features until one attempt walks 3 m,
then exploits around the best. The map is not refined during locomotion.
"""

from __future__ import annotations

import numpy as np
from scipy.signal import filtfilt
from tqdm import tqdm

from tendon_rl import seeding, targets
from tendon_rl.algos.configs import WalkSearchConfig
from tendon_rl.errors import ConfigError

N_FEATURES = 10
FEATURE_RANGE = (0.4, 0.9)
SEGMENT = 13  # samples per segment between key postures, both ends included
SMOOTH = 13  # taps of the zero-phase moving average
CYCLE = 129  # samples of one smoothed step cycle (1.29 s)


def key_postures(features: np.ndarray) -> np.ndarray:
    """The ten postures ``[..., 10, 2]`` (hip, knee; rad) of features ``[..., 10]``."""
    f = np.asarray(features, dtype=np.float64)
    theta = np.linspace(0.0, 2 * np.pi * N_FEATURES / (N_FEATURES + 1), N_FEATURES)
    hip = f * np.sin(theta) * np.pi / 3
    knee = -((1 - f * np.cos(theta)) / 2) * np.pi / 2
    return np.stack([hip, knee], axis=-1)


def step_cycle(features: np.ndarray) -> np.ndarray:
    """One smoothed step cycle ``[..., 129, 2]`` of features ``[..., 10]``.

    Close the loop of key postures, interpolate each of the 10 segments linearly with 13
    points (both ends included: 130 samples, the last equal to the first), tile three
    times (the first two without their last sample), smooth with a zero-phase 13-tap
    moving average and keep the middle copy.
    """
    p = key_postures(features)
    closed = np.concatenate([p, p[..., :1, :]], axis=-2)
    cycle = np.concatenate([np.linspace(closed[..., j, :], closed[..., j + 1, :], SEGMENT, axis=-2)
                            for j in range(N_FEATURES)], axis=-2)
    tiled = np.concatenate([cycle[..., :-1, :], cycle[..., :-1, :], cycle], axis=-2)
    smooth = filtfilt(np.ones(SMOOTH) / SMOOTH, [1.0], tiled, axis=-2)
    return smooth[..., CYCLE:2 * CYCLE, :]


def attempt_kinematics(features: np.ndarray, steps: int = 10, dt: float = 0.01) -> np.ndarray:
    """Kinematics ``[..., steps * 129, 6]`` of an attempt: one cycle's (finite differences
    within the cycle), repeated ``steps`` times."""
    kin = targets.kinematics(step_cycle(features), dt)
    return np.concatenate([kin] * steps, axis=-2)


def energy(activations: np.ndarray) -> np.ndarray:
    """Sum over samples and muscles of activation squared, ``[...]``."""
    return np.sum(np.asarray(activations, dtype=np.float64) ** 2, axis=(-2, -1))


class Walker:
    """Attempts of a batch of babbled maps on the ``walk`` body, one simulation per run."""

    def __init__(self, g2p, stiffness, cfg: WalkSearchConfig):
        from tendon_rl.envs import make_env

        if getattr(g2p, "feedback", None) is not None:
            raise ConfigError("g2p.feedback is the air attempts' closed loop; the walk search plays its attempts "
                              "open loop (feedback.enabled=false)")
        self.g2p, self.cfg = g2p, cfg
        self.env = make_env("walk", stiffness=stiffness, num_envs=g2p.runs, seed=g2p.seeds, **g2p.model_options)
        self.x = self.env.layout.chassis[0]

    def attempt(self, features: np.ndarray, ids: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Reward (final chassis x, m), energy and divergence of runs ``ids`` with ``features [len(ids), 10]``."""
        kin = attempt_kinematics(features, self.cfg.steps, self.env.control_dt)
        full = np.zeros((self.g2p.runs, *kin.shape[1:]))
        full[ids] = kin
        command = self.g2p.trainer.predict(full)[ids]
        out, diverged = self.env.play(command, ids=ids)
        reward = np.where(diverged, 0.0, out["qpos"][:, -1, self.x])
        return reward, energy(command), diverged


def search(g2p, stiffness, cfg: WalkSearchConfig) -> dict[str, np.ndarray]:
    """The exploration/exploitation search of every run of ``g2p`` at once.

    Each round, every run still searching makes one attempt: exploring (new features
    ~ U(0.4, 0.9)^10) while its best is below the threshold, at most ``max_exploration``
    times; then ``exploitation`` attempts around its best features. Returns per run:
    ``success``, ``reward`` and ``energy`` of the best features re-run, ``exploration_attempts``
    and ``features``.
    """
    R = g2p.runs
    walker = Walker(g2p, stiffness, cfg)
    rngs = seeding.generators(g2p.seeds, R, seeding.SEARCH)
    best = np.zeros(R)
    best_features = np.full((R, N_FEATURES), np.nan)
    explored = np.zeros(R, dtype=int)
    exploited = np.zeros(R, dtype=int)
    lo, hi = FEATURE_RANGE

    def searching():
        exploring = (best < cfg.threshold) & (explored < cfg.max_exploration)
        exploiting = (best >= cfg.threshold) & (exploited < cfg.exploitation)
        return exploring | exploiting

    bar = tqdm(total=cfg.max_exploration + cfg.exploitation, desc="search rounds", unit="round",
               disable=not getattr(g2p, "progress", False), leave=False)
    while (active := np.flatnonzero(searching())).size:
        bar.update(1)
        bar.set_postfix(searching=len(active), walked_3m=int((best >= cfg.threshold).sum()))
        features = np.empty((len(active), N_FEATURES))
        for row, i in enumerate(active):
            if best[i] < cfg.threshold:
                features[row] = rngs[i].uniform(lo, hi, N_FEATURES)
                explored[i] += 1
            else:
                sigma = max((cfg.sigma_top - best[i]) / cfg.sigma_scale, cfg.sigma_min)
                features[row] = np.clip(rngs[i].normal(best_features[i], sigma), lo, hi)
                exploited[i] += 1
        reward, _, _ = walker.attempt(features, active)
        better = reward > best[active]
        best[active[better]] = reward[better]
        best_features[active[better]] = features[better]
    bar.close()
    found = np.flatnonzero(np.isfinite(best_features[:, 0]))
    final_reward, final_energy = np.zeros(R), np.zeros(R)
    if found.size:
        final_reward[found], final_energy[found], _ = walker.attempt(best_features[found], found)
    return {"success": final_reward >= cfg.threshold, "reward": final_reward, "energy": final_energy,
            "exploration_attempts": explored, "features": best_features}
