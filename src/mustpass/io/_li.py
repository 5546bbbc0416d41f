"""F. Li's road networks for spatial databases (``.cnode`` + ``.cedge``)."""

from __future__ import annotations

from pathlib import Path

import networkx as nx

from mustpass.errors import GraphFormatError

from ._common import EdgeAccumulator, parse_coordinate, parse_int, parse_number, read_text

__all__ = ["read_li", "li_pair"]

#: Peak memory per byte of file (measured 24 on TG; rounded up).
_READ_FACTOR = 40


def li_pair(path) -> tuple[Path, Path]:
    """``(stem.cnode, stem.cedge)`` for either file of the pair or for the bare stem."""
    p = Path(path)
    if p.suffix.lower() in (".cnode", ".cedge"):
        stem = str(p)[: -len(p.suffix)]
    else:
        stem = str(p)
    return Path(stem + ".cnode"), Path(stem + ".cedge")


def read_li(path, *, weight: str = "weight", duplicates: str = "min") -> nx.Graph:
    """Read one of Li's road networks as an undirected graph.

    ``path`` is the ``.cnode`` file, the ``.cedge`` file or their common stem; both
    files are read. ``.cnode`` lines are ``id x y`` (stored as node attributes
    ``x``, ``y``), ``.cedge`` lines are ``edge_id u v length`` (0-based ids, kept as
    strings, e.g. ``"0"``). Parallel edges are merged by the ``duplicates`` rule;
    the kept edge's ``edge_id`` is stored as an edge attribute.
    """
    node_path, edge_path = li_pair(path)
    node_text = read_text(node_path, _READ_FACTOR)
    edge_text = read_text(edge_path, _READ_FACTOR)
    G = nx.Graph()
    for lineno, raw in enumerate(node_text.splitlines(), start=1):
        toks = raw.split()
        if not toks:
            continue
        if len(toks) != 3:
            raise GraphFormatError(
                f"expected 3 numbers per node (id x y), got {len(toks)}", path=node_path, line=lineno
            )
        i = parse_int(toks[0], "node id", node_path, lineno)
        x = parse_coordinate(toks[1], "x coordinate", node_path, lineno)
        y = parse_coordinate(toks[2], "y coordinate", node_path, lineno)
        name = str(i)
        if name in G:
            raise GraphFormatError(f"node {name} listed twice", path=node_path, line=lineno)
        G.add_node(name, x=x, y=y)
    acc = EdgeAccumulator(False, duplicates, weight, edge_path)
    for lineno, raw in enumerate(edge_text.splitlines(), start=1):
        toks = raw.split()
        if not toks:
            continue
        if len(toks) != 4:
            raise GraphFormatError(
                f"expected 4 numbers per edge (edge_id u v length), got {len(toks)}",
                path=edge_path,
                line=lineno,
            )
        eid = parse_int(toks[0], "edge id", edge_path, lineno)
        u = str(parse_int(toks[1], "node id", edge_path, lineno))
        v = str(parse_int(toks[2], "node id", edge_path, lineno))
        for x in (u, v):
            if x not in G:
                raise GraphFormatError(
                    f"edge {eid} refers to node {x}, which {node_path.name} does not list",
                    path=edge_path,
                    line=lineno,
                )
        w = parse_number(toks[3], "edge length", edge_path, lineno)
        acc.add(u, v, w, lineno, {"edge_id": eid})
    acc.fill(G)
    G.graph.update(name=node_path.stem, format="li")
    return G
