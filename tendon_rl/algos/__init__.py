"""Algorithms, registered by name (see :mod:`tendon_rl.algos.registry`)."""

from tendon_rl.algos import random_activation  # noqa: F401  (registers algo=random)
from tendon_rl.algos.g2p import algo as _g2p  # noqa: F401  (registers algo=g2p)
from tendon_rl.algos import ppo as _ppo  # noqa: F401  (registers algo=ppo)
from tendon_rl.algos import sac as _sac  # noqa: F401  (registers algo=sac)
from tendon_rl.algos.registry import load_plugins, names, register

__all__ = ["load_plugins", "names", "register"]
