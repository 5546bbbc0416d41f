"""What the networks see: the paper's instance matrix and operator, and the distance features.

Two encodings, one per architecture (:mod:`mustpass.learn.nets`):

* ``paper`` (§4.2–4.3): the ``(|V|, 3)`` flag matrix and the normalised adjacency
  ``Â`` (:func:`instance_features`, :func:`gcn_operator`);
* ``mpnn``: :class:`ProbeGraph` (the graph's arcs, their weights and all-pairs
  shortest-path distances) and :func:`node_features`, per node the flags plus
  distances to the end, from the start, to the nearest remaining mandatory nodes and
  the *slack* of the node on the start's shortest paths to its nearest terminals,
  all divided by one graph statistic (Notes below), so no width depends on ``|V|``.

Instance encoding (§4.3). An instance ``(s, d, M)`` on a graph of ``|V|`` nodes is the
``(|V|, 3)`` matrix whose row ``j`` is ``(s_j, e_j, m_j)``: 1 when node ``j`` is the
start, the end, a mandatory node. Rows follow the graph's node order. ``m_j`` marks the
mandatory nodes *other than* ``s`` and ``d`` (the :class:`~mustpass.problem.Instance`
convention: the walk visits ``s`` and ``d`` anyway), so the same instance always has
the same matrix, however the caller spelt ``M``.

Graph operator (§4.2, Kipf & Welling). ``Â = D̃^-1/2 (A + I) D̃^-1/2`` with ``D̃`` the
diagonal of row sums of ``A + I``, on a *weighted* adjacency ``A``.

Notes
-----
*Edge weight scaling.* ``A_ij = w_min / w_ij`` for an edge of cost ``w_ij``, with
``w_min`` the smallest positive edge cost of the graph; a zero-cost edge gets 1. So
``0 < A_ij <= 1``: the cheapest (fastest) edges weigh as much as the self-loop, a
costly edge weighs less. A graph convolution mixes a node's features with its
neighbours' in proportion to ``A_ij``; for a path problem the natural reading of that
weight is *closeness*, so a neighbour one cheap hop away should pass more of its
features than one behind a slow edge. ``w / w_max`` would do the reverse (expensive
edges dominate) and make the cheap edges, the ones optimal walks use, almost vanish
next to the self-loops. Costs are divided by ``w_min``, not used raw, so that the
operator does not change when every cost is multiplied by a constant (a change of
units): the optimal walks do not change either.

*Directed graphs.* The symmetric normalisation assumes a symmetric ``A``; a directed
graph is symmetrised with ``A_ij = max(a_ij, a_ji)`` (the stronger direction).

*Distance features* (:func:`node_features`). With ``D`` the shortest-path distances
(``D[u, v]`` from ``u`` to ``v``), ``L`` the mean finite distance between two
distinct nodes (:attr:`ProbeGraph.scale`), ``s``, ``d`` the start and end and ``R``
the remaining mandatory nodes (neither ``s`` nor ``d``), node ``u`` gets, divided by
``L`` and clipped to ``[0, CLIP]`` (an unreachable node reads ``CLIP``):

* ``D[s, u]``, ``D[u, d]``;
* the two smallest, the mean and the largest of ``D[u, m]`` over ``m ∈ R ∖ {u}``
  (``D[u, d]`` where ``R ∖ {u}`` has too few nodes): how far the work left after a
  step onto ``u`` lies;
* the slack ``D[s, u] + D[u, t] − D[s, t]`` for ``t = d`` and for the ``J`` terminals
  of ``R`` nearest to ``s`` (then ``d`` again when ``|R| < J``): zero exactly when ``u``
  lies on a shortest path from ``s`` to ``t``. A step is the first step towards ``t``
  when its slack is zero, so "towards the nearest mandatory node" and "towards the
  end" are read off the candidate's own features;

plus the flags start / end / mandatory / out-neighbour of the start and
``log(1 + |R|)``. ``L`` is a property of the graph, so an instance's features do not
change when every cost is multiplied by a constant; arcs carry ``w / L``.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Hashable, Iterable, Mapping

import networkx as nx
import numpy as np
import torch
from scipy.sparse.csgraph import dijkstra

from mustpass.errors import ModelError
from mustpass.graph import CompiledGraph, compile_graph
from mustpass.problem import Instance

__all__ = ["N_FEATURES", "N_NODE_FEATURES", "N_TOUR_FEATURES", "N_ARC_FEATURES", "REGRET_COLUMN", "CLIP", "LOCAL_SEARCH_PASSES", "WALKS", "DEFAULT_WALK",
           "walk_starts",
           "nearest_neighbour_tours",
           "local_search_tours", "encode", "instance_features",
           "edge_affinity", "normalize_adjacency", "gcn_operator", "edge_index_weight", "ProbeGraph",
           "probe_graph", "node_features", "instance_tensors", "walk_moves"]

#: Features per node: start, end, mandatory.
N_FEATURES = 3


def encode(index: Mapping[Hashable, int], start: Hashable, end: Hashable,
           mandatory: Iterable[Hashable]) -> np.ndarray:
    """The ``(len(index), 3)`` float32 matrix of ``(start, end, mandatory)`` by node id.

    ``index`` maps node id -> row. Mandatory nodes equal to ``start`` or ``end`` are not
    marked mandatory (see the module docstring).

    >>> encode({"a": 0, "b": 1, "c": 2}, "a", "c", ["b", "c"]).tolist()
    [[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]]
    """
    x = np.zeros((len(index), N_FEATURES), dtype=np.float32)
    x[index[start], 0] = 1.0
    x[index[end], 1] = 1.0
    for m in mandatory:
        if m != start and m != end:
            x[index[m], 2] = 1.0
    return x


def instance_features(inst: Instance) -> np.ndarray:
    """The ``(|V|, 3)`` matrix of an :class:`~mustpass.problem.Instance`, rows by graph index."""
    x = np.zeros((inst.graph.n, N_FEATURES), dtype=np.float32)
    x[inst.start, 0] = 1.0
    x[inst.end, 1] = 1.0
    x[list(inst.mandatory), 2] = 1.0
    return x


def edge_affinity(G: nx.Graph | CompiledGraph, weight: str | None = "weight") -> np.ndarray:
    """The dense ``(|V|, |V|)`` weighted adjacency ``A_ij = w_min / w_ij`` (see Notes above).

    Zero diagonal; symmetric (directed graphs take the stronger direction).

    >>> G = nx.Graph([(0, 1, {"weight": 2}), (1, 2, {"weight": 4})])
    >>> edge_affinity(G).tolist()
    [[0.0, 1.0, 0.0], [1.0, 0.0, 0.5], [0.0, 0.5, 0.0]]
    """
    cg = compile_graph(G, weight)
    coo = cg.csr.tocoo()
    w = np.asarray(coo.data, dtype=np.float64)
    pos = w[w > 0]
    w_min = float(pos.min()) if pos.size else 1.0
    aff = np.ones_like(w)
    nz = w > 0
    aff[nz] = np.minimum(1.0, w_min / w[nz])
    A = np.zeros((cg.n, cg.n), dtype=np.float64)
    # parallel arcs are already merged to the cheapest by compile_graph
    A[coo.row, coo.col] = aff
    A = np.maximum(A, A.T)
    np.fill_diagonal(A, 0.0)
    return A


def normalize_adjacency(A: np.ndarray) -> np.ndarray:
    """Kipf & Welling's ``D̃^-1/2 (A + I) D̃^-1/2`` of a dense adjacency ``A`` (float64)."""
    At = np.asarray(A, dtype=np.float64) + np.eye(A.shape[0])
    d = At.sum(axis=1)
    r = 1.0 / np.sqrt(d)  # d >= 1: the self-loop
    return r[:, None] * At * r[None, :]


def gcn_operator(G: nx.Graph | CompiledGraph, weight: str | None = "weight") -> np.ndarray:
    """``Â`` of ``G``: :func:`normalize_adjacency` of :func:`edge_affinity`, ``(|V|, |V|)``."""
    return normalize_adjacency(edge_affinity(G, weight))


def edge_index_weight(G: nx.Graph | CompiledGraph, weight: str | None = "weight") -> tuple[np.ndarray, np.ndarray]:
    """``(edge_index (2, E) int64, edge_weight (E,) float32)`` of :func:`edge_affinity`.

    The layout PyTorch Geometric's ``GCNConv`` takes (both directions listed, no
    self-loops: ``GCNConv(add_self_loops=True, normalize=True)`` adds them and
    normalises to the same ``Â``).
    """
    A = edge_affinity(G, weight)
    rows, cols = np.nonzero(A)
    return np.stack([rows, cols]).astype(np.int64), A[rows, cols].astype(np.float32)


# --------------------------------------------------------------------------------------
# distance features (the mpnn architecture)
# --------------------------------------------------------------------------------------

#: Terminals nearest to the start whose slack is a feature (module Notes).
J_SLACK = 4
#: Distances are divided by the graph's mean distance and clipped here.
CLIP = 8.0
#: Features per node of :func:`node_features`.
N_NODE_FEATURES = 4 + 2 + 4 + 1 + J_SLACK + 1
#: Extra features per node with ``tour=True`` (:func:`node_features`).
N_TOUR_FEATURES = 4
#: Column of the local-search regret among the features of ``tour=True``.
REGRET_COLUMN = N_NODE_FEATURES + 3
#: Features per arc: ``w / L``.
N_ARC_FEATURES = 1
#: Rounds of best-improvement local search in the walk features (:func:`local_search_tours`).
LOCAL_SEARCH_PASSES = 4


@dataclass(frozen=True, eq=False)
class ProbeGraph:
    """One graph as the ``mpnn`` network sees it (node order: the compiled graph's).

    Attributes
    ----------
    n:
        ``|V|``.
    arcs:
        ``(2, E)`` int64 ``[tail; head]`` of every arc (undirected edges both ways);
        sorted by tail, so the out-arcs of ``u`` are ``arcs[:, arc_ptr[u]:arc_ptr[u+1]]``.
    arc_ptr:
        ``(n + 1,)`` CSR row pointer of ``arcs``.
    arc_attr:
        ``(E, N_ARC_FEATURES)`` float32 arc features (``w / scale``).
    dist:
        ``(n, n)`` float64 shortest-path distances, ``inf`` where unreachable.
    scale:
        ``L``, the mean finite distance between distinct nodes (1 when there is none).
    """

    n: int
    arcs: np.ndarray
    arc_ptr: np.ndarray
    arc_attr: np.ndarray
    dist: np.ndarray
    scale: float

    @property
    def max_degree(self) -> int:
        """The largest out-degree."""
        return int(np.diff(self.arc_ptr).max()) if self.n else 0

    def neighbour_table(self) -> tuple[np.ndarray, np.ndarray]:
        """``(nbr, arc)``, both ``(n, max_degree)`` int64, padded with ``-1``: the
        out-neighbours of each node (ascending) and the ids of those arcs."""
        C = max(1, self.max_degree)
        nbr = np.full((self.n, C), -1, dtype=np.int64)
        arc = np.full((self.n, C), -1, dtype=np.int64)
        for u in range(self.n):
            a, b = int(self.arc_ptr[u]), int(self.arc_ptr[u + 1])
            nbr[u, :b - a] = self.arcs[1, a:b]
            arc[u, :b - a] = np.arange(a, b)
        return nbr, arc


def probe_graph(G: nx.Graph | CompiledGraph, weight: str | None = "weight") -> ProbeGraph:
    """The :class:`ProbeGraph` of ``G`` (all-pairs Dijkstra, ``O(n (m + n log n))``).

    >>> pg = probe_graph(nx.Graph([(0, 1, {"weight": 2}), (1, 2, {"weight": 4})]))
    >>> pg.arcs.tolist(), pg.scale
    ([[0, 1, 1, 2], [1, 0, 2, 1]], 4.0)
    """
    cg = compile_graph(G, weight)
    csr = cg.csr.tocsr()
    csr.sort_indices()
    dist = dijkstra(csr, directed=True) if cg.n else np.zeros((0, 0))
    off = ~np.eye(cg.n, dtype=bool) & np.isfinite(dist)
    scale = float(dist[off].mean()) if off.any() else 1.0
    if not scale > 0:
        scale = 1.0
    tails = np.repeat(np.arange(cg.n), np.diff(csr.indptr))
    arcs = np.stack([tails, csr.indices]).astype(np.int64)
    attr = (np.asarray(csr.data, dtype=np.float64) / scale).astype(np.float32)[:, None]
    return ProbeGraph(cg.n, arcs, csr.indptr.astype(np.int64), attr, dist, scale)


def _mandatory_columns(mand: torch.Tensor, least: int = 1) -> tuple[torch.Tensor, torch.Tensor]:
    """``(B, K)`` node indices of each row's mandatory nodes in increasing order, padded
    with 0, and ``(B, K)`` bool, which are real; ``K`` = the most in a row (at least
    ``least``). What lets the features work on ``K`` columns instead of all ``n``."""
    B, n = mand.shape
    K = max(least, int(mand.sum(1).max()) if B else 0)
    # stable sort of "not mandatory": the mandatory nodes first, each row in index order
    order = (~mand).to(torch.int8).argsort(dim=1, stable=True)[:, :K] if n else torch.zeros(B, 0, dtype=torch.int64)
    if order.shape[1] < K:
        order = torch.cat([order, torch.zeros(B, K - order.shape[1], dtype=order.dtype, device=order.device)], 1)
    valid = torch.gather(mand, 1, order) if n else torch.zeros(B, K, dtype=torch.bool, device=mand.device)
    return torch.where(valid, order, torch.zeros((), dtype=order.dtype, device=order.device)), valid


def nearest_neighbour_tours(D: torch.Tensor, end: torch.Tensor, mand: torch.Tensor) -> torch.Tensor:
    """``(B, n)``: cost of the nearest-neighbour walk from every node ``u`` through the
    remaining mandatory nodes (``mand``, ``(B, n)`` bool; ``u`` itself counts as visited)
    to the end, on the distance matrix ``D`` ``(n, n)``; ties to the lowest index.

    ``O(k^2 B n)`` for ``k`` the largest number of remaining mandatory nodes: only the
    mandatory columns of ``D`` are read.
    """
    B, n = mand.shape
    inf = torch.full((), torch.inf, device=D.device)
    idx, valid = _mandatory_columns(mand)
    K = idx.shape[1]
    nodes = torch.arange(n, device=D.device)
    left = valid[:, None, :] & (idx[:, None, :] != nodes[None, :, None])  # [b, u, j]: idx[b, j] still to visit
    cur = nodes.expand(B, n).clone()
    cost = torch.zeros(B, n, device=D.device)
    # distances to the mandatory columns: from every node, (B, n, K), and between them, (B, K, K)
    Dk = D.index_select(1, idx.reshape(-1)).view(n, B, K).transpose(0, 1)
    Dkk = torch.gather(Dk, 1, idx[..., None].expand(B, K, K))
    at = None  # after the first step, cur = idx[b, at[b, u]]
    for _ in range(int(mand.sum(1).max()) if B else 0):
        rows = Dk if at is None else torch.gather(Dkk, 1, at[..., None].expand(B, n, K))
        d = torch.where(left, rows, inf)  # (B, n, K): cur -> idx[b, j]
        best, j = d.min(-1)  # idx ascending: ties to the lowest node index
        go = left.any(-1)
        cost = cost + torch.where(go, best, torch.zeros((), device=D.device))
        cur = torch.where(go, torch.gather(idx, 1, j), cur)
        at = j if at is None else torch.where(go, j, at)
        left.scatter_(2, j[..., None], left.gather(2, j[..., None]) & ~go[..., None])
    return cost + D[cur, end[:, None].expand(B, n)]


@functools.lru_cache(maxsize=None)
def walk_moves(L: int) -> torch.Tensor:
    """Position permutations of a walk of ``L`` positions with both ends fixed: every
    2-opt reversal, every relocation of a segment of 1 to 3 positions (either way
    round) and every swap of two positions, duplicates dropped."""
    base = list(range(L))
    seen: dict[tuple[int, ...], None] = {}
    for i in range(1, L - 1):
        for j in range(i + 1, L - 1):
            seen[tuple(base[:i] + base[i:j + 1][::-1] + base[j + 1:])] = None
            swap = base[:]
            swap[i], swap[j] = swap[j], swap[i]
            seen[tuple(swap)] = None
    for length in (1, 2, 3):
        for i in range(1, L - length):
            seg, rest = base[i:i + length], base[:i] + base[i + length:]
            for j in range(1, len(rest)):
                for piece in ((seg, seg[::-1]) if length > 1 else (seg,)):
                    seen[tuple(rest[:j] + piece + rest[j:])] = None
    seen.pop(tuple(base), None)
    return torch.tensor(list(seen), dtype=torch.int64).reshape(-1, L)


def _walk_sum(steps: torch.Tensor) -> torch.Tensor:
    """``steps.sum(-1)`` added position by position, in the walk's order: torch's own
    reduction order depends on the length, and this one is what the numba kernel
    (:mod:`mustpass.learn.features_kernel`) does too, so both pick the same moves."""
    total = steps[..., 0]
    for q in range(1, steps.shape[-1]):
        total = total + steps[..., q]
    return total


def _nearest_walk(D: torch.Tensor, first: torch.Tensor, end: torch.Tensor, left: torch.Tensor) -> torch.Tensor:
    """``(S, 2 + K)``: ``first``, the nodes of ``left`` in nearest-neighbour order from
    ``first`` (ties to the lowest index), then ``end`` (padding included)."""
    S = left.shape[0]
    rows = torch.arange(S, device=D.device)
    left = left.clone()
    inf = torch.full((), torch.inf, device=D.device)
    cur, seq = first, [first]
    for _ in range(int(left.sum(1).max()) if S else 0):
        best, nxt = torch.where(left, D[cur], inf).min(-1)
        go = left.any(-1)
        cur = torch.where(go, nxt, end)
        left[rows, nxt] = left[rows, nxt] & ~go
        seq.append(cur)
    return torch.stack([*seq, end], 1)


def _reverse_walk(D: torch.Tensor, first: torch.Tensor, end: torch.Tensor, left: torch.Tensor) -> torch.Tensor:
    """``(S, 2 + K)``: the nearest-neighbour order built backwards from ``end`` (each
    step the node of ``left`` nearest *to* the last one placed; ties to the lowest
    index), read forwards from ``first``; padded with ``end`` at the back."""
    S = left.shape[0]
    rows = torch.arange(S, device=D.device)
    k = left.sum(1)
    K = int(k.max()) if S else 0
    left = left.clone()
    inf = torch.full((), torch.inf, device=D.device)
    cur, seq = end, []
    for _ in range(K):
        best, nxt = torch.where(left, D.index_select(1, cur).T, inf).min(-1)
        go = left.any(-1)
        cur = torch.where(go, nxt, cur)
        left[rows, nxt] = left[rows, nxt] & ~go
        seq.append(nxt)
    if not K:
        return torch.stack([first, end], 1)
    back = torch.stack(seq, 1)  # (S, K): placed last-to-first; the first k of a row are real
    j = torch.arange(K, device=D.device)[None, :]
    mid = torch.where(j < k[:, None], torch.gather(back, 1, (k[:, None] - 1 - j).clamp(min=0)), end[:, None])
    return torch.cat([first[:, None], mid, end[:, None]], 1)


def _insertion_walk(D: torch.Tensor, first: torch.Tensor, end: torch.Tensor, left: torch.Tensor) -> torch.Tensor:
    """``(S, 2 + K)``: farthest-first cheapest insertion. Starting from ``first -> end``,
    the nodes of ``left`` by decreasing ``D[first, u]`` (ties: lowest index first) are
    each inserted where they lengthen the walk least (ties: the earliest gap); padded
    with ``end`` at the back."""
    S, n = left.shape
    k = left.sum(1)
    K = int(k.max()) if S else 0
    key = torch.where(left, -D.index_select(0, first), torch.full((), torch.inf, device=D.device))
    order = key.argsort(dim=1, stable=True)[:, :K]
    L = 2 + K
    walk = end[:, None].repeat(1, L)
    walk[:, 0] = first
    pos = torch.arange(L, device=D.device)[None, :]
    prev = (pos - 1).clamp(min=0).expand(S, L)
    flat = D.reshape(-1)
    inf = torch.full((), torch.inf, device=D.device)
    for t in range(K):
        u = order[:, t]
        a, b = walk[:, :-1], walk[:, 1:]  # the gaps (a_q, b_q), q = 0 .. L - 2
        grow = (flat[a * n + u[:, None]] + flat[u[:, None] * n + b]) - flat[a * n + b]
        grow = torch.where(pos[:, :-1] < 1 + t, grow, inf)  # a walk of 2 + t nodes has 1 + t gaps
        q = grow.argmin(1, keepdim=True)  # first of the cheapest
        shifted = torch.gather(walk, 1, prev)
        ins = torch.where(pos <= q, walk, torch.where(pos == q + 1, u[:, None], shifted))
        walk = torch.where((t < k)[:, None], ins, walk)
    return walk


#: Walk heuristics of the ``tour`` features, by name (:func:`local_search_tours`).
WALKS = {"nearest": (_nearest_walk,), "multistart": (_nearest_walk, _reverse_walk, _insertion_walk)}
#: The walk heuristic of new models; models saved without a ``walk`` read ``"nearest"``.
DEFAULT_WALK = "multistart"


def walk_starts(walk: str) -> tuple:
    """The start-walk builders of the heuristic ``walk`` (:data:`WALKS`); an unknown name
    raises :class:`~mustpass.errors.ModelError` (a ``ValueError``) naming the known ones."""
    if walk not in WALKS:
        raise ModelError(f"unknown walk heuristic {walk!r}; known: {', '.join(WALKS)}")
    return WALKS[walk]


def _improve(D: torch.Tensor, walk: torch.Tensor, passes: int) -> torch.Tensor:
    """``(S,)``: the cost of each row of ``walk`` (``(S, L)``, ends fixed) after up to
    ``passes`` rounds of best-improvement local search (:func:`walk_moves`), all rows at once."""
    S, L = walk.shape
    n = D.shape[0]
    walk = walk.clone()
    flat = D.reshape(-1)
    cost = _walk_sum(flat[walk[:, :-1] * n + walk[:, 1:]])
    if L >= 4:
        P = walk_moves(L).to(D.device)
        steps = (P[:, :-1] * L + P[:, 1:]).reshape(-1)  # consecutive position pairs of every move
        active = torch.arange(S, device=D.device)
        for _ in range(passes):
            w = walk[active]
            Dw = flat[(w[:, :, None] * n + w[:, None, :]).reshape(len(active), -1)]  # (A, L*L) between positions
            c, i = _walk_sum(Dw.index_select(1, steps).view(len(active), len(P), L - 1)).min(-1)
            better = c < cost[active] - 1e-6
            if not bool(better.any()):
                break
            active, w = active[better], w[better]
            walk[active] = torch.gather(w, 1, P[i[better]])
            cost[active] = c[better]
    return cost


def local_search_tours(D: torch.Tensor, first: torch.Tensor, end: torch.Tensor, mand: torch.Tensor,
                       passes: int = LOCAL_SEARCH_PASSES, walk: str = DEFAULT_WALK) -> torch.Tensor:
    """``(S,)``: cost of a good walk from ``first`` through ``mand`` to ``end``, per row.

    Each start walk of ``WALKS[walk]`` orders the mandatory nodes (``first`` and
    ``end`` excluded): ``"nearest"`` the nearest-neighbour order from ``first``;
    ``"multistart"`` also the nearest-neighbour order built backwards from ``end``
    and farthest-first cheapest insertion. Each is improved by up to ``passes``
    rounds of best-improvement local search over every 2-opt reversal, or-opt move (a
    segment of 1 to 3 nodes moved elsewhere, either way round) and swap of two nodes,
    and a row's cost is the cheapest result. It is that of a real walk (an upper
    bound of the optimum); rows with fewer mandatory nodes are padded with ``end``,
    which costs nothing (``D[end, end] = 0``). Costs are recomputed along the whole
    sequence, so directed distances are right.

    One start can get stuck in a local optimum where another does not, and a walk
    that is too long from the right first step makes the rule pick a wrong one
    (the README's zero-shot tables compare the two heuristics).

    ``D``: ``(n, n)``; ``first``, ``end``: ``(S,)`` int64; ``mand``: ``(S, n)`` bool.
    """
    starts = walk_starts(walk)
    S, n = mand.shape
    rows = torch.arange(S, device=D.device)
    left = mand.clone()
    left[rows, first] = False
    left[rows, end] = False
    walks = torch.cat([f(D, first, end, left) for f in starts])
    return _improve(D, walks, passes).view(len(starts), S).min(0).values


def node_features(dist: torch.Tensor, start: torch.Tensor, end: torch.Tensor, mandatory: torch.Tensor,
                  neighbour: torch.Tensor, tour: bool = False, arc_weight: torch.Tensor | None = None,
                  walk: str = DEFAULT_WALK) -> torch.Tensor:
    """``(B, n, N_NODE_FEATURES)`` features of a batch of instances on one graph (module Notes).

    Parameters
    ----------
    dist:
        ``(n, n)`` shortest-path distances divided by the graph's scale
        (``ProbeGraph.dist / ProbeGraph.scale``; ``inf`` allowed).
    start, end:
        ``(B,)`` int64 node indices.
    mandatory:
        ``(B, n)`` bool, the remaining mandatory nodes; the start and the end are
        cleared here whatever the caller passes.
    neighbour:
        ``(B, n)`` bool, the out-neighbours of each start.
    tour:
        Add :data:`N_TOUR_FEATURES` columns: the cost ``T(u)`` of the nearest-neighbour
        walk from ``u`` through the remaining mandatory nodes to the end
        (:func:`nearest_neighbour_tours`), ``D[s, u] + T(u) - T(s)``, and on the
        start's out-neighbours ``v`` the cost ``T*(v)`` of the local-search walk
        (:func:`local_search_tours`) and its regret ``w(s, v) + T*(v) - min_v' (w(s, v')
        + T*(v'))``, zero for the walk heuristic's own first step (``CLIP`` on other
        nodes).
    arc_weight:
        ``(B, n)`` scaled ``w(s, u)`` (``inf`` off the out-neighbours); needed with ``tour``.
    walk:
        The local-search walk's start heuristics (:data:`WALKS`, :func:`local_search_tours`).

    Computed in torch on ``dist``'s device, ``O(k B n)`` (``O(k^2 B n)`` with ``tour``) for ``k`` the
    most remaining mandatory nodes of a row: only the mandatory columns of ``dist`` are read.
    """
    B, n = mandatory.shape
    D = dist.clamp(max=CLIP)
    rows = torch.arange(B, device=D.device)
    mand = mandatory.clone()
    mand[rows, start] = False
    mand[rows, end] = False
    Ds = D.index_select(0, start)  # (B, n): s -> u
    Dd = D.index_select(1, end).T  # (B, n): u -> d
    # u -> m over the remaining mandatory m other than u, on the K mandatory columns only
    idx, valid = _mandatory_columns(mand, least=2)
    nodes = torch.arange(n, device=D.device)
    other = valid[:, None, :] & (idx[:, None, :] != nodes[None, :, None])  # (B, n, K)
    K = idx.shape[1]
    Duk = D.index_select(1, idx.reshape(-1)).view(n, B, K).transpose(0, 1)  # (B, n, K): u -> idx[b, j]
    Dm = torch.where(other, Duk, torch.full((), torch.inf, device=D.device))
    cnt = other.sum(-1)
    near = Dm.topk(2, dim=-1, largest=False).values
    near = torch.where(torch.isfinite(near), near, Dd[..., None])
    finite = torch.where(other, Duk, torch.zeros((), device=D.device))
    mean = torch.where(cnt > 0, finite.sum(-1) / cnt.clamp(min=1), Dd)
    far = torch.where(cnt > 0, finite.amax(-1), Dd)
    # terminals of s: the remaining mandatory nodes by distance from s, then the end
    key = torch.where(mand, Ds, torch.full((), torch.inf, device=D.device))
    order = key.argsort(dim=1, stable=True)[:, :J_SLACK]
    have = torch.gather(mand, 1, order) if n else order.bool()
    term = torch.where(have, order, end[:, None])
    if term.shape[1] < J_SLACK:
        term = torch.cat([term, end[:, None].expand(B, J_SLACK - term.shape[1])], 1)
    term = torch.cat([end[:, None], term], 1)  # (B, 1 + J): d, t_1..t_J
    Dut = D.index_select(1, term.reshape(-1)).view(n, B, 1 + J_SLACK).transpose(0, 1)  # (B, n, 1 + J): u -> t
    Dst = torch.gather(Ds, 1, term)  # (B, 1 + J)
    slack = (Ds[..., None] + Dut - Dst[:, None, :]).clamp(0, CLIP)
    k = mand.sum(1, keepdim=True).float()
    flags = torch.zeros(B, n, 4, device=D.device)
    flags[rows, start, 0] = 1.0
    flags[rows, end, 1] = 1.0
    flags[..., 2] = mand.float()
    flags[..., 3] = neighbour.float()
    cols = [flags, Ds[..., None], Dd[..., None], near, mean[..., None], far[..., None], slack,
            torch.log1p(k).expand(B, n)[..., None]]
    if tour:
        if arc_weight is None:
            raise ValueError("node_features(tour=True) needs arc_weight")
        T = nearest_neighbour_tours(D, end, mand)
        cols += [T[..., None], (Ds + T - torch.gather(T, 1, start[:, None]))[..., None]]
        b, v = neighbour.nonzero(as_tuple=True)
        ls = torch.full((B, n), torch.inf, device=D.device)
        ls[b, v] = local_search_tours(D, v, end[b], mand[b], walk=walk)
        total = arc_weight + ls
        regret = total - total.min(1, keepdim=True).values
        cols += [torch.where(neighbour, ls, CLIP)[..., None], torch.where(neighbour, regret, CLIP)[..., None]]
    return torch.cat(cols, -1).clamp(-CLIP, CLIP).float()


def instance_tensors(insts: Iterable[Instance]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(start (B,), end (B,), mandatory (B, n) bool)`` of instances on one compiled graph."""
    insts = list(insts)
    n = insts[0].graph.n if insts else 0
    mand = np.zeros((len(insts), n), dtype=bool)
    for i, inst in enumerate(insts):
        mand[i, list(inst.mandatory)] = True
    return (np.array([i.start for i in insts], dtype=np.int64), np.array([i.end for i in insts], dtype=np.int64),
            mand)
