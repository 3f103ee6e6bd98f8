"""How numbers, stiffness values, p-values and tables are written in a report."""

from __future__ import annotations

import math
from typing import Iterable, Sequence

#: The order the G2P tasks and joints are listed in (others follow, sorted).
TASK_ORDER = ("cyclical", "p2p")
JOINT_ORDER = ("hip", "knee", "mean")


def ordered(values: Iterable[str], order: Sequence[str]) -> list[str]:
    """``values`` once each: those in ``order`` first, in its order, then the rest sorted."""
    vals = set(values)
    return [v for v in order if v in vals] + sorted(vals - set(order))


def fk(k: float) -> str:
    """A stiffness as written in the report: 7000, 0, 12.5."""
    k = float(k)
    return str(int(k)) if k.is_integer() else f"{k:g}"


def num(x: float, digits: int = 4) -> str:
    """A number to ``digits`` significant digits; a non-finite one is a bug (inputs are validated)."""
    x = float(x)
    if not math.isfinite(x):
        raise RuntimeError(f"non-finite number {x!r} reached the report")
    return f"{x:.{digits}g}"


def p_cell(p: float) -> str:
    """A p-value in a table: '0.0312' or '< 1e-4'."""
    return "< 1e-4" if p < 1e-4 else f"{p:.3g}"


def p_text(p: float) -> str:
    """A p-value in prose: 'p = 0.0312' or 'p < 1e-4'."""
    return "p < 1e-4" if p < 1e-4 else f"p = {p:.3g}"


def pct(x: float) -> str:
    return f"{100 * x:.1f}%"


def ci_text(lo: float, hi: float, n: int, digits: int = 4) -> str:
    """A bootstrap interval ``[lo, hi]``; at n = 1 there is none to show (it would be [x, x])."""
    return "(n = 1, no CI)" if n == 1 else f"[{num(lo, digits)}, {num(hi, digits)}]"


def cell(row) -> str:
    """mean ± std [CI] of a summary row (``n``, ``mean``, ``std``, ``ci_lo``, ``ci_hi``); at n = 1 the
    value alone: a spread and an interval of one run mean nothing."""
    if int(row["n"]) == 1:
        return f"{num(row['mean'])} (n = 1)"
    return f"{num(row['mean'])} ± {num(row['std'], 3)} [{num(row['ci_lo'])}, {num(row['ci_hi'])}]"


def md_table(header: Sequence[str], rows: Iterable[Sequence[str]]) -> list[str]:
    """A Markdown table's lines."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return lines
