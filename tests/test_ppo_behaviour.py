"""PPO's pieces against their formulas, written here (the spec's agent: gamma 0.99, GAE
lambda 0.95, clip 0.2 for the ratio and the value, value loss 0.5 x baselines' 0.5 (v - R)^2,
entropy bonus 0.01), on hand-made inputs; and a short seeded training that must learn an
easy task through the real update."""

import math

import numpy as np
import pytest
import torch
from tensordict import TensorDict
from torchrl.envs.utils import ExplorationType, set_exploration_type

from tendon_rl.algos.ppo import PPO, PPOConfig

GAMMA, LAMBDA, CLIP, VALUE_COEF, ENTROPY = 0.99, 0.95, 0.2, 0.5, 0.01


def _ppo(**kw):
    return PPO(PPOConfig(**kw), [5000.0, 0.0], [0, 1])


def _values(ppo, obs):
    with torch.no_grad():
        return ppo.critic(TensorDict(observation=obs, batch_size=obs.shape[:2]))["state_value"][..., 0]


def test_gae_on_a_hand_made_rollout_is_the_reference_recursion():
    ppo = _ppo()
    g = torch.Generator().manual_seed(0)
    R, T = 2, 7
    obs, nxt = torch.randn(R, T, 8, generator=g), torch.randn(R, T, 8, generator=g)
    reward = torch.randn(R, T, generator=g)
    terminated = torch.zeros(R, T, dtype=torch.bool)
    truncated = torch.zeros(R, T, dtype=torch.bool)
    terminated[0, 2] = True  # run 0 ends at t = 2: no bootstrap, no trace across
    truncated[1, 3] = True  # run 1 is cut at t = 3: bootstrap from its next state, no trace across
    done = terminated | truncated
    td = TensorDict({"observation": obs, "next": {"observation": nxt, "reward": reward[..., None],
                                                  "done": done[..., None], "terminated": terminated[..., None],
                                                  "truncated": truncated[..., None]}}, batch_size=[R, T])
    with torch.no_grad():
        ppo.gae(td)
    v, v_next = _values(ppo, obs).double(), _values(ppo, nxt).double()
    want = torch.zeros(R, T, dtype=torch.float64)
    for r in range(R):
        running = 0.0
        for t in reversed(range(T)):
            delta = reward[r, t] + GAMMA * v_next[r, t] * (not terminated[r, t]) - v[r, t]
            running = delta + GAMMA * LAMBDA * (not done[r, t]) * running
            want[r, t] = running
    torch.testing.assert_close(td["advantage"][..., 0].double(), want, rtol=1e-5, atol=1e-5)
    torch.testing.assert_close(td["value_target"][..., 0].double(), want + v, rtol=1e-5, atol=1e-5)


def _loss_inputs(ppo, ratio, advantage, value_offset, value_target):
    """A batch whose new/old probability ratio, advantage, old value and return are given."""
    R, T = ratio.shape
    g = torch.Generator().manual_seed(1)
    obs, action = torch.randn(R, T, 8, generator=g), torch.rand(R, T, 3, generator=g)
    mlp = ppo.actor.module[0].module[0].module
    log_std = ppo.actor.module[0].module[1].module.log_std.detach()
    with torch.no_grad():
        loc = mlp(obs)
    std = log_std.exp()[:, None, :]
    log_prob = (-0.5 * ((action - loc) / std) ** 2 - std.log() - 0.5 * math.log(2 * math.pi)).sum(-1)
    v = _values(ppo, obs)
    td = TensorDict(observation=obs, action=action, action_log_prob=log_prob - ratio.log(),
                    advantage=advantage[..., None], state_value=(v + value_offset)[..., None],
                    value_target=value_target[..., None], batch_size=[R, T])
    return td, v, std


@pytest.mark.parametrize("done", [0.0, 0.5])
def test_the_clipped_surrogate_value_clipping_and_entropy_are_their_formulas(done):
    """At the start (clip 0.2) and half-way (baselines' cliprange annealed with the
    learning rate: 0.1 for the ratio AND the value), the loss terms are their formulas."""
    ppo = _ppo()
    clip = CLIP * (1 - done)
    ppo._anneal(int(ppo.updates * done))
    ratio = torch.tensor([[0.5, 0.9, 1.1, 1.5, 0.7, 1.3], [1.0, 0.75, 1.25, 2.0, 0.85, 1.19]])
    adv = torch.tensor([[1.0, -2.0, 1.0, -1.0, -0.5, 2.0], [0.3, 1.0, -1.0, 1.0, -1.0, 1.0]])
    offset = torch.tensor([[0.5, -0.5, 0.1, -0.1, 0.3, -0.3], [0.0, 1.0, -1.0, 0.25, -0.25, 0.05]])
    ret = torch.tensor([[1.0, -1.0, 0.0, 2.0, -2.0, 0.5], [0.2, -0.3, 0.4, -0.5, 1.5, -1.5]])
    td, v, std = _loss_inputs(ppo, ratio, adv, offset, ret)
    out = ppo.loss(td)
    surrogate = -torch.minimum(ratio * adv, ratio.clamp(1 - clip, 1 + clip) * adv)
    torch.testing.assert_close(out["loss_objective"].reshape(2, -1), surrogate, rtol=1e-4, atol=1e-5)
    v_old = v + offset

    def critic(c):
        v_clipped = v_old + (v - v_old).clamp(-c, c)
        return VALUE_COEF * 0.5 * torch.maximum((v - ret) ** 2, (v_clipped - ret) ** 2)

    torch.testing.assert_close(out["loss_critic"].reshape(2, -1), critic(clip), rtol=1e-4, atol=1e-5)
    if done:  # the inputs tell the clips apart: the value clip left at 0.2 would give other terms
        assert not torch.allclose(critic(CLIP), critic(clip), rtol=1e-4, atol=1e-5)
    entropy = (0.5 + 0.5 * math.log(2 * math.pi) + std.log()).sum(-1).expand(2, 6)
    torch.testing.assert_close(out["loss_entropy"].reshape(2, -1), -ENTROPY * entropy, rtol=1e-4, atol=1e-6)


def test_the_entropy_term_has_the_configured_weight_and_rewards_spread():
    ppo = _ppo(entropy=0.03, log_std_init=-0.5)
    ones = torch.ones(2, 4)
    td, _, std = _loss_inputs(ppo, ones, ones, 0 * ones, ones)
    entropy = (0.5 + 0.5 * math.log(2 * math.pi) + std.log()).sum(-1).expand(2, 4)
    out = ppo.loss(td)
    torch.testing.assert_close(out["loss_entropy"].reshape(2, -1), -0.03 * entropy, rtol=1e-4, atol=1e-6)
    # Minimising it widens the policy: its gradient on log_std is negative.
    log_std = ppo.actor.module[0].module[1].module.log_std
    (grad,) = torch.autograd.grad(out["loss_entropy"].sum(), log_std)
    assert (grad < 0).all()


def test_a_short_seeded_training_learns_an_easy_task_through_the_real_update():
    """A one-step task: reward -|a - 0.8|^2 whatever the observation. Ten updates of the
    published agent (the real GAE, loss, per-run clipping and Adam) must raise the mean
    reward of its sampled actions by at least 1, in every run (from about -4.9)."""
    ppo = PPO(PPOConfig(), [5000.0, 0.0, 2000.0], [0, 1, 2])
    g = torch.Generator().manual_seed(3)
    R, T = 3, 256
    rewards = []
    for update in range(10):
        obs = torch.randn(R, T, 8, generator=g)
        with torch.no_grad(), set_exploration_type(ExplorationType.RANDOM):
            td = ppo.actor(TensorDict(observation=obs, batch_size=[R, T]))
        reward = -((td["action"] - 0.8) ** 2).sum(-1)
        ones = torch.ones(R, T, 1, dtype=torch.bool)
        td["next"] = TensorDict(observation=torch.randn(R, T, 8, generator=g), reward=reward[..., None],
                                done=ones, terminated=ones, truncated=~ones, batch_size=[R, T])
        rewards.append(reward.mean(1))
        ppo.update(td, update)
    first, last = rewards[0].numpy(), rewards[-1].numpy()
    assert np.all(last - first > 1.0), (first, last)


def test_advantages_are_normalised_per_run_before_the_loss():
    """One update of one minibatch holding the whole rollout: the gradient it leaves equals
    the gradient of the loss (each run's mean, summed over runs) on advantages normalised
    by hand, per run: (A - mean A) / (std A + 1e-8), std with Bessel's correction."""
    R, T = 2, 64
    ppo = PPO(PPOConfig(rollout=T, minibatch=T, epochs=1, max_grad_norm=1e6), [5000.0, 0.0], [0, 1])
    g = torch.Generator().manual_seed(4)
    obs = torch.randn(R, T, 8, generator=g)
    with torch.no_grad(), set_exploration_type(ExplorationType.RANDOM):
        td = ppo.actor(TensorDict(observation=obs, batch_size=[R, T]))
    # Rewards far from 0 and unlike per run, so that centring and scaling both matter.
    reward = 3.0 + torch.tensor([[1.0], [4.0]]) * torch.randn(R, T, generator=g)
    done = torch.zeros(R, T, 1, dtype=torch.bool)
    done[:, 15::16] = True
    td["next"] = TensorDict(observation=torch.randn(R, T, 8, generator=g), reward=reward[..., None],
                            done=done, terminated=done, truncated=torch.zeros_like(done), batch_size=[R, T])
    ref = td.clone()
    with torch.no_grad():
        ppo.gae(ref)
    adv = ref["advantage"]
    assert (adv.mean(1).abs() > 0.5).all()  # the centring is not a no-op
    ref["advantage"] = (adv - adv.mean(1, keepdim=True)) / (adv.std(1, keepdim=True) + 1e-8)
    ppo._anneal(0)
    out = ppo.loss(ref)
    total = sum(out[k].reshape(R, -1).mean(1).sum() for k in ("loss_objective", "loss_critic", "loss_entropy"))
    want = torch.autograd.grad(total, ppo.params)
    ppo.update(td, 0)
    for p, w in zip(ppo.params, want):
        torch.testing.assert_close(p.grad, w, rtol=1e-4, atol=1e-6)
