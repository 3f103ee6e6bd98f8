"""The gymnasium vector env over mujoco.batch, against gymnasium's own SyncVectorEnv of
single envs (the reference: same seeds and actions, the same data step for step, across
autoresets), gymnasium's checks and vector wrappers, and a CleanRL-style training loop."""

from __future__ import annotations

import warnings

import gymnasium
import numpy as np
import pytest
import torch
from gymnasium.utils import env_checker
from gymnasium.utils.env_checker import data_equivalence
from gymnasium.vector import AutoresetMode, SyncVectorEnv, VectorEnv
from gymnasium.vector.utils import batch_space

import tendon_rl  # noqa: F401  (registers the ids)
from tendon_rl.envs.vector import TendonLegVectorEnv

LOCO = "tendon_rl/TendonLegLocomotion-v0"
P2P = "tendon_rl/TendonLegP2P-v0"
# K = 1e6 with the published Euler step diverges in its first steps: a termination.
DIVERGING = 1e6


def make_pair(env_id, stiffness, autoreset_mode=AutoresetMode.NEXT_STEP, **kwargs):
    """Our vector env and gymnasium's SyncVectorEnv of single envs, one per stiffness."""
    fast = gymnasium.make_vec(env_id, num_envs=len(stiffness), vectorization_mode="vector_entry_point",
                              stiffness=list(stiffness), autoreset_mode=autoreset_mode, **kwargs)
    ref = SyncVectorEnv([lambda k=k: gymnasium.make(env_id, stiffness=k, **kwargs) for k in stiffness],
                        autoreset_mode=autoreset_mode)
    return fast, ref


def assert_same(a, b, what):
    assert data_equivalence(a, b, exact=True), f"{what}:\n{a}\n!=\n{b}"


def actions(n_steps, n_envs, seed=0):
    # Some activations outside [0, 1]: both clip them, and say so in info["action_clipped"].
    return np.random.default_rng(seed).uniform(-0.05, 1.05, size=(n_steps, n_envs, 3)).astype(np.float32)


def test_make_vec_gives_one_batched_vector_env_with_the_single_envs_spaces():
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # make_vec warns about missing autoreset metadata
        envs = gymnasium.make_vec(LOCO, num_envs=4, vectorization_mode="vector_entry_point", stiffness=[0, 1, 2, 3])
    single = gymnasium.make(LOCO)
    assert isinstance(envs, VectorEnv) and isinstance(envs.unwrapped, TendonLegVectorEnv)
    assert envs.num_envs == 4 and envs.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    assert envs.single_observation_space == single.observation_space
    assert envs.single_action_space == single.action_space
    assert envs.observation_space == batch_space(single.observation_space, 4)
    assert envs.action_space == batch_space(single.action_space, 4)
    assert "diverged" not in envs.single_observation_space.spaces  # it is in infos
    np.testing.assert_array_equal(envs.unwrapped.stiffness, [0, 1, 2, 3])
    # One mujoco.batch holds the four simulations, with its per-simulation stiffness.
    assert envs.unwrapped._core.sim.nsim == 4
    np.testing.assert_array_equal(envs.unwrapped._core.sim.expanded("tendon_stiffness")[:, 0], [0, 1, 2, 3])
    # A number is every sub-environment's stiffness; the vector entry point is the default.
    envs = gymnasium.make_vec(LOCO, num_envs=3, stiffness=7000)
    assert isinstance(envs.unwrapped, TendonLegVectorEnv)
    np.testing.assert_array_equal(envs.unwrapped.stiffness, [7000] * 3)
    assert envs.spec.kwargs["stiffness"] == 7000 and envs.spec.kwargs["num_envs"] == 3


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
@pytest.mark.parametrize("env_id", [LOCO, P2P])
def test_steps_as_a_sync_vector_env_of_single_envs_across_autoresets(env_id, mode):
    # A diverging K ends its episodes early (terminated), max_episode_steps the others
    # (truncated): every sub-environment autoresets at least once, p2p drawing its next
    # targets and locomotion its next reset noise from the stream its seed started.
    stiffness = [5000, DIVERGING, 2000]
    fast, ref = make_pair(env_id, stiffness, mode, max_episode_steps=25)
    assert_same(fast.reset(seed=7), ref.reset(seed=7), "reset")
    ended = np.zeros(3, int)
    for t, a in enumerate(actions(60, 3)):
        out, want = fast.step(a), ref.step(a)
        for name, x, y in zip(("obs", "reward", "terminated", "truncated", "infos"), out, want):
            assert_same(x, y, f"step {t} {name}")
        assert out[1].dtype == want[1].dtype and out[2].dtype == want[2].dtype == bool
        ended += out[2] | out[3]
    assert ended[0] >= 2 and ended[1] >= 10 and ended[2] >= 2
    # reset(seed=None) goes on with each stream; a list gives a seed each.
    assert_same(fast.reset(), ref.reset(), "unseeded reset")
    assert_same(fast.reset(seed=[3, None, 5]), ref.reset(seed=[3, None, 5]), "seed list")
    assert_same(fast.step(actions(1, 3)[0]), ref.step(actions(1, 3)[0]), "step after")


def test_the_task_time_limit_truncates_and_autoresets_as_the_single_env():
    fast, ref = make_pair(LOCO, [5000, 0])
    assert_same(fast.reset(seed=1), ref.reset(seed=1), "reset")
    limit = tendon_rl.envs.TASKS["locomotion"].time_limit
    for t, a in enumerate(actions(limit + 2, 2)):
        out, want = fast.step(a), ref.step(a)
        assert_same(out, want, f"step {t}")
        assert out[3].all() == (t == limit - 1) and not out[2].any()


def test_disabled_autoreset_and_reset_mask_as_sync():
    fast, ref = make_pair(P2P, [0, DIVERGING], AutoresetMode.DISABLED)
    assert_same(fast.reset(seed=0), ref.reset(seed=0), "reset")
    out = fast.step(actions(1, 2)[0])
    assert_same(out, ref.step(actions(1, 2)[0]), "step")
    assert out[2].tolist() == [False, True]
    with pytest.raises(ValueError, match=r"sub-environments \[1\] ended their episode.*reset_mask"):
        fast.step(actions(1, 2)[0])
    mask = np.array([False, True])
    assert_same(fast.reset(options={"reset_mask": mask}), ref.reset(options={"reset_mask": mask}), "masked reset")
    assert_same(fast.step(actions(1, 2, seed=1)[0]), ref.step(actions(1, 2, seed=1)[0]), "step after")


def test_gymnasium_checks_and_vector_wrappers():
    envs = gymnasium.make_vec(P2P, num_envs=1, vectorization_mode="vector_entry_point", stiffness=2000)
    # The checks of gymnasium's env_checker that apply to a vector env (gymnasium 1.4
    # has no vector-env checker of its own; check_returned_data_not_reused names SAME_STEP).
    env_checker.check_observation_space(envs.observation_space)
    env_checker.check_action_space(envs.action_space)
    env_checker.check_reset_return_type(envs)
    env_checker.check_reset_seed_determinism(envs)
    env_checker.check_returned_data_not_reused(envs)
    # gymnasium's vector wrappers read the autoreset mode (VectorObservationWrapper refuses
    # SAME_STEP; RecordEpisodeStatistics follows it).
    envs = gymnasium.make_vec(LOCO, num_envs=2, stiffness=[5000, DIVERGING], max_episode_steps=5)
    envs = gymnasium.wrappers.vector.RecordEpisodeStatistics(
        gymnasium.wrappers.vector.NormalizeObservation(gymnasium.wrappers.vector.FlattenObservation(envs)))
    obs, _ = envs.reset(seed=0)
    assert obs.shape == (2, 17 + 9) and obs.dtype == np.float32  # + muscle, spring force, energy
    episodes = []
    for a in actions(12, 2):
        obs, reward, terminated, truncated, infos = envs.step(a)
        assert obs in envs.observation_space
        if "episode" in infos:
            episodes += [int(n) for n in infos["episode"]["l"][infos["_episode"]]]
    assert sorted(set(episodes)) == [1, 5]  # the diverging K ends at once, the other at the limit
    with pytest.raises(ValueError, match="NEXT_STEP or DISABLED"):
        gymnasium.wrappers.vector.FlattenObservation(gymnasium.make_vec(LOCO, num_envs=2, autoreset_mode="SameStep"))


def test_cleanrl_style_loop():
    # CleanRL's ppo_continuous_action loop, cut short: vector wrappers, a torch Gaussian
    # policy, next_obs/next_done bookkeeping under NEXT_STEP autoreset, GAE, an update.
    n, steps = 8, 32
    envs = gymnasium.make_vec(LOCO, num_envs=n, stiffness=np.linspace(0, 20000, n).tolist(), max_episode_steps=20)
    envs = gymnasium.wrappers.vector.RecordEpisodeStatistics(gymnasium.wrappers.vector.ClipAction(
        gymnasium.wrappers.vector.FlattenObservation(envs)))
    torch.manual_seed(0)
    obs_dim, act_dim = envs.single_observation_space.shape[0], envs.single_action_space.shape[0]
    actor = torch.nn.Sequential(torch.nn.Linear(obs_dim, 16), torch.nn.Tanh(), torch.nn.Linear(16, act_dim))
    critic = torch.nn.Sequential(torch.nn.Linear(obs_dim, 16), torch.nn.Tanh(), torch.nn.Linear(16, 1))
    log_std = torch.nn.Parameter(torch.full((act_dim,), -1.0))
    opt = torch.optim.Adam([*actor.parameters(), *critic.parameters(), log_std], lr=1e-3)
    next_obs, _ = envs.reset(seed=0)
    next_obs, next_done = torch.tensor(next_obs), torch.zeros(n)
    buf = {k: [] for k in ("obs", "act", "logp", "rew", "done", "value")}
    returns, own_returns, running = [], [], np.zeros(n)
    for _ in range(steps):
        with torch.no_grad():
            dist = torch.distributions.Normal(actor(next_obs), log_std.exp())
            a = dist.sample()
            buf["value"].append(critic(next_obs).squeeze(1))
        buf["obs"].append(next_obs), buf["act"].append(a), buf["done"].append(next_done)
        buf["logp"].append(dist.log_prob(a).sum(1))
        obs, reward, terminated, truncated, infos = envs.step(a.numpy())
        # NEXT_STEP: a step whose previous step ended an episode is the reset (reward 0).
        running = np.where(next_done.numpy().astype(bool), 0.0, running) + reward
        done = terminated | truncated
        own_returns += running[done].tolist()
        if "episode" in infos:
            returns += infos["episode"]["r"][infos["_episode"]].tolist()
        buf["rew"].append(torch.tensor(reward, dtype=torch.float32))
        next_obs, next_done = torch.tensor(obs), torch.tensor(done, dtype=torch.float32)
    b = {k: torch.stack(v) for k, v in buf.items()}
    assert b["obs"].shape == (steps, n, obs_dim) and torch.isfinite(b["obs"]).all()
    # Every sub-environment ran an episode of 20 steps; the episode returns gymnasium's
    # RecordEpisodeStatistics reports are the sums the loop made itself.
    assert len(returns) == n and np.allclose(sorted(returns), sorted(own_returns), rtol=1e-5)
    with torch.no_grad():
        last = critic(next_obs).squeeze(1)
    adv, gae = torch.zeros(steps, n), torch.zeros(n)
    for t in reversed(range(steps)):
        nonterm = 1.0 - (next_done if t == steps - 1 else b["done"][t + 1])
        nxt = last if t == steps - 1 else b["value"][t + 1]
        delta = b["rew"][t] + 0.99 * nxt * nonterm - b["value"][t]
        adv[t] = gae = delta + 0.99 * 0.95 * nonterm * gae
    dist = torch.distributions.Normal(actor(b["obs"]), log_std.exp())
    ratio = (dist.log_prob(b["act"]).sum(-1) - b["logp"]).exp()
    loss = -(ratio * adv).mean() + ((critic(b["obs"]).squeeze(-1) - (adv + b["value"])) ** 2).mean()
    before = [p.detach().clone() for p in actor.parameters()]
    opt.zero_grad(), loss.backward(), opt.step()
    assert torch.isfinite(loss) and any(not torch.equal(p, q) for p, q in zip(actor.parameters(), before))


@pytest.mark.parametrize("kwargs, message", [
    (dict(stiffness=[1, 2]), "stiffness must be a number or a list of num_envs=3"),
    (dict(stiffness=-1), "stiffness must be a finite number >= 0"),
    (dict(autoreset_mode="Sometimes"), "autoreset_mode must be one of NextStep, SameStep, Disabled"),
    (dict(max_episode_steps=0), "max_episode_steps must be None or an integer >= 1"),
    (dict(render_mode="rgb_array"), "render_mode must be None for the vector env"),
])
def test_bad_arguments_are_one_line_errors(kwargs, message):
    with pytest.raises(ValueError, match=message):
        gymnasium.make_vec(LOCO, num_envs=3, **kwargs)


def test_bad_actions_are_errors_before_the_state_changes():
    envs = gymnasium.make_vec(LOCO, num_envs=3, stiffness=5000)
    with pytest.raises(ValueError, match="call reset"):
        envs.step(np.zeros((3, 3)))
    first, _ = envs.reset(seed=0)
    with pytest.raises(ValueError, match=r"action must have shape \(3, 3\).*for each of 3 simulations; got shape \(3,\)"):
        envs.step(np.zeros(3))
    with pytest.raises(ValueError, match="NaN or Inf"):
        envs.step(np.full((3, 3), np.nan))
    # Nothing was stepped: the first step is the first step of a fresh reset's episode.
    ref = gymnasium.make_vec(LOCO, num_envs=3, stiffness=5000)
    ref.reset(seed=0)
    assert_same(envs.step(np.full((3, 3), 0.5)), ref.step(np.full((3, 3), 0.5)), "first step")


def test_sb3_adapter_steps_as_sb3s_dummy_vec_env_and_trains():
    sb3 = pytest.importorskip("stable_baselines3", reason="stable-baselines3 is the 'bench' extra")
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from tendon_rl.envs.sb3 import make_vec_env

    stiffness = [5000, DIVERGING, 2000]
    fast = make_vec_env("locomotion", num_envs=3, stiffness=stiffness, max_episode_steps=15)
    ref = DummyVecEnv([lambda k=k: gymnasium.make(LOCO, stiffness=k, max_episode_steps=15) for k in stiffness])
    fast.seed(4), ref.seed(4)
    assert_same(fast.reset(), ref.reset(), "reset")
    ended = 0
    for t, a in enumerate(actions(40, 3)):
        fast.step_async(a), ref.step_async(a)
        out, want = fast.step_wait(), ref.step_wait()
        assert_same(out, want, f"step {t}")  # incl. terminal_observation and TimeLimit.truncated
        assert out[1].dtype == want[1].dtype == np.float32
        ended += out[2].sum()
    assert ended >= 2 + 10 + 2
    assert_same(fast.reset(), ref.reset(), "unseeded reset")
    # SB3's own pieces on top: VecNormalize with its defaults, PPO's MultiInputPolicy.
    venv = VecNormalize(make_vec_env("locomotion", num_envs=4, stiffness=5000, max_episode_steps=50))
    model = sb3.PPO("MultiInputPolicy", venv, n_steps=32, batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.learn(256)
    assert model.num_timesteps == 256
    assert venv.obs_rms["joint_pos"].count > 256  # it normalised the observations it saw
    with pytest.raises(ValueError, match="task must be one of"):
        make_vec_env("run")
