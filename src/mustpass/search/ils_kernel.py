"""Iterated local search on a symmetric closure, compiled with numba: the strong first incumbent of
the branch and cut (:mod:`mustpass.solvers.bac`) on large instances.

A walk ``[0, ..., T-1]`` (the start and the end fixed) is held as a cycle of the ``T`` terminals in
``tour`` (with ``pos``, each terminal's place) whose edge ``{T-1, 0}`` is pinned: the caller gives it a
cost below minus the dearest walk, so no improving move ever takes it out. Two moves, each tried from
a terminal towards its ``K`` nearest neighbours only (``nbr``, sorted by distance), first improvement:

* 2-opt: two edges out, the path between them reversed (the shorter side of the cycle);
* or-opt: a run of 1 to 3 terminals moved between a neighbour of one of its ends and that
  neighbour's successor or predecessor, that end beside the neighbour.

A queue of terminals whose edges changed (don't-look bits) drives the descent. The iterated search
kicks the cycle with a double bridge (two adjacent segments of at most :data:`KICK_SPAN` terminals
swapped) at a random place, runs the descent from the six terminals it touched, and keeps the result
when it costs less, else restores the cycle. The caller checks the clock between calls. Importing the module loads the kernels
(:func:`mustpass._kernels.load_kernels`).
"""

from __future__ import annotations

import numba
import numpy as np

from mustpass._kernels import load_kernels

__all__ = ["KICK_SPAN", "descend", "iterate", "tour_cost"]

#: The most terminals of one segment a kick moves.
KICK_SPAN = 30


@numba.njit(cache=True, nogil=True)
def tour_cost(D: np.ndarray, tour: np.ndarray) -> float:
    n = tour.shape[0]
    c = 0.0
    for i in range(n):
        c += D[tour[i], tour[(i + 1) % n]]
    return c


@numba.njit(cache=True, nogil=True)
def _reverse(tour: np.ndarray, pos: np.ndarray, i: int, j: int) -> None:
    """Reverse the cycle's path from place ``i`` forward to place ``j`` (or, the same cycle, the
    complement, when that is shorter)."""
    n = tour.shape[0]
    length = (j - i) % n + 1
    if 2 * length > n:  # the rest of the cycle: from j + 1 forward to i - 1
        i, j = (j + 1) % n, (i - 1) % n
        length = n - length
    for _ in range(length // 2):
        a, b = tour[i], tour[j]
        tour[i], tour[j] = b, a
        pos[b], pos[a] = i, j
        i = (i + 1) % n
        j = (j - 1) % n


@numba.njit(cache=True, nogil=True)
def _push(queue: np.ndarray, inq: np.ndarray, size: np.ndarray, v: int) -> None:
    if not inq[v]:
        inq[v] = True
        queue[size[0]] = v
        size[0] += 1


@numba.njit(cache=True, nogil=True)
def _two_opt(D, nbr, tour, pos, a, eps, queue, inq, size) -> bool:
    n = tour.shape[0]
    for side in range(2):
        pa = pos[a]
        b = tour[(pa + 1) % n] if side == 0 else tour[(pa - 1) % n]
        dab = D[a, b]
        for q in range(nbr.shape[1]):
            c = nbr[a, q]
            g1 = dab - D[a, c]
            if g1 <= eps:
                break
            pc = pos[c]
            d = tour[(pc + 1) % n] if side == 0 else tour[(pc - 1) % n]
            if d == a or c == b:
                continue
            gain = g1 + D[c, d] - D[b, d]
            if gain > eps:
                if side == 0:  # a b ... c d -> a c ... b d
                    _reverse(tour, pos, (pa + 1) % n, pc)
                else:  # d c ... b a -> d b ... c a
                    _reverse(tour, pos, pc, (pa - 1) % n)
                for v in (a, b, c, d):
                    _push(queue, inq, size, v)
                return True
    return False


@numba.njit(cache=True, nogil=True)
def _emit(tour: np.ndarray, i: int, j: int, length: int, forward: bool, buf: np.ndarray, m: int) -> int:
    """Append the run ``tour[i..j]`` to ``buf`` at ``m``, forward or backward; the new ``m``."""
    n = tour.shape[0]
    r = i if forward else j
    for _ in range(length):
        buf[m] = tour[r]
        m += 1
        r = (r + 1) % n if forward else (r - 1) % n
    return m


@numba.njit(cache=True, nogil=True)
def _or_opt(D, nbr, tour, pos, a, eps, queue, inq, size, buf) -> bool:
    n = tour.shape[0]
    if n < 8:
        return False
    for length in range(1, 4):
        for side in range(2):  # the run starts at a and goes forward, or ends at a
            pa = pos[a]
            i = pa if side == 0 else (pa - length + 1) % n
            j = (i + length - 1) % n
            s0, se = tour[i], tour[j]
            p, nx = tour[(i - 1) % n], tour[(j + 1) % n]
            g = D[p, s0] + D[se, nx] - D[p, nx]
            if g <= eps:
                continue
            for end in range(2):
                x = s0 if end == 0 else se
                for q in range(nbr.shape[1]):
                    c = nbr[x, q]
                    if D[x, c] >= g:
                        break
                    pc = pos[c]
                    if (pc - i) % n < length:  # c is in the run
                        continue
                    for dirn in range(2):  # insert between c and its successor, or its predecessor
                        d = tour[(pc + 1) % n] if dirn == 0 else tour[(pc - 1) % n]
                        if (pos[d] - i) % n < length:
                            continue
                        # the run goes between c and d, its end x next to c
                        y = se if x == s0 else s0
                        ins = D[c, x] + D[y, d] - D[c, d]
                        if g - ins > eps:
                            # rebuild: the cycle without the run, from nx round to p, with the
                            # run put in next to c, x beside c and y beside d
                            m = 0
                            k = (j + 1) % n
                            for _ in range(n - length):
                                v = tour[k]
                                if v == c and dirn == 0:  # c, x ... y, d
                                    buf[m] = c
                                    m += 1
                                    m = _emit(tour, i, j, length, x == s0, buf, m)
                                elif v == c:  # d, y ... x, c
                                    m = _emit(tour, i, j, length, y == s0, buf, m)
                                    buf[m] = c
                                    m += 1
                                else:
                                    buf[m] = v
                                    m += 1
                                k = (k + 1) % n
                            for t in range(n):
                                tour[t] = buf[t]
                                pos[buf[t]] = t
                            for v in (p, nx, s0, se, c, d):
                                _push(queue, inq, size, v)
                            return True
    return False


@numba.njit(cache=True, nogil=True)
def descend(D: np.ndarray, nbr: np.ndarray, tour: np.ndarray, pos: np.ndarray, queue: np.ndarray,
            inq: np.ndarray, size: np.ndarray, eps: float, buf: np.ndarray) -> None:
    """2-opt and or-opt from the queued terminals (``queue[:size[0]]``) until the queue is empty."""
    while size[0] > 0:
        size[0] -= 1
        a = queue[size[0]]
        inq[a] = False
        while _two_opt(D, nbr, tour, pos, a, eps, queue, inq, size) or \
                _or_opt(D, nbr, tour, pos, a, eps, queue, inq, size, buf):
            pass


@numba.njit(cache=True, nogil=True)
def iterate(D: np.ndarray, nbr: np.ndarray, tour: np.ndarray, pos: np.ndarray, kicks: int, eps: float,
            seed: int) -> float:
    """:func:`descend` from every terminal, then ``kicks`` double bridges, each followed by
    :func:`descend` and kept when the cycle costs less; ``tour`` and ``pos`` end as the best cycle.
    Returns its cost (the pinned edge's included)."""
    np.random.seed(seed)
    n = tour.shape[0]
    queue = np.empty(n, dtype=np.int64)
    inq = np.zeros(n, dtype=np.bool_)
    size = np.zeros(1, dtype=np.int64)
    buf = np.empty(n, dtype=np.int64)
    for v in range(n):
        _push(queue, inq, size, v)
    descend(D, nbr, tour, pos, queue, inq, size, eps, buf)
    best = tour_cost(D, tour)
    if n < 8:
        return best
    keep = tour.copy()
    span = min(KICK_SPAN, n // 4)
    for _ in range(kicks):
        i = np.random.randint(0, n)
        l1 = np.random.randint(1, span + 1)
        l2 = np.random.randint(1, span + 1)
        if l1 + l2 >= n - 2:
            continue
        # the cycle from place i: A = tour[i], B = the next l1, C = the next l2, then the rest;
        # A B C rest -> A C B rest
        keep[:] = tour
        m = 0
        buf[m] = tour[i]
        m += 1
        for t in range(l2):
            buf[m] = tour[(i + 1 + l1 + t) % n]
            m += 1
        for t in range(l1):
            buf[m] = tour[(i + 1 + t) % n]
            m += 1
        for t in range(n - 1 - l1 - l2):
            buf[m] = tour[(i + 1 + l1 + l2 + t) % n]
            m += 1
        for t in range(n):
            tour[t] = buf[t]
            pos[buf[t]] = t
        for k in (0, 1, l2, l2 + 1, l1 + l2, l1 + l2 + 1):  # the ends of the three new edges
            _push(queue, inq, size, tour[k % n])
        descend(D, nbr, tour, pos, queue, inq, size, eps, buf)
        c = tour_cost(D, tour)
        if c < best - eps:
            best = c
        else:
            tour[:] = keep
            for t in range(n):
                pos[tour[t]] = t
    return best


def _warm() -> None:
    n = 9
    x = np.arange(n, dtype=np.float64)
    D = np.abs(x[:, None] - x[None, :])
    D[0, n - 1] = D[n - 1, 0] = -1e3
    nbr = np.argsort(D + np.diag(np.full(n, np.inf)), axis=1)[:, :4].astype(np.int64)
    tour = np.arange(n, dtype=np.int64)
    iterate(D, nbr, tour, tour.copy(), 2, 1e-9, 0)


load_kernels("ils", _warm)
