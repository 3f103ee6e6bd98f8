"""The tendon leg: its MuJoCo model, its tasks, and the interfaces that load them.

- :func:`make_model` — the ``mujoco.MjModel`` of a variant (``air``, ``walk``, ``gantry``).
- :func:`make_env` — a batched TorchRL env of N simulations.
- :class:`ActionRules` — a body's action rules (shape, range, clipping), which every
  interface asks (``env.action_rules``).
- :mod:`tendon_rl.envs.domain` — the dm_control domain (``SUITE``).
- :mod:`tendon_rl.envs.gym` — the gymnasium env; ids ``tendon_rl/TendonLeg<Task>-v0``,
  registered on ``import tendon_rl``.
- :mod:`tendon_rl.envs.vector` — those ids as a gymnasium ``VectorEnv`` over one
  ``mujoco.batch`` (``gymnasium.make_vec``); :mod:`tendon_rl.envs.sb3` — the same for
  stable-baselines3.

The names below are imported on first use, so that importing a submodule (the
gymnasium registration on ``import tendon_rl``, or the dm_control domain) does not
import torch and TorchRL.
"""

from __future__ import annotations

import importlib

_LAZY = {
    "ActionRules": "tendon_rl.envs.actions",
    "TendonLegEnv": "tendon_rl.envs.batched",
    "make_env": "tendon_rl.envs.batched",
    "PUBLISHED_STIFFNESS": "tendon_rl.envs.model",
    "VARIANTS": "tendon_rl.envs.model",
    "make_model": "tendon_rl.envs.model",
    "model_xml": "tendon_rl.envs.model",
    "TASKS": "tendon_rl.envs.tasks",
}

__all__ = ["ActionRules", "TASKS", "PUBLISHED_STIFFNESS", "VARIANTS", "TendonLegEnv", "make_env", "make_model",
           "model_xml"]


def __getattr__(name: str):
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(__all__))
