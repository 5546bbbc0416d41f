"""Shared helpers for the benchmark scripts: timing, tables, locating shared data."""

from __future__ import annotations

import os
import platform
import statistics
import time
from pathlib import Path
from typing import Callable, Sequence

from mustpass._tables import geometric_mean, markdown_table  # noqa: F401 - re-exported for the scripts

ROOT = Path(__file__).resolve().parents[1]


def shared_dir() -> Path | None:
    """``$MUSTPASS_SHARED`` or ``<repo>/../shared``; ``None`` when absent."""
    p = Path(os.environ.get("MUSTPASS_SHARED", ROOT.parent / "shared"))
    return p if p.is_dir() else None


def best_time(fn: Callable[[], object], repeat: int = 3) -> tuple[float, object]:
    """Smallest wall time of ``repeat`` calls, and the last result."""
    best, out = float("inf"), None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return best, out


def median(xs: Sequence[float]) -> float:
    return statistics.median(xs) if xs else float("nan")


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}"


def ms(x: float) -> str:
    if x != x:
        return "-"
    return f"{x * 1000:.3f}" if x < 0.01 else f"{x * 1000:.1f}"
