"""Reproduce an experiment of the paper: ``python -m tendon_rl.reproduce experiment=NAME``.

    python -m tendon_rl.reproduce experiment=stiffness_sweep            # Figs. 2, 3
    python -m tendon_rl.reproduce experiment=adaptation                 # Fig. 4
    python -m tendon_rl.reproduce experiment=locomotion_g2p             # Fig. 5
    python -m tendon_rl.reproduce experiment=locomotion_ppo runs=5      # Fig. 6
    python -m tendon_rl.reproduce experiment=stiffness_sweep runs=5 stiffness=[0,7000] out=DIR

Writes into ``out``: ``results.csv`` (tidy, one value per row), the figures as PNG and
``report.md`` (statistics and the paper's claims checked). Every file is written whole
or not at all; the same command with the same seed gives the same numbers.
"""

from __future__ import annotations

import importlib
import json
import math
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import hydra
import pandas as pd
from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig, OmegaConf

from tendon_rl.algos.g2p.core import G2PConfig, check_config
from tendon_rl.algos.g2p.locomotion import LocomotionConfig
from tendon_rl.algos.ppo import PPOConfig
from tendon_rl.config import ConfigError, ModelConfig, validate_model
from tendon_rl.experiments import EXPERIMENTS
from tendon_rl.report import write_report

COLUMNS = ["experiment", "condition", "stiffness", "run", "task", "step", "joint", "metric", "value"]
MANIFEST = "experiment.json"


@dataclass
class ReproduceConfig:
    """An experiment of the paper, at its published protocol unless overridden."""

    experiment: str = "stiffness_sweep"  # stiffness_sweep | adaptation | locomotion_g2p | locomotion_ppo
    runs: int | None = None  # Monte Carlo runs; None: the published number (50; 100 for locomotion_g2p)
    stiffness: list[float] | None = None  # stiffness values, N/m; None: the published ones
    out: str | None = None  # output directory; None: results/<experiment>
    seed: int = 0  # run i uses seed * 1e6 + i, paired across stiffness
    progress: bool = True  # progress bars
    g2p: G2PConfig = field(default_factory=G2PConfig)
    locomotion: LocomotionConfig = field(default_factory=LocomotionConfig)
    ppo: PPOConfig = field(default_factory=PPOConfig)
    model: ModelConfig = field(default_factory=ModelConfig)


ConfigStore.instance().store(name="reproduce_schema", node=ReproduceConfig)


def resolve(cfg: DictConfig) -> DictConfig:
    """Check ``cfg`` and fill in the experiment's defaults; :class:`ConfigError` if not allowed."""
    if cfg.experiment not in EXPERIMENTS:
        raise ConfigError(f"experiment must be one of {', '.join(EXPERIMENTS)}; got {cfg.experiment!r}")
    exp = EXPERIMENTS[cfg.experiment]
    cfg = cfg.copy()
    if cfg.runs is None:
        cfg.runs = exp.runs
    if isinstance(cfg.runs, bool) or cfg.runs < 1:
        raise ConfigError(f"runs must be an integer >= 1; got {cfg.runs!r}")
    if cfg.stiffness is None:
        cfg.stiffness = list(exp.stiffness)
    ks = list(cfg.stiffness)
    if not ks:
        raise ConfigError(f"stiffness must be a non-empty list ({exp.stiffness_meaning}); got []")
    for k in ks:
        if not (isinstance(k, (int, float)) and math.isfinite(k) and k >= 0):
            raise ConfigError(f"stiffness values must be finite numbers >= 0 (N/m); got {k!r}")
    if exp.stiffness_count is not None and len(ks) != exp.stiffness_count:
        raise ConfigError(f"stiffness must have {exp.stiffness_count} values for {exp.name} "
                          f"({exp.stiffness_meaning}); got {len(ks)}")
    if exp.stiffness_count is None and len(set(ks)) != len(ks):
        raise ConfigError(f"stiffness values must be distinct; got {ks}")
    if cfg.seed < 0:
        raise ConfigError(f"seed must be an integer >= 0; got {cfg.seed}")
    validate_model(cfg.model)
    try:
        check_config(cfg.g2p)
    except ConfigError as e:
        raise ConfigError(f"g2p.{e}") from None
    if cfg.out is None:
        cfg.out = str(Path("results") / exp.name)
    return cfg


def prepare_out(out: Path, experiment: str) -> None:
    """Make ``out`` writable for ``experiment``, or raise :class:`ConfigError` before any work."""
    manifest = out / MANIFEST
    if manifest.exists():
        held = json.loads(manifest.read_text()).get("experiment")
        if held != experiment:
            raise ConfigError(f"out={out} holds results of experiment {held!r}; choose another out for {experiment!r}")
    elif (out / "results.csv").exists():
        raise ConfigError(f"out={out} holds a results.csv of an unknown experiment; choose another out")
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / f".write-test-{os.getpid()}"
        probe.write_text("")
        probe.unlink()
    except OSError as e:
        raise ConfigError(f"out={out} is not a writable directory: {e.strerror or e}") from None


def _atomic(path: Path, write) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    write(tmp)
    os.replace(tmp, path)


def reproduce(cfg: DictConfig) -> pd.DataFrame:
    """Run the experiment of ``cfg`` and write its results, figures and report into ``cfg.out``."""
    cfg = resolve(cfg)
    out = Path(cfg.out)
    prepare_out(out, cfg.experiment)
    exp = EXPERIMENTS[cfg.experiment]
    start = time.perf_counter()
    rows = importlib.import_module(exp.module).run(cfg)
    results = pd.DataFrame(rows, columns=COLUMNS)
    _atomic(out / MANIFEST, lambda p: p.write_text(json.dumps(
        {"experiment": cfg.experiment, "config": OmegaConf.to_container(cfg, resolve=True)}, indent=2)))
    _atomic(out / "results.csv", lambda p: results.to_csv(p, index=False))
    write_report(results, out, title=f"{exp.name}: {exp.figure}")
    print(f"{exp.name}: {cfg.runs} runs x {len(cfg.stiffness)} stiffness values in "
          f"{time.perf_counter() - start:.1f} s -> {out}/results.csv, report.md")
    return results


@hydra.main(version_base=None, config_path=None, config_name="reproduce_schema")
def main(cfg: DictConfig) -> None:
    try:
        reproduce(cfg)
    except ConfigError as e:
        print(f"tendon_rl.reproduce: error: {e}", file=sys.stderr)
        raise SystemExit(2) from None


if __name__ == "__main__":
    main()
