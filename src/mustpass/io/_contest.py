"""Cases of the 2016 must-pass-nodes programming contest (``topo.csv`` + ``demand.csv``)."""

from __future__ import annotations

from pathlib import Path

import networkx as nx

from mustpass.errors import GraphFormatError

from ._common import EdgeAccumulator, check_duplicates_rule, parse_int, parse_number, read_text

__all__ = ["read_contest_case", "read_contest_graph", "contest_dir"]

#: Peak memory per byte of file (measured 51 on case4; rounded up).
_READ_FACTOR = 80


def contest_dir(path) -> Path:
    """The case directory for the directory itself or for its topo.csv / demand.csv."""
    p = Path(path)
    if p.is_dir():
        return p
    if p.name.lower() in ("topo.csv", "demand.csv"):
        return p.parent
    if not p.exists():
        raise GraphFormatError("no such file or directory", path=p)
    raise GraphFormatError(
        "a contest case is a directory holding topo.csv and demand.csv", path=p
    )


def _read_topo(path: Path, weight: str, duplicates: str) -> nx.DiGraph:
    text = read_text(path, _READ_FACTOR)
    acc = EdgeAccumulator(True, duplicates, weight, path)
    nodes: dict[str, None] = {}
    for lineno, raw in enumerate(text.splitlines(), start=1):
        s = raw.strip()
        if not s:
            continue
        cells = [c.strip() for c in s.split(",")]
        if len(cells) != 4:
            raise GraphFormatError(
                f"expected 4 columns (link_id,source,target,cost), got {len(cells)}", path=path, line=lineno
            )
        link = parse_int(cells[0], "link id", path, lineno)
        u = str(parse_int(cells[1], "source node", path, lineno))
        v = str(parse_int(cells[2], "target node", path, lineno))
        w = parse_number(cells[3], "cost", path, lineno)
        nodes.setdefault(u)
        nodes.setdefault(v)
        acc.add(u, v, w, lineno, {"link_id": link})
    G = nx.DiGraph()
    G.add_nodes_from(nodes)
    return acc.fill(G)


def _parse_demand_line(s: str) -> tuple[str, str, list[str]] | None:
    cells = [c.strip() for c in s.split(",")]
    if len(cells) not in (2, 3):
        return None
    try:
        start = str(int(cells[0]))
        end = str(int(cells[1]))
        field = cells[2] if len(cells) == 3 else ""
        if field.upper() in ("", "NA"):
            mandatory = []
        else:
            mandatory = [str(int(t)) for t in field.split("|") if t.strip()]
    except ValueError:
        return None
    return start, end, list(dict.fromkeys(mandatory))


def _read_demand(path: Path) -> tuple[str, str, list[str], int]:
    """(start, end, mandatory, ignored_line_count) from ``s,t,v1|v2|...``."""
    text = read_text(path, _READ_FACTOR)
    found = None
    ignored = 0
    for lineno, raw in enumerate(text.splitlines(), start=1):
        s = raw.strip()
        if not s:
            continue
        parsed = _parse_demand_line(s)
        if found is None:
            if parsed is None:
                raise GraphFormatError(
                    f"expected 'start,end,v1|v2|...', got {s[:40]!r}", path=path, line=lineno
                )
            found = parsed
        elif parsed is not None:
            raise GraphFormatError(
                "a second demand; only one demand per case is supported", path=path, line=lineno
            )
        else:
            ignored += 1  # stray trailing lines such as 'hehe'
    assert found is not None  # read_text refused an empty file
    return (*found, ignored)


def read_contest_graph(path, *, weight: str = "weight", duplicates: str = "min") -> nx.DiGraph:
    """The directed graph of a case, with the demand (when demand.csv exists) in
    ``G.graph["start"]``, ``["end"]`` and ``["mandatory"]``."""
    check_duplicates_rule(duplicates)
    d = contest_dir(path)
    topo = d / "topo.csv"
    G = _read_topo(topo, weight, duplicates)
    demand = d / "demand.csv"
    if demand.exists():
        start, end, mandatory, ignored = _read_demand(demand)
        for x in (start, end, *mandatory):
            G.add_node(x)  # a node without arcs: the case is infeasible, not malformed
        G.graph.update(start=start, end=end, mandatory=mandatory, ignored_demand_lines=ignored)
    G.graph.update(name=d.name, format="contest")
    return G


def read_contest_case(directory, *, duplicates: str = "min", weight: str = "weight"):
    """Read a contest case: ``(G, start, end, mandatory)``.

    ``directory`` holds ``topo.csv`` (``link_id,source,target,cost`` per line, no
    header; directed arcs, parallel arcs possible) and ``demand.csv``
    (``start,end,v1|v2|...``; stray trailing lines that do not parse, such as
    ``hehe``, are ignored). Node ids are strings (``"0"``...). Parallel arcs are
    merged by the ``duplicates`` rule; the kept arc's link id is the edge attribute
    ``link_id`` (an int), so a path maps back to the contest's answer format.
    Demand nodes without arcs are added as isolated nodes.
    """
    d = contest_dir(directory)
    if not (d / "demand.csv").exists():
        raise GraphFormatError("no such file", path=d / "demand.csv")
    G = read_contest_graph(d, weight=weight, duplicates=duplicates)
    return G, G.graph["start"], G.graph["end"], list(G.graph["mandatory"])
