"""The interface conformance matrix: every body x every interface (issue 22).

Bodies: the leg, myo-sim's myoelbow, motorfinger, myofinger, and the feedback study's leg
(README "Other bodies").
Interfaces: the batched TorchRL env (``make_env``), the gymnasium env (``gymnasium.make``),
the gymnasium vector env (``gymnasium.make_vec``), the SB3 ``VecEnv`` adapter and the
dm_control domain. For each pair:

- the action/observation specs: one control per actuator, in the body's actuator order,
  bounded by its control range (from the body's file, not from tendon_rl);
- reset, step and the interface's own episode ends and autoreset (TorchRL's
  ``step_and_maybe_reset``, gymnasium 1.x ``NEXT_STEP``/``SAME_STEP`` against gymnasium's
  ``SyncVectorEnv``, SB3's same-step reset with ``terminal_observation`` against SB3's
  ``DummyVecEnv``, dm_env's ``EnvironmentTestMixin``);
- the clipping flags: an in-range action is never reported clipped, an out-of-range one
  always, and it steps as its clipped self;
- the wrong-shape error names the body's actuators;
- a pickled or copied env continues identically (its random streams too);

and across interfaces, from the same seed and controls, the same observations, rewards
and done flags, bit for bit, or bounded where two paths cannot be equal (said where).
"""


from __future__ import annotations

import unittest

import gymnasium
import mujoco
import numpy as np
import pytest
import torch
from dm_env import test_utils
from gymnasium.utils import env_checker
from gymnasium.utils.env_checker import data_equivalence
from gymnasium.vector import AutoresetMode, SyncVectorEnv
from gymnasium.vector.utils import batch_space
from torchrl.envs import StepCounter, TransformedEnv
from torchrl.envs.utils import check_env_specs

import tendon_rl  # noqa: F401  (registers the gymnasium ids)
from tendon_rl.envs import domain, make_env, mjcf_body
from tendon_rl.envs import tasks as T

pytest.importorskip("stable_baselines3", reason="stable-baselines3 is the 'bench' extra")
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize  # noqa: E402

from tendon_rl.envs.sb3 import make_vec_env  # noqa: E402
from tests.conformance import (ACTUATORS, BODIES, DM, DRIVERS, GYM_IDS, INTERFACES, JOINTS, K, MYO_SIM,  # noqa: E402
                               SB3, Gym, TorchRL, Vector, assert_same_obs, bounds, control_dt, controls,
                               obs_shapes)

pytestmark = pytest.mark.filterwarnings("ignore::UserWarning")  # gymnasium's advice on Box ranges


# The spec itself --------------------------------------------------------------------------

@pytest.mark.parametrize("body", MYO_SIM)
def test_the_spec_is_the_bodys_file(body):
    """The actuators' names, order and ranges above are myo-sim's files', read with MuJoCo alone."""
    m = mujoco.MjModel.from_xml_path(str(mjcf_body.myo_sim_path(body)))
    names, (lo, hi), muscles = ACTUATORS[body]
    assert tuple(m.actuator(i).name for i in range(m.nu)) == names
    np.testing.assert_array_equal(m.actuator_ctrlrange, np.tile([lo, hi], (m.nu, 1)))
    assert (m.actuator_dyntype == mujoco.mjtDyn.mjDYN_MUSCLE).all() == muscles


# 1. specs ----------------------------------------------------------------------------------

@pytest.mark.parametrize("iface", INTERFACES)
@pytest.mark.parametrize("body", BODIES)
def test_specs_are_one_control_per_actuator_in_its_range_and_the_bodys_observations(body, iface):
    names, (lo, hi), muscles = ACTUATORS[body]
    m, n = len(names), 2
    low, high = bounds(body)
    box = gymnasium.spaces.Box(low, high, (m,), np.float32)
    shapes = obs_shapes(body)
    if iface == "torchrl":
        env = make_env("cyclical", stiffness=K, num_envs=n, seed=0, body=body)
        assert env.action_spec.shape == (n, m) and env.action_spec.dtype == torch.float32
        np.testing.assert_array_equal(env.action_spec.space.low, np.tile(low, (n, 1)))
        np.testing.assert_array_equal(env.action_spec.space.high, np.tile(high, (n, 1)))
        assert {k: tuple(s.shape) for k, s in env.observation_spec.items()} == {k: (n, *s) for k, s in shapes.items()}
        assert list(env.observation_spec.keys()) == list(shapes)
        named = T.observation_names(env.layout, env.task)
        assert named["activation"] == named["muscle_force"] == names and named["joint_pos"] == JOINTS[body]
        rules = env.action_rules
    elif iface == "dm_control":
        env = domain.load("cyclical", K, random=0, body=body)
        spec = env.action_spec()
        assert spec.shape == (m,) and spec.dtype == np.float64 and spec.name == "\t".join(names)
        np.testing.assert_array_equal(spec.minimum, np.full(m, lo))
        np.testing.assert_array_equal(spec.maximum, np.full(m, hi))
        assert {k: s.shape for k, s in env.observation_spec().items()} == shapes
        assert list(env.observation_spec()) == list(shapes)
        rules = env.physics.layout.action_rules
    else:
        env = DRIVERS[iface](body, n=1 if iface == "gym" else n).env
        single_obs = gymnasium.spaces.Dict(
            {k: gymnasium.spaces.Box(-np.inf, np.inf, s, np.float32) for k, s in shapes.items()}, sort_keys=False)
        if iface == "gym":
            assert env.action_space == box and env.observation_space == single_obs
            assert list(env.observation_space) == list(shapes)
        elif iface == "vector":
            assert env.single_action_space == box and env.action_space == batch_space(box, n)
            assert env.single_observation_space == single_obs
            assert env.observation_space == batch_space(single_obs, n)
        else:  # SB3 VecEnvs hold the single spaces
            assert env.num_envs == n and env.action_space == box and env.observation_space == single_obs
        rules = (env.get_attr("action_rules")[0] if iface == "sb3" else env.unwrapped.action_rules)
    assert rules.names == names
    # Controls reach the actuators in that order: one rising along the actuators gives rising
    # activations after a step from rest (a motor's activation is its control).
    drv = DRIVERS[iface](body, n=1)
    drv.reset()
    a = (low + (high - low) * (np.arange(1, m + 1) / (m + 1)).astype(np.float32))[None]
    act = drv.step(a.astype(np.float32))[0]["activation"][0]
    if muscles:
        assert (np.diff(act) > 0).all(), act
    else:
        np.testing.assert_array_equal(act, a[0])


# 2. reset, step and autoreset ----------------------------------------------------------------

def _fresh_obs(body, iface):
    """The first observation of a fresh episode (cyclical: no randomness at reset)."""
    d = DRIVERS[iface](body, n=1)
    return {k: v[0] for k, v in d.reset().items()}


def _torchrl_autoreset(body):
    env = make_env("cyclical", stiffness=K, num_envs=2, seed=0, body=body)
    check_env_specs(env)
    start = _fresh_obs(body, "torchrl")
    # A StepCounter ends every episode after 2 steps; a rollout that does not stop at done
    # resets the done simulations (the "_reset" mask) and goes on from their new start.
    td = TransformedEnv(env, StepCounter(max_steps=2)).rollout(5, break_when_any_done=False)
    assert td.shape == (2, 5)
    np.testing.assert_array_equal(td["next", "truncated"][..., 0].numpy(), [[False, True] * 2 + [False]] * 2)
    assert not td["next", "terminated"].any()
    for k, v in start.items():
        for t in (0, 2, 4):  # the episodes' starts
            np.testing.assert_array_equal(td[k][:, t].numpy(), np.stack([v, v]), err_msg=f"{k} at {t}")
    assert (td["tendon_length"][:, 1] != td["tendon_length"][:, 0]).any()  # it moved in between


def _gym_autoreset(body):
    env_checker.check_env(gymnasium.make(GYM_IDS["p2p"], body=body, stiffness=K).unwrapped, skip_render_check=True)
    # A single gymnasium env does not reset itself: its own time limit (two control steps)
    # truncates, and a step past it is an error until reset().
    env = gymnasium.make(GYM_IDS["cyclical"], body=body, stiffness=K, time_limit=2 * control_dt(body))
    start = env.reset(seed=0)[0]
    a = controls(body, 3)[:, 0]
    assert env.step(a[0])[2:4] == (False, False) and env.step(a[1])[2:4] == (False, True)
    with pytest.raises(gymnasium.error.ResetNeeded):
        env.step(a[2])
    assert_same_obs(env.reset()[0], start, "reset after truncation")


def _vector_autoreset(body):
    env = Vector(body, n=2, limit=2).env
    env_checker.check_reset_return_type(env)
    env_checker.check_reset_seed_determinism(env)
    start = _fresh_obs(body, "gym")
    a = controls(body, 5, 2)
    final = {}
    for mode in (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP):
        # gymnasium's own SyncVectorEnv of single envs is the reference of the semantics
        fast = gymnasium.make_vec(GYM_IDS["cyclical"], num_envs=2, vectorization_mode="vector_entry_point",
                                  body=body, stiffness=K, max_episode_steps=2, autoreset_mode=mode)
        ref = SyncVectorEnv([lambda: gymnasium.make(GYM_IDS["cyclical"], body=body, stiffness=K,
                                                    max_episode_steps=2)] * 2, autoreset_mode=mode)
        assert data_equivalence(fast.reset(seed=1), ref.reset(seed=1), exact=True)
        out = []
        for t in range(5):
            step, want = fast.step(a[t]), ref.step(a[t])
            assert data_equivalence(step, want, exact=True), f"{mode} step {t}:\n{step}\n!=\n{want}"
            out.append(step)
        obs, rew, term, trunc, infos = zip(*out)
        assert not np.any(term)
        if mode == AutoresetMode.NEXT_STEP:
            # the step after an end is the reset (its action unused): the first observation,
            # reward 0, not done; the new episode's two steps follow
            assert [bool(x.all()) for x in trunc] == [False, True, False, False, True]
            assert_same_obs({k: v[0] for k, v in obs[2].items()}, start, "NEXT_STEP obs at 2")
            assert (rew[2] == 0).all() and not infos[2].get("_action_clipped", np.zeros(2)).any()
            final = {k: v[0] for k, v in obs[1].items()}
        else:
            # the end's observation goes to infos["final_obs"], the reset's is returned at once
            assert [bool(x.all()) for x in trunc] == [False, True, False, True, False]
            for t in (1, 3):
                assert_same_obs({k: v[0] for k, v in obs[t].items()}, start, f"SAME_STEP obs at {t}")
                assert infos[t]["_final_obs"].all()
            assert "_final_obs" not in infos[0] and "_final_obs" not in infos[2]
            assert_same_obs(infos[1]["final_obs"][0], final, "SAME_STEP final_obs")


def _sb3_autoreset(body):
    a = controls(body, 5, 2)
    fast = make_vec_env("cyclical", num_envs=2, stiffness=K, body=body, max_episode_steps=2)
    ref = DummyVecEnv([lambda: gymnasium.make(GYM_IDS["cyclical"], body=body, stiffness=K,
                                              max_episode_steps=2)] * 2)
    fast.seed(1), ref.seed(1)
    assert data_equivalence(fast.reset(), ref.reset(), exact=True)
    start = _fresh_obs(body, "gym")
    # the end of the first episode of sub-environment 0, as a single env reaches it
    single = Gym(body)
    single.reset()
    end = {k: v[0] for k, v in [single.step(a[0, :1]), single.step(a[1, :1])][1][0].items()}
    for t in range(5):
        fast.step_async(a[t]), ref.step_async(a[t])
        step, want = fast.step_wait(), ref.step_wait()
        assert data_equivalence(step, want, exact=True), f"step {t}:\n{step}\n!=\n{want}"
        obs, rew, dones, infos = step
        assert rew.dtype == np.float32 and dones.tolist() == [t % 2 == 1] * 2
        for i in range(2):
            # SB3 resets in the same step: the new episode's observation, the end's in infos
            assert ("terminal_observation" in infos[i]) == dones[i] == infos[i]["TimeLimit.truncated"]
            if dones[i]:
                assert_same_obs({k: v[i] for k, v in obs.items()}, start, f"obs after reset, step {t}")
        if t == 1:
            assert_same_obs(infos[0]["terminal_observation"], end, "terminal_observation")
    # SB3's normaliser over the adapter, with its defaults: normalised, finite, every entry
    venv = VecNormalize(make_vec_env("cyclical", num_envs=2, stiffness=K, body=body, max_episode_steps=3))
    venv.seed(0)
    obs = venv.reset()
    for t in range(4):
        venv.step_async(a[t])
        obs, rew, dones, infos = venv.step_wait()
        assert all(np.isfinite(v).all() and np.abs(v).max() <= 10.0 for v in obs.values())
    assert set(venv.obs_rms) == set(obs_shapes(body)) and venv.obs_rms["joint_pos"].count > 4


def _dm_control_autoreset(body):
    class Conformance(test_utils.EnvironmentTestMixin, unittest.TestCase):
        def make_object_under_test(self):
            return domain.load("p2p", K, random=0, body=body, time_limit=20 * control_dt(body))

        def make_action_sequence(self):  # past the 20-step episodes
            yield from controls(body, 45)[:, 0].astype(np.float64)

    result = unittest.TestResult()
    unittest.defaultTestLoader.loadTestsFromTestCase(Conformance).run(result)
    assert result.wasSuccessful(), result.errors + result.failures
    # dm_env: an episode ends LAST (discount 1 at the time limit), and the next step() begins
    # the next one (FIRST, no reward) with its first observation.
    env = domain.load("cyclical", K, random=0, body=body, time_limit=2 * control_dt(body))
    start = env.reset().observation
    a = controls(body, 3)[:, 0]
    assert env.step(a[0]).mid() and (ts := env.step(a[1])).last() and ts.discount == 1.0
    ts = env.step(a[2])
    assert ts.first() and ts.reward is None
    assert_same_obs(ts.observation, start, "first observation after LAST")


AUTORESET = {"torchrl": _torchrl_autoreset, "gym": _gym_autoreset, "vector": _vector_autoreset,
             "sb3": _sb3_autoreset, "dm_control": _dm_control_autoreset}


@pytest.mark.parametrize("iface", INTERFACES)
@pytest.mark.parametrize("body", BODIES)
def test_reset_step_and_autoreset_follow_the_interfaces_conventions(body, iface):
    AUTORESET[iface](body)


# 3. clipping flags ---------------------------------------------------------------------------

def _in_and_out_of_range(body):
    """Actions in range (the bounds, their middle, samples of the space) and out of it (one
    actuator past its low or high end by a tenth of the range, the others in range)."""
    lo, hi = bounds(body)
    space = gymnasium.spaces.Box(lo, hi, dtype=np.float32)
    space.seed(0)
    inside = np.stack([lo, hi, (lo + hi) / 2, space.sample(), space.sample()]).astype(np.float32)
    step = (hi - lo) * np.float32(0.1)
    outside = []
    for j in (0, len(lo) - 1):
        for a, delta in ((hi, step), (lo, -step)):
            row = ((lo + hi) / 2).astype(np.float32)
            row[j] = a[j] + delta[j]
            outside.append(row)
    return inside, np.stack(outside).astype(np.float32)


@pytest.mark.parametrize("iface", INTERFACES)
@pytest.mark.parametrize("body", BODIES)
def test_an_in_range_action_is_never_reported_clipped_and_an_out_of_range_one_always(body, iface):
    inside, outside = _in_and_out_of_range(body)
    lo, hi = bounds(body, np.float64)
    rows = np.concatenate([inside, outside])
    # What MuJoCo applies: the float64 control range (myoelbow's 0.001 is no float32).
    clipped = np.clip(rows.astype(np.float64), lo, hi)
    want = np.array([False] * len(inside) + [True] * len(outside))
    one_at_a_time = iface in ("gym", "dm_control")
    results = []
    for actions in (rows, clipped):
        kwargs = {"clip_actions": True} if iface == "torchrl" else {}
        if one_at_a_time:
            out = []
            for a in actions:
                d = DRIVERS[iface](body, **kwargs)
                d.reset()
                out.append(d.step(a[None]))
            results.append([np.concatenate(x) if x[0] is not None else None for x in zip(*[o[1:] for o in out])]
                           + [{k: np.concatenate([o[0][k] for o in out]) for k in out[0][0]}])
        else:
            d = DRIVERS[iface](body, n=len(rows), **kwargs)
            d.reset()
            r = d.step(actions)
            results.append([*r[1:], r[0]])
    (rew, term, trunc, flags, obs), (rew_c, term_c, trunc_c, flags_c, obs_c) = results
    if DRIVERS[iface].flags:
        np.testing.assert_array_equal(flags, want)
        assert not flags_c.any()  # MuJoCo's own range is in range, if no float32
    # An action out of range steps as its clipped self: MuJoCo clips it (the Box convention),
    # and observes it so (a motor's activation is the control it applies).
    np.testing.assert_array_equal(rew, rew_c)
    assert_same_obs(obs, obs_c, "out of range vs clipped")
    if iface == "torchrl":
        # Without clip_actions the batched env takes every in-range action and refuses an
        # out-of-range one, naming the range, before anything is stepped.
        env = make_env("cyclical", stiffness=K, num_envs=len(inside), seed=0, body=body)
        td = env.reset()
        td["action"] = torch.from_numpy(inside)
        env.step(td)
        names, (lo_, hi_), muscles = ACTUATORS[body]
        for row in outside:
            td = env.reset()
            td["action"] = torch.from_numpy(np.tile(row, (len(inside), 1)))
            with pytest.raises(ValueError, match=rf"^action holds {'activations' if muscles else 'controls'} "
                                                 rf"outside \[{lo_:g}, {hi_:g}\] .*clip_actions=True"):
                env.step(td)


# 4. the wrong-shape error --------------------------------------------------------------------

@pytest.mark.parametrize("iface", INTERFACES)
@pytest.mark.parametrize("body", BODIES)
def test_a_wrong_shape_action_is_an_error_naming_the_bodys_actuators_and_changes_nothing(body, iface):
    names, _, muscles = ACTUATORS[body]
    m = len(names)
    n = 1 if iface in ("gym", "dm_control") else 2
    good = controls(body, 1, n)[0]
    d = DRIVERS[iface](body, n=n)
    d.reset()
    shaped = (n, m) if n > 1 or iface in ("torchrl",) else (m,)
    per = "one activation per muscle" if muscles else "one control per actuator"
    for bad in (np.zeros((n, m + 1), np.float32), np.zeros((n, m - 1), np.float32)):
        if iface in ("gym", "dm_control"):
            bad = bad[0]
        with pytest.raises(ValueError) as err:
            if iface in ("gym", "dm_control"):
                d.env.step(bad)
            elif iface == "sb3":
                d.env.step_async(bad)
                d.env.step_wait()
            elif iface == "vector":
                d.env.step(bad)
            else:
                d.td["action"] = torch.from_numpy(bad)
                d.env.step(d.td)
        message = str(err.value)
        assert "\n" not in message and f"{per} ({', '.join(names)})" in message, message
        assert message.startswith(f"action must have shape {shaped}"), message
        assert body == "leg" or "T0" not in message, message
    # Nothing was stepped: the next step is a fresh episode's first.
    fresh = DRIVERS[iface](body, n=n)
    fresh.reset()
    got, expect = d.step(good), fresh.step(good)
    assert_same_obs(got[0], expect[0], "after the error")
    np.testing.assert_array_equal(got[1], expect[1])


# 5. copy and pickle ----------------------------------------------------------------------------

@pytest.mark.parametrize("iface", INTERFACES)
@pytest.mark.parametrize("body", BODIES)
def test_a_pickled_or_copied_env_continues_identically(body, iface):
    # p2p: each episode draws its targets from the env's stream, so the copies' streams
    # matter; episodes of 3 steps, so the copies cross an episode end and a reset.
    n = 1 if iface in ("gym", "dm_control") else 2
    d = DRIVERS[iface](body, task="p2p", n=n, seed=5, limit=3)
    d.reset()
    a = controls(body, 8, n, seed=1)
    for t in range(2):
        d.step(a[t])
    twins = d.copies()
    assert all(t.env is not d.env for t in twins)
    for t in range(2, 7):
        want = d.step(a[t])
        for twin in twins:
            got = twin.step(a[t])
            assert_same_obs(got[0], want[0], f"step {t}")
            for x, y in zip(got[1:4], want[1:4]):
                np.testing.assert_array_equal(x, y)
        if iface == "gym" and want[3].all():  # a single gymnasium env is reset by its user
            first = [x.env.reset()[0] for x in (d, *twins)]  # unseeded: each goes on with its stream
            for f in first[1:]:
                assert_same_obs(f, first[0], "reset after the end")
    # and their next (unseeded) episodes draw the same targets
    if iface == "torchrl":
        firsts = [x.env.reset() for x in (d, *twins)]
        firsts = [{k: td[k].numpy() for k in ("target",)} for td in firsts]
    elif iface in ("gym", "vector"):
        firsts = [x.env.reset()[0] for x in (d, *twins)]
    elif iface == "sb3":
        firsts = [dict(x.env.reset()) for x in (d, *twins)]
    else:
        firsts = [x.env.reset().observation for x in (d, *twins)]
    for f in firsts[1:]:
        assert_same_obs(f, firsts[0], "next episode")


# 6. the same numbers across interfaces -----------------------------------------------------

def _run(drv, a):
    first = drv.reset()
    steps = [drv.step(x) for x in a]
    obs = {k: np.stack([first[k]] + [s[0][k] for s in steps]) for k in first}
    return obs, *(np.stack([s[i] for s in steps]) for i in (1, 2, 3))


@pytest.mark.parametrize("task", ["cyclical", "p2p"])
@pytest.mark.parametrize("body", BODIES)
def test_every_interface_gives_the_same_numbers_from_the_same_seed_and_controls(body, task):
    """dm_control's float64 trajectory is the reference. cyclical: its whole 30 s episode,
    to the task's time limit, which every interface ends alike (truncated, never
    terminated); p2p: its first steps, each episode's targets drawn from the seed's stream.

    Every interface runs the task's own episode: an interface's own episode length
    (``max_episode_steps``, a StepCounter) cuts the same task short, while dm_control's
    ``time_limit`` makes another task (targets for that many steps), so those are not
    compared here but in the autoreset tests."""
    steps = T.TASKS[task].time_limit if task == "cyclical" else 5
    a = controls(body, steps, seed=2)
    ref_obs, ref_rew, ref_term, ref_trunc = _run(DM(body, task, seed=3), a)
    assert ref_obs["joint_pos"].dtype == np.float64
    assert np.ptp(ref_obs["tendon_length"], axis=0).max() > 1e-6  # it moved
    assert not ref_term.any() and ref_trunc[:, 0].tolist() == [False] * (steps - 1) + [task == "cyclical"]
    # float32: the TorchRL env, gymnasium, the vector env and SB3 return float32 observations
    # of the same float64 MuJoCo state (the same model stepped the same way, in mujoco.batch or
    # dm_control's Physics), so the difference is the rounding to float32, at most half a
    # float32 ulp: asserted as equality with dm_control's values cast to float32.
    ref32 = {k: v.astype(np.float32) for k, v in ref_obs.items()}
    runs = {"gym": Gym(body, task, seed=3), "vector": Vector(body, task, seed=3),
            "sb3": SB3(body, task, seed=3),
            # make_env's own seed gives a numpy Generator per simulation (tendon_rl.seeding),
            # not dm_control's RandomState(seed): its p2p targets are other draws. Given the
            # single env's stream through set_streams, it draws the same targets.
            "torchrl": TorchRL(body, task, seed=3, rngs=[np.random.RandomState(3)])}
    for name, drv in runs.items():
        obs, rew, term, trunc = _run(drv, a)
        assert all(v.dtype == np.float32 for v in obs.values()), name
        assert_same_obs(obs, ref32, name)
        np.testing.assert_array_equal(term, ref_term, err_msg=name)
        np.testing.assert_array_equal(trunc, ref_trunc, err_msg=name)
        if name in ("gym", "vector"):  # gymnasium's rewards are float64: dm_control's exactly
            assert rew.dtype == np.float64, name
            np.testing.assert_array_equal(rew, ref_rew, err_msg=name)
        else:  # SB3's and TorchRL's are float32: dm_control's rounded to float32
            assert rew.dtype == np.float32, name
            np.testing.assert_array_equal(rew, ref_rew.astype(np.float32), err_msg=name)
    if task == "p2p":
        # make_env(seed=3) as it comes: its targets are another stream's (see above), so they,
        # and the tracking reward, differ from dm_control's; the physics does not read the
        # target, so every other entry is the same, and each target is within the body's
        # target range, with the reward minus its squared error (to float32 rounding).
        obs, rew, term, trunc = _run(TorchRL(body, task, seed=3), a)
        for k in ref32:
            if k != "target":
                np.testing.assert_array_equal(obs[k], ref32[k], err_msg=k)
        assert (obs["target"] != ref32["target"]).any()
        reach = make_env("p2p", num_envs=1, seed=0, body=body).layout.target_range
        assert ((obs["target"] >= reach[:, 0] - 1e-6) & (obs["target"] <= reach[:, 1] + 1e-6)).all()
        err = -((obs["joint_pos"][1:].astype(np.float64) - obs["target"][:-1]) ** 2).sum(axis=-1)
        np.testing.assert_allclose(rew, err, rtol=1e-5, atol=1e-7)
        # both rewards lie in [-sum (|q| + |g|)^2, 0] for the same postures q and targets g in range
        bound = ((np.abs(obs["joint_pos"]).max(axis=(0, 1)) + np.abs(reach).max(axis=1)) ** 2).sum()
        assert (np.abs(rew - ref_rew) <= bound).all()
        np.testing.assert_array_equal(term, ref_term)
        np.testing.assert_array_equal(trunc, ref_trunc)


# the public pieces the interfaces share --------------------------------------------------------

def test_the_action_rules_and_the_batched_envs_public_api_refuse_bad_input_in_one_line():
    from tendon_rl.envs import ActionRules

    for bad in ([[0.0, 1.0]], [[1.0, 0.0]] * 2, [[0.0, np.nan]] * 2, [0.0, 1.0, 2.0], "wide"):
        with pytest.raises(ValueError, match=r"^ctrlrange must hold a finite \[low, high\] with low <= high for "
                                             r"each of the 2 actuators \(a, b\); got"):
            ActionRules(("a", "b"), bad)
    rules = ActionRules(("a", "b"), [[-1.0, 0.0], [0.0, 2.0]])
    np.testing.assert_array_equal(rules.clipped(np.array([[-1, 2], [0.5, 1], [-1, 2.5], [np.nan, 0]])),
                                  [False, True, True, True])
    with pytest.raises(ValueError, match=r"^action holds controls outside the actuators' control range "
                                         r"\(a \[-1, 0\], b \[0, 2\]\); make the env with clip_actions=True"):
        rules.check([0.5, 1.0], clip=False)
    env = make_env("p2p", num_envs=2, seed=0)
    with pytest.raises(ValueError, match=r"^streams must hold one random stream per simulation of ids \(2\); got 1$"):
        env.set_streams([0, 1], [np.random.RandomState(0)])
    with pytest.raises(ValueError, match=r"^ids must be simulations of this env, 0 to 1; got \[2\]$"):
        env.set_streams([2], [np.random.RandomState(0)])
    with pytest.raises(ValueError, match=r"^streams must be numpy Generators or RandomStates; got int$"):
        env.set_streams([0], [0])
    td = env.reset()
    td["action"] = torch.full((2, 3), 0.5)
    env.step(td)
    assert env.episode_steps.tolist() == [1, 1] and env.diverged.tolist() == [False, False]
    with pytest.raises(ValueError, match="read-only"):
        env.episode_steps[0] = 0
