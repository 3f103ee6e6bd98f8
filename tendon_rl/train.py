"""One run: ``python -m tendon_rl.train [algo=NAME] [task=TASK] [stiffness=K] [seed=S] ...``

Composes the typed config (``configs/train.yaml`` + the structured configs in Hydra's
ConfigStore), checks it, runs the chosen algorithm, prints a one-line summary and
writes ``metrics.json`` and the resolved ``config.yaml`` into the run directory,
``<out>/<algo>/<run id>`` (:func:`tendon_rl.config.run_id`). A run whose complete
``metrics.json`` is there already is not run again. Any Hydra override works, and ``-m``
sweeps: ``python -m tendon_rl.train -m stiffness=0,7000 seed=0,1``.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

from tendon_rl import algos
from tendon_rl.config import config_hash, run_id, validate
from tendon_rl.errors import ConfigError, one_line_errors
from tendon_rl.files import write_atomic

CONFIG_DIR = str(Path(__file__).resolve().parent.parent / "configs")
# Metrics that measure the machine, not the run: kept apart in the record's "timing",
# so that records of the same run compare equal wherever it ran.
TIMING = ("seconds", "steps_per_second", "frames_per_second")


def write_json(path: Path, data) -> None:
    """Write JSON atomically (no NaN: a value that is not a number is an error)."""
    write_atomic(path, json.dumps(data, indent=2, allow_nan=False) + "\n")


def completed(run_dir: Path, digest: str) -> dict | None:
    """The record of the run in ``run_dir`` if it completed with config digest ``digest``.

    ``metrics.json`` is written last and atomically, so it is whole or absent; one that
    does not parse, or is another config's, does not count as complete (and is redone)."""
    path = run_dir / "metrics.json"
    if not path.exists():
        return None
    try:
        record = json.loads(path.read_text())
    except (OSError, ValueError) as e:
        print(f"tendon_rl.train: {path} is unreadable ({e}); running again", file=sys.stderr)
        return None
    if not isinstance(record, dict) or record.get("config_hash") != digest:
        print(f"tendon_rl.train: {path} belongs to another config; running again", file=sys.stderr)
        return None
    return record


def run(cfg: DictConfig, run_dir: Path) -> dict:
    """Check ``cfg``, run its algorithm, write ``metrics.json`` and ``config.yaml``;
    a run already completed in ``run_dir`` is returned as it was, not run again."""
    algo = algos.registry.of(cfg)
    if cfg.task is None:
        cfg.task = algo.task
    validate(cfg)
    digest = config_hash(cfg)
    record = completed(run_dir, digest)
    if record is not None:
        print(f"tendon_rl.train: {run_dir} is complete; not run again (delete it to rerun)", file=sys.stderr)
        return record
    try:
        run_dir.mkdir(parents=True, exist_ok=True)
        write_atomic(run_dir / "config.yaml", OmegaConf.to_yaml(cfg, resolve=True))
    except OSError as e:
        raise ConfigError(f"the run directory {run_dir} is not writable: {e.strerror or e}") from None
    start = time.perf_counter()
    metrics = algo.run(cfg, run_dir)
    timing = {"seconds": time.perf_counter() - start} | {k: metrics.pop(k) for k in TIMING if k in metrics}
    record = {"algo": algo.name, "task": cfg.task, "stiffness": cfg.stiffness, "seed": cfg.seed,
              "num_envs": cfg.num_envs, "run_id": run_id(cfg), "config_hash": digest, **metrics,
              "timing": timing}
    write_json(run_dir / "metrics.json", record)
    return record


def summary(record: dict, run_dir: Path) -> str:
    """One line: the algorithm's own summary if it has one, else the scalar metrics (and the
    mean of nested ones); curves are left to the files."""
    algo = algos.registry.get(record.get("algo"))
    if algo is not None and algo.summary is not None:
        return f"{algo.summary(record)} -> {run_dir}"

    def shown(k, v):
        if isinstance(v, float):
            return f"{k}={v:.4g}"
        if k == "timing":
            return ", ".join(f"{name}={x:.4g}" for name, x in v.items())
        if isinstance(v, dict):
            return f"{k}={v['mean']:.4g}" if "mean" in v else None
        return None if isinstance(v, list) or k == "config_hash" else f"{k}={v}"
    parts = [s for s in (shown(k, v) for k, v in record.items()) if s]
    return f"{', '.join(parts)} -> {run_dir}"


algos.load_plugins()
OmegaConf.register_new_resolver("tendon_rl.run_id", lambda *, _root_: run_id(_root_), replace=True)


@hydra.main(version_base=None, config_path=CONFIG_DIR, config_name="train")
def main(cfg: DictConfig) -> None:
    run_dir = Path(HydraConfig.get().runtime.output_dir)
    with one_line_errors("tendon_rl.train", f"{run_dir} has no metrics.json, so the same command runs it "
                         "again (PPO resumes from its last checkpoint)", run_dir):
        record = run(cfg, run_dir)
    print(summary(record, run_dir))


if __name__ == "__main__":
    main()
