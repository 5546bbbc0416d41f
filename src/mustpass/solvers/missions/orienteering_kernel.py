"""The subtour separation of :mod:`mustpass.solvers.missions.orienteering`, compiled with numba.

:func:`separate` finds generalised subtour cuts ``x(delta-(S)) >= y[k]`` (``S`` without the start,
``k`` in ``S``) violated by an LP point: first the weak components of the support graph that miss the
start (no leg enters them, so any ``k`` with ``y[k] > 0`` violates); when there are none, for each
``k`` by decreasing ``y[k]`` (skipping those in a set already found) a maximum flow from the start to
``k`` over the capacities ``x`` (Edmonds-Karp on the dense residual matrix, stopped as soon as the
flow reaches ``y[k]``): a flow below ``y[k]`` gives the sink side of the minimum cut as ``S``, with
``k`` replaced by the member of ``S`` of largest ``y``.

The caller owns the buffers: ``sets[i]`` is the membership row of cut ``i`` and ``ks[i]`` its ``k``.
"""

from __future__ import annotations

import numba
import numpy as np

from mustpass.solvers.missions.flow_kernel import augment, find

__all__ = ["separate"]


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


def _warm() -> None:
    tails = np.array([0, 1], dtype=np.int64)
    heads = np.array([1, 2], dtype=np.int64)
    x = np.array([0.5, 0.5])
    y = np.array([1.0, 0.5, 1.0])
    sets = np.zeros((3, 3), dtype=np.bool_)
    ks = np.zeros(3, dtype=np.int64)
    separate(3, tails, heads, x, y, 1.0, 1e-6, 1e-4, sets, ks)


from mustpass._kernels import load_kernels

load_kernels(__name__, _warm)
