"""What an interruption costs: an experiment killed part-way and resumed, against the same
experiment uninterrupted, in the same run.

    python tools/bench_resume.py                                  # the full Experiment 1
    python tools/bench_resume.py --kill-at 0.5 -- runs=10         # any reproduce overrides

Runs ``python -m tendon_rl.reproduce`` uninterrupted (time T), then again in a new
directory, kills it with SIGKILL at ``kill-at`` x T, runs the same command again to the
end, and checks that both ``results.csv`` files are byte-identical. Prints the times; the
last line is ``ratio: (killed + resumed) / uninterrupted``.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ENV = dict(os.environ, MUJOCO_GL="disable", WANDB_MODE="disabled")


def reproduce(args: list[str], out: Path, kill_after: float | None = None) -> tuple[float, bool]:
    """Wall time of one reproduce command, and whether it was killed."""
    t = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-m", "tendon_rl.reproduce", *args, f"out={out}", "progress=false"],
                            env=ENV, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        proc.wait(timeout=kill_after)
    except subprocess.TimeoutExpired:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        return time.perf_counter() - t, True
    if proc.returncode != 0:
        raise SystemExit(f"reproduce failed (rc {proc.returncode}): {proc.stderr.read()[-2000:]}")
    return time.perf_counter() - t, False


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--kill-at", type=float, default=0.5, help="kill after this fraction of the uninterrupted time")
    ap.add_argument("overrides", nargs="*", default=["experiment=stiffness_sweep"],
                    help="reproduce overrides (default: experiment=stiffness_sweep)")
    a = ap.parse_args()
    if not 0 < a.kill_at < 1:
        raise SystemExit(f"--kill-at must be in (0, 1); got {a.kill_at}")
    with tempfile.TemporaryDirectory() as tmp:
        whole, killed_out = Path(tmp) / "whole", Path(tmp) / "killed"
        t_whole, _ = reproduce(a.overrides, whole)
        print(f"uninterrupted: {t_whole:.1f} s")
        t_killed, was_killed = reproduce(a.overrides, killed_out, kill_after=a.kill_at * t_whole)
        done = len(list((killed_out / "batches").glob("*.sha256")))
        print(f"killed at {t_killed:.1f} s ({'SIGKILL' if was_killed else 'finished first'}; "
              f"{done} batches complete)")
        t_resumed, _ = reproduce(a.overrides, killed_out)
        print(f"resumed: {t_resumed:.1f} s")
        same = (whole / "results.csv").read_bytes() == (killed_out / "results.csv").read_bytes()
        print(f"results.csv identical: {same}")
        print(f"ratio: {(t_killed + t_resumed) / t_whole:.3f}")
        if not same:
            raise SystemExit(1)


if __name__ == "__main__":
    main()
