"""The one interface an experiment's report module provides, and what each part receives.

An experiment's module subclasses :class:`ExperimentReport`, overrides the parts it has
and puts an instance, ``REPORT``, in :mod:`tendon_rl.report.registry`. The report never
asks which experiment it is writing: it calls these parts for every experiment in the table.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import pandas as pd

from tendon_rl.report.claims import Claim
from tendon_rl.report.stats import summarize

#: Columns of a run-paired comparison table (``comparisons.csv``).
COMPARISON_COLUMNS = [
    "experiment", "task", "joint", "step", "a", "b", "n", "mean_a", "mean_b",
    "mean_diff", "ci_lo", "ci_hi", "p_wilcoxon", "note",
]


@dataclass
class Context:
    """What every part receives: the validated table, the statistics' settings, the config
    the experiment recorded (``{}`` if none) and the tables computed so far."""

    df: pd.DataFrame
    n_boot: int = 2000
    level: float = 0.95
    seed: int = 0
    config: Mapping = field(default_factory=dict)
    tables: dict[str, pd.DataFrame] = field(default_factory=dict)  # file name -> an experiment's summary

    @cached_property
    def summary(self) -> pd.DataFrame:
        """:func:`tendon_rl.report.summarize` of the whole table."""
        return summarize(self.df, n_boot=self.n_boot, level=self.level, seed=self.seed)

    def rows(self, experiment: str) -> pd.DataFrame:
        return self.df[self.df["experiment"] == experiment]


@dataclass(frozen=True)
class Figure:
    path: Path
    caption: str


class ExperimentReport:
    """An experiment's part of the report. Every part defaults to nothing."""

    #: The value of the table's ``experiment`` column this module reports.
    name: str = ""
    #: The order its conditions are listed in (others follow, sorted).
    condition_order: tuple[str, ...] = ()
    #: What its ``condition`` column means, for "What was run" ("" says nothing).
    condition_meaning: str = ""

    def summaries(self, ctx: Context) -> dict[str, pd.DataFrame]:
        """Its own summary tables, by file name (an empty one is not written)."""
        return {}

    def comparisons(self, ctx: Context) -> pd.DataFrame | None:
        """Its run-paired comparisons (:data:`COMPARISON_COLUMNS`), each pair once."""
        return None

    def comparison_section(self, comp: pd.DataFrame) -> list[str]:
        """Markdown of its rows of ``comparisons.csv`` (``comp``, not empty)."""
        return []

    def claims(self, ctx: Context) -> list[Claim]:
        """The paper's claims its rows test."""
        return []

    def section(self, ctx: Context, summary: pd.DataFrame) -> tuple[list[str], tuple[str, ...]]:
        """Markdown of its results (``summary``: its rows of ``ctx.summary``), and the metrics
        shown there; the others go in a generic table."""
        return [], ()

    def figures(self, ctx: Context, out_dir: Path) -> list[Figure]:
        """Its figures, written into ``out_dir``, each with its caption."""
        return []
