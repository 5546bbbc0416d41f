"""DIMACS 9th Implementation Challenge shortest-path graphs (``.gr``)."""

from __future__ import annotations

from pathlib import Path

import networkx as nx

from mustpass.errors import GraphFormatError

from ._common import EdgeAccumulator, parse_int, parse_number, read_text
from ._limits import check_memory, graph_bytes

__all__ = ["read_dimacs"]

#: Peak memory per byte of file (measured 43 on rome99.gr; rounded up).
_READ_FACTOR = 70


def read_dimacs(path, *, weight: str = "weight", duplicates: str = "min") -> nx.DiGraph:
    """Read a DIMACS ``.gr`` file as a :class:`networkx.DiGraph`.

    ``c`` lines are comments, one ``p sp N M`` line declares ``N`` nodes and ``M``
    arcs, and ``a u v w`` lines are the arcs (1-based). Nodes ``"1"`` .. ``"N"`` are
    all added (isolated ones too). The number of ``a`` lines must be ``M``: a
    truncated file is an error naming both counts. Duplicate arcs are merged by
    the ``duplicates`` rule; self-loops are dropped and counted.

    The graph the ``p`` line declares (``N`` nodes, ``M`` arcs, or as many as the
    lines that follow can hold) is checked against the memory ceiling
    (:func:`~mustpass.io._limits.max_memory`) before anything is allocated.
    """
    path = Path(path)
    text = read_text(path, _READ_FACTOR)
    lines = text.splitlines()
    n = m = None
    p_line = None
    names: list[str] = []
    acc = EdgeAccumulator(True, duplicates, weight, path)
    arcs = 0
    last_line = 0
    for lineno, raw in enumerate(lines, start=1):
        s = raw.strip()
        if not s:
            continue
        last_line = lineno
        kind = s[0]
        if kind == "c":
            continue
        toks = s.split()
        if kind == "p":
            if n is not None:
                raise GraphFormatError(f"second 'p' line (first on line {p_line})", path=path, line=lineno)
            if len(toks) != 4 or toks[0] != "p":
                raise GraphFormatError(
                    f"expected 'p sp N M', got {s[:40]!r}", path=path, line=lineno
                )
            if toks[1] != "sp":
                raise GraphFormatError(
                    f"problem type {toks[1]!r} is not 'sp' (shortest path)", path=path, line=lineno
                )
            n = parse_int(toks[2], "node count", path, lineno)
            m = parse_int(toks[3], "arc count", path, lineno)
            if n < 0 or m < 0:
                raise GraphFormatError("negative node or arc count", path=path, line=lineno)
            # arcs beyond the lines that follow cannot be read: the file is truncated,
            # which the count at the end reports; they cost no memory
            held = min(m, len(lines) - lineno)
            check_memory(graph_bytes(n, held), f"a graph of {n:,} nodes and {held:,} arcs", path, lineno)
            p_line = lineno
            names = [str(i) for i in range(1, n + 1)]
            continue
        if kind == "a" and toks[0] == "a":
            if n is None:
                raise GraphFormatError("arc before the 'p sp N M' line", path=path, line=lineno)
            if len(toks) != 4:
                raise GraphFormatError(
                    f"expected 'a u v w' (3 numbers per arc), got {len(toks) - 1} numbers",
                    path=path,
                    line=lineno,
                )
            arcs += 1
            if arcs > m:
                raise GraphFormatError(
                    f"more arcs than the {m} declared on line {p_line}", path=path, line=lineno
                )
            u = parse_int(toks[1], "node id", path, lineno)
            v = parse_int(toks[2], "node id", path, lineno)
            for x in (u, v):
                if not 1 <= x <= n:
                    raise GraphFormatError(f"node id {x} outside 1..{n}", path=path, line=lineno)
            w = parse_number(toks[3], "arc weight", path, lineno)
            acc.add(names[u - 1], names[v - 1], w, lineno)
            continue
        raise GraphFormatError(
            f"unknown line type {toks[0]!r} (expected 'c', 'p' or 'a')", path=path, line=lineno
        )
    if n is None:
        raise GraphFormatError("no 'p sp N M' line", path=path)
    if arcs < m:
        raise GraphFormatError(
            f"file ends after {arcs} of the {m} arcs declared on line {p_line} (truncated?)",
            path=path,
            line=last_line,
        )
    G = nx.DiGraph()
    G.add_nodes_from(names)
    acc.fill(G)
    G.graph.update(name=path.stem, format="dimacs", declared_nodes=n, declared_arcs=m)
    return G
