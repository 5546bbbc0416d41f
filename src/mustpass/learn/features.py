"""What the network sees: the instance matrix and the normalised adjacency (paper, §4).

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
"""

from __future__ import annotations

from typing import Hashable, Iterable, Mapping

import networkx as nx
import numpy as np

from mustpass.graph import CompiledGraph, compile_graph
from mustpass.problem import Instance

__all__ = ["N_FEATURES", "encode", "instance_features", "edge_affinity", "normalize_adjacency",
           "gcn_operator", "edge_index_weight"]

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
