"""Sensory delay: an env's observation as its sensors report it, d control steps late.

With ``sensor_delay=d`` the observation after a simulation's control step s shows, in every
entry but ``target``, what it was after step s - d (the joints, the tendons, the muscles'
state and forces, the chassis): before step d of an episode, what it was at the episode's
start. ``target`` is the task's command, not a sensation: it is the posture wanted after
the next step, as without delay. The reward and the divergence test see the present (the
task's error is the body's, not its sensors'); ``joint_pos_now`` holds the present joint
angles beside the delayed entries, for an evaluation's error, and no policy observes it.

This is the delay of the kinematic-feedback study's closed loop (its error at step i uses
the posture after step i - 1 - d: :mod:`tendon_rl.algos.g2p.feedback`), so PPO and SAC can
be compared with closed-loop G2P under the same delay. d = 0 is no delay and no extra entry.
"""

from __future__ import annotations

import numpy as np

NOW = "joint_pos_now"  # the present joint angles, an observation entry only when there is a delay
NOT_DELAYED = ("target", NOW)


def check_delay(delay) -> int:
    """``delay`` as control steps: an integer >= 0."""
    if isinstance(delay, (bool, np.bool_)) or not isinstance(delay, (int, np.integer)) or delay < 0:
        raise ValueError(f"sensor_delay must be an integer >= 0 (control steps); got {delay!r}")
    return int(delay)


class SensorDelay:
    """The last d + 1 observations of N simulations, each in slot ``step % (d + 1)`` of its
    own ring, so that slot ``(step - d) % (d + 1)`` holds what the sensors report now."""

    def __init__(self, delay: int, num_envs: int):
        self.delay, self.num_envs = check_delay(delay), num_envs
        self.slots = self.delay + 1
        self.history: dict[str, np.ndarray] | None = None  # {entry: [N, d + 1, ...]}

    def start(self, ids: np.ndarray, obs: dict[str, np.ndarray]) -> None:
        """Simulations ``ids`` start an episode observing ``obs`` (every simulation's entries):
        until their d-th step, that is what they sense."""
        if self.history is None:
            self.history = {k: np.zeros((self.num_envs, self.slots, *v.shape[1:]), dtype=v.dtype)
                            for k, v in obs.items() if k not in NOT_DELAYED}
        for k, h in self.history.items():
            h[ids] = obs[k][ids, None]

    def record(self, steps: np.ndarray, obs: dict[str, np.ndarray]) -> None:
        """Every simulation observed ``obs`` after its step ``steps`` (``[N]``, since its episode began)."""
        rows, slot = np.arange(self.num_envs), steps % self.slots
        for k, h in self.history.items():
            h[rows, slot] = obs[k]

    def sensed(self, steps: np.ndarray, obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """``obs`` (the present, after step ``steps``) as sensed: the recorded entries of d
        steps before, the target as it is, and the present joint angles as ``joint_pos_now``."""
        rows, slot = np.arange(self.num_envs), (steps - self.delay) % self.slots
        out = {k: h[rows, slot] for k, h in self.history.items()}
        out[NOW] = np.array(obs["joint_pos"])
        if "target" in obs:
            out["target"] = obs["target"]
        return out

    def get_state(self) -> dict[str, np.ndarray]:
        return {k: h.copy() for k, h in self.history.items()}

    def set_state(self, state: dict[str, np.ndarray]) -> None:
        self.history = {k: np.array(v) for k, v in state.items()}
