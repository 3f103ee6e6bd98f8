"""Algorithms, registered by name (see :mod:`tendon_rl.algos.registry`).

tendon_rl's own register here with their options (:mod:`tendon_rl.algos.configs`) and
where their code lives, which is imported when a run starts.
"""

from tendon_rl.algos.configs import G2PAlgoConfig, PPOConfig, RandomConfig, SACConfig
from tendon_rl.algos.registry import load_plugins, names, register

register("random", RandomConfig, "tendon_rl.algos.random_activation:run")
# G2P's runs are named by what they do: "air" (babbling, then a cyclical and a p2p attempt) or "walk".
register("g2p", G2PAlgoConfig, "tendon_rl.algos.g2p.algo:run", task="air", tasks=("air", "walk"),
         about="air: babble, then a cyclical and a point-to-point attempt in the air; walk: the locomotion search",
         numerics=2)  # 2: the map computes every sum in a fixed order, the same alone and in any batch (issue 21)
register("ppo", PPOConfig, "tendon_rl.algos.ppo.algo:run", task="locomotion", tasks=("locomotion", "cyclical", "p2p"),
         about="locomotion: the leg's gantry body; cyclical, p2p: tracking, on any body",
         summary="tendon_rl.algos.ppo.algo:summary",
         numerics=2)  # 2: the value clip anneals with the ratio's, as in baselines (issue 15)
register("sac", SACConfig, "tendon_rl.algos.sac:run", task="locomotion")

__all__ = ["load_plugins", "names", "register"]
