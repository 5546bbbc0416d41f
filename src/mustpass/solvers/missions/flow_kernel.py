"""Maximum flow and components on dense matrices, compiled with numba, for the cut separation of the
mission branch and cut engines (:mod:`~mustpass.solvers.missions.orienteering_kernel`,
:mod:`~mustpass.solvers.missions.bc_kernel`)."""

from __future__ import annotations

import numba
import numpy as np

__all__ = ["augment", "find"]


@numba.njit(cache=True, nogil=True)
def find(parent: np.ndarray, a: int) -> int:
    """The root of ``a`` in the union-find forest ``parent`` (halving the path on the way)."""
    while parent[a] != a:
        parent[a] = parent[parent[a]]
        a = parent[a]
    return a


@numba.njit(cache=True, nogil=True)
def augment(R: np.ndarray, s: int, t: int, need: float, tol: float, parent: np.ndarray,
            queue: np.ndarray) -> float:
    """Edmonds-Karp from ``s`` to ``t`` on the dense residual matrix ``R`` (changed in place; arcs of
    residual ``<= tol`` count as absent), stopped once the flow reaches ``need``; the flow.

    When it is below ``need``, ``parent[v] >= 0`` marks the source side of a minimum cut (what the
    last search reached). ``parent`` and ``queue`` are buffers of ``R``'s size.
    """
    T = R.shape[0]
    flow = 0.0
    while flow < need:
        parent[:] = -1
        parent[s] = s
        head = 0
        tail = 1
        queue[0] = s
        while head < tail and parent[t] < 0:
            u = queue[head]
            head += 1
            for v in range(T):
                if parent[v] < 0 and R[u, v] > tol:
                    parent[v] = u
                    queue[tail] = v
                    tail += 1
        if parent[t] < 0:
            break
        f = np.inf
        v = t
        while v != s:
            u = parent[v]
            f = min(f, R[u, v])
            v = u
        v = t
        while v != s:
            u = parent[v]
            R[u, v] -= f
            R[v, u] += f
            v = u
        flow += f
    return flow
