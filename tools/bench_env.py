"""Env steps per second of tendon_rl's batched TorchRL env against raw mujoco.batch.

For N simulations in {1, 64, 256} at the published 100 Hz control (the ``babble``
task on the ``air`` body, K = 5000 N/m), random activations every step:

- env: ``make_env(...).rollout(T)`` with TorchRL's random policy (the whole TorchRL
  path: specs, TensorDicts, done handling, stacking the trajectory);
- raw: ``mujoco.batch.Batch`` of the same model and size, stepped in a Python loop
  with numpy random controls, nothing else.

Both run in this process, in adjacent pairs, several times; each pair gives a ratio
env / raw, and the median ratio is reported (these machines are noisy: a pair shares
whatever load the machine had then). Prints one line per N.

Then the gymnasium vector env at N = 64, the same way in pairs: ``gymnasium.make_vec``
with ``vectorization_mode="vector_entry_point"`` (tendon_rl.envs.vector: one
``mujoco.batch``) against ``vectorization_mode="sync"`` (gymnasium's SyncVectorEnv of 64
single envs), each stepped with the same random activations; prints
``vector/sync@64: X`` (the target is >= 3); then, at N = 256 in adjacent measurements,
raw stepping as the env steps (one MjData per simulation and the velocity stage after
each step, which current tendon observations need) against plain raw stepping,
``current/raw@256: X``, the most the env can reach; where a step goes (``per step@256``:
that physics; TorchRL's own step and rollout path, timed as the rollout of an env with
the same specs whose step does nothing; tendon_rl's own work, timed as the env's rollout
with MuJoCo's step skipped; and the rest: the physics and the Python work each slower
interleaved than alone); ``ratio bound@256``: the ratio if tendon_rl's own work and the
rest cost nothing; and, last, ``ratio@256: X``.

With ``--bodies``, instead: for each body (leg, myoelbow, motorfinger, myofinger) at
N = 64, the env's control steps per second (its 0.01 s control step: 1 physics step of
the leg, 5 of myo-sim's 0.002 s models) against raw ``mujoco.batch`` stepping the same
model the same number of physics steps per control step, in adjacent pairs; one line per
body: ``<body>: env X control steps/s, raw Y, ratio env/raw Z``.

    python tools/bench_env.py [--repeats 5] [--samples 40000] [--gymnasium-only | --bodies]
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("MUJOCO_GL", "disable")

import gymnasium  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402
from mujoco import batch as mjbatch  # noqa: E402

from tendon_rl.envs import make_env, make_model  # noqa: E402
from tendon_rl.envs.gym import ENV_IDS  # noqa: E402

TASK, VARIANT, K = "babble", "air", 5000.0
GYM_ID = next(i for i, t in ENV_IDS.items() if t == TASK)


class _NoPhysics:
    """A ``mujoco.batch.Batch`` whose ``step`` does nothing (everything else is the batch's)."""

    def __init__(self, sim):
        self._sim = sim

    def __getattr__(self, name):
        return getattr(self._sim, name)

    def step(self, *args, **kwargs):
        pass


def env_rate(n: int, steps: int, physics: bool = True) -> float:
    """``rollout`` steps per second of the env; without ``physics``, its rollout with MuJoCo's
    step skipped (the same states each step): TorchRL's path and tendon_rl's own work."""
    env = make_env(TASK, stiffness=K, num_envs=n, seed=0)
    if not physics:
        env.sim = _NoPhysics(env.sim)
    env.rollout(10, break_when_any_done=False)
    t = time.perf_counter()
    env.rollout(steps, break_when_any_done=False)
    return n * steps / (time.perf_counter() - t)


def torchrl_path_rate(n: int, steps: int) -> float:
    """Steps per second of ``rollout`` of a TorchRL env with the env's specs, batch size and
    random action whose step does nothing (it hands back the entries of one real step):
    TorchRL's own per-step path (step, done handling, ``step_mdp``, stacking), the most an
    env can do through ``rollout`` with no physics at all."""
    from tensordict import TensorDict
    from torchrl.envs import EnvBase

    env = make_env(TASK, stiffness=K, num_envs=n, seed=0)
    first = env.reset()
    after = env.step(env.rand_action(first.clone()))["next"]
    entries = {k: after[k] for k in after.keys()}
    start = {k: first[k] for k in first.keys()}

    class Null(EnvBase):
        def __init__(self):
            super().__init__(device=env.device, batch_size=env.batch_size)
            self.observation_spec, self.action_spec = env.observation_spec.clone(), env.action_spec.clone()
            self.reward_spec, self.done_spec = env.reward_spec.clone(), env.done_spec.clone()

        def _step(self, td):
            return TensorDict._new_unsafe(dict(entries), batch_size=self.batch_size, device=self.device)

        def _reset(self, td=None, **kwargs):
            return TensorDict._new_unsafe(dict(start), batch_size=self.batch_size, device=self.device)

        def _set_seed(self, seed):
            return seed

        def rand_action(self, td=None):  # the env's own (a uniform draw, without a TensorDict first)
            return env.rand_action(td)

    null = Null()
    null.rollout(10, break_when_any_done=False)
    t = time.perf_counter()
    null.rollout(steps, break_when_any_done=False)
    return n * steps / (time.perf_counter() - t)


def raw_rate(n: int, steps: int, nthread: int, current: bool = False) -> float:
    """Raw stepping; ``current``: as the env steps (one MjData per simulation, and the
    velocity stage after each step, so that tendon lengths and forces are the new state's)."""
    sim = mjbatch.Batch(make_model(VARIANT, K), n, nthread=nthread, persistent=current)
    stage = mujoco.mjtStage.mjSTAGE_VEL.value if current else mujoco.mjtStage.mjSTAGE_NONE.value
    ctrl = sim.bind("ctrl")
    rng = np.random.default_rng(0)
    for _ in range(10):
        ctrl[:] = rng.random((n, 3))
        sim.step(stage=stage)
    t = time.perf_counter()
    for _ in range(steps):
        ctrl[:] = rng.random((n, 3))
        sim.step(stage=stage)
    return n * steps / (time.perf_counter() - t)


def body_rates(body: str, n: int, steps: int, nthread: int) -> tuple[float, float]:
    """(env, raw) control steps per second of ``body``'s babble task, N simulations."""
    env = make_env(TASK, stiffness=K if body == "leg" else 500.0, num_envs=n, seed=0, body=body)
    env.rollout(10, break_when_any_done=False)
    t = time.perf_counter()
    env.rollout(steps, break_when_any_done=False)
    rate_env = n * steps / (time.perf_counter() - t)
    sim = mjbatch.Batch(env.model, n, nthread=nthread)
    ctrl, (lo, hi) = sim.bind("ctrl"), env.layout.ctrlrange.T
    rng, skip = np.random.default_rng(0), env.task.n_sub_steps
    t = time.perf_counter()
    for _ in range(steps):
        ctrl[:] = lo + (hi - lo) * rng.random((n, len(lo)))
        sim.step(nstep=skip)
    return rate_env, n * steps / (time.perf_counter() - t)


def gym_vector_rate(mode: str, n: int, steps: int) -> float:
    envs = gymnasium.make_vec(GYM_ID, num_envs=n, vectorization_mode=mode, stiffness=K)
    envs.reset(seed=0)
    actions = np.random.default_rng(0).random((steps + 10, n, 3), dtype=np.float32)
    for a in actions[:10]:
        envs.step(a)
    t = time.perf_counter()
    for a in actions[10:]:
        envs.step(a)
    rate = n * steps / (time.perf_counter() - t)
    envs.close()
    return rate


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--samples", type=int, default=40000, help="simulation steps per measurement and N")
    p.add_argument("--gymnasium-only", action="store_true", help="only the vector env against sync")
    p.add_argument("--bodies", action="store_true", help="env and raw steps/s of every body at N = 64")
    args = p.parse_args()
    torch.set_num_threads(1)
    cpus = os.cpu_count() or 1
    if args.bodies:
        n = 64
        steps = max(100, args.samples // n)
        print(f"tendon_rl env vs raw mujoco.batch per body: babble, N={n}, 0.01 s control steps, {cpus} CPUs, "
              f"median of {args.repeats} pairs")
        for body in ("leg", "myoelbow", "motorfinger", "myofinger"):
            pairs = np.array([body_rates(body, n, steps, min(n, cpus)) for _ in range(args.repeats)])
            env, raw = np.median(pairs, axis=0)
            print(f"{body}: env {env:.0f} control steps/s, raw {raw:.0f}, ratio env/raw "
                  f"{np.median(pairs[:, 0] / pairs[:, 1]):.3f}")
        return
    print(f"tendon_rl env vs raw mujoco.batch: task={TASK}, K={K:g}, 100 Hz, {cpus} CPUs, median of {args.repeats} pairs")
    ratio = {}
    for n in () if args.gymnasium_only else (1, 64, 256):
        steps = max(100, args.samples // n)
        pairs = np.array([(env_rate(n, steps), raw_rate(n, steps, nthread=min(n, cpus)))
                          for _ in range(args.repeats)])
        env, raw = np.median(pairs, axis=0)
        ratio[n] = float(np.median(pairs[:, 0] / pairs[:, 1]))
        print(f"N={n:4d}  env {env:10.0f} steps/s   raw {raw:10.0f} steps/s   "
              f"ratio {ratio[n]:.3f} (pairs {pairs[:, 0].min() / pairs[:, 1].max():.2f}..{pairs[:, 0].max() / pairs[:, 1].min():.2f})")
    n = 64
    steps = max(100, args.samples // n)
    pairs = np.array([(gym_vector_rate("vector_entry_point", n, steps), gym_vector_rate("sync", n, steps))
                      for _ in range(args.repeats)])
    fast, sync = np.median(pairs, axis=0)
    print(f"gymnasium N={n}: vector_entry_point {fast:10.0f} steps/s   sync {sync:10.0f} steps/s   "
          f"(pairs {pairs[:, 0].min() / pairs[:, 1].max():.2f}..{pairs[:, 0].max() / pairs[:, 1].min():.2f})")
    print(f"vector/sync@{n}: {np.median(pairs[:, 0] / pairs[:, 1]):.3f}")
    if ratio:
        # Where a step of 256 goes, in adjacent measurements: the physics with current
        # observations (the env's persistent data and velocity stage), TorchRL's own path
        # (a rollout of an env that does nothing), tendon_rl's own work (the env's rollout with
        # MuJoCo's step skipped, less TorchRL's path) and the rest.
        n, steps = 256, max(100, args.samples // 256)
        rows = np.array([(env_rate(n, steps), raw_rate(n, steps, min(n, cpus), current=True),
                          raw_rate(n, steps, min(n, cpus)), torchrl_path_rate(n, steps),
                          env_rate(n, steps, physics=False)) for _ in range(args.repeats)])
        env, current, raw, path, unsimulated = (n / np.median(rows, axis=0) * 1e6)  # us per step of all 256
        print(f"current/raw@256: {np.median(rows[:, 1] / rows[:, 2]):.3f} (raw stepping with the env's "
              f"persistent data and velocity stage: the most ratio@256 can be)")
        print(f"per step@256: env {env:.0f} us = physics with current observations {current:.0f} us + TorchRL's "
              f"step and rollout path {path:.0f} us (an env doing nothing) + tendon_rl's own work "
              f"{unsimulated - path:.0f} us (the env with MuJoCo's step skipped, less TorchRL's path) + the rest, "
              f"{env - current - unsimulated:.0f} us (physics and Python each slower interleaved than alone: caches "
              f"refilled, threads woken); "
              f"raw stepping {raw:.0f} us")
        print(f"ratio bound@256 (the physics with current observations and TorchRL's path alone): "
              f"{np.median((1 / rows[:, 2]) / (1 / rows[:, 1] + 1 / rows[:, 3])):.3f}")
        print(f"ratio@256: {ratio[256]:.3f}")


if __name__ == "__main__":
    main()
