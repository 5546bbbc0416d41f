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

:func:`run_moves` and :func:`iterated_moves` improve a walk's order without windows (precedence alone):
or-opt moves of a run of at most three waypoints, kept in its direction, to where it costs least among
the places it may reach without passing a waypoint it must precede or follow; the iterated form kicks
the walk with random such moves before each descent and keeps what costs no more.
"""

from __future__ import annotations

import numba
import numpy as np

from mustpass.solvers.missions.flow_kernel import augment, find

__all__ = ["iterated_moves", "precedence_cuts", "run_moves", "subtour_cuts"]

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
    C = np.ones((5, 5))
    before = np.zeros((5, 5), dtype=np.bool_)
    o = np.arange(5, dtype=np.int64)
    run_moves(C, before, o.copy(), 3, 1e-9, np.empty_like(o))
    iterated_moves(C, before, o, 1, 1, 3, 1e-9, 0)


@numba.njit(cache=True, nogil=True)
def _order_cost(C: np.ndarray, o: np.ndarray) -> float:
    c = 0.0
    for i in range(o.shape[0] - 1):
        c += C[o[i], o[i + 1]]
    return c


@numba.njit(cache=True, nogil=True)
def _move(o: np.ndarray, i: int, j: int, k: int, out: np.ndarray) -> None:
    """``o`` with its run ``o[i..j]`` moved after ``o[k]`` (``k > j``) or before it (``k < i``), into ``out``."""
    n = o.shape[0]
    q = 0
    if k > j:
        for t in range(i):
            out[q] = o[t]
            q += 1
        for t in range(j + 1, k + 1):
            out[q] = o[t]
            q += 1
        for t in range(i, j + 1):
            out[q] = o[t]
            q += 1
        for t in range(k + 1, n):
            out[q] = o[t]
            q += 1
    else:
        for t in range(k):
            out[q] = o[t]
            q += 1
        for t in range(i, j + 1):
            out[q] = o[t]
            q += 1
        for t in range(k, i):
            out[q] = o[t]
            q += 1
        for t in range(j + 1, n):
            out[q] = o[t]
            q += 1


@numba.njit(cache=True, nogil=True)
def run_moves(C: np.ndarray, before: np.ndarray, o: np.ndarray, lmax: int, eps: float, buf: np.ndarray) -> float:
    """Or-opt in place on the order ``o`` (the start first, the end last, both fixed): move a run of
    at most ``lmax`` waypoints, kept in its direction, to the place that lowers the cost ``C`` most,
    over the waypoints it may pass (``before[x, y]``: ``x`` comes before ``y``), until no move gains
    more than ``eps``; return the cost."""
    n = o.shape[0]
    while True:
        best, bi, bj, bk = eps, -1, -1, -1
        for i in range(1, n - 1):
            for j in range(i, min(i + lmax, n - 1)):
                a, s0, se, b = o[i - 1], o[i], o[j], o[j + 1]
                rem = C[a, s0] + C[se, b] - C[a, b]
                for k in range(j + 1, n - 1):  # forward: after o[k], passing o[j+1..k]
                    y = o[k]
                    blocked = False
                    for t in range(i, j + 1):
                        if before[o[t], y]:
                            blocked = True
                            break
                    if blocked:
                        break
                    d = rem - (C[y, s0] + C[se, o[k + 1]] - C[y, o[k + 1]])
                    if d > best:
                        best, bi, bj, bk = d, i, j, k
                for k in range(i - 1, 0, -1):  # backward: before o[k], passing o[k..i-1]
                    y = o[k]
                    blocked = False
                    for t in range(i, j + 1):
                        if before[y, o[t]]:
                            blocked = True
                            break
                    if blocked:
                        break
                    d = rem - (C[o[k - 1], s0] + C[se, y] - C[o[k - 1], y])
                    if d > best:
                        best, bi, bj, bk = d, i, j, k
        if bi < 0:
            return _order_cost(C, o)
        _move(o, bi, bj, bk, buf)
        o[:] = buf


@numba.njit(cache=True, nogil=True)
def iterated_moves(C: np.ndarray, before: np.ndarray, best: np.ndarray, rounds: int, kicks: int, lmax: int,
                   eps: float, seed: int) -> float:
    """Iterated or-opt from ``best`` (improved in place): ``rounds`` times, ``kicks`` random moves of
    a run of 1 to 3 waypoints to a random place it may reach, then :func:`run_moves`; the result
    replaces ``best`` when it costs no more. Returns the cost of ``best``."""
    np.random.seed(seed)
    n = best.shape[0]
    buf = np.empty_like(best)
    cur = best.copy()
    cbest = run_moves(C, before, best, lmax, eps, buf)
    if n < 5:
        return cbest
    for _ in range(rounds):
        cur[:] = best
        for _ in range(kicks):
            i = np.random.randint(1, n - 1)
            j = min(n - 2, i + np.random.randint(0, 3))
            lo = i
            while lo > 1:  # how far back the run may go
                blocked = False
                for t in range(i, j + 1):
                    if before[cur[lo - 1], cur[t]]:
                        blocked = True
                        break
                if blocked:
                    break
                lo -= 1
            hi = j
            while hi < n - 2:  # and forward
                blocked = False
                for t in range(i, j + 1):
                    if before[cur[t], cur[hi + 1]]:
                        blocked = True
                        break
                if blocked:
                    break
                hi += 1
            span = (i - lo) + (hi - j)
            if span == 0:
                continue
            r = np.random.randint(0, span)
            k = lo + r if r < i - lo else j + 1 + (r - (i - lo))
            _move(cur, i, j, k, buf)
            cur[:] = buf
        c = run_moves(C, before, cur, lmax, eps, buf)
        if c <= cbest + eps:
            cbest = c
            best[:] = cur
    return cbest
