"""Algorithms by name: ``algo=<name>`` on the command line picks one.

An algorithm is a config dataclass (its typed, documented options) and a function
``run(cfg, run_dir) -> dict`` of metrics. Registering stores the config in Hydra's
ConfigStore under group ``algo``. tendon_rl's own algorithms register on import of
:mod:`tendon_rl.algos`; another package registers its own by naming a module in the
``tendon_rl.algos`` entry-point group, which :func:`load_plugins` imports.
"""

from __future__ import annotations

from dataclasses import dataclass, is_dataclass
from importlib.metadata import entry_points
from pathlib import Path
from typing import Callable

from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig, OmegaConf

Run = Callable[[DictConfig, Path], dict]
Summary = Callable[[dict], str]


@dataclass(frozen=True)
class Algo:
    name: str
    config: type
    run: Run
    task: str = "babble"  # the task a run gets when the command line names none
    summary: Summary | None = None  # the run's record -> its one-line summary, quantities with units


_ALGOS: dict[str, Algo] = {}


def register(name: str, config: type, run: Run, task: str = "babble", summary: Summary | None = None) -> None:
    """Make ``algo=name`` run ``run`` with options ``config`` (a dataclass), on ``task``
    unless the command line names another; ``summary`` (optional) writes the line
    ``train`` prints for a run's record (else: its scalar metrics)."""
    if not is_dataclass(config):
        raise TypeError(f"algo {name!r}: config must be a dataclass; got {config!r}")
    _ALGOS[name] = Algo(name, config, run, task, summary)
    ConfigStore.instance().store(group="algo", name=name, node=config)


def names() -> list[str]:
    return sorted(_ALGOS)


def get(name: str) -> Algo | None:
    """The algorithm registered as ``name``, or None."""
    return _ALGOS.get(name)


def of(cfg: DictConfig) -> Algo:
    """The algorithm whose config ``cfg.algo`` is."""
    kind = OmegaConf.get_type(cfg.algo)
    for algo in _ALGOS.values():
        if algo.config is kind:
            return algo
    raise KeyError(f"algo config {kind!r} is not registered; available: {', '.join(names())}")


def load_plugins() -> None:
    """Import every module named in the ``tendon_rl.algos`` entry-point group."""
    for ep in entry_points(group="tendon_rl.algos"):
        ep.load()
