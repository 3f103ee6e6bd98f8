"""What a run computes, named once: its identity, the identity's digest, and its record on disk.

- :func:`of`: a config (Hydra's ``DictConfig``, a dataclass or a dict of them) as plain
  data, without the fields that say where output goes or how it is watched, and with the
  compatibility rules below, so that what was recorded before keeps its identity.
  ``train``'s run, ``reproduce``'s experiment out (:func:`experiment`), a ``codesign``
  search and a PPO checkpoint are all named this way.
- :func:`digest`: the sha256 of an identity's canonical JSON. ``train`` names a run
  directory by it, and ``metrics.json`` holds it.
- :func:`differences`: the parts in which a recorded identity is another config's, for the
  message of a refused ``reproduce`` out or PPO checkpoint.
- :func:`write` and :func:`read`: a record (``metrics.json``, ``experiment.json``), JSON
  written whole (:func:`tendon_rl.files.write_atomic`), with no NaN.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, fields, is_dataclass
from pathlib import Path

from omegaconf import DictConfig, ListConfig, OmegaConf

from tendon_rl.commands import RENAMED
from tendon_rl.files import write_atomic

RUN_RECORD = "metrics.json"  # train: a run's record, written last, so a run is complete when it is there
EXPERIMENT_RECORD = "experiment.json"  # reproduce: what an out holds (experiment, identity, config)

# The body config of the leg (``body=leg``, the default), left out of an identity.
LEG_BODY = {"name": "leg", "path": None, "joints": None, "tendons": None, "actuators": None}


def of(cfg, ignore=(), body_numerics: int = 1, **extra) -> dict:
    """The identity of ``cfg``: its fields but those in ``ignore`` (the ones that say where
    output goes or how it is watched: each command's config names its own, as what is
    not identity in one, ``runs`` say, is in another), resolved to plain data, under their
    recorded names, with ``extra`` set (what the config leaves implicit). ``body_numerics``:
    the version of the numbers of the body that ``cfg.body`` names (its ``Body.numerics``),
    in the body part from 2 (absent at 1: runs recorded before bodies had versions keep
    their identity)."""
    # (Key by key: resolving Hydra's own node would need the run directory this names.)
    names = [f.name for f in fields(cfg)] if is_dataclass(cfg) else list(cfg)
    data = {k: _plain(getattr(cfg, k) if is_dataclass(cfg) else cfg[k]) for k in names if k not in ignore}
    data = _recorded_names(data)
    if isinstance(data.get("model"), dict):
        data["model"] = model_identity(data["model"])
    for section in G2P_SECTIONS:
        if isinstance(data.get(section), dict) and data[section].get("feedback") == OPEN_LOOP:
            data[section] = {k: v for k, v in data[section].items() if k != "feedback"}
    if isinstance(data.get("body"), dict) and data["body"].get("reach", 0) is None:
        data["body"] = {k: v for k, v in data["body"].items() if k != "reach"}  # (runs before body.reach keep their ids)
    if data.get("body") == LEG_BODY and body_numerics == 1:  # the leg: as before bodies, so its runs keep their identity
        del data["body"]
    elif isinstance(data.get("body"), dict) and body_numerics > 1:
        data["body"] = data["body"] | {"numerics": body_numerics}
    return data | extra


def experiment(cfg, ignore, numerics: int, body_numerics: int = 1) -> dict:
    """The identity of a ``reproduce`` experiment (``cfg.experiment``, ``ignore`` and
    ``body_numerics`` as in :func:`of`) whose numbers are at version ``numerics``
    (:class:`tendon_rl.experiments.Experiment`)."""
    data = of(cfg, ignore, body_numerics)
    data |= {k: v | data.get(k, {}) for k, v in EXPERIMENT_SECTIONS_BEFORE.items()}
    if numerics > 1:  # (absent at 1: outs written before numbers had versions resume)
        data["numerics"] = numerics
    return data


def digest(identity: dict) -> str:
    """The sha256 of ``identity`` as canonical JSON: equal for the same run, different for any other."""
    # (NaN and inf are named, not refused: a run directory is named before its config is
    # checked, and the check gives the one-line error.)
    return hashlib.sha256(json.dumps(identity, sort_keys=True).encode()).hexdigest()


def differences(held: dict, now: dict) -> list[str]:
    """The top-level parts in which the recorded identity ``held`` and ``now`` differ."""
    return sorted(k for k in {*held, *now} if held.get(k) != now.get(k))


def write(path: str | Path, record: dict) -> None:
    """Write ``record`` as JSON, whole or not at all (a value that is not a number is an error)."""
    write_atomic(path, json.dumps(record, indent=2, allow_nan=False) + "\n")


def read(path: str | Path) -> dict:
    """The record at ``path``: :class:`ValueError` if it is not a JSON object, :class:`OSError`
    if it cannot be read."""
    record = json.loads(Path(path).read_text())
    if not isinstance(record, dict):
        raise ValueError(f"not a JSON object but a {type(record).__name__}")
    return record


def _plain(value):
    if isinstance(value, (DictConfig, ListConfig)):
        return OmegaConf.to_container(value, resolve=True)
    if is_dataclass(value):
        return asdict(value)
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


# --- compatibility: what keeps recorded runs, outs and checkpoints their identity -------
# Every rule that makes today's identity of an old config equal to the one recorded for
# it lives here. Removing one changes the digests (train's run directory names) or
# refuses existing reproduce outs.

def _recorded_names(data):
    """Renamed option groups (``commands.RENAMED``, e.g. ``walk_search``, once
    ``locomotion``) under the name they were recorded with, at any depth."""
    if isinstance(data, dict):
        return {RENAMED.get(k, k): _recorded_names(v) for k, v in data.items()}
    return data


# Model options added after runs were recorded: at these defaults they stay out of a
# run's identity, so the runs and experiments recorded before them keep their identity.
NEW_MODEL_DEFAULTS = {"limit_activation": False, "spring": "two_way", "stiffness_poly": None,
                      "series_stiffness": None, "sensor_delay": 0}

# G2P's feedback (closed loop) came after runs were recorded: open loop, its default, stays
# out of the identity of the sections that hold G2P's options (train's algo, reproduce's and
# codesign's g2p), so that open-loop runs and outs keep theirs.
OPEN_LOOP = {"enabled": False, "p": None, "i": None, "delay": 0}
G2P_SECTIONS = ("algo", "g2p")


def model_identity(model: dict) -> dict:
    """The ``model`` part of an identity: the options of :data:`NEW_MODEL_DEFAULTS` only when set."""
    return {k: v for k, v in model.items() if not (k in NEW_MODEL_DEFAULTS and v == NEW_MODEL_DEFAULTS[k])}


# Before each experiment had its own config, every experiment's identity held all
# sections at their defaults, and model.timestep (since removed). They are filled in, so
# an out written then keeps its identity and resumes. Frozen as they were recorded: an
# option added to a section later does not enter the identity of an experiment that does
# not use the section.
EXPERIMENT_SECTIONS_BEFORE = {
    "g2p": {"babbling_samples": 18000, "babbling_discard": 200, "p_jump": 0.01, "hidden": 15, "lr": 0.01,
            "batch_size": 32, "epochs": 20, "val_fraction": 0.2, "refine_epochs": 5, "refine_drop": 0.2,
            "rmse_skip": 0.25, "attempt_samples": 3000, "p2p_levels": 10, "adaptation_refinements": 5},
    "locomotion": {"steps": 10, "threshold": 3.0, "max_exploration": 100, "exploitation": 16, "sigma_top": 6.0,
                   "sigma_scale": 100.0, "sigma_min": 0.01},
    "ppo": {"total_steps": 500000, "rollout": 256, "epochs": 4, "minibatch": 64, "lr": 0.001, "adam_eps": 1e-05,
            "clip": 0.2, "anneal": True, "entropy": 0.01, "value_coef": 0.5, "max_grad_norm": 0.5, "gamma": 0.99,
            "lmbda": 0.95, "hidden": [64, 64], "log_std_init": 0.0},
    "model": {"timestep": 0.01},
}
