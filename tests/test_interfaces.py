"""The leg's interfaces, on real MuJoCo: gymnasium, dm_env, TorchRL's DMControlWrapper,
and the same physics whichever of dm_control, gymnasium and the batched env steps it.

Episodes here are short (a few hundred steps) except where a test is about the end
of an episode (the 1000-step locomotion and 3000-step cyclical episodes).
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import gymnasium
import numpy as np
import pytest
import torch
from absl.testing import absltest
from dm_env import test_utils
from gymnasium.utils.env_checker import check_env

import tendon_rl
from tendon_rl import targets
from tendon_rl.envs import domain, make_env
from tendon_rl.envs import gym as leg_gym
from tendon_rl.envs.tasks import TASKS

GYM_IDS = {
    "babble": "tendon_rl/TendonLegBabble-v0",
    "cyclical": "tendon_rl/TendonLegCyclical-v0",
    "p2p": "tendon_rl/TendonLegP2P-v0",
    "walk": "tendon_rl/TendonLegWalk-v0",
    "locomotion": "tendon_rl/TendonLegLocomotion-v0",
}

# The observation entries of each task, as the dm_control domain names them.
LEG_KEYS = ["joint_pos", "joint_vel", "tendon_length", "tendon_force", "activation",
            "muscle_force", "spring_force", "elastic_energy"]
OBS_KEYS = {
    "babble": LEG_KEYS,
    "cyclical": LEG_KEYS + ["target"],
    "p2p": LEG_KEYS + ["target"],
    "walk": LEG_KEYS + ["chassis_pos", "chassis_vel"],
    "locomotion": LEG_KEYS + ["chassis_pos", "chassis_vel"],
}


def _actions(n: int, seed: int = 0) -> np.ndarray:
    """``n`` random activations, float32 (what every interface is fed)."""
    return np.random.default_rng(seed).uniform(0.0, 1.0, size=(n, 3)).astype(np.float32)


# gymnasium ------------------------------------------------------------------------

def test_import_registers_every_task_cheaply():
    assert tendon_rl.__file__ is not None  # the package itself, not a namespace without __init__
    assert set(leg_gym.ENV_IDS.values()) == set(TASKS)
    assert set(GYM_IDS.values()) == set(leg_gym.ENV_IDS)
    for task, env_id in GYM_IDS.items():
        spec = gymnasium.spec(env_id)
        assert spec.entry_point == "tendon_rl.envs.gym:TendonLegGymEnv"
        assert spec.kwargs == {"task": task}
        assert spec.max_episode_steps is None  # the dm_control env ends episodes itself
    # A fresh interpreter: registering imports neither the physics nor torch.
    code = ("import sys, gymnasium, tendon_rl; "
            "assert 'tendon_rl/TendonLegLocomotion-v0' in gymnasium.registry; "
            "print(sorted(m for m in ('torch', 'torchrl', 'mujoco', 'dm_control') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         cwd=Path(__file__).resolve().parents[1])
    assert out.stdout.strip() == "[]", out.stdout + out.stderr


def test_register_is_idempotent():
    import warnings

    before = dict(gymnasium.registry)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # gymnasium warns when an id is overridden
        leg_gym.register()
        leg_gym.register()
    assert {k: v for k, v in gymnasium.registry.items() if k.startswith("tendon_rl/")} == \
        {k: v for k, v in before.items() if k.startswith("tendon_rl/")}


@pytest.mark.filterwarnings("ignore:.*Box observation space (minimum|maximum) value is")
@pytest.mark.parametrize("task", list(GYM_IDS))
def test_gym_check_env(task):
    env = gymnasium.make(GYM_IDS[task], stiffness=5000)
    assert not any(isinstance(w, gymnasium.wrappers.TimeLimit) for w in _wrappers(env))
    # Rendering needs a GL backend; the tests run with MUJOCO_GL=disable.
    check_env(env.unwrapped, skip_render_check=True)
    space = env.observation_space
    # Divergence is not an observation (info["diverged"]): every entry is a float32 Box.
    assert list(space.spaces) == OBS_KEYS[task]
    for k in OBS_KEYS[task]:
        assert isinstance(space[k], gymnasium.spaces.Box) and space[k].dtype == np.float32
    assert env.action_space == gymnasium.spaces.Box(0.0, 1.0, (3,), np.float32)
    obs, info = env.reset(seed=0)
    assert info == {"diverged": False}
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    assert obs in space and isinstance(reward, float)
    assert (terminated, truncated, info) == (False, False, {"diverged": False, "action_clipped": False})
    # Outside the muscles' range: clipped by MuJoCo (Box convention), and said so.
    assert env.step(np.array([1.5, 0.5, -0.1], dtype=np.float32))[4]["action_clipped"] is True
    env.close()


def _wrappers(env):
    while isinstance(env, gymnasium.Wrapper):
        yield env
        env = env.env


def test_gym_make_with_module_prefix():
    env = gymnasium.make("tendon_rl:tendon_rl/TendonLegLocomotion-v0", stiffness=2000)
    assert env.unwrapped.task_name == "locomotion"
    np.testing.assert_array_equal(env.unwrapped.physics.stiffness, 2000.0)
    assert env.unwrapped.metadata["render_fps"] == 20  # 5 physics steps of 10 ms
    obs, _ = env.reset(seed=0)
    assert obs in env.observation_space


def test_gym_same_seed_same_observations():
    env = gymnasium.make(GYM_IDS["locomotion"], stiffness=5000)
    a = _actions(20)

    def run(seed):
        obs, _ = env.reset(seed=seed)
        traj = [obs]
        for action in a:
            traj.append(env.step(action)[0])
        return traj

    first, again, other = run(3), run(3), run(4)
    for o1, o2 in zip(first, again):
        for k in o1:
            np.testing.assert_array_equal(o1[k], o2[k])
    # locomotion resets with noise: another seed starts elsewhere.
    assert not np.array_equal(first[0]["joint_pos"], other[0]["joint_pos"])
    # reset() without a seed goes on with the stream the last seed started.
    env.reset(seed=3)
    o_a = env.reset()[0]
    env.reset(seed=3)
    o_b = env.reset()[0]
    np.testing.assert_array_equal(o_a["joint_pos"], o_b["joint_pos"])
    assert not np.array_equal(o_a["joint_pos"], first[0]["joint_pos"])


def test_gym_seed_is_the_dm_control_random_seed():
    """reset(seed=s) starts the episode domain.load(task, random=s) starts."""
    for task in ("locomotion", "p2p"):
        env = gymnasium.make(GYM_IDS[task], stiffness=5000)
        obs, _ = env.reset(seed=7)
        ref = domain.load(task, stiffness=5000, random=7).reset().observation
        for k in OBS_KEYS[task]:
            np.testing.assert_array_equal(obs[k], ref[k].astype(np.float32))


def test_gym_p2p_targets_differ_between_seeds():
    env = gymnasium.make(GYM_IDS["p2p"], stiffness=0)
    hold = TASKS["p2p"].time_limit // 10

    def targets_of(seed):
        env.reset(seed=seed)
        return env.unwrapped.dm_env.task._target.copy()  # [time_limit, 2]

    t0, t0_again, t1 = targets_of(0), targets_of(0), targets_of(1)
    assert t0.shape == (TASKS["p2p"].time_limit, 2)
    np.testing.assert_array_equal(t0, t0_again)
    levels0, levels1 = t0[::hold], t1[::hold]
    assert np.all(levels0 != levels1)  # every posture differs
    # The observation shows it too: the first posture is the target at reset.
    o0 = env.reset(seed=0)[0]["target"]
    o1 = env.reset(seed=1)[0]["target"]
    np.testing.assert_array_equal(o0, levels0[0].astype(np.float32))
    assert not np.array_equal(o0, o1)


def test_gym_nan_action_raises():
    env = gymnasium.make(GYM_IDS["cyclical"], stiffness=7000)
    env.reset(seed=0)
    before = env.unwrapped.physics.data.qpos.copy()
    for bad in ([np.nan, 0.5, 0.5], [0.5, np.inf, 0.5]):
        with pytest.raises(ValueError, match="NaN"):
            env.step(np.array(bad, dtype=np.float32))
    # The rejected actions left the simulation where it was, and it steps on.
    np.testing.assert_array_equal(env.unwrapped.physics.data.qpos, before)
    obs, reward, terminated, truncated, _ = env.step(np.full(3, 0.5, np.float32))
    assert np.isfinite(reward) and not terminated and not truncated


def test_gym_truncated_exactly_at_time_limit():
    limit = TASKS["locomotion"].time_limit
    assert limit == 1000
    env = gymnasium.make(GYM_IDS["locomotion"], stiffness=5000)
    env.reset(seed=0)
    a = _actions(limit, seed=1)
    for i in range(limit - 1):
        _, _, terminated, truncated, info = env.step(a[i])
        assert not terminated and not truncated, f"episode ended at step {i + 1} of {limit}"
    _, _, terminated, truncated, info = env.step(a[-1])
    assert truncated and not terminated and not info["diverged"]
    # The episode is over: stepping again without a reset is an error, not a new episode.
    with pytest.raises(gymnasium.error.ResetNeeded):
        env.unwrapped.step(a[0])
    env.reset()
    assert env.step(a[0])[3] is False


def test_gym_divergence_terminates():
    # K = 1e6 with Euler folds the leg past pi at the first step (see tasks.LEG_ANGLE_LIMIT).
    env = gymnasium.make(GYM_IDS["babble"], stiffness=1e6)
    env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(np.full(3, 0.5, np.float32))
    assert terminated and not truncated and info == {"diverged": True, "action_clipped": False}
    assert reward == 0.0 and "diverged" not in obs and env.unwrapped.physics.diverged
    assert obs in env.observation_space


# dm_env ---------------------------------------------------------------------------

class _LegConformance(test_utils.EnvironmentTestMixin):
    task = ""
    stiffness = 0.0
    # steps per rollout in test_longer_action_sequence: past the end of an episode,
    # so that the LAST -> FIRST contract is checked.
    n_actions = 0

    def make_object_under_test(self):
        return domain.load(self.task, stiffness=self.stiffness, random=0)

    def make_action_sequence(self):
        spec = self.environment.action_spec()
        for a in np.random.default_rng(0).uniform(spec.minimum, spec.maximum, size=(self.n_actions, 3)):
            yield a

    def test_episode_length_and_spec(self):
        env = self.environment
        # the declared spec, before any reset, is that of the observations
        spec = env.observation_spec()
        self.assertEqual(list(spec), OBS_KEYS[self.task])
        step = self.reset_environment()
        self.assertEqual(list(step.observation), list(spec))
        n = 0
        while not step.last():
            step = self.step_environment(np.full(3, 0.3))
            n += 1
        self.assertEqual(n, TASKS[self.task].time_limit)
        self.assertEqual(step.discount, 1.0)  # truncated, not terminated


class LocomotionConformanceTest(_LegConformance, absltest.TestCase):
    task, stiffness, n_actions = "locomotion", 5000.0, 1010


class CyclicalConformanceTest(_LegConformance, absltest.TestCase):
    task, stiffness, n_actions = "cyclical", 7000.0, 3010

    def test_target_is_the_posture_after_the_next_step(self):
        """targets.py: sample i is the posture wanted after control step i."""
        ref = targets.cyclical(TASKS["cyclical"].time_limit, 0.01)
        env = self.environment
        step = env.reset()
        np.testing.assert_array_equal(step.observation["target"], ref[0])
        for i in range(3):
            step = env.step(np.full(3, 0.3))
            joint_pos = step.observation["joint_pos"]
            self.assertAlmostEqual(step.reward, -np.sum((joint_pos - ref[i]) ** 2), places=12)
            np.testing.assert_array_equal(step.observation["target"], ref[i + 1])


# TorchRL over the dm_control env ----------------------------------------------------

def test_torchrl_dmcontrol_wrapper():
    from torchrl.envs import DMControlWrapper, DoubleToFloat, TransformedEnv
    from torchrl.envs.utils import check_env_specs

    env = TransformedEnv(DMControlWrapper(domain.load("cyclical", stiffness=7000, random=0)), DoubleToFloat())
    check_env_specs(env)
    td = env.rollout(20)
    assert td.batch_size == torch.Size([20])
    for k in OBS_KEYS["cyclical"]:
        assert td["next", k].dtype == torch.float32 and td["next", k].shape[0] == 20
        assert k in td.keys()
    # dm_control keeps divergence in physics.diverged, not among the observations.
    assert "diverged" not in td["next"].keys() and not env.base_env._env.physics.diverged
    assert td["next", "reward"].dtype == torch.float32
    assert not td["next", "done"].any()


# the same physics through every interface -----------------------------------------

def _run_dm(task, actions, stiffness, seed=0):
    env = domain.load(task, stiffness=stiffness, random=seed)
    env.reset()
    obs, rew = [], []
    for a in actions:
        ts = env.step(a.astype(np.float64))
        assert not ts.last()
        obs.append(ts.observation)
        rew.append(ts.reward)
    return {k: np.stack([o[k] for o in obs]) for k in obs[0]}, np.array(rew)


def _run_gym(task, actions, stiffness, seed=0):
    env = gymnasium.make(GYM_IDS[task], stiffness=stiffness)
    env.reset(seed=seed)
    obs, rew = [], []
    for a in actions:
        o, r, terminated, truncated, _ = env.step(a)
        assert not terminated and not truncated
        obs.append(o)
        rew.append(r)
    return {k: np.stack([o[k] for o in obs]) for k in obs[0]}, np.array(rew)


def _run_batched(task, actions, stiffness):
    env = make_env(task, stiffness=stiffness, num_envs=1)
    td = env.reset()
    obs, rew = [], []
    for a in actions:
        td["action"] = torch.from_numpy(a[None])
        td = env.step(td)["next"]
        assert not td["done"].any()
        obs.append({k: td[k][0].numpy().copy() for k in OBS_KEYS[task]})
        rew.append(td["reward"][0, 0].item())
    return {k: np.stack([o[k] for o in obs]) for k in obs[0]}, np.array(rew)


@pytest.mark.parametrize("task", ["cyclical", "walk"])
def test_same_trajectory_in_every_interface(task):
    actions = _actions(300)
    compared = ["joint_pos", "tendon_length", "tendon_force"]
    compared += ["target"] if task == "cyclical" else ["chassis_pos"]
    dm_obs, dm_rew = _run_dm(task, actions, 7000)
    gym_obs, gym_rew = _run_gym(task, actions, 7000)
    b_obs, b_rew = _run_batched(task, actions, 7000)
    assert np.ptp(dm_obs["joint_pos"], axis=0).min() > 0.05  # the leg did move
    # gymnasium steps the dm_control env: the same numbers, cast to float32.
    for k in compared:
        assert gym_obs[k].dtype == np.float32
        np.testing.assert_array_equal(gym_obs[k], dm_obs[k].astype(np.float32), err_msg=k)
    np.testing.assert_array_equal(gym_rew, dm_rew)
    # The batched env steps the same model in mujoco.batch and returns float32.
    for k in compared:
        np.testing.assert_allclose(b_obs[k], dm_obs[k], rtol=1e-5, atol=1e-5, err_msg=k)
    np.testing.assert_allclose(b_rew, dm_rew, rtol=1e-5, atol=1e-5)


def test_same_locomotion_trajectory_dm_control_and_gym():
    # The reset noise comes from the task's RandomState: the same seed, the same episode.
    actions = _actions(200)
    dm_obs, dm_rew = _run_dm("locomotion", actions, 5000, seed=5)
    gym_obs, gym_rew = _run_gym("locomotion", actions, 5000, seed=5)
    for k in OBS_KEYS["locomotion"]:
        np.testing.assert_array_equal(gym_obs[k], dm_obs[k].astype(np.float32), err_msg=k)
    np.testing.assert_array_equal(gym_rew, dm_rew)


def test_sb3_vecnormalize_with_its_defaults_normalises_every_entry():
    """stable-baselines3's VecNormalize takes the Dict of Boxes as it is; its running
    statistics are those of the raw observations, and it returns (x - mean) / std clipped."""
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    venv = VecNormalize(DummyVecEnv([lambda: gymnasium.make(GYM_IDS["locomotion"], stiffness=5000)] * 2))
    venv.seed(0)
    raw = [venv.reset() and venv.get_original_obs()]
    for a in _actions(30).reshape(15, 2, 3):
        obs, reward, done, infos = venv.step(a)
        raw.append(venv.get_original_obs())
        assert not done.any() and all(info["diverged"] is False for info in infos)
    assert set(obs) == set(OBS_KEYS["locomotion"])
    for k in OBS_KEYS["locomotion"]:
        seen = np.concatenate([r[k] for r in raw]).astype(np.float64)
        # VecNormalize's RunningMeanStd starts from one pseudo-count at mean 0, var 1.
        n = len(seen) + 1e-4
        mean = seen.sum(0) / n
        var = (seen.var(0) * len(seen) + 1e-4 + (seen.mean(0) ** 2) * len(seen) * 1e-4 / n) / n
        np.testing.assert_allclose(venv.obs_rms[k].mean, mean, rtol=1e-6, atol=1e-9, err_msg=k)
        np.testing.assert_allclose(venv.obs_rms[k].var, var, rtol=1e-5, atol=1e-9, err_msg=k)
        expect = np.clip((raw[-1][k] - venv.obs_rms[k].mean) / np.sqrt(venv.obs_rms[k].var + venv.epsilon), -10, 10)
        np.testing.assert_allclose(obs[k], expect, rtol=1e-5, atol=1e-6, err_msg=k)
        assert np.abs(obs[k]).max() < 10  # not everything clipped: a real normalisation


@pytest.mark.parametrize("bad", [np.full(4, 0.5), np.full((1, 3), 0.5), np.full(2, 0.5), np.float64(0.5)])
def test_wrong_shape_action_is_a_value_error_in_gym_and_dm_control(bad):
    msg = r"action must have shape \(3,\): one activation per muscle \(T0, T1, T2\); got shape " + \
        str(np.shape(bad)).replace("(", r"\(").replace(")", r"\)")
    env = gymnasium.make(GYM_IDS["cyclical"], stiffness=7000)
    env.reset(seed=0)
    before = env.unwrapped.physics.data.qpos.copy()
    with pytest.raises(ValueError, match=msg):
        env.step(bad.astype(np.float32))
    np.testing.assert_array_equal(env.unwrapped.physics.data.qpos, before)
    dm = domain.load("cyclical", stiffness=7000, random=0)
    dm.reset()
    with pytest.raises(ValueError, match=msg):
        dm.step(bad)
    assert dm.step(np.full(3, 0.5)).mid()  # and it steps on


def test_dm_control_divergence_ends_the_episode_with_discount_0():
    env = domain.load("babble", stiffness=1e6, random=0)
    env.reset()
    step = env.step(np.full(3, 0.5))
    assert step.last() and step.discount == 0.0 and step.reward == 0.0
    assert env.physics.diverged and "diverged" not in step.observation
    assert env.reset().first() and not env.physics.diverged


# copies -----------------------------------------------------------------------------

@pytest.mark.parametrize("how", ["pickle", "deepcopy"])
def test_a_gym_env_copied_mid_episode_steps_on_identically(how):
    import copy
    import pickle

    env = gymnasium.make(GYM_IDS["locomotion"], stiffness=5000)
    env.reset(seed=3)
    a = _actions(40, seed=2)
    for action in a[:10]:
        env.step(action)
    twin = pickle.loads(pickle.dumps(env)) if how == "pickle" else copy.deepcopy(env)
    assert twin.unwrapped.physics is not env.unwrapped.physics
    for action in a[10:]:
        o1, r1, *rest1 = env.step(action)
        o2, r2, *rest2 = twin.step(action)
        assert r1 == r2 and rest1 == rest2
        for k in o1:
            np.testing.assert_array_equal(o1[k], o2[k], err_msg=k)
    # The task's random stream was copied too: the next episodes start alike.
    o1, o2 = env.reset()[0], twin.reset()[0]
    for k in o1:
        np.testing.assert_array_equal(o1[k], o2[k], err_msg=k)


def test_a_dm_control_physics_copy_steps_on_identically_and_keeps_divergence():
    import pickle

    env = domain.load("locomotion", stiffness=5000, random=1)
    env.reset()
    a = _actions(30, seed=4).astype(np.float64)
    for action in a[:10]:
        env.step(action)
    physics = env.physics
    copies = [physics.copy(), physics.copy(share_model=True), pickle.loads(pickle.dumps(physics))]
    for action in a[10:]:
        for p in [physics, *copies]:
            p.set_control(action)
            p.step(5)
        for p in copies:
            for field in ("qpos", "qvel", "act", "actuator_force", "ten_length"):
                np.testing.assert_array_equal(getattr(p.data, field), getattr(physics.data, field), err_msg=field)
    # A copy of a diverged simulation is a diverged simulation.
    bad = domain.load("babble", stiffness=1e6, random=0)
    bad.reset()
    bad.step(np.full(3, 0.5))
    assert bad.physics.diverged
    assert bad.physics.copy().diverged and pickle.loads(pickle.dumps(bad.physics)).diverged


# dm_control suite conventions ------------------------------------------------------

def _episode_length(env, limit=10_000):
    env.reset()
    for n in range(1, limit + 1):
        step = env.step(np.full(3, 0.3))
        if step.last():
            assert step.discount == 1.0  # the time limit truncates
            return n
    return None


@pytest.mark.parametrize("task, time_limit, environment_kwargs, steps", [
    ("locomotion", 1.0, None, 20),  # 20 Hz
    ("locomotion", 1.0, {"control_timestep": 0.02}, 50),
    ("locomotion", 1.0, {"n_sub_steps": 1}, 100),
    ("cyclical", 0.5, None, 50),
    ("cyclical", 0.123, None, 13),  # dm_control: the first step at or past the limit
    ("p2p", 0.25, {"control_timestep": 0.05}, 5),
    ("walk", None, {"control_timestep": 0.05}, TASKS["walk"].time_limit),  # the task's steps
])
def test_suite_factories_take_time_limit_random_and_environment_kwargs(task, time_limit, environment_kwargs, steps):
    env = domain.SUITE[task](stiffness=5000, time_limit=time_limit, random=0, environment_kwargs=environment_kwargs)
    assert _episode_length(env) == steps
    env2 = domain.load(task, stiffness=5000, time_limit=time_limit, random=0, environment_kwargs=environment_kwargs)
    assert _episode_length(env2) == steps


def test_an_infinite_time_limit_never_ends_an_episode():
    env = domain.SUITE["babble"](time_limit=float("inf"), random=0)
    assert _episode_length(env, limit=200) is None


def test_control_timestep_works_as_in_the_suite():
    """control_timestep = k physics steps: the same physics as n_sub_steps = k, the reward
    over the control step, and the targets sampled at the control rate."""
    by_dt = domain.load("locomotion", stiffness=5000, random=2, environment_kwargs={"control_timestep": 0.02})
    by_n = domain.load("locomotion", stiffness=5000, random=2, environment_kwargs={"n_sub_steps": 2})
    assert by_dt.control_timestep() == pytest.approx(0.02)
    s1, s2 = by_dt.reset(), by_n.reset()
    x = s1.observation["chassis_pos"][0]
    for a in _actions(20, seed=1).astype(np.float64):
        s1, s2 = by_dt.step(a), by_n.step(a)
        np.testing.assert_array_equal(s1.observation["chassis_pos"], s2.observation["chassis_pos"])
        assert s1.reward == pytest.approx((s1.observation["chassis_pos"][0] - x) / 0.02, rel=1e-12)
        x = s1.observation["chassis_pos"][0]
    assert by_dt.physics.time() == pytest.approx(20 * 0.02)
    cyc = domain.load("cyclical", environment_kwargs={"control_timestep": 0.02}, random=0)
    ref = targets.cyclical(TASKS["cyclical"].time_limit, 0.02)
    step = cyc.reset()
    for i in range(3):
        np.testing.assert_array_equal(step.observation["target"], ref[i])
        step = cyc.step(np.full(3, 0.3))
    with pytest.raises(ValueError, match="integer multiple of physics timestep"):
        domain.load("cyclical", environment_kwargs={"control_timestep": 0.015})
    with pytest.raises(ValueError, match="Both n_sub_steps and control_timestep"):
        domain.load("cyclical", environment_kwargs={"control_timestep": 0.02, "n_sub_steps": 2})


@pytest.mark.parametrize("task", ["p2p", "locomotion"])
def test_flat_observation_matches_its_spec_and_loads_in_dmcontrolwrapper(task):
    from torchrl.envs import DMControlWrapper, DoubleToFloat, TransformedEnv
    from torchrl.envs.utils import check_env_specs

    flat = domain.load(task, stiffness=5000, random=0, environment_kwargs={"flat_observation": True})
    named = domain.load(task, stiffness=5000, random=0)
    spec = flat.observation_spec()
    assert list(spec) == ["observations"]
    sizes = {"joint_pos": 2, "joint_vel": 2, "tendon_length": 3, "tendon_force": 3, "activation": 3,
             "target": 2, "chassis_pos": 2, "chassis_vel": 2, "muscle_force": 3, "spring_force": 3,
             "elastic_energy": 3}
    assert spec["observations"].shape == (sum(sizes[k] for k in OBS_KEYS[task]),)
    f, n = flat.reset(), named.reset()
    for a in [None, *_actions(3).astype(np.float64)]:
        if a is not None:
            f, n = flat.step(a), named.step(a)
        spec["observations"].validate(f.observation["observations"])
        # dm_control's flattening: the named entries in their order, concatenated
        np.testing.assert_array_equal(f.observation["observations"],
                                      np.concatenate([n.observation[k] for k in OBS_KEYS[task]]))
    env = TransformedEnv(DMControlWrapper(domain.load(task, stiffness=5000, random=0,
                                                      environment_kwargs={"flat_observation": True})),
                         DoubleToFloat())
    check_env_specs(env)
    td = env.rollout(5)
    assert td["next", "observations"].shape == (5, spec["observations"].shape[0])


class FlatShortEpisodeConformanceTest(test_utils.EnvironmentTestMixin, absltest.TestCase):
    """dm_env's own checks on a suite-style env with the suite's keywords."""

    def make_object_under_test(self):
        return domain.SUITE["p2p"](stiffness=2000, time_limit=0.5, random=0,
                                   environment_kwargs={"control_timestep": 0.02, "flat_observation": True})

    def make_action_sequence(self):
        yield from np.random.default_rng(0).uniform(0, 1, size=(60, 3))  # past the 25-step episode


def test_a_gym_vector_env_copied_mid_episode_steps_on_identically():
    import copy
    import pickle

    envs = gymnasium.make_vec(GYM_IDS["locomotion"], num_envs=2, vectorization_mode="vector_entry_point",
                              stiffness=5000)
    envs.reset(seed=0)
    a = _actions(40, seed=6).reshape(20, 2, 3)
    for action in a[:5]:
        envs.step(action)
    twins = [copy.deepcopy(envs), pickle.loads(pickle.dumps(envs))]
    for action in a[5:]:
        o, r, *rest = envs.step(action)
        for twin in twins:
            o2, r2, *rest2 = twin.step(action)
            np.testing.assert_array_equal(r, r2)
            for k in o:
                np.testing.assert_array_equal(o[k], o2[k], err_msg=k)
    # and their unseeded resets draw the same streams
    o = envs.reset()[0]
    for twin in twins:
        o2 = twin.reset()[0]
        for k in o:
            np.testing.assert_array_equal(o[k], o2[k], err_msg=k)


@pytest.mark.parametrize("time_limit", [0, -1.0, float("nan"), "long"])
def test_a_bad_time_limit_is_one_line_naming_it(time_limit):
    with pytest.raises(ValueError, match=r"time_limit must be a number of seconds > 0 \(or inf\); got"):
        domain.SUITE["cyclical"](time_limit=time_limit)
