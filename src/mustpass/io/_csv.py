"""CSV edge lists: ``u,v,weight`` (header optional)."""

from __future__ import annotations

import csv
import io as _stdio
from pathlib import Path

import networkx as nx

from mustpass.errors import GraphFormatError, WeightError

from ._common import EdgeAccumulator, parse_number, read_text

__all__ = ["read_csv", "write_csv"]

#: Peak memory per byte of file (measured 37 on rome99 written as CSV; rounded up).
_READ_FACTOR = 60

_HEADER_PAIRS = {("u", "v"), ("source", "target"), ("src", "dst"), ("from", "to")}


def _is_number(s: str) -> bool:
    try:
        float(s)
    except ValueError:
        return False
    return True


def read_csv(path, *, directed: bool | None = None, weight: str = "weight", duplicates: str = "min") -> nx.Graph:
    """Read an edge list ``u,v,weight``, one edge per line.

    The first line may be a header ``u,v,<name>`` or ``source,target,<name>`` (any
    weight column name; the weight is stored under ``weight`` regardless). Node ids
    are kept as written (stripped strings). Blank lines are ignored. Undirected
    unless ``directed=True``; parallel edges merged by the ``duplicates`` rule.
    """
    path = Path(path)
    text = read_text(path, _READ_FACTOR)
    is_directed = bool(directed)
    acc = EdgeAccumulator(is_directed, duplicates, weight, path)
    reader = csv.reader(_stdio.StringIO(text))
    first = True
    nodes: dict[str, None] = {}
    try:
        for row in reader:
            lineno = reader.line_num
            cells = [c.strip() for c in row]
            if not any(cells):
                continue
            if first:
                first = False
                if (
                    len(cells) == 3
                    and (cells[0].lower(), cells[1].lower()) in _HEADER_PAIRS
                    and not _is_number(cells[2])
                ):
                    continue
            if len(cells) != 3:
                hint = " (a contest topo.csv? use format='contest')" if len(cells) == 4 else ""
                raise GraphFormatError(
                    f"expected 3 columns (u,v,weight), got {len(cells)}{hint}", path=path, line=lineno
                )
            u, v, wt = cells
            if not u or not v:
                raise GraphFormatError("empty node id", path=path, line=lineno)
            if not wt:
                raise GraphFormatError("empty weight", path=path, line=lineno)
            w = parse_number(wt, "weight", path, lineno)
            nodes.setdefault(u)
            nodes.setdefault(v)
            acc.add(u, v, w, lineno)
    except csv.Error as exc:
        raise GraphFormatError(f"bad CSV: {exc}", path=path, line=reader.line_num) from None
    if first:
        raise GraphFormatError("file is empty", path=path)
    G = nx.DiGraph() if is_directed else nx.Graph()
    G.add_nodes_from(nodes)  # self-loop-only nodes are kept as nodes
    acc.fill(G)
    G.graph.update(name=path.stem, format="csv")
    return G


def write_csv(G: nx.Graph, path, *, weight: str = "weight") -> None:
    """Write ``u,v,<weight>`` lines with a header. Isolated nodes and attributes other
    than the weight are not representable and are lost; directedness too (read the
    file back with ``directed=True``)."""
    path = Path(path)
    rows = []
    for u, v, d in G.edges(data=True):
        if weight not in d:
            raise WeightError(f"edge ({u}, {v}) has no {weight!r} attribute; cannot write CSV")
        w = d[weight]
        if hasattr(w, "item"):
            w = w.item()
        rows.append((str(u), str(v), repr(w) if isinstance(w, float) else str(w)))
    with open(path, "w", newline="", encoding="utf-8") as fh:
        wr = csv.writer(fh, lineterminator="\n")
        wr.writerow(("u", "v", weight))
        wr.writerows(rows)
