"""Closed-loop G2P: the inverse map asked for the controls every control step, its velocity
input corrected by each joint's angle error (Marjaninejad, Urbina-Meléndez, Valero-Cuevas,
"Simple kinematic feedback enhances autonomous learning in bio-inspired tendon-driven
systems", arXiv 1907.04539; ``shared/spec/feedback_leg.md`` section 6).

Step i of an attempt of T steps, per joint, with delay d (control steps) and period dt:

- for i < max(1, d + 1) the map reads the desired row unchanged (the target's position,
  velocity and acceleration, :func:`tendon_rl.targets.kinematics`);
- else the error is e_i = q_des[i] - q[i - 1 - d], q[k] the posture after step k (d = 0: the
  posture just before step i); its integral is dt times the sum of every error from the first
  feedback step to i, e_i included, never reset or clamped; the map reads
  - position: q_des[i], unchanged;
  - velocity: qdot_des[i] + P e_i + I integral (the only input the feedback touches);
  - acceleration: (qdot_des[i] - qdot_des[i - 1]) / dt, the backward difference of the
    desired velocity (not the target's acceleration column).

The controls it gives are written as they are (the map's sigmoid keeps them in range; MuJoCo
clamps a muscle's control itself). Every run of a batch steps at once, in one batched
simulation, the map predicting for every run in one call: a run's numbers are those it has
alone (the map's exact kernel, each simulation its own). An attempt records what open loop
records, ``command`` being the controls written, so refinement pairs the postures observed
with the controls that produced them.

Gains: ``feedback.p`` and ``feedback.i`` (one per joint) or, where null, the body's published
gains (``Body.feedback_gains``: the feedback leg's P = (10, 15) /s, I = (2, 6) /s², hip and
knee); a body that has none (the paper's leg, myo-sim's, an MJCF body) needs them given.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from tensordict import TensorDict
from tqdm import tqdm

from tendon_rl import targets
from tendon_rl.algos.common import single_threaded
from tendon_rl.errors import ConfigError

# What an attempt records of the simulations after each step (as the open loop does).
RECORDED = ("joint_pos", "tendon_length", "tendon_force", "activation", "muscle_force", "spring_force",
            "elastic_energy")


@dataclass(frozen=True)
class Gains:
    """The closed loop of R runs: P ``[R, n]`` (1/s), I ``[R, n]`` (1/s²) and the delay ``[R]``
    (control steps) of each run."""

    p: np.ndarray
    i: np.ndarray
    delay: np.ndarray

    @classmethod
    def of(cls, p, i, delay, runs: int, joints: int) -> "Gains":
        """Gains of ``runs`` runs of ``joints`` joints: ``p`` and ``i`` one per joint (every
        run) or ``[runs, joints]``; ``delay`` one (every run) or one per run."""
        def per_run(name, v, shape):
            a = np.asarray(v, dtype=np.float64)
            try:
                return np.broadcast_to(a, shape).copy()
            except ValueError:
                raise ValueError(f"{name} must be {shape[-1]} numbers (one per joint) or [{runs}, {shape[-1]}]; "
                                 f"got shape {a.shape}") from None
        d = np.asarray(delay)
        if d.dtype.kind not in "iu" or (d < 0).any():
            raise ValueError(f"delay must be integers >= 0 (control steps); got {delay!r}")
        return cls(per_run("p", p, (runs, joints)), per_run("i", i, (runs, joints)),
                   np.broadcast_to(d, (runs,)).astype(np.int64))

    def select(self, index) -> "Gains":
        """The gains of runs ``index``."""
        index = np.asarray(index)
        return Gains(self.p[index], self.i[index], self.delay[index])


def gains(feedback, body, joints, runs: int, where: str = "g2p.feedback") -> Gains:
    """The :class:`Gains` of ``runs`` runs of a feedback config (``enabled``, ``p``, ``i``,
    ``delay``) on ``body`` (tracking ``joints``), or :class:`ConfigError` naming the field
    (``where`` its path: ``algo.feedback`` in ``train``)."""
    published = getattr(body, "feedback_gains", None)  # (p, i) per joint, where a body has them
    values = []
    for k, name in enumerate(("p", "i")):
        v = getattr(feedback, name)
        if v is None:
            if published is None:
                raise ConfigError(f"{where}.{name} must be given, {_numbers(len(joints))} (one per joint: "
                                  f"{', '.join(joints)}): body={body.name} has no published gains "
                                  "(body=feedback_leg's are its default)")
            v = published[k]
        v = [float(x) for x in v]
        if len(v) != len(joints):
            raise ConfigError(f"{where}.{name} must be {_numbers(len(joints))}, one per joint of body={body.name} "
                              f"({', '.join(joints)}); got {len(v)}")
        values.append(v)
    return Gains.of(values[0], values[1], int(feedback.delay), runs, len(joints))


def _numbers(n: int) -> str:
    return f"{n} number{'' if n == 1 else 's'}"


class FeedbackLaw:
    """The map's inputs ``[R, 3n]`` at each step of R runs' attempts on ``desired`` angles
    ``[R, T, n]`` (rad), sampled every ``dt`` s, under ``gains`` (the module's law).

    Call :meth:`inputs` for steps 0, 1, ... in order: it keeps each run's sum of errors."""

    def __init__(self, desired: np.ndarray, dt: float, gains: Gains):
        self.desired = np.asarray(desired, dtype=np.float64)
        R, T, n = self.desired.shape
        if gains.p.shape != (R, n):
            raise ValueError(f"gains are of {gains.p.shape[0]} runs of {gains.p.shape[1]} joints; the target "
                             f"of {R} of {n}")
        self.kinematics = targets.kinematics(self.desired, dt)  # [R, T, 3n]: q, qdot, qddot per joint
        self.velocity = self.kinematics[..., 1::3]
        self.dt, self.gains = dt, gains
        self.first = np.maximum(1, gains.delay + 1)  # each run's first step with feedback
        self.errors = np.zeros((R, n))  # each run's sum of errors so far
        self.rows = np.arange(R)

    def inputs(self, i: int, q: np.ndarray) -> np.ndarray:
        """The map's inputs at step ``i``, given ``q`` ``[R, >= i, n]``: the postures after
        steps 0 to i - 1 (later ones are not read)."""
        x = self.kinematics[:, i].copy()
        on = i >= self.first
        if not on.any():
            return x
        g = self.gains
        past = q[self.rows, np.maximum(i - 1 - g.delay, 0)]  # (runs not yet on: any posture, unused)
        e = self.desired[:, i] - past
        self.errors = np.where(on[:, None], self.errors + e, self.errors)
        integral = self.dt * self.errors
        velocity = self.velocity[:, i] + g.p * e + g.i * integral
        acceleration = (self.velocity[:, i] - self.velocity[:, max(i - 1, 0)]) / self.dt
        x[:, 1::3] = np.where(on[:, None], velocity, x[:, 1::3])
        x[:, 2::3] = np.where(on[:, None], acceleration, x[:, 2::3])
        return x


def closed_loop(g2p, target_angles: np.ndarray, stiffness, gains: Gains, desc: str = "closed loop") -> TensorDict:
    """Each run of ``g2p`` (a :class:`~tendon_rl.algos.g2p.core.G2P`) follows its target
    ``[R, T, n]`` (rad) closed loop at its stiffness, from the initial pose.

    Returns ``[R, T]``: what :func:`~tendon_rl.algos.g2p.core.open_loop` records (after each
    step), ``kinematics`` (the map's inputs) and ``command`` (the controls written)."""
    from tendon_rl.envs import make_env

    target_angles = np.asarray(target_angles, dtype=np.float64)
    R, T, n = target_angles.shape
    law = FeedbackLaw(target_angles, g2p.dt, gains)
    env = make_env("babble", stiffness=stiffness, num_envs=R, seed=list(g2p.seeds), **g2p.model_options)
    q = np.zeros((R, T, n))
    out = {k: np.zeros((R, T, *s.shape[1:]), np.float32)
           for k, s in env.observation_spec.items() if k in RECORDED}
    inputs = np.zeros((R, T, law.kinematics.shape[-1]))
    command = np.zeros((R, T, len(g2p.layout.actuators)), np.float32)
    diverged = np.zeros((R, T), bool)
    net = g2p.inverse_map.module
    with torch.no_grad(), single_threaded():
        for i in tqdm(range(T), desc=desc, unit="step", disable=not g2p.progress, leave=False, mininterval=1):
            inputs[:, i] = law.inputs(i, q)
            unit = net(torch.as_tensor(inputs[:, i, None], dtype=torch.float32)).numpy()[:, 0]
            command[:, i] = g2p.controls(unit)
            obs, _, _ = env.advance(command[:, i])
            q[:, i] = obs["joint_pos"]
            for k, v in out.items():
                v[:, i] = obs[k]
            diverged[:, i] = env.diverged
    rec = TensorDict({k: torch.from_numpy(v) for k, v in out.items()}, batch_size=[R, T])
    rec["diverged"] = torch.from_numpy(np.logical_or.accumulate(diverged, axis=1))
    rec["kinematics"] = torch.from_numpy(inputs.astype(np.float32))
    rec["command"] = torch.from_numpy(command)
    return rec
