"""The root of :mod:`mustpass.solvers.bac`: a subtour LP on a sparse core, priced
over every column of the closure, and the columns that survive reduced-cost
elimination.

Notes
-----
The LP (HiGHS, warm-started dual simplex after each round of cuts, primal after
each round of priced columns) starts on the core: each node's ``q`` nearest
columns, the heuristic tour's and the fixed link. Rows: the degree rows and the
subtour cuts ``x(delta(S)) >= 2`` (symmetric) or ``x(delta-(S)) >= 1``
(directed), one form only, so that a column's coefficient in every row follows
from its end nodes and columns outside the LP can be priced.

For any duals ``y`` (free on the degree rows, ``>= 0`` on the cuts) and reduced
costs ``r = c - A^T y`` over *all* columns, every tour ``x`` has
``c x >= b y + r x >= L := b y + sum_e min(0, r_e)`` (``0 <= x <= 1``; the fixed
link counts its ``r`` whatever its sign), so ``L`` is a lower bound whether or
not pricing has finished, and a column ``e`` with ``L + r_e`` above the cost of
the incumbent tour is used by no better tour: it is left out of the tree search.
The heuristic tour keeps its columns (each has ``r_e <= c(tour) - L``).
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from mustpass.solvers.bac.edges import (
    cut_matrix,
    make_edges,
    usable,
    violated_sets,
)
from mustpass.solvers.ilp.model import new_highs

__all__ = ["RootLP", "core_mask"]

_PRICE_EPS = 1e-7  # a column enters the LP when its reduced cost is below -_PRICE_EPS
_STALL = 30  # cut rounds without bound progress before the cuts stop


def core_mask(D: np.ndarray, symmetric: bool, q: int, tour: list[int] | None) -> np.ndarray:
    """The sparse core: each node's ``q`` cheapest usable columns (out and in on the
    directed model), the tour's columns and the fixed link, as a mask of
    :func:`~mustpass.solvers.bac.edges.usable`."""
    T = D.shape[0]
    use = usable(D, symmetric)
    full = use | use.T if symmetric else use
    C = np.where(full, D, np.inf)
    q = min(q, T - 1)
    mask = np.zeros((T, T), dtype=bool)
    rows = np.argsort(C, axis=1, kind="stable")[:, :q]
    ii = np.repeat(np.arange(T), q)
    mask[ii, rows.ravel()] = True
    cols = np.argsort(C, axis=0, kind="stable")[:q, :]
    mask[cols.ravel(), np.tile(np.arange(T), q)] = True
    if tour is not None:
        a, b = np.asarray(tour[:-1]), np.asarray(tour[1:])
        mask[a, b] = True
    if symmetric:
        mask = mask | mask.T
    mask &= full
    if symmetric:
        mask = np.triu(mask, 1)
        mask[0, T - 1] = True
    return mask & use


class RootLP:
    """The subtour LP over a growing set of columns, with the bound of its duals.

    Attributes
    ----------
    D, symmetric, T:
        The closure, the model, the circuit nodes.
    use:
        Every usable column (:func:`~mustpass.solvers.bac.edges.usable`).
    inlp:
        The columns in the LP (a mask of ``use``); ``edges`` the same as :class:`Edges`
        (column ``c`` of HiGHS is ``edges`` column ``c``).
    cuts:
        The cut shores (rows of :func:`~mustpass.solvers.bac.edges.cut_matrix`).
    bound:
        The best lower bound ``L`` so far; ``rc`` the reduced costs over ``use``
        (a ``(T, T)`` array) at the duals that gave it.
    extra:
        Counters: rounds, cuts, priced columns, LP iterations.
    """

    def __init__(self, D: np.ndarray, symmetric: bool, core: np.ndarray) -> None:
        import highspy

        self.D = D
        self.symmetric = symmetric
        self.T = T = D.shape[0]
        self.use = usable(D, symmetric)
        self.inlp = core.copy()
        self.edges = make_edges(D, symmetric, core)
        self.cuts: list[np.ndarray] = []
        self.bound = -math.inf
        self.rc: np.ndarray | None = None
        self.x = np.zeros(0)
        self.extra: dict[str, Any] = {"root_rounds": 0, "root_cuts": 0, "priced_columns": 0, "lp_iterations": 0,
                                      "core_columns": int(core.sum())}
        h = new_highs()
        h.setOptionValue("output_flag", False)
        self.h = h
        self.inf = highspy.kHighsInf
        e = self.edges
        lo = np.zeros(e.n)
        if symmetric:
            lo[e.fixed] = 1.0
        h.addCols(e.n, e.cost, lo, np.ones(e.n), 0, np.zeros(0, np.int32), np.zeros(0, np.int32), np.zeros(0))
        if symmetric:
            self.rhs = np.full(T, 2.0)
            h.addRows(T, self.rhs, self.rhs, 0, np.zeros(T, np.int32), np.zeros(0, np.int32), np.zeros(0))
        else:  # out-degree rows of 0..T-2, then in-degree rows of 1..T-1
            self.rhs = np.ones(2 * (T - 1))
            h.addRows(2 * (T - 1), self.rhs, self.rhs, 0, np.zeros(2 * (T - 1), np.int32), np.zeros(0, np.int32),
                      np.zeros(0))
        self._fill(np.arange(e.n))

    # -- columns --

    def _rows_of(self, a: int, b: int) -> list[int]:
        T = self.T
        base = [a, b] if self.symmetric else [a, T - 1 + b - 1]
        for r, S in enumerate(self.cuts):
            if (S[a] != S[b]) if self.symmetric else (S[b] and not S[a]):
                base.append(len(self.rhs) + r)
        return base

    def _fill(self, cols: np.ndarray) -> None:
        """Degree (and cut) coefficients of the new LP columns ``cols``."""
        e = self.edges
        for c in cols:
            for r in self._rows_of(int(e.tails[c]), int(e.heads[c])):
                self.h.changeCoeff(r, int(c), 1.0)

    def _add_columns(self, pairs: np.ndarray) -> None:
        e = self.edges
        a, b = pairs
        start = e.n
        e.tails = np.concatenate([e.tails, a])
        e.heads = np.concatenate([e.heads, b])
        cost = self.D[a, b].astype(np.float64)
        e.cost = np.concatenate([e.cost, cost])
        self.inlp[a, b] = True
        self.h.addCols(a.size, cost, np.zeros(a.size), np.ones(a.size), 0, np.zeros(0, np.int32),
                       np.zeros(0, np.int32), np.zeros(0))
        self._fill(np.arange(start, e.n))
        self.extra["priced_columns"] += int(a.size)

    # -- rows --

    def _add_cuts(self, sets: list[np.ndarray]) -> int:
        e, T = self.edges, self.T
        seen = {S.tobytes() for S in self.cuts}
        new = []
        for S in cut_matrix(sets, T).astype(bool):
            if S.sum() < (2 if self.symmetric else 1) or S.sum() >= T - 1 or S.tobytes() in seen:
                continue
            seen.add(S.tobytes())
            new.append(S)
        for S in new:
            ins_t, ins_h = S[e.tails], S[e.heads]
            idx = np.flatnonzero(ins_t != ins_h if self.symmetric else ins_h & ~ins_t).astype(np.int32)
            lhs = 2.0 if self.symmetric else 1.0
            self.h.addRow(lhs, self.inf, idx.size, idx, np.ones(idx.size))
            self.cuts.append(S)
        self.extra["root_cuts"] += len(new)
        return len(new)

    # -- the bound --

    def _price(self) -> tuple[float, np.ndarray]:
        """``L`` and the reduced costs over every column at the current duals."""
        T = self.T
        sol = self.h.getSolution()
        y = np.asarray(sol.row_dual, dtype=np.float64)
        ndeg = len(self.rhs)
        yd, yc = y[:ndeg], np.maximum(y[ndeg:], 0.0)
        if self.symmetric:
            R = self.D - yd[:, None] - yd[None, :]
        else:
            R = self.D - np.concatenate([yd[: T - 1], [0.0]])[:, None] - np.concatenate([[0.0], yd[T - 1:]])[None, :]
        if yc.size:
            A = cut_matrix(self.cuts, T)  # (m, T), shore without the start
            Ay = A.T * yc  # (T, m)
            if self.symmetric:
                R = R - (Ay @ (1.0 - A)) - ((1.0 - A).T * yc) @ A
            else:
                R = R - ((1.0 - A).T * yc) @ A  # arc i -> j enters S: i outside, j inside
        R = np.where(self.use, R, np.inf)
        if self.symmetric:
            R[0, T - 1] = -yd[0] - yd[T - 1] - (float(((A[:, 0] != A[:, T - 1]) * yc).sum()) if yc.size else 0.0)
        fin = self.use.copy()
        if self.symmetric:
            fin[0, T - 1] = False
        L = float(self.rhs @ yd + (2.0 if self.symmetric else 1.0) * yc.sum() + np.minimum(R[fin], 0.0).sum())
        if self.symmetric:
            L += float(R[0, T - 1])
        return L - 1e-9 * max(1.0, abs(L)), R

    def run(self, deadline: float | None, target: float, max_price: int) -> str:
        """Cut and price rounds until no cut is violated and no column prices out,
        the bound reaches ``target`` or the deadline passes; returns ``"done"``,
        ``"target"``, ``"time"`` or HiGHS's status."""
        import highspy

        h = self.h
        stall = 0
        while True:
            if deadline is not None:
                left = deadline - time.perf_counter()
                if left <= 0:
                    return "time"
                h.setOptionValue("time_limit", float(left))
            h.run()
            st = h.getModelStatus()
            self.extra["lp_iterations"] += int(h.getInfo().simplex_iteration_count)
            self.extra["root_rounds"] += 1
            if st != highspy.HighsModelStatus.kOptimal:
                return h.modelStatusToString(st)
            self.x = np.asarray(h.getSolution().col_value, dtype=np.float64)
            L, R = self._price()
            if L > self.bound + 1e-9 * max(1.0, abs(L)):
                self.bound, self.rc, stall = L, R, 0
            else:
                stall += 1
            if self.bound >= target:
                return "target"
            neg = np.argwhere(self.use & ~self.inlp & (R < -_PRICE_EPS))
            if neg.size:
                vals = R[neg[:, 0], neg[:, 1]]
                pick = neg[np.argsort(vals, kind="stable")[:max_price]]
                self._add_columns((pick[:, 0], pick[:, 1]))
                continue
            if stall >= _STALL:
                return "done"
            if not self._add_cuts(violated_sets(self.edges, self.x)):
                return "done"

    def survivors(self, ub: float, tol: float) -> np.ndarray:
        """Mask of the columns some tour cheaper than ``ub + tol`` may use."""
        if self.rc is None:
            return self.use.copy()
        R = self.rc
        keep = self.use & (self.bound + np.maximum(R, 0.0) <= ub + tol)
        if self.symmetric:
            keep[0, self.T - 1] = True
        return keep
