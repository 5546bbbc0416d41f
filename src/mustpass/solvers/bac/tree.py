"""The tree of :mod:`mustpass.solvers.bac`: SCIP over a set of columns, with a
constraint handler for the subtour cuts.

SCIP runs the tree, the warm-started LPs and the cut pool; the handler
:class:`_Subtours` separates fractional LP points exactly
(:func:`~mustpass.solvers.bac.edges.violated_sets`) at every node, and enforces
integral points by their cycles. Tours met on the way (SCIP's own, and the
patched tours of integral points with subtours) are offered to SCIP as
solutions when the tree holds their columns.
"""

from __future__ import annotations

import itertools
import math
import time
from typing import Any

import numpy as np
from pyscipopt import SCIP_PARAMSETTING, SCIP_RESULT, Conshdlr, Model, quicksum

from mustpass.solvers.bac.edges import Edges, blossoms, cut_matrix, violated_sets
from mustpass.solvers.ilp.separation import decompose, patch_cycles
from mustpass.solvers.scip_rows import add_cut

__all__ = ["Tree"]

_ON = 0.5
#: SCIP's own separators (Gomory, {0, 1/2}, ...) run on trees up to this many
#: columns: on 2,000 columns they proved euroroad_20percent in 7 s (60 s without);
#: on 26,000 one root round took 2 s.
_SCIP_CUTS_MAX_COLUMNS = 6000


class _Subtours(Conshdlr):
    """Subtour elimination: check, enforcement (LP and pseudo solutions) and separation."""

    def __init__(self, tree: Tree) -> None:
        self.tree = tree

    def consinitsol(self, constraints):
        m, t = self.model, self.tree
        t.tvars = [m.getTransformedVar(v) for v in t.vars]

    def _x(self, sol: Any) -> np.ndarray:
        m, t = self.model, self.tree
        if sol is None and t.tvars:  # the LP (or pseudo) solution: one C call a column
            return np.fromiter((v.getLPSol() for v in t.tvars), dtype=np.float64, count=len(t.tvars))
        return np.array([m.getSolVal(sol, v) for v in (t.tvars or t.vars)], dtype=np.float64)

    def _cycles(self, x: np.ndarray) -> list[np.ndarray] | None:
        """The cycles' node sets of an integral point (``[]``: a tour; ``None``: not
        a 2-factor / not a 1-in-1-out assignment)."""
        t = self.tree
        dec = decompose(t.edges, x)  # type: ignore[arg-type]
        if dec is None:
            return None
        path, cycles = dec
        if cycles:
            t.offer(patch_cycles(t.D, path, cycles, t.edges.symmetric, deadline=t.deadline))
        else:
            t.offer(path)
        out = []
        for c in cycles:
            S = np.zeros(t.edges.T, dtype=bool)
            S[c] = True
            out.append(S)
        return out

    def conscheck(self, constraints, solution, checkintegrality, checklprows, printreason, completely):
        x = self._x(solution)
        if np.any(np.abs(x - np.round(x)) > 1e-6):
            return {"result": SCIP_RESULT.INFEASIBLE}
        cyc = self._cycles(x)
        return {"result": SCIP_RESULT.FEASIBLE if cyc == [] else SCIP_RESULT.INFEASIBLE}

    def _enforce(self, sol: Any) -> dict[str, Any]:
        x = self._x(sol)
        sets = self._cycles(x)
        if sets == []:
            return {"result": SCIP_RESULT.FEASIBLE}
        if sets is None:
            sets = violated_sets(self.tree.edges, x)
        if not sets:
            return {"result": SCIP_RESULT.INFEASIBLE}
        return {"result": self.tree.add_cuts(self, sets, x, force=True)}

    def consenfolp(self, constraints, nusefulconss, solinfeasible):
        return self._enforce(None)

    def consenfops(self, constraints, nusefulconss, solinfeasible, objinfeasible):
        x = self._x(None)
        sets = self._cycles(x) if np.all(np.abs(x - np.round(x)) <= 1e-6) else None
        return {"result": SCIP_RESULT.FEASIBLE if sets == [] else SCIP_RESULT.INFEASIBLE}

    def conssepalp(self, constraints, nusefulconss):
        t = self.tree
        x = self._x(None)
        t0 = time.perf_counter()
        sets = violated_sets(t.edges, x)
        rows = [] if sets or not t.use_blossoms else blossoms(t.edges, x)
        t.extra["separation_s"] += time.perf_counter() - t0
        if rows:
            t.extra["blossom_cuts"] += len(rows)
            return {"result": t.add_rows(rows)}
        if not sets:
            return {"result": SCIP_RESULT.DIDNOTFIND}
        return {"result": t.add_cuts(self, sets, x, force=False)}

    def conslock(self, constraint, locktype, nlockspos, nlocksneg):
        pass


class Tree:
    """SCIP over the columns ``edges`` of closure ``D``.

    ``offer(order)`` is called with every tour met (the caller keeps the incumbent);
    ``cuts`` are node sets of subtour cuts known to be useful (the root LP's), added
    as initial rows.
    """

    def __init__(self, D: np.ndarray, edges: Edges, offer: Any, deadline: float | None,
                 cuts: list[np.ndarray], log: bool = False, blossom_cuts: bool = True,
                 scip_cuts: bool | None = None) -> None:
        self.D = D
        self.edges = edges
        self.offer = offer
        self.deadline = deadline
        self.extra: dict[str, Any] = {"subtour_cuts_lp": 0, "subtour_cuts_integral": 0, "blossom_cuts": 0,
                                      "separation_s": 0.0}
        self.use_blossoms = blossom_cuts
        m = Model()
        if not log:
            m.hideOutput()
        m.setPresolve(SCIP_PARAMSETTING.OFF)
        m.setHeuristics(SCIP_PARAMSETTING.OFF)  # the tours come from the handler and the caller
        if scip_cuts is None:
            scip_cuts = edges.n <= _SCIP_CUTS_MAX_COLUMNS
        if not scip_cuts:
            m.setSeparating(SCIP_PARAMSETTING.OFF)
        m.setParam("timing/clocktype", 2)
        m.setParam("misc/allowstrongdualreds", False)
        m.setParam("misc/allowweakdualreds", False)
        m.setParam("presolving/maxrestarts", 0)
        m.setParam("limits/gap", 0.0)
        m.setParam("separating/maxroundsroot", -1)
        e = edges
        T = e.T
        self.vars = [m.addVar(name=f"x{c}", vtype="B", obj=float(e.cost[c]),
                              lb=1.0 if c == e.fixed else 0.0) for c in range(e.n)]
        xs = self.vars
        if e.symmetric:
            at: list[list[int]] = [[] for _ in range(T)]
            for c, (a, b) in enumerate(zip(e.tails.tolist(), e.heads.tolist())):
                at[a].append(c)
                at[b].append(c)
            for v in range(T):
                m.addCons(quicksum(xs[c] for c in at[v]) == 2, name=f"deg{v}")
        else:
            out: list[list[int]] = [[] for _ in range(T)]
            into: list[list[int]] = [[] for _ in range(T)]
            for c, (a, b) in enumerate(zip(e.tails.tolist(), e.heads.tolist())):
                out[a].append(c)
                into[b].append(c)
            for v in range(T - 1):
                m.addCons(quicksum(xs[c] for c in out[v]) == 1, name=f"out{v}")
            for v in range(1, T):
                m.addCons(quicksum(xs[c] for c in into[v]) == 1, name=f"in{v}")
        for r, S in enumerate(cut_matrix(cuts, T).astype(bool)):
            idx = self._cut_columns(S)
            m.addCons(quicksum(xs[c] for c in idx) >= (2 if e.symmetric else 1), name=f"root{r}",
                      removable=True)
        self.handler = _Subtours(self)
        m.includeConshdlr(self.handler, "subtours", "subtour elimination", sepapriority=1_000_000,
                          enfopriority=-1, chckpriority=-1, sepafreq=1, propfreq=-1, eagerfreq=-1,
                          maxprerounds=0, delaysepa=False, delayprop=False, needscons=False)
        m.setParam("constraints/subtours/sepafreq", 1)
        self.m = m
        self.tvars: list[Any] = []

    def _cut_columns(self, S: np.ndarray) -> np.ndarray:
        e = self.edges
        ins_t, ins_h = S[e.tails], S[e.heads]
        return np.flatnonzero(ins_t != ins_h if e.symmetric else ins_h & ~ins_t)

    def add_cuts(self, handler: Conshdlr, sets: list[np.ndarray], x: np.ndarray, force: bool) -> Any:
        """Subtour cuts for ``sets`` violated by ``x`` as global rows; SCIP's result code."""
        m, e = self.m, self.edges
        lhs = 2.0 if e.symmetric else 1.0
        added = 0
        for S in cut_matrix(sets, e.T).astype(bool):
            idx = self._cut_columns(S)
            if float(x[idx].sum()) > lhs - 1e-6:
                continue
            infeasible = add_cut(m, "subtour", ((self.tvars[c], 1.0) for c in idx.tolist()), lhs, None, force)
            added += 1
            if infeasible:
                self._count(force, added)
                return SCIP_RESULT.CUTOFF
        self._count(force, added)
        if not added:
            return SCIP_RESULT.INFEASIBLE if force else SCIP_RESULT.DIDNOTFIND
        return SCIP_RESULT.SEPARATED

    def add_rows(self, rows: list[tuple[np.ndarray, float]]) -> Any:
        """Rows ``sum x[columns] <= rhs`` (blossoms) as global cuts; SCIP's result code."""
        m = self.m
        for cols, rhs in rows:
            if add_cut(m, "blossom", ((self.tvars[c], 1.0) for c in cols.tolist()), None, rhs, False):
                return SCIP_RESULT.CUTOFF
        return SCIP_RESULT.SEPARATED

    def _count(self, integral: bool, n: int) -> None:
        self.extra["subtour_cuts_integral" if integral else "subtour_cuts_lp"] += n

    def add_tour(self, order: list[int]) -> bool:
        """Give SCIP the tour ``order`` if its columns are in the tree; whether accepted."""
        e = self.edges
        pos = {(int(a), int(b)): c for c, (a, b) in enumerate(zip(e.tails.tolist(), e.heads.tolist()))}
        cols = []
        pairs = list(itertools.pairwise(order))
        if e.symmetric:
            pairs.append((order[-1], order[0]))
        for a, b in pairs:
            key = (min(a, b), max(a, b)) if e.symmetric else (a, b)
            if key not in pos:
                return False
            cols.append(pos[key])
        m = self.m
        sol = m.createSol()
        for c in cols:
            m.setSolVal(sol, self.vars[c], 1.0)
        return bool(m.addSol(sol, free=True))

    def solve(self) -> None:
        """Run SCIP until it proves, or until the deadline."""
        m = self.m
        if self.deadline is not None:
            m.setParam("limits/time", max(0.0, self.deadline - time.perf_counter()))
        m.setParam("limits/gap", 0.0)
        m.optimize()

    def tour(self) -> list[int] | None:
        """The tour of SCIP's best solution (``None`` without one)."""
        m = self.m
        if m.getNSols() == 0:
            return None
        sol = m.getBestSol()
        x = np.array([m.getSolVal(sol, v) for v in self.vars])
        dec = decompose(self.edges, x)  # type: ignore[arg-type]
        if dec is None or dec[1]:
            return None
        return dec[0]

    def counters(self) -> dict[str, Any]:
        """SCIP's counters for ``extra``."""
        m = self.m
        out = dict(self.extra)
        out.update({"tree_nodes": int(m.getNNodes()), "lp_iterations_tree": int(m.getNLPIterations()),
                    "lp_solves_tree": int(m.getNLPs()), "cuts_applied": int(m.getNCutsApplied()),
                    "tree_columns": self.edges.n, "scip_status": m.getStatus()})
        return out

    def dual_bound(self) -> float:
        """SCIP's dual bound (``-inf`` when it has none)."""
        b = float(self.m.getDualbound())
        return b if math.isfinite(b) and abs(b) < 1e19 else -math.inf

