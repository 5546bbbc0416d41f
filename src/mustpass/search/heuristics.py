"""Fast incumbent walks over a closure: three start orders, each improved by local search.

Used to seed CP-SAT (solution hints), to return a walk when an exact solver runs
out of time, as the initial incumbent of branch and bound and as the ``paper``
planner's walk bound.

:func:`heuristic_order` keeps the cheapest of three local optima, from three start
orders that fail in different places:

* nearest neighbour from the start (:func:`nearest_neighbour_order`);
* nearest neighbour built backwards from the end (the terminal nearest *to* the
  last one placed), read forwards;
* farthest-first cheapest insertion: terminals by decreasing distance from the
  start, each into the gap of the walk it lengthens least.

Notes
-----
Orders are terminal sequences ``[0, ..., T-1]`` over a ``(T, T)`` closure ``D``
with ``0`` the start and ``T-1`` the end, both fixed. Two moves, first
improvement, until neither improves:

* 2-opt: reverse ``o[i..j]``. On asymmetric ``D`` the reversed arcs change cost;
  prefix sums of forward and backward arc costs make each move ``O(1)``.
* Or-opt: move a segment of 1-3 terminals elsewhere (forward orientation).

Unreachable pairs (``inf``) are replaced by a large finite penalty so moves stay
comparable; a walk that still uses one is reported with infinite cost by the caller.

Under a ``deadline`` the local search runs one round per kernel call and stops at
the deadline with the best order so far (nearest neighbour at the least); without
one it runs to a local optimum (or ``max_rounds``) in one call. The kernels are
loaded when this module is imported (:mod:`mustpass.warmup`).
"""

from __future__ import annotations

import math
import time

import numba
import numpy as np

from mustpass._kernels import load_kernels

__all__ = ["heuristic_order", "improve_order", "iterated_order", "nearest_neighbour_order", "start_orders"]

#: Neighbours per terminal that the iterated search's moves try.
ILS_NEIGHBOURS = 8
#: Kicks in a row without a gain after which the iterated search stops before its deadline.
ILS_STALL = 5000


def _finite(D: np.ndarray) -> np.ndarray:
    fin = np.isfinite(D)
    if fin.all():
        return np.ascontiguousarray(D, dtype=np.float64)
    big = (float(D[fin].max()) + 1.0) * D.shape[0] * 4.0 if fin.any() else 1.0
    return np.where(fin, D, big).astype(np.float64)


@numba.njit(cache=True)
def _nearest(dist: np.ndarray, used: np.ndarray) -> int:
    """The unused middle terminal ``j`` (``1 <= j <= T-2``) with the smallest ``dist[j]``
    (a row ``D[cur]``: nearest from ``cur``; a column ``D[:, cur]``: nearest to it),
    ties to the lowest index."""
    best = np.inf
    arg = -1
    for j in range(1, dist.shape[0] - 1):
        if not used[j] and dist[j] < best:
            best = dist[j]
            arg = j
    return arg


@numba.njit(cache=True)
def _nn(D: np.ndarray, backwards: bool = False) -> np.ndarray:
    """Nearest neighbour from the start, or (``backwards``) built from the end, each
    terminal the one nearest *to* the last placed, read forwards."""
    T = D.shape[0]
    order = np.empty(T, dtype=np.int64)
    used = np.zeros(T, dtype=np.bool_)
    order[0] = 0
    order[T - 1] = T - 1
    used[0] = True
    used[T - 1] = True
    cur = T - 1 if backwards else 0
    first, stop, step = (T - 2, 0, -1) if backwards else (1, T - 1, 1)
    for pos in range(first, stop, step):
        arg = _nearest(D[:, cur], used) if backwards else _nearest(D[cur], used)
        order[pos] = arg
        used[arg] = True
        cur = arg
    return order


@numba.njit(cache=True)
def _farthest_insertion(D: np.ndarray) -> np.ndarray:
    T = D.shape[0]
    by_far = np.argsort(-D[0, 1:T - 1], kind="mergesort") + 1
    order = np.empty(T, dtype=np.int64)
    order[0] = 0
    order[1] = T - 1
    size = 2
    for u in by_far:
        best = np.inf
        at = 0
        for q in range(size - 1):
            grow = D[order[q], u] + D[u, order[q + 1]] - D[order[q], order[q + 1]]
            if grow < best:
                best = grow
                at = q
        order[at + 2:size + 1] = order[at + 1:size].copy()
        order[at + 1] = u
        size += 1
    return order


@numba.njit(cache=True)
def _local_search(D: np.ndarray, order: np.ndarray, max_rounds: int) -> np.ndarray:
    T = order.size
    o = order.copy()
    fwd = np.zeros(T, dtype=np.float64)
    bwd = np.zeros(T, dtype=np.float64)
    eps = 1e-9
    for _ in range(max_rounds):
        improved = False
        # 2-opt with O(1) move evaluation via prefix sums.
        for t in range(1, T):
            fwd[t] = fwd[t - 1] + D[o[t - 1], o[t]]
            bwd[t] = bwd[t - 1] + D[o[t], o[t - 1]]
        for i in range(1, T - 2):
            for j in range(i + 1, T - 1):
                old = D[o[i - 1], o[i]] + (fwd[j] - fwd[i]) + D[o[j], o[j + 1]]
                new = D[o[i - 1], o[j]] + (bwd[j] - bwd[i]) + D[o[i], o[j + 1]]
                if new < old - eps * (1.0 + abs(old)):
                    o[i : j + 1] = o[i : j + 1][::-1].copy()
                    improved = True
                    for t in range(1, T):
                        fwd[t] = fwd[t - 1] + D[o[t - 1], o[t]]
                        bwd[t] = bwd[t - 1] + D[o[t], o[t - 1]]
        # Or-opt: move segment o[i..i+L-1] between o[p] and o[p+1].
        for L in range(1, 4):
            i = 1
            while i + L <= T - 1:
                a = o[i - 1]
                s0 = o[i]
                sl = o[i + L - 1]
                b = o[i + L]
                gain_remove = D[a, s0] + D[sl, b] - D[a, b]
                moved = False
                for p in range(0, T - 1):
                    if p >= i - 1 and p <= i + L - 1:
                        continue
                    x = o[p]
                    y = o[p + 1]
                    add = D[x, s0] + D[sl, y] - D[x, y]
                    if add < gain_remove - eps * (1.0 + abs(gain_remove)):
                        seg = o[i : i + L].copy()
                        rest = np.concatenate((o[:i], o[i + L :]))
                        q = p if p < i else p - L
                        o[: q + 1] = rest[: q + 1]
                        o[q + 1 : q + 1 + L] = seg
                        o[q + 1 + L :] = rest[q + 1 :]
                        moved = True
                        improved = True
                        break
                if not moved:
                    i += 1
        if not improved:
            break
    return o


def nearest_neighbour_order(D: np.ndarray) -> list[int]:
    """Greedy order from the start: always the nearest unvisited mandatory terminal."""
    return [int(x) for x in _nn(_finite(D))]


def improve_order(D: np.ndarray, order: list[int], max_rounds: int = 50, *,
                  deadline: float | None = None) -> list[int]:
    """Local search (2-opt and or-opt) from ``order``; never worse than ``order``.

    ``deadline`` (a ``time.perf_counter()`` value): stop after the round that passes
    it, with the best order so far.
    """
    if len(order) <= 3:
        return list(order)
    Df = _finite(D)
    o = np.asarray(order, dtype=np.int64)
    if deadline is None:
        o = _local_search(Df, o, max_rounds)
    else:
        for _ in range(max_rounds):  # one round a call: the same moves, a clock between rounds
            if time.perf_counter() >= deadline:
                break
            nxt = _local_search(Df, o, 1)
            if np.array_equal(nxt, o):  # a local optimum: no move improves
                break
            o = nxt
    return [int(x) for x in o]


def start_orders(D: np.ndarray) -> list[list[int]]:
    """The three start orders of :func:`heuristic_order` for closure ``D``: nearest
    neighbour forwards, nearest neighbour backwards from the end, farthest-first
    cheapest insertion (ties to the lowest terminal, the earliest gap)."""
    T = D.shape[0]
    if T <= 3:
        return [list(range(T))]
    Df = _finite(D)
    return [[int(x) for x in order] for order in (_nn(Df), _nn(Df, True), _farthest_insertion(Df))]


def heuristic_order(D: np.ndarray, *, deadline: float | None = None) -> list[int]:
    """A good terminal order for closure ``D``: the cheapest local optimum of local
    search (:func:`improve_order`) from each of the :func:`start_orders` (ties: the
    earlier start). Under ``deadline`` the starts run in turn, each until the
    deadline, and the ones it leaves no time for are skipped: the first start is
    always searched, so the walk is never worse than nearest neighbour and local
    search from it."""
    Df = _finite(D)
    best: list[int] | None = None
    best_cost = math.inf
    for order in start_orders(Df):
        if best is not None and deadline is not None and time.perf_counter() >= deadline:
            break
        order = improve_order(Df, order, deadline=deadline)
        cost = order_cost(Df, order)
        if best is None or cost < best_cost:
            best, best_cost = order, cost
    assert best is not None
    return best


def iterated_order(D: np.ndarray, order: list[int], deadline: float, *, seed: int = 0) -> list[int]:
    """``order`` improved by iterated local search on a *symmetric* closure ``D``
    (:mod:`mustpass.search.ils_kernel`: 2-opt and or-opt over each terminal's
    :data:`ILS_NEIGHBOURS` nearest, kicked by double bridges) until ``deadline``, or
    until :data:`ILS_STALL` kicks in a row gained nothing; never worse than
    ``order``. Deterministic for a given ``seed`` and number of chunks."""
    from mustpass.search import ils_kernel  # loads its kernels on first use

    n = len(order)
    if n <= 4:
        return list(order)
    Df = _finite(D)
    # the pinned edge {end, start} costs less than minus the dearest walk
    pin = 2.0 * n * float(np.abs(Df).max()) + 1.0
    W = Df.copy()
    W[0, n - 1] = W[n - 1, 0] = -pin
    Wn = W.copy()
    np.fill_diagonal(Wn, np.inf)
    k = min(ILS_NEIGHBOURS, n - 1)
    nbr = np.argsort(Wn, axis=1, kind="stable")[:, :k].astype(np.int64)
    tour = np.asarray(order, dtype=np.int64).copy()
    pos = np.empty(n, dtype=np.int64)
    pos[tour] = np.arange(n)
    kicks = max(10, 20_000 // n)
    eps = 1e-9 * max(1.0, float(np.abs(Df[np.arange(n - 1), np.arange(1, n)]).sum()))
    best = math.inf
    stall = 0
    while True:
        c = ils_kernel.iterate(W, nbr, tour, pos, kicks, eps, seed)
        seed += 1
        stall = stall + kicks if c >= best - eps else 0
        best = min(best, c)
        if stall >= ILS_STALL or time.perf_counter() >= deadline:
            break
    t = np.roll(tour, -int(pos[0]))
    if t[1] == n - 1:  # the cycle read the other way round
        t = np.concatenate([t[:1], t[1:][::-1]])
    out = [int(x) for x in t]
    if out[0] != 0 or out[-1] != n - 1 or order_cost(Df, out) > order_cost(Df, list(order)):
        return list(order)  # pragma: no cover - the pinned edge keeps the ends; never worse
    return out


def order_cost(D: np.ndarray, order: list[int]) -> float:
    """Cost of a terminal order on ``D`` (``inf`` if it uses an unreachable pair)."""
    return float(sum(D[a, b] for a, b in zip(order, order[1:]))) if order else math.inf


load_kernels("heuristics", lambda: heuristic_order(np.arange(25.0).reshape(5, 5)))
