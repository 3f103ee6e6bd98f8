"""``python -m tendon_rl.report results.csv OUT_DIR [--title T]``: write the report of a results table.

The config the experiment recorded (``experiment.json`` beside ``results.csv``, written by
``tendon_rl.reproduce``) is read when it is there: Fig. 5 draws the success threshold the
experiment was run with."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import Sequence

from tendon_rl import identity
from tendon_rl.errors import ConfigError, one_line_errors
from tendon_rl.report.document import write_report
from tendon_rl.report.schema import read_results

def recorded_config(results: Path) -> dict:
    """The ``config`` of the ``experiment.json`` beside ``results``; {} if there is none."""
    path = Path(results).parent / identity.EXPERIMENT_RECORD
    if not path.exists():
        return {}
    try:
        config = identity.read(path).get("config", {})
    except (OSError, ValueError) as e:
        raise ValueError(f"{path} is not a readable experiment record ({e})") from None
    return config if isinstance(config, dict) else {}


def main(argv: Sequence[str] | None = None) -> None:
    """``python -m tendon_rl.report results.csv OUT_DIR [--title T]``: write the report."""
    ap = argparse.ArgumentParser(prog="python -m tendon_rl.report", description=main.__doc__)
    ap.add_argument("results", type=Path, help="results.csv (tidy table)")
    ap.add_argument("out_dir", type=Path, help="directory for report.md and the figures")
    ap.add_argument("--title", default=None)
    args = ap.parse_args(argv)
    os.environ.setdefault("MPLBACKEND", "Agg")
    with one_line_errors(ap.prog, "files are written whole, so none is half-written", args.out_dir):
        try:
            table, config = read_results(args.results), recorded_config(args.results)
        except (OSError, ValueError) as e:  # an unreadable or damaged input is a bad value, not a failed write
            raise ConfigError(f"{args.results}: {e}") from None
        try:
            written = write_report(table, args.out_dir, title=args.title, config=config)
        except ValueError as e:  # a table that validates but that an experiment's part cannot use
            raise ConfigError(f"{args.results}: {e}") from None
    for p in written:
        print(p)


if __name__ == "__main__":
    main()
