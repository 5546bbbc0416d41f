"""Reading and writing graph files: the only module of mustpass that touches them.

Example::

    from mustpass.io import read_graph
    G = read_graph("rome99.gr")              # DiGraph, nodes "1".."3353"
    H = read_graph("STSP_50-1over3.sttsp")   # Graph; H.graph["required"] == ["1", "13", ...]

Conventions every reader follows (the solvers rely on them):

* Node ids are **strings**, the file's own ids (TSPLIB, DIMACS, STTSP: ``"1".."n"``;
  Li's road files: their 0-based ids; CSV: as written).
* The weight is stored in the edge attribute ``weight`` (``read_graph(weight=...)``),
  as ``int`` when the file's text is an integer, else ``float``. Negative, NaN and
  infinite weights raise :class:`~mustpass.errors.WeightError` naming the edge and
  line; any other problem in a file raises :class:`~mustpass.errors.GraphFormatError`
  naming the file, the line when known, and what is wrong.
* Coordinates, when a file has them, are the node attributes ``x`` and ``y``.
* ``G.graph`` holds ``name`` (NAME header or file stem), ``format``,
  ``dropped_self_loops`` (self-loops are dropped: they never help a shortest walk),
  ``merged_duplicates`` (parallel edges merged), and per format: ``required``
  (STTSP), ``comment`` (TSPLIB), ``start``/``end``/``mandatory`` (contest).
* Parallel edges / duplicate arcs: ``duplicates="min"`` keeps the cheapest (the first
  of equal cheapest), ``duplicates="first"`` keeps the first listed (LKH-3's rule for
  the STTSP rome99 instances).
* Directedness: DIMACS ``.gr``, contest cases and ``.atsp`` give a ``DiGraph``; Li's
  files, ``.tsp`` and ``.sttsp`` a ``Graph``; CSV a ``Graph`` unless
  ``directed=True``; GraphML/JSON as stored. ``directed=True`` on an undirected file
  gives both arcs of each edge, ``directed=False`` on a directed one merges ``u->v``
  and ``v->u`` by the ``duplicates`` rule.
* Memory is bounded on any input: before allocating, every reader checks the file's
  size and the sizes it declares (DIMACS ``p sp N M``, ``DIMENSION``, the complete
  graph of a TSPLIB file) against the ceiling :func:`max_memory`, the environment
  variable ``MUSTPASS_MAX_MEMORY`` (default 4 GiB), and refuses with a
  :class:`~mustpass.errors.GraphFormatError` naming the size and the ceiling.
"""

from __future__ import annotations

__all__ = [
    "read_graph",
    "write_graph",
    "detect_format",
    "FORMATS",
    "WRITE_FORMATS",
    "parse_tsplib",
    "TsplibProblem",
    "read_contest_case",
    "CANDIDATES",
    "MAX_MEMORY_ENV",
    "max_memory",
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
]

from pathlib import Path
from types import MappingProxyType

import networkx as nx

from mustpass.errors import GraphFormatError

from ._common import apply_directed, check_duplicates_rule
from ._contest import read_contest_case, read_contest_graph
from ._csv import read_csv, write_csv
from ._dimacs import read_dimacs
from ._li import li_pair, read_li
from ._limits import MAX_MEMORY_ENV, max_memory
from ._missions import (
    MissionData,
    read_tsptw,
    read_sop,
    read_orienteering,
    read_time_windows,
    read_service_times,
    read_precedence,
    read_optional,
    write_time_windows,
    write_service_times,
    write_precedence,
    write_optional,
)
from ._networkx import read_graphml, read_json, write_graphml, write_json
from ._tsplib import CANDIDATES, TsplibProblem, check_candidate, parse_tsplib, read_sttsp, read_tsplib_graph

#: Format name -> the file extensions that select it (``contest``: a case directory).
FORMATS = MappingProxyType(
    {
        "graphml": (".graphml",),
        "json": (".json",),
        "csv": (".csv",),
        "dimacs": (".gr",),
        "li": (".cnode", ".cedge"),
        "tsp": (".tsp",),
        "atsp": (".atsp",),
        "sttsp": (".sttsp",),
        "contest": (),
    }
)

#: The formats :func:`write_graph` can write.
WRITE_FORMATS = ("graphml", "json", "csv")

_EXTENSIONS = {ext: name for name, exts in FORMATS.items() for ext in exts}
_ALIASES = {
    "gr": "dimacs",
    "dimacs9": "dimacs",
    "cnode": "li",
    "cedge": "li",
    "tsplib": "tsp",
    "node-link": "json",
    "node_link": "json",
    "xml": "graphml",
}


def _known() -> str:
    return ", ".join(FORMATS)


def _normalise_format(format: str) -> str:  # noqa: A002
    if not isinstance(format, str):
        raise GraphFormatError(f"format must be a string, got {format!r}; known: {_known()}")
    f = format.strip().lower().lstrip(".")
    f = _ALIASES.get(f, f)
    if f not in FORMATS:
        raise GraphFormatError(f"unknown format {format!r}; known: {_known()}")
    return f


def detect_format(path) -> str:
    """The format name for ``path``, from its extension.

    A directory holding ``topo.csv`` is a ``"contest"`` case; a path without a
    known extension whose ``.cnode`` sibling exists is Li's ``"li"`` pair.
    Unknown extensions raise :class:`GraphFormatError` listing the known formats.
    """
    p = Path(path)
    if p.is_dir():
        if (p / "topo.csv").is_file():
            return "contest"
        raise GraphFormatError("directory is not a contest case (no topo.csv)", path=p)
    ext = p.suffix.lower()
    if ext in _EXTENSIONS:
        return _EXTENSIONS[ext]
    if not p.exists() and li_pair(p)[0].exists():
        return "li"
    what = f"extension {ext!r}" if ext else "no extension"
    raise GraphFormatError(
        f"unknown format ({what}); known: {_known()} (extensions: "
        + ", ".join(sorted(_EXTENSIONS))
        + "; pass format=...)",
        path=p,
    )


def read_graph(
    path,
    format: str | None = None,  # noqa: A002
    *,
    directed: bool | None = None,
    weight: str = "weight",
    duplicates: str = "min",
    candidate: str = "complete",
    neighbours: int = 10,
) -> nx.Graph | nx.DiGraph:
    """Read a graph file into a networkx ``Graph`` or ``DiGraph``.

    Parameters
    ----------
    path:
        The file (for Li's road networks either file of the ``.cnode``/``.cedge``
        pair, or their stem; for a contest case its directory or its ``topo.csv``
        with ``format="contest"``).
    format:
        One of :data:`FORMATS`; ``None`` picks it from the extension.
    directed:
        ``None`` keeps the format's own kind; ``True``/``False`` converts (see the
        module docstring). For CSV, ``True`` reads ``u,v`` as arcs ``u -> v``.
    weight:
        The edge attribute that receives the weight.
    duplicates:
        ``"min"`` (cheapest of parallel edges) or ``"first"`` (first listed).
    candidate, neighbours:
        TSPLIB ``.tsp``/``.atsp`` only: ``"complete"`` (default) reads the instance,
        the complete graph, within the memory ceiling; ``"knn"`` reads a sparse
        graph of the ``neighbours`` nearest nodes of each node instead, a
        *different* graph on which optimal walks may cost more
        (:func:`~mustpass.io._tsplib.problem_to_graph`).

    Raises
    ------
    GraphFormatError
        Unknown format, missing/empty/malformed/truncated file, or a file whose
        graph would exceed the memory ceiling; the message names the file, the line
        and what is wrong.
    WeightError
        A negative, NaN, infinite or overflowing weight or distance.
    """
    check_duplicates_rule(duplicates)
    check_candidate(candidate, neighbours)
    p = Path(path)
    fmt = detect_format(p) if format is None else _normalise_format(format)
    if candidate != "complete" and fmt not in ("tsp", "atsp"):
        raise ValueError(f"candidate={candidate!r} applies to TSPLIB files only, not to {fmt}")
    if fmt == "contest":
        G = read_contest_graph(p, weight=weight, duplicates=duplicates)
        return apply_directed(G, directed, duplicates, weight)
    if fmt == "li":
        node_path, edge_path = li_pair(p)
        for q in (node_path, edge_path):
            if not q.exists():
                raise GraphFormatError("no such file", path=q)
        return apply_directed(read_li(p, weight=weight, duplicates=duplicates), directed, duplicates, weight)
    if not p.exists():
        raise GraphFormatError("no such file", path=p)
    if p.is_dir():
        raise GraphFormatError(f"is a directory, not a {fmt} file", path=p)
    if fmt == "graphml":
        return read_graphml(p, directed=directed, weight=weight, duplicates=duplicates)
    if fmt == "json":
        return read_json(p, directed=directed, weight=weight, duplicates=duplicates)
    if fmt == "csv":
        return read_csv(p, directed=directed, weight=weight, duplicates=duplicates)
    if fmt == "dimacs":
        G = read_dimacs(p, weight=weight, duplicates=duplicates)
    elif fmt in ("tsp", "atsp"):
        G = read_tsplib_graph(p, weight=weight, candidate=candidate, neighbours=neighbours)
    elif fmt == "sttsp":
        G = read_sttsp(p, weight=weight, duplicates=duplicates)
    else:  # pragma: no cover - FORMATS and this dispatch are kept in step
        raise GraphFormatError(f"unknown format {fmt!r}; known: {_known()}", path=p)
    return apply_directed(G, directed, duplicates, weight)


def write_graph(G: nx.Graph, path, format: str | None = None, *, weight: str = "weight") -> None:  # noqa: A002
    """Write ``G`` as GraphML, node-link JSON or a CSV edge list.

    ``format=None`` picks it from the extension. GraphML and JSON keep every
    attribute and the directedness (:func:`read_graph` gives the graph back, node ids
    as strings); CSV keeps only ``u,v,<weight>`` (isolated nodes, attributes and
    directedness are lost: read it back with ``directed=True`` for a DiGraph).
    """
    p = Path(path)
    if format is None:
        ext = p.suffix.lower()
        fmt = _EXTENSIONS.get(ext)
        if fmt is None:
            raise GraphFormatError(
                f"unknown format (extension {ext!r}); writable: {', '.join(WRITE_FORMATS)}", path=p
            )
    else:
        fmt = _normalise_format(format)
    if fmt not in WRITE_FORMATS:
        raise GraphFormatError(f"cannot write format {fmt!r}; writable: {', '.join(WRITE_FORMATS)}", path=p)
    if fmt == "graphml":
        write_graphml(G, p)
    elif fmt == "json":
        write_json(G, p)
    else:
        write_csv(G, p, weight=weight)
