"""Algorithms by name: ``algo=<name>`` on the command line picks one.

An algorithm is a config dataclass (its typed, documented options; see
:mod:`tendon_rl.fields`) and a function ``run(cfg, run_dir) -> dict`` of metrics, given
itself or as ``"module:function"``, imported when a run starts: composing and checking a
config imports no algorithm's code. Registering stores the config in Hydra's ConfigStore
under group ``algo``. tendon_rl's own algorithms register on import of
:mod:`tendon_rl.algos`; another package registers its own by naming a module in the
``tendon_rl.algos`` entry-point group, which :func:`load_plugins` imports.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass, is_dataclass
from importlib.metadata import entry_points
from pathlib import Path
from typing import Callable

from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig, OmegaConf

from tendon_rl.envs.tasks import TASKS
from tendon_rl.errors import ConfigError

Run = Callable[[DictConfig, Path], dict]
Summary = Callable[[dict], str]


@dataclass(frozen=True)
class Algo:
    name: str
    config: type
    run_by: Run | str  # the function, or where it lives: "module:function"
    task: str = "babble"  # the task a run gets when the command line names none
    summary_by: Summary | str | None = None  # the run's record -> its one-line summary, quantities with units
    tasks: tuple[str, ...] | None = None  # what it runs on; None: every task of the leg
    about: str = ""  # what ``tasks`` means, for the error naming them
    # The version of its numbers: raised when a fix changes what the same config computes,
    # so that a run directory computed before is not taken for the run (in its identity from 2).
    numerics: int = 1

    def run(self, cfg: DictConfig, run_dir: Path) -> dict:
        return _function(self.run_by)(cfg, run_dir)

    @property
    def summary(self) -> Summary | None:
        return None if self.summary_by is None else _function(self.summary_by)

    def check_task(self, task: str) -> None:
        if self.tasks is None and task not in TASKS:
            raise ConfigError(f"task must be one of {', '.join(TASKS)}; got {task!r}")
        if self.tasks is not None and task not in self.tasks:
            raise ConfigError(f"algo={self.name}: task must be one of {', '.join(self.tasks)}"
                              f"{f' ({self.about})' if self.about else ''}; got {task!r}")


def _function(f):
    """``f``, or the function ``"module:function"`` names (its module imported now)."""
    if isinstance(f, str):
        module, _, name = f.partition(":")
        f = getattr(importlib.import_module(module), name)
    return f


_ALGOS: dict[str, Algo] = {}


def register(name: str, config: type, run: Run | str, task: str = "babble", tasks=None, about: str = "",
             summary: Summary | str | None = None, numerics: int = 1) -> None:
    """Make ``algo=name`` run ``run`` with options ``config`` (a dataclass), on ``task``
    unless the command line names another (one of ``tasks``, if given); ``summary``
    (optional) writes the line ``train`` prints for a run's record (else: its scalar
    metrics). ``run`` and ``summary`` may be given as ``"module:function"``. ``numerics``:
    see :attr:`Algo.numerics`."""
    if not is_dataclass(config):
        raise TypeError(f"algo {name!r}: config must be a dataclass; got {config!r}")
    _ALGOS[name] = Algo(name, config, run, task, summary, None if tasks is None else tuple(tasks), about, numerics)
    ConfigStore.instance().store(group="algo", name=name, node=config)


def names() -> list[str]:
    return sorted(_ALGOS)


def get(name: str) -> Algo:
    """The algorithm registered as ``name``; :class:`ConfigError` listing the names if none is."""
    if name not in _ALGOS:
        raise ConfigError(f"algo must be one of {', '.join(names())}; got {name!r}")
    return _ALGOS[name]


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
