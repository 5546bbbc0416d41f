"""An independent optimum for bare instances: networkx's Dijkstra and a Held-Karp
recursion written out in plain Python.

It imports nothing of mustpass (``test_oracle_independence`` checks that), so a fault
in the closure, the search code or a solver cannot hide itself by being the oracle too.
Small ``k`` only (``2^k * k^2`` steps): the tests give it at most a dozen mandatory nodes.

``optimum(G, s, d, M)`` is the cheapest walk's cost, ``inf`` when none exists;
``order_cost(G, seq)`` the cost of visiting ``seq`` in that order by shortest paths.
"""

from __future__ import annotations

import math
from collections.abc import Hashable, Sequence
from typing import Any

import networkx as nx

__all__ = ["distances", "held_karp", "matrix_optimum", "matrix_order_cost", "optimal_next", "optimum", "order_cost",
           "tolerance"]


def _weight(G: nx.Graph, weight: str | None) -> Any:
    """Edge weight as a float, the cheapest of parallel edges; 1 per edge when ``weight`` is None."""
    if weight is None:
        return lambda u, v, e: 1.0
    if G.is_multigraph():
        return lambda u, v, e: min(float(x[weight]) for x in e.values())
    return lambda u, v, e: float(e[weight])


def distances(G: nx.Graph, sources: Sequence[Hashable], weight: str | None = "weight") -> dict:
    """``{u: {v: shortest distance}}`` for each ``u`` in ``sources`` (unreachable ``v`` absent)."""
    w = _weight(G, weight)
    return {u: nx.single_source_dijkstra_path_length(G, u, weight=w) for u in dict.fromkeys(sources)}


def _rest(s: Hashable, d: Hashable, M: Sequence[Hashable]) -> list[Hashable]:
    return [m for m in dict.fromkeys(M) if m != s and m != d]


def order_cost(G: nx.Graph, seq: Sequence[Hashable], weight: str | None = "weight") -> float:
    """Cost of visiting ``seq`` in order, each leg a shortest path; ``inf`` if a leg has none."""
    D = distances(G, seq[:-1], weight)
    return sum(D[a].get(b, math.inf) for a, b in zip(seq, seq[1:]))


def held_karp(dist: Any, s: Hashable, d: Hashable, R: Sequence[Hashable]) -> float:
    """The cheapest order ``s, R..., d`` under ``dist(a, b)`` (``inf`` for no leg), by
    Held-Karp: ``best[mask][j]`` is the cheapest way from ``s`` through the ``R`` in
    ``mask`` ending at ``R[j]``."""
    k = len(R)
    if not k:
        return dist(s, d)
    best: list[dict[int, float]] = [dict() for _ in range(1 << k)]
    for j in range(k):
        c = dist(s, R[j])
        if c < math.inf:
            best[1 << j][j] = c
    for mask in range(1, 1 << k):
        for j, c in best[mask].items():
            for i in range(k):
                if mask >> i & 1:
                    continue
                step = dist(R[j], R[i])
                if step == math.inf:
                    continue
                nxt = best[mask | 1 << i]
                if c + step < nxt.get(i, math.inf):
                    nxt[i] = c + step
    full = best[(1 << k) - 1]
    return min((c + dist(R[j], d) for j, c in full.items()), default=math.inf)


def matrix_optimum(D: Any) -> float:
    """The cheapest order ``0, (1 .. T-2 in any order), T-1`` over the matrix ``D``
    (``D[a][b]`` the cost of going from ``a`` to ``b``, taken as given)."""
    T = len(D)
    return held_karp(lambda a, b: float(D[a][b]), 0, T - 1, list(range(1, T - 1)))


def matrix_order_cost(D: Any, order: Sequence[int]) -> float:
    """``sum(D[a][b])`` over the consecutive pairs of ``order``."""
    return sum(float(D[a][b]) for a, b in zip(order, order[1:]))


def optimum(G: nx.Graph, s: Hashable, d: Hashable, M: Sequence[Hashable], weight: str | None = "weight") -> float:
    """The cheapest walk from ``s`` to ``d`` through every node of ``M``; ``inf`` if none."""
    R = _rest(s, d, M)
    D = distances(G, [s, *R], weight)
    return held_karp(lambda a, b: D[a].get(b, math.inf), s, d, R)


def optimal_next(G: nx.Graph, s: Hashable, d: Hashable, M: Sequence[Hashable],
                 weight: str | None = "weight") -> list[Hashable]:
    """Every neighbour ``v`` of ``s`` (out-neighbour if directed) with
    ``w(s, v) + OPT(v, d, M - {s, v}) = OPT(s, d, M)``: the first steps of optimal walks,
    in the graph's node order; empty when no walk exists or the walk is already done."""
    rest = [m for m in M if m != s]
    if s == d and not [m for m in rest if m != d]:
        return []
    here = optimum(G, s, d, rest, weight)
    if not math.isfinite(here):
        return []
    w = _weight(G, weight)
    order = {v: i for i, v in enumerate(G.nodes)}
    out = []
    for v in sorted(G.successors(s) if G.is_directed() else G.neighbors(s), key=order.__getitem__):
        if v == s:
            continue
        c = w(s, v, G[s][v]) + optimum(G, v, d, [m for m in rest if m != v], weight)
        if math.isclose(c, here, rel_tol=1e-9, abs_tol=1e-12):
            out.append(v)
    return out


def tolerance(opt: float) -> float:
    """The slack allowed between two float sums of the same walk (``verify``'s ``rel_tol``)."""
    return 1e-9 * max(1.0, abs(opt)) if math.isfinite(opt) else 0.0
