"""Files written whole or not at all: the one way tendon_rl writes a result."""

from __future__ import annotations

import io
import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path


@contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """A temporary path next to ``path`` to write to; when the block ends it replaces
    ``path``, and if the block fails it is removed: ``path`` is whole or as it was.
    Temporary names are unique, so concurrent writers never share one."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    # mkstemp makes the file private (0600); a result gets the mode any new file of the
    # user gets (0666 less the umask), as open() would have given it.
    os.fchmod(fd, 0o666 & ~_umask())
    os.close(fd)
    try:
        yield Path(tmp)
        with open(tmp, "rb") as fh:  # on disk before it is the result, whoever wrote it
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    finally:
        Path(tmp).unlink(missing_ok=True)


def _umask() -> int:
    mask = os.umask(0o022)  # reading the umask means setting it: set it straight back
    os.umask(mask)
    return mask


def write_atomic(path: str | os.PathLike, data: bytes | str) -> None:
    """Write ``data`` (text as UTF-8) to ``path`` atomically, synced to disk."""
    with atomic_path(path) as tmp:
        Path(tmp).write_bytes(data.encode() if isinstance(data, str) else data)


def write_figure(path: str | os.PathLike, fig, **savefig) -> None:
    """Write the matplotlib figure ``fig`` to ``path`` as a PNG (``savefig``: its options,
    e.g. ``dpi``), atomically: it is drawn in memory first, so a figure that fails to
    draw leaves ``path`` as it was."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", **savefig)
    write_atomic(path, buf.getvalue())
