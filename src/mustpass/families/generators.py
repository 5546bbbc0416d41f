"""Seeded families of terrain-like graphs, for training and testing a transferable probe.

The per-graph probe of the paper is bound to one graph. A probe that works on any
graph has to be trained on many, and tested on graphs of a kind it never saw. This
module draws them: each *family* is a plain function ``build(n, rng) -> Graph`` with
string node ids ``"0" .. "n-1"``, coordinates ``x``, ``y`` in the unit square and
positive integer ``weight`` on every edge; the graph is connected (strongly, for
directed ones) and has about ``n`` nodes (holes and obstacles remove a few).
This module only draws graphs; :mod:`mustpass.families.store` turns a suite of them
into a dataset on disk.

Training families (:data:`TRAIN_FAMILIES`), 10–80 nodes in the shipped model:

``terrain``
    The model of the bundled scenarios (:mod:`mustpass.scenarios.build`) drawn at
    random: Delaunay candidate edges over well-spread sites, 0–2 rivers (random
    polylines across the square) crossable only at 1–3 bridges, 0–3 impassable disks
    (ponds, mud holes), 1–4 slow areas (mud, woodland, flooded meadow), a fast track
    between two far sites, a length cut and the scenarios' degree repair (at most 5
    edges, at least 2). Weights are traverse durations ``length / speed · factor``.
``grid``
    A rows × cols grid, optionally with diagonals, with rectangular and single-node
    holes; weights on a smooth random terrain field (or one of :data:`WEIGHTS`).
``geometric``
    :func:`mustpass.random_graphs.random_geometric` with a mean degree of 3–6, one of
    :data:`WEIGHTS`; a share of them directed with one-way arcs.

Held-out families (:data:`HELD_OUT_FAMILIES`), never in training:

``waxman``
    Waxman random graphs (long edges are rare but present, so not planar), lengths
    times a log-normal factor.
``knn``
    Each node joined to its ``k`` (3–5) nearest neighbours, slow areas.
``walls``
    A different obstacle model: Delaunay edges cut by 2–5 long straight walls, each
    with one or two gaps (a maze-like terrain), weights independent of the
    geometry (uniform integers).

Weight distributions (:data:`WEIGHTS`, chosen per graph by the family): ``length``
(Euclidean length), ``lognormal`` (length times ``exp(N(0, 0.5))`` per edge),
``regions`` (length times the factor of the slowest of a few random disks the edge
midpoint lies in), ``uniform`` (integers 1–100, no geometry), ``roads`` (a random
tree of fast edges, factor 0.4, in slow terrain, factor 1.5). Weights are integers
(``round(1000 · value)``, at least 1), so every solver computes in exact arithmetic.

Everything is seeded: :func:`family_graph` ``(family, n, seed)`` is the same graph on
every machine (numpy's ``default_rng``, SciPy's Delaunay), and :func:`graph_suite`
derives each graph's seed from ``(seed, family, index)``.

Examples
--------
>>> G = family_graph("terrain", 30, seed=1)
>>> G.number_of_nodes() <= 30 and nx.is_connected(G)
True
>>> sorted(G.nodes, key=int)[:3]
['0', '1', '2']
>>> [g.graph_id for g in graph_suite(["grid", "knn"], 2, (10, 20), seed=0)]
['grid-0000', 'grid-0001', 'knn-0000', 'knn-0001']
"""

from __future__ import annotations

import math
import zlib
from dataclasses import dataclass
from typing import Callable, Iterable, Sequence

import networkx as nx
import numpy as np
from scipy.spatial import Delaunay, cKDTree

from mustpass.errors import MustpassError
from mustpass.graph import induced_subgraph

__all__ = [
    "FAMILIES",
    "TRAIN_FAMILIES",
    "HELD_OUT_FAMILIES",
    "WEIGHTS",
    "FamilyGraph",
    "family_graph",
    "graph_suite",
    "terrain",
    "grid",
    "geometric",
    "waxman",
    "knn",
    "walls",
    "FamilyError",
    "WEIGHT_SCALE",
    "TERRAIN_FACTORS",
]

#: Weight distributions (module docstring).
WEIGHTS = ("length", "lognormal", "regions", "uniform", "roads")
#: Weights are ``round(WEIGHT_SCALE * value)``, at least 1.
WEIGHT_SCALE = 1000


class FamilyError(MustpassError, ValueError):
    """An unknown family or weight distribution, or a size out of range."""


# --------------------------------------------------------------------------------------
# shared pieces
# --------------------------------------------------------------------------------------


def _spread_points(n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` points in the unit square, no two closer than about half the mean spacing
    (dart throwing with a shrinking radius, so it always ends)."""
    r = 0.5 / math.sqrt(n)
    pts: list[np.ndarray] = []
    tries = 0
    while len(pts) < n:
        p = rng.random(2)
        tries += 1
        if tries % (30 * n) == 0:
            r *= 0.8
        if all(np.hypot(*(p - q)) >= r for q in pts):
            pts.append(p)
    return np.array(pts)


def _delaunay_edges(pts: np.ndarray) -> np.ndarray:
    """``(E, 2)`` sorted unique edges of the Delaunay triangulation."""
    tri = Delaunay(pts)
    s = tri.simplices
    e = np.concatenate([s[:, [0, 1]], s[:, [1, 2]], s[:, [0, 2]]])
    e.sort(axis=1)
    return np.unique(e, axis=0)


def _segments_cross(p: np.ndarray, q: np.ndarray, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For segments ``p[i] q[i]`` against the one segment ``a b``: ``(hit (E,), point (E, 2))``."""
    r = q - p
    s = b - a
    den = r[:, 0] * s[1] - r[:, 1] * s[0]
    w = a - p
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (w[:, 0] * s[1] - w[:, 1] * s[0]) / den
        u = (w[:, 0] * r[:, 1] - w[:, 1] * r[:, 0]) / den
    hit = (np.abs(den) > 1e-12) & (t >= 0) & (t <= 1) & (u >= 0) & (u <= 1)
    return hit, p + np.nan_to_num(t)[:, None] * r


def _segment_disk(p: np.ndarray, q: np.ndarray, c: np.ndarray, radius: float) -> np.ndarray:
    """``(E,)``: segment ``p[i] q[i]`` passes within ``radius`` of ``c``."""
    r = q - p
    L2 = (r * r).sum(1)
    t = np.clip(((c - p) * r).sum(1) / np.where(L2 > 0, L2, 1.0), 0.0, 1.0)
    near = p + t[:, None] * r
    return np.hypot(*(near - c).T) < radius


def _random_polyline(rng: np.random.Generator, pieces: int = 5) -> np.ndarray:
    """A wiggly line across the unit square, from one side to the opposite one."""
    t = np.linspace(0.0, 1.0, pieces + 1)
    a, b = rng.uniform(0.15, 0.85, 2)
    across = a + (b - a) * t + rng.normal(0.0, 0.06, pieces + 1)
    line = np.stack([t * 1.2 - 0.1, across], 1)
    if rng.random() < 0.5:
        line = line[:, ::-1]
    return line


def _disks(rng: np.random.Generator, count: int, lo: float, hi: float) -> list[tuple[np.ndarray, float]]:
    return [(rng.uniform(0.1, 0.9, 2), float(rng.uniform(lo, hi))) for _ in range(count)]


def _connect(G: nx.Graph, pts: np.ndarray, weight: Callable[[int, int], float]) -> None:
    """Join components (smallest first) to their nearest other node, in place."""
    comps = [np.fromiter(c, dtype=np.int64) for c in nx.connected_components(G)]
    while len(comps) > 1:
        comps.sort(key=len)
        small, others = comps[0], np.concatenate(comps[1:])
        d, j = cKDTree(pts[others]).query(pts[small])
        i = int(np.argmin(d))
        a, b = int(small[i]), int(others[int(j[i])])
        G.add_edge(a, b, weight=weight(a, b))
        comps = [np.fromiter(c, dtype=np.int64) for c in nx.connected_components(G)]


def _repair_degrees(G: nx.Graph, max_degree: int = 5, min_degree: int = 2,
                    spare: Sequence[tuple[int, int, float]] = ()) -> None:
    """The scenarios' degree repair (:mod:`mustpass.scenarios.build`), in place.

    While a node has more than ``max_degree`` edges, its slowest edge whose removal
    keeps the graph connected and leaves the other end ``min_degree`` edges is
    removed; then a node with fewer than ``min_degree`` edges gets back its fastest
    spare candidate ``(u, v, weight)``.
    """
    for u in sorted(G.nodes, key=lambda v: -G.degree(v)):
        while G.degree(u) > max_degree:
            for v in sorted(G[u], key=lambda v: -G[u][v]["weight"]):
                if G.degree(v) <= min_degree:
                    continue
                w = G[u][v]["weight"]
                G.remove_edge(u, v)
                if nx.has_path(G, u, v):
                    break
                G.add_edge(u, v, weight=w)
            else:
                break
    for u, v, w in sorted(spare, key=lambda e: e[2]):
        if (G.degree(u) < min_degree or G.degree(v) < min_degree) and not G.has_edge(u, v):
            G.add_edge(u, v, weight=w)


def _finish(G: nx.Graph, pts: np.ndarray, name: str) -> nx.Graph:
    """Relabel to ``"0" .. "n-1"`` (sorted old ids), attach coordinates, name the graph."""
    old = sorted(G.nodes)
    H = nx.DiGraph() if G.is_directed() else nx.Graph()
    H.graph["name"] = name
    new = {v: str(i) for i, v in enumerate(old)}
    for v in old:
        H.add_node(new[v], x=round(float(pts[v][0]), 6), y=round(float(pts[v][1]), 6))
    H.add_weighted_edges_from((new[u], new[v], int(d["weight"])) for u, v, d in G.edges(data=True))
    return H


def _weight_fn(kind: str, pts: np.ndarray, edges: np.ndarray, rng: np.random.Generator) -> Callable[[int, int], int]:
    """A weight ``w(u, v)`` of distribution ``kind`` for the candidate ``edges``."""
    if kind not in WEIGHTS:
        raise FamilyError(f"unknown weight distribution {kind!r}; known: {', '.join(WEIGHTS)}")

    def length(u: int, v: int) -> float:
        return float(np.hypot(*(pts[u] - pts[v])))

    factor: dict[tuple[int, int], float] = {}
    if kind == "lognormal":
        for u, v in edges.tolist():
            factor[(u, v)] = float(np.exp(rng.normal(0.0, 0.5)))
    elif kind == "uniform":
        for u, v in edges.tolist():
            factor[(u, v)] = float(rng.integers(1, 101)) / WEIGHT_SCALE
    elif kind == "regions":
        disks = [(c, r, float(rng.uniform(1.5, 4.0))) for c, r in _disks(rng, int(rng.integers(2, 6)), 0.1, 0.3)]
        for u, v in edges.tolist():
            mid = (pts[u] + pts[v]) / 2
            factor[(u, v)] = max([f for c, r, f in disks if np.hypot(*(mid - c)) < r], default=1.0)
    elif kind == "roads":
        T = nx.Graph()
        T.add_weighted_edges_from((u, v, rng.random()) for u, v in edges.tolist())
        roads = {tuple(sorted(e)) for e in nx.minimum_spanning_edges(T, data=False)}
        for u, v in edges.tolist():
            factor[(u, v)] = 0.4 if (u, v) in roads and rng.random() < 0.5 else 1.5

    def w(u: int, v: int) -> int:
        a, b = (u, v) if u < v else (v, u)
        f = factor.get((a, b), 1.0)
        value = f if kind == "uniform" else length(a, b) * f
        return max(1, int(round(WEIGHT_SCALE * value)))

    return w


def _geometric_graph(pts: np.ndarray, edges: np.ndarray, kind: str, rng: np.random.Generator) -> nx.Graph:
    w = _weight_fn(kind, pts, edges, rng)
    G = nx.Graph()
    G.add_nodes_from(range(len(pts)))
    G.add_weighted_edges_from((int(u), int(v), w(int(u), int(v))) for u, v in edges)
    _connect(G, pts, w)
    return _finish(G, pts, "")


# --------------------------------------------------------------------------------------
# training families
# --------------------------------------------------------------------------------------

#: Terrain classes of :func:`terrain` and their duration factors (the scenarios' ranges).
TERRAIN_FACTORS = {"road": 0.6, "track": 0.8, "firm": 1.0, "grass": 1.3, "field": 1.8, "woodland": 2.5,
                   "mud": 2.8, "flooded": 4.0}


def terrain(n: int, rng: np.random.Generator) -> nx.Graph:
    """A scenario-like terrain graph on about ``n`` sites (module docstring, ``terrain``)."""
    pts = _spread_points(n, rng)
    cand = _delaunay_edges(pts)
    p, q = pts[cand[:, 0]], pts[cand[:, 1]]
    length = np.hypot(*(q - p).T)
    blocked = length > np.quantile(length, 0.97) * rng.uniform(0.9, 1.3)
    factor = np.full(len(cand), TERRAIN_FACTORS[str(rng.choice(["grass", "field", "firm"]))])
    # slow areas: the slowest covering the midpoint
    mid = (p + q) / 2
    for c, r in _disks(rng, int(rng.integers(1, 5)), 0.1, 0.3):
        f = TERRAIN_FACTORS[str(rng.choice(["mud", "woodland", "flooded", "field"]))]
        inside = np.hypot(*(mid - c).T) < r
        factor[inside] = np.maximum(factor[inside], f)
    # impassable disks: their sites are dropped, edges through them blocked
    dropped = np.zeros(len(pts), dtype=bool)
    for c, r in _disks(rng, int(rng.integers(0, 4)), 0.04, 0.1):
        dropped |= np.hypot(*(pts - c).T) < r
        blocked |= _segment_disk(p, q, c, r)
    # rivers: crossing blocked except near a bridge, where it is slow
    for _ in range(int(rng.choice([0, 1, 1, 2]))):
        line = _random_polyline(rng)
        seg = rng.choice(len(line) - 1, size=int(rng.integers(1, 4)), replace=False)
        bridges = line[seg] + rng.uniform(0.2, 0.8, (len(seg), 1)) * (line[seg + 1] - line[seg])
        tol = 0.6 / math.sqrt(n)
        for a, b in zip(line[:-1], line[1:]):
            hit, at = _segments_cross(p, q, a, b)
            near = np.min(np.hypot(at[:, None, 0] - bridges[None, :, 0], at[:, None, 1] - bridges[None, :, 1]), 1)
            blocked |= hit & (near > tol)
            factor[hit & (near <= tol)] = np.maximum(factor[hit & (near <= tol)], 1.6)
    # a fast track between two far sites, along the cheapest candidate path
    keep = ~blocked & ~dropped[cand[:, 0]] & ~dropped[cand[:, 1]]
    speed = rng.uniform(0.8, 1.2)
    weights = np.maximum(1, np.round(WEIGHT_SCALE * length / speed * factor)).astype(np.int64)
    G = nx.Graph()
    G.add_nodes_from(int(i) for i in np.flatnonzero(~dropped))
    G.add_weighted_edges_from(zip(cand[keep, 0].tolist(), cand[keep, 1].tolist(), weights[keep].tolist()))
    if G.number_of_edges() and rng.random() < 0.8:
        comp = max(nx.connected_components(G), key=len)
        nodes = sorted(comp)
        a, b = (nodes[i] for i in rng.choice(len(nodes), 2, replace=False))
        path = nx.shortest_path(G, a, b, weight="weight")
        fast = TERRAIN_FACTORS[str(rng.choice(["road", "track"]))]
        for u, v in zip(path, path[1:]):
            G[u][v]["weight"] = max(1, int(round(WEIGHT_SCALE * float(np.hypot(*(pts[u] - pts[v]))) / speed * fast)))
    spare = [(int(u), int(v), int(w)) for (u, v), w, k in zip(cand.tolist(), weights.tolist(), keep) if not k
             and not dropped[u] and not dropped[v]]
    _repair_degrees(G, 5, 2, spare)

    def bridge(u: int, v: int) -> int:  # a component cut off by a river gets a bridge
        return max(1, int(round(WEIGHT_SCALE * float(np.hypot(*(pts[u] - pts[v]))) / speed * 1.6)))

    _connect(G, pts, bridge)
    return _finish(G, pts, "")


def grid(n: int, rng: np.random.Generator) -> nx.Graph:
    """A grid of about ``n`` cells with holes (module docstring, ``grid``)."""
    holes = rng.uniform(0.0, 0.25)
    cells = max(4, int(round(n / (1 - holes))))
    rows = max(2, int(round(math.sqrt(cells * rng.uniform(0.6, 1.6)))))
    cols = max(2, int(math.ceil(cells / rows)))
    ij = np.array([(i, j) for i in range(rows) for j in range(cols)])
    pts = (ij[:, ::-1] + 0.5) / max(rows, cols) + rng.normal(0, 0.02 / max(rows, cols), ij.shape)
    node = {tuple(c): k for k, c in enumerate(ij.tolist())}
    steps = [(0, 1), (1, 0)] + ([(1, 1), (1, -1)] if rng.random() < 0.4 else [])
    edges = [(node[(i, j)], node[(i + a, j + b)]) for i, j in ij.tolist() for a, b in steps if (i + a, j + b) in node]
    edges_arr = np.sort(np.array(edges), axis=1)
    if rng.random() < 0.6:
        # a smooth terrain field: a few random bumps, factor 1 .. 4 at the edge midpoint
        bumps = [(rng.random(2), rng.uniform(0.1, 0.3), rng.uniform(0.5, 3.0)) for _ in range(int(rng.integers(2, 6)))]

        def field(x: np.ndarray) -> float:
            return 1.0 + sum(h * math.exp(-float(np.sum((x - c) ** 2)) / (2 * s * s)) for c, s, h in bumps)

        def w(u: int, v: int) -> int:
            return max(1, int(round(WEIGHT_SCALE * float(np.hypot(*(pts[u] - pts[v]))) * field((pts[u] + pts[v]) / 2))))
    else:
        w = _weight_fn(str(rng.choice(WEIGHTS)), pts, edges_arr, rng)
    G = nx.Graph()
    G.add_nodes_from(range(len(ij)))
    G.add_weighted_edges_from((u, v, w(u, v)) for u, v in edges_arr.tolist())
    # holes: rectangles, then single cells, while the grid has more than n nodes
    while G.number_of_nodes() > n and rng.random() < 0.7:
        h, k = int(rng.integers(1, max(2, rows // 3) + 1)), int(rng.integers(1, max(2, cols // 3) + 1))
        i0, j0 = int(rng.integers(0, rows)), int(rng.integers(0, cols))
        drop = [node[(i, j)] for i in range(i0, min(rows, i0 + h)) for j in range(j0, min(cols, j0 + k))
                if node[(i, j)] in G]
        if G.number_of_nodes() - len(drop) < max(4, int(0.75 * n)):
            break
        G.remove_nodes_from(drop)
    order = rng.permutation(len(ij)).tolist()
    while G.number_of_nodes() > n and order:
        v = order.pop()
        if v in G:
            G.remove_node(v)
    if not nx.is_connected(G):
        G = induced_subgraph(G, max(nx.connected_components(G), key=len))
    return _finish(G, pts, "")


def geometric(n: int, rng: np.random.Generator) -> nx.Graph | nx.DiGraph:
    """A random geometric graph (module docstring, ``geometric``); 15 % directed."""
    from mustpass.random_graphs import random_geometric

    directed = rng.random() < 0.15
    H = random_geometric(n, mean_degree=float(rng.uniform(3.0, 6.0)), seed=int(rng.integers(2**31)),
                         directed=directed, one_way=float(rng.uniform(0.1, 0.3)) if directed else 0.0)
    pts = np.array([(H.nodes[v]["x"], H.nodes[v]["y"]) for v in range(n)])
    und = H.to_undirected(as_view=True) if directed else H
    edges = np.sort(np.array(list(und.edges())), axis=1)
    w = _weight_fn(str(rng.choice(WEIGHTS)), pts, edges, rng)
    G = nx.DiGraph() if directed else nx.Graph()
    G.add_nodes_from(range(n))
    G.add_weighted_edges_from((u, v, w(u, v)) for u, v in H.edges())
    return _finish(G, pts, "")


# --------------------------------------------------------------------------------------
# held-out families
# --------------------------------------------------------------------------------------


def waxman(n: int, rng: np.random.Generator) -> nx.Graph:
    """A Waxman graph (module docstring, ``waxman``)."""
    pts = rng.random((n, 2))
    d = np.hypot(pts[:, None, 0] - pts[None, :, 0], pts[:, None, 1] - pts[None, :, 1])
    alpha, degree = rng.uniform(0.08, 0.2), rng.uniform(3.0, 5.0)
    # Waxman's beta is set so that the expected mean degree is `degree` whatever n
    iu = np.triu_indices(n, 1)
    prob = np.exp(-d / (alpha * math.sqrt(2)))[iu]
    prob = np.minimum(1.0, prob * degree * n / 2 / max(prob.sum(), 1e-9))
    pick = rng.random(prob.size) < prob
    edges = np.stack([iu[0][pick], iu[1][pick]], 1)
    return _geometric_graph(pts, edges, "lognormal", rng)


def knn(n: int, rng: np.random.Generator) -> nx.Graph:
    """A ``k``-nearest-neighbour graph (module docstring, ``knn``)."""
    pts = rng.random((n, 2))
    k = int(rng.integers(3, 6))
    _, j = cKDTree(pts).query(pts, k=min(n, k + 1))
    edges = np.unique(np.sort(np.array([(i, int(b)) for i in range(n) for b in j[i, 1:]]), axis=1), axis=0)
    return _geometric_graph(pts, edges, "regions", rng)


def walls(n: int, rng: np.random.Generator) -> nx.Graph:
    """Delaunay edges cut by long walls with gaps (module docstring, ``walls``)."""
    pts = _spread_points(n, rng)
    cand = _delaunay_edges(pts)
    p, q = pts[cand[:, 0]], pts[cand[:, 1]]
    blocked = np.zeros(len(cand), dtype=bool)
    for _ in range(int(rng.integers(2, 6))):
        a = rng.random(2)
        ang = rng.uniform(0, math.pi)
        L = rng.uniform(0.4, 0.9)
        b = a + L * np.array([math.cos(ang), math.sin(ang)])
        hit, at = _segments_cross(p, q, a, b)
        gaps = [a + rng.uniform(0.1, 0.9) * (b - a) for _ in range(int(rng.integers(1, 3)))]
        near = np.min([np.hypot(*(at - g).T) for g in gaps], 0)
        blocked |= hit & (near > 0.7 / math.sqrt(n))
    edges = cand[~blocked]
    return _geometric_graph(pts, edges, "uniform", rng)


# --------------------------------------------------------------------------------------
# registry and suites
# --------------------------------------------------------------------------------------

#: Every family by name: the builder ``(n, rng) -> graph``.
FAMILIES: dict[str, Callable[[int, np.random.Generator], nx.Graph]] = {
    "terrain": terrain, "grid": grid, "geometric": geometric,
    "waxman": waxman, "knn": knn, "walls": walls,
}
#: Families the shipped general model was trained on.
TRAIN_FAMILIES = ("terrain", "grid", "geometric")
#: Families it never saw (zero-shot tests).
HELD_OUT_FAMILIES = ("waxman", "knn", "walls")


def family_graph(family: str, n: int, seed: int = 0) -> nx.Graph | nx.DiGraph:
    """One graph of ``family`` on about ``n`` nodes (at most ``n``), drawn from ``seed``.

    The result is connected (strongly when directed), has string node ids
    ``"0" .. "m-1"`` (``m <= n``), ``x`` / ``y`` coordinates and integer weights;
    ``G.graph["name"]`` is ``"FAMILY-n-seed"``.

    Raises :class:`FamilyError` for an unknown family or ``n < 4``.
    """
    if family not in FAMILIES:
        raise FamilyError(f"unknown graph family {family!r}; known: {', '.join(FAMILIES)}")
    if int(n) < 4:
        raise FamilyError(f"a family graph needs n >= 4 nodes, got {n}")
    rng = np.random.default_rng([int(seed), _code(family), int(n)])
    G = FAMILIES[family](int(n), rng)
    G.graph["name"] = f"{family}-{n}-{seed}"
    return G


def _code(family: str) -> int:
    return zlib.crc32(family.encode())


@dataclass(frozen=True)
class FamilyGraph:
    """One graph of a suite: its id, where it came from, and the graph."""

    graph_id: str
    family: str
    n: int
    seed: int
    graph: nx.Graph

    def to_dict(self) -> dict[str, object]:
        """A JSON-ready record (node-link data, string ids)."""
        return {"graph_id": self.graph_id, "family": self.family, "n": self.n, "seed": self.seed,
                "graph": nx.node_link_data(self.graph, edges="edges")}


def graph_suite(families: Iterable[str], count: int, n_range: tuple[int, int] = (10, 80),
                seed: int = 0) -> list[FamilyGraph]:
    """``count`` graphs of each family, sizes uniform in ``n_range`` (inclusive).

    Graph ``i`` of ``family`` has id ``"family-iiii"``; its size and seed come from
    ``default_rng([seed, crc32(family), i])``, so a suite is reproducible and two
    suites with different ``seed`` share no graph.
    """
    lo, hi = (int(x) for x in n_range)
    if not 4 <= lo <= hi:
        raise FamilyError(f"n_range must satisfy 4 <= low <= high, got {n_range!r}")
    out = []
    for fam in families:
        if fam not in FAMILIES:
            raise FamilyError(f"unknown graph family {fam!r}; known: {', '.join(FAMILIES)}")
        for i in range(int(count)):
            rng = np.random.default_rng([int(seed), _code(fam), i])
            n = int(rng.integers(lo, hi + 1))
            gseed = int(rng.integers(2**31))
            out.append(FamilyGraph(f"{fam}-{i:04d}", fam, n, gseed, family_graph(fam, n, gseed)))
    return out
