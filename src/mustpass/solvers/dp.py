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
The kernel (:mod:`mustpass.solvers.dp_kernel`) is compiled with numba (cached on
disk after the first call) and loaded the first time an instance needs it: up to
:data:`SMALL_K` mandatory nodes every order is costed at once with numpy instead,
so a fresh process answering a small query never imports numba.
"""

from __future__ import annotations

import functools
import itertools
import math
import time
from typing import Any

import numpy as np

from mustpass.errors import SolverLimitError
from mustpass.problem import Instance
from mustpass.solvers.calibration import DEFAULT_MEMORY_LIMIT, dp_memory_bytes, estimator
from mustpass.solvers.spec import MISSION_CONSTRAINTS, SolverSpec
from mustpass.solvers.result import SolverResult, Status
from mustpass.solvers.result import REPORT_MARGIN, walk_result

__all__ = ["solve_dp", "dp_memory_bytes", "DEFAULT_MEMORY_LIMIT", "SMALL_K"]

_MAX_K = 60  # int64 masks; the memory guard bites long before

#: Up to this many mandatory nodes every order is costed at once with numpy (720
#: orders at 6, tens of microseconds) instead of the sweep: numba (a third of a
#: second to import and load in a fresh process) is then not needed at all.
SMALL_K = 6


@functools.lru_cache(maxsize=None)
def _orders(k: int) -> np.ndarray:
    """``(k!, k)``: every order of the mandatory terminals ``1..k``, lexicographic."""
    return np.array(list(itertools.permutations(range(1, k + 1))), dtype=np.intp).reshape(-1, k)


def _enumerate(D: np.ndarray, k: int) -> tuple[float, list[int]]:
    """Every order at once (``k <= SMALL_K``): the cheapest walk, the first in
    lexicographic order among equals; ``(inf, [])`` when none can be walked."""
    P = _orders(k)
    c = D[0, P[:, 0]] + D[P[:, -1], k + 1]
    for i in range(k - 1):
        c += D[P[:, i], P[:, i + 1]]
    j = int(np.argmin(c))
    best = float(c[j])
    if not math.isfinite(best):
        return math.inf, []
    return best, [0, *map(int, P[j]), k + 1]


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
    result is then the heuristic walk (:func:`~mustpass.search.heuristics.heuristic_order`), as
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
    if k <= SMALL_K:
        best, order = _enumerate(D, k)
        return _result(best, order, len(_orders(k)))
    from mustpass.solvers.dp_kernel import sweep  # numba, loaded on first use
    DT = np.empty((k, k + 1))
    DT[:, :k] = D[1 : k + 1, 1 : k + 1].T
    DT[:, k] = D[0, 1 : k + 1]
    np.fill_diagonal(DT[:, :k], np.inf)
    cost = np.empty((size, k), dtype=np.float64)
    parent = np.empty((size, k), dtype=np.int8)
    lo = 1
    while lo < size:
        hi = min(size, lo + chunk)
        sweep(DT, cost, parent, lo, hi)
        lo = hi
        if stop is not None and lo < size and time.perf_counter() >= stop:
            return _heuristic_walk(inst, stop, lo, size)
    best, order = _trace(cost, parent, D)
    return _result(best, order, size * k)


def _result(best: float, order: list[int], nodes: int) -> SolverResult:
    if not order:
        return SolverResult(
            Status.INFEASIBLE,
            lower_bound=math.inf,
            nodes=nodes,
            message="no order of the mandatory nodes can be walked (directed graph)",
        )
    return SolverResult(Status.OPTIMAL, order=order, cost=best, lower_bound=best, nodes=nodes)


def _heuristic_walk(inst: Instance, stop: float, masks: int, size: int) -> SolverResult:
    """The heuristic walk (its local search cut at ``stop``) after ``masks`` of ``size`` DP masks."""
    from mustpass.search.heuristics import heuristic_order  # numba: only when a deadline cuts the sweep

    order = heuristic_order(inst.closure.dist, deadline=stop)
    return walk_result(inst, order, f"time limit reached after {masks} of {size} DP masks; heuristic walk",
                       nodes=masks)


def solve_mission(problem: Any, *, deadline: float | None = None, memory_limit: int | None = None) -> Any:
    """The mission engine of ``dp``: :func:`mustpass.solvers.missions.dp.solve_mission_dp`."""
    from mustpass.solvers.missions.dp import solve_mission_dp

    return solve_mission_dp(problem, deadline=deadline, memory_limit=memory_limit)


SPEC = SolverSpec(
    name="dp",
    run=solve_dp,
    constraints=MISSION_CONSTRAINTS,
    mission_run=solve_mission,
    exact=True,
    anytime=False,
    max_k=23,
    estimate=estimator("dp"),
    description="Held–Karp DP over the metric closure (numba; every order at once up to 6); exact, up to ~23 mandatory nodes",
)
