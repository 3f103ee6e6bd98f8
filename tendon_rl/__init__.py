"""tendon_rl: learning to control tendon-driven limbs with elastic tendons."""

__version__ = "0.1.0"

# The gymnasium ids tendon_rl/TendonLeg<Task>-v0 (strings only; no physics is imported).
from tendon_rl.envs.gym import register as _register_gym  # noqa: E402

_register_gym()
