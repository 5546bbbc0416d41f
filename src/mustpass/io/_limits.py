"""The memory ceiling that every reader checks before it allocates.

A ten-byte header can declare a billion nodes (DIMACS ``p sp N M``, TSPLIB and STTSP
``DIMENSION``), and a coordinate file of 20,000 cities describes 200 million edges. The
readers estimate what a file will cost *before* building anything (from its size and
from the sizes it declares) and refuse, naming the size and the ceiling, when the
estimate is above :func:`max_memory`.

The ceiling is the environment variable ``MUSTPASS_MAX_MEMORY`` (bytes, or a number
with a ``K``/``M``/``G``/``T`` suffix in powers of 1024: ``"8G"``, ``"512M"``), by default
4 GiB: a sixth of a 24 GB machine, room for the solvers' own arrays beside the graph.

Example::

    >>> graph_bytes(1000, 5000) < max_memory()
    True
"""

from __future__ import annotations

import os
import re
from pathlib import Path

from mustpass.errors import GraphFormatError, MustpassError

__all__ = [
    "MAX_MEMORY_ENV",
    "DEFAULT_MAX_MEMORY",
    "NODE_BYTES",
    "EDGE_BYTES",
    "max_memory",
    "format_bytes",
    "graph_bytes",
    "check_memory",
    "check_file_size",
]

#: The environment variable holding the ceiling.
MAX_MEMORY_ENV = "MUSTPASS_MAX_MEMORY"

#: The ceiling when ``MUSTPASS_MAX_MEMORY`` is not set: 4 GiB.
DEFAULT_MAX_MEMORY = 4 * 2**30

#: Bytes per node and per edge of a networkx graph as the readers build it. Measured
#: with tracemalloc (networkx 3, CPython 3.11): 230-370 per node with its string id,
#: about 270 per edge with an int weight; rounded up, node attributes included.
NODE_BYTES = 600
EDGE_BYTES = 300

_UNITS = {"": 1, "K": 2**10, "M": 2**20, "G": 2**30, "T": 2**40}
_SIZE = re.compile(r"\s*(\d+(?:\.\d*)?)\s*([KMGT]?)(?:I?B)?\s*", re.IGNORECASE)


def max_memory() -> int:
    """The ceiling in bytes: ``MUSTPASS_MAX_MEMORY`` or :data:`DEFAULT_MAX_MEMORY`.

    Raises :class:`~mustpass.errors.MustpassError` when the variable is set to
    something that is not a positive size.
    """
    raw = os.environ.get(MAX_MEMORY_ENV, "").strip()
    if not raw:
        return DEFAULT_MAX_MEMORY
    m = _SIZE.fullmatch(raw)
    value = int(float(m.group(1)) * _UNITS[m.group(2).upper()]) if m else 0
    if value <= 0:
        raise MustpassError(
            f"{MAX_MEMORY_ENV}={raw!r} is not a positive size (bytes, or a number with K, M, G or T: '8G')"
        )
    return value


def format_bytes(n: float) -> str:
    """``n`` bytes for a message: ``"512 MiB"``, ``"3.7 GiB"``, ``"2.1 TiB"``; a count past
    the float range (a header asking for an absurd size) reads ``"1e300+ bytes"``."""
    if n > 1e300:
        return "1e300+ bytes"
    for unit, size in (("TiB", 2**40), ("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
        if n >= size:
            value = n / size
            return f"{value:.0f} {unit}" if value >= 100 or value == int(value) else f"{value:.1f} {unit}"
    return f"{int(n)} bytes"


def graph_bytes(nodes: int, edges: int) -> int:
    """Estimated bytes of a networkx graph with ``nodes`` nodes and ``edges`` edges."""
    return nodes * NODE_BYTES + edges * EDGE_BYTES


def check_memory(
    need: int, what: str, path: object = None, line: int | None = None, *, hint: str | None = None
) -> None:
    """Refuse (:class:`GraphFormatError`) when ``need`` bytes exceed the ceiling.

    ``what`` names the thing that would be built (``"a graph of 1,000,000,000 nodes"``);
    the message adds the estimate, the ceiling, how to raise it and ``hint``.
    """
    ceiling = max_memory()
    if need > ceiling:
        raise GraphFormatError(
            f"{what} needs about {format_bytes(need)}, beyond the memory ceiling of "
            f"{format_bytes(ceiling)} (set {MAX_MEMORY_ENV} to raise it)" + (f"; {hint}" if hint else ""),
            path=path,
            line=line,
        )


def check_file_size(path: Path, factor: int) -> None:
    """Refuse a file whose reading would cost more than the ceiling.

    ``factor`` is the reader's peak memory per byte of file (measured on real files,
    rounded up: text, tokens and the graph built from them).
    """
    try:
        size = Path(path).stat().st_size
    except OSError:
        return  # the read itself reports a missing or unreadable file
    check_memory(size * factor, f"reading this file of {format_bytes(size)}", path=path)
