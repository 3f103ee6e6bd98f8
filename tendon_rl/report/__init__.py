"""Statistics, figures and a Markdown report from a tidy results table.

One module per experiment (:mod:`~tendon_rl.report.stiffness_sweep`,
:mod:`~tendon_rl.report.adaptation`, :mod:`~tendon_rl.report.locomotion_g2p`,
:mod:`~tendon_rl.report.locomotion_ppo`), each with its summaries, claims, figures and
report section behind one interface (:mod:`~tendon_rl.report.experiment`), listed in
:mod:`~tendon_rl.report.registry`. Shared: the table's columns and checks
(:mod:`~tendon_rl.report.schema`), statistics (:mod:`~tendon_rl.report.stats`), claims
(:mod:`~tendon_rl.report.claims`), formatting (:mod:`~tendon_rl.report.fmt`) and
figures (:mod:`~tendon_rl.report.plots`); :mod:`~tendon_rl.report.document` puts them together.

Command line: ``python -m tendon_rl.report results.csv OUT_DIR [--title TITLE]``.
"""

from tendon_rl.report.claims import FAILS, HOLDS, MID_RANGE, NOT_TESTABLE, Check, Claim
from tendon_rl.report.document import evaluate_claims, make_figures, paired_comparisons, write_report
from tendon_rl.report.experiment import COMPARISON_COLUMNS
from tendon_rl.report.fmt import cell, fk, md_table
from tendon_rl.report.locomotion_g2p import LOCOMOTION_COLUMNS, locomotion_summary
from tendon_rl.report.locomotion_ppo import PPO_COLUMNS, PPO_THRESHOLD, ppo_summary
from tendon_rl.report.plots import k_colors, save_fig
from tendon_rl.report.schema import REQUIRED_COLUMNS, read_results, validate_results
from tendon_rl.report.stats import (bootstrap_ci, iqm_ci, paired_bootstrap_ci, performance_profile,
                                    probability_of_improvement, summarize, unpaired_bootstrap_ci,
                                    wilcoxon_p, wilson_ci)

__all__ = [
    "FAILS", "HOLDS", "MID_RANGE", "NOT_TESTABLE", "Check", "Claim", "evaluate_claims", "make_figures",
    "paired_comparisons", "write_report", "COMPARISON_COLUMNS", "cell", "fk", "md_table", "LOCOMOTION_COLUMNS",
    "locomotion_summary", "PPO_COLUMNS", "PPO_THRESHOLD", "ppo_summary", "k_colors", "save_fig",
    "REQUIRED_COLUMNS", "read_results", "validate_results", "bootstrap_ci", "iqm_ci", "paired_bootstrap_ci",
    "performance_profile", "probability_of_improvement", "summarize", "unpaired_bootstrap_ci", "wilcoxon_p",
    "wilson_ci",
]
