"""The tendon leg: its MuJoCo model, its tasks, and the interfaces that load them.

- :func:`make_model` — the ``mujoco.MjModel`` of a variant (``air``, ``walk``, ``gantry``).
- :func:`make_env` — a batched TorchRL env of N simulations.
- :mod:`tendon_rl.envs.domain` — the dm_control domain (``SUITE``).
- gymnasium ids ``tendon_rl/TendonLeg<Task>-v0``, registered on ``import tendon_rl``.
"""

from tendon_rl.envs.batched import TendonLegEnv, make_env
from tendon_rl.envs.model import PUBLISHED_STIFFNESS, VARIANTS, make_model, model_xml
from tendon_rl.envs.tasks import TASKS

__all__ = ["TASKS", "PUBLISHED_STIFFNESS", "VARIANTS", "TendonLegEnv", "make_env", "make_model", "model_xml"]
