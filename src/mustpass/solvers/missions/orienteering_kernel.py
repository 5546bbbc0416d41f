"""The subtour separation of :mod:`mustpass.solvers.missions.orienteering`, compiled with numba.

:func:`separate` finds generalised subtour cuts ``x(delta-(S)) >= y[k]`` (``S`` without the start,
``k`` in ``S``) violated by an LP point: first the weak components of the support graph that miss the
start (no leg enters them, so any ``k`` with ``y[k] > 0`` violates); when there are none, for each
``k`` by decreasing ``y[k]`` (skipping those in a set already found) a maximum flow from the start to
``k`` over the capacities ``x`` (Edmonds-Karp on the dense residual matrix, stopped as soon as the
flow reaches ``y[k]``): a flow below ``y[k]`` gives the sink side of the minimum cut as ``S``, with
``k`` replaced by the member of ``S`` of largest ``y``.

The caller owns the buffers: ``sets[i]`` is the membership row of cut ``i`` and ``ks[i]`` its ``k``.

:func:`odd_blossoms` finds blossoms ``x(E(H)) + x(T) <= y(H) + (|T| - 1) / 2`` violated by a point of
the edge model, by the odd-components heuristic (see :mod:`~mustpass.solvers.missions.prize_lp`).
"""

from __future__ import annotations

import numba
import numpy as np

from mustpass.solvers.missions.flow_kernel import augment, find

__all__ = ["odd_blossoms", "separate"]


@numba.njit(cache=True, nogil=True)
def separate(T: int, tails: np.ndarray, heads: np.ndarray, x: np.ndarray, y: np.ndarray, factor: float,
             eps: float, viol: float, sets: np.ndarray, ks: np.ndarray) -> int:
    """The number of cuts ``flow into S >= factor * y[k]`` violated by at least ``viol``, written to
    ``sets`` / ``ks``; arcs with ``x <= eps`` are left out of the support. ``factor`` is 1 on directed
    legs and 2 on edges (given as both arcs), where the walk crosses into ``S`` and back out."""
    cap = np.zeros((T, T))
    parent = np.arange(T)
    for c in range(tails.shape[0]):
        if x[c] > eps:
            u, v = tails[c], heads[c]
            cap[u, v] += x[c]
            ru, rv = find(parent, u), find(parent, v)
            if ru != rv:
                parent[ru] = rv
    n = 0
    root = find(parent, 0)
    comp = np.empty(T, dtype=np.int64)
    for v in range(T):
        comp[v] = find(parent, v)
    for r in range(T):
        if r == root:
            continue
        best = -1
        for v in range(T):
            if comp[v] == r and (best < 0 or y[v] > y[best]):
                best = v
        if best >= 0 and y[best] > viol:
            for v in range(T):
                sets[n, v] = comp[v] == r
            ks[n] = best
            n += 1
    if n > 0:
        return n
    order = np.argsort(-y)
    covered = np.zeros(T, dtype=np.bool_)
    res = np.empty((T, T))
    pred = np.empty(T, dtype=np.int64)
    queue = np.empty(T, dtype=np.int64)
    for idx in range(T):
        k = order[idx]
        if k == 0 or y[k] <= viol or covered[k]:
            continue
        res[:, :] = cap
        need = factor * y[k] - viol
        flow = augment(res, 0, k, need, 1e-12, pred, queue)
        if flow >= need:
            continue
        # the sink side: terminals the last search did not reach
        best = k
        for v in range(T):
            inside = pred[v] < 0
            sets[n, v] = inside
            if inside:
                covered[v] = True
                if y[v] > y[best]:
                    best = v
        ks[n] = best
        n += 1
    return n


@numba.njit(cache=True, nogil=True)
def odd_blossoms(T: int, tails: np.ndarray, heads: np.ndarray, x: np.ndarray, y: np.ndarray, eps: float,
                 viol: float, sets: np.ndarray) -> int:
    """The number of violated blossoms written to ``sets`` (row ``i``: the handle ``H`` of blossom
    ``i``; its teeth are its edges at 1 out of ``H``). ``H`` is a component, of at least 3
    waypoints, of the edges with ``eps < x < 1 - eps`` between waypoints (not the start ``0`` nor the
    end ``T - 1``), with an odd number of edges at 1 out of it."""
    end = T - 1
    parent = np.arange(T)
    for c in range(tails.shape[0]):
        u, v = tails[c], heads[c]
        if u != 0 and v != end and eps < x[c] < 1 - eps:
            ru, rv = find(parent, u), find(parent, v)
            if ru != rv:
                parent[ru] = rv
    root = np.empty(T, dtype=np.int64)
    size = np.zeros(T, dtype=np.int64)
    for v in range(T):
        root[v] = find(parent, v)
        size[root[v]] += 1
    inside = np.zeros(T)  # x(E(H)) + x(T) per root
    teeth = np.zeros(T, dtype=np.int64)
    for c in range(tails.shape[0]):
        ru, rv = root[tails[c]], root[heads[c]]
        if ru == rv:
            inside[ru] += x[c]
        elif x[c] >= 1 - eps:
            for r in (ru, rv):
                teeth[r] += 1
                inside[r] += x[c]
    yh = np.zeros(T)
    for v in range(T):
        yh[root[v]] += y[v]
    n = 0
    for r in range(T):
        if r == 0 or r == end or root[r] != r or size[r] < 3 or teeth[r] % 2 == 0:
            continue
        if inside[r] > yh[r] + (teeth[r] - 1) / 2 + viol:
            for v in range(T):
                sets[n, v] = root[v] == r
            n += 1
    return n


def _warm() -> None:
    tails = np.array([0, 1], dtype=np.int64)
    heads = np.array([1, 2], dtype=np.int64)
    x = np.array([0.5, 0.5])
    y = np.array([1.0, 0.5, 1.0])
    sets = np.zeros((3, 3), dtype=np.bool_)
    ks = np.zeros(3, dtype=np.int64)
    separate(3, tails, heads, x, y, 1.0, 1e-6, 1e-4, sets, ks)
    odd_blossoms(3, tails, heads, x, y, 1e-6, 1e-4, sets)


from mustpass._kernels import load_kernels

load_kernels(__name__, _warm)
