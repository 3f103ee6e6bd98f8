"""The leg's conformance checks (TorchRL check_env_specs, gymnasium check_env, dm_env's
EnvironmentTestMixin) on every other body, and a G2P run of one through ``train``."""

import json
from pathlib import Path

import gymnasium
import numpy as np
import pytest
from absl.testing import absltest
from dm_env import test_utils
from gymnasium.utils.env_checker import check_env
from torchrl.envs.utils import check_env_specs

import tendon_rl  # noqa: F401  (registers the gymnasium ids)
from tendon_rl import feedback_targets, targets
from tendon_rl.envs import domain, make_env
from tendon_rl.envs import tasks as T
from tests.helpers import config

MJCF = str(Path(__file__).parent / "data" / "two_tendons.xml")
BODIES = {"myoelbow": "myoelbow", "motorfinger": "motorfinger", "myofinger": "myofinger",
          "mjcf": {"name": "mjcf", "path": MJCF}, "feedback_leg": "feedback_leg"}
# (joints, actuators' control range) of each, from its file
PARTS = {"myoelbow": (("r_elbow_flex",), (0.001, 1.0), 6), "motorfinger": (("IFadb", "IFmcp", "IFpip", "IFdip"), (-1.0, 0.0), 5),
         "myofinger": (("IFadb", "IFmcp", "IFpip", "IFdip"), (0.0, 1.0), 5), "mjcf": (("hinge",), (-1.0, 0.0), 2),
         "feedback_leg": (("Hip", "Knee"), (0.0, 1.0), 3)}
# Each body's control period, s: the paper's 100 Hz, but the feedback study's leg's 200 Hz.
CONTROL_DT = {"feedback_leg": 0.005}


@pytest.mark.parametrize("name", BODIES)
def test_torchrl_specs_hold_for_every_body(name):
    env = make_env("cyclical", stiffness=200.0, num_envs=2, seed=0, body=BODIES[name])
    check_env_specs(env)
    joints, (lo, hi), m = PARTS[name]
    assert env.action_spec.shape == (2, m)
    np.testing.assert_array_equal(env.action_spec.space.low, np.full((2, m), lo, np.float32))
    np.testing.assert_array_equal(env.action_spec.space.high, np.full((2, m), hi, np.float32))
    names = T.observation_names(env.layout, env.task)
    assert names["joint_pos"] == names["target"] == joints and len(names["tendon_length"]) == m
    assert env.control_dt == pytest.approx(CONTROL_DT.get(name, 0.01))
    with pytest.raises(ValueError, match="^task locomotion is the leg's"):
        make_env("locomotion", body=BODIES[name])


@pytest.mark.filterwarnings("ignore:.*Box observation space (minimum|maximum) value is")
@pytest.mark.parametrize("name", BODIES)
def test_gymnasium_check_env_holds_for_every_body(name):
    env = gymnasium.make("tendon_rl/TendonLegP2P-v0", body=BODIES[name], stiffness=200.0)
    check_env(env.unwrapped, skip_render_check=True)
    joints, (lo, hi), m = PARTS[name]
    assert env.action_space == gymnasium.spaces.Box(lo, hi, (m,), np.float32)
    assert env.observation_space["joint_pos"].shape == (len(joints),)
    env.reset(seed=0)
    assert env.step(np.full(m, hi + 0.5, np.float32))[4]["action_clipped"] is True
    env.close()


class _BodyConformance(test_utils.EnvironmentTestMixin):
    body = None

    def make_object_under_test(self):
        # 0.2 s episodes: the mixin's longer sequence crosses episode ends
        return domain.load("cyclical", stiffness=200.0, body=self.body, time_limit=0.2, random=0)

    def make_action_sequence(self):
        spec = self.environment.action_spec()
        yield from np.random.default_rng(0).uniform(spec.minimum, spec.maximum, size=(45, *spec.shape))

    def reference(self, layout, n):
        """The body's cyclical target: a sinusoid per joint within its target range, at 100 Hz."""
        return targets.sinusoids(layout.target_range, n, 0.01)

    def test_reward_tracks_the_bodys_target(self):
        env = self.environment
        layout = env.physics.layout
        ref = self.reference(layout, 20)
        step = env.reset()
        np.testing.assert_allclose(step.observation["target"], ref[0])
        action = env.action_spec().maximum
        for i in range(3):
            step = env.step(action)
            self.assertAlmostEqual(step.reward, -np.sum((step.observation["joint_pos"] - ref[i]) ** 2), places=12)


class MyoElbowConformanceTest(_BodyConformance, absltest.TestCase):
    body = "myoelbow"


class MotorFingerConformanceTest(_BodyConformance, absltest.TestCase):
    body = "motorfinger"


class MyoFingerConformanceTest(_BodyConformance, absltest.TestCase):
    body = "myofinger"


class MjcfConformanceTest(_BodyConformance, absltest.TestCase):
    body = {"name": "mjcf", "path": MJCF}


class FeedbackLegConformanceTest(_BodyConformance, absltest.TestCase):
    body = "feedback_leg"

    def reference(self, layout, n):
        """Its cyclical target: the study's fixed task (every feature 1), at 200 Hz."""
        return feedback_targets.cyclical(np.ones(10))[:n]


def test_a_g2p_run_on_an_mjcf_body_records_its_joints_and_the_baseline_of_holding_still(tmp_path):
    from tendon_rl import train

    cfg = config("algo=g2p", "body=mjcf", f"body.path={MJCF}", "stiffness=100", "seed=0", f"out={tmp_path}",
                 "algo.babbling_samples=500", "algo.epochs=1", "algo.attempt_samples=400", "algo.p2p_levels=2")
    record = train.run(cfg, tmp_path / "run")
    assert json.loads((tmp_path / "run" / "metrics.json").read_text())["rmse_cyclical"] == record["rmse_cyclical"]
    # holding qpos0 = 0 on the 0.8 rad sinusoid, the last 300 of its 400 samples
    t = np.arange(400) * 0.01
    want = np.sqrt(np.mean((0.8 * np.sin(2 * np.pi * 0.7 * t[100:])) ** 2))
    assert record["baseline_rmse_cyclical"] == {"hinge": pytest.approx(want, rel=1e-12),
                                                "mean": pytest.approx(want, rel=1e-12)}
    assert set(record["rmse_p2p"]) == set(record["baseline_rmse_p2p"]) == {"hinge", "mean"}
    assert record["rmse_cyclical"]["mean"] == record["rmse_cyclical"]["hinge"] > 0
    assert (tmp_path / "run" / "attempt_cyclical.png").exists()
    _the_attempts_recordings_are_named_by_the_body_and_hold_the_run(tmp_path / "run", record, t, want)


def _the_attempts_recordings_are_named_by_the_body_and_hold_the_run(run_dir, record, t, baseline):
    """Each attempt's .rrd, read back with rerun's reader: the joint against its target, the
    motors' controls, the tendons' lengths and forces, all named from the model; the
    recorded joint and target give the run's RMSE, and the springs' force is K (L - L0)."""
    import mujoco

    from tendon_rl.envs.model import make_model
    from tendon_rl.recording import read_scalars, summarize

    model = make_model(body={"name": "mjcf", "path": MJCF}, stiffness=100)
    rest = mujoco.MjData(model)  # at qpos0, where the springs rest
    mujoco.mj_forward(model, rest)
    for task in ("cyclical", "p2p"):
        path = run_dir / f"attempt_{task}.rrd"
        ents = set(summarize(path)["entities"])
        per = {"joints/hinge/achieved", "joints/hinge/target", "actuators/control/pull_front",
               "actuators/control/pull_back", "muscles/activation/pull_front", "muscles/activation/pull_back",
               "tendons/length/front", "tendons/length/back", "tendons/force/front", "tendons/force/back",
               "scalars/muscle_force", "scalars/spring_force", "scalars/elastic_energy", "world/link", "world/tendons"}
        assert {"/" + e for e in per} <= ents, sorted(ents)
        assert not any(e.startswith(("/joints/hip", "/tendons/force/T0")) for e in ents)
        times, q = read_scalars(path, "joints/hinge/achieved")
        _, goal = read_scalars(path, "joints/hinge/target")
        np.testing.assert_allclose(times, t, atol=1e-9)
        rmse = np.sqrt(np.mean((q[100:] - goal[100:]) ** 2))
        assert rmse == pytest.approx(record[f"rmse_{task}"]["hinge"], rel=1e-5)
        if task == "cyclical":
            np.testing.assert_allclose(goal, 0.8 * np.sin(2 * np.pi * 0.7 * t), atol=1e-6)
        for k, (actuator, tendon) in enumerate((("pull_front", "front"), ("pull_back", "back"))):
            control = read_scalars(path, f"actuators/control/{actuator}")[1]
            assert control.min() >= -1 and control.max() <= 0 and np.ptp(control) > 0
            # motors have no activation state: theirs is the control applied
            np.testing.assert_array_equal(read_scalars(path, f"muscles/activation/{actuator}")[1], control)
            length = read_scalars(path, f"tendons/length/{tendon}")[1]
            spring = read_scalars(path, "scalars/spring_force")[1][:, k]
            rest_length = rest.ten_length[model.tendon(tendon).id]
            np.testing.assert_allclose(spring, 100 * (length - rest_length), atol=1e-5)
        from rerun.chunk import RrdReader

        names = [c.to_record_batch().column("SeriesLines:names").to_pylist()
                 for c in RrdReader(str(path)).stream().filter(content="/scalars/spring_force")
                 if "SeriesLines:names" in c.to_record_batch().schema.names]
        assert names == [[["spring_force front", "spring_force back"]]]


def test_ppo_on_a_tracking_task_of_another_body_sees_its_joints_and_target_and_gets_the_tracking_reward():
    from tendon_rl import train
    from tendon_rl.algos.configs import PPOConfig
    from tendon_rl.algos.ppo.trainer import PPO

    ppo = PPO(PPOConfig(total_steps=64, rollout=64), [100.0], [0], task="cyclical",
              body={"name": "mjcf", "path": MJCF})
    ppo.rollouts.start()
    batch = ppo.rollouts.collect(64)
    obs, nxt = batch["observation"][0].double(), batch["next", "observation"][0].double()
    assert obs.shape == (64, 3)  # joint_pos, joint_vel, target of the one hinge
    # the reward of step t: minus the squared error of the posture it reached to the target it saw
    np.testing.assert_allclose(batch["next", "reward"][0, :, 0].numpy(), -((nxt[:, 0] - obs[:, 2]) ** 2).numpy(),
                               rtol=1e-5, atol=1e-9)
    np.testing.assert_allclose(obs[:, 2].numpy(), targets.sinusoids([[-1.0, 1.0]], 64, 0.01)[:, 0], rtol=1e-6)
    with pytest.raises(Exception, match="^task=locomotion is the leg's; body=mjcf runs task=cyclical or p2p$"):
        train.validate(config("algo=ppo", "body=mjcf", f"body.path={MJCF}"))


def test_sac_on_a_tracking_task_of_another_body_reports_its_rmse_against_holding_still(tmp_path):
    """A tiny SAC run on the MJCF body's cyclical task ends with one deterministic episode:
    its return, the RMSE per joint of the reached postures, and that of holding qpos0 = 0."""
    from tendon_rl import train

    cfg = config("algo=sac", "body=mjcf", f"body.path={MJCF}", "task=cyclical", "stiffness=100", f"out={tmp_path}",
                 "algo.total_frames=200", "algo.frames_per_batch=100", "algo.init_random_frames=100",
                 "algo.batch_size=32", "algo.hidden=[16,16]")
    record = train.run(cfg, tmp_path / "run")
    # holding 0 on the 0.8 rad, 0.7 Hz sinusoid of the 30 s episode, its last 75 %
    t = np.arange(3000) * 0.01
    want = np.sqrt(np.mean((0.8 * np.sin(2 * np.pi * 0.7 * t[750:])) ** 2))
    assert record["baseline_rmse"] == {"hinge": pytest.approx(want, rel=1e-6), "mean": pytest.approx(want, rel=1e-6)}
    rmse = record["eval_rmse"]["hinge"]
    assert record["eval_rmse"]["mean"] == rmse and 0 < rmse < 2
    # its return sums minus the squared error of every step, the last 75 % of which the RMSE holds
    assert -record["eval_return"] >= 2250 * rmse**2 * (1 - 1e-6)
    assert json.loads((tmp_path / "run" / "metrics.json").read_text())["eval_rmse"] == record["eval_rmse"]
    # The episode's recording, as G2P's attempts': its joint and target give the RMSE, its rewards the return.
    from tendon_rl.recording import read_scalars

    path = tmp_path / "run" / "eval_episode.rrd"
    times, q = read_scalars(path, "joints/hinge/achieved")
    goal = read_scalars(path, "joints/hinge/target")[1]
    np.testing.assert_allclose(times, t, atol=1e-9)
    np.testing.assert_allclose(goal, 0.8 * np.sin(2 * np.pi * 0.7 * t), atol=1e-6)
    assert np.sqrt(np.mean((q[750:] - goal[750:]) ** 2)) == pytest.approx(rmse, rel=1e-5)
    assert read_scalars(path, "scalars/reward")[1].sum() == pytest.approx(record["eval_return"], rel=1e-5)
    for actuator in ("pull_front", "pull_back"):
        control = read_scalars(path, f"actuators/control/{actuator}")[1]
        assert control.min() >= -1 and control.max() <= 0
