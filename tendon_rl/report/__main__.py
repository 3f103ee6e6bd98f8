"""``python -m tendon_rl.report results.csv OUT_DIR [--title T]``: write the report of a results table.

The config the experiment recorded (``experiment.json`` beside ``results.csv``, written by
``tendon_rl.reproduce``) is read when it is there: Fig. 5 draws the success threshold the
experiment was run with."""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path
from typing import Sequence

from tendon_rl.report.document import write_report
from tendon_rl.report.schema import read_results

MANIFEST = "experiment.json"


def recorded_config(results: Path) -> dict:
    """The ``config`` of the ``experiment.json`` beside ``results``; {} if there is none."""
    path = Path(results).parent / MANIFEST
    if not path.exists():
        return {}
    try:
        config = json.loads(path.read_text()).get("config", {})
    except (OSError, ValueError, AttributeError) as e:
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
    try:
        written = write_report(read_results(args.results), args.out_dir, title=args.title,
                               config=recorded_config(args.results))
    except (OSError, ValueError) as e:  # a damaged table or an unwritable out: one line, nothing half-written
        print(f"python -m tendon_rl.report: error: {args.results}: {e}", file=sys.stderr)
        raise SystemExit(2) from None
    for p in written:
        print(p)


if __name__ == "__main__":
    main()
