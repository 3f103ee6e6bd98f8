"""``algo=g2p``: one G2P run (a batch of one of :class:`~tendon_rl.algos.g2p.core.G2P`).

In the air (``task=air``, the default): babble -> train the map -> cyclical and
point-to-point attempts, open loop or, with ``algo.feedback.enabled=true``, closed loop
(:mod:`tendon_rl.algos.g2p.feedback`). ``task=walk``: babble and train, then the locomotion search on the ``walk``
body; the best attempt is recorded to rerun.

``python -m tendon_rl.train algo=g2p stiffness=7000 seed=3`` is run 3 of
``python -m tendon_rl.reproduce experiment=stiffness_sweep`` at K = 7000.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from omegaconf import DictConfig  # noqa: E402

from tendon_rl.algos.common import body_options, logger  # noqa: E402
from tendon_rl.algos.g2p.core import G2P  # noqa: E402
from tendon_rl.algos.g2p.feedback import gains  # noqa: E402
from tendon_rl.algos.g2p.locomotion import Walker, attempt_kinematics, search  # noqa: E402
from tendon_rl.config import body_of, stiffness_text, stiffness_value  # noqa: E402
from tendon_rl.envs import make_model  # noqa: E402
from tendon_rl.errors import ConfigError  # noqa: E402
from tendon_rl.files import write_figure  # noqa: E402


def _save(fig, path: Path) -> None:
    """Write ``fig`` as a PNG, whole or not at all, and close it."""
    try:
        write_figure(path, fig, dpi=120)
    finally:
        plt.close(fig)


def _figures(run_dir: Path, curves: dict, attempts: dict, dt: float, joints) -> None:
    fig, ax = plt.subplots(figsize=(5, 3.5))
    epochs = np.arange(1, curves["train_mse"].shape[1] + 1)
    ax.plot(epochs, curves["train_mse"][0], label="training")
    ax.plot(epochs, curves["val_mse"][0], label="validation")
    ax.set(xlabel="epoch", ylabel="MSE (activation²)", yscale="log", title="inverse map")
    ax.legend()
    fig.tight_layout()
    _save(fig, run_dir / "training_mse.png")
    for task, rec in attempts.items():
        fig, axes = plt.subplots(len(joints), 1, figsize=(8, 1.5 + 1.5 * len(joints)), sharex=True, squeeze=False)
        axes = axes[:, 0]
        t = np.arange(rec["joint_pos"].shape[1]) * dt
        for j, (ax, name) in enumerate(zip(axes, joints)):
            ax.plot(t, rec["target"][0, :, j], "k--", lw=1, label="target")
            ax.plot(t, rec["joint_pos"][0, :, j], lw=1, label="achieved")
            ax.set_ylabel(f"{name} (rad)")
        axes[0].legend(loc="upper right")
        axes[-1].set_xlabel("time (s)")
        axes[0].set_title(f"{task} attempt")
        fig.tight_layout()
        _save(fig, run_dir / f"attempt_{task}.png")


def record_attempt(path: Path, model, rec, g2p: G2P, body, name: str) -> None:
    """An attempt (run 0 of ``rec``) as a rerun recording: joints against their target,
    activations, tendon lengths and forces, and the muscles' and springs' part of them;
    another body's controls too, and those forces named by its tendons."""
    from tendon_rl.recording import record_trajectory

    joints = rec["joint_pos"][0].numpy()
    # The joints not tracked (the leg's chassis, series tendons' sliders: drawn unstretched, the
    # attempt records their energy; an MJCF body's others) stay at the reference posture.
    qpos = np.tile(model.qpos0, (len(joints), 1))
    qpos[:, g2p.layout.leg] = joints
    extras = {key: rec[key][0].numpy() for key in ("muscle_force", "spring_force", "elastic_energy")}
    more = {"control": rec["command"][0].numpy(),
            "extra_names": {key: [f"{key} {t}" for t in g2p.layout.tendon_names] for key in extras}
            } if body.scales_controls else {}
    record_trajectory(path, model, qpos, dt=g2p.dt, body=body, activation=rec["activation"][0].numpy(),
                      tendon_length=rec["tendon_length"][0].numpy(), tendon_force=rec["tendon_force"][0].numpy(),
                      target=rec["target"][0].numpy(), name=name, extra_scalars=extras, **more)


def walk(cfg: DictConfig, run_dir: Path, g2p: G2P, curves: dict) -> dict:
    """The locomotion search of one run; its best attempt is recorded to rerun."""
    from tendon_rl.recording import record_trajectory

    found = search(g2p, [stiffness_value(cfg.stiffness)], cfg.algo.walk_search)
    metrics = {"diverged": bool(g2p.diverged[0]), "success": bool(found["success"][0]),
               "reward": float(found["reward"][0]), "energy": float(found["energy"][0]),
               "exploration_attempts": int(found["exploration_attempts"][0]),
               "train_mse": curves["train_mse"][0].tolist(), "val_mse": curves["val_mse"][0].tolist()}
    features = found["features"][0]
    if np.isfinite(features).all():
        metrics["features"] = features.tolist()
        walker = Walker(g2p, [stiffness_value(cfg.stiffness)], cfg.algo.walk_search)
        command = g2p.trainer.predict(attempt_kinematics(features[None], cfg.algo.walk_search.steps, g2p.dt))
        out, _ = walker.env.play(command, record=("act",))
        x = out["qpos"][0][:, walker.x]
        record_trajectory(run_dir / "best_walk.rrd", walker.env.model, out["qpos"][0], dt=g2p.dt,
                          activation=out["act"][0], contacts=True, extra_scalars={"chassis_x": x},
                          name=f"tendon_rl_g2p_walk_k{stiffness_text(cfg.stiffness)}_s{cfg.seed}")
    return metrics


def run(cfg: DictConfig, run_dir: Path) -> dict:
    c = cfg.algo
    k = stiffness_value(cfg.stiffness)  # a number, or one per tendon: the run's one entry of a batch's list
    body = body_of(cfg.body)
    if cfg.task == "walk" and "walk" not in body.variants:
        raise ConfigError(f"task=walk is the leg's (its walk variant); body={body.name} runs task=air")
    if c.feedback.enabled:  # (its gains checked against the body's joints before any work)
        if cfg.task == "walk":
            raise ConfigError("algo.feedback is the air attempts' closed loop; task=walk's search plays its "
                              "attempts open loop")
        gains(c.feedback, body, body.parts().joints, 1, where="algo.feedback")
    with logger(cfg, run_dir, name=f"g2p_{cfg.task}_k{stiffness_text(k)}_s{cfg.seed}") as log:
        g2p = G2P(c, [cfg.seed], **cfg.model, **body_options(cfg))
        g2p.babble([k])
        curves = g2p.fit()
        for e, (tr, va) in enumerate(zip(curves["train_mse"][0], curves["val_mse"][0])):
            log.log({"train/mse": float(tr), "train/val_mse": float(va), "epoch": e + 1})
        if cfg.task == "walk":
            metrics = walk(cfg, run_dir, g2p, curves)
            log.summary({f"eval/{k}": v for k, v in metrics.items() if not isinstance(v, list)})
            return metrics
        n = c.attempt_samples
        goals = {"cyclical": g2p.cyclical_target(n)[None], "p2p": g2p.p2p_target(cfg.seed, n, c.p2p_levels)[None]}
        attempts = {task: g2p.attempt(goal, [k], f"{task} attempt") for task, goal in goals.items()}
        metrics = {"diverged": bool(g2p.diverged[0]),
                   "train_mse": curves["train_mse"][0].tolist(), "val_mse": curves["val_mse"][0].tolist()}
        names = g2p.layout.joints
        for task, rec in attempts.items():
            for key, err in ((f"rmse_{task}", g2p.rmse(rec)[0]), (f"baseline_rmse_{task}", g2p.baseline_rmse(goals[task])[0])):
                metrics[key] = {j: float(e) for j, e in zip(names, err)} | {"mean": float(err.mean())}
        model = make_model("air", k, **g2p.model_options)
        for task, rec in attempts.items():
            record_attempt(run_dir / f"attempt_{task}.rrd", model, rec, g2p, body,
                           name=f"tendon_rl_g2p_{task}_k{stiffness_text(k)}_s{cfg.seed}")
        _figures(run_dir, curves, attempts, g2p.dt, names)
        log.summary({f"eval/rmse_{t}_{j}": v for t in attempts for j, v in metrics[f"rmse_{t}"].items()})
    return metrics

