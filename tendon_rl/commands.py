"""What the Hydra commands (``train``, ``reproduce``) share: where their configs are, the
check of a config-group choice before Hydra composes, and leaving no empty run directory."""

from __future__ import annotations

import re
from pathlib import Path

from tendon_rl.errors import ConfigError

# Package data: the commands run from any directory, installed or not.
CONFIG_DIR = str(Path(__file__).resolve().parent / "configs")


def check_choices(args: list[str], group: str, names) -> None:
    """Refuse ``group=NAME`` (or a sweep ``group=A,B``) on the command line naming no
    registered option, with one line listing them (Hydra's own message is many lines)."""
    from hydra.core.override_parser.overrides_parser import OverridesParser

    pattern = re.compile(rf"^\+{{0,2}}{re.escape(group)}=")
    chosen = [a for a in args if pattern.match(a)]
    if not chosen:
        return
    for override in OverridesParser.create().parse_overrides(chosen):
        values = list(override.sweep_iterator()) if override.is_sweep_override() else [override.value()]
        for value in values:
            if value not in names:
                raise ConfigError(f"{group} must be one of {', '.join(names)}; got {value!r}")


# Option groups renamed after runs were recorded, new name: old name. ``locomotion`` also
# named the PPO task and the G2P experiment; ``walk_search`` says which. The old override
# still works, and an identity keeps the old name (tendon_rl.identity), so recorded runs
# keep their ids.
RENAMED = {"walk_search": "locomotion"}


def renamed_overrides(args: list[str], prefix: str = "") -> list[str]:
    """``args`` with each override of a renamed group (``<prefix>locomotion.threshold=2``,
    ``+``/``~`` forms too) written with its new name."""
    out = []
    for arg in args:
        for new, old in RENAMED.items():
            arg = re.sub(rf"^(\+{{0,2}}|~){re.escape(prefix + old)}(?=[.=@]|$)", rf"\g<1>{prefix}{new}", arg)
        out.append(arg)
    return out


def remove_if_empty(path: Path) -> None:
    """Remove ``path`` if it is an empty directory (one Hydra made for a run that failed)."""
    try:
        path.rmdir()
    except OSError:
        pass  # not empty, or not there: it is kept as it is


def resolver_text(text: str) -> str:
    """``text`` for Hydra's help template, a ``string.Template``: ``$`` written ``$$``."""
    return text.replace("$", "$$")
