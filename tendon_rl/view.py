"""Open a run's rerun recordings in the rerun viewer.

    python -m tendon_rl.view RUN_DIR            # opens every .rrd under RUN_DIR
    python -m tendon_rl.view FILE.rrd           # opens that file
    python -m tendon_rl.view RUN_DIR --print    # lists recordings, entities, time range

The viewer is the ``rerun`` executable that rerun-sdk installs (``rerun FILE.rrd ...``);
``--print`` reads the files with rerun's reader and opens nothing, so it works headless.
Exit status 2, with a one-line message naming the path, when RUN_DIR does not exist or
holds no ``.rrd`` file; without a display (Linux: ``DISPLAY``/``WAYLAND_DISPLAY`` unset)
a one-line message pointing to ``--print``, exit status 1.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
from pathlib import Path

from tendon_rl.errors import ConfigError, one_line_errors

# What the viewer (winit) needs one of, on Linux.
DISPLAY_VARIABLES = ("DISPLAY", "WAYLAND_DISPLAY", "WAYLAND_SOCKET")


class ViewError(ConfigError):
    """A problem with the path given; its message is one line naming the path."""


def find_recordings(run_dir) -> list[Path]:
    """The ``.rrd`` files of a run: ``run_dir`` itself if it is one, else every ``*.rrd``
    under it (recursively, sorted), leaving out hidden files such as unfinished
    ``.<name>.<id>.tmp`` recordings."""
    p = Path(run_dir)
    if not p.exists():
        raise ViewError(f"no such file or directory: {p}")
    if p.is_file():
        if p.suffix != ".rrd":
            raise ViewError(f"not a rerun recording (.rrd): {p}")
        return [p]
    files = sorted(f for f in p.rglob("*.rrd")
                   if f.is_file() and not any(part.startswith(".") for part in f.relative_to(p).parts))
    if not files:
        raise ViewError(f"no .rrd recording in {p}")
    return files


def viewer_command() -> list[str]:
    """The command that runs the rerun viewer shipped with rerun-sdk."""
    beside = Path(sys.executable).parent / "rerun"
    if beside.is_file():
        return [str(beside)]
    found = shutil.which("rerun")
    if found:
        return [found]
    return [sys.executable, "-m", "rerun_cli"]


def _fmt_range(r) -> str:
    return "static" if r is None else f"{r[0]:.3f}..{r[1]:.3f} s"


def describe(path: Path) -> str:
    """A listing of one recording: application id, time range, entity paths."""
    from tendon_rl.recording import TIMELINE, summarize

    s = summarize(path)
    lines = [f"{path}: application_id={s['application_id']} {TIMELINE} {_fmt_range(s['time_range'])}, "
             f"{len(s['entities'])} entities"]
    width = max((len(e) for e in s["entities"]), default=0)
    for ent, info in s["entities"].items():
        when = f"{info.rows} rows {_fmt_range(info.time_range)}" if info.time_range else "static"
        lines.append(f"  {ent:<{width}}  {when:<28}  {', '.join(info.components)}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m tendon_rl.view", description=__doc__.split("\n\n")[0])
    parser.add_argument("run_dir", metavar="RUN_DIR", help="a run directory, or an .rrd file")
    parser.add_argument("--print", dest="print_only", action="store_true",
                        help="list the recordings and their entities instead of opening the viewer")
    args = parser.parse_args(argv)
    with one_line_errors("tendon_rl.view", "nothing was changed", args.run_dir):
        files = find_recordings(args.run_dir)
    if args.print_only:
        status = 0
        for f in files:
            try:
                text = describe(f)
            except Exception as e:  # noqa: BLE001 - one bad file should not hide the others
                print(f"tendon_rl.view: error: cannot read {f}: {e}".splitlines()[0], file=sys.stderr)
                status = 1
                continue
            print(text)
        return status
    if sys.platform.startswith("linux") and not any(os.environ.get(v) for v in DISPLAY_VARIABLES):
        # The viewer would fail with a winit backtrace; say what does work.
        print(f"tendon_rl.view: error: no display to open the rerun viewer on ({', '.join(DISPLAY_VARIABLES)} unset); "
              f"use --print to list the recordings headless: python -m tendon_rl.view {args.run_dir} --print",
              file=sys.stderr)
        return 1
    cmd = [*viewer_command(), *map(str, files)]
    try:
        return subprocess.call(cmd)
    except OSError as e:
        print(f"tendon_rl.view: error: cannot start the rerun viewer {cmd[0]}: {e}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
