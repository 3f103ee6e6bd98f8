"""The env's sensory delay (``model.sensor_delay``, :mod:`tendon_rl.envs.delay`): every
observation entry but the target is that of d control steps before, the reward and the
evaluation's error are the present's, and 0 is the env as it was."""

import copy

import numpy as np
import pytest
import torch

from tendon_rl.algos.common import tracking_evaluation
from tendon_rl.algos.ppo import PPO, PPOConfig
from tendon_rl.envs import make_env
from tendon_rl.envs.batched import join_states, split_state
from tendon_rl.train import identity

from helpers import config


def _steps(env, actions):
    """The observation after the reset and after each step, and the rewards."""
    obs, rewards = [env.restart(np.arange(env.num_envs))], []
    for a in actions:
        o, r, _ = env.advance(a)
        obs.append(o)
        rewards.append(r)
    return obs, rewards


@pytest.mark.parametrize("body", ["leg", "feedback_leg"])
def test_each_entry_but_the_target_is_that_of_d_steps_before(body):
    d, T = 3, 12
    actions = np.random.default_rng(0).random((T, 2, 3)).astype(np.float32)
    kw = dict(stiffness=[0.0, 7000.0], num_envs=2, seed=[1, 2], body=body)
    now, r_now = _steps(make_env("cyclical", **kw), actions)
    late, r_late = _steps(make_env("cyclical", sensor_delay=d, **kw), actions)
    np.testing.assert_array_equal(np.array(r_late), np.array(r_now))  # the reward is the present's
    for s in range(T + 1):
        assert set(late[s]) == set(now[s]) | {"joint_pos_now"}
        for key, value in late[s].items():
            if key == "joint_pos_now":
                np.testing.assert_array_equal(value, now[s]["joint_pos"])
            elif key == "target":
                np.testing.assert_array_equal(value, now[s]["target"])
            else:  # before step d: what the episode started with
                np.testing.assert_array_equal(value, now[max(s - d, 0)][key], err_msg=f"{key} after step {s}")


def test_the_default_is_the_env_without_delay_bit_for_bit():
    kw = dict(stiffness=[0.0, 7000.0], num_envs=2, seed=[4, 5])
    plain, zero = make_env("p2p", **kw), make_env("p2p", sensor_delay=0, **kw)
    assert set(zero.observation_spec.keys()) == set(plain.observation_spec.keys())
    torch.manual_seed(0)
    a = plain.rollout(30)
    torch.manual_seed(0)
    b = zero.rollout(30)
    assert (a == b).all()


def test_a_simulation_that_restarts_senses_its_new_start_while_the_others_go_on():
    d = 2
    env, ref = make_env("cyclical", num_envs=2, seed=[1, 2], sensor_delay=d), make_env("cyclical", num_envs=2,
                                                                                         seed=[1, 2])
    a = np.full((2, 3), 0.7, np.float32)
    seen = [ref.restart(np.arange(2))]
    env.restart(np.arange(2))
    for _ in range(4):
        env.advance(a)
        seen.append(ref.advance(a)[0])
    restarted = env.restart(np.array([1]))
    start = ref.restart(np.array([1]))
    np.testing.assert_array_equal(restarted["joint_pos"][1], start["joint_pos"][1])
    np.testing.assert_array_equal(restarted["joint_pos"][0], seen[4 - d]["joint_pos"][0])
    o, _, _ = env.advance(a)
    np.testing.assert_array_equal(o["joint_pos"][1], start["joint_pos"][1])  # still the start's


def test_a_delayed_env_saved_copied_or_split_goes_on_bit_for_bit():
    env = make_env("p2p", stiffness=[0.0, 2000.0, 7000.0], num_envs=3, seed=[1, 2, 3], sensor_delay=4)
    rng = np.random.default_rng(1)
    for _ in range(6):
        env.advance(rng.random((3, 3)).astype(np.float32))
    state = env.get_state()
    twin = copy.deepcopy(env)
    other = make_env("p2p", stiffness=[0.0, 2000.0, 7000.0], num_envs=3, seed=[9, 9, 9], sensor_delay=4)
    other.set_state(join_states([split_state(state, slice(0, 1)), split_state(state, slice(1, 3))]))
    for _ in range(7):
        a = rng.random((3, 3)).astype(np.float32)
        o1, o2, o3 = env.advance(a)[0], twin.advance(a)[0], other.advance(a)[0]
        for key in o1:
            np.testing.assert_array_equal(o1[key], o2[key])
            np.testing.assert_array_equal(o1[key], o3[key])
    with pytest.raises(ValueError, match="state is of an env with a sensor delay; this env has sensor_delay=0"):
        make_env("p2p", num_envs=3, seed=0).set_state(state)


def test_a_bad_delay_is_refused():
    with pytest.raises(ValueError, match=r"^sensor_delay must be an integer >= 0 \(control steps\); got -1$"):
        make_env("cyclical", sensor_delay=-1)


class _Still(torch.nn.Module):
    """A policy that ignores what it observes: the same actions whatever the delay."""

    def forward(self, td):
        td["action"] = torch.full(td.batch_size + (3,), 0.4)
        return td


def test_the_evaluation_error_is_that_of_the_present_postures():
    kw = dict(stiffness=[2000.0], num_envs=1, seed=3)
    now = tracking_evaluation(make_env("cyclical", **kw), _Still())
    late = tracking_evaluation(make_env("cyclical", sensor_delay=5, **kw), _Still())
    assert late == now


def test_ppo_tracks_under_the_delay_and_its_run_is_another_run():
    cfg = PPOConfig(total_steps=64, rollout=32, minibatch=16)
    ppo = PPO(cfg, [0.0], [1], task="cyclical", sensor_delay=3)
    ppo.train(progress=False)
    env = ppo.env.base_env
    assert env._delay.delay == 3 and "joint_pos_now" not in ppo.collectors[0].keys
    assert "sensor_delay" not in identity(config("algo=ppo", "task=cyclical"))["model"]
    assert identity(config("algo=ppo", "task=cyclical", "model.sensor_delay=3"))["model"]["sensor_delay"] == 3
    assert identity(config("algo=sac", "task=p2p", "model.sensor_delay=3")) != identity(config("algo=sac", "task=p2p"))
