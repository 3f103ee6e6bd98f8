"""Motor babbling: independent piecewise-constant random activations of the muscles.

Each muscle starts at 0; at every sample, with probability ``p_jump`` (0.01: a level
lasts 1 s on average at 100 Hz) it jumps to a new level drawn from U(0, 1). A body's
actuators other than the leg's muscles babble the same way within their control range
(``ranges``), each starting at 0 clipped into its range.
"""

from __future__ import annotations

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModuleBase

from tendon_rl import seeding
from tendon_rl.algos.configs import P_JUMP

MUSCLES = 3
CHUNK = 1000  # babbling samples per simulation in one collected batch (at most)


def babbling_signal(rng: np.random.Generator, n_samples: int, p_jump: float = P_JUMP,
                    ranges=None) -> np.ndarray:
    """``[n_samples, 3]`` activations in [0, 1) from the generator ``rng``, or
    ``[n_samples, m]`` controls within ``ranges`` (``[m, 2]``, each actuator's ctrlrange)."""
    m = MUSCLES if ranges is None else len(ranges)
    jumps = rng.random((n_samples, m)) < p_jump
    levels = rng.random((n_samples, m))
    if ranges is not None:
        r = np.asarray(ranges, dtype=np.float64)
        levels = r[:, 0] + (r[:, 1] - r[:, 0]) * levels
    # Index of the latest jump at or before each sample (-1 before the first).
    last = np.maximum.accumulate(np.where(jumps, np.arange(n_samples)[:, None], -1), axis=0)
    held = np.take_along_axis(levels, np.maximum(last, 0), axis=0)
    start = 0.0 if ranges is None else np.clip(0.0, r[:, 0], r[:, 1])
    return np.where(last >= 0, held, start)


class ReplayPolicy(TensorDictModuleBase):
    """Plays fixed activation sequences ``[N, T, 3]`` open-loop: simulation i gets
    ``activations[i, step_count]`` (the last sample once past the end).

    It reads ``step_count`` (TorchRL's ``StepCounter`` transform), so it is a pure
    function of the environment's state: extra calls (a collector probing the policy)
    change nothing.
    """

    in_keys = ["step_count"]
    out_keys = ["action"]

    def __init__(self, activations: np.ndarray):
        super().__init__()
        self.activations = torch.as_tensor(np.asarray(activations), dtype=torch.float32)

    def forward(self, td: TensorDictBase) -> TensorDictBase:
        t = td.get("step_count").reshape(-1).clamp(max=self.activations.shape[1] - 1)
        td.set("action", self.activations[torch.arange(len(t)), t])
        return td


def babbling_policy(num_envs: int, horizon: int, seed, p_jump: float = P_JUMP, ranges=None) -> ReplayPolicy:
    """Each of ``num_envs`` simulations babbles its own ``horizon``-sample signal, drawn
    from its stream (``seed``: one integer, or one per simulation, as in
    :func:`tendon_rl.seeding.generators`), replayed from the start of every episode
    (``ranges``: the actuators' control ranges of a body other than the leg)."""
    rngs = seeding.generators(seed, num_envs, seeding.BABBLING)
    return ReplayPolicy(np.stack([babbling_signal(r, horizon, p_jump, ranges) for r in rngs]))


class BabblingCollector:
    """Motor babbling of many runs in one batched simulation, as (kinematics, activation) pairs.

    A TorchRL ``Collector`` drives :func:`babbling_policy` on the batched ``babble`` env
    (the ``air`` body), one simulation per run; stiffness and seed are per run, so runs
    at different K with the same seed babble the same activations (paired runs).
    Iterating yields one TensorDict ``[runs, samples - discard]``, the babbling session:
    ``kinematics`` (finite differences of the angle trace, see
    :func:`tendon_rl.targets.kinematics`), ``activation`` (applied during the step that
    led to that posture), ``joint_pos`` and ``diverged`` (per sample: the simulation had
    diverged by then; ``data["diverged"].any(-1)`` flags the runs).

        data = next(iter(BabblingCollector(stiffness=[0, 7000], seeds=[0, 0])))
    """

    def __init__(self, stiffness, seeds, samples: int = 18000, discard: int = 200, p_jump: float = P_JUMP,
                 progress: bool = True, **model_options):
        from torchrl.collectors import Collector
        from torchrl.envs import StepCounter, TransformedEnv

        from tendon_rl.envs import make_env

        self.runs = len(seeds)
        if discard >= samples:
            raise ValueError(f"discard must be < samples; got discard={discard}, samples={samples}")
        self.samples, self.discard, self.progress = samples, discard, progress
        env = make_env("babble", stiffness=stiffness, num_envs=self.runs, seed=list(seeds), **model_options)
        self.dt = env.control_dt
        # Chunks that divide the session, so each session is exactly `samples` long.
        self.chunk = max(d for d in range(1, min(CHUNK, samples) + 1) if samples % d == 0)
        ranges = env.layout.ctrlrange if env.layout.body.scales_controls else None
        self.policy = babbling_policy(self.runs, horizon=samples, seed=list(seeds), p_jump=p_jump, ranges=ranges)
        self.collector = Collector(TransformedEnv(env, StepCounter()), self.policy,
                                   frames_per_batch=self.runs * self.chunk,
                                   total_frames=self.runs * samples,
                                   auto_register_policy_transforms=False)

    def __iter__(self):
        from tqdm import tqdm

        from tendon_rl.targets import kinematics

        batches = iter(self.collector)
        q, a, div = [], [], []
        for _ in tqdm(range(self.samples // self.chunk), desc="babbling", unit="chunk",
                      disable=not self.progress, leave=False):
            b = next(batches)
            q.append(b["next", "joint_pos"].numpy())
            a.append(b["action"].numpy())
            div.append(b["next", "diverged"][..., 0].numpy())
        q, a = np.concatenate(q, axis=1), np.concatenate(a, axis=1)
        # A run that diverged once stays flagged: its later babbling is another episode.
        div = np.logical_or.accumulate(np.concatenate(div, axis=1), axis=1)
        k = kinematics(q, self.dt)[:, self.discard:]
        yield TensorDict(
            {"kinematics": torch.as_tensor(k, dtype=torch.float32),
             "activation": torch.as_tensor(a[:, self.discard:], dtype=torch.float32),
             "joint_pos": torch.as_tensor(q[:, self.discard:], dtype=torch.float32),
             "diverged": torch.as_tensor(div[:, self.discard:])},
            batch_size=[self.runs, self.samples - self.discard],
        )

    def shutdown(self):
        self.collector.shutdown()
