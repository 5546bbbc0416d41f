"""Random test and benchmark graphs (seeded, reproducible).

:func:`random_geometric` places nodes uniformly in the unit square, joins nodes
closer than a radius chosen for the wanted mean degree, and reconnects components
by their closest pairs, so the graph is connected and planar-ish like a road or
terrain graph. Weights are Euclidean lengths scaled to integers (exact arithmetic
in every solver).
"""

from __future__ import annotations

import math

import networkx as nx
import numpy as np
from scipy.spatial import cKDTree

__all__ = ["random_geometric", "random_instance"]


def random_geometric(
    n: int,
    *,
    mean_degree: float = 5.0,
    seed: int = 0,
    directed: bool = False,
    scale: int = 1000,
    one_way: float = 0.0,
) -> nx.Graph | nx.DiGraph:
    """Connected random geometric graph on ``n`` nodes ``0..n-1`` with ``x``, ``y``.

    Parameters
    ----------
    mean_degree:
        Target average degree (the connection radius follows from it).
    directed:
        Return a ``DiGraph`` with both arcs of each edge, then drop a share
        ``one_way`` of single arcs (keeping strong connectivity by construction:
        an arc is only dropped when its reverse stays).
    scale:
        Weights are ``round(scale * length)``, at least 1.
    """
    rng = np.random.default_rng(seed)
    pts = rng.random((n, 2))
    radius = math.sqrt(mean_degree / (math.pi * max(n - 1, 1)))
    tree = cKDTree(pts)
    pairs = tree.query_pairs(radius, output_type="ndarray")
    G = nx.Graph()
    for i, (x, y) in enumerate(pts):
        G.add_node(i, x=float(x), y=float(y))

    def w(a: int, b: int) -> int:
        return max(1, int(round(scale * float(np.hypot(*(pts[a] - pts[b]))))))

    G.add_weighted_edges_from((int(a), int(b), w(a, b)) for a, b in pairs)
    comps = [np.fromiter(c, dtype=np.int64) for c in nx.connected_components(G)]
    while len(comps) > 1:  # join the smallest component to its nearest other node
        comps.sort(key=len)
        small = comps[0]
        others = np.concatenate(comps[1:])
        d, j = cKDTree(pts[others]).query(pts[small])
        a = int(small[int(np.argmin(d))])
        b = int(others[int(j[int(np.argmin(d))])])
        G.add_edge(a, b, weight=w(a, b))
        comps = [np.fromiter(c, dtype=np.int64) for c in nx.connected_components(G)]
    if not directed:
        return G
    D = G.to_directed()
    if one_way > 0:
        arcs = list(G.edges)
        rng.shuffle(arcs)
        for a, b in arcs[: int(one_way * len(arcs))]:
            u, v = (a, b) if rng.random() < 0.5 else (b, a)
            D.remove_edge(u, v)
            if not nx.has_path(D, u, v) or not nx.has_path(D, v, u):
                D.add_edge(u, v, weight=G[a][b]["weight"])
    return D


def random_instance(
    G: nx.Graph, k: int, *, seed: int = 0, closed: bool = False
) -> tuple[int, int, list[int]]:
    """Random ``(start, end, mandatory)`` with ``k`` mandatory nodes distinct from the ends."""
    rng = np.random.default_rng(seed)
    nodes = list(G.nodes)
    pick = rng.choice(len(nodes), size=min(len(nodes), k + 2), replace=False)
    s = nodes[pick[0]]
    d = s if closed else nodes[pick[1]]
    rest = [nodes[i] for i in pick[2:]] if not closed else [nodes[i] for i in pick[1:]][:k]
    return s, d, rest[:k]
