"""The learning half of PPO for a group of runs: their actor, critic, loss and Adam, and the update.

The batched trainer (:mod:`.trainer`) splits its runs into contiguous groups, one
:class:`Learner` (and one env) each, and collects and updates the groups at once, each
on its own thread: torch releases the GIL in its kernels, so on one intra-op thread per
group the work uses every core, where one group's update left all but one idle. A group is a batch of runs
like any other, and nothing in a run's update depends on which runs share its batch,
so a run learns the same, bit for bit, in any grouping.
"""

from __future__ import annotations

import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule, TensorDictSequential
from torchrl.modules import ProbabilisticActor, ValueOperator
from torchrl.objectives import ClipPPOLoss
from torchrl.objectives.value import GAE

from tendon_rl.algos.configs import PPOConfig
from tendon_rl.algos.ensemble import EnsembleMLP
from tendon_rl.algos.ppo.policy import NoiseStream, RunNormal, StateIndependentScale


def per_run_clip_(params, max_norm: float) -> torch.Tensor:
    """Clip each run's gradient norm (over all its parameters) to ``max_norm``; its norms ``[R]``."""
    grads = [p.grad for p in params if p.grad is not None]
    norms = torch.sqrt(sum(g.pow(2).reshape(g.shape[0], -1).sum(1) for g in grads))
    factor = (max_norm / (norms + 1e-6)).clamp(max=1.0)
    for g in grads:
        g.mul_(factor.reshape(-1, *[1] * (g.dim() - 1)))
    return norms


class Learner:
    """Actor, critic, TorchRL's ``GAE`` and ``ClipPPOLoss``, and Adam of the runs whose
    generators are given (``init``, ``noise``, ``shuffle``: one per run), for observations of
    ``n_obs`` values and ``n_act`` actions within ``action_spec``."""

    # What the loss reads of a batch (GAE's outputs included)
    LOSS_KEYS = ("observation", "action", "action_log_prob", "advantage", "value_target", "state_value")

    def __init__(self, cfg: PPOConfig, generators: dict[str, list[torch.Generator]], n_obs: int, n_act: int,
                 action_spec, updates: int):
        self.cfg, self.updates, self.shuffle = cfg, updates, generators["shuffle"]
        self.runs = R = len(self.shuffle)
        self.noise = NoiseStream(generators["noise"], cfg.rollout)
        sizes, init = [n_obs, *cfg.hidden], generators["init"]
        # (kernel "blas": PPO's numbers, Fig. 6 at n = 50 among them, were recorded with it; its
        # shapes are checked alone and in a batch on 1 and 2 threads: tests/test_batch_independence.py)
        self.mlp = EnsembleMLP(init, (*sizes, n_act), "tanh", None, "orthogonal", 0.01, kernel="blas")
        self.scale = StateIndependentScale(R, n_act, cfg.log_std_init)
        actor_net = TensorDictSequential(
            TensorDictModule(self.mlp, in_keys=["observation"], out_keys=["loc"]),
            TensorDictModule(self.scale, in_keys=["loc"], out_keys=["loc", "scale"]))
        self.actor = ProbabilisticActor(actor_net, in_keys=["loc", "scale"], distribution_class=RunNormal,
                                        distribution_kwargs={"noise": self.noise},
                                        return_log_prob=True, spec=action_spec)
        self.critic = ValueOperator(EnsembleMLP(init, (*sizes, 1), "tanh", None, "orthogonal", 1.0, kernel="blas"),
                                    in_keys=["observation"])
        self.gae = GAE(gamma=cfg.gamma, lmbda=cfg.lmbda, value_network=self.critic, average_gae=False)
        # Per-sample terms (reduction "none"): each run's mean, summed over runs, so every
        # run's gradient is exactly what it would be alone. Value loss as baselines:
        # value_coef * 0.5 * max((v - R)^2, (v_clipped - R)^2).
        self.loss = ClipPPOLoss(self.actor, self.critic, clip_epsilon=cfg.clip, entropy_coeff=cfg.entropy,
                                critic_coeff=cfg.value_coef * 0.5, loss_critic_type="l2", clip_value=True,
                                normalize_advantage=False, reduction="none", functional=False)
        self.params = list(self.actor.parameters()) + list(self.critic.parameters())
        self.optimizer = torch.optim.Adam(self.params, lr=cfg.lr, eps=cfg.adam_eps, foreach=True)

    def anneal(self, update: int) -> None:
        # baselines' cliprange anneals both clips: the ratio's and the value's. TorchRL's
        # clip_value is a buffer of its own, copied from clip_epsilon only when the loss
        # is built, so it must be set here too (it stayed at 0.2 before numerics 2).
        frac = 1.0 - update / self.updates if self.cfg.anneal else 1.0
        for group in self.optimizer.param_groups:
            group["lr"] = self.cfg.lr * frac
        self.loss.clip_epsilon.fill_(self.cfg.clip * frac)
        self.loss.clip_value.fill_(self.cfg.clip * frac)

    def update(self, batch: TensorDict, update: int) -> dict[str, float]:
        """One PPO update of every run of the group on its rollout ``[R, rollout]``; the
        mean over runs and minibatches of each loss term and of the gradient norm."""
        c, R = self.cfg, self.runs
        self.anneal(update)
        with torch.no_grad():
            self.gae(batch)
        n = batch.shape[1]
        rows = torch.arange(R)[:, None]
        data = batch.select(*self.LOSS_KEYS)
        logs = {"loss_objective": 0.0, "loss_critic": 0.0, "loss_entropy": 0.0, "grad_norm": 0.0}
        steps = 0
        for _ in range(c.epochs):
            order = torch.stack([torch.randperm(n, generator=g) for g in self.shuffle])
            shuffled = data[rows, order]  # one gather per epoch; its minibatches are slices
            for start in range(0, n, c.minibatch):
                mb = shuffled[:, start:start + c.minibatch]
                adv = mb["advantage"]
                mb["advantage"] = (adv - adv.mean(1, keepdim=True)) / (adv.std(1, keepdim=True) + 1e-8)
                out = self.loss(mb)
                terms = {k: out[k].reshape(R, -1).mean(1) for k in ("loss_objective", "loss_critic", "loss_entropy")}
                total = sum(t.sum() for t in terms.values())
                self.optimizer.zero_grad(set_to_none=True)
                total.backward()
                norms = per_run_clip_(self.params, c.max_grad_norm)
                self.optimizer.step()
                for k, t in terms.items():
                    logs[k] += float(t.detach().mean())
                logs["grad_norm"] += float(norms.mean())
                steps += 1
        return {k: v / steps for k, v in logs.items()}
