"""A PPO batch's checkpoint: everything a resumed training needs, whole or not there.

A checkpoint names what it belongs to (config, seeds, stiffness): one of another
training, or one that does not load, is refused with :class:`CheckpointError`, never
half-used.
"""

from __future__ import annotations

from pathlib import Path

import torch

from tendon_rl import identity as identity_
from tendon_rl.errors import ConfigError
from tendon_rl.files import atomic_path

FORMAT = "tendon_rl.ppo/1"


class CheckpointError(ConfigError):
    """A checkpoint that cannot be resumed; the message names the file and what to do."""


def identity(ppo) -> dict:
    """What a checkpoint must match to be resumed by ``ppo`` (:func:`tendon_rl.identity.of`)."""
    return identity_.of({"config": ppo.cfg, "seeds": [int(s) for s in ppo.seeds],
                         "stiffness": ppo.env.base_env.stiffness.tolist()})


def state_dict(ppo, update: int, seconds: float) -> dict:
    """Everything a resumed run needs, after ``update`` updates and ``seconds`` of training."""
    return {"format": FORMAT, "identity": identity(ppo), "update": update, "seconds": seconds,
            "actor": ppo.actor.state_dict(), "critic": ppo.critic.state_dict(),
            "optimizer": ppo.optimizer.state_dict(), "noise": ppo.noise.state_dict(),
            "shuffle": [g.get_state() for g in ppo.generators["shuffle"]],
            "env": ppo.env.base_env.get_state(), "episodes": ppo.episodes.state_dict()}


def save(ppo, path: Path, update: int, seconds: float) -> None:
    """Write the checkpoint after ``update`` updates atomically: whole or not there."""
    with atomic_path(path) as tmp:
        torch.save(state_dict(ppo, update, seconds), tmp)


def load(ppo, path: Path) -> dict:
    """The checkpoint at ``path``, checked to be ``ppo``'s; :class:`CheckpointError` if not."""
    try:
        state = torch.load(path, weights_only=False)
        if not isinstance(state, dict) or state.get("format") != FORMAT:
            raise ValueError("not a tendon_rl PPO checkpoint")
    except Exception as e:  # truncated, corrupted or foreign: never half-used
        raise CheckpointError(f"{path} is not a readable checkpoint ({type(e).__name__}: {e}); "
                              "delete it to start this training over") from None
    held, now = state.get("identity"), identity(ppo)
    if held != now:
        changed = identity_.differences(held, now) if isinstance(held, dict) else ["format"]
        raise CheckpointError(f"{path} is the checkpoint of another training (differs in: {', '.join(changed)}); "
                              "delete it or choose another output directory")
    return state


def restore(ppo, state: dict) -> None:
    """Set ``ppo``'s networks, Adam, random streams and returns so far from ``state``
    (the simulations' state, ``state["env"]``, is the caller's: see :meth:`PPO.train`)."""
    ppo.actor.load_state_dict(state["actor"])
    ppo.critic.load_state_dict(state["critic"])
    ppo.optimizer.load_state_dict(state["optimizer"])
    ppo.noise.load_state_dict(state["noise"])
    for g, st in zip(ppo.generators["shuffle"], state["shuffle"]):
        g.set_state(st)
    episodes = state["episodes"]
    if not isinstance(episodes, dict):  # written before episodes knew divergence: the returns alone
        episodes = {"returns": episodes, "running": state["running"], "in_order": [],
                    "diverged": [[False] * len(r) for r in episodes]}
    ppo.episodes.load_state_dict(episodes)
    ppo.seconds_before = state.get("seconds", 0.0)
