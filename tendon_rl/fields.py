"""Config fields that carry their documentation, unit and rule: one declaration checks the
value and documents it (``--help``).

A config is a dataclass whose fields are made with :func:`option`; :func:`check` walks a
composed config against its dataclass (nested configs too) and raises
:class:`~tendon_rl.errors.ConfigError` naming the first field whose value breaks its
rule; a class may add rules that relate several fields in ``CHECKS``. The base layer:
it imports nothing of tendon_rl but the errors.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from omegaconf import DictConfig, ListConfig, OmegaConf

from tendon_rl.errors import ConfigError

NO_DEFAULT = dataclasses.MISSING


@dataclass(frozen=True)
class Rule:
    """A test of a field's value, and the words for what it allows."""

    test: Callable[[Any], bool]
    allowed: str  # completes "<field> must be ..."
    refused: str = "nope"  # a value it refuses, as the command line writes it (for tests and docs)
    # The message for a refused value, where the check that owns the rule words it
    # (the model's, for stiffness); None: "<field> must be <allowed>; got <value>".
    message: Callable[[Any], str] | None = None


def _is_int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def integer(low: int = 0) -> Rule:
    return Rule(lambda v: _is_int(v) and v >= low, f"an integer >= {low}", str(low - 1))


def number(low: float = -math.inf, high: float = math.inf, *, low_open: bool = False, high_open: bool = False,
           words: str | None = None) -> Rule:
    """A finite number in the interval; ``words`` says it where the interval alone reads badly."""
    def test(v):
        return (_is_number(v) and (v > low if low_open else v >= low) and (v < high if high_open else v <= high))
    if words is None:
        if high == math.inf:
            words = f"a finite number {'>' if low_open else '>='} {low:g}"
        else:
            words = f"a number in {'(' if low_open else '['}{low:g}, {high:g}{')' if high_open else ']'}"
    return Rule(test, words, "nan")


def one_of(*names: str) -> Rule:
    return Rule(lambda v: v in names, f"one of {', '.join(names)}")


def optional(rule: Rule) -> Rule:
    """``rule``, or None (whose meaning the field's documentation says)."""
    return Rule(lambda v: v is None or rule.test(v), rule.allowed, rule.refused)


def integers(low: int = 1) -> Rule:
    return Rule(lambda v: _is_list(v) and len(v) > 0 and all(_is_int(x) and x >= low for x in v),
                f"a non-empty list of integers >= {low}", "[]")


def _is_list(v) -> bool:
    return isinstance(v, (list, tuple, ListConfig))


def option(default: Any = NO_DEFAULT, doc: str = "", *, unit: str = "", rule: Rule | None = None,
           factory: Callable[[], Any] | None = None) -> Any:
    """A dataclass field with its documentation, unit and rule (``default`` or ``factory``)."""
    metadata = {"doc": doc, "unit": unit, "rule": rule}
    if factory is not None:
        return dataclasses.field(default_factory=factory, metadata=metadata)
    return dataclasses.field(default=default, metadata=metadata)


def _value(node, name):
    value = node[name] if isinstance(node, DictConfig) else getattr(node, name)
    return list(value) if isinstance(value, ListConfig) else value


def _config_type(node, declared):
    """The dataclass of a nested config: the declared one, or the node's own (``algo``)."""
    if dataclasses.is_dataclass(declared):
        return declared
    if isinstance(node, DictConfig):
        kind = OmegaConf.get_type(node)
        return kind if dataclasses.is_dataclass(kind) else None
    return type(node) if dataclasses.is_dataclass(node) else None


def check(node, config: type, prefix: str = "") -> None:
    """Raise :class:`ConfigError` naming the first field of ``node`` (a composed config or a
    dataclass instance of ``config``) whose value breaks its rule, nested configs included."""
    hints = _hints(config)
    for f in dataclasses.fields(config):
        value = node[f.name] if isinstance(node, DictConfig) else getattr(node, f.name)
        sub = _config_type(value, hints.get(f.name))
        if sub is not None and value is not None:
            check(value, sub, f"{prefix}{f.name}.")
            continue
        rule = f.metadata.get("rule")
        value = _value(node, f.name)
        if rule is not None and not rule.test(value):
            text = rule.message(value) if rule.message else f"{f.name} must be {rule.allowed}; got {value!r}"
            raise ConfigError(f"{prefix}{text}")
    for relation in getattr(config, "CHECKS", ()):
        message = relation(node)
        if message:
            raise ConfigError(f"{prefix}{message}")


def _hints(config: type) -> dict:
    import typing

    try:
        return typing.get_type_hints(config)
    except Exception:  # a forward reference that does not resolve: the nodes' own types then
        return {}


def describe(config: type, prefix: str = "", values=None) -> list[str]:
    """One line per field: ``name=default  doc [unit]; allowed``, nested configs expanded."""
    hints, lines = _hints(config), []
    for f in dataclasses.fields(config):
        value = None
        if values is not None:
            value = values[f.name] if isinstance(values, DictConfig) else getattr(values, f.name, None)
        elif f.default is not NO_DEFAULT:
            value = f.default
        elif f.default_factory is not NO_DEFAULT:
            value = f.default_factory()
        sub = _config_type(value, hints.get(f.name))
        if sub is not None:
            lines += describe(sub, f"{prefix}{f.name}.", value)
            continue
        shown = OmegaConf.to_container(value) if isinstance(value, (DictConfig, ListConfig)) else value
        doc = f.metadata.get("doc", "")
        unit = f.metadata.get("unit")
        rule = f.metadata.get("rule")
        text = f"  {prefix}{f.name}={_yaml(shown)}"
        text = f"{text:<34} {doc}{f' [{unit}]' if unit else ''}{f'; {rule.allowed}' if rule else ''}"
        lines.append(text.rstrip())
    return lines


def _yaml(value) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, Sequence) and not isinstance(value, str):
        return "[" + ",".join(_yaml(v) for v in value) + "]"
    return f"{value:g}" if isinstance(value, float) else str(value)


def outline(config: type, base: type | None = None) -> list[str]:
    """The fields ``config`` has and ``base`` has not, for ``--help``'s list of configs: a
    field by name, a nested config as ``name.*``, with the fields its config adds to the one
    it extends (``g2p.* (with its own g2p.adaptation_refinements)``)."""
    hints, had = _hints(config), _names(base)
    shown = []
    for f in dataclasses.fields(config):
        if f.name in had:
            continue
        sub = hints.get(f.name)
        if not dataclasses.is_dataclass(sub):
            shown.append(f.name)
            continue
        parent = next((b for b in sub.__mro__[1:] if dataclasses.is_dataclass(b)), None)
        added = [f"{f.name}.{n}" for n in _names(sub) if n not in _names(parent)] if parent else []
        shown.append(f"{f.name}.*" + (f" (with its own {', '.join(added)})" if added else ""))
    return shown


def _names(config: type | None) -> list[str]:
    return [] if config is None else [f.name for f in dataclasses.fields(config)]
