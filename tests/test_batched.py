"""The batched TorchRL env: specs, named observations, stiffness per simulation,
divergence inside a batch, episode limits, seeding and bad input."""

import copy
import pickle

import numpy as np
import pytest
import torch
from tensordict import TensorDict
from torchrl.envs.utils import check_env_specs

from tendon_rl.algos.babbling import babbling_signal
from tendon_rl import targets
from tendon_rl.envs import make_env
from tendon_rl.envs.tasks import TASKS
from helpers import env_steps as run  # noqa: E402


@pytest.mark.parametrize("n", [1, 64])
@pytest.mark.parametrize("task", ["locomotion", "cyclical"])
def test_check_env_specs(task, n):
    check_env_specs(make_env(task, stiffness=5000, num_envs=n, seed=0))


ELASTIC = {"muscle_force", "spring_force", "elastic_energy"}  # each tendon's, per step (issue 12)


@pytest.mark.parametrize("task, keys", [
    ("babble", {"joint_pos", "joint_vel", "tendon_length", "tendon_force", "activation"}),
    ("cyclical", {"joint_pos", "joint_vel", "tendon_length", "tendon_force", "activation", "target"}),
    ("walk", {"joint_pos", "joint_vel", "tendon_length", "tendon_force", "activation", "chassis_pos", "chassis_vel"}),
])
def test_named_observations(task, keys):
    env = make_env(task, num_envs=2)
    assert set(env.observation_spec.keys()) == keys | ELASTIC
    # diverged is done-side, bool like done/terminated/truncated
    assert set(env.done_spec.keys()) == {"done", "terminated", "truncated", "diverged"}
    assert all(env.done_spec[k].dtype == torch.bool for k in env.done_spec.keys())
    td = env.rollout(5)
    assert td["next", "tendon_length"].shape == (2, 5, 3)


def test_locomotion_observes_the_published_qpos_and_qvel():
    env = make_env("locomotion", num_envs=3, seed=0)
    td = env.reset()
    qpos = np.concatenate([td["chassis_pos"].numpy(), td["joint_pos"].numpy()], axis=1)
    qvel = np.concatenate([td["chassis_vel"].numpy(), td["joint_vel"].numpy()], axis=1)
    np.testing.assert_allclose(qpos, env.sim.bind("qpos"), atol=1e-6)
    np.testing.assert_allclose(qvel, env.sim.bind("qvel"), atol=1e-6)
    # Reset noise: qpos0 + U(-0.1, 0.1), qvel ~ 0.1 N(0, 1), different per simulation.
    dev = qpos - env.model.qpos0
    assert (np.abs(dev) <= 0.1).all() and np.abs(dev).max() > 0.01
    assert not np.allclose(qpos[0], qpos[1])
    assert 0.0 < np.abs(qvel).max() < 1.0


def test_tendon_force_is_muscle_plus_spring_plus_damper():
    k = 7000.0
    env = make_env("babble", stiffness=k, num_envs=1)
    td = run(env, np.full((50, 1, 3), 0.5))[:, -1]
    af = env.sim.bind("actuator_force")[0]
    L, Ldot = td["tendon_length"].numpy()[0], env.sim.bind("ten_velocity")[0]
    L0 = env.model.tendon_lengthspring[:, 0]
    np.testing.assert_allclose(td["tendon_force"].numpy()[0], -af + k * (L - L0) + 100 * Ldot, rtol=1e-5, atol=1e-3)
    assert (td["activation"].numpy() > 0.4).all()  # activations follow the 0.5 command


def test_stiffness_per_simulation_matches_a_run_alone():
    ks = [0.0, 2000.0, 20000.0]
    actions = babbling_signal(np.random.default_rng(0), 200)[:, None].repeat(3, axis=1)
    together = run(make_env("cyclical", stiffness=ks, num_envs=3), actions)
    for i, k in enumerate(ks):
        alone = run(make_env("cyclical", stiffness=k, num_envs=1), actions[:, i:i + 1])
        torch.testing.assert_close(together["joint_pos"][i], alone["joint_pos"][0], rtol=0, atol=0)
    assert (together["joint_pos"][0] - together["joint_pos"][2]).abs().max() > 0.05


def test_set_stiffness_at_runtime_equals_constructing_with_it():
    actions = babbling_signal(np.random.default_rng(3), 200)[:, None]
    env = make_env("babble", stiffness=0.0)
    env.set_stiffness(10000.0)
    torch.testing.assert_close(run(env, actions)["joint_pos"],
                               run(make_env("babble", stiffness=10000.0), actions)["joint_pos"], rtol=0, atol=0)
    np.testing.assert_array_equal(env.stiffness, [10000.0])


def test_a_diverging_simulation_ends_flagged_and_the_others_go_on():
    """K = 1e6 with the published Euler integrator diverges; its batch neighbours don't notice."""
    env = make_env("cyclical", stiffness=[7000.0, 1e6, 2000.0], num_envs=3)
    actions = babbling_signal(np.random.default_rng(0), 300)[:, None].repeat(3, axis=1)
    td = run(env, actions)
    div = td["diverged"][..., 0]
    assert div[1].all() and td["terminated"][1, 0, 0] and td["reward"][1].abs().max() == 0
    assert not div[[0, 2]].any() and not td["done"][[0, 2]].any()
    for key in td.keys():
        if td[key].is_floating_point():
            assert torch.isfinite(td[key]).all(), key
    # The neighbours' trajectories are those of a batch without the diverging one.
    alone = run(make_env("cyclical", stiffness=[7000.0, 2000.0], num_envs=2), actions[:, [0, 2]])
    torch.testing.assert_close(td["joint_pos"][[0, 2]], alone["joint_pos"], rtol=0, atol=0)


def test_discrete_integrator_stays_stable_at_high_stiffness():
    env = make_env("cyclical", stiffness=1e6, num_envs=1, integrator="discrete")
    td = run(env, babbling_signal(np.random.default_rng(0), 200)[:, None])
    assert not td["diverged"].any()


def test_episodes_truncate_at_the_task_time_limit():
    env = make_env("locomotion", num_envs=2, seed=0)
    td = env.rollout(TASKS["locomotion"].time_limit + 5, break_when_any_done=False)
    truncated = td["next", "truncated"][..., 0]
    assert truncated.sum(1).tolist() == [1, 1]
    assert truncated[:, TASKS["locomotion"].time_limit - 1].all()
    assert not td["next", "terminated"].any()


def test_locomotion_reward_is_forward_velocity():
    env = make_env("locomotion", num_envs=2, seed=1)
    td = env.rollout(40)
    x = torch.cat([td["chassis_pos"][:, :1, 0], td["next", "chassis_pos"][:, :, 0]], dim=1)
    torch.testing.assert_close(td["next", "reward"][..., 0], (x[:, 1:] - x[:, :-1]) / 0.05, rtol=1e-4, atol=1e-4)


def test_tracking_reward_and_target():
    env = make_env("cyclical", num_envs=1)
    td = env.rollout(30)
    target = torch.as_tensor(targets.cyclical(30), dtype=torch.float32)
    torch.testing.assert_close(td["target"][0], target)  # the target of the coming step
    err = ((td["next", "joint_pos"][0] - target) ** 2).sum(-1)
    torch.testing.assert_close(td["next", "reward"][0, :, 0], -err)


def test_seeds_make_runs_reproducible_and_distinct():
    a = make_env("p2p", num_envs=4, seed=3).rollout(3)["target"]
    b = make_env("p2p", num_envs=4, seed=3).rollout(3)["target"]
    c = make_env("p2p", num_envs=4, seed=4).rollout(3)["target"]
    torch.testing.assert_close(a, b, rtol=0, atol=0)
    assert not torch.equal(a, c)
    assert len({tuple(x.tolist()) for x in a[:, 0]}) == 4  # each simulation its own stream


@pytest.mark.parametrize("kwargs, message", [
    ({"task": "swim"}, "task must be one of babble, cyclical, p2p, walk, locomotion"),
    ({"task": "babble", "num_envs": 0}, "num_envs must be an integer >= 1"),
    ({"task": "babble", "stiffness": -5}, "stiffness must be a finite number >= 0"),
    ({"task": "babble", "stiffness": float("inf")}, "stiffness must be a finite number >= 0"),
    ({"task": "babble", "stiffness": [1.0, 2.0], "num_envs": 3}, "stiffness must be a number or a list of num_envs=3"),
    ({"task": "babble", "stiffness": [1.0, float("nan")], "num_envs": 2}, "stiffness must be a finite number >= 0"),
])
def test_bad_arguments(kwargs, message):
    with pytest.raises(ValueError, match=message):
        make_env(**kwargs)


def test_nan_action_is_an_error():
    env = make_env("babble", num_envs=2)
    td = env.reset()
    td["action"] = torch.tensor([[0.5, 0.5, 0.5], [0.5, float("nan"), 0.5]])
    with pytest.raises(ValueError, match="NaN"):
        env.step(td)


def test_out_of_range_actions_are_an_error_naming_the_range():
    env = make_env("babble", num_envs=2)
    td = env.reset()
    td["action"] = torch.tensor([[0.5, 0.5, 0.5], [0.5, 1.3, -0.2]])
    with pytest.raises(ValueError, match=r"outside \[0, 1\] \(from -0.2 to 1.3\).*clip_actions=True"):
        env.step(td)


def test_out_of_range_actions_are_clipped_to_the_control_range_when_asked():
    a, b = make_env("babble", clip_actions=True), make_env("babble")
    ta = run(a, np.full((20, 1, 3), 1.7))
    tb = run(b, np.full((20, 1, 3), 1.0))
    torch.testing.assert_close(ta["joint_pos"], tb["joint_pos"], rtol=0, atol=0)


@pytest.mark.parametrize("shape", [(2, 4), (2, 2), (2,), (2, 1, 3)])
def test_wrong_shape_action_is_a_value_error_naming_the_expected_shape(shape):
    env = make_env("babble", num_envs=2)
    td = env.reset()
    before = env.sim.bind("qpos").copy()
    td["action"] = torch.full(shape, 0.5)
    want = r"action must have shape \(2, 3\): one activation per muscle \(T0, T1, T2\) for each of 2 simulations; " \
        + "got shape " + str(shape).replace("(", r"\(").replace(")", r"\)")
    with pytest.raises(ValueError, match=want):
        env.step(td)
    np.testing.assert_array_equal(env.sim.bind("qpos"), before)


def _step_all(env, actions):
    """Step ``env`` through ``actions`` [T, N, 3] from where it is (no reset)."""
    out = []
    for a in actions:
        td = TensorDict({"action": torch.as_tensor(a, dtype=torch.float32)}, batch_size=env.batch_size)
        out.append(env.step(td)["next"].clone())
    return torch.stack(out, dim=1)


@pytest.mark.parametrize("how", ["pickle", "deepcopy"])
def test_a_copy_mid_episode_continues_bit_for_bit(how):
    """Pickled or deep-copied mid-episode, the copy steps on exactly as the original does,
    and its next resets draw the same reset noise from the same streams."""
    env = make_env("locomotion", stiffness=[2000.0, 7000.0, 20000.0], num_envs=3, seed=5)
    env.reset()
    acts = babbling_signal(np.random.default_rng(0), 30)[:, None].repeat(3, axis=1)
    _step_all(env, acts[:10])
    copy_ = pickle.loads(pickle.dumps(env)) if how == "pickle" else copy.deepcopy(env)
    assert copy_ is not env and copy_.sim is not env.sim
    a, b = _step_all(env, acts[10:]), _step_all(copy_, acts[10:])
    assert (a["chassis_pos"][:, 0] != a["chassis_pos"][:, -1]).all()  # it moved
    for key in a.keys(include_nested=True, leaves_only=True):
        torch.testing.assert_close(a[key], b[key], rtol=0, atol=0, msg=str(key))
    np.testing.assert_array_equal(copy_.stiffness, [2000.0, 7000.0, 20000.0])
    torch.testing.assert_close(env.reset()["joint_pos"], copy_.reset()["joint_pos"], rtol=0, atol=0)
    # The copy is its own simulation: stepping it leaves the original where it is.
    qpos = env.sim.bind("qpos").copy()
    _step_all(copy_, acts[:3])
    np.testing.assert_array_equal(env.sim.bind("qpos"), qpos)


def test_parallel_env_of_an_env_instance_and_a_multisync_collector_of_two():
    from torchrl.collectors import MultiSyncCollector
    from torchrl.envs import ParallelEnv, SerialEnv

    def policy(td):  # deterministic and state-dependent: a rollout differs if the state does
        return td.set("action", ((td["joint_pos"][..., :1] + 1.0) / 2.0).clamp(0, 1).expand(*td.batch_size, 3))

    env = make_env("locomotion", stiffness=5000, num_envs=2, seed=1)
    par = ParallelEnv(2, env)
    try:
        next_seed = par.set_seed(11)
        got = par.rollout(5, policy, break_when_any_done=False)
    finally:
        par.close()
    ser = SerialEnv(2, env)
    ser.set_seed(11)
    want = ser.rollout(5, policy, break_when_any_done=False)
    assert got.batch_size == (2, 2, 5)
    for key in ("joint_pos", ("next", "chassis_pos"), ("next", "reward"), ("next", "diverged")):
        torch.testing.assert_close(got[key], want[key], rtol=0, atol=0, msg=str(key))
    # set_seed gave the workers distinct streams, TorchRL's way: worker 0 is seeded 11,
    # worker 1 the next seed; each starts where make_env(..., seed=that) starts.
    from torchrl._utils import seed_generator  # the next-seed rule of EnvBase.set_seed

    assert next_seed == seed_generator(seed_generator(11))
    for worker, seed in enumerate((11, seed_generator(11))):
        ref = make_env("locomotion", stiffness=5000, num_envs=2, seed=seed).reset()
        torch.testing.assert_close(got["joint_pos"][worker, :, 0], ref["joint_pos"], rtol=0, atol=0)
    assert not torch.equal(got["joint_pos"][0, :, 0], got["joint_pos"][1, :, 0])

    collector = MultiSyncCollector([env, env], policy=None, frames_per_batch=40, total_frames=80,
                                   auto_register_policy_transforms=False)
    try:
        batches = list(collector)
    finally:
        collector.shutdown()
    assert len(batches) == 2 and batches[0].numel() == 40
    assert batches[0]["next", "diverged"].dtype == torch.bool
    assert torch.isfinite(batches[-1]["next", "chassis_pos"]).all()


def test_unseeded_envs_differ_and_set_seed_follows_torchrl():
    from torchrl._utils import seed_generator  # the next-seed rule of EnvBase.set_seed

    a, b = make_env("p2p", num_envs=2), make_env("p2p", num_envs=2)
    assert a.seed != b.seed
    assert not torch.equal(a.reset()["target"], b.reset()["target"])
    # An unseeded env is repeated from the seed it drew.
    torch.testing.assert_close(make_env("p2p", num_envs=2, seed=a.seed).reset()["target"],
                               make_env("p2p", num_envs=2, seed=a.seed).reset()["target"], rtol=0, atol=0)
    # set_seed(s) reseeds as seed=s would, and returns TorchRL's next seed.
    assert a.set_seed(3) == seed_generator(3)
    torch.testing.assert_close(a.reset()["target"], make_env("p2p", num_envs=2, seed=3).reset()["target"],
                               rtol=0, atol=0)


@pytest.mark.parametrize("body", ["leg", "myoelbow", "feedback_leg"])
def test_a_random_rollout_is_each_simulation_stepped_alone_in_plain_mujoco_bit_for_bit(body):
    """``env.rollout()`` with TorchRL's random policy, against a reference written here: the
    action spec's own ``rand()`` draws from the same torch seed, each simulation stepped in
    its own MjData (mj_step, then the position and velocity stages at the new state: current
    tendon lengths and velocities), its entries by the spec's laws (muscle force = -actuator
    force x gear, a two-way spring K (L - L0), a damper b dL/dt), then cast to float32."""
    import mujoco

    ks, steps = [0.0, 700.0, 5000.0], 25
    env = make_env("cyclical", stiffness=ks, num_envs=3, seed=0, body=body)
    torch.manual_seed(0)
    td = env.rollout(steps)
    torch.manual_seed(0)
    actions = torch.stack([env.action_spec.rand() for _ in range(steps)], dim=1).numpy()
    np.testing.assert_array_equal(td["action"].numpy(), actions)
    lay = env.layout
    assert (lay.lengthspring[:, 0] == lay.lengthspring[:, 1]).all() and not lay.stiffness_poly.any()
    m, skip = env.model, env.task.n_sub_steps
    target = env._targets[0]  # the body's cyclical target, the same in every simulation
    for i, k in enumerate(ks):
        m.tendon_stiffness[lay.tendons] = k
        d = mujoco.MjData(m)
        mujoco.mj_forward(m, d)
        for t in range(steps):
            d.ctrl[lay.actuators] = actions[i, t]
            for _ in range(skip):
                mujoco.mj_step(m, d)
            mujoco.mj_fwdPosition(m, d)
            mujoco.mj_fwdVelocity(m, d)
            L, v = d.ten_length[lay.tendons], d.ten_velocity[lay.tendons]
            x = L - lay.lengthspring[:, 0]
            muscle, spring = -d.actuator_force[lay.actuators] * lay.gear, k * x
            q = d.qpos[lay.leg]
            want = {"joint_pos": q, "joint_vel": d.qvel[lay.leg], "tendon_length": L,
                    "tendon_force": muscle + spring + lay.damping * v, "activation": d.act[lay.act],
                    "muscle_force": muscle, "spring_force": spring, "elastic_energy": 0.5 * k * x * x,
                    "target": target[t + 1], "reward": -np.sum((q - target[t]) ** 2, keepdims=True)}
            for key, value in want.items():
                np.testing.assert_array_equal(td["next", key][i, t].numpy(), value.astype(np.float32),
                                              err_msg=f"{key} of simulation {i} at step {t}")
    assert not td["next", "done"].any() and not td["next", "diverged"].any()
