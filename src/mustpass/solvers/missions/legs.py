"""The columns of the node-selection model of the orienteering engines and what an LP point says.

:class:`Legs` is shared by SCIP's model (:mod:`mustpass.solvers.missions.orienteering`) and the HiGHS
prize-collecting tree (:mod:`mustpass.solvers.missions.prize_lp`).
"""

from __future__ import annotations

import numpy as np

from mustpass.solvers.missions.orienteering_kernel import separate

__all__ = ["EPS", "VIOLATION", "Legs"]

#: Values below this count as zero in the LP point (support graph, integrality).
EPS = 1e-6
#: A cut counts as violated when the LP point misses it by more than this.
VIOLATION = 1e-4


class Legs:
    """The columns of the node-selection model (one per usable leg, or per edge when the legs are
    symmetric), the flow network of their separation, and what an LP point says: the walk of an
    integral point and the violated subtour cuts. Shared by SCIP's model and the HiGHS tree of
    :mod:`~mustpass.solvers.missions.prize_lp`."""

    def __init__(self, T: int, leg: np.ndarray, symmetric: bool) -> None:
        self.T = T
        end = T - 1
        self.symmetric = symmetric
        cols = np.triu(leg, 1) if symmetric else leg
        self.tails, self.heads = (a.astype(np.int64) for a in np.nonzero(cols))
        self.n = len(self.tails)
        if symmetric:  # the flow network of the separation: both directions, the end tied to the start
            self.ftails = np.concatenate([self.tails, self.heads, [0, end]]).astype(np.int64)
            self.fheads = np.concatenate([self.heads, self.tails, [end, 0]]).astype(np.int64)
        else:
            self.ftails, self.fheads = self.tails, self.heads
        self.sets = np.zeros((T, T), dtype=np.bool_)
        self.ks = np.zeros(T, dtype=np.int64)

    def walk(self, x: np.ndarray) -> tuple[list[int], list[np.ndarray]]:
        """The start-end path of an integral point and the node sets of its other cycles."""
        T, end = self.T, self.T - 1
        on = np.flatnonzero(x > 0.5)
        if self.symmetric:
            nbr: dict[int, list[int]] = {}
            for c in on.tolist():
                u, v = int(self.tails[c]), int(self.heads[c])
                nbr.setdefault(u, []).append(v)
                nbr.setdefault(v, []).append(u)
            succ = {}
            prev, u = -1, 0
            while u != end and u in nbr:  # orient the path from the start
                nxt = [w for w in nbr[u] if w != prev]
                if not nxt or nxt[0] in succ or nxt[0] == 0:
                    break
                succ[u] = nxt[0]
                prev, u = u, nxt[0]
            for r, near in nbr.items():  # orient the other cycles
                if r in succ or r == end or r == 0 or any(succ.get(q) == r for q in near):
                    continue
                prev, u = -1, r
                while u not in succ:
                    nxt = [w for w in nbr[u] if w != prev]
                    if not nxt:
                        break
                    succ[u] = nxt[0]
                    prev, u = u, nxt[0]
        else:
            succ = {int(self.tails[c]): int(self.heads[c]) for c in on}
        path = [0]
        seen = {0}
        while path[-1] != end and path[-1] in succ and succ[path[-1]] not in seen:
            path.append(succ[path[-1]])
            seen.add(path[-1])
        cycles = []
        rest = [u for u in succ if u not in seen]
        done: set[int] = set()
        for u in rest:
            if u in done:
                continue
            cyc = [u]
            done.add(u)
            w = succ.get(u)
            while w is not None and w not in done and w not in seen:
                cyc.append(w)
                done.add(w)
                w = succ.get(w)
            S = np.zeros(T, dtype=bool)
            S[cyc] = True
            cycles.append(S)
        return path, cycles

    def cut_columns(self, S: np.ndarray) -> np.ndarray:
        if self.symmetric:
            return np.flatnonzero(S[self.heads] != S[self.tails])
        return np.flatnonzero(S[self.heads] & ~S[self.tails])


    def violated(self, x: np.ndarray, y: np.ndarray) -> list[tuple[np.ndarray, int]]:
        """Violated cuts ``(S, k)`` of an LP point (:func:`~mustpass.solvers.missions.orienteering_kernel.separate`)."""
        f = 2.0 if self.symmetric else 1.0
        fx = np.concatenate([x, x, [3.0, 3.0]]) if self.symmetric else x
        n = separate(self.T, self.ftails, self.fheads, fx, y, f, EPS, VIOLATION, self.sets, self.ks)
        out = []
        for i in range(n):
            S = self.sets[i].copy()
            k = int(self.ks[i])
            if S[0] or S[self.T - 1]:  # pragma: no cover - the flow network ties the end to the start
                continue
            if float(x[self.cut_columns(S)].sum()) < f * y[k] - VIOLATION:
                out.append((S, k))
        return out
