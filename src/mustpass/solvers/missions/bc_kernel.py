"""The cut separation of :mod:`mustpass.solvers.missions.bc`, compiled with numba.

:func:`subtour_cuts` finds subtour cuts ``x(delta-(S)) >= 1`` (``S`` without the start) violated by an
LP point: the weak components of the support that miss the start, else for each terminal ``k`` not yet
in a set found, a maximum flow from the start to ``k`` over the capacities ``x`` (Edmonds-Karp on the
dense residual matrix, stopped once the flow reaches ``need``): a flow below ``need`` gives the sink
side of the minimum cut as ``S``.

:func:`precedence_cuts` finds, for each pair ``(a, b)`` (``a`` served before ``b``), the set ``S``
holding the start and ``b`` but neither ``a`` nor the end with the least ``x(delta+(S))``: a maximum
flow from the start to the end over the capacities ``x`` with unbounded arcs ``start -> b`` and
``a -> end`` (Edmonds-Karp on the dense residual matrix, stopped once the flow reaches ``need``). A flow
below ``need`` gives the source side of the minimum cut as ``S``.

The caller owns the buffer: ``sets[i]`` is the membership row of cut ``i``.
"""

from __future__ import annotations

import numba
import numpy as np

from mustpass.solvers.missions.flow_kernel import augment, find

__all__ = ["precedence_cuts", "subtour_cuts"]

_UNBOUNDED = 1e9
_RESIDUAL = 1e-9


@numba.njit(cache=True, nogil=True)
def precedence_cuts(cap: np.ndarray, pa: np.ndarray, pb: np.ndarray, need: float, sets: np.ndarray) -> int:
    """The number of violated precedence cuts written to ``sets`` (``x(delta+(S)) < need``)."""
    T = cap.shape[0]
    end = T - 1
    R = np.empty((T, T))
    parent = np.empty(T, dtype=np.int64)
    queue = np.empty(T, dtype=np.int64)
    n = 0
    for k in range(pa.shape[0]):
        a = pa[k]
        b = pb[k]
        R[:, :] = cap
        R[0, b] = _UNBOUNDED
        R[a, end] = _UNBOUNDED
        flow = augment(R, 0, end, need, _RESIDUAL, parent, queue)
        if flow < need:
            for v in range(T):
                sets[n, v] = parent[v] >= 0
            n += 1
            if n >= sets.shape[0]:
                break
    return n


@numba.njit(cache=True, nogil=True)
def subtour_cuts(cap: np.ndarray, need: float, sets: np.ndarray) -> int:
    """The number of violated subtour cuts written to ``sets`` (``x(delta-(S)) < need``)."""
    T = cap.shape[0]
    parent = np.arange(T)
    for u in range(T):
        for v in range(T):
            if cap[u, v] > _RESIDUAL:
                ru, rv = find(parent, u), find(parent, v)
                if ru != rv:
                    parent[ru] = rv
    root = find(parent, 0)
    n = 0
    comp = np.empty(T, dtype=np.int64)
    for v in range(T):
        comp[v] = find(parent, v)
    for r in range(T):
        if r == root or comp[r] != r or n >= sets.shape[0]:
            continue
        for v in range(T):
            sets[n, v] = comp[v] == r
        n += 1
    if n > 0:
        return n
    covered = np.zeros(T, dtype=np.bool_)
    R = np.empty((T, T))
    parent = np.empty(T, dtype=np.int64)
    queue = np.empty(T, dtype=np.int64)
    for k in range(1, T):
        if covered[k]:
            continue
        R[:, :] = cap
        flow = augment(R, 0, k, need, _RESIDUAL, parent, queue)
        if flow < need:
            for v in range(T):
                sets[n, v] = parent[v] < 0
                if parent[v] < 0:
                    covered[v] = True
            n += 1
            if n >= sets.shape[0]:
                break
    return n


def _warm() -> None:
    cap = np.zeros((3, 3))
    cap[0, 1] = cap[1, 2] = 1.0
    precedence_cuts(cap, np.array([1], dtype=np.int64), np.array([1], dtype=np.int64), 2.0,
                    np.zeros((1, 3), dtype=np.bool_))
    subtour_cuts(cap, 1.0, np.zeros((3, 3), dtype=np.bool_))
