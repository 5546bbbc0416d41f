"""Published constrained benchmark sets, and the CLI's small constraint files.

Three readers turn a published instance into a :class:`MissionData`: the graph, the start,
the end, the mandatory nodes and the keyword arguments of :func:`mustpass.solve` that state
its constraints, with the published value when the instance's folder lists one.

* :func:`read_tsptw`: travelling salesman with time windows as published in the
  López-Ibáñez & Blum collection (sets of Dumas et al., Langevin et al., Solomon / Potvin &
  Bengio). First token ``n`` (the depot included), then the ``n x n`` travel-time matrix,
  then ``n`` pairs ``ready due``. Node ``"0"`` is the depot: the tour starts and ends there,
  so ``start == end == "0"`` and the depot's window bounds the return. Three variants are
  told apart and recorded in ``G.graph["variant"]``: ``"integer"`` (Dumas: integral
  times), ``"decimal"`` (Langevin: one-decimal times) and ``"service in matrix"``
  (Potvin & Bengio: row ``i`` holds the travel time plus the service time of ``i``, which
  is also the matrix's diagonal; the published costs sum the matrix entries, so the
  matrix is used as it is and the diagonal is kept in ``G.graph["service_in_matrix"]``).
  The published value is read from ``best_known_solutions/<set>.txt`` two folders up
  (``G.graph["best_known_tour"]``: its tour, depot at both ends).
* :func:`read_sop`: TSPLIB sequential ordering (``.sop``): an explicit ``FULL_MATRIX``
  whose section may repeat the dimension first; ``-1`` at row ``i``, column ``j`` means
  node ``j`` must precede node ``i`` (the arc ``i -> j`` is then absent); ``1000000``
  blocks an arc. Node ``"1"`` is the start, node ``"n"`` the end. The published value is
  the upper bound listed in ``optima.csv`` beside the file (``G.graph["published_lower"]``
  and ``G.graph["published_status"]`` tell an optimum from an open interval).
* :func:`read_orienteering`: the orienteering files of Tsiligirides (first line
  ``Tmax P``, then ``x y S`` per point; point 1 the start, point 2 the end), an undirected
  complete graph with Euclidean distances as floats (unrounded: the convention under which
  the published best scores are reached), every other point optional with reward ``S``,
  objective ``"reward"`` within the budget ``Tmax``. The published value is the best score
  in ``best_known.csv`` one folder up.

Node ids are strings, as in every reader of :mod:`mustpass.io`. A malformed file raises
:class:`~mustpass.errors.GraphFormatError` naming the file, the line and the problem; a
negative or non-finite travel time raises :class:`~mustpass.errors.WeightError`. Values that
parse but make no sense as constraints (a window with ``earliest > latest``) are left to the
solver, which names them.

The constraint files of the command line are small CSV files, one record a line, ``#``
comments and blank lines ignored, an optional header line as the writers write it:
``node,earliest,latest`` (:func:`read_time_windows`), ``node,time``
(:func:`read_service_times`), ``before,after`` (:func:`read_precedence`: ``before`` is served
before ``after``) and ``node,reward`` (:func:`read_optional`). Node ids stay strings: the
caller maps them to the graph's nodes.

Example::

    from mustpass.io import read_tsptw
    data = read_tsptw("n20w20.001.txt")
    data.start, data.end, data.kwargs["time_windows"]["0"], data.published  # "0", "0", (0, 408), 378
"""

from __future__ import annotations

import csv
import io
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping

import networkx as nx

from mustpass.errors import GraphFormatError, WeightError

from ._common import read_text

__all__ = [
    "MissionData",
    "read_tsptw",
    "read_sop",
    "read_orienteering",
    "read_time_windows",
    "read_service_times",
    "read_precedence",
    "read_optional",
    "write_time_windows",
    "write_service_times",
    "write_precedence",
    "write_optional",
    "SOP_BLOCKED",
]

#: Peak memory per byte of file while parsing (a token list and the graph's arcs).
_READ_FACTOR = 60

#: The weight with which TSPLIB's SOP files block an arc.
SOP_BLOCKED = 1_000_000


@dataclass(frozen=True, eq=False)
class MissionData:
    """A published constrained instance, ready for :func:`mustpass.solve`.

    ``mustpass.solve(data.graph, data.start, data.end, data.mandatory, **data.kwargs)``
    states the instance; ``published`` is the best-known or optimal value listed beside
    the file (cost, or reward for orienteering), ``None`` when none is listed.
    """

    name: str
    graph: nx.DiGraph | nx.Graph
    start: str
    end: str | None
    mandatory: list[str]
    kwargs: dict[str, Any] = field(default_factory=dict)
    published: float | None = None


# --------------------------------------------------------------------------------------
# Tokens


def _tokens(text: str) -> list[tuple[str, int]]:
    """Whitespace-separated tokens with their 1-based line numbers."""
    out: list[tuple[str, int]] = []
    for ln, line in enumerate(text.splitlines(), 1):
        out.extend((tok, ln) for tok in line.split())
    return out


def _number(tok: str, what: str, path: Path, line: int) -> int | float:
    """``int`` for integral text, else a finite ``float``; anything else is a format error."""
    try:
        return int(tok)
    except ValueError:
        pass
    try:
        v = float(tok)
    except ValueError:
        raise GraphFormatError(f"non-numeric {what} {tok!r}", path=path, line=line) from None
    if math.isnan(v):
        raise GraphFormatError(f"{what} is NaN", path=path, line=line)
    return v


def _count(tok: str, what: str, path: Path, line: int, least: int) -> int:
    try:
        v = int(tok)
    except ValueError:
        raise GraphFormatError(f"{what} {tok!r} is not an integer", path=path, line=line) from None
    if v < least:
        raise GraphFormatError(f"{what} {v} is below {least}", path=path, line=line)
    return v


def _time(v: int | float, i: int, j: int, path: Path, line: int) -> None:
    if not math.isfinite(v):
        raise WeightError(f"{path}:{line}: arc ({i}, {j}) has non-finite travel time {v}")
    if v < 0:
        raise WeightError(f"{path}:{line}: arc ({i}, {j}) has negative travel time {v:g}")


def _take(toks: list[tuple[str, int]], k: int, count: int, what: str, path: Path) -> None:
    if len(toks) < k + count:
        last = toks[-1][1] if toks else 1
        raise GraphFormatError(
            f"truncated: {what} needs {count} numbers, {max(len(toks) - k, 0)} found", path=path, line=last
        )


# --------------------------------------------------------------------------------------
# TSPTW


def _tsptw_variant(matrix: list[list[int | float]]) -> str:
    n = len(matrix)
    if any(matrix[i][i] != 0 for i in range(n)):
        return "service in matrix"
    if all(isinstance(v, int) for row in matrix for v in row):
        return "integer"
    return "decimal"


def _tsptw_published(path: Path) -> tuple[float | None, list[str] | None]:
    """The cost and tour listed for ``path`` in ``best_known_solutions/<set>.txt``."""
    listing = path.parent.parent.parent / "best_known_solutions" / f"{path.parent.name}.txt"
    if not listing.is_file():
        return None, None
    for line in listing.read_text().splitlines():
        parts = line.split()
        if len(parts) >= 2 and not parts[0].startswith("#") and parts[0] == path.name:
            try:
                cost = float(parts[1])
                tour = ["0"] + [str(int(t)) for t in parts[3:]] + ["0"]
            except ValueError:
                return None, None
            return (int(cost) if cost.is_integer() else cost), tour
    return None, None


def read_tsptw(path) -> MissionData:
    """A TSPTW instance of the López-Ibáñez & Blum collection (see the module docstring).

    The graph is the complete ``DiGraph`` on ``"0" .. "n-1"`` with the travel time as
    ``weight`` (the diagonal dropped); ``kwargs`` holds ``time_windows`` for every node,
    ``objective="cost"`` and ``legs="direct"`` (a leg is the single arc, as published).
    """
    p = Path(path)
    toks = _tokens(read_text(p, _READ_FACTOR))
    n = _count(toks[0][0], "node count", p, toks[0][1], 2)
    _take(toks, 1, n * n + 2 * n, f"a {n} x {n} travel-time matrix and {n} windows", p)
    if len(toks) > 1 + n * n + 2 * n:
        tok, ln = toks[1 + n * n + 2 * n]
        raise GraphFormatError(f"unexpected data {tok!r} after the {n} time windows", path=p, line=ln)
    matrix: list[list[int | float]] = []
    k = 1
    for i in range(n):
        row = []
        for j in range(n):
            tok, ln = toks[k]
            v = _number(tok, "travel time", p, ln)
            if i != j:
                _time(v, i, j, p, ln)
            row.append(v)
            k += 1
        matrix.append(row)
    windows: dict[str, tuple[int | float, int | float]] = {}
    for i in range(n):
        (a, la), (b, lb) = toks[k], toks[k + 1]
        windows[str(i)] = (_number(a, "ready time", p, la), _number(b, "due time", p, lb))
        k += 2
    variant = _tsptw_variant(matrix)
    G = nx.DiGraph(name=p.name, format="tsptw", variant=variant, dropped_self_loops=n, merged_duplicates=0)
    G.add_nodes_from(str(i) for i in range(n))
    G.add_weighted_edges_from(
        (str(i), str(j), matrix[i][j]) for i in range(n) for j in range(n) if i != j
    )
    if variant == "service in matrix":
        G.graph["service_in_matrix"] = {str(i): matrix[i][i] for i in range(n)}
    published, tour = _tsptw_published(p)
    if tour is not None:
        G.graph["best_known_tour"] = tour
    kwargs = {"time_windows": windows, "objective": "cost", "legs": "direct"}
    return MissionData(p.name, G, "0", "0", [str(i) for i in range(1, n)], kwargs, published)


# --------------------------------------------------------------------------------------
# SOP

_HEADER = re.compile(r"^\s*([A-Za-z_]+)\s*:\s*(.*?)\s*$")


def _sop_published(path: Path) -> tuple[float | None, float | None, str | None]:
    listing = path.parent / "optima.csv"
    if not listing.is_file():
        return None, None, None
    rows = (line for line in listing.read_text().splitlines() if line and not line.startswith("#"))
    for row in csv.DictReader(rows):
        if row.get("instance") == path.name:
            try:
                lo, hi = float(row["lower_bound"]), float(row["upper_bound"])
            except (KeyError, TypeError, ValueError):
                return None, None, None
            return (int(hi) if hi.is_integer() else hi), (int(lo) if lo.is_integer() else lo), row.get("status")
    return None, None, None


def read_sop(path) -> MissionData:
    """A TSPLIB sequential ordering instance (``.sop``, see the module docstring).

    The graph is a ``DiGraph`` on ``"1" .. "n"`` holding every arc that is neither blocked
    (``1000000``) nor reversed by a precedence (``-1``); ``kwargs["precedence"]`` lists the
    pairs ``(before, after)`` other than those the start and the end satisfy by being first
    and last.
    """
    p = Path(path)
    text = read_text(p, _READ_FACTOR)
    lines = text.splitlines()
    headers: dict[str, str] = {}
    body = None
    for ln, line in enumerate(lines, 1):
        if not line.strip():
            continue
        key = line.strip().upper()
        if key.startswith("EDGE_WEIGHT_SECTION"):
            body = ln
            break
        if key == "EOF":
            break
        m = _HEADER.match(line)
        if m is None:
            raise GraphFormatError(f"expected 'KEY: value' or EDGE_WEIGHT_SECTION, got {line.strip()[:40]!r}",
                                   path=p, line=ln)
        headers[m.group(1).upper()] = m.group(2)
    if body is None:
        raise GraphFormatError("no EDGE_WEIGHT_SECTION", path=p)
    if "DIMENSION" not in headers:
        raise GraphFormatError("no DIMENSION header", path=p)
    n = _count(headers["DIMENSION"], "DIMENSION", p, None, 2)
    fmt = headers.get("EDGE_WEIGHT_FORMAT", "FULL_MATRIX").strip().upper()
    if fmt != "FULL_MATRIX":
        raise GraphFormatError(f"EDGE_WEIGHT_FORMAT {fmt} is not supported (SOP files use FULL_MATRIX)", path=p)
    toks = [
        (tok, ln)
        for ln, line in enumerate(lines[body:], body + 1)
        for tok in line.split()
    ]
    if toks and toks[-1][0].upper() == "EOF":
        toks.pop()
    if toks and toks[0][0] == str(n):
        toks = toks[1:]  # the section repeats the dimension first (a diagonal entry is 0)
    if len(toks) != n * n:
        if len(toks) < n * n:
            raise GraphFormatError(
                f"truncated: a {n} x {n} matrix needs {n * n} numbers, {len(toks)} found",
                path=p, line=toks[-1][1] if toks else body,
            )
        tok, ln = toks[n * n]
        raise GraphFormatError(f"unexpected data {tok!r} after the {n} x {n} matrix", path=p, line=ln)
    G = nx.DiGraph(name=headers.get("NAME", p.stem).strip(), format="sop", dropped_self_loops=n,
                   merged_duplicates=0, comment=headers.get("COMMENT", ""))
    G.add_nodes_from(str(i) for i in range(1, n + 1))
    precedence: list[tuple[str, str]] = []
    blocked = 0
    for k, (tok, ln) in enumerate(toks):
        i, j = divmod(k, n)
        v = _number(tok, "weight", p, ln)
        if i == j:
            continue
        if v == -1:
            if j != 0 and i != n - 1:  # j before i; the start is first and the end last anyway
                precedence.append((str(j + 1), str(i + 1)))
            continue
        _time(v, i + 1, j + 1, p, ln)
        if v >= SOP_BLOCKED:
            blocked += 1
            continue
        G.add_edge(str(i + 1), str(j + 1), weight=v)
    G.graph["blocked_arcs"] = blocked
    published, lower, status = _sop_published(p)
    if status is not None:
        G.graph["published_lower"] = lower
        G.graph["published_status"] = status
    kwargs = {"precedence": precedence, "objective": "cost", "legs": "direct"}
    return MissionData(p.name, G, "1", str(n), [str(i) for i in range(2, n)], kwargs, published)


# --------------------------------------------------------------------------------------
# Orienteering


def _op_published(path: Path) -> float | None:
    listing = path.parent.parent / "best_known.csv"
    if not listing.is_file():
        return None
    with listing.open(newline="") as f:
        for row in csv.DictReader(f):
            if Path(row.get("instance", "")).name == path.stem:
                try:
                    v = float(row["reference"])
                except (KeyError, TypeError, ValueError):
                    return None
                return int(v) if v.is_integer() else v
    return None


def read_orienteering(path) -> MissionData:
    """An orienteering instance (``Tmax P``, then ``x y S`` lines; see the module docstring).

    The graph is the complete ``Graph`` on ``"1" .. "N"`` with Euclidean ``weight`` and the
    coordinates as ``x`` / ``y``; ``kwargs`` holds ``optional`` (every point but the start
    and the end, with its score), ``objective="reward"``, ``budget=Tmax`` and
    ``legs="direct"``.
    """
    p = Path(path)
    rows = [(ln, line.split()) for ln, line in enumerate(read_text(p, _READ_FACTOR).splitlines(), 1)]
    rows = [(ln, parts) for ln, parts in rows if parts]
    ln, head = rows[0]
    if len(head) != 2:
        raise GraphFormatError(f"first line must be 'Tmax P', got {len(head)} fields", path=p, line=ln)
    tmax = _number(head[0], "Tmax", p, ln)
    if not math.isfinite(tmax):
        raise GraphFormatError(f"Tmax {tmax} is not finite", path=p, line=ln)
    paths = _count(head[1], "path count P", p, ln, 1)
    if paths != 1:
        raise GraphFormatError(f"P = {paths} paths: only single-path orienteering (P = 1) is read", path=p, line=ln)
    points: list[tuple[float, float, int | float]] = []
    for ln, parts in rows[1:]:
        if len(parts) != 3:
            raise GraphFormatError(f"expected 'x y S', got {len(parts)} fields", path=p, line=ln)
        x, y, s = (_number(t, w, p, ln) for t, w in zip(parts, ("x", "y", "score")))
        for v, w in ((x, "x"), (y, "y"), (s, "score")):
            if not math.isfinite(v):
                raise GraphFormatError(f"{w} {v} is not finite", path=p, line=ln)
        points.append((x, y, s))
    if len(points) < 2:
        raise GraphFormatError(f"{len(points)} point(s): a start and an end are needed", path=p)
    G = nx.Graph(name=p.stem, format="orienteering", dropped_self_loops=0, merged_duplicates=0)
    for i, (x, y, s) in enumerate(points, 1):
        G.add_node(str(i), x=x, y=y, score=s)
    for i in range(len(points)):
        for j in range(i + 1, len(points)):
            d = math.hypot(points[i][0] - points[j][0], points[i][1] - points[j][1])
            G.add_edge(str(i + 1), str(j + 1), weight=d)
    optional = {str(i): points[i - 1][2] for i in range(3, len(points) + 1)}
    kwargs = {"optional": optional, "objective": "reward", "budget": tmax, "legs": "direct"}
    return MissionData(p.stem, G, "1", "2", [], kwargs, _op_published(p))


# --------------------------------------------------------------------------------------
# Constraint files


def _records(path, fields: tuple[str, ...]) -> Iterable[tuple[int, list[str]]]:
    """``(line, fields)`` of a small CSV file: comments, blank lines and the header skipped."""
    p = Path(path)
    text = read_text(p, _READ_FACTOR)
    seen_data = False
    for ln, row in enumerate(csv.reader(io.StringIO(text)), 1):
        cells = [c.strip() for c in row]
        if not cells or not any(cells) or cells[0].startswith("#"):
            continue
        if not seen_data and [c.lower() for c in cells] == list(fields):
            seen_data = True
            continue
        seen_data = True
        if len(cells) != len(fields):
            raise GraphFormatError(
                f"expected {len(fields)} fields ({','.join(fields)}), got {len(cells)}", path=p, line=ln
            )
        if not cells[0]:
            raise GraphFormatError("empty node id", path=p, line=ln)
        yield ln, cells


def _keyed(path, fields: tuple[str, ...]) -> dict[str, tuple[int | float, ...]]:
    p = Path(path)
    out: dict[str, tuple[int | float, ...]] = {}
    where: dict[str, int] = {}
    for ln, cells in _records(p, fields):
        node = cells[0]
        if node in out:
            raise GraphFormatError(f"node {node!r} listed twice (first on line {where[node]})", path=p, line=ln)
        out[node] = tuple(_number(c, w, p, ln) for c, w in zip(cells[1:], fields[1:]))
        where[node] = ln
    return out


def read_time_windows(path) -> dict[str, tuple[int | float, int | float]]:
    """``node,earliest,latest`` lines as ``{node: (earliest, latest)}`` (``inf`` allowed)."""
    return {k: (v[0], v[1]) for k, v in _keyed(path, ("node", "earliest", "latest")).items()}


def read_service_times(path) -> dict[str, int | float]:
    """``node,time`` lines as ``{node: time}``."""
    return {k: v[0] for k, v in _keyed(path, ("node", "time")).items()}


def read_optional(path) -> dict[str, int | float]:
    """``node,reward`` lines as ``{node: reward}``."""
    return {k: v[0] for k, v in _keyed(path, ("node", "reward")).items()}


def read_precedence(path) -> list[tuple[str, str]]:
    """``before,after`` lines as ``[(before, after), ...]`` in file order."""
    p = Path(path)
    out = []
    for ln, (a, b) in _records(p, ("before", "after")):
        if not b:
            raise GraphFormatError("empty node id", path=p, line=ln)
        out.append((a, b))
    return out


def _write(path, header: str, rows: Iterable[Iterable[object]]) -> None:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header.split(","))
    for row in rows:
        w.writerow([_text(v) for v in row])
    Path(path).write_text(buf.getvalue())


def _text(v: object) -> str:
    if isinstance(v, float) and v.is_integer():
        return str(int(v))
    return str(v)


def write_time_windows(path, windows: Mapping[Any, tuple[float, float]]) -> None:
    """Write ``{node: (earliest, latest)}`` for :func:`read_time_windows`."""
    _write(path, "node,earliest,latest", ((k, e, l) for k, (e, l) in windows.items()))


def write_service_times(path, service: Mapping[Any, float]) -> None:
    """Write ``{node: time}`` for :func:`read_service_times`."""
    _write(path, "node,time", service.items())


def write_optional(path, optional: Mapping[Any, float]) -> None:
    """Write ``{node: reward}`` for :func:`read_optional`."""
    _write(path, "node,reward", optional.items())


def write_precedence(path, precedence: Iterable[tuple[Any, Any]]) -> None:
    """Write ``[(before, after), ...]`` for :func:`read_precedence`."""
    _write(path, "before,after", precedence)
