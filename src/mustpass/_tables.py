"""The one Markdown table and the one geometric mean of the reports and benchmarks."""

from __future__ import annotations

import math
from typing import Iterable, Sequence

__all__ = ["markdown_table", "geometric_mean", "ratio_geometric_mean"]


def markdown_table(header: Sequence[object], rows: Iterable[Sequence[object]],
                   align: Sequence[str] | None = None) -> str:
    """A GitHub-flavoured Markdown table; ``align`` per column: ``"l"`` (default) or ``"r"``."""
    header = [str(h) for h in header]
    marks = ["---:" if a == "r" else "---" for a in (align or ["l"] * len(header))]
    out = ["| " + " | ".join(header) + " |", "|" + "|".join(marks) + "|"]
    out += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(out)


def geometric_mean(values: Iterable[float]) -> float:
    """Geometric mean of positive values; ``nan`` when there are none."""
    logs = [math.log(v) for v in values]
    return math.exp(sum(logs) / len(logs)) if logs else math.nan


def ratio_geometric_mean(pairs: Iterable[tuple[float, float]], floor: float = 0.0) -> float:
    """Geometric mean of ``a / b`` over ``pairs``, each side raised to ``floor`` first
    (``floor=1`` for counts that may be zero, such as backtracks)."""
    return geometric_mean(max(a, floor) / max(b, floor) for a, b in pairs)
