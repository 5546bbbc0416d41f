"""Metric closure over the terminals ``[s, m_1, ..., m_k, d]`` and path expansion.

Every closure solver sees only the ``(k+2) x (k+2)`` matrix of shortest-path
distances between terminals; the walk in the real graph is recovered by splicing
shortest paths between consecutive terminals.

Notes
-----
With revisits allowed, the cheapest walk through ``M`` is the cheapest *Hamiltonian*
path ``s -> d`` over the closure (a travelling-salesman path on shortest-path
distances): any walk visits the mandatory nodes for the first time in some order,
and between two consecutive first visits it costs at least their distance. So the
closure is exact, not a relaxation.

Distances come from one Dijkstra run per distinct terminal out of ``s`` and ``M``
(``scipy.sparse.csgraph.dijkstra``). Distances *into* ``d`` are columns of those
rows, so directed graphs need no run out of ``d``; on undirected graphs ``d``'s row
is the transpose of its column, on directed ones it stays ``inf`` (a walk never
leaves ``d``, and no solver reads it).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np
from scipy.sparse.csgraph import dijkstra

from mustpass.graph import CompiledGraph

__all__ = ["Closure"]

_NO_PRED = -9999  # scipy's marker for "no predecessor"


@dataclass(eq=False)
class Closure:
    """Shortest-path distances between the terminals of an instance.

    Attributes
    ----------
    terminals:
        Graph indices ``[s, m_1, ..., m_k, d]``; position ``0`` is the start and
        position ``k + 1`` the end (the same graph node as ``s`` for closed walks).
    dist:
        ``(k+2, k+2)`` float array, ``dist[i, j]`` = shortest distance from terminal
        ``i`` to terminal ``j`` (``inf`` when unreachable). Row ``k + 1`` (out of
        ``d``) is only filled on undirected graphs and for closed walks.
    time_s:
        Seconds spent in Dijkstra.
    """

    terminals: np.ndarray
    dist: np.ndarray
    pred: np.ndarray = field(repr=False)
    source_row: dict[int, int] = field(repr=False)
    time_s: float = 0.0

    @classmethod
    def build(cls, graph: CompiledGraph, terminals: Sequence[int]) -> Closure:
        """Run Dijkstra out of every terminal but the last.

        ``terminals`` are graph indices ``[s, m_1, ..., m_k, d]``.
        """
        t0 = time.perf_counter()
        terminals = np.asarray(terminals, dtype=np.int64)
        start, end = int(terminals[0]), int(terminals[-1])
        sources = list(dict.fromkeys(int(t) for t in terminals[:-1]))
        full, pred = dijkstra(graph.csr, directed=True, indices=sources, return_predecessors=True)
        full = np.atleast_2d(full)
        pred = np.atleast_2d(pred)
        source_row = {g: r for r, g in enumerate(sources)}
        T = terminals.size
        dist = np.full((T, T), math.inf)
        for i in range(T - 1):
            dist[i] = full[source_row[int(terminals[i])], terminals]
        if end in source_row:  # closed walk: d is s (or a mandatory node)
            dist[T - 1] = full[source_row[end], terminals]
        elif not graph.directed:
            dist[T - 1] = dist[:, T - 1]
        np.fill_diagonal(dist, 0.0)
        return cls(terminals, dist, pred, source_row, time.perf_counter() - t0)

    @property
    def k(self) -> int:
        """Number of mandatory terminals."""
        return self.terminals.size - 2

    def leg(self, i: int, j: int) -> list[int]:
        """Graph indices of a shortest path from terminal ``i`` to terminal ``j``.

        Both ends included; ``[t_i]`` when they are the same graph node.
        """
        a, b = int(self.terminals[i]), int(self.terminals[j])
        if a == b:
            return [a]
        row = self.pred[self.source_row[a]]
        out = [b]
        v = b
        while v != a:
            v = int(row[v])
            if v == _NO_PRED or v < 0:
                raise RuntimeError(f"terminal {j} is not reachable from terminal {i}")
            out.append(v)
        out.reverse()
        return out

    def expand(self, order: list[int] | tuple[int, ...]) -> list[int]:
        """Walk in the graph for a terminal sequence ``order`` (starting with 0).

        ``order`` lists terminal positions, ``0`` first and ``k + 1`` last.
        """
        walk = [int(self.terminals[order[0]])]
        for a, b in zip(order, order[1:]):
            walk.extend(self.leg(a, b)[1:])
        return walk

    def order_cost(self, order: list[int] | tuple[int, ...]) -> float:
        """Closure cost of a terminal sequence."""
        return float(sum(self.dist[a, b] for a, b in zip(order, order[1:])))

    def unreachable(self, name: Callable[[int], str] = str) -> str | None:
        """Why no walk can exist, judged pairwise, or ``None`` if none is obvious.

        A mandatory node the start cannot reach, or from which the end cannot be
        reached, makes the instance infeasible. (On directed graphs an instance can
        also be infeasible with every pair reachable; the solvers prove that.)
        ``name`` maps a graph index to the text used in the message.
        """
        T = self.terminals.size
        t = self.terminals
        for j in range(1, T):
            if not math.isfinite(self.dist[0, j]):
                what = "end node" if j == T - 1 else "mandatory node"
                return f"{what} {name(int(t[j]))} is not reachable from start node {name(int(t[0]))}"
        for i in range(1, T - 1):
            if not math.isfinite(self.dist[i, T - 1]):
                return (
                    f"end node {name(int(t[T - 1]))} is not reachable from "
                    f"mandatory node {name(int(t[i]))}"
                )
        return None
