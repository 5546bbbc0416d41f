"""Compiled graphs: the array form every solver works on, and a graph's identity.

A networkx graph is convenient to build and to read from files, but shortest-path
work wants compressed sparse rows. :func:`compile_graph` validates the weights once
(negative, NaN, infinite or missing weights are refused, naming the edge), collapses
parallel edges to the cheapest, drops self-loops and keeps the node order so that
results can be mapped back to the caller's node ids.

Compile once and solve many times when replanning on the same terrain::

    >>> import networkx as nx, mustpass
    >>> G = nx.path_graph(4)
    >>> nx.set_edge_attributes(G, 1, "weight")
    >>> cg = mustpass.compile_graph(G)
    >>> mustpass.solve(cg, 0, 3, [2]).cost
    3.0

:func:`graph_hash` names a graph by its content (structure and weights), so that a
dataset, a scenario card or a trained model can say which graph it belongs to.
"""

from __future__ import annotations

import hashlib
import json
import math
import numbers
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any, Hashable, Sequence

import networkx as nx
import numpy as np
import scipy.sparse as sp

from mustpass.errors import GraphError, UnknownNodeError, WeightError

__all__ = ["CompiledGraph", "compile_graph", "induced_subgraph", "graph_hash"]

_HASH_VERSION = "mustpass-graph-hash/1"


@dataclass(frozen=True, eq=False)
class CompiledGraph:
    """A validated graph as arrays.

    Attributes
    ----------
    nodes:
        Node ids in index order.
    index:
        Node id -> row index.
    directed:
        Whether arcs are one-way.
    csr:
        ``(n, n)`` sparse matrix of the cheapest arc weight ``u -> v``; undirected
        graphs store both directions. Explicit zeros are zero-weight edges.
    weight:
        The edge attribute the weights came from (``None``: unit weights).
    source:
        The networkx graph it was compiled from, when there was one (used for
        coordinates, plotting and independent validation).

    Notes
    -----
    A compiled graph is a **snapshot**: solving on it answers for the weights as
    they were when it was compiled. :func:`mustpass.solve` re-checks every walk on
    :attr:`source` too, and refuses (:class:`~mustpass.errors.GraphError`) when the
    walk costs there differs from the snapshot (the source was changed after
    compiling): compile again after changing a graph, or use a planner that tracks
    the changes.
    """

    nodes: tuple[Hashable, ...]
    index: dict[Hashable, int]
    directed: bool
    csr: sp.csr_array
    weight: str | None
    source: nx.Graph | None = field(default=None, repr=False)

    @cached_property
    def weight_sum(self) -> float:
        """Sum of every stored arc weight: no shortest path costs more."""
        return float(self.csr.data.sum())

    @cached_property
    def _arc_keys(self) -> np.ndarray:
        """``u * n + v`` of every stored arc, in CSR order (sorted: rows, then columns)."""
        rows = np.repeat(np.arange(self.n, dtype=np.int64), np.diff(self.csr.indptr))
        return rows * self.n + self.csr.indices.astype(np.int64)

    def walk_cost(self, walk: Sequence[int]) -> float:
        """Cost of a walk given by graph indices (``inf`` when a step is not an arc),
        in one vectorised lookup: :meth:`arc_weight` for every step."""
        idx = np.asarray(walk, dtype=np.int64)
        if idx.size < 2:
            return 0.0
        keys, want = self._arc_keys, idx[:-1] * self.n + idx[1:]
        pos = np.searchsorted(keys, want)
        hit = pos < keys.size
        hit[hit] = keys[pos[hit]] == want[hit]
        if not hit.all():
            return math.inf
        return float(self.csr.data[pos].sum())

    @property
    def n(self) -> int:
        """Number of nodes."""
        return len(self.nodes)

    @property
    def num_arcs(self) -> int:
        """Number of stored arcs (an undirected edge counts twice)."""
        return int(self.csr.nnz)

    def node_index(self, node: Hashable, role: str = "node") -> int:
        """Index of ``node``; raises :class:`UnknownNodeError` naming its ``role``."""
        try:
            return self.index[node]
        except (KeyError, TypeError):
            raise UnknownNodeError(f"{role} {node!r} is not in the graph") from None

    def arc_weight(self, u: int, v: int) -> float:
        """Weight of arc ``u -> v`` by index, ``inf`` when absent."""
        row = slice(self.csr.indptr[u], self.csr.indptr[u + 1])
        hits = np.nonzero(self.csr.indices[row] == v)[0]
        if hits.size == 0:
            return math.inf
        return float(self.csr.data[row][hits[0]])

    @property
    def reverse_csr(self) -> sp.csr_array:
        """The transposed matrix: arcs ``v -> u`` for every ``u -> v``."""
        if not self.directed:
            return self.csr
        return self.csr.T.tocsr()


def _edge_weight(data: dict[str, Any], weight: str | None, u: Any, v: Any) -> float:
    if weight is None:
        return 1.0
    if weight not in data:
        raise WeightError(f"edge ({u!r}, {v!r}) has no {weight!r} attribute")
    raw = data[weight]
    try:
        w = float(raw)
    except OverflowError:
        raise WeightError(f"edge ({u!r}, {v!r}) has {weight!r} beyond the float range "
                          f"({len(str(raw))} digits)") from None
    except (TypeError, ValueError):
        raise WeightError(f"edge ({u!r}, {v!r}) has non-numeric {weight!r} = {raw!r}") from None
    if math.isnan(w):
        raise WeightError(f"edge ({u!r}, {v!r}) has NaN {weight!r}")
    if math.isinf(w):
        raise WeightError(f"edge ({u!r}, {v!r}) has infinite {weight!r}")
    if w < 0:
        raise WeightError(f"edge ({u!r}, {v!r}) has negative {weight!r} = {raw!r}")
    return w


def compile_graph(G: nx.Graph | CompiledGraph, weight: str | None = "weight") -> CompiledGraph:
    """Validate ``G`` and return its :class:`CompiledGraph`.

    Parameters
    ----------
    G:
        A networkx ``Graph``, ``DiGraph``, ``MultiGraph`` or ``MultiDiGraph``
        (an already compiled graph is returned unchanged).
    weight:
        Edge attribute holding the non-negative finite weight; ``None`` for unit
        weights. Every edge must carry it.

    Raises
    ------
    GraphError
        ``G`` is not a graph or has no nodes.
    WeightError
        A weight is missing, non-numeric, negative, NaN or infinite.
    """
    if isinstance(G, CompiledGraph):
        return G
    if not isinstance(G, nx.Graph):
        raise GraphError(f"expected a networkx graph, got {type(G).__name__}")
    if G.number_of_nodes() == 0:
        raise GraphError("the graph has no nodes")
    nodes = tuple(G.nodes)
    index = {v: i for i, v in enumerate(nodes)}
    directed = G.is_directed()
    m = G.number_of_edges()
    rows = np.empty(m, dtype=np.int64)
    cols = np.empty(m, dtype=np.int64)
    vals = np.empty(m, dtype=np.float64)
    k = 0
    edges = G.edges(data=True)
    for u, v, data in edges:
        w = _edge_weight(data, weight, u, v)
        if u == v:
            continue
        rows[k], cols[k], vals[k] = index[u], index[v], w
        k += 1
    rows, cols, vals = rows[:k], cols[:k], vals[:k]
    if not directed:
        rows, cols = np.concatenate([rows, cols]), np.concatenate([cols, rows])
        vals = np.concatenate([vals, vals])
    csr = _min_csr(rows, cols, vals, len(nodes))
    with np.errstate(over="ignore"):
        total = float(csr.data.sum())
    if not math.isfinite(total):
        i = int(np.argmax(vals))
        raise WeightError(f"the edge weights sum beyond the float range (the largest, edge "
                          f"({nodes[rows[i]]!r}, {nodes[cols[i]]!r}), weighs {vals[i]:g}): "
                          "shortest-path sums would overflow; rescale the weights")
    return CompiledGraph(nodes, index, directed, csr, weight, G)


def _min_csr(rows: np.ndarray, cols: np.ndarray, vals: np.ndarray, n: int) -> sp.csr_array:
    """CSR matrix keeping the cheapest of duplicate ``(row, col)`` entries.

    scipy would *sum* duplicates, so they are removed first; explicit zeros are kept
    (scipy.sparse.csgraph reads an explicit zero as a zero-weight edge).
    """
    if rows.size:
        order = np.lexsort((vals, cols, rows))
        rows, cols, vals = rows[order], cols[order], vals[order]
        first = np.ones(rows.size, dtype=bool)
        first[1:] = (rows[1:] != rows[:-1]) | (cols[1:] != cols[:-1])
        rows, cols, vals = rows[first], cols[first], vals[first]
    indptr = np.zeros(n + 1, dtype=np.int64)
    np.add.at(indptr, rows + 1, 1)
    np.cumsum(indptr, out=indptr)
    return sp.csr_array((vals, cols.astype(np.int32), indptr.astype(np.int32)), shape=(n, n))


def induced_subgraph(G: nx.Graph, nodes: Any) -> nx.Graph:
    """A copy of the subgraph of ``G`` on ``nodes``, its nodes in ``G``'s order.

    ``G.subgraph(nodes).copy()`` lists the nodes in the order of ``nodes`` as a set when
    that is the smaller side, and a set of strings iterates in an order that changes
    with ``PYTHONHASHSEED``: the compiled node order, hence every instance drawn by
    node index, would change from one process to the next. This keeps ``G``'s order
    (node and edge data, and the graph's attributes, are copied).

    >>> G = nx.path_graph(["a", "b", "c", "d"])
    >>> list(induced_subgraph(G, {"d", "b", "c"}).nodes)
    ['b', 'c', 'd']
    """
    keep = set(nodes)
    H = G.__class__()
    H.graph.update(G.graph)
    H.add_nodes_from((v, G.nodes[v]) for v in G if v in keep)
    H.add_edges_from((u, v, d) for u, v, d in G.edges(data=True) if u in keep and v in keep)
    return H


def _canon_weight(w: Any) -> Any:
    if w is None:
        return None
    if isinstance(w, bool):
        return int(w)
    if isinstance(w, numbers.Integral):
        return int(w)
    if isinstance(w, numbers.Real):
        f = float(w)
        if not math.isfinite(f):
            return repr(f)
        if f.is_integer() and abs(f) < 2**53:
            return int(f)
        return f
    return repr(w)


def graph_hash(G: nx.Graph, weight: str | None = "weight") -> str:
    """A stable SHA-256 hex digest of the structure of ``G``.

    It covers the sorted node ids (as strings), the sorted edges with their
    ``weight`` attribute (``None`` when missing; ``weight=None`` hashes the bare
    structure), directedness and multigraph-ness; not the insertion order, not other
    attributes (coordinates, labels, graph attributes). An integral float weight
    hashes as the integer (``3.0`` as ``3``). Undirected edges are hashed as sorted
    pairs. Two distinct nodes with the same string form raise :class:`GraphError`.
    """
    nodes = sorted(str(v) for v in G.nodes)
    if len(set(nodes)) != len(nodes):
        raise GraphError("graph_hash: two nodes have the same string id")
    directed = G.is_directed()
    rows = []
    edge_iter = G.edges(keys=True, data=True) if G.is_multigraph() else G.edges(data=True)
    for e in edge_iter:
        u, v, d = str(e[0]), str(e[1]), e[-1]
        if not directed and v < u:
            u, v = v, u
        w = _canon_weight(d.get(weight)) if weight is not None else None
        rows.append((u, v, json.dumps(w)))
    rows.sort()
    payload = {
        "version": _HASH_VERSION,
        "directed": directed,
        "multigraph": G.is_multigraph(),
        "nodes": nodes,
        "edges": [[u, v, json.loads(w)] for u, v, w in rows],
    }
    text = json.dumps(payload, separators=(",", ":"), ensure_ascii=True, allow_nan=False)
    return hashlib.sha256(text.encode("ascii")).hexdigest()
