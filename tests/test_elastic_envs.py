"""Real tendons through every interface (issue 12): per-tendon and per-simulation K, the
spring kinds and series tendons as model options, and each tendon's spring force, muscle
force and stored elastic energy per step."""

import gymnasium
import mujoco
import numpy as np
import pytest
import torch

import tendon_rl  # noqa: F401  (registers the gymnasium ids)
from tendon_rl.algos.babbling import babbling_signal
from tendon_rl.envs import domain, make_env, make_model
from tendon_rl.envs.tasks import energy_returned
from helpers import env_steps as run  # noqa: E402

SPEC_REST = np.array([2.12713, 1.23408, 1.65515])  # straight-leg lengths of the model spec, m


def mujoco_alone(model, actions):
    """The model stepped by MuJoCo itself, from its initial pose: joint angles per step."""
    d = mujoco.MjData(model)
    out = []
    for a in actions:
        d.ctrl[:] = a
        mujoco.mj_step(model, d)
        out.append(d.qpos[:2].copy())
    return np.array(out)


@pytest.mark.parametrize("options", [{}, {"spring": "tension_only"},
                                     {"spring": "tension_only", "stiffness_poly": [2e4, 1e6]}])
def test_each_simulation_of_a_batch_moves_as_its_own_model(options):
    ks = [[1000.0, 2000.0, 3000.0], [6000.0, 0.0, 500.0]]
    actions = babbling_signal(np.random.default_rng(0), 300)[:, None].repeat(2, axis=1).astype(np.float32)
    env = make_env("babble", stiffness=ks, num_envs=2, **options)
    np.testing.assert_array_equal(env.tendon_stiffness, ks)
    np.testing.assert_array_equal(env.stiffness, ks)
    together = run(env, actions)["joint_pos"].numpy().astype(np.float64)
    for i, k in enumerate(ks):
        alone = mujoco_alone(make_model("air", k, **options), actions[:, i])
        np.testing.assert_array_equal(together[i], alone.astype(np.float32))
    assert np.abs(together[0] - together[1]).max() > 0.05


def test_set_stiffness_takes_every_shape_the_constructor_takes():
    actions = babbling_signal(np.random.default_rng(3), 200)[:, None].repeat(2, axis=1)
    for k in ([[1000.0, 2000.0, 3000.0], [6000.0, 0.0, 500.0]], [4000.0, 2000.0, 500.0], [7000.0, 100.0], 300.0):
        env = make_env("babble", stiffness=0.0, num_envs=2, spring="tension_only")
        env.set_stiffness(k)
        built = make_env("babble", stiffness=k, num_envs=2, spring="tension_only")
        np.testing.assert_array_equal(env.tendon_stiffness, built.tendon_stiffness)
        torch.testing.assert_close(run(env, actions)["joint_pos"], run(built, actions)["joint_pos"], rtol=0, atol=0)
    assert env.stiffness.shape == (2,)  # one K per simulation when its three are equal


@pytest.mark.parametrize("k, message", [
    ([[1000.0, 2000.0], [1.0, 2.0]], "stiffness must be a number or a list of num_envs=2 numbers, or three"),
    ([[1000.0, 2000.0, -1.0], [1.0, 2.0, 3.0]], "stiffness must be a finite number >= 0"),
    ([1.0, 2.0, 3.0, 4.0], "got shape \\(4,\\)"),
])
def test_bad_per_tendon_stiffness(k, message):
    with pytest.raises(ValueError, match=message):
        make_env("babble", stiffness=k, num_envs=2)


def test_spring_force_muscle_force_and_elastic_energy_per_step():
    """Against the force laws written here: a tension-only polynomial spring, slack below
    the straight-leg length, and ½Kx² + b x³/3 + c x⁴/4 stored."""
    k, (b, c) = np.array([3000.0, 5000.0, 8000.0]), (2e4, 1e6)
    env = make_env("babble", stiffness=k, spring="tension_only", stiffness_poly=[b, c])
    td = run(env, babbling_signal(np.random.default_rng(1), 400)[:, None])[0]
    L = td["tendon_length"].numpy().astype(np.float64)
    x = np.maximum(L - SPEC_REST, 0.0)
    np.testing.assert_allclose(td["spring_force"].numpy(), k * x + b * x**2 + c * x**3, rtol=1e-4, atol=0.5)
    np.testing.assert_allclose(td["elastic_energy"].numpy(), k * x**2 / 2 + b * x**3 / 3 + c * x**4 / 4,
                               rtol=1e-3, atol=1e-3)
    assert (td["spring_force"].numpy() == 0).any() and (td["spring_force"].numpy() > 10).any()  # slack and taut
    # the total tension is the muscle's, the spring's and the damper's
    damper = (td["tendon_force"] - td["muscle_force"] - td["spring_force"]).numpy()[-1]
    np.testing.assert_allclose(damper, 100.0 * env.sim.bind("ten_velocity")[0], rtol=1e-4, atol=1e-2)
    assert (td["muscle_force"].numpy() >= 0).all() and td["muscle_force"].numpy().max() > 100


def test_series_tendons_store_their_stretch_energy():
    ks = 5e4
    env = make_env("babble", stiffness=0.0, series_stiffness=ks, integrator="discrete")
    td = run(env, np.full((100, 1, 3), 0.6))[0]
    stretch = env.sim.bind("qpos")[0, -3:]
    np.testing.assert_allclose(td["elastic_energy"].numpy()[-1], 0.5 * ks * stretch**2, rtol=1e-5)
    np.testing.assert_allclose(stretch, td["muscle_force"].numpy()[-1] / ks, rtol=1e-3)  # nearly static
    np.testing.assert_array_equal(td["spring_force"].numpy(), 0.0)  # K = 0: no parallel spring


def test_energy_returned_is_the_sum_of_the_decreases_of_stored_energy():
    e = np.array([[0.0, 5.0], [1.0, 4.0], [3.0, 4.0], [2.0, 6.0], [0.0, 1.0]])
    np.testing.assert_array_equal(energy_returned(e), [3.0, 6.0])


def test_an_oscillating_two_way_spring_returns_about_what_it_stores_over_a_cycle():
    """Babbling with a stiff two-way spring: over the whole trajectory, the energy given
    back equals the energy taken up less what is stored at the end."""
    env = make_env("babble", stiffness=10000.0)
    e = run(env, babbling_signal(np.random.default_rng(2), 600)[:, None])[0]["elastic_energy"].numpy()
    e = e.astype(np.float64)
    taken = np.clip(np.diff(e, axis=0), 0, None).sum(axis=0)
    np.testing.assert_allclose(taken - energy_returned(e), e[-1] - e[0], rtol=1e-9, atol=1e-9)
    assert (energy_returned(e) > 1.0).all()


def test_gymnasium_and_dm_control_take_the_model_options():
    k = [1000.0, 2000.0, 4000.0]
    env = gymnasium.make("tendon_rl/TendonLegCyclical-v0", stiffness=k, spring="tension_only",
                         stiffness_poly=[1e4, 0.0])
    obs, _ = env.reset(seed=0)
    physics = env.unwrapped.physics
    np.testing.assert_array_equal(physics.stiffness, k)
    np.testing.assert_array_equal(physics.model.tendon_lengthspring[:, 0], 0.0)
    np.testing.assert_array_equal(physics.model.tendon_stiffnesspoly[:, 0], 1e4)
    assert {"spring_force", "muscle_force", "elastic_energy"} <= set(obs)
    physics.set_stiffness([300.0, 200.0, 100.0])
    np.testing.assert_array_equal(physics.stiffness, [300.0, 200.0, 100.0])
    d = domain.load("cyclical", stiffness=2000.0, series_stiffness=1e5, integrator="discrete", random=0)
    d.reset()
    for _ in range(50):
        ts = d.step(np.full(3, 0.5))
    assert d.physics.model.njnt == 5 and np.isfinite(ts.observation["elastic_energy"]).all()
    assert (ts.observation["elastic_energy"] > 0).all()
