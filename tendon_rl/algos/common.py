"""What every algorithm's run shares around the algorithm itself: where its metrics go
(:func:`logger`: wandb, or nowhere), its episodes' returns (:class:`Episodes`), torch on
one thread (:func:`single_threaded`), and the evaluation episode of a tracking task
(:func:`tracking_evaluation`)."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf

from tendon_rl.config import body_of
from tendon_rl.envs.delay import NOW


class NullLogger:
    """A run's metrics going nowhere (``wandb.mode=disabled``): every call does nothing."""

    def log(self, metrics: dict, step: int | None = None) -> None:
        pass

    def summary(self, metrics: dict) -> None:
        pass

    def finish(self) -> None:
        pass


class WandbLogger(NullLogger):
    """A run's metrics to a Weights & Biases run: curves with :meth:`log`, final values
    with :meth:`summary`."""

    def __init__(self, run):
        self.run = run

    def log(self, metrics: dict, step: int | None = None) -> None:
        self.run.log(metrics, step=step)

    def summary(self, metrics: dict) -> None:
        self.run.summary.update(metrics)

    def finish(self) -> None:
        self.run.finish()


@contextmanager
def logger(cfg: DictConfig, run_dir: Path, name: str) -> Iterator[NullLogger]:
    """The run's logger, finished on the way out: a wandb run writing into ``run_dir``
    (``wandb.mode`` offline or online, never a network unless online), else a
    :class:`NullLogger`."""
    if cfg.wandb.mode == "disabled":
        yield NullLogger()
        return
    import wandb  # optional and slow to import: only when asked for

    log = WandbLogger(wandb.init(mode=cfg.wandb.mode, project=cfg.wandb.project, dir=str(run_dir), name=name,
                                 config=OmegaConf.to_container(cfg, resolve=True), reinit="finish_previous"))
    try:
        yield log
    finally:
        log.finish()


class Episodes:
    """The episodes of ``n`` simulations, from TorchRL batches ``[n, T]``.

    Each simulation's return is summed step by step in float64 (float32 would lose the
    last digits of a 1000-step return), in the order the steps were taken.
    ``returns[i]`` and ``diverged[i]``: simulation i's finished episodes, in order, and
    whether each ended by diverging; ``in_order``: every finished return as they ended.
    """

    def __init__(self, n: int):
        self.running = np.zeros(n)
        self.returns: list[list[float]] = [[] for _ in range(n)]
        self.diverged: list[list[bool]] = [[] for _ in range(n)]
        self.in_order: list[float] = []

    def add(self, batch) -> None:
        """Add a collected batch (``("next", "reward" | "done" | "diverged")``, ``[n, T, 1]``)."""
        nxt = batch["next"]
        reward = nxt["reward"][..., 0].numpy().astype(np.float64)
        done = nxt["done"][..., 0].numpy()
        diverged = nxt["diverged"][..., 0].numpy()
        for t in range(reward.shape[1]):
            self.running += reward[:, t]
            for i in np.flatnonzero(done[:, t]):
                ret = float(self.running[i])
                self.returns[i].append(ret)
                self.diverged[i].append(bool(diverged[i, t]))
                self.in_order.append(ret)
                self.running[i] = 0.0

    def state_dict(self) -> dict:
        return {"running": self.running.copy(), "returns": self.returns, "diverged": self.diverged,
                "in_order": self.in_order}

    def load_state_dict(self, state: dict) -> None:
        self.running = np.array(state["running"])
        self.returns = [list(r) for r in state["returns"]]
        self.diverged = [list(d) for d in state["diverged"]]
        self.in_order = list(state["in_order"])


@contextmanager
def single_threaded() -> Iterator[None]:
    """Torch on one intra-op thread for the block: an algorithm's small networks next to
    MuJoCo's own threads, where torch's would only spin against the simulation (measured:
    tanh of 45 x 64 values took 7 ms; a 256 x 256 SAC update 550 ms on two threads under
    load and 12 ms on one)."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(threads)


def body_options(cfg: DictConfig) -> dict:
    """The ``body`` keyword of a run's env and model: ``{"body": Body}``."""
    return {"body": body_of(cfg.body)}


def model_options(cfg: DictConfig) -> dict:
    """A run's ``model.*`` as a model takes them (:func:`tendon_rl.envs.make_model`): all
    but ``sensor_delay``, which is its env's."""
    return {k: v for k, v in cfg.model.items() if k != "sensor_delay"}


def tracking_evaluation(env, policy, record: Path | None = None, name: str = "tendon_rl") -> dict:
    """One deterministic episode of ``policy`` on the tracking task of ``env`` (a TorchRL env
    over :class:`~tendon_rl.envs.batched.BatchedTendonEnv`; its simulation 0): the episode's
    return, and the RMSE per joint (named by the body's joints, ignoring the first 25 %, as
    G2P's) of the achieved postures and of holding the initial posture, on the same target.
    ``record``: also write the episode there as a rerun recording (G2P's attempts' series)."""
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    from tendon_rl import targets

    base = env.base_env if hasattr(env, "base_env") else env
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        td = env.rollout(base.task.time_limit, policy, break_when_any_done=False)
    # The present postures: under a sensor delay, joint_pos is what the policy sensed.
    q = td["next", NOW if NOW in td["next"].keys() else "joint_pos"][0].numpy().astype(np.float64)
    goal = td["target"][0].numpy().astype(np.float64)  # the posture wanted after each step
    q0 = np.broadcast_to(base.model.qpos0[base.layout.leg], goal.shape)
    if record is not None:
        from tendon_rl.recording import record_trajectory

        qpos = np.tile(base.model.qpos0, (len(q), 1))
        qpos[:, base.layout.leg] = q  # (the joints not tracked: the reference posture)
        nxt = td["next"][0]
        extras = {k: nxt[k].numpy() for k in ("muscle_force", "spring_force", "elastic_energy")}
        record_trajectory(record, base.model, qpos, dt=base.control_dt, body=base.body, target=goal,
                          activation=nxt["activation"].numpy(), control=np.clip(td["action"][0].numpy(), *base.layout.ctrlrange.T),
                          tendon_length=nxt["tendon_length"].numpy(), tendon_force=nxt["tendon_force"].numpy(),
                          name=name, extra_scalars=extras | {"reward": nxt["reward"][:, 0].numpy()},
                          extra_names={k: [f"{k} {t}" for t in base.layout.tendon_names] for k in extras})
    out = {"eval_return": float(td["next", "reward"][0].sum())}
    for key, err in (("eval_rmse", targets.rmse(goal, q)), ("baseline_rmse", targets.rmse(goal, q0))):
        out[key] = {j: float(e) for j, e in zip(base.layout.joints, err)} | {"mean": float(err.mean())}
    return out
