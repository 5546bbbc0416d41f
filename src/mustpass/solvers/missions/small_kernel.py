"""The dense subset kernel of :mod:`mustpass.solvers.missions.dp`, compiled with numba.

For a mission with at most a few waypoints, :func:`sweep` runs a Held-Karp dynamic program over the
subsets ``S`` of the waypoints, by increasing size: a queue, seeded with the empty set, to which each
subset that holds a label adds its one-larger supersets, so a subset is taken only after every
subset one smaller (and only if one of them holds a label). A *state* ``(S, j)`` (``j`` in ``S``:
the waypoint served last) holds the Pareto set of its labels ``(cost, time)``; it is built at once,
by *pulling* from every state ``(S - j, i)`` (the start when ``S == {j}``), so its labels lie side by
side in one pool, each with the pool index of the label it extends. A Pareto set larger than the
kernel's buffer stops the sweep (the caller hands the mission to the general engine), so no label is
ever dropped.

The caller owns every array; :func:`sweep` stops, returning the queue position to go on from, after
a given number of subsets or labels, or when the pool may not hold the next subset's labels.
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = ["OVERFLOW", "completion_bounds", "rollout", "sweep"]

_INF = np.inf

#: What :func:`sweep` returns when a state's Pareto set outgrows its buffer.
OVERFLOW = -1


@numba.njit(cache=True, nogil=True)
def sweep(
    head: int, stop: int, room: int, queue: np.ndarray, tail: np.ndarray, queued: np.ndarray, n: int,
    term: np.ndarray, pmask: np.ndarray, mlist: np.ndarray, needmask: int, optmask: int,
    C: np.ndarray, Tm: np.ndarray, tmin: np.ndarray, cclos_end: np.ndarray, early: np.ndarray,
    late: np.ndarray, serv: np.ndarray, minin: np.ndarray, reward: np.ndarray, optlb: np.ndarray,
    hk: np.ndarray, end: int, budget: float, btol: float, rlost: float, objective: int, use_cost: bool,
    use_time: bool, off: np.ndarray, cnt: np.ndarray, live: np.ndarray, pCost: np.ndarray, pTime: np.ndarray,
    pPar: np.ndarray, pLast: np.ndarray, top: np.ndarray, inc: np.ndarray, bufC: np.ndarray,
    bufT: np.ndarray, bufP: np.ndarray,
) -> int:
    """Build the states of the queued subsets ``queue[head:stop]``, while the pool holds fewer than
    ``room`` labels (at most its size); return where to go on, or :data:`OVERFLOW`.

    ``queue[:tail[0]]`` lists the subsets (bit ``j``: local waypoint ``j``) queued so far, ``queued``
    marks them. ``term[j]``: the terminal of local waypoint ``j``; ``pmask[j]``: its precedence
    predecessors (local bits); ``optlb[t]``: the least an optional terminal ``t`` left adds to the cost
    objective (its reward, or a leg into it); ``mlist``: the local waypoints in ``needmask`` (those every walk serves);
    ``optmask``: the optional ones. State ``(S, j)`` is ``S * n + j``: ``cnt`` labels from pool index
    ``off``; ``live[S]``: some state of ``S`` holds a label. The pool (``pCost``, ``pTime``, ``pPar``,
    ``pLast``) holds the start's label at index 0; ``top[0]`` is its size. ``inc = [value, cost,
    found, label]`` is the best walk completed so far (``value``: cost + rewards left unserved,
    arrival, or reward served, by ``objective`` 0 / 1 / 2). ``bufC``, ``bufT``, ``bufP``: one state's
    Pareto buffer.
    """
    kmax = bufC.shape[0]
    cap = min(room, pCost.shape[0])
    nm = mlist.shape[0]
    h = head
    while h < stop and h < tail[0]:
        if top[0] + n * kmax > cap:
            return h
        S = queue[h]
        h += 1
        if S == 0:
            _complete(0, -1, 0, needmask, optmask, C, Tm, early, late, reward, end, budget, rlost,
                      objective, pCost, pTime, inc, term)
        else:
            # the cost still to pay at least: one leg into each mandatory waypoint left and the end;
            # for the cost objective, each optional one left adds its leg in or its reward
            lbm = minin[end]
            lbo = 0.0
            R = 0
            if hk.shape[0] > 1:
                for r in range(nm):
                    if not (S >> mlist[r]) & 1:
                        R |= 1 << r
            if budget < _INF or objective == 0:
                for r in range(nm):
                    if not (S >> mlist[r]) & 1:
                        lbm += minin[term[mlist[r]]]
            if objective == 0:
                r = optmask & ~S
                m = 0
                while r:
                    if r & 1:
                        lbo += optlb[term[m]]
                    r >>= 1
                    m += 1
            for j in range(n):
                if not (S >> j) & 1:
                    continue
                Sp = S ^ (1 << j)
                # j's predecessors served before it (the queue takes only subsets closed under
                # precedence, so this is the state's own condition, kept should the queue change)
                if pmask[j] & ~Sp:
                    continue
                if not live[Sp]:
                    continue
                tj = term[j]
                # a label of (S, j) ready to leave after tcap cannot reach a mandatory waypoint left
                # (or the end) before it closes; one that costs over ccap cannot end within budget
                tcap = _INF
                if use_time:
                    if late[end] < _INF:
                        tcap = late[end] - tmin[tj, end]
                    for r in range(nm):
                        m = mlist[r]
                        if (S >> m) & 1:
                            continue
                        tm = term[m]
                        if late[tm] < _INF:
                            x = late[tm] - tmin[tj, tm]
                            if x < tcap:
                                tcap = x
                    if -_INF < tcap < _INF:
                        tcap += 1e-9 * (abs(tcap) if abs(tcap) > 1.0 else 1.0)
                # the cost still to pay from (S, j) at least: the legs into what is left, the
                # closure to the end, and the cheapest order of the mandatory ones left
                togo = lbm if lbm > cclos_end[tj] else cclos_end[tj]
                if hk[R, j] > togo:
                    togo = hk[R, j]
                ccap = _INF
                if budget < _INF:
                    ccap = budget + btol - togo
                    if ccap > -_INF:
                        ccap += 1e-9 * (abs(ccap) if abs(ccap) > 1.0 else 1.0)
                if objective == 0 and inc[2] != 0.0:
                    # the incumbent cut: no completion of a label dearer than this is strictly better
                    tg = togo if togo > lbm + lbo else lbm + lbo
                    icap = inc[0] + 1e-9 * (abs(inc[0]) if abs(inc[0]) > 1.0 else 1.0) - rlost - tg
                    if icap < ccap:
                        ccap = icap
                nb = 0
                for i in range(n + 1):  # i == n stands for the start
                    if i == n:
                        if Sp != 0:
                            continue
                        ti = 0
                        base = 0
                        k_n = 1
                    else:
                        if not (Sp >> i) & 1:
                            continue
                        sid = Sp * n + i
                        k_n = cnt[sid]
                        if k_n == 0:
                            continue
                        base = off[sid]
                        ti = term[i]
                    lc = C[ti, tj]
                    if not lc < _INF:
                        continue
                    lt = Tm[ti, tj]
                    for k in range(k_n):
                        q = base + k
                        c2 = pCost[q] + lc
                        if c2 > ccap:
                            continue
                        a = pTime[q] + lt
                        st = a if a > early[tj] else early[tj]
                        if st > late[tj]:
                            continue
                        t2 = st + serv[tj]
                        if t2 > tcap:
                            continue
                        # Pareto insertion: the labels the new one dominates are dropped, the others
                        # move down; the buffer is pairwise non-dominated, so a new label found
                        # dominated has dropped and moved nothing
                        dominated = False
                        w = 0
                        for p in range(nb):
                            pc = bufC[p]
                            pt = bufT[p]
                            if (not use_cost or pc <= c2) and (not use_time or pt <= t2):
                                dominated = True
                                break
                            if (not use_cost or c2 <= pc) and (not use_time or t2 <= pt):
                                continue
                            if w != p:
                                bufC[w] = pc
                                bufT[w] = pt
                                bufP[w] = bufP[p]
                            w += 1
                        if dominated:
                            continue
                        if w >= kmax:
                            return OVERFLOW
                        bufC[w] = c2
                        bufT[w] = t2
                        bufP[w] = q
                        nb = w + 1
                if nb == 0:
                    continue
                live[S] = True
                sid = S * n + j
                q0 = top[0]
                off[sid] = q0
                cnt[sid] = nb
                for p in range(nb):
                    pCost[q0 + p] = bufC[p]
                    pTime[q0 + p] = bufT[p]
                    pPar[q0 + p] = bufP[p]
                    pLast[q0 + p] = j
                top[0] = q0 + nb
                if (S & needmask) == needmask:
                    for p in range(nb):
                        _complete(S, j, q0 + p, needmask, optmask, C, Tm, early, late, reward, end,
                                  budget, rlost, objective, pCost, pTime, inc, term)
            if not live[S]:
                continue
        # the one-larger supersets whose new waypoint has its predecessors served
        for j in range(n):
            if (S >> j) & 1 or pmask[j] & ~S:
                continue
            S2 = S | (1 << j)
            if not queued[S2]:
                queued[S2] = True
                queue[tail[0]] = S2
                tail[0] += 1
    return h


@numba.njit(cache=True, nogil=True, inline="always")
def _complete(
    S: int, j: int, q: int, needmask: int, optmask: int, C: np.ndarray, Tm: np.ndarray,
    early: np.ndarray, late: np.ndarray, reward: np.ndarray, end: int, budget: float, rlost: float,
    objective: int, pCost: np.ndarray, pTime: np.ndarray, inc: np.ndarray, term: np.ndarray,
) -> None:
    """Walk label ``q`` (state ``(S, j)``; ``j == -1``: the start) to the end; keep it if it is the best."""
    if (S & needmask) != needmask:
        return
    u = 0 if j < 0 else term[j]
    lc = C[u, end]
    lt = Tm[u, end]
    if not (lc < _INF and lt < _INF):
        return
    ct = pCost[q] + lc
    if ct > budget:
        return
    a = pTime[q] + lt
    arr = a if a > early[end] else early[end]
    if arr > late[end]:
        return
    rew = 0.0
    orem = 0.0
    r = optmask
    m = 0
    while r:
        if r & 1:
            if (S >> m) & 1:
                rew += reward[term[m]]
            else:
                orem += reward[term[m]]
        r >>= 1
        m += 1
    if objective == 0:
        v = ct + orem + rlost
        better = inc[2] == 0.0 or v < inc[0]
    elif objective == 1:
        v = arr
        better = inc[2] == 0.0 or v < inc[0] or (v == inc[0] and ct < inc[1])
    else:
        v = rew
        better = inc[2] == 0.0 or v > inc[0] or (v == inc[0] and ct < inc[1])
    if better:
        inc[0] = v
        inc[1] = ct
        inc[2] = 1.0
        inc[3] = q


@numba.njit(cache=True, nogil=True)
def completion_bounds(n: int, term: np.ndarray, mlist: np.ndarray, cclos: np.ndarray, end: int) -> np.ndarray:
    """``hk[R, j]``: the cheapest walk on the cost closure ``cclos`` from local waypoint ``j`` (``j == n``:
    the start, terminal 0) through the mandatory ones of ``R`` (bit ``r``: ``mlist[r]``), in any order,
    to the end. It drops every window, precedence and optional waypoint, so it is a lower bound on the
    cost of any completion from ``(S, j)`` whose unserved mandatory waypoints are ``R`` (Held-Karp,
    backwards). Entries of a mandatory ``j`` in ``R`` are left ``inf``: no state asks for them."""
    nm = mlist.shape[0]
    full = 1 << nm
    hk = np.full((full, n + 1), _INF)
    src = np.empty(n + 1, dtype=np.int64)
    for j in range(n):
        src[j] = term[j]
    src[n] = 0
    # the columns that need a value for R: every one but the mandatory waypoints in R (a state's
    # last waypoint is served, so never in R); legT[j, r]: from j's terminal to mandatory r
    isr = np.full(n + 1, -1, dtype=np.int64)
    for r in range(nm):
        isr[mlist[r]] = r
    legT = np.empty((n + 1, nm))
    for j in range(n + 1):
        for r in range(nm):
            legT[j, r] = cclos[src[j], term[mlist[r]]]
    for j in range(n + 1):
        hk[0, j] = cclos[src[j], end]
    bits = np.empty(nm, dtype=np.int64)
    prev = np.empty(nm)
    for R in range(1, full):
        p = 0
        for r in range(nm):
            if (R >> r) & 1:
                bits[p] = r
                prev[p] = hk[R ^ (1 << r), mlist[r]]
                p += 1
        for j in range(n + 1):
            rj = isr[j]
            if rj >= 0 and (R >> rj) & 1:
                continue
            best = _INF
            for a in range(p):
                x = legT[j, bits[a]] + prev[a]
                if x < best:
                    best = x
            hk[R, j] = best
    return hk


@numba.njit(cache=True, nogil=True)
def _step(r: int, R: int, S: int, u: int, t: float, term: np.ndarray, pmask: np.ndarray, mlist: np.ndarray,
          C: np.ndarray, Tm: np.ndarray, tmin: np.ndarray, early: np.ndarray, late: np.ndarray,
          serv: np.ndarray, end: int) -> float:
    """The time ready to leave mandatory waypoint ``r`` (bit of ``mlist``) when it is served next from
    terminal ``u`` left at ``t``, ``R`` left and ``S`` served; ``inf`` when the precedence, the leg, its
    window, the end's or another one left's forbid it."""
    m = mlist[r]
    if pmask[m] & ~S:
        return _INF
    v = term[m]
    if not C[u, v] < _INF:
        return _INF
    a = t + Tm[u, v]
    st = a if a > early[v] else early[v]
    if st > late[v]:
        return _INF
    t2 = st + serv[v]
    if t2 + tmin[v, end] > late[end]:
        return _INF
    for r2 in range(mlist.shape[0]):
        if r2 != r and (R >> r2) & 1:
            w = term[mlist[r2]]
            if t2 + tmin[v, w] > late[w]:
                return _INF
    return t2


@numba.njit(cache=True, nogil=True, inline="always")
def _take(r: int, R: int, S: int, u: int, c: float, mlist: np.ndarray, term: np.ndarray, C: np.ndarray,
          order: np.ndarray, pos: int) -> tuple[int, int, int, float]:
    """Serve mandatory waypoint ``r`` next (``order[pos]`` gets it): the new ``R``, ``S``, terminal and cost."""
    m = mlist[r]
    order[pos] = m
    return R ^ (1 << r), S | (1 << m), term[m], c + C[u, term[m]]


@numba.njit(cache=True, nogil=True)
def _greedy(R: int, S: int, u: int, c: float, t: float, pos: int, term: np.ndarray, pmask: np.ndarray,
            mlist: np.ndarray, hk: np.ndarray, C: np.ndarray, Tm: np.ndarray, tmin: np.ndarray,
            early: np.ndarray, late: np.ndarray, serv: np.ndarray, end: int, order: np.ndarray) -> float:
    """Complete a walk greedily: each step to the allowed waypoint of least leg plus ``hk`` from it;
    ``order[pos:]`` gets them. Its cost to the end, ``inf`` when it gets stuck."""
    nm = mlist.shape[0]
    while R:
        best = _INF
        pick = -1
        pt = 0.0
        for r in range(nm):
            if (R >> r) & 1:
                t2 = _step(r, R, S, u, t, term, pmask, mlist, C, Tm, tmin, early, late, serv, end)
                if t2 < _INF:
                    x = C[u, term[mlist[r]]] + hk[R ^ (1 << r), mlist[r]]
                    if x < best:
                        best, pick, pt = x, r, t2
        if pick < 0:
            return _INF
        R, S, u, c = _take(pick, R, S, u, c, mlist, term, C, order, pos)
        t = pt
        pos += 1
    if not (C[u, end] < _INF and Tm[u, end] < _INF):
        return _INF
    a = t + Tm[u, end]
    if (a if a > early[end] else early[end]) > late[end]:
        return _INF
    return c + C[u, end]


@numba.njit(cache=True, nogil=True)
def rollout(
    n: int, term: np.ndarray, pmask: np.ndarray, mlist: np.ndarray, hk: np.ndarray, C: np.ndarray,
    Tm: np.ndarray, tmin: np.ndarray, early: np.ndarray, late: np.ndarray, serv: np.ndarray, end: int,
    dep0: float, budget: float, order: np.ndarray,
) -> float:
    """A walk through the mandatory waypoints (bit ``r``: ``mlist[r]``) only, by the pilot method: each
    step goes to the allowed waypoint whose greedy completion (:func:`_greedy`: least leg plus ``hk``,
    where the windows, the precedence and the reachability of the others allow it) is the cheapest.
    ``order`` gets its local waypoints. Returns the walk's cost, ``inf`` when none is found or it
    passes ``budget``."""
    nm = mlist.shape[0]
    R = (1 << nm) - 1
    if nm == 0:
        return _INF
    # the greedy walk first: where the windows do not bind, it is the relaxation's optimal order
    c = _greedy(R, 0, 0, 0.0, dep0, 0, term, pmask, mlist, hk, C, Tm, tmin, early, late, serv, end, order)
    if c <= hk[R, n] + 1e-9 * (abs(c) if abs(c) > 1.0 else 1.0):
        return c if c <= budget else _INF
    S = 0
    u = 0
    c = 0.0
    t = dep0
    trial = np.empty(nm, dtype=np.int64)
    total = _INF
    for step in range(nm):
        best = _INF
        pick = -1
        pt = 0.0
        for r in range(nm):
            if not (R >> r) & 1:
                continue
            t2 = _step(r, R, S, u, t, term, pmask, mlist, C, Tm, tmin, early, late, serv, end)
            if not t2 < _INF:
                continue
            m = mlist[r]
            lc = C[u, term[m]]
            x = c + lc + _greedy(R ^ (1 << r), S | (1 << m), term[m], 0.0, t2, step + 1, term, pmask,
                                 mlist, hk, C, Tm, tmin, early, late, serv, end, trial)
            if x < best:
                best, pick, pt = x, r, t2
        if pick < 0:
            return _INF
        R, S, u, c = _take(pick, R, S, u, c, mlist, term, C, order, step)
        t = pt
        total = best
    if total > budget:
        return _INF
    return total
