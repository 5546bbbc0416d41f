"""Admissible lower bounds over a closure (numba kernels).

Notes
-----
A Hamiltonian path ``cur -> d`` through a set ``U`` of terminals is a spanning tree
of ``S = {cur} ∪ U ∪ {d}`` in which the ends have degree 1 and the others degree 2.
For any multipliers ``pi`` (Held & Karp's Lagrangian relaxation of the degree
constraints), with ``c'(i, j) = c(i, j) + pi_i + pi_j``,

    cost(path) = c'(path) - sum_v pi_v * deg_target(v) >= MST_c'(S) - sum_v pi_v * deg_target(v),

so the right-hand side is a lower bound whatever ``pi`` is. On directed closures
``c(i, j) = min(D[i, j], D[j, i])`` (a path arc costs at least that). The
multipliers are improved by subgradient steps at the root and reused below it.

A second bound for directed closures: every node of ``U ∪ {d}`` is entered once,
from ``{cur} ∪ U``; summing each one's cheapest such entry is a lower bound too.
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = ["mst_bound", "entry_bound", "held_karp_multipliers"]


@numba.njit(cache=True)
def mst_bound(C: np.ndarray, pi: np.ndarray, nodes: np.ndarray, m: int, cur: int, end: int) -> float:
    """``MST_{c'}`` over ``nodes[:m]`` minus the degree-target multipliers (see module)."""
    if m <= 1:
        return 0.0
    deg = np.empty(m, dtype=np.int64)
    total = _mst_degrees(C, pi, nodes, m, deg)
    for i in range(m):
        v = nodes[i]
        total -= pi[v] * (1.0 if (v == cur or v == end) else 2.0)
    return total


@numba.njit(cache=True)
def entry_bound(D: np.ndarray, nodes: np.ndarray, m: int, cur: int, end: int) -> float:
    """Sum over ``v`` in ``nodes`` other than ``cur`` of the cheapest entry into ``v``
    from a node of ``nodes`` other than ``end`` and ``v``."""
    total = 0.0
    for i in range(m):
        v = nodes[i]
        if v == cur:
            continue
        best = np.inf
        for j in range(m):
            u = nodes[j]
            if u != v and u != end and D[u, v] < best:
                best = D[u, v]
        total += best
    return total


@numba.njit(cache=True)
def _mst_degrees(C: np.ndarray, pi: np.ndarray, nodes: np.ndarray, m: int, deg: np.ndarray) -> float:
    key = np.full(m, np.inf)
    parent = np.full(m, -1, dtype=np.int64)
    done = np.zeros(m, dtype=np.bool_)
    key[0] = 0.0
    total = 0.0
    for i in range(m):
        deg[i] = 0
    for _ in range(m):
        best = np.inf
        bi = -1
        for i in range(m):
            if not done[i] and key[i] < best:
                best = key[i]
                bi = i
        if bi < 0:
            return np.inf
        done[bi] = True
        total += best
        if parent[bi] >= 0:
            deg[bi] += 1
            deg[parent[bi]] += 1
        a = nodes[bi]
        for i in range(m):
            if not done[i]:
                b = nodes[i]
                c = C[a, b] + pi[a] + pi[b]
                if c < key[i]:
                    key[i] = c
                    parent[i] = bi
    return total


@numba.njit(cache=True)
def held_karp_multipliers(C: np.ndarray, cur: int, end: int, upper: float, iters: int) -> tuple:
    """Subgradient ascent on the path Held–Karp bound over all terminals.

    Returns ``(pi, best_bound)``; ``upper`` (an incumbent cost) sets Polyak steps.
    """
    T = C.shape[0]
    nodes = np.arange(T)
    pi = np.zeros(T)
    best_pi = pi.copy()
    deg = np.zeros(T, dtype=np.int64)
    target = np.full(T, 2.0)
    target[cur] = 1.0
    target[end] = 1.0
    best = -np.inf
    lam = 2.0
    stall = 0
    for _ in range(iters):
        mst = _mst_degrees(C, pi, nodes, T, deg)
        if not np.isfinite(mst):
            return best_pi, np.inf
        val = mst - np.sum(pi * target)
        if val > best + 1e-12:
            best = val
            best_pi[:] = pi
            stall = 0
        else:
            stall += 1
            if stall >= 10:
                lam *= 0.5
                stall = 0
        norm = 0.0
        for v in range(T):
            g = deg[v] - target[v]
            norm += g * g
        if norm == 0.0 or lam < 1e-6:
            break  # the tree is a path: the bound is tight
        step = lam * max(upper - val, 1e-9 * (1.0 + abs(upper))) / norm
        for v in range(T):
            pi[v] += step * (deg[v] - target[v])
    return best_pi, best
