"""PPO from TorchRL parts, for a batch of independent runs trained at once.

- :mod:`.policy`: per-run noise, the per-run Gaussian and its scale;
- :mod:`.rollout`: the collection of every run's rollout in one step loop;
- :mod:`.learner`: a group of runs' networks, loss and Adam, and their update;
- :mod:`.trainer`: the batched trainer :class:`PPO`, its groups' updates on threads at once;
- :mod:`.checkpoint`: its checkpoints (resumed bit for bit);
- :mod:`.algo`: ``algo=ppo``'s run; its options, :class:`PPOConfig`, are in
  :mod:`tendon_rl.algos.configs` (torch-free) and it registers in :mod:`tendon_rl.algos`.
"""

from tendon_rl.algos.ppo.algo import evaluate, run
from tendon_rl.algos.ppo.checkpoint import CheckpointError
from tendon_rl.algos.configs import PPOConfig
from tendon_rl.algos.ppo.policy import NoiseStream, RunNormal, StateIndependentScale
from tendon_rl.algos.ppo.learner import per_run_clip_
from tendon_rl.algos.ppo.trainer import OBSERVATION, PPO

__all__ = ["OBSERVATION", "PPO", "CheckpointError", "NoiseStream", "PPOConfig", "RunNormal",
           "StateIndependentScale", "evaluate", "per_run_clip_", "run"]
