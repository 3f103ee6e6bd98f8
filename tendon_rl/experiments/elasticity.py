"""The elasticity experiment (issue 12): Experiment 1's protocol on real tendons.

Each spring kind of :data:`~tendon_rl.experiments.configs.SPRING_KINDS` runs Experiment 1
exactly (:func:`tendon_rl.experiments.stiffness_sweep.sweep`: babble -> map -> a cyclical
and a p2p attempt, the same paired seeds and K grid), so its ``two_way`` rows are
Experiment 1's rows, bit for bit. The kinds run one after another, each one batch over K x
runs: a kind changes the model's text (the spring's dead band; the series tendons'
sliders and another integrator), and one batched simulation holds one model.

Rows: Experiment 1's, with ``condition`` = the kind, and ``spring_work`` (``task`` =
cyclical, ``joint`` = ""): the energy the springs (parallel and series) give back to the
leg per cycle of the cyclical attempt, J, over the part the RMSE scores.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
from omegaconf import OmegaConf

from tendon_rl.envs.tasks import energy_returned
from tendon_rl.experiments import stiffness_sweep
from tendon_rl.files import write_atomic
from tendon_rl.targets import CYCLICAL_FREQUENCY

NAME = "elasticity"


def model_options(cfg, kind: str) -> dict:
    """The leg of a spring kind: the experiment's ``model`` options with its spring."""
    options = OmegaConf.to_container(cfg.model, resolve=True)
    if kind == "tension_only":
        options["spring"] = "tension_only"
    elif kind == "series":
        # Euler and implicitfast diverge at 100 Hz above about 1e4 N/m; discrete is stable to 1e7.
        options |= {"series_stiffness": float(cfg.series_stiffness), "integrator": "discrete"}
    return options


def spring_work(s: stiffness_sweep.Sweep, skip: float, dt: float) -> np.ndarray:
    """Per run: the energy all springs return per cycle of the cyclical attempt, J, over its
    samples after the first ``skip`` share (those the RMSE ignores)."""
    energy = s.attempts["cyclical"]["elastic_energy"].numpy().astype(np.float64)  # [R, T, tendons]
    start = int(round(skip * energy.shape[1]))
    scored = energy[:, start:]
    cycles = (scored.shape[1] - 1) * dt * CYCLICAL_FREQUENCY
    return energy_returned(np.moveaxis(scored, 1, 0)).sum(axis=-1) / cycles


def kind_rows(cfg, runs, kind: str) -> list[dict]:
    """One kind's rows of Monte Carlo runs ``runs`` at every stiffness."""
    s = stiffness_sweep.sweep(cfg, runs, **model_options(cfg, kind))
    work = spring_work(s, cfg.g2p.rmse_skip, s.g2p.dt)
    return stiffness_sweep.rows(s, NAME, kind) + [
        dict(experiment=NAME, condition=kind, stiffness=k, run=i, task="cyclical", step=0, joint="",
             metric="spring_work", value=float(work[m]))
        for m, (k, i) in enumerate(s.members) if not s.g2p.diverged[m]]


def run(cfg, runs, checkpoint=None) -> list[dict]:
    """Rows of Monte Carlo runs ``runs`` (indices) at every stiffness, for every kind of ``cfg``.

    Each kind's rows are kept beside ``checkpoint`` (``<batch>-<kind>.csv``, written whole)
    as the kind completes, so a batch interrupted after a kind goes on with the next one."""
    rows = []
    for kind in cfg.kinds:
        path = None if checkpoint is None else Path(checkpoint).with_name(f"{Path(checkpoint).stem}-{kind}.csv")
        if path is not None and path.exists():
            done = pd.read_csv(path, keep_default_na=False)  # (floats round-trip exactly through CSV)
            rows += done.to_dict("records")
            continue
        part = kind_rows(cfg, runs, kind)
        if path is not None:
            write_atomic(path, pd.DataFrame(part).to_csv(index=False))
        rows += part
    return rows
