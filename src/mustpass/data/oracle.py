"""The exact next-node oracle: optimal first steps from one backward Held–Karp DP.

The learned probe predicts the next node of an optimal walk. Optimal walks are often
not unique, so the right target is the *set* of optimal next nodes. This module
computes it exactly, without a solver: one dynamic programme per ``(d, M)`` gives the
optimal cost to go from *any* node with *any* subset of ``M`` still to visit, and a
neighbour ``v`` of ``s`` is an optimal next node iff
``w(s, v) + OPT(v, d, M \\ {v}) = OPT(s, d, M)``.

>>> import networkx as nx
>>> G = nx.Graph()
>>> G.add_weighted_edges_from([("s", "a", 1), ("a", "d", 1), ("s", "b", 1), ("b", "d", 1), ("s", "d", 5)])
>>> optimal_next(G, "s", "d", [])
['a', 'b']
>>> optimal_next(G, "s", "d", ["b"])
['b']
>>> [(x.start, x.mandatory, x.target, x.optimal) for x in lemma_samples(G, "s", "d", ["a"])]
[('s', ('a',), 'a', ('a',)), ('a', (), 'd', ('d',))]

Conventions
-----------
* A walk is at a node, so ``start`` counts as visited: ``start in M`` changes
  nothing. The walk ends at ``d``, so ``d in M`` is visited at the end and changes
  no cost either (it stays in the sample's ``mandatory`` column, as in
  :func:`mustpass.data.lemma_split`, until the walk first reaches ``d``).
* *Walk already done*: ``start == end`` and every mandatory node visited (``M`` a
  subset of ``{start}``). The cost to go is 0 and no step is needed, so the optimal
  next set is **empty** and such a state yields no sample (as the walk ``[d]`` gives
  none in Lemma 1). ``start != end`` with nothing left to visit is an ordinary state:
  the optimal next nodes are the first steps of the shortest paths to ``d``, and the
  sample whose next node is ``d`` itself is the last sample of a walk.
* An infeasible state (some node of ``M`` or ``d`` unreachable) has an infinite cost
  to go and an empty optimal set; :meth:`CostToGo.value` tells it from "done".
* Costs are compared with a relative tolerance of ``1e-9`` (``RTOL``).

Notes
-----
*The recurrence.* Let ``T = M \\ {d}`` (``k`` terminals, indexed by bits) and, for a
subset ``S`` of ``T`` and a terminal ``j in S``, ``G[S, j] = OPT(t_j, d, S \\ {j})``,
the cheapest walk that *first reaches* ``t_j`` among ``S`` and then finishes. With
``V(u, S) = OPT(u, d, S \\ {u})`` for any node ``u`` (the revisits-allowed optimum is a
Hamiltonian path over the metric closure, :mod:`mustpass.closure`)::

    V(u, {})  = dist(u, d)
    V(u, S)   = min_{j in S} dist(u, t_j) + G[S, j]
    G[S, j]   = V(t_j, S \\ {j})

``V`` needs no case for ``u in S``: the term ``j = u`` costs ``0 + V(u, S \\ {u})`` and
any other term describes a valid walk, so is no cheaper. The table ``G`` is filled by
increasing ``|S|`` (each layer one batch of numpy operations), ``O(2^k k^2)`` time and
``O(2^k k)`` memory: a fraction of a millisecond for ``k = 10``. One DP serves every
state of the instance's Lemma 1 walk, and every neighbour's cost to go.

*Distances* come from ``scipy.sparse.csgraph.dijkstra`` on the *reversed* graph out
of each terminal and ``d`` (``dist(u, t)`` for every ``u`` at once); its predecessor
tree gives the first hop of a shortest path ``u -> t`` for the oracle's own walks.
They are cached per :class:`Oracle`, so bulk work on one graph runs each Dijkstra
once.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import Any, Callable, Hashable, Iterable, Iterator, Sequence

import networkx as nx
import numpy as np
from scipy.sparse.csgraph import dijkstra

from mustpass.errors import DatasetError, UnknownNodeError
from mustpass.graph import CompiledGraph, compile_graph

__all__ = [
    "RTOL",
    "MAX_TERMINALS",
    "Oracle",
    "CostToGo",
    "OracleSample",
    "RankFn",
    "cost_to_go",
    "optimal_next",
    "lemma_samples",
    "draw_instances",
    "fresh_instances",
    "score_ordering",
    "rule_nearest_mandatory",
    "rule_towards_end",
    "instance_key",
]

#: Relative tolerance of cost comparisons (an absolute ``1e-12`` is added for zero costs).
RTOL = 1e-9
_ATOL = 1e-12
#: Largest ``|M \\ {d}|`` the DP accepts (``2^16 * 16`` table entries).
MAX_TERMINALS = 16

InstanceKey = tuple[str, str, frozenset[str]]


def instance_key(start: Hashable, end: Hashable, mandatory: Iterable[Hashable]) -> InstanceKey:
    """The key of an instance, as :attr:`mustpass.data.Sample.key`: string ids, ``M`` as a set."""
    return str(start), str(end), frozenset(str(m) for m in mandatory)


def _close(a: np.ndarray | float, b: float) -> np.ndarray | bool:
    return np.abs(np.asarray(a) - b) <= RTOL * abs(b) + _ATOL


# --------------------------------------------------------------------------------------
# the engine
# --------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class CostToGo:
    """``OPT(u, d, S)`` for every node ``u`` and every subset ``S`` of ``M \\ {d}``.

    Attributes
    ----------
    end:
        Graph index of ``d``.
    terminals:
        Graph indices of ``M \\ {d}``, increasing; bit ``j`` of a subset mask is
        ``terminals[j]``.
    to_terminal:
        ``(k, n)``: ``to_terminal[j, u] = dist(u, terminals[j])``.
    to_end:
        ``(n,)``: ``dist(u, d)``.
    table:
        ``(2^k, k)``: ``table[S, j] = OPT(terminals[j], d, S \\ {j})`` for ``j in S``,
        ``inf`` otherwise (``G`` of the module notes).
    """

    end: int
    terminals: np.ndarray
    to_terminal: np.ndarray
    to_end: np.ndarray
    table: np.ndarray
    bit: np.ndarray = field(repr=False)

    @property
    def k(self) -> int:
        """Number of terminals (mandatory nodes other than ``d``)."""
        return int(self.terminals.size)

    def mask(self, nodes: Iterable[int]) -> int:
        """The subset mask of the terminals among graph indices ``nodes`` (others ignored)."""
        m = 0
        for v in nodes:
            j = int(self.bit[int(v)])
            if j >= 0:
                m |= 1 << j
        return m

    def values(self, nodes: np.ndarray | Sequence[int], mask: int) -> np.ndarray:
        """``OPT(u, d, S \\ {u})`` for each graph index ``u`` of ``nodes``, ``S`` = ``mask``."""
        us = np.asarray(nodes, dtype=np.int64)
        if mask == 0:
            return self.to_end[us]
        return (self.to_terminal[:, us] + self.table[mask][:, None]).min(axis=0)

    def value(self, node: int, mask: int) -> float:
        """``OPT(node, d, S \\ {node})``: ``inf`` when infeasible, ``0`` when done."""
        if mask == 0:
            return float(self.to_end[node])
        return float((self.to_terminal[:, node] + self.table[mask]).min())

    def best_terminal(self, node: int, mask: int) -> int:
        """Bit of the terminal an optimal walk from ``node`` reaches first (lowest on ties)."""
        return int(np.argmin(self.to_terminal[:, node] + self.table[mask]))

    def successor_values(self, nodes: np.ndarray, mask: int) -> np.ndarray:
        """``OPT(v, d, S \\ {v})`` for each ``v`` of ``nodes``: the cost to go after stepping to ``v``."""
        if mask == 0:
            return self.to_end[nodes]
        b = self.bit[nodes]
        left = np.where(b >= 0, mask & ~(np.int64(1) << np.maximum(b, 0)), mask)
        vals = (self.to_terminal[:, nodes].T + self.table[left]).min(axis=1)
        return np.where(left == 0, self.to_end[nodes], vals)


@functools.lru_cache(maxsize=None)
def _layers(k: int) -> tuple[tuple[np.ndarray, np.ndarray], ...]:
    """Per popcount ``1 .. k``: the subset masks and, per mask and bit ``j``, the flat index of
    ``value[S \\ {j}, j]`` in a ``(2^k + 1, k)`` array whose last row is a row of ``inf``
    (where ``j`` is not in ``S``)."""
    masks = np.arange(1 << k, dtype=np.int64)
    pc = np.zeros(masks.size, dtype=np.int64)
    for j in range(k):
        pc += (masks >> j) & 1
    order = np.argsort(pc, kind="stable")
    bounds = np.searchsorted(pc[order], np.arange(k + 2))
    bits = np.int64(1) << np.arange(k, dtype=np.int64)
    cols = np.arange(k, dtype=np.int64)
    out = []
    for p in range(1, k + 1):
        layer = order[bounds[p]:bounds[p + 1]]
        has = (layer[:, None] & bits) != 0
        prev = np.where(has, layer[:, None] ^ bits, 1 << k)
        out.append((layer, prev * k + cols))
    return tuple(out)


def _held_karp(to_terminal: np.ndarray, to_end: np.ndarray, terminals: np.ndarray) -> np.ndarray:
    """The table ``G`` of the module notes, by popcount layers (three numpy operations each)."""
    k = terminals.size
    table = np.full((1 << k, k), math.inf)
    if k == 0:
        return table
    dtt = to_terminal[:, terminals].T  # dtt[i, j] = dist(t_i, t_j)
    value = np.full(((1 << k) + 1, k), math.inf)  # value[S, i] = V(t_i, S); last row: inf
    value[0] = to_end[terminals]
    flat = value.reshape(-1)
    for layer, prev in _layers(k):
        g = flat[prev]
        table[layer] = g
        value[layer] = (dtt[None, :, :] + g[:, None, :]).min(axis=2)
    return table


class Oracle:
    """Exact optimal next nodes on one graph; caches shortest-path trees into targets.

    Parameters
    ----------
    G:
        A networkx graph (directed or not) or a :class:`~mustpass.CompiledGraph`.
    weight:
        Edge attribute of the weights (``None``: unit weights).

    The module-level functions (:func:`cost_to_go`, :func:`optimal_next`,
    :func:`lemma_samples`) accept an ``Oracle`` in place of the graph, which is the
    fast way to ask many questions of one graph.
    """

    def __init__(self, G: nx.Graph | CompiledGraph | Oracle, weight: str | None = "weight") -> None:
        cg = G.graph if isinstance(G, Oracle) else compile_graph(G, weight)
        self.graph: CompiledGraph = cg
        self.names: tuple[str, ...] = tuple(str(v) for v in cg.nodes)
        self.name_index: dict[str, int] = {s: i for i, s in enumerate(self.names)}
        self._rev = cg.reverse_csr
        self._to: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        csr = cg.csr
        self._nbrs = [csr.indices[csr.indptr[u]:csr.indptr[u + 1]].astype(np.int64) for u in range(cg.n)]
        self._wts = [np.asarray(csr.data[csr.indptr[u]:csr.indptr[u + 1]], dtype=float) for u in range(cg.n)]

    # ---- node ids ------------------------------------------------------------------

    def index(self, node: Hashable, role: str = "node") -> int:
        """Graph index of a node id (its own id, or its string form as in datasets)."""
        i = self.graph.index.get(node) if isinstance(node, Hashable) else None
        if i is None:
            i = self.name_index.get(str(node))
        if i is None:
            raise UnknownNodeError(f"{role} {node!r} is not in the graph")
        return i

    def neighbours(self, u: int) -> tuple[np.ndarray, np.ndarray]:
        """Out-neighbours of graph index ``u`` (increasing) and the arc weights."""
        return self._nbrs[u], self._wts[u]

    # ---- shortest paths into a target ----------------------------------------------

    def distances_to(self, targets: Iterable[int]) -> None:
        """Run (and cache) Dijkstra into every graph index of ``targets`` not yet seen."""
        todo = sorted({int(t) for t in targets} - self._to.keys())
        if not todo:
            return
        dist, pred = dijkstra(self._rev, directed=True, indices=todo, return_predecessors=True)
        for r, t in enumerate(todo):
            self._to[t] = (np.asarray(dist[r]), np.asarray(pred[r]))

    def dist_to(self, target: int) -> np.ndarray:
        """``(n,)`` shortest distances from every node into graph index ``target``."""
        self.distances_to([target])
        return self._to[target][0]

    # ---- the DP --------------------------------------------------------------------

    def cost_to_go(self, end: int, mandatory: Iterable[int]) -> CostToGo:
        """The DP for end ``end`` and mandatory graph indices ``mandatory`` (see :class:`CostToGo`)."""
        terms = np.array(sorted({int(m) for m in mandatory} - {int(end)}), dtype=np.int64)
        if terms.size > MAX_TERMINALS:
            raise DatasetError(f"the oracle's DP accepts at most {MAX_TERMINALS} mandatory nodes, "
                               f"got {terms.size}")
        self.distances_to([end, *terms.tolist()])
        n = self.graph.n
        to_t = np.stack([self._to[int(t)][0] for t in terms]) if terms.size else np.zeros((0, n))
        to_e = self._to[int(end)][0]
        bit = np.full(n, -1, dtype=np.int64)
        bit[terms] = np.arange(terms.size)
        return CostToGo(int(end), terms, to_t, to_e, _held_karp(to_t, to_e, terms), bit)

    def optimal_set(self, ctg: CostToGo, u: int, mask: int) -> tuple[np.ndarray, float]:
        """Optimal next graph indices from ``u`` with terminal subset ``mask`` left, and ``V(u)``.

        Empty when the walk is done (``u == d``, ``mask == 0``) or infeasible.
        """
        here = ctg.value(u, mask)
        nbrs, w = self._nbrs[u], self._wts[u]
        if (u == ctg.end and mask == 0) or not math.isfinite(here) or nbrs.size == 0:
            return nbrs[:0], here
        return nbrs[_close(w + ctg.successor_values(nbrs, mask), here)], here

    def walk(self, start: int, end: int, mandatory: Sequence[int], path: Sequence[int] | None = None, *,
             need: Callable[[int, list[int]], bool] | None = None,
             ) -> Iterator[tuple[int, list[int], int, np.ndarray | None, float]]:
        """Lemma 1 states of one optimal walk, by graph index, from one DP.

        Yields ``(u, remaining, target, optimal, cost_to_go)`` per position ``i`` of the
        walk: ``u = walk[i]``, ``remaining`` the nodes of ``mandatory`` (in their order)
        not among ``walk[0..i]``, ``target = walk[i+1]``, ``optimal`` the optimal next
        set (increasing indices; ``target`` is in it). ``path`` fixes the walk (a
        stored label); each step must be optimal, else :class:`DatasetError`. Without
        it the oracle walks: it heads for the terminal an optimal walk reaches first
        (lowest bit on ties) along the shortest-path tree into it, and re-decides on
        arrival (committing to a leg keeps zero-weight ties from looping; every step
        of a shortest path to that terminal is optimal). ``need(u, remaining)``, when
        given, says whether to compute the optimal set (``None`` is yielded instead,
        and ``nan`` for the cost on oracle walks): bulk builders skip it for samples
        they will drop.
        """
        ctg = self.cost_to_go(end, mandatory)
        remaining = list(dict.fromkeys(int(m) for m in mandatory))
        mask = (1 << ctg.k) - 1
        u, i, goal = int(start), 0, -1
        hops = np.zeros(0, dtype=np.int64)
        while True:
            if u in remaining:
                remaining = [m for m in remaining if m != u]
                if ctg.bit[u] >= 0:
                    mask &= ~(1 << int(ctg.bit[u]))
            if path is not None:
                if i == len(path) - 1:
                    if u != end or mask:
                        raise DatasetError("path does not end at the end node with every mandatory node visited")
                    return
                target = int(path[i + 1])
            else:
                if u == end and mask == 0:
                    return
                if goal < 0 or goal == u:
                    goal = end if mask == 0 else int(ctg.terminals[ctg.best_terminal(u, mask)])
                    hops = self._to[goal][1]  # predecessors into goal: next hops out of u
                target = int(hops[u])
            # a feasible root keeps every state of an optimal walk feasible: check it once
            if i == 0 and not math.isfinite(ctg.value(u, mask)):
                raise DatasetError(f"no walk from {self.names[u]} to {self.names[end]} through the "
                                   "mandatory nodes")
            if need is None or need(u, remaining):
                opt, here = self.optimal_set(ctg, u, mask)
                ok = target in set(opt.tolist())
            elif path is None:  # a step of a shortest path to the chosen terminal: optimal (see above)
                opt, here, ok = None, math.nan, True
            else:
                opt, here = None, ctg.value(u, mask)
                ok = bool(_close(self._step(u, target) + ctg.successor_values(np.array([target]), mask)[0], here))
            if not ok:
                raise DatasetError(f"step {i} of the walk, {self.names[u]} -> {self.names[target]}, is not "
                                   "optimal (optimal next: "
                                   f"{[self.names[v] for v in self.optimal_set(ctg, u, mask)[0].tolist()]})")
            yield u, remaining, target, opt, here
            u, i = target, i + 1

    def _step(self, u: int, v: int) -> float:
        hit = np.flatnonzero(self._nbrs[u] == v)
        return float(self._wts[u][hit[0]]) if hit.size else math.inf


def _oracle(G: nx.Graph | CompiledGraph | Oracle) -> Oracle:
    return G if isinstance(G, Oracle) else Oracle(G)


# --------------------------------------------------------------------------------------
# public functions
# --------------------------------------------------------------------------------------


def cost_to_go(G: nx.Graph | CompiledGraph | Oracle, end: Hashable, mandatory: Iterable[Hashable]) -> CostToGo:
    """The backward Held–Karp DP of ``(d, M)``: optimal cost to go from any node, any subset.

    ``ctg.value(u, ctg.mask(S))`` is ``OPT(u, d, S \\ {u})`` for graph index ``u`` and
    node indices ``S``. Node ids are the graph's (or their string forms).

    >>> import networkx as nx
    >>> G = nx.path_graph(["a", "b", "c"])
    >>> nx.set_edge_attributes(G, 2, "weight")
    >>> ctg = cost_to_go(G, "a", ["c"])
    >>> ctg.value(1, ctg.mask([2])), ctg.value(1, 0)
    (6.0, 2.0)
    """
    o = _oracle(G)
    return o.cost_to_go(o.index(end, "end node"), [o.index(m, "mandatory node") for m in mandatory])


def optimal_next(G: nx.Graph | CompiledGraph | Oracle, start: Hashable, end: Hashable,
                 mandatory: Iterable[Hashable] = ()) -> list[Hashable]:
    """Every (out-)neighbour ``v`` of ``start`` with ``w(s, v) + OPT(v, d, M \\ {v}) = OPT(s, d, M)``.

    In the graph's node order, as the graph's node ids. Empty when the walk is
    already done (``start == end`` and ``M`` within ``{start}``) or infeasible; see
    the module's conventions.
    """
    o = _oracle(G)
    s, d = o.index(start, "start node"), o.index(end, "end node")
    ctg = o.cost_to_go(d, [o.index(m, "mandatory node") for m in mandatory])
    opt, _ = o.optimal_set(ctg, s, ctg.mask(set(ctg.terminals.tolist()) - {s}))
    return [o.graph.nodes[v] for v in opt.tolist()]


@dataclass(frozen=True)
class OracleSample:
    """One state of an optimal walk with its exact targets (string node ids).

    ``mandatory`` is what remains to visit, ``target`` the walk's next node,
    ``optimal`` every optimal next node (graph order; ``target`` among them),
    ``depth`` the position in the root's walk and ``cost`` the optimal cost to go.
    """

    start: str
    end: str
    mandatory: tuple[str, ...]
    target: str
    optimal: tuple[str, ...]
    depth: int = 0
    cost: float = math.nan

    @property
    def key(self) -> InstanceKey:
        """The instance, ignoring the order of ``mandatory`` (as :attr:`Sample.key`)."""
        return self.start, self.end, frozenset(self.mandatory)

    @property
    def cardinality(self) -> int:
        """Mandatory nodes other than the start and the end."""
        return len(set(self.mandatory) - {self.start, self.end})


def lemma_samples(G: nx.Graph | CompiledGraph | Oracle, start: Hashable, end: Hashable,
                  mandatory: Iterable[Hashable] = (), *,
                  path: Sequence[Hashable] | None = None) -> Iterator[OracleSample]:
    """The Lemma 1 samples of one optimal walk of ``(s, d, M)``, all from one DP.

    Sample ``i`` is the state at position ``i`` of the walk, as in
    :func:`mustpass.data.lemma_split` (the start and everything before it visited),
    with its target (the walk's next node) and its optimal next set. ``path`` gives
    the walk (for instance a stored label; checked optimal step by step); without it
    the oracle walks (:meth:`Oracle.walk`). A walk already done gives no sample.
    """
    o = _oracle(G)
    M = [o.index(m, "mandatory node") for m in mandatory]
    idx = None if path is None else [o.index(v, "path node") for v in path]
    s, d = o.index(start, "start node"), o.index(end, "end node")
    if idx is not None and (not idx or idx[0] != s or idx[-1] != d):
        raise DatasetError(f"path does not run from {start!r} to {end!r}")
    nm = o.names
    for depth, (u, rem, t, opt, cost) in enumerate(o.walk(s, d, M, idx)):
        yield OracleSample(nm[u], nm[d], tuple(nm[m] for m in rem), nm[t],
                           tuple(nm[v] for v in opt.tolist()), depth, cost)


# --------------------------------------------------------------------------------------
# fresh instances
# --------------------------------------------------------------------------------------


def _pairs(o: Oracle, pairs: str) -> list[tuple[int, int]]:
    from mustpass.data.generate import kept_pairs

    if pairs not in ("longest", "all"):
        raise DatasetError(f"pairs must be 'longest' (the paper's 10 %) or 'all', got {pairs!r}")
    G = o.graph.source if o.graph.source is not None else o.graph
    kept = kept_pairs(G, 0.9 if pairs == "longest" else 0.0)
    return [(o.index(s), o.index(d)) for s, d, _ in kept]


def _k_range(k_range: tuple[int, int]) -> tuple[int, int]:
    try:
        lo, hi = (int(x) for x in k_range)
    except (TypeError, ValueError):
        raise DatasetError(f"k_range must be two integers (low, high), got {k_range!r}") from None
    if not 0 <= lo <= hi:
        raise DatasetError(f"k_range must satisfy 0 <= low <= high, got {k_range!r}")
    return lo, hi


def draw_instances(G: nx.Graph | CompiledGraph | Oracle, *, pairs: str = "longest",
                   k_range: tuple[int, int] = (1, 10),
                   seed: int = 0) -> Iterator[tuple[int, int, tuple[int, ...]]]:
    """A seeded stream of distinct instances ``(s, d, M)`` by graph index.

    Each draw: a pair uniformly among ``pairs`` (``"longest"``: the 10 % of ordered
    pairs with the longest shortest paths, :func:`~mustpass.data.kept_pairs` at
    decimation 0.9; ``"all"``: every reachable ordered pair), ``|M|`` uniformly in
    ``k_range`` (inclusive), ``M`` uniformly among the ``|M|``-subsets of the nodes
    on some ``s -> d`` walk other than ``s`` and ``d`` (``V \\ {s, d}`` on a connected
    graph), increasing. Repeats are drawn again; the stream ends only when the
    instance space is (nearly) exhausted. It is the stream of
    :func:`mustpass.data.sample_instances` for the same settings and seed.
    """
    from mustpass.data.generate import _uniform_draws

    o = _oracle(G)
    lo, hi = _k_range(k_range)
    ps = _pairs(o, pairs)
    if not ps:
        raise DatasetError("the graph has no reachable pair (s, d)")

    def candidates(s: int, d: int) -> np.ndarray:
        ok = np.isfinite(o.dist_to(d)) & np.isfinite(np.atleast_2d(dijkstra(o.graph.csr, indices=[s]))[0])
        ok[[s, d]] = False
        return np.flatnonzero(ok)

    return _uniform_draws(ps, range(lo, hi + 1), candidates, np.random.default_rng(seed))


def fresh_instances(G: nx.Graph | CompiledGraph | Oracle, n: int, pairs: str = "longest",
                    k_range: tuple[int, int] = (1, 10), seed: int = 0,
                    exclude: set[InstanceKey] | frozenset[InstanceKey] | None = None, *,
                    children: bool = False) -> list[OracleSample]:
    """``n`` instances drawn independently of any dataset, with their optimal next sets.

    Drawn by :func:`draw_instances` (``pairs``, ``k_range``, ``seed``); a draw whose key
    (:func:`instance_key`) is in ``exclude`` is skipped. With ``children=True`` a draw
    is also skipped when a Lemma 1 child of its oracle walk is in ``exclude``. Fewer
    than ``n`` come back only when the instance space runs out.

    Notes
    -----
    The default checks the root alone, which is what is scored: against a dataset of
    thousands of roots, the last child ``(x, d, {})`` of nearly every fresh walk is
    already a training sample, so ``children=True`` leaves little to draw. Because
    draws are seeded and skipping does not change the stream, a dataset built with
    these instances held out (``build_dataset(..., holdout=...)``) gives back the
    very same instances here with ``exclude`` = its keys.
    """
    o = _oracle(G)
    exclude = exclude or set()
    out: list[OracleSample] = []
    if n <= 0:
        return out
    nm = o.names
    for s, d, M in draw_instances(o, pairs=pairs, k_range=k_range, seed=seed):
        key = (nm[s], nm[d], frozenset(nm[m] for m in M))
        if key in exclude:
            continue
        walk = o.walk(s, d, M)
        u, rem, t, opt, cost = next(walk)
        if children and any((nm[x], nm[d], frozenset(nm[m] for m in r)) in exclude for x, r, *_ in walk):
            continue
        out.append(OracleSample(nm[s], nm[d], tuple(nm[m] for m in M), nm[t],
                                tuple(nm[v] for v in opt.tolist()), 0, cost))
        if len(out) >= n:
            break
    return out


# --------------------------------------------------------------------------------------
# scoring orderings
# --------------------------------------------------------------------------------------

#: A value ordering of the start's neighbours, best first, for one instance.
RankFn = Callable[[OracleSample], Sequence[str]]


def score_ordering(rank_fn: RankFn, instances: Sequence[OracleSample]) -> dict[str, Any]:
    """Score a ranking of the start's neighbours against the optimal next sets.

    Returns ``{"count", "top1", "top3", "label", "chance", "top1_by_cardinality"}``:
    ``top1`` is the share of instances whose first-ranked node is optimal, ``top3``
    whose first three hold an optimal node, ``label`` whose first equals the stored
    ``target`` (the paper's single-label accuracy), ``chance`` the top-1 a uniformly
    random order of the same ranked nodes would have on average (with 2 to 4
    neighbours, ``top3`` is close to 1 for any order), and ``top1_by_cardinality``
    maps ``|M|`` (as a string) to ``{"count", "top1"}``. Shares are ``nan`` on no
    instance.
    """
    n = top1 = top3 = label = 0
    chance = 0.0
    by_k: dict[int, list[int]] = {}
    for inst in instances:
        ranked = [str(v) for v in rank_fn(inst)]
        opt = set(inst.optimal)
        hit = bool(ranked) and ranked[0] in opt
        chance += len(opt.intersection(ranked)) / len(ranked) if ranked else 0.0
        n += 1
        top1 += hit
        top3 += any(v in opt for v in ranked[:3])
        label += bool(ranked) and ranked[0] == inst.target
        acc = by_k.setdefault(inst.cardinality, [0, 0])
        acc[0] += 1
        acc[1] += hit
    share = (lambda x: x / n) if n else (lambda x: math.nan)
    return {
        "count": n,
        "top1": share(top1),
        "top3": share(top3),
        "label": share(label),
        "chance": share(chance),
        "top1_by_cardinality": {str(k): {"count": c, "top1": h / c} for k, (c, h) in sorted(by_k.items())},
    }


def _rank_towards(o: Oracle, u: int, goal: int) -> list[str]:
    nbrs, w = o.neighbours(u)
    cost = w + o.dist_to(goal)[nbrs]
    order = np.lexsort((nbrs, cost))
    return [o.names[int(nbrs[i])] for i in order]


def rule_towards_end(G: nx.Graph | CompiledGraph | Oracle) -> RankFn:
    """The paper's Dijkstra probe as a ranking: first step of a shortest path to ``d`` first.

    Neighbours ``v`` are ranked by ``w(s, v) + dist(v, d)``, ties by graph order.
    """
    o = _oracle(G)

    def rank(inst: OracleSample) -> list[str]:
        return _rank_towards(o, o.index(inst.start), o.index(inst.end))

    return rank


def rule_nearest_mandatory(G: nx.Graph | CompiledGraph | Oracle) -> RankFn:
    """Head for the nearest remaining mandatory node (``d`` when none is left).

    The goal is the mandatory node other than ``s`` and ``d`` closest to ``s`` (ties
    by graph order); neighbours are ranked by ``w(s, v) + dist(v, goal)``, so the
    first is the first step of a shortest path to it.
    """
    o = _oracle(G)

    def rank(inst: OracleSample) -> list[str]:
        s, d = o.index(inst.start), o.index(inst.end)
        rest = sorted({o.index(m) for m in inst.mandatory} - {s, d})
        goal = d
        if rest:
            o.distances_to(rest)
            dist = np.array([o.dist_to(m)[s] for m in rest])
            goal = rest[int(np.argmin(dist))]
        return _rank_towards(o, s, goal)

    return rank

