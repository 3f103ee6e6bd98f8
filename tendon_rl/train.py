"""One run: ``python -m tendon_rl.train [algo=NAME] [task=TASK] [stiffness=K] [seed=S] ...``

Composes the typed config (``configs/train.yaml`` + the structured configs in Hydra's
ConfigStore), checks it, runs the chosen algorithm, prints a one-line summary and
writes ``metrics.json`` and the resolved ``config.yaml`` into the run directory.
Any Hydra override works, and ``-m`` sweeps: ``python -m tendon_rl.train -m stiffness=0,7000``.
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

from tendon_rl import algos
from tendon_rl.config import ConfigError, validate

CONFIG_DIR = str(Path(__file__).resolve().parent.parent / "configs")


def write_json(path: Path, data) -> None:
    """Write JSON atomically: the file is complete or absent, never half-written."""
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(data, indent=2, allow_nan=False) + "\n")
    os.replace(tmp, path)


def run(cfg: DictConfig, run_dir: Path) -> dict:
    """Check ``cfg``, run its algorithm, write ``metrics.json`` and ``config.yaml``."""
    algo = algos.registry.of(cfg)
    if cfg.task is None:
        cfg.task = algo.task
    validate(cfg)
    run_dir.mkdir(parents=True, exist_ok=True)
    (run_dir / "config.yaml").write_text(OmegaConf.to_yaml(cfg, resolve=True))
    metrics = algo.run(cfg, run_dir)
    record = {"algo": algo.name, "task": cfg.task, "stiffness": cfg.stiffness, "seed": cfg.seed,
              "num_envs": cfg.num_envs, **metrics}
    write_json(run_dir / "metrics.json", record)
    return record


def summary(record: dict, run_dir: Path) -> str:
    """One line: the scalar metrics (and the mean of nested ones); curves are left to the files."""
    def shown(k, v):
        if isinstance(v, float):
            return f"{k}={v:.4g}"
        if isinstance(v, dict):
            return f"{k}={v['mean']:.4g}" if "mean" in v else None
        return None if isinstance(v, list) else f"{k}={v}"
    parts = [s for s in (shown(k, v) for k, v in record.items()) if s]
    return f"{', '.join(parts)} -> {run_dir}"


algos.load_plugins()


@hydra.main(version_base=None, config_path=CONFIG_DIR, config_name="train")
def main(cfg: DictConfig) -> None:
    run_dir = Path(HydraConfig.get().runtime.output_dir)
    try:
        record = run(cfg, run_dir)
    except ConfigError as e:
        # A bad value is the user's to fix: one line naming it, not a traceback.
        print(f"tendon_rl.train: error: {e}", file=sys.stderr)
        raise SystemExit(2) from None
    print(summary(record, run_dir))


if __name__ == "__main__":
    main()
