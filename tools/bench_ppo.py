"""PPO training frames per second of tendon_rl's batched trainer, against baselines
measured in the same run (so that the load of a shared machine falls on both sides):

- ``--runs 45`` (default; 9 stiffness values x 5 seeds, a short prefix of each run):
  against stable-baselines3's PPO with the same hyperparameters on tendon_rl's
  registered gymnasium env, timed one run at a time and with as many processes as
  there are cores, the faster the baseline. Last line ``ratio: X`` (ours / sb3).
- ``--runs 1``: one run against one stable-baselines3 run, in adjacent pairs, the median
  ratio: ``single run vs sb3: X``.
- ``--runs N`` (any N; the study's is 450): against raw ``mujoco.batch`` stepping of the
  same N gantry simulations (their K, the task's 5 physics steps per control step, the
  trainer's threads, random activations), the median of two measurements before the
  training and two after (raw rates vary by a third minutes apart on a shared VM):
  ``physics fraction@N: X`` (ours / raw; 1 would be physics alone), the time per frame of
  collection and update, and ``physics fraction bound@N``: the fraction if all of this
  work (the physics' CPU time on one thread, the rest of the collection, the update) were
  packed onto the machine's cores without a gap, the most any schedule of it can reach. Then the process's
  peak memory, ``peak memory@N: X GB``, and a check that the batch did not change a
  run: the run in the middle trained alone for the same steps, ``run i alone == in the
  batch of N: True``.

Every mode prints ``physics fraction@N`` (45 and 1 too).

    pip install -e '.[bench]'
    python tools/bench_ppo.py [--runs 45] [--steps 2048]
    python tools/bench_ppo.py --runs 1
    python tools/bench_ppo.py --runs 450 --steps 512
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import resource
import time

os.environ.setdefault("MUJOCO_GL", "disable")

STIFFNESS = (0.0, 500.0, 1000.0, 2000.0, 4000.0, 7000.0, 10000.0, 15000.0, 20000.0)


def members(runs: int) -> tuple[list[float], list[int]]:
    """K and seed of each run: the 9 K values in turn, seeds counting up."""
    return [STIFFNESS[i % len(STIFFNESS)] for i in range(runs)], list(range(runs))


GROUPS = None  # the trainer's update groups (--groups; None: its default)


def ours(runs: int, steps: int):
    """Frames per second of the batched trainer on ``runs`` runs of ``steps`` steps, and the
    trainer, with ``ppo.phases``: its seconds collecting and updating."""
    from tendon_rl.algos.ppo import PPO, PPOConfig

    ks, seeds = members(runs)
    ppo = PPO(PPOConfig(total_steps=steps), ks, seeds, groups=GROUPS)
    ppo.phases = {"collect": 0.0, "update": 0.0}

    def log(update, logs):
        for k in ppo.phases:
            ppo.phases[k] += logs[f"time/{k}"]

    t = time.perf_counter()
    ppo.train(progress=False, log=log)
    return runs * ppo.updates * ppo.cfg.rollout / (time.perf_counter() - t), ppo


def raw(runs: int, control_steps: int, nthread: int | None = None) -> float:
    """Frames (control steps) per second of raw mujoco.batch stepping of the trainer's
    simulations: the gantry at each run's K, 5 physics steps per frame, the same threads
    (or ``nthread``)."""
    import numpy as np
    from mujoco import batch as mjbatch

    from tendon_rl.envs import make_env, make_model
    from tendon_rl.envs.tasks import get_task

    env = make_env("locomotion", stiffness=members(runs)[0], num_envs=runs, seed=0)  # its K, its threads
    task = get_task("locomotion")
    sim = mjbatch.Batch(make_model(task.variant, 0.0), runs, nthread=nthread or env.sim.nthread, persistent=True)
    sim.expand("tendon_stiffness")[:, :3] = env.tendon_stiffness
    sim.state[:] = env.sim.state  # the episodes' noised starts
    ctrl = sim.bind("ctrl")
    rng = np.random.default_rng(0)
    controls = rng.random((control_steps, runs, 3))
    t = time.perf_counter()
    for c in controls:
        ctrl[:] = c
        sim.step(nstep=task.n_sub_steps)
    return runs * control_steps / (time.perf_counter() - t)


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


def physics_fraction(runs: int, steps: int) -> tuple[float, object]:
    """Ours over raw stepping: the median of raw measured twice before and twice after ours
    (raw rates of the same simulations vary by a third minutes apart on a shared VM)."""
    import statistics

    control_steps = max(64, min(steps, 256))
    before = [raw(runs, control_steps) for _ in range(2)]
    fps, ppo = ours(runs, steps)
    after, one = [], []
    for _ in range(2):  # alternating, so that both thread counts see the same moments
        after.append(raw(runs, control_steps))
        one.append(raw(runs, control_steps, nthread=1))
    base = statistics.median(before + after)
    print(f"tendon_rl batched: {fps:8.0f} frames/s; raw mujoco.batch: {base:8.0f} frames/s "
          f"(median of {', '.join(f'{r:.0f}' for r in before + after)})")
    print(f"physics fraction@{runs}: {fps / base:.3f}")
    # Where the time goes, per frame, and the most this machine's cores could give with this
    # work: the physics' CPU time (stepping on one thread), the collection's own time beyond
    # the physics and the update's, all packed onto the cores without a gap. The groups'
    # times are each group's thread's, per frame of its runs.
    frames = runs * ppo.updates * ppo.cfg.rollout
    collect, update = (ppo.phases[k] / frames * len(ppo.learners) * 1e6 for k in ("collect", "update"))
    physics, physics_cpu = 1e6 / base, 1e6 / statistics.median(one)  # wall on the trainer's threads; CPU on one
    threads = [e.base_env.sim.nthread for e in ppo.envs]
    # A group's collection steps its simulations on its own threads: one, when the groups share the cores.
    own = physics if len(threads) == 1 else physics_cpu / threads[0]
    cores = os.cpu_count() or 1
    packed = (physics_cpu + max(collect - own, 0.0) + update) / cores
    print(f"update groups (threads)@{runs}: {len(ppo.learners)}, each collecting on {threads[0]} MuJoCo thread(s)")
    print(f"per frame@{runs}: collect {collect:.1f} us (physics {own:.1f} us on {threads[0]} thread(s); all of it "
          f"{physics_cpu:.1f} us of CPU), update {update:.1f} us"
          + (", each group's thread" if len(threads) > 1 else ""))
    print(f"physics fraction bound@{runs} ({cores} cores, all work packed): {physics / max(packed, physics):.3f}")
    return fps, ppo


def same_alone(ppo, steps: int) -> None:
    """The run in the middle of the batch, trained alone: the same parameters and returns, bit for bit."""
    import torch

    from tendon_rl.algos.ppo import PPO, PPOConfig

    i = ppo.runs // 2
    ks, seeds = members(ppo.runs)
    alone = PPO(PPOConfig(total_steps=steps), [ks[i]], [seeds[i]])
    returns = alone.train(progress=False)
    same = returns[0] == ppo.episodes.returns[i] and all(torch.equal(p[i], q[0])
                                                         for p, q in zip(ppo.run_parameters(), alone.run_parameters()))
    print(f"run {i} alone == in the batch of {ppo.runs}: {same}")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--runs", type=int, default=45, help="runs trained at once (45: against sb3 in parallel too)")
    p.add_argument("--steps", type=int, default=2048, help="steps of each run's prefix (a multiple of 256)")
    p.add_argument("--sb3-runs", type=int, default=2, help="stable-baselines3 runs timed per mode")
    p.add_argument("--groups", type=int, default=None, help="the trainer's update groups (default: its own choice)")
    args = p.parse_args()
    global GROUPS
    GROUPS = args.groups
    cpus = os.cpu_count() or 1
    load = os.getloadavg()[0]
    print(f"PPO, {args.runs} runs, {args.steps} steps each, {cpus} CPUs, load average {load:.2f}")
    if args.runs == 1:
        pairs = []
        for i in range(args.sb3_runs):
            fps, _ = ours(1, args.steps)
            sb3 = sb3_run((STIFFNESS[0], 0, args.steps))
            pairs.append((fps, sb3))
            print(f"pair {i}: tendon_rl {fps:8.0f} frames/s, stable-baselines3 {sb3:8.0f} frames/s")
        ratios = sorted(a / b for a, b in pairs)
        physics_fraction(1, args.steps)
        print(f"single run vs sb3: {ratios[len(ratios) // 2]:.2f}")
        return
    ours_fps, ppo = physics_fraction(args.runs, args.steps)
    print(f"peak memory@{args.runs}: {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20:.2f} GB")
    if args.runs != 45:
        same_alone(ppo, args.steps)
        return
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
