"""What the in-air experiments share: result rows."""

from __future__ import annotations

import numpy as np

from tendon_rl.targets import JOINT_NAMES


def rmse_rows(base: dict, task: str, rmse: np.ndarray, step: int = 0, joints=JOINT_NAMES,
              metric: str = "rmse") -> list[dict]:
    """Rows of one run's RMSE ``[n]`` per joint (the leg's hip, knee) and their mean."""
    values = dict(zip(joints, rmse)) | {"mean": float(np.mean(rmse))}
    return [dict(base, task=task, step=step, joint=j, metric=metric, value=float(v)) for j, v in values.items()]


def curve_rows(base: dict, curves: dict) -> list[dict]:
    """Rows of one run's training and validation MSE per epoch."""
    return [dict(base, task="", joint="", step=e + 1, metric=m, value=float(v))
            for m in ("train_mse", "val_mse") for e, v in enumerate(curves[m])]
