"""Helpers shared by the readers: text loading, numbers, weights, edge merging."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Hashable

import networkx as nx

from mustpass.errors import GraphFormatError, WeightError

from ._limits import check_file_size

DUPLICATE_RULES = ("min", "first")


def check_duplicates_rule(duplicates: str) -> None:
    """Refuse an unknown ``duplicates=`` rule (an argument error, not a file error)."""
    if duplicates not in DUPLICATE_RULES:
        raise ValueError(
            f"duplicates must be one of {', '.join(map(repr, DUPLICATE_RULES))}; got {duplicates!r}"
        )


def read_text(path: Path, factor: int) -> str:
    """The file's text; a missing, unreadable or empty file is a :class:`GraphFormatError`.

    ``factor`` is the caller's peak memory per byte of file: a file whose reading
    would cost more than the memory ceiling is refused before it is read
    (:func:`~mustpass.io._limits.check_file_size`).
    """
    check_file_size(path, factor)
    try:
        data = Path(path).read_bytes()
    except FileNotFoundError:
        raise GraphFormatError("no such file", path=path) from None
    except IsADirectoryError:
        raise GraphFormatError("is a directory, not a file", path=path) from None
    except OSError as exc:
        raise GraphFormatError(f"cannot read file ({exc.strerror or exc})", path=path) from None
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError:
        text = data.decode("latin-1")
    if not text.strip():
        raise GraphFormatError("file is empty", path=path)
    return text


def parse_number(tok: str, what: str, path: Path, line: int | None) -> int | float:
    """``int`` when ``tok`` is integral text, else ``float``; anything else is a format error."""
    try:
        return int(tok)
    except ValueError:
        pass
    try:
        return float(tok)
    except ValueError:
        raise GraphFormatError(f"non-numeric {what} {tok!r}", path=path, line=line) from None


def parse_coordinate(tok: str, what: str, path: Path, line: int | None) -> float:
    """A finite float coordinate; non-numeric or non-finite text (``nan``, ``1e400``,
    an integer of 400 digits) is a format error."""
    try:
        v = float(tok)
    except ValueError:
        raise GraphFormatError(f"non-numeric {what} {tok!r}", path=path, line=line) from None
    if not math.isfinite(v):
        shown = tok if len(tok) <= 24 else f"{tok[:12]}... ({len(tok)} characters)"
        raise GraphFormatError(f"{what} {shown!r} is not finite", path=path, line=line)
    return v


def parse_int(tok: str, what: str, path: Path, line: int | None) -> int:
    """An integer token (a node id, a count); anything else is a format error."""
    try:
        return int(tok)
    except ValueError:
        raise GraphFormatError(f"expected an integer {what}, got {tok!r}", path=path, line=line) from None


def _where(path: object, line: int | None) -> str:
    if path is None:
        return ""
    return f"{path}:{line}: " if line is not None else f"{path}: "


def check_weight(w: Any, u: Hashable, v: Hashable, path: object, line: int | None) -> None:
    """Raise :class:`WeightError` for a negative, NaN or infinite weight, or an integer
    beyond the float range (``10**400``: no solver can add it), naming edge and line."""
    try:
        bad_nan = math.isnan(w)
        bad_inf = math.isinf(w)
    except TypeError:
        return  # not a number: left for the solvers' validation
    except OverflowError:  # an int too large for a float
        digits = len(str(abs(int(w))))
        sign = "-" if w < 0 else ""
        raise WeightError(
            f"{_where(path, line)}edge ({u}, {v}) has weight {sign}{str(abs(int(w)))[:6]}... ({digits} digits),"
            " beyond the float range (about 1.8e308)"
        ) from None
    if bad_nan:
        raise WeightError(f"{_where(path, line)}edge ({u}, {v}) has NaN weight")
    if bad_inf:
        raise WeightError(f"{_where(path, line)}edge ({u}, {v}) has infinite weight {w}")
    if w < 0:
        raise WeightError(f"{_where(path, line)}edge ({u}, {v}) has negative weight {w}")


class EdgeAccumulator:
    """Collect edges, validating weights, dropping self-loops and merging duplicates.

    ``duplicates="min"`` keeps the cheapest of parallel edges (the first of equal
    cheapest), ``"first"`` keeps the first listed. The kept edge keeps its own extra
    attributes (``link_id`` ...). For undirected graphs ``(u, v)`` and ``(v, u)`` are
    the same edge.
    """

    def __init__(self, directed: bool, duplicates: str, weight: str, path: object) -> None:
        check_duplicates_rule(duplicates)
        self.directed = directed
        self.keep_min = duplicates == "min"
        self.weight = weight
        self.path = path
        self.edges: dict[tuple, tuple[Hashable, Hashable, Any, dict]] = {}
        self.self_loops = 0
        self.merged = 0

    def add(self, u: Hashable, v: Hashable, w: Any, line: int | None = None, attrs: dict | None = None) -> None:
        check_weight(w, u, v, self.path, line)
        if u == v:
            self.self_loops += 1
            return
        if self.directed:
            key = (u, v)
        else:
            key = (u, v) if (str(u), repr(u)) <= (str(v), repr(v)) else (v, u)
        old = self.edges.get(key)
        if old is None:
            self.edges[key] = (u, v, w, attrs or {})
            return
        self.merged += 1
        if self.keep_min and _lt(w, old[2]):
            self.edges[key] = (u, v, w, attrs or {})

    def fill(self, G: nx.Graph) -> nx.Graph:
        """Add the kept edges to ``G`` and record the counts in ``G.graph``."""
        wname = self.weight
        G.add_edges_from(
            (u, v, ({wname: w, **a} if w is not None else dict(a))) for u, v, w, a in self.edges.values()
        )
        G.graph["dropped_self_loops"] = G.graph.get("dropped_self_loops", 0) + self.self_loops
        G.graph["merged_duplicates"] = G.graph.get("merged_duplicates", 0) + self.merged
        return G


def _lt(a: Any, b: Any) -> bool:
    """``a < b`` for weights; a missing weight counts as 1 (the networkx convention)."""
    a = 1 if a is None else a
    b = 1 if b is None else b
    try:
        return a < b
    except TypeError:
        return False


def collapse(G: nx.Graph, *, directed: bool, duplicates: str, weight: str, path: object = None) -> nx.Graph:
    """A simple (Di)Graph from any networkx graph, merging parallel edges by the rule.

    Used for multigraphs read from GraphML/JSON and for ``directed=False`` on a
    directed file (arcs ``u->v`` and ``v->u`` become one edge). Weights are validated.
    """
    H = nx.DiGraph() if directed else nx.Graph()
    H.graph.update(G.graph)
    H.add_nodes_from(G.nodes(data=True))
    acc = EdgeAccumulator(directed, duplicates, weight, path)
    both_ways = directed and not G.is_directed()
    for u, v, d in G.edges(data=True):
        d = dict(d)
        # a missing weight is kept missing: that is the solvers' business
        w = d.pop(weight, None)
        acc.add(u, v, w, None, d)
        if both_ways and u != v:
            acc.add(v, u, w, None, dict(d))
    return acc.fill(H)


def apply_directed(G: nx.Graph, directed: bool | None, duplicates: str, weight: str) -> nx.Graph:
    """Convert ``G`` when ``directed`` asks for the other kind.

    ``directed=True`` on an undirected graph gives both arcs of every edge;
    ``directed=False`` on a directed graph merges ``u->v`` and ``v->u`` by the
    ``duplicates`` rule (cheapest by default).
    """
    if directed is None or bool(directed) == G.is_directed():
        return G
    if directed:
        H = nx.DiGraph()
        H.graph.update(G.graph)
        H.add_nodes_from(G.nodes(data=True))
        H.add_edges_from((u, v, dict(d)) for u, v, d in G.edges(data=True))
        H.add_edges_from((v, u, dict(d)) for u, v, d in G.edges(data=True))
        return H
    return collapse(G, directed=False, duplicates=duplicates, weight=weight)
