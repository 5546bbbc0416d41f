"""The label-extension kernel of :mod:`mustpass.solvers.missions.dp`, compiled with numba.

A stage holds labels ``(S, last, cost, time)`` with the bookkeeping the bounds need. :func:`expand`
completes each label of a range (a walk to the end, which may improve the incumbent) and extends it by
every waypoint it may serve next; each child that survives the windows, the budget and the incumbent
goes into the next stage's hash table of ``(S, last)`` groups, where it is kept only if no label of its
group dominates it (and removes the ones it dominates). The caller owns every array; the kernel stops
early, returning where it stopped, when the next stage's buffers or table need to grow.
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = ["closure", "expand", "rehash"]

_INF = np.inf


@numba.njit(cache=True, nogil=True, inline="always")
def _hash(words: np.ndarray, last: int) -> np.uint64:
    h = np.uint64(0x9E3779B97F4A7C15) ^ np.uint64(last)
    for w in range(words.shape[0]):
        h = (h ^ words[w]) * np.uint64(0xBF58476D1CE4E5B9)
        h ^= h >> np.uint64(31)
    return h


@numba.njit(cache=True, nogil=True)
def closure(D: np.ndarray) -> None:
    """Floyd-Warshall in place on ``D`` (a zero diagonal, ``inf``: no leg): all-pairs shortest paths.

    Row and column ``k`` do not change while ``k`` is the intermediate (``D[k, k] == 0``), so this
    gives the same floats as the vectorised ``np.minimum(D, D[:, k:k+1] + D[k:k+1, :], out=D)``.
    """
    T = D.shape[0]
    for k in range(T):
        for i in range(T):
            dik = D[i, k]
            if dik == np.inf:
                continue
            for j in range(T):
                x = dik + D[k, j]
                if x < D[i, j]:
                    D[i, j] = x


@numba.njit(cache=True, nogil=True)
def rehash(nS: np.ndarray, nLast: np.ndarray, nHead: np.ndarray, n: int, table: np.ndarray) -> None:
    """Fill ``table`` (all ``-1``, a power of two long) with the group heads among labels ``0..n-1``."""
    mask = np.uint64(table.shape[0] - 1)
    for q in range(n):
        if nHead[q]:
            h = _hash(nS[q], nLast[q]) & mask
            while table[h] >= 0:
                h = (h + np.uint64(1)) & mask
            table[h] = q


@numba.njit(cache=True, nogil=True)
def expand(
    lo: int, hi: int,
    cS: np.ndarray, cLast: np.ndarray, cCost: np.ndarray, cTime: np.ndarray, cLbm: np.ndarray,
    cLbo: np.ndarray, cOrem: np.ndarray, cRew: np.ndarray, cNeed: np.ndarray,
    nS: np.ndarray, nLast: np.ndarray, nCost: np.ndarray, nTime: np.ndarray, nLbm: np.ndarray,
    nLbo: np.ndarray, nOrem: np.ndarray, nRew: np.ndarray, nNeed: np.ndarray, nPar: np.ndarray,
    nAlive: np.ndarray, nNext: np.ndarray, nHead: np.ndarray, cnt: np.ndarray, table: np.ndarray,
    C: np.ndarray, Tm: np.ndarray, tmin: np.ndarray, cclos_end: np.ndarray, early: np.ndarray,
    late: np.ndarray, serv: np.ndarray, cand: np.ndarray, premask: np.ndarray, mandeff: np.ndarray,
    isopt: np.ndarray, reward: np.ndarray, minin: np.ndarray, optlb: np.ndarray, mord: np.ndarray,
    rowmax: np.ndarray, end: int, budget: float, btol: float, rlost: float, objective: int,
    use_cost: bool, use_time: bool, kcap: int, inc: np.ndarray, inc_idx: np.ndarray,
    tmp: np.ndarray, unm: np.ndarray, hk: np.ndarray, qterm: np.ndarray, qbit: np.ndarray,
) -> int:
    """Complete and extend labels ``lo..hi-1`` of the current stage; return the first one not done.

    ``cnt = [labels written, labels alive]`` in the next stage. ``inc = [value, cost, reward, found]``
    is the incumbent (``value``: cost + lost rewards, arrival, or reward by ``objective`` 0 / 1 / 2);
    ``inc_idx[0]`` becomes the current-stage label whose completion improved it. ``hk[R, v]``: the
    cheapest order on the cost closure from terminal ``v`` through the mandatory waypoints ``qterm``
    of bit set ``R`` to the end (``qbit[v]``: the bit of terminal ``v``, ``-1`` when none), a lower
    bound on the cost still to pay; no bound when ``qterm`` is empty.
    """
    W = cS.shape[1]
    cap = nS.shape[0]
    tsize = table.shape[0]
    tmask = np.uint64(tsize - 1)
    ncand = cand.shape[0]
    nmord = mord.shape[0]
    n = cnt[0]
    alive = cnt[1]
    i = lo
    while i < hi:
        if n + ncand > cap or 2 * (n + ncand) > tsize:
            break
        last = cLast[i]
        c = cCost[i]
        t = cTime[i]
        # completion: the leg to the end
        if cNeed[i] == 0:
            lc = C[last, end]
            if lc < _INF and Tm[last, end] < _INF:
                a = t + Tm[last, end]
                arr = a if a > early[end] else early[end]
                ct = c + lc
                if arr <= late[end] and ct <= budget:
                    better = False
                    if objective == 0:
                        v = ct + cOrem[i] + rlost
                        better = inc[3] == 0.0 or v < inc[0]
                    elif objective == 1:
                        v = arr
                        better = inc[3] == 0.0 or v < inc[0] or (v == inc[0] and ct < inc[1])
                    else:
                        v = cRew[i]
                        better = inc[3] == 0.0 or v > inc[0] or (v == inc[0] and ct < inc[1])
                    if better:
                        inc[0] = v
                        inc[1] = ct
                        inc[2] = cRew[i]
                        inc[3] = 1.0
                        inc_idx[0] = i
        # the bounded mandatory waypoints still to serve
        Rq = 0
        for r in range(qterm.shape[0]):
            m = qterm[r]
            if not (cS[i, m >> 6] & (np.uint64(1) << np.uint64(m & 63))):
                Rq |= 1 << r
        # the first kcap + 1 unserved mandatory waypoints, earliest closing first
        nun = 0
        for r in range(nmord):
            m = mord[r]
            if not (cS[i, m >> 6] & (np.uint64(1) << np.uint64(m & 63))):
                unm[nun] = m
                nun += 1
                if nun > kcap:
                    break
        for q in range(ncand):
            j = cand[q]
            wj = j >> 6
            bj = np.uint64(1) << np.uint64(j & 63)
            if cS[i, wj] & bj:
                continue
            ok = True
            for w in range(W):
                if premask[j, w] & ~cS[i, w]:
                    ok = False
                    break
            if not ok:
                continue
            lc = C[last, j]
            if not lc < _INF:
                continue
            a = t + Tm[last, j]
            st = a if a > early[j] else early[j]
            if st > late[j]:
                continue
            t2 = st + serv[j]
            if t2 + tmin[j, end] > late[end]:
                continue
            # a mandatory waypoint left unserved must stay reachable before it closes
            dead = False
            rm = rowmax[j]
            for r in range(nun):
                m = unm[r]
                if m == j:
                    continue
                if late[m] - t2 >= rm:
                    break
                if t2 + tmin[j, m] > late[m]:
                    dead = True
                    break
            if dead:
                continue
            c2 = c + lc
            lbm2 = cLbm[i]
            need2 = cNeed[i]
            lbo2 = cLbo[i]
            orem2 = cOrem[i]
            rew2 = cRew[i]
            if mandeff[j]:
                lbm2 -= minin[j]
                need2 -= 1
            elif isopt[j]:
                lbo2 -= optlb[j]
            if isopt[j]:
                orem2 -= reward[j]
                rew2 += reward[j]
            togo = lbm2 if lbm2 > cclos_end[j] else cclos_end[j]
            if qterm.shape[0]:
                hv = hk[Rq & ~(1 << qbit[j]) if qbit[j] >= 0 else Rq, j]
                if hv > togo:
                    togo = hv
            if c2 + togo > budget + btol:
                continue
            if inc[3] != 0.0:
                tol = 1e-9 * (abs(inc[0]) if abs(inc[0]) > 1.0 else 1.0)
                if objective == 0:
                    lb = c2 + lbm2 + lbo2
                    if lb < c2 + togo:
                        lb = c2 + togo
                    if lb + rlost >= inc[0] - tol:
                        continue
                elif objective == 1:
                    ea = t2 + tmin[j, end]
                    if ea < early[end]:
                        ea = early[end]
                    if ea > inc[0] + tol or (ea >= inc[0] - tol and c2 + togo >= inc[1]):
                        continue
                else:
                    ub = rew2 + orem2
                    if ub < inc[0] - tol or (ub <= inc[0] + tol and c2 + togo >= inc[1]):
                        continue
            # the child's group (S + j, j)
            for w in range(W):
                tmp[w] = cS[i, w]
            tmp[wj] |= bj
            h = _hash(tmp, j) & tmask
            hd = -1
            while True:
                g = table[h]
                if g < 0:
                    break
                if nLast[g] == j:
                    same = True
                    for w in range(W):
                        if nS[g, w] != tmp[w]:
                            same = False
                            break
                    if same:
                        hd = g
                        break
                h = (h + np.uint64(1)) & tmask
            if hd >= 0:
                dominated = False
                p = hd
                while p >= 0:
                    if nAlive[p]:
                        pc = nCost[p]
                        pt = nTime[p]
                        if (not use_cost or pc <= c2) and (not use_time or pt <= t2):
                            dominated = True
                            break
                        if (not use_cost or c2 <= pc) and (not use_time or t2 <= pt):
                            nAlive[p] = False
                            alive -= 1
                    p = nNext[p]
                if dominated:
                    continue
                nNext[n] = nNext[hd]
                nNext[hd] = n
                nHead[n] = False
            else:
                table[h] = n
                nNext[n] = -1
                nHead[n] = True
            for w in range(W):
                nS[n, w] = tmp[w]
            nLast[n] = j
            nCost[n] = c2
            nTime[n] = t2
            nLbm[n] = lbm2
            nLbo[n] = lbo2
            nOrem[n] = orem2
            nRew[n] = rew2
            nNeed[n] = need2
            nPar[n] = i
            nAlive[n] = True
            alive += 1
            n += 1
        i += 1
    cnt[0] = n
    cnt[1] = alive
    return i
