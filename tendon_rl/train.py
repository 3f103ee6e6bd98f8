"""One run: ``python -m tendon_rl.train [algo=NAME] [task=TASK] [stiffness=K] [seed=S] ...``

Composes the typed config (``tendon_rl/configs/train.yaml`` + the structured configs in
Hydra's ConfigStore), checks all of it, runs the chosen algorithm, prints a one-line
summary and writes ``metrics.json`` and the resolved ``config.yaml`` into the run
directory, ``<out>/<algo>/<run id>`` (:func:`run_id`). A run whose complete
``metrics.json`` is there already is not run again. Any Hydra override works, and ``-m``
sweeps: ``python -m tendon_rl.train -m stiffness=0,7000 seed=0,1``.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

from tendon_rl import algos, config
from tendon_rl import identity as identity_
from tendon_rl.commands import CONFIG_DIR, check_choices, remove_if_empty, renamed_overrides, resolver_text
from tendon_rl.config import NOT_IDENTITY, TrainConfig, stiffness_text, stiffness_value
from tendon_rl.envs import bodies
from tendon_rl.envs.tasks import TASKS
from tendon_rl.errors import ConfigError, one_line_errors
from tendon_rl.fields import describe
from tendon_rl.files import write_atomic

# Metrics that measure the machine, not the run: kept apart in the record's "timing",
# so that records of the same run compare equal wherever it ran.
TIMING = ("seconds", "steps_per_second", "frames_per_second")


def identity(cfg: DictConfig) -> dict:
    """What a run computes (:func:`tendon_rl.identity.of`), with the algorithm's name and its
    task: naming the default task or leaving it out is the same run. ``stiffness`` is a
    plain list, or a number as the float it always was."""
    algo = algos.registry.of(cfg)
    numerics = {"numerics": algo.numerics} if algo.numerics > 1 else {}  # (absent at 1: older runs keep their ids)
    return identity_.of(cfg, NOT_IDENTITY, config.body_numerics(cfg.body), algo_name=algo.name,
                        task=algo.task if cfg.task is None else cfg.task, stiffness=stiffness_value(cfg.stiffness),
                        **numerics)


def config_hash(cfg: DictConfig) -> str:
    """The digest of the run's identity: the ``config_hash`` of its ``metrics.json``."""
    return identity_.digest(identity(cfg))


def run_id(cfg: DictConfig) -> str:
    """The run's directory name: readable for the fields a sweep varies, unique by digest:
    ``<task>-k<stiffness>-s<seed>-<digest>``, a stiffness per tendon as ``k1000-2000-4000``."""
    data = identity(cfg)
    return f"{data['task']}-k{_text(data['stiffness'])}-s{data['seed']}-{identity_.digest(data)[:10]}"


def _text(k) -> str:
    try:
        return stiffness_text(k)
    except (TypeError, ValueError):  # (named before it is checked: the check gives the error)
        return str(k)


def completed(run_dir: Path, digest: str) -> dict | None:
    """The record of the run in ``run_dir`` if it completed with config digest ``digest``.

    ``metrics.json`` is written last and atomically, so it is whole or absent; one that
    does not parse, or is another config's, does not count as complete (and is redone)."""
    path = run_dir / identity_.RUN_RECORD
    if not path.exists():
        return None
    try:
        record = identity_.read(path)
    except (OSError, ValueError) as e:
        print(f"tendon_rl.train: {path} is unreadable ({e}); running again", file=sys.stderr)
        return None
    if record.get("config_hash") != digest:
        print(f"tendon_rl.train: {path} belongs to another config; running again", file=sys.stderr)
        return None
    return record


def validate(cfg: DictConfig) -> None:
    """Raise :class:`ConfigError` naming the first field of ``cfg`` not allowed, the
    algorithm's options and task included (``task`` unset: the algorithm's own)."""
    algo = algos.registry.of(cfg)
    config.validate(cfg)
    task = algo.task if cfg.task is None else cfg.task
    algo.check_task(task)
    body = config.body_of(cfg.body)
    # The model variant each task runs on (G2P's air, no env task: in the air).
    variant = {t: TASKS[t].variant if t in TASKS else "air" for t in (task, *(algo.tasks or TASKS))}
    if variant[task] not in body.variants:
        others = [t for t in (algo.tasks or TASKS) if variant[t] in body.variants]
        raise ConfigError(f"task={task} is the leg's; body={body.name} runs "
                          + (f"task={', '.join(others[:-1])}{' or ' if len(others) > 1 else ''}{others[-1]}" if others
                             else f"no task of algo={algo.name}"))


def run(cfg: DictConfig, run_dir: Path) -> dict:
    """Check ``cfg``, run its algorithm, write ``metrics.json`` and ``config.yaml``;
    a run already completed in ``run_dir`` is returned as it was, not run again."""
    algo = algos.registry.of(cfg)
    if cfg.task is None:
        cfg.task = algo.task
    validate(cfg)
    cfg.stiffness = stiffness_value(cfg.stiffness)  # (what config.yaml and the algorithm see)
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
    record = {"algo": algo.name, "task": cfg.task, "stiffness": stiffness_value(cfg.stiffness), "seed": cfg.seed,
              "run_id": run_id(cfg), "config_hash": digest, **metrics, "timing": timing}
    identity_.write(run_dir / identity_.RUN_RECORD, record)
    return record


def summary(record: dict, run_dir: Path) -> str:
    """One line: the algorithm's own summary if it has one, else the scalar metrics (and the
    mean of nested ones); curves are left to the files."""
    algo = algos.registry.get(record["algo"]) if record.get("algo") in algos.names() else None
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


def objective_value(record: dict, path: str) -> float:
    """The number at ``path`` (keys joined by dots) of a run's record: what a sweeper minimises."""
    value = record
    for key in path.split("."):
        if not isinstance(value, dict) or key not in value:
            names = [k for k, v in record.items() if isinstance(v, (int, float, dict)) and k != "timing"]
            raise ConfigError(f"objective={path} names no number of this run's metrics.json (it has: "
                              f"{', '.join(names)}; a dot goes into one, e.g. rmse_p2p.mean)")
        value = value[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"objective={path} is not a number in this run's metrics.json; got {value!r}")
    return float(value)


def help_text(root: DictConfig) -> str:
    """``--help``: the algorithms, then every field of this config (the chosen algorithm's
    options included) with its documentation."""
    algo = algos.registry.of(root)
    lines = ["python -m tendon_rl.train [OVERRIDE ...]   (-m: a sweep; --cfg job: the composed config)", "",
             "Algorithms (algo=NAME picks one; algo=NAME --help shows NAME's fields, algo.*):"]
    for name in algos.names():
        a = algos.registry.get(name)
        doc = " ".join((a.config.__doc__ or "").split())
        doc = "" if doc.startswith(f"{a.config.__name__}(") else f"{doc} "  # (a dataclass's own: its signature)
        lines.append(f"  {name:<8} {doc}Default task: {a.task}.")
    lines += ["", f"Fields of algo={algo.name} (name=value now, what it is [unit]; what is allowed):"]
    lines += describe(TrainConfig, values=root)
    return "\n".join(lines)


algos.load_plugins()
OmegaConf.register_new_resolver("tendon_rl.run_id", lambda *, _root_: run_id(_root_), replace=True)
OmegaConf.register_new_resolver("tendon_rl.train_help", lambda *, _root_: resolver_text(help_text(_root_)),
                                replace=True)


@hydra.main(version_base=None, config_path=CONFIG_DIR, config_name="train")
def _main(cfg: DictConfig) -> float | None:
    """One run; returns its ``objective`` (for a sweeper such as Optuna's), or None."""
    run_dir = Path(HydraConfig.get().runtime.output_dir)
    try:
        with one_line_errors("tendon_rl.train", f"{run_dir} has no metrics.json, so the same command runs it "
                             "again (PPO resumes from its last checkpoint)", run_dir):
            record = run(cfg, run_dir)
    finally:
        remove_if_empty(run_dir)  # Hydra made it before the config was checked
    print(summary(record, run_dir))
    if cfg.objective is None:
        return None
    with one_line_errors("tendon_rl.train", f"the run is complete in {run_dir}", run_dir):
        return objective_value(record, cfg.objective)


def main() -> None:
    sys.argv[1:] = renamed_overrides(sys.argv[1:], "algo.")
    with one_line_errors("tendon_rl.train", "nothing was run", "."):
        check_choices(sys.argv[1:], "algo", algos.names())
        check_choices(sys.argv[1:], "body", bodies.names())
    _main()


if __name__ == "__main__":
    main()
