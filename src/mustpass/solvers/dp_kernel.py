"""The Held–Karp sweep of :mod:`mustpass.solvers.dp`, compiled with numba.

A module of its own so that ``dp`` imports numba only when an instance needs the
sweep (more than :data:`mustpass.solvers.dp.SMALL_K` mandatory nodes); importing this
module loads the kernel from numba's cache (:func:`mustpass._kernels.load_kernels`).
"""

from __future__ import annotations

import numba
import numpy as np

from mustpass._kernels import load_kernels

__all__ = ["sweep"]


@numba.njit(cache=True, nogil=True)
def sweep(DT: np.ndarray, cost: np.ndarray, parent: np.ndarray, lo: int, hi: int) -> None:
    """Fill ``cost[mask]`` for ``lo <= mask < hi``.

    ``DT[j, i]`` is the closure distance from mandatory ``i`` to mandatory ``j``
    (transposed so the inner loop reads contiguous memory), ``inf`` on the
    diagonal so that the unset entry ``cost[prev, j]`` never wins; ``DT[j, k]`` is
    the distance from the start to ``j``.
    """
    k = cost.shape[1]
    bits = np.empty(k, dtype=np.int64)
    for mask in range(lo, hi):
        p = 0
        m = mask
        while m:
            low = m & -m
            j = 0
            while low > 1:
                low >>= 1
                j += 1
            bits[p] = j
            p += 1
            m &= m - 1
        if p == 1:
            j = bits[0]
            cost[mask, j] = DT[j, k]
            parent[mask, j] = -1
            continue
        for a in range(p):
            j = bits[a]
            row = cost[mask ^ (1 << j)]
            drow = DT[j]
            best = np.inf
            arg = -1
            for b in range(p):
                i = bits[b]
                c = row[i] + drow[i]
                if c < best:
                    best = c
                    arg = i
            cost[mask, j] = best
            parent[mask, j] = arg


def _warm() -> None:
    """One sweep of a 2-mandatory-node table, with the engine's argument types."""
    DT = np.zeros((2, 3))
    sweep(DT, np.empty((4, 2), dtype=np.float64), np.empty((4, 2), dtype=np.int8), 1, 4)


load_kernels("dp", _warm)
