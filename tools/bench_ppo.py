"""Aggregate PPO training frames per second for 45 independent runs (9 stiffness values
x 5 seeds, a short prefix of each run): tendon_rl's batched trainer against
stable-baselines3's PPO with the same hyperparameters on tendon_rl's registered
gymnasium env, measured in the same run.

stable-baselines3 trains one run per process; it is timed one run at a time and with
as many processes as there are cores, and the faster is the baseline. The last line
is ``ratio: X`` (tendon_rl frames/s / stable-baselines3 frames/s).

    pip install -e '.[bench]'
    python tools/bench_ppo.py [--steps 2048]
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import time

os.environ.setdefault("MUJOCO_GL", "disable")

STIFFNESS = (0.0, 500.0, 1000.0, 2000.0, 4000.0, 7000.0, 10000.0, 15000.0, 20000.0)
SEEDS = 5


def ours(steps: int) -> float:
    from tendon_rl.algos.ppo import PPO, PPOConfig

    members = [(k, s) for k in STIFFNESS for s in range(SEEDS)]
    ppo = PPO(PPOConfig(total_steps=steps), [k for k, _ in members], [s for _, s in members])
    t = time.perf_counter()
    ppo.train(progress=False)
    return len(members) * ppo.updates * ppo.cfg.rollout / (time.perf_counter() - t)


def sb3_run(args) -> float:
    """Frames per second of one stable-baselines3 PPO run with the published hyperparameters."""
    stiffness, seed, steps = args
    import gymnasium as gym
    import torch
    from gymnasium.wrappers import FilterObservation, FlattenObservation
    from stable_baselines3 import PPO

    import tendon_rl  # noqa: F401  (registers the gymnasium ids)

    torch.set_num_threads(1)
    env = FlattenObservation(FilterObservation(
        gym.make("tendon_rl/TendonLegLocomotion-v0", stiffness=stiffness),
        ["chassis_pos", "joint_pos", "chassis_vel", "joint_vel"]))
    model = PPO("MlpPolicy", env, n_steps=256, batch_size=64, n_epochs=4, learning_rate=lambda f: 1e-3 * f,
                clip_range=lambda f: 0.2 * f, ent_coef=0.01, gamma=0.99, gae_lambda=0.95, vf_coef=0.5,
                max_grad_norm=0.5, policy_kwargs=dict(net_arch=[64, 64], activation_fn=torch.nn.Tanh,
                                                      log_std_init=0.0, optimizer_kwargs={"eps": 1e-5}),
                seed=seed, device="cpu", verbose=0)
    t = time.perf_counter()
    model.learn(total_timesteps=steps)
    return steps / (time.perf_counter() - t)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--steps", type=int, default=2048, help="steps of each run's prefix (a multiple of 256)")
    p.add_argument("--sb3-runs", type=int, default=2, help="stable-baselines3 runs timed per mode")
    args = p.parse_args()
    cpus = os.cpu_count() or 1
    print(f"PPO, 45 runs (9 K x 5 seeds), {args.steps} steps each, {cpus} CPUs")
    ours_fps = ours(args.steps)
    print(f"tendon_rl batched: {ours_fps:8.0f} frames/s (all 45 runs in one process)")
    jobs = [(STIFFNESS[i % len(STIFFNESS)], i, args.steps) for i in range(args.sb3_runs)]
    alone = sum(sb3_run(j) for j in jobs) / len(jobs)
    print(f"stable-baselines3, one run at a time: {alone:8.0f} frames/s")
    with mp.get_context("spawn").Pool(cpus) as pool:
        # Each process times its own training (start-up excluded); they run at once, so
        # the aggregate is their sum (generous to the baseline).
        parallel = sum(pool.map(sb3_run, [(STIFFNESS[i % len(STIFFNESS)], i, args.steps) for i in range(cpus)]))
    print(f"stable-baselines3, {cpus} processes at once: {parallel:8.0f} frames/s (sum of each one's rate)")
    best = max(alone, parallel)
    print(f"ratio: {ours_fps / best:.2f}")


if __name__ == "__main__":
    main()
