"""``dp``: Held–Karp dynamic programming over the metric closure.

Notes
-----
Terminals are ``0 = s``, ``1..k`` the mandatory nodes, ``k+1 = d``; ``D`` is the
closure. For a non-empty set ``S`` of mandatory nodes and ``j in S``, let
``C(S, j)`` be the cheapest cost of leaving ``s``, first-visiting exactly ``S`` and
standing at ``j``:

    C({j}, j) = D[s, j]
    C(S, j)   = min_{i in S - {j}} C(S - {j}, i) + D[i, j]
    OPT       = min_j C(M, j) + D[j, d]

States are stored as ``(2^k, k)`` float64 values plus an int8 parent, swept in
increasing mask order (every predecessor mask is numerically smaller), so the
sweep can stop between chunks of masks to honour a time limit. Time is
``O(2^k k^2)``, memory ``9 * 2^k * k`` bytes: the memory guard refuses instances
beyond ``memory_limit`` (2 GiB by default, ``k = 23``) with a clear message.
The kernel is compiled with numba (cached on disk after the first call) and
loaded when this module is imported (:mod:`mustpass.solvers.warmup`).
"""

from __future__ import annotations

import math
import time
from typing import Any

import numba
import numpy as np

from mustpass.errors import SolverLimitError
from mustpass.problem import Instance
from mustpass.search.heuristics import heuristic_order
from mustpass.solvers.calibration import dp_memory_bytes, estimator
from mustpass.solvers.spec import SolverSpec
from mustpass.solvers.result import SolverResult, Status
from mustpass.solvers.warmup import REPORT_MARGIN, load_kernels, walk_result

__all__ = ["solve_dp", "dp_memory_bytes", "DEFAULT_MEMORY_LIMIT"]

DEFAULT_MEMORY_LIMIT = 2 * 1024**3
_MAX_K = 60  # int64 masks; the memory guard bites long before


@numba.njit(cache=True, nogil=True)
def _sweep(DT: np.ndarray, cost: np.ndarray, parent: np.ndarray, lo: int, hi: int) -> None:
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


def _trace(cost: np.ndarray, parent: np.ndarray, D: np.ndarray) -> tuple[float, list[int]]:
    k = cost.shape[1]
    full = (1 << k) - 1
    finals = cost[full] + D[1 : k + 1, k + 1]
    j = int(np.argmin(finals))
    best = float(finals[j])
    if not math.isfinite(best):
        return math.inf, []
    seq = []
    mask = full
    while j >= 0:
        seq.append(j + 1)
        nj = int(parent[mask, j])
        mask ^= 1 << j
        j = nj
    seq.reverse()
    return best, [0, *seq, k + 1]


def solve_dp(
    inst: Instance,
    *,
    deadline: float | None = None,
    memory_limit: int = DEFAULT_MEMORY_LIMIT,
    chunk: int = 1 << 15,
    **_: Any,
) -> SolverResult:
    """Held–Karp over the closure of ``inst``; exact, ``O(2^k k^2)``.

    Under a ``deadline`` the sweep stops between chunks of ``chunk`` masks; the
    result is then the heuristic walk (nearest neighbour + 2-opt/or-opt), as
    ``feasible``. A deadline already passed returns that walk without a sweep.

    Raises
    ------
    SolverLimitError
        When the DP table would exceed ``memory_limit`` bytes.
    """
    k = inst.k
    need = dp_memory_bytes(k) if k < _MAX_K else math.inf
    if need > memory_limit:
        raise SolverLimitError(
            f"dp needs {need / 1024**3:.1f} GiB for {k} mandatory nodes "
            f"(limit {memory_limit / 1024**3:.1f} GiB); use solver 'auto' or 'cpsat'"
        )
    D = inst.closure.dist
    size = 1 << k
    stop = None if deadline is None else deadline - REPORT_MARGIN
    if stop is not None and time.perf_counter() >= stop:
        return _heuristic_walk(inst, stop, 0, size)
    DT = np.empty((k, k + 1))
    DT[:, :k] = D[1 : k + 1, 1 : k + 1].T
    DT[:, k] = D[0, 1 : k + 1]
    np.fill_diagonal(DT[:, :k], np.inf)
    cost = np.empty((size, k), dtype=np.float64)
    parent = np.empty((size, k), dtype=np.int8)
    lo = 1
    while lo < size:
        hi = min(size, lo + chunk)
        _sweep(DT, cost, parent, lo, hi)
        lo = hi
        if stop is not None and lo < size and time.perf_counter() >= stop:
            return _heuristic_walk(inst, stop, lo, size)
    best, order = _trace(cost, parent, D)
    if not order:
        return SolverResult(
            Status.INFEASIBLE,
            lower_bound=math.inf,
            nodes=size,
            message="no order of the mandatory nodes can be walked (directed graph)",
        )
    return SolverResult(Status.OPTIMAL, order=order, cost=best, lower_bound=best, nodes=size * k)


def _heuristic_walk(inst: Instance, stop: float, masks: int, size: int) -> SolverResult:
    """The heuristic walk (its local search cut at ``stop``) after ``masks`` of ``size`` DP masks."""
    order = heuristic_order(inst.closure.dist, deadline=stop)
    return walk_result(inst, order, f"time limit reached after {masks} of {size} DP masks; heuristic walk",
                       nodes=masks)


def _warm() -> None:
    """One sweep of a 2-mandatory-node table, with the engine's argument types."""
    DT = np.zeros((2, 3))
    _sweep(DT, np.empty((4, 2), dtype=np.float64), np.empty((4, 2), dtype=np.int8), 1, 4)


load_kernels("dp", _warm)


SPEC = SolverSpec(
    name="dp",
    run=solve_dp,
    exact=True,
    anytime=False,
    max_k=23,
    estimate=estimator("dp"),
    description="Held–Karp DP over the metric closure (numba); exact, up to ~23 mandatory nodes",
)
