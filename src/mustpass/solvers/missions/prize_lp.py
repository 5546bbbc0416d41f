"""A small branch and cut on HiGHS's LP for prize collecting on edges, in front of SCIP.

Notes
-----
Prize collecting (``objective="cost"``) with legs that go both ways at one cost between waypoints
is, at a few dozen terminals, solved at or near the root of the node-selection model of
:mod:`mustpass.solvers.missions.orienteering`; SCIP's set-up then costs more than its search. This
tree holds the same model in one ``highspy.Highs``: one column per edge, one per optional waypoint
(``y``), the degree rows ``x(delta(v)) = 2 y[v]`` (``1`` at the start and the end, ``2`` at a
mandatory waypoint), the budget row, and two families of cuts: ``x(delta(S)) >= 2 y[k]`` found by the
same exact separation (:func:`~mustpass.solvers.missions.orienteering_kernel.separate`), and blossoms
``x(E(H)) + x(T) <= y(H) + (|T| - 1) / 2`` (``H`` a set of waypoints, ``T`` an odd set of edges out of
it; the Chvátal–Gomory rounding of half the degree rows of ``H`` and the bounds of ``T``) found by the
odd-components heuristic: the components of the fractional edges, each with its edges at 1 out of it.
The cuts are valid for every walk, so they stay in the LP for the whole tree.

A node solves the LP (HiGHS's dual simplex, warm from the last basis) and adds violated cuts until
none is found or its bound reaches the incumbent. An integral point without cycles is a walk; it
becomes the incumbent when :func:`~mustpass.solvers.missions.problem.evaluate_order` takes it
(a walk whose float sum passes the budget by rounding is cut off by ``x(walk) <= |walk| - 1``).
Otherwise the node fixes, for its subtree, the columns at a bound whose reduced cost exceeds the
gap between its bound and the incumbent, and branches (:func:`_strong`): of the :data:`STRONG`
most fractional ``y`` (else ``x``), the one whose two sides' LP bounds rise most, each child
queued with its side's bound; the open node of least bound goes next. (On exploration missions with
10 mandatory and 10 optional waypoints, the blossoms and the two strong-branching probes took the
tree from up to 33 nodes to at most 7.) A node is pruned when its bound is no better than the
incumbent by more than the proof tolerance: ``1e-6`` when every cost and reward is an integer
(the bound is then rounded up to the next integer first), else a relative ``1e-9`` over HiGHS's
LP bound, itself within HiGHS's own tolerances (``1e-7``) of the LP's optimum (in
``extra["proof_tolerance"]``).

:func:`solve_prize_lp` gives up when the tree is not the right tool after all: more nodes
than ``node_limit``, an LP that HiGHS cannot solve to optimality or infeasibility, or the deadline
stop it (status ``"stopped"``), and the caller runs SCIP from the tree's best walk.
"""

from __future__ import annotations

import heapq
import itertools
import math
import time
from typing import Any

import numpy as np

from mustpass.solvers.missions.legs import EPS as _EPS
from mustpass.solvers.missions.legs import VIOLATION as _VIOLATION
from mustpass.solvers.missions.legs import Legs
from mustpass.solvers.missions.orienteering_kernel import odd_blossoms
from mustpass.solvers.missions.problem import (
    MissionProblem,
    budget_slack,
    evaluate_order,
)

__all__ = ["NODE_LIMIT", "solve_prize_lp"]

#: Tree nodes the HiGHS tree may open before it hands the mission to SCIP.
NODE_LIMIT = 64
#: Branching candidates whose two sides are solved before one is chosen.
STRONG = 2
#: Cut rounds per tree node before it branches anyway.
_ROUNDS = 50


class _Tree(Legs):
    """The LP of one mission and the search over it."""

    def __init__(self, p: MissionProblem, leg: np.ndarray, usable: np.ndarray) -> None:
        import highspy

        from mustpass.solvers.ilp.model import new_highs

        super().__init__(p.T, leg, True)
        self.p = p
        T, n = self.T, self.n
        end = T - 1
        self.col = np.full((T, T), -1, dtype=np.int64)
        self.col[self.tails, self.heads] = np.arange(n)
        self.served = np.flatnonzero(p.optional & usable)
        self.ycol = np.full(T, -1, dtype=np.int64)
        self.ycol[self.served] = n + np.arange(self.served.size)
        self.cost = p.cost[self.tails, self.heads].astype(float)
        rew = p.reward[self.served].astype(float)
        self.budget = None if p.budget is None else float(p.budget) + budget_slack(p.budget)
        ncol = n + self.served.size
        # degree rows, column-wise: an edge is in the rows of its two ends, y[v] in row v with -2
        incid = np.stack([self.tails, self.heads], axis=1).ravel()
        starts = np.concatenate([np.arange(0, 2 * n + 1, 2), 2 * n + 1 + np.arange(self.served.size)])
        index = np.concatenate([incid, self.served]).astype(np.int32)
        value = np.concatenate([np.ones(2 * n), np.full(self.served.size, -2.0)])
        rhs = np.zeros(T)
        rhs[p.mandatory] = 2.0
        rhs[[0, end]] = 1.0
        # a terminal neither served nor kept has no row worth having: its degree is 0 (no columns)
        lp = highspy.HighsLp()
        lp.num_col_ = ncol
        lp.num_row_ = T
        lp.col_cost_ = np.concatenate([self.cost, -rew])
        lp.col_lower_ = np.zeros(ncol)
        lp.col_upper_ = np.ones(ncol)
        lp.row_lower_ = rhs
        lp.row_upper_ = rhs
        lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
        lp.a_matrix_.start_ = starts[: ncol + 1].astype(np.int32)
        lp.a_matrix_.index_ = index
        lp.a_matrix_.value_ = value
        h = self.h = new_highs()
        h.setOptionValue("output_flag", False)
        h.setOptionValue("presolve", "off")
        h.passModel(lp)
        if self.budget is not None:
            h.addRow(-math.inf, self.budget, n, np.arange(n, dtype=np.int32), self.cost)
        self.offset = float(rew.sum())
        self.cuts = 0
        self.nogoods = 0
        self.lp_solves = 0
        self.ok = highspy.HighsModelStatus.kOptimal
        self.infeasible = highspy.HighsModelStatus.kInfeasible

    def solve(self) -> tuple[str, float, np.ndarray, np.ndarray]:
        """``(state, value, x, y)`` of the LP now; ``state`` ``"optimal"``, ``"infeasible"`` or ``"failed"``."""
        self.h.run()
        self.lp_solves += 1
        status = self.h.getModelStatus()
        if status == self.infeasible:
            return "infeasible", math.inf, np.empty(0), np.empty(0)
        if status != self.ok:
            return "failed", math.nan, np.empty(0), np.empty(0)
        z = np.asarray(self.h.getSolution().col_value)
        y = np.zeros(self.T)
        y[[0, self.T - 1]] = 1.0
        y[self.p.mandatory] = 1.0
        y[self.served] = z[self.n:]
        return "optimal", float(self.h.getInfo().objective_function_value) + self.offset, z[: self.n], y

    def add_cut(self, S: np.ndarray, k: int) -> None:
        """``x(delta(S)) - 2 y[k] >= 0`` (``>= 2`` when ``k`` is always served)."""
        cols = self.cut_columns(S).astype(np.int32)
        vals = np.ones(cols.size)
        lower = 2.0
        if self.ycol[k] >= 0:
            cols = np.append(cols, np.int32(self.ycol[k]))
            vals = np.append(vals, -2.0)
            lower = 0.0
        self.h.addRow(lower, math.inf, cols.size, cols, vals)
        self.cuts += 1

    def separate(self, x: np.ndarray, y: np.ndarray) -> int:
        """Add the violated subtour cuts of the LP point (:meth:`Legs.violated`); how many."""
        cuts = self.violated(x, y)
        for S, k in cuts:
            self.add_cut(S, k)
        return len(cuts)

    def blossoms(self, x: np.ndarray, y: np.ndarray) -> int:
        """Add the violated blossoms ``x(E(H)) + x(T) <= y(H) + (|T| - 1) / 2`` that
        :func:`~mustpass.solvers.missions.orienteering_kernel.odd_blossoms` finds; how many."""
        found = odd_blossoms(self.T, self.tails, self.heads, x, y, _EPS, _VIOLATION, self.sets)
        for i in range(found):
            H = self.sets[i]
            inside = H[self.tails] & H[self.heads]
            teeth = np.flatnonzero((H[self.tails] != H[self.heads]) & (x >= 1 - _EPS))
            yc = self.ycol[np.flatnonzero(H & (self.ycol >= 0))].astype(np.int32)
            cols = np.concatenate([np.flatnonzero(inside), teeth]).astype(np.int32)
            cols = np.concatenate([cols, yc])
            vals = np.concatenate([np.ones(cols.size - yc.size), -np.ones(yc.size)])
            rhs = (teeth.size - 1) / 2 + float(np.sum(H & (self.ycol < 0)))  # y = 1 off the columns
            self.h.addRow(-math.inf, rhs, cols.size, cols, vals)
            self.cuts += 1
        return found

    def nogood(self, path: list[int]) -> None:
        """``x(walk) <= |walk| - 1``: the legs of a walk whose float sum passes the budget."""
        cols = np.array([self.col[min(a, b), max(a, b)] for a, b in itertools.pairwise(path)], dtype=np.int32)
        self.h.addRow(-math.inf, float(cols.size - 1), cols.size, cols, np.ones(cols.size))
        self.nogoods += 1


def _strong(tree: _Tree, z: np.ndarray, value: float, lo: np.ndarray, hi: np.ndarray,
            worse: Any) -> tuple[int, list[tuple[float, float]]]:
    """The branching column and its children ``(side, bound)``: among the :data:`STRONG` most
    fractional ``y`` (else ``x``), the one whose two sides' LP bounds raise the node's the most (the
    product of the gains); a side whose LP is infeasible or no better than the incumbent is left out."""
    frac = np.abs(z - 0.5)
    ys = frac[tree.n:]
    pool = tree.n + np.flatnonzero(ys < 0.5 - _EPS) if ys.size else np.empty(0, dtype=np.int64)
    if pool.size == 0:
        pool = np.flatnonzero(frac[: tree.n] < 0.5 - _EPS)
    pool = pool[np.argsort(frac[pool], kind="stable")]
    best_c, best_score, best_sides = int(pool[0]), -1.0, [(0.0, value), (1.0, value)]
    for c in pool.tolist()[:STRONG]:
        sides = []
        for side in (0.0, 1.0):
            tree.h.changeColBounds(c, side, side)
            state, bound, _, _ = tree.solve()
            if state == "failed":
                bound = value
            if state != "infeasible" and not worse(bound):
                sides.append((side, bound))
        tree.h.changeColBounds(c, lo[c], hi[c])
        gains = [max(b - value, 1e-9) for _, b in sides]
        score = math.inf if len(sides) < 2 else gains[0] * gains[1]
        if score > best_score:
            best_c, best_score, best_sides = c, score, sides
        if len(sides) < 2:
            break  # a side pruned: branch here at once
    return best_c, best_sides


def solve_prize_lp(p: MissionProblem, leg: np.ndarray, usable: np.ndarray, deadline: float | None,
                   node_limit: int | None = None,
                   ) -> tuple[str, list[int] | None, float, dict[str, Any]]:
    """The HiGHS tree on a prize-collecting mission with edge legs (see the module Notes).

    ``leg``: the usable legs (``leg[u, v] == leg[v, u]`` at one cost between waypoints, none into the
    start or out of the end); ``usable``: the terminals kept;
    ``node_limit``: :data:`NODE_LIMIT` when ``None``. Returns ``(status, order, bound, extra)``: ``status`` ``"optimal"`` or ``"infeasible"`` (both
    proved), or ``"stopped"`` (see the Notes) with the best walk so far (``None``: none) and the root's
    bound (``nan``: none).
    """
    node_limit = NODE_LIMIT if node_limit is None else node_limit
    tree = _Tree(p, leg, usable)
    costs = np.concatenate([tree.cost, p.reward[tree.served].astype(float)])
    integral = bool(np.all(costs == np.round(costs)))
    best: list[int] | None = None  # the LP's walks are the only ones: no first walk is needed
    inc = math.inf

    def tol(value: float) -> float:
        return 1e-6 if integral else 1e-9 * max(1.0, abs(value))

    def worse(bound: float) -> bool:  # no walk below the incumbent under this bound
        if integral and math.isfinite(bound):
            bound = math.ceil(bound - 1e-6)
        return bound >= inc - tol(inc)

    ncol = tree.n + tree.served.size
    everything = np.arange(ncol, dtype=np.int32)
    heap: list[tuple[float, int, dict[int, float]]] = [(-math.inf, 0, {})]  # (parent's bound, tie, fixings)
    nodes = fixed = 0
    root_bound = math.nan
    extra: dict[str, Any] = {"tree": "highs", "proof_tolerance": "integral" if integral else "relative 1e-9"}

    def give_up(why: str) -> tuple[str, list[int] | None, float, dict[str, Any]]:
        extra.update(tree_nodes=nodes, tree_cuts=tree.cuts, tree_lp_solves=tree.lp_solves, tree_stopped=why)
        return "stopped", best, root_bound, extra

    while heap:
        parent, _, fix = heapq.heappop(heap)
        if worse(parent):
            continue
        if nodes >= node_limit:
            return give_up("node limit")
        if deadline is not None and time.perf_counter() >= deadline:
            return give_up("deadline")
        nodes += 1
        lo, hi = np.zeros(ncol), np.ones(ncol)
        for c, v in fix.items():
            lo[c] = hi[c] = v
        tree.h.changeColsBounds(ncol, everything, lo, hi)
        for _ in range(_ROUNDS):
            state, value, x, y = tree.solve()
            if state == "failed":
                return give_up("LP failed")
            if nodes == 1:
                root_bound = value  # each round's bound holds; the last is the root's
            if state == "infeasible" or worse(value):
                break
            z = np.concatenate([x, y[tree.served]])
            if np.all(np.abs(z - np.round(z)) <= _EPS):
                path, cycles = tree.walk(x)
                if cycles:
                    for S in cycles:
                        tree.add_cut(S, int(np.flatnonzero(S)[0]))
                    continue
                check = evaluate_order(p, path)
                if path[-1] != tree.T - 1 or not check.feasible:
                    if path[-1] == tree.T - 1 and tree.budget is not None:
                        tree.nogood(path)
                        continue
                    return give_up("an integral point is no walk")  # pragma: no cover - the rows rule it out
                if float(check.value) < inc:
                    best, inc = path, float(check.value)
                break
            if tree.separate(x, y) + tree.blossoms(x, y):
                continue
            # reduced-cost fixing for the subtree: a column at a bound whose reduced cost passes the gap
            child = dict(fix)
            if math.isfinite(inc):
                gap = inc - value + tol(inc)
                rc = np.asarray(tree.h.getSolution().col_dual)
                for c in np.flatnonzero(((z <= _EPS) & (rc > gap)) | ((z >= 1 - _EPS) & (-rc > gap))).tolist():
                    if c not in child:
                        child[c] = float(round(z[c]))
                        fixed += 1
            # branch on the candidate whose two sides raise the bound most (strong branching)
            c, sides = _strong(tree, z, value, lo, hi, worse)
            for side, bound in sides:
                heapq.heappush(heap, (bound, nodes * 2 + int(side), {**child, c: side}))
            break
        else:
            return give_up("cut rounds")
    extra.update(tree_nodes=nodes, tree_cuts=tree.cuts, tree_lp_solves=tree.lp_solves,
                 tree_root_bound=root_bound, tree_fixed=fixed, budget_nogoods=tree.nogoods)
    if best is None:
        return "infeasible", None, math.inf, extra
    return "optimal", best, inc, extra
