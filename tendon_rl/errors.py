"""The commands' errors: what a bad value is, and how every command reports a failure.

The base layer: anything may import it, it imports nothing of tendon_rl."""

from __future__ import annotations

import sys
from collections.abc import Iterator
from contextlib import contextmanager


class ConfigError(ValueError):
    """A config value that is not allowed; the message names the field."""


@contextmanager
def one_line_errors(prog: str, interrupted: str, target) -> Iterator[None]:
    """What a command does when its work fails: one line on stderr and an exit code, not
    a traceback. A bad value (exit 2), Ctrl-C (``interrupted`` says what is kept; 130), a
    file that could not be written, such as on a full disk (1; ``target`` if the error
    names no file)."""
    try:
        yield
    except ConfigError as e:
        print(f"{prog}: error: {e}", file=sys.stderr)
        raise SystemExit(2) from None
    except KeyboardInterrupt:
        print(f"{prog}: interrupted; {interrupted}", file=sys.stderr)
        raise SystemExit(130) from None
    except OSError as e:
        print(f"{prog}: error: could not write {e.filename or target}: {e.strerror or e}", file=sys.stderr)
        raise SystemExit(1) from None
