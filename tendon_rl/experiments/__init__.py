"""The paper's experiments by name: ``experiment=NAME`` picks one (a Hydra config group).

Each is a typed config with its published defaults (:mod:`tendon_rl.experiments.configs`)
and a module with ``run(cfg, runs, checkpoint) -> rows``, imported when the work starts.
"""

from __future__ import annotations

from dataclasses import dataclass

from hydra.core.config_store import ConfigStore

from tendon_rl.experiments.configs import (AdaptationConfig, ElasticityConfig, LocomotionG2PConfig,
                                           LocomotionPPOConfig, StiffnessSweepConfig)


@dataclass(frozen=True)
class Experiment:
    name: str
    config: type  # its options and their defaults (the published protocol)
    module: str  # where run(cfg, runs, checkpoint) lives
    figure: str  # what it reproduces
    # Bumped when the same config gives other numbers, so that an out computed before is
    # refused rather than resumed with old and new batches mixed. 2: G2P's map no longer
    # rounds its last outputs by their position in the batch (issue 9); PPO's value clip
    # anneals with the ratio's, as in baselines (it stayed at 0.2: issue 15). 3 (2 for
    # elasticity): G2P's map computes every sum in a fixed order, so a run is the same alone
    # and in any batch, on any thread count (issue 21).
    numerics: int = 1


EXPERIMENTS = {
    e.name: e
    for e in (
        Experiment("stiffness_sweep", StiffnessSweepConfig, "tendon_rl.experiments.stiffness_sweep",
                   "paper Figs. 2 and 3", numerics=3),
        Experiment("adaptation", AdaptationConfig, "tendon_rl.experiments.adaptation", "paper Fig. 4",
                   numerics=3),
        Experiment("locomotion_g2p", LocomotionG2PConfig, "tendon_rl.experiments.locomotion_g2p", "paper Fig. 5",
                   numerics=3),
        Experiment("locomotion_ppo", LocomotionPPOConfig, "tendon_rl.experiments.locomotion_ppo", "paper Fig. 6",
                   numerics=2),
        Experiment("elasticity", ElasticityConfig, "tendon_rl.experiments.elasticity",
                   "paper Figs. 2 and 3 on real tendons (issue 12)", numerics=2),

    )
}

for _e in EXPERIMENTS.values():
    # At the root of the config (package _global_): runs=, stiffness=, g2p.* as before the group.
    ConfigStore.instance().store(group="experiment", name=_e.name, node=_e.config, package="_global_")
