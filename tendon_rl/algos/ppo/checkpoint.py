"""A PPO batch's checkpoint: everything a resumed training needs, whole or not there.

A checkpoint names what it belongs to (config, seeds, stiffness): one of another
training, or one that does not load, is refused with :class:`CheckpointError`, never
half-used.

Loading one never runs code: it holds only tensors, numbers, strings, lists and dicts (the
simulations' numpy arrays as tensors), and is read with ``torch.load(weights_only=True)``,
so a file planted in an out that would run code when unpickled is refused, not run.
"""

from __future__ import annotations

import re
import warnings
from pathlib import Path

import numpy as np
import torch

from tendon_rl import identity as identity_
from tendon_rl.errors import ConfigError
from tendon_rl.files import atomic_path

# 2: numpy arrays stored as tensors, read with weights_only=True (1 held pickled numpy objects).
FORMAT = "tendon_rl.ppo/2"
_ARRAY = "numpy.ndarray"  # the key of a dict that stands for a numpy array: {_ARRAY: tensor}


class CheckpointError(ConfigError):
    """A checkpoint that cannot be resumed; the message names the file and what to do."""


def identity(ppo) -> dict:
    """What a checkpoint must match to be resumed by ``ppo`` (:func:`tendon_rl.identity.of`)."""
    return identity_.of({"config": ppo.cfg, "seeds": [int(s) for s in ppo.seeds],
                         "stiffness": ppo.stiffness.tolist()})


# A checkpoint holds every run's state as one batch of runs, whatever the groups of the PPO
# that wrote it: each tensor's first dimension is the run (Adam's step counts are shared),
# so one written with any grouping resumes in any other.

def _join(parts: list[dict]) -> dict:
    """State dicts of consecutive groups (tensors ``[runs of the group, ...]``) as one."""
    out = {}
    for key, first in parts[0].items():
        if isinstance(first, dict):
            out[key] = _join([p[key] for p in parts])
        elif isinstance(first, torch.Tensor) and first.dim():
            out[key] = torch.cat([p[key] for p in parts])
        elif isinstance(first, list) and key == "generators":
            out[key] = [g for p in parts for g in p[key]]
        else:  # shared by all runs: Adam's step, its hyperparameters, the noise's position
            out[key] = first
    return out


def _split(state: dict, groups: list[slice]) -> list[dict]:
    """:func:`_join` undone: the part of ``state`` of each group of runs."""
    parts = [{} for _ in groups]
    for key, value in state.items():
        if isinstance(value, dict):
            for part, sub in zip(parts, _split(value, groups)):
                part[key] = sub
        else:
            for part, rows in zip(parts, groups):
                cut = (isinstance(value, torch.Tensor) and value.dim()) or (isinstance(value, list) and key == "generators")
                # A shared tensor (Adam's step) is copied: each group's Adam counts its own, in place.
                part[key] = value[rows] if cut else value.clone() if isinstance(value, torch.Tensor) else value
    return parts


def _optimizer(parts: list[dict]) -> dict:
    # Adam's per-parameter state is keyed by parameter index: the same in every group.
    return {"state": _join([p["state"] for p in parts]), "param_groups": parts[0]["param_groups"]}


def _tensors(value):
    """``value`` (the simulations' and episodes' state) with each numpy array as a tensor
    of the same dtype and bits, ``{_ARRAY: tensor}``, so that it loads with weights_only."""
    if isinstance(value, dict):
        return {k: _tensors(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_tensors(v) for v in value]
    if isinstance(value, np.ndarray):
        t = torch.from_numpy(np.array(value, order="C"))
        if t.numpy().dtype != value.dtype:  # a dtype torch has not: never stored approximately
            raise TypeError(f"a checkpoint cannot hold a numpy array of dtype {value.dtype}")
        return {_ARRAY: t}
    if value is None or type(value) in (bool, int, float, str):  # not numpy scalars (pickled as numpy objects)
        return value
    raise TypeError(f"a checkpoint holds tensors, numbers, strings, lists and dicts, not {type(value).__name__}")


def _arrays(value):
    """:func:`_tensors` undone: the numpy arrays back, bit for bit."""
    if isinstance(value, dict):
        if set(value) == {_ARRAY}:
            return value[_ARRAY].numpy().copy()
        return {k: _arrays(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_arrays(v) for v in value]
    return value


def state_dict(ppo, update: int, seconds: float) -> dict:
    """Everything a resumed run needs, after ``update`` updates and ``seconds`` of training."""
    learners = ppo.learners
    return {"format": FORMAT, "identity": identity(ppo), "update": update, "seconds": seconds,
            "actor": _join([lr.actor.state_dict() for lr in learners]),
            "critic": _join([lr.critic.state_dict() for lr in learners]),
            "optimizer": _optimizer([lr.optimizer.state_dict() for lr in learners]),
            "noise": _join([lr.noise.state_dict() for lr in learners]),
            "shuffle": [g.get_state() for lr in learners for g in lr.shuffle],
            "env": _tensors(ppo.env_state()), "episodes": _tensors(ppo.episodes.state_dict())}


def save(ppo, path: Path, update: int, seconds: float) -> None:
    """Write the checkpoint after ``update`` updates atomically: whole or not there."""
    with atomic_path(path) as tmp:
        torch.save(state_dict(ppo, update, seconds), tmp)


def load(ppo, path: Path) -> dict:
    """The checkpoint at ``path``, checked to be ``ppo``'s; :class:`CheckpointError` if not.
    Nothing in the file is run: what is not tensors, numbers, strings, lists and dicts is refused."""
    try:
        with warnings.catch_warnings():  # (a file of another pickle protocol: refused below, in one line)
            warnings.filterwarnings("ignore", message="Detected pickle protocol")
            state = torch.load(path, weights_only=True)
    except Exception as e:  # truncated, corrupted, foreign or code: never half-used, never run
        raise CheckpointError(f"{path} is not a readable checkpoint ({_why(e)}); "
                              "delete it to start this training over") from None
    held = state.get("format") if isinstance(state, dict) else None
    if held != FORMAT:
        what = f"of format {held!r}, not {FORMAT!r}" if isinstance(held, str) else "not a tendon_rl PPO checkpoint"
        raise CheckpointError(f"{path} is not a readable checkpoint ({what}); delete it to start this training over")
    held, now = state.get("identity"), identity(ppo)
    if held != now:
        changed = identity_.differences(held, now) if isinstance(held, dict) else ["format"]
        raise CheckpointError(f"{path} is the checkpoint of another training (differs in: {', '.join(changed)}); "
                              "delete it or choose another output directory")
    return {**state, "env": _arrays(state["env"]), "episodes": _arrays(state["episodes"])}


def _why(e: Exception) -> str:
    """One line of why ``torch.load`` refused a file (its own message is many, and suggests
    loading it in the way that runs code)."""
    text = str(e)
    if "Weights only load failed" in text:  # an older checkpoint's numpy arrays, or a planted pickle's code
        found = re.search(r"GLOBAL ([\w.]+)", text)
        held = found.group(1) if found else "objects other than tensors, numbers, strings, lists and dicts"
        return f"it holds {held}, which only a load that runs code could read; it was not run"
    return f"{type(e).__name__}: {text.strip().splitlines()[0] if text.strip() else 'unreadable'}"


def restore(ppo, state: dict) -> None:
    """Set ``ppo``'s networks, Adam, random streams and returns so far from ``state``
    (the simulations' state, ``state["env"]``, is the caller's: see :meth:`PPO.train`)."""
    groups = ppo.groups
    opt = state["optimizer"]
    parts = zip(ppo.learners, _split(state["actor"], groups), _split(state["critic"], groups),
                _split(opt["state"], groups), _split(state["noise"], groups))
    for lr, actor, critic, adam, noise in parts:
        lr.actor.load_state_dict(actor)
        lr.critic.load_state_dict(critic)
        lr.optimizer.load_state_dict({"state": adam, "param_groups": opt["param_groups"]})
        lr.noise.load_state_dict(noise)
    for g, st in zip([g for lr in ppo.learners for g in lr.shuffle], state["shuffle"]):
        g.set_state(st)
    ppo.episodes.load_state_dict(state["episodes"])
    ppo.seconds_before = state.get("seconds", 0.0)
