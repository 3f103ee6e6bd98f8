"""Reproduce an experiment of the paper: ``python -m tendon_rl.reproduce experiment=NAME``.

    python -m tendon_rl.reproduce experiment=stiffness_sweep            # Figs. 2, 3
    python -m tendon_rl.reproduce experiment=adaptation                 # Fig. 4
    python -m tendon_rl.reproduce experiment=locomotion_g2p             # Fig. 5
    python -m tendon_rl.reproduce experiment=locomotion_ppo runs=5      # Fig. 6
    python -m tendon_rl.reproduce experiment=stiffness_sweep runs=5 stiffness=[0,7000] out=DIR

Writes into ``out``: ``results.csv`` (tidy, one value per row), the figures as PNG and
``report.md`` (statistics and the paper's claims checked). Every file is written whole
or not at all; the same command with the same seed gives the same numbers.

Runs go in batches of ``runs_per_batch`` Monte Carlo runs (at every stiffness value):
each batch's rows are written to ``out/batches/`` when it completes, and PPO batches
checkpoint there as they train. The same command after an interruption (Ctrl-C, a
killed process, a lost machine) skips the completed batches, resumes a PPO batch from
its checkpoint, and gives the same ``results.csv`` byte for byte: a run's numbers do
not depend on which batch it ran in.
"""

from __future__ import annotations

import hashlib
import importlib
import os
import sys
import time
from pathlib import Path

import hydra
import pandas as pd
from omegaconf import DictConfig, OmegaConf

from tendon_rl import identity as identity_
from tendon_rl.commands import CONFIG_DIR, check_choices, renamed_overrides, resolver_text
from tendon_rl.config import body_numerics, body_of
from tendon_rl.envs import bodies
from tendon_rl.errors import ConfigError, one_line_errors
from tendon_rl.experiments import EXPERIMENTS
from tendon_rl.experiments.configs import ExperimentConfig
from tendon_rl.fields import check, describe, outline
from tendon_rl.files import write_atomic
from tendon_rl.report import REQUIRED_COLUMNS, read_results, write_report

COLUMNS = list(REQUIRED_COLUMNS)
MANIFEST = identity_.EXPERIMENT_RECORD
BATCHES = "batches"
# Options that change how an experiment is computed or shown, not its numbers.
NOT_IDENTITY = ("out", "progress", "runs", "runs_per_batch", "checkpoint_s")


def resolve(cfg: DictConfig) -> DictConfig:
    """Check the whole of ``cfg`` (:class:`ConfigError` naming the first field not allowed)."""
    if cfg.experiment not in EXPERIMENTS:
        raise ConfigError(f"experiment must be one of {', '.join(EXPERIMENTS)}; got {cfg.experiment!r}")
    check(cfg, EXPERIMENTS[cfg.experiment].config)
    body = body_of(cfg.body)
    if not body.published and cfg.experiment not in BODY_EXPERIMENTS:
        raise ConfigError(f"experiment={cfg.experiment} is the leg's; body={body.name} runs experiment="
                          f"{', '.join(BODY_EXPERIMENTS)}")
    return cfg


# The experiments any body runs (the others: the walk and gantry variants, or the adaptation
# protocol, are the paper's body's: Body.published).
BODY_EXPERIMENTS = ("stiffness_sweep",)


def identity(cfg: DictConfig) -> dict:
    """What the numbers of an experiment depend on (not where they go, how many runs, or how
    batched): :func:`tendon_rl.identity.experiment`."""
    return identity_.experiment(cfg, NOT_IDENTITY, EXPERIMENTS[cfg.experiment].numerics, body_numerics(cfg.body))


def prepare_out(out: Path, cfg: DictConfig) -> None:
    """Make ``out`` hold ``cfg``'s experiment (a new one, or the same one to go on with),
    or raise :class:`ConfigError` before any work."""
    manifest = out / MANIFEST
    if manifest.exists():
        try:
            held = identity_.read(manifest)
        except ValueError as e:
            raise ConfigError(f"out={out}: {MANIFEST} is unreadable ({e}); choose another out") from None
        if held.get("experiment") != cfg.experiment:
            raise ConfigError(f"out={out} holds results of experiment {held.get('experiment')!r}; "
                              f"choose another out for {cfg.experiment!r}")
        held, now = held.get("identity"), identity(cfg)
        if held != now:
            changed = identity_.differences(held, now) if isinstance(held, dict) else []
            raise ConfigError(f"out={out} holds {cfg.experiment} results of another config (differs in: "
                              f"{', '.join(changed) or 'format'}); choose another out")
    elif (out / "results.csv").exists():
        raise ConfigError(f"out={out} holds a results.csv of an unknown experiment; choose another out")
    try:
        (out / BATCHES).mkdir(parents=True, exist_ok=True)
        probe = out / f".write-test-{os.getpid()}"
        probe.write_text("")
        probe.unlink()
    except OSError as e:
        raise ConfigError(f"out={out} is not a writable directory: {e.strerror or e}") from None
    if not manifest.exists():
        identity_.write(manifest, {"experiment": cfg.experiment, "identity": identity(cfg),
                                   "config": OmegaConf.to_container(cfg, resolve=True)})


def batches(cfg: DictConfig) -> list[range]:
    """The Monte Carlo runs of each batch, ``runs_per_batch`` at a time."""
    return [range(i, min(i + cfg.runs_per_batch, cfg.runs)) for i in range(0, cfg.runs, cfg.runs_per_batch)]


def _batch_name(runs: range) -> str:
    return f"runs-{runs.start:05d}-{runs.stop - 1:05d}"


def write_batch(path: Path, rows: pd.DataFrame) -> None:
    """Write a batch's rows, then their digest: a batch is complete when both are there and agree."""
    text = rows.to_csv(index=False)
    write_atomic(path, text)
    write_atomic(path.with_suffix(".sha256"), hashlib.sha256(text.encode()).hexdigest() + "\n")


def read_batch(path: Path) -> pd.DataFrame | None:
    """A completed batch's rows; None if it did not complete (its digest was never written);
    :class:`ConfigError` naming the file if it was changed or damaged since."""
    digest = path.with_suffix(".sha256")
    if not path.exists() or not digest.exists():
        return None
    if hashlib.sha256(path.read_bytes()).hexdigest() != digest.read_text().strip():
        raise ConfigError(f"{path} is not the batch of results that was written (its digest differs); "
                          "delete it to compute that batch again")
    try:
        return read_results(path)  # the checks of a results.csv: columns, types, finite values
    except (OSError, ValueError) as e:
        raise ConfigError(f"{path} is not a readable batch of results ({e}); "
                          "delete it to compute that batch again") from None


def reproduce(cfg: DictConfig) -> pd.DataFrame:
    """Run the experiment of ``cfg`` and write its results, figures and report into ``cfg.out``."""
    cfg = resolve(cfg)
    out = Path(cfg.out)
    prepare_out(out, cfg)
    exp = EXPERIMENTS[cfg.experiment]
    module = importlib.import_module(exp.module)
    start = time.perf_counter()
    parts, done = [], 0
    plan = batches(cfg)
    for i, runs in enumerate(plan):
        path = out / BATCHES / f"{_batch_name(runs)}.csv"
        rows = read_batch(path)
        if rows is not None:
            parts.append(rows)
            done += 1
            continue
        if cfg.progress:
            print(f"{exp.name}: batch {i + 1}/{len(plan)} (runs {runs.start}-{runs.stop - 1})", file=sys.stderr)
        rows = pd.DataFrame(module.run(cfg, runs, checkpoint=out / BATCHES / f"{_batch_name(runs)}.pt"),
                            columns=COLUMNS)
        write_batch(path, rows)
        parts.append(read_batch(path))  # as a resumed sweep will read it: one path for both
    # One order whatever the batching, so that results.csv is the same file.
    results = pd.concat(parts, ignore_index=True).sort_values(["condition", "stiffness", "run"], kind="stable")
    write_atomic(out / "results.csv", results.to_csv(index=False))
    write_report(results.reset_index(drop=True), out, title=f"{exp.name}: {exp.figure}",
                 config=OmegaConf.to_container(cfg, resolve=True))
    skipped = f" ({done} of {len(plan)} batches were complete already)" if done else ""
    print(f"{exp.name}: {cfg.runs} runs x {len(cfg.stiffness)} stiffness values in "
          f"{time.perf_counter() - start:.1f} s{skipped} -> {out}/results.csv, report.md")
    return results.reset_index(drop=True)


def help_text(root: DictConfig) -> str:
    """``--help``: the experiments and what each one has, then every field of the chosen one."""
    lines = ["python -m tendon_rl.reproduce [experiment=NAME] [OVERRIDE ...]   (--cfg job: the composed config)",
             "", "Experiments (experiment=NAME picks one; experiment=NAME --help shows NAME's fields):"]
    for e in EXPERIMENTS.values():
        own = ", ".join(["the common ones", *outline(e.config, ExperimentConfig)])
        lines += [f"  {e.name:<16} {e.figure}: {e.config.__doc__.split(':', 1)[1].strip()}",
                  f"  {'':<16} fields: {own}"]
    lines += [f"Common fields: {', '.join(outline(ExperimentConfig))}", "",
              f"Fields of experiment={root.experiment} (name=value now, what it is [unit]; what is allowed):"]
    lines += describe(EXPERIMENTS[root.experiment].config, values=root)
    return "\n".join(lines)


OmegaConf.register_new_resolver("tendon_rl.reproduce_help", lambda *, _root_: resolver_text(help_text(_root_)),
                                replace=True)


@hydra.main(version_base=None, config_path=CONFIG_DIR, config_name="reproduce")
def _main(cfg: DictConfig) -> None:
    with one_line_errors("tendon_rl.reproduce", "the completed batches (and a PPO batch's last checkpoint) "
                         "are kept, and the same command goes on from them", cfg.out):
        reproduce(cfg)


def main() -> None:
    sys.argv[1:] = renamed_overrides(sys.argv[1:])
    with one_line_errors("tendon_rl.reproduce", "nothing was run", "."):
        check_choices(sys.argv[1:], "experiment", list(EXPERIMENTS))
        check_choices(sys.argv[1:], "body", bodies.names())
    _main()


if __name__ == "__main__":
    main()
