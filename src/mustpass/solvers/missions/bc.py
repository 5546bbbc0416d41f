"""Exact branch and cut for cost missions with time windows and precedence (ATSP-TW, SOP).

Notes
-----
Every waypoint is mandatory and the end is fixed, so a walk is a Hamiltonian path ``0 -> T-1`` over
the terminals (a tour when the start and the end are one node: the end is its own terminal). The model
(Ascheuer, Fischetti & Grötschel 2001 for the ATSP-TW; Ascheuer, Jünger & Reinelt 2000 for the SOP)
has one binary per usable arc ``i -> j`` at cost ``cost[i, j]``, out-degree 1 at every terminal but the
end, in-degree 1 at every terminal but the start, ``x_ij + x_ji <= 1``, a budget row, and with a
closing window on the end the duration row ``sum (service[i] + time[i, j]) x_ij <= L[end] - E[0]``
(waiting only adds). With ``times`` (the default) start-of-service variables ``t[v]`` in ``[E[v],
L[v]]`` carry the windows too: ``t[j] >= t[i] + service[i] + time[i, j] - M (1 - x_ij)``.

*Preprocessing.* The precedence pairs are closed transitively (a cycle: infeasible). With ``D`` the
shortest-path closure of ``service[u] + time[u, v]`` (a lower bound on the time from the start of
service at ``u`` to the arrival at ``v``), the bounds ``E[v] <= start of service at v <= L[v]`` are
tightened until they settle: ``E[v] >= E[0] + D[0, v]``, ``E[b] >= E[a] + D[a, b]`` and ``L[a] <= L[b] -
D[a, b]`` for ``a`` before ``b``, ``L[v] <= L[end] - D[v, end]``; and ``j`` cannot precede ``i`` when
``E[j] + D[j, i] > L[i]``, which puts ``i`` before ``j``. An arc ``i -> j`` is removed when the windows
forbid it (``E[i] + service[i] + time[i, j] > L[j]``), when ``j`` comes before ``i`` or some ``k`` must
lie between them. Every comparison keeps a tolerance ``tol`` (relative ``1e-9`` of the data's
magnitude), so float rounding never removes a walk that :func:`evaluate_order` accepts.

*Cuts* (a SCIP constraint handler: check, LP and pseudo enforcement, LP separation):

* subtour elimination ``x(delta-(S)) >= 1`` for ``S`` without the start: by cycles on integral points,
  exactly by maximum flow on fractional ones (:func:`~mustpass.solvers.missions.bc_kernel.subtour_cuts`),
  each lifted by the precedence (:meth:`_Model.subtour_rows`: only the arcs by which the walk can enter
  ``S`` first, or leave it last);
* precedence cuts ``x(delta+(S)) >= 2`` for ``S`` holding the start and ``b`` but neither ``a`` nor the
  end, ``a`` before ``b`` (the walk leaves ``S``, comes back for ``b`` after ``a``, and leaves again): on
  integral points the prefix before ``a``, on fractional ones exactly for the pairs of the transitive
  reduction (:func:`~mustpass.solvers.missions.bc_kernel.precedence_cuts`);
* infeasible-path cuts in tournament form: a sub-path ``P = (v_1, ..., v_k)`` that breaks a window
  however early it starts (from ``E[v_1]``) gives ``sum_{p < q} x(v_p, v_q) <= k - 2``; a set of ``k -
  1`` such arcs on ``k`` terminals of a path is that path itself, so the form is valid wherever the
  plain one is. On integral points the shortest such sub-path ending where the schedule breaks; on
  fractional points the chains of arcs above 1/2;
* a walk that passes these but fails :func:`evaluate_order` (a budget, a rounding tie) is cut off by a
  no-good row over its arcs.

The first incumbent comes from a short run of the label-setting engine
(:func:`~mustpass.solvers.missions.dp.solve_mission_dp`) when ``warm="dp"``: when that run proves the
optimum (or infeasibility) it is returned as it is, with ``extra["proof"] == "dp"``; otherwise its walk,
improved by or-opt, is offered to SCIP once the root is done. Without windows (precedence alone, as in
the sequential ordering problem) that walk is first improved by an iterated or-opt in the kernel
(:func:`~mustpass.solvers.missions.bc_kernel.iterated_moves`: random moves of short runs, each followed
by a descent that moves runs of up to three waypoints where they cost least, the precedences kept), for
5 % of the time left, at most 3 s; it starts from a cheapest-next walk when dp gave none. At every node
a walk is built greedily from the LP point (precedence and windows respected) and offered, improved by
or-opt when it beats the incumbent. Costs that are
integral after scaling by ``10**k`` (``k <= 4``) are scaled to integers for SCIP, which then rounds its
bound up. The order returned is always re-checked with :func:`evaluate_order`, whose value is
reported; ``optimal`` needs SCIP's proof and that value within the tolerance of the bound.
PySCIPOpt is imported only when this module is.
"""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from pyscipopt import SCIP_PARAMSETTING, SCIP_RESULT, Conshdlr, Model, quicksum

from mustpass._kernels import load_kernels
from mustpass.errors import MustpassError
from mustpass.solvers.missions import bc_kernel
from mustpass.solvers.missions.problem import (
    MissionProblem,
    MissionResult,
    evaluate_order,
)
from mustpass.solvers.scip_rows import add_cut

__all__ = ["accepts", "solve_mission_bc"]

_EPS = 1e-6  # integrality
_VIOLATION = 1e-3  # a fractional cut is added when violated by this much
_DP_SHARE = 0.15  # share of the time the first dp run may take
_DP_MAX_S = 9.0  # and its most seconds
_CUTS_PER_ROUND = 50
_IMPROVE_S = 0.1  # seconds of or-opt on each new LP-guided walk
_SEARCH_SHARE = 0.05  # share of the time the iterated or-opt on the first walk may take (no windows)
_SEARCH_MAX_S = 3.0  # and its most seconds
_SEARCH_ROUNDS = 100  # kicks and descents per kernel call between clock checks
_NO_ARC = 1e15  # the cost the search kernels give an arc that cannot be used


def accepts(problem: MissionProblem) -> bool:
    """Whether :func:`solve_mission_bc` solves ``problem``: the ``cost`` objective, every waypoint
    mandatory, a fixed end (windows, service, precedence and a budget allowed).

    Examples
    --------
    >>> from mustpass.solvers.missions.problem import problem_from_matrix
    >>> accepts(problem_from_matrix([[0, 1, 2], [1, 0, 1], [2, 1, 0]], mandatory=[1]))
    True
    >>> accepts(problem_from_matrix([[0, 1, 2], [1, 0, 1], [2, 1, 0]], optional=[1]))
    False
    """
    T = problem.T
    return (problem.objective == "cost" and not problem.open_end and not bool(problem.optional.any())
            and bool(problem.mandatory[1:T - 1].all()))


@dataclass
class _Prep:
    """What preprocessing derives from a problem (see the module's Notes)."""

    T: int
    tol: float
    before: np.ndarray  # (T, T) bool: before[a, b], a is served before b (transitively closed)
    E: np.ndarray  # lower bounds on the start of service
    L: np.ndarray  # upper bounds on the start of service
    arcs: np.ndarray  # (T, T) bool: usable arcs
    pairs: list[tuple[int, int]] = field(default_factory=list)  # the transitive reduction, waypoints only


def _closure(M: np.ndarray) -> np.ndarray:
    D = M.copy()
    np.fill_diagonal(D, 0.0)
    for k in range(D.shape[0]):
        np.minimum(D, D[:, k:k + 1] + D[k:k + 1, :], out=D)
    return D


def _close(P: np.ndarray) -> np.ndarray:
    P = P.copy()
    for k in range(P.shape[0]):
        P |= P[:, k:k + 1] & P[k:k + 1, :]
    return P


def _prepare(p: MissionProblem) -> _Prep | str:
    """The preprocessed model, or why the mission is infeasible."""
    T, end = p.T, p.T - 1
    C, Tm = p.cost, p.time
    fin = np.isfinite(C) & np.isfinite(Tm)
    np.fill_diagonal(fin, False)
    mags = [abs(float(p.start_time)), 1.0]
    for a in (Tm[fin], p.service, p.earliest, p.latest, C[fin]):
        f = np.abs(a[np.isfinite(a)])
        if f.size:
            mags.append(float(f.max()))
    tol = 1e-9 * max(mags) * T
    P = np.zeros((T, T), dtype=bool)
    for a, b in p.precedence:
        a, b = int(a), int(b)
        if a == 0:
            continue
        if a == b or b == 0 or a == end:
            return f"precedence ({a}, {b}) can never hold"
        P[a, b] = True
    P[0, 1:] = True
    P[:end, end] = True
    W = np.where(fin, Tm + p.service[:, None], np.inf)
    D = _closure(W)
    E = p.earliest.astype(float).copy()
    L = p.latest.astype(float).copy()
    E[0] = max(float(p.start_time), float(p.earliest[0]))
    for v in range(1, T):
        if not math.isfinite(D[0, v]) or not math.isfinite(D[v, end]):
            return f"terminal {v} lies on no walk from the start to the end"
    E = np.maximum(E, E[0] + D[0, :])  # finite: every terminal is reachable
    E[0] = max(float(p.start_time), float(p.earliest[0]))
    with np.errstate(invalid="ignore"):
        L = np.minimum(L, L[end] - D[:, end])
    for _ in range(T + 2):
        P = _close(P)
        if P.diagonal().any():
            v = int(np.flatnonzero(P.diagonal())[0])
            return f"terminal {v} must be served before itself (a precedence cycle, windows included)"
        E_new = np.maximum(E, np.max(np.where(P, E[:, None] + D, -np.inf), axis=0))
        E_new[0] = E[0]
        with np.errstate(invalid="ignore"):  # inf - inf: no path from a to b, so -inf
            back = np.where(np.isfinite(D), L[None, :] - D, -np.inf)
        L_new = np.minimum(L, np.min(np.where(P, back, np.inf), axis=1))
        bad = np.flatnonzero(E_new > L_new + tol)
        if bad.size:
            v = int(bad[0])
            return f"terminal {v} cannot be served within its window"
        # j cannot precede i when E[j] + D[j, i] > L[i]: then i comes before j
        cannot = (E_new[:, None] + D) > L_new[None, :] + tol  # cannot[j, i]
        forced = cannot.T.copy()  # forced[i, j]: i before j
        np.fill_diagonal(forced, False)
        forced[:, 0] = forced[end, :] = False
        # both impossible: neither order works
        both = forced & forced.T
        if both.any():
            i, j = (int(v) for v in np.argwhere(both)[0])
            return f"terminals {i} and {j} cannot both be served within their windows in either order"
        stable = (np.array_equal(E_new, E) and np.array_equal(L_new, L) and not (forced & ~P).any())
        E, L = E_new, L_new
        P |= forced
        if stable:
            break
    P = _close(P)
    if P.diagonal().any():
        v = int(np.flatnonzero(P.diagonal())[0])
        return f"terminal {v} must be served before itself (a precedence cycle, windows included)"
    Pi = P.astype(np.int64)
    between = (Pi @ Pi) > 0  # some k lies between i and j
    arcs = fin.copy()
    arcs[:, 0] = False
    arcs[end, :] = False
    if T > 2:
        arcs[0, end] = False
    arcs &= ~P.T  # j before i: no arc i -> j
    arcs &= ~between
    with np.errstate(invalid="ignore"):
        arcs &= ~(E[:, None] + p.service[:, None] + Tm > L[None, :] + tol)
    out_deg = arcs.sum(axis=1)
    in_deg = arcs.sum(axis=0)
    for v in range(T):
        if v < end and out_deg[v] == 0:
            return f"terminal {v} has no leg left to leave it by"
        if v > 0 and in_deg[v] == 0:
            return f"terminal {v} has no leg left to reach it by"
    inner = P.copy()
    inner[0, :] = False
    inner[:, end] = False
    reduction = inner & ~((inner.astype(np.int64) @ inner.astype(np.int64)) > 0)
    pairs = [(int(a), int(b)) for a, b in np.argwhere(reduction)]
    return _Prep(T=T, tol=tol, before=P, E=E, L=L, arcs=arcs, pairs=pairs)


def _scale(C: np.ndarray) -> int:
    """``10**k`` (``k <= 4``) that makes every finite cost integral, or 0."""
    vals = C[np.isfinite(C)]
    for k in range(5):
        s = 10.0**k
        if np.all(np.abs(vals * s - np.round(vals * s)) <= 1e-9 * np.maximum(1.0, np.abs(vals * s))):
            return int(s)
    return 0


def _improve(p: MissionProblem, order: list[int], stop: float) -> list[int]:
    """Or-opt on a feasible walk: move a run of 1 to 3 waypoints elsewhere while that lowers the cost
    and :func:`evaluate_order` accepts the result (first improvement, until ``stop``)."""
    C = np.where(np.isfinite(p.cost), p.cost, 1e300)
    best = list(order)
    value = evaluate_order(p, best).value
    if value is None:
        return best
    improved = True
    while improved and time.perf_counter() < stop:
        improved = False
        n = len(best)
        for length in (1, 2, 3):
            for i in range(1, n - length):
                seg = best[i:i + length]
                rest = best[:i] + best[i + length:]
                r = np.asarray(rest)
                gain = C[best[i - 1], seg[0]] + C[seg[-1], best[i + length]] - C[best[i - 1], best[i + length]]
                add = C[r[:-1], seg[0]] + C[seg[-1], r[1:]] - C[r[:-1], r[1:]]
                for j in np.flatnonzero(add < gain - 1e-9 * max(1.0, abs(value))).tolist():
                    if j == i - 1:
                        continue
                    cand = rest[:j + 1] + seg + rest[j + 1:]
                    check = evaluate_order(p, cand)
                    if check.feasible and check.value < value - 1e-9 * max(1.0, abs(value)):
                        best, value, improved = cand, check.value, True
                        break
                if improved or time.perf_counter() >= stop:
                    break
            if improved or time.perf_counter() >= stop:
                break
    return best


def _plain(p: MissionProblem) -> bool:
    """No window binds the walk's order (precedence alone): its cost is all that or-opt must keep low."""
    return not (np.isfinite(p.latest).any() or np.isfinite(p.earliest[1:]).any())


def _search_costs(p: MissionProblem, prep: _Prep) -> np.ndarray:
    return np.where(prep.arcs & np.isfinite(p.cost), p.cost, _NO_ARC).astype(np.float64)


def _greedy_walk(p: MissionProblem, prep: _Prep, score: np.ndarray) -> list[int] | None:
    """A walk built from the start over the usable arcs: next, among the terminals whose
    predecessors are served and whose window is still open, the one of the largest ``score[u, v]``;
    ``None`` at a dead end (the leg into the end is left to :func:`evaluate_order`)."""
    T, end = prep.T, prep.T - 1
    E, L, tol = prep.E, prep.L, prep.tol
    pending = prep.before.sum(axis=0).astype(np.int64)  # unserved predecessors
    served = np.zeros(T, dtype=bool)
    served[0] = True
    pending -= prep.before[0].astype(np.int64)
    order = [0]
    t = E[0]
    for _ in range(T - 2):
        u = order[-1]
        ok = prep.arcs[u] & ~served & (pending == 0)
        ok[end] = False
        cand = np.flatnonzero(ok)
        if cand.size == 0:
            return None
        starts = np.maximum(t + p.service[u] + p.time[u, cand], E[cand] - tol)
        fits = starts <= L[cand] + tol
        if not fits.any():
            return None
        cand, starts = cand[fits], starts[fits]
        i = int(np.argmax(score[u, cand]))
        v = int(cand[i])
        t = float(starts[i])
        order.append(v)
        served[v] = True
        pending -= prep.before[v].astype(np.int64)
    order.append(end)
    return order


def _search(p: MissionProblem, prep: _Prep, order: list[int] | None, stop: float) -> list[int] | None:
    """``order`` (or a cheapest-next walk) improved by iterated or-opt until ``stop``; the walk
    returned is re-checked by :func:`evaluate_order` and costs no more than ``order``."""
    if order is None:  # the cheapest next terminal each time
        order = _greedy_walk(p, prep, -np.where(np.isfinite(p.cost), p.cost, 0.0))
        if order is None or not evaluate_order(p, order).feasible:
            return None
    start = evaluate_order(p, order)
    if not start.feasible:
        return order
    C = _search_costs(p, prep)
    best = np.array(order, dtype=np.int64)
    eps = 1e-9 * max(1.0, abs(float(start.value)))
    seed = 0
    while True:
        bc_kernel.iterated_moves(C, prep.before, best, _SEARCH_ROUNDS, 3, 3, eps, seed)
        seed += 1
        if time.perf_counter() >= stop:
            break
    got = best.tolist()
    check = evaluate_order(p, got)
    return got if check.feasible and check.value <= start.value else order


class _Model:
    """SCIP over the usable arcs of a preprocessed mission, with the cut routines."""

    def __init__(self, p: MissionProblem, prep: _Prep, deadline: float | None, log: bool,
                 times: bool = True) -> None:
        self.p = p
        self.prep = prep
        self.deadline = deadline
        T = prep.T
        self.T = T
        tails, heads = np.nonzero(prep.arcs)
        self.tails = tails.astype(np.int64)
        self.heads = heads.astype(np.int64)
        n = self.tails.size
        self.index = np.full((T, T), -1, dtype=np.int64)
        self.index[self.tails, self.heads] = np.arange(n)
        self.scale = _scale(p.cost[self.tails, self.heads])
        self.extra: dict[str, Any] = {"subtour_cuts": 0, "precedence_cuts": 0, "path_cuts": 0, "nogood_cuts": 0,
                                      "separation_s": 0.0, "columns": int(n), "cost_scale": self.scale,
                                      "heuristic_walks": 0}
        pa = np.array([a for a, _ in prep.pairs], dtype=np.int64)
        pb = np.array([b for _, b in prep.pairs], dtype=np.int64)
        self.pa, self.pb = pa, pb
        self.timed = bool(np.isfinite(prep.L).any())
        self.times: list[Any] = []
        self.last_node = -1
        self.pending: list[int] | None = None  # a walk to offer after the root
        self.search_costs = _search_costs(p, prep) if _plain(p) else None  # the or-opt kernel's, no windows
        m = Model()
        if not log:
            m.hideOutput()
        m.setPresolve(SCIP_PARAMSETTING.OFF)
        m.setParam("timing/clocktype", 2)
        m.setParam("misc/allowstrongdualreds", False)
        m.setParam("misc/allowweakdualreds", False)
        m.setParam("presolving/maxrestarts", 0)
        m.setParam("limits/gap", 0.0)
        m.setParam("lp/threads", 1)
        obj = p.cost[self.tails, self.heads].astype(float)
        if self.scale:
            obj = np.round(obj * self.scale)
        self.vars = [m.addVar(name=f"x{c}", vtype="B", obj=float(obj[c])) for c in range(n)]
        xs = self.vars
        outs: list[list[int]] = [[] for _ in range(T)]
        ins: list[list[int]] = [[] for _ in range(T)]
        for c, (a, b) in enumerate(zip(self.tails.tolist(), self.heads.tolist())):
            outs[a].append(c)
            ins[b].append(c)
        for v in range(T - 1):
            m.addCons(quicksum(xs[c] for c in outs[v]) == 1, name=f"out{v}")
        for v in range(1, T):
            m.addCons(quicksum(xs[c] for c in ins[v]) == 1, name=f"in{v}")
        for c, (a, b) in enumerate(zip(self.tails.tolist(), self.heads.tolist())):
            r = self.index[b, a]
            if a < b and r >= 0:
                m.addCons(xs[c] + xs[r] <= 1, name=f"two{a}_{b}")
        if self.timed and math.isfinite(prep.L[T - 1]):
            # the walk's duration: arrival at the end >= E[0] + sum of service and travel on its legs
            dur = p.service[self.tails] + p.time[self.tails, self.heads]
            m.addCons(quicksum(float(dur[c]) * xs[c] for c in range(n)) <= float(prep.L[T - 1] - prep.E[0]) + prep.tol,
                      name="duration")
        if times and self.timed:
            self._add_times(m)
        if p.budget is not None:
            m.addCons(quicksum(float(p.cost[a, b]) * xs[c] for c, (a, b) in
                               enumerate(zip(self.tails.tolist(), self.heads.tolist())))
                      <= float(p.budget) + prep.tol, name="budget")
        if self.scale:
            m.setObjIntegral()
        self.handler = _Handler(self)
        m.includeConshdlr(self.handler, "missioncuts", "subtour, precedence and infeasible-path cuts",
                          sepapriority=1_000_000, enfopriority=-1, chckpriority=-1, sepafreq=1, propfreq=-1,
                          eagerfreq=-1, maxprerounds=0, delaysepa=False, delayprop=False, needscons=False)
        self.m = m
        self.tvars: list[Any] = []

    def _add_times(self, m: Model) -> None:
        """Start-of-service variables ``t[v]`` in ``[E[v], L[v]]`` and, per arc, ``t[j] >= t[i] +
        service[i] + time[i, j] - M (1 - x_ij)`` with ``M = L[i] + service[i] + time[i, j] - E[j]``
        (no row when ``M <= 0``: the bound holds anyway). Every walk that :func:`evaluate_order` accepts
        meets them with its own schedule."""
        p, prep = self.p, self.prep
        E, L, tol = prep.E, prep.L, prep.tol
        t = [m.addVar(name=f"t{v}", vtype="C", lb=float(E[v]) - tol,
                      ub=float(max(L[v], E[v])) + tol if math.isfinite(L[v]) else None) for v in range(self.T)]
        for c, (a, b) in enumerate(zip(self.tails.tolist(), self.heads.tolist())):
            d = float(p.service[a] + p.time[a, b])
            M = float(L[a]) + d - float(E[b])
            if not math.isfinite(M) or M <= tol:  # no window to carry, or the bound holds anyway
                continue
            m.addCons(t[b] - t[a] - M * self.vars[c] >= d - M, name=f"time{a}_{b}")
        self.times = t

    # ----- points and walks

    def values(self, sol: Any) -> np.ndarray:
        m = self.m
        if sol is None and self.tvars:
            return np.fromiter((v.getLPSol() for v in self.tvars), dtype=np.float64, count=len(self.tvars))
        return np.array([m.getSolVal(sol, v) for v in (self.tvars or self.vars)], dtype=np.float64)

    def walk(self, x: np.ndarray) -> tuple[list[int], list[np.ndarray]] | None:
        """The path from the start and the cycles (node masks) of an integral point."""
        T = self.T
        nxt = np.full(T, -1, dtype=np.int64)
        for c in np.flatnonzero(x > 0.5):
            nxt[self.tails[c]] = self.heads[c]
        seen = np.zeros(T, dtype=bool)
        path = [0]
        seen[0] = True
        while path[-1] != T - 1:
            v = int(nxt[path[-1]])
            if v < 0 or seen[v]:
                return None
            seen[v] = True
            path.append(v)
        cycles = []
        for s in range(T):
            if seen[s]:
                continue
            S = np.zeros(T, dtype=bool)
            v = s
            while True:
                if v < 0 or seen[v]:
                    return None
                if S[v]:
                    break
                S[v] = True
                v = int(nxt[v])
            if v != s:  # a tail into a cycle: not a 1-in-1-out point
                return None
            seen |= S
            cycles.append(S)
        return path, cycles

    # ----- cut finding

    def precedence_violation(self, path: list[int]) -> np.ndarray | None:
        """The prefix set before ``a`` of a pair ``(a, b)`` that ``path`` serves in the wrong order."""
        pos = np.empty(self.T, dtype=np.int64)
        pos[np.asarray(path)] = np.arange(len(path))
        P = self.prep.before
        wrong = P & (pos[:, None] > pos[None, :])
        if not wrong.any():
            return None
        a, _ = (int(v) for v in np.argwhere(wrong)[0])
        S = np.zeros(self.T, dtype=bool)
        S[np.asarray(path[:pos[a]])] = True
        return S

    def infeasible_subpath(self, path: list[int]) -> list[int] | None:
        """The shortest sub-path ending where the walk's schedule first breaks a bound, that breaks a
        bound however early it starts."""
        p, prep = self.p, self.prep
        E, L, tol = prep.E, prep.L, prep.tol
        serv, Tm = p.service, p.time
        t = E[0]
        fail = -1
        for k in range(1, len(path)):
            u, v = path[k - 1], path[k]
            t = max(t + serv[u] + Tm[u, v], E[v] - tol)
            if t > L[v] + tol:
                fail = k
                break
            t = max(t, E[v] - tol)
        if fail < 0:
            return None
        for i in range(fail - 1, -1, -1):
            t = E[path[i]] - tol if i else E[0]
            for k in range(i + 1, fail + 1):
                u, v = path[k - 1], path[k]
                t = max(t + serv[u] + Tm[u, v], E[v] - tol)
                if t > L[v] + tol:
                    return path[i:k + 1]
        return path[:fail + 1]

    def tournament(self, sub: list[int]) -> np.ndarray:
        cols = [self.index[u, v] for i, u in enumerate(sub) for v in sub[i + 1:]]
        return np.array([c for c in cols if c >= 0], dtype=np.int64)

    def fractional_paths(self, x: np.ndarray) -> list[list[int]]:
        """Infeasible paths of the support whose arcs' slack ``sum (1 - x)`` is below 1 (their plain
        cut is violated), each stopped where its schedule first breaks a bound."""
        if not self.timed:
            return []
        T = self.T
        on = np.flatnonzero(x > _EPS)
        succ: list[list[tuple[int, float]]] = [[] for _ in range(T)]
        for c in on.tolist():
            succ[int(self.tails[c])].append((int(self.heads[c]), 1.0 - float(x[c])))
        p, prep = self.p, self.prep
        E, L, tol, serv, Tm = prep.E, prep.L, prep.tol, p.service, p.time
        out: list[list[int]] = []
        budget = [20_000]  # extensions per call

        def grow(path: list[int], t: float, slack: float) -> None:
            u = path[-1]
            for v, sl in succ[u]:
                if slack + sl >= 1.0 - _VIOLATION or v in path or budget[0] <= 0 or len(out) >= _CUTS_PER_ROUND:
                    continue
                budget[0] -= 1
                tv = max(t + serv[u] + Tm[u, v], E[v] - tol)
                path.append(v)
                if tv > L[v] + tol:
                    out.append(list(path))
                else:
                    grow(path, tv, slack + sl)
                path.pop()

        for s in range(T - 1):
            if succ[s]:
                grow([s], E[s] - tol if s else E[0], 0.0)
        return out

    # ----- rows

    def add_row(self, cols: np.ndarray, lhs: float | None, rhs: float | None, x: np.ndarray, force: bool,
                kind: str) -> str:
        """``lhs <= sum x[cols] <= rhs`` as a global cut when ``x`` violates it: ``"cutoff"``,
        ``"added"`` or ``"skip"``."""
        val = float(x[cols].sum()) if cols.size else 0.0
        margin = 1e-6 if force else _VIOLATION
        if (lhs is None or val >= lhs - margin) and (rhs is None or val <= rhs + margin):
            return "skip"
        infeasible = add_cut(self.m, kind, ((self.tvars[c], 1.0) for c in cols.tolist()), lhs, rhs, force)
        self.extra[f"{kind}_cuts"] += 1
        return "cutoff" if infeasible else "added"

    def out_of(self, S: np.ndarray) -> np.ndarray:
        return np.flatnonzero(S[self.tails] & ~S[self.heads])

    def into(self, S: np.ndarray) -> np.ndarray:
        return np.flatnonzero(~S[self.tails] & S[self.heads])

    def subtour_rows(self, S: np.ndarray) -> list[np.ndarray]:
        """The columns of the lifted subtour cuts of ``S`` (without the start), each ``>= 1``.

        The walk enters ``S`` a first time by an arc ``u -> v``: ``u`` is no successor of a
        terminal of ``S`` and neither is ``v`` (both come before every other terminal of ``S``). With
        the end outside ``S`` it leaves ``S`` a last time by ``v -> u``: neither is a predecessor of a
        terminal of ``S``. Without precedence both are ``x(delta-(S)) >= 1``."""
        P = self.prep.before
        succ = P[S].any(axis=0)
        pred = P[:, S].any(axis=1)
        t, h = self.tails, self.heads
        rows = [np.flatnonzero(~S[t] & S[h] & ~succ[t] & ~succ[h])]
        if not S[self.T - 1]:
            rows.append(np.flatnonzero(S[t] & ~S[h] & ~pred[t] & ~pred[h]))
        return rows

    def separate(self, x: np.ndarray, force: bool) -> str:
        """Cuts violated by a fractional point: ``"cutoff"``, ``"added"`` or ``"none"``."""
        added = False
        cap = np.zeros((self.T, self.T))
        on = x > _EPS
        cap[self.tails[on], self.heads[on]] = x[on]
        sets = np.zeros((self.T, self.T), dtype=np.bool_)
        k = bc_kernel.subtour_cuts(cap, 1.0 - _VIOLATION, sets)
        for S in sets[:k]:
            for cols in self.subtour_rows(S):
                r = self.add_row(cols, 1.0, None, x, force, "subtour")
                if r == "cutoff":
                    return r
                added |= r == "added"
        if added:
            return "added"
        if self.pa.size:
            sets = np.zeros((_CUTS_PER_ROUND, self.T), dtype=np.bool_)
            k = bc_kernel.precedence_cuts(cap, self.pa, self.pb, 2.0 - _VIOLATION, sets)
            for S in sets[:k]:
                r = self.add_row(self.out_of(S), 2.0, None, x, force, "precedence")
                if r == "cutoff":
                    return r
                added |= r == "added"
        for sub in self.fractional_paths(x):
            r = self.add_row(self.tournament(sub), None, float(len(sub) - 2), x, force, "path")
            if r == "cutoff":
                return r
            added |= r == "added"
        return "added" if added else "none"

    def enforce_integral(self, x: np.ndarray) -> str:
        """Cuts violated by an integral point: ``"feasible"``, ``"cutoff"``, ``"added"``."""
        w = self.walk(x)
        if w is None:
            return "infeasible"
        path, cycles = w
        if cycles:
            res = "infeasible"
            for S in cycles:
                for cols in self.subtour_rows(S):
                    r = self.add_row(cols, 1.0, None, x, True, "subtour")
                    if r == "cutoff":
                        return r
                    if r == "added":
                        res = "added"
            return res
        S = self.precedence_violation(path)
        if S is not None:
            r = self.add_row(self.out_of(S), 2.0, None, x, True, "precedence")
            if r != "skip":
                return r
        sub = self.infeasible_subpath(path) if self.timed else None
        if sub is not None:
            r = self.add_row(self.tournament(sub), None, float(len(sub) - 2), x, True, "path")
            if r != "skip":
                return r
        if S is None and evaluate_order(self.p, path).feasible:
            return "feasible"
        cols = np.array([self.index[u, v] for u, v in itertools.pairwise(path)], dtype=np.int64)
        r = self.add_row(cols, None, float(len(cols) - 1), x, True, "nogood")
        return "infeasible" if r == "skip" else r

    def feasible(self, x: np.ndarray) -> bool:
        if np.any(np.abs(x - np.round(x)) > _EPS):
            return False
        w = self.walk(x)
        if w is None or w[1]:
            return False
        return evaluate_order(self.p, w[0]).feasible

    # ----- running

    def _solution(self, order: list[int]) -> Any:
        """A SCIP solution for the walk ``order`` (``None`` when it leaves the model's arcs or fails
        :func:`evaluate_order`)."""
        cols = [int(self.index[u, v]) for u, v in itertools.pairwise(order)]
        if any(c < 0 for c in cols):
            return None
        check = evaluate_order(self.p, order)
        if not check.feasible:
            return None
        m = self.m
        sol = m.createSol()
        for c in cols:
            m.setSolVal(sol, self.vars[c], 1.0)
        if self.times:
            for v, _, start, _ in check.schedule:
                m.setSolVal(sol, self.times[v], float(start))
        return sol

    def add_order(self, order: list[int]) -> bool:
        """Give SCIP the walk ``order`` before the solve; whether it was taken."""
        sol = self._solution(order)
        return sol is not None and bool(self.m.addSol(sol, free=True))

    def try_order(self, order: list[int]) -> bool:
        """Offer the walk ``order`` to SCIP during the solve; whether it was taken."""
        sol = self._solution(order)
        if sol is None:
            return False
        ok = bool(self.m.trySol(sol, free=True))
        self.extra["heuristic_walks"] += int(ok)
        return ok

    def offer_walk(self, walk: list[int], node: int) -> None:
        """Offer an LP-guided walk, improved by or-opt when it beats the incumbent (or every tenth
        node, when it comes within 5 % of it)."""
        check = evaluate_order(self.p, walk)
        if not check.feasible:
            return
        best = self.best_value()
        self.try_order(walk)
        if check.value < best:
            self.try_order(self.polish(walk, check.value, 3 * _IMPROVE_S))
        elif node % 10 == 0 and check.value < 1.05 * best:
            self.try_order(self.polish(walk, check.value, _IMPROVE_S))

    def polish(self, walk: list[int], value: float, seconds: float) -> list[int]:
        """``walk`` (of cost ``value``) after or-opt: the kernel's descent without windows, else
        :func:`_improve`."""
        if self.search_costs is None:
            return _improve(self.p, walk, time.perf_counter() + seconds)
        o = np.array(walk, dtype=np.int64)
        bc_kernel.run_moves(self.search_costs, self.prep.before, o, 3, 1e-9 * max(1.0, abs(value)), np.empty_like(o))
        got = o.tolist()
        return got if evaluate_order(self.p, got).feasible else walk

    def best_value(self) -> float:
        m = self.m
        if m.getNSols() == 0:
            return math.inf
        v = float(m.getSolObjVal(m.getBestSol()))
        return v / self.scale if self.scale else v

    def greedy(self, x: np.ndarray) -> list[int] | None:
        """A walk built from the start by the LP's arcs (:func:`_greedy_walk`): next, the terminal
        on the largest ``x`` (ties: the cheapest)."""
        xv = np.zeros((self.T, self.T))
        xv[self.tails, self.heads] = x
        return _greedy_walk(self.p, self.prep, xv - 1e-9 * np.where(np.isfinite(self.p.cost), self.p.cost, 0.0))

    def solve(self) -> None:
        m = self.m
        if self.deadline is not None:
            m.setParam("limits/time", max(0.0, self.deadline - time.perf_counter()))
        m.optimize()

    def best_order(self) -> list[int] | None:
        m = self.m
        if m.getNSols() == 0:
            return None
        sol = m.getBestSol()
        x = np.array([m.getSolVal(sol, v) for v in self.vars])
        w = self.walk(x)
        if w is None or w[1]:
            return None
        return w[0]

    def dual_bound(self) -> float:
        b = float(self.m.getDualbound())
        if not math.isfinite(b) or abs(b) >= 1e19:
            return -math.inf
        if self.scale:
            return math.ceil(b - 1e-6) / self.scale
        return b


class _Handler(Conshdlr):
    """The lazy rows of :class:`_Model`: check, enforcement (LP and pseudo points) and separation."""

    def __init__(self, mm: _Model) -> None:
        self.mm = mm

    def consinitsol(self, constraints):
        mm, m = self.mm, self.model
        mm.tvars = [m.getTransformedVar(v) for v in mm.vars]

    def conscheck(self, constraints, solution, checkintegrality, checklprows, printreason, completely):
        ok = self.mm.feasible(self.mm.values(solution))
        return {"result": SCIP_RESULT.FEASIBLE if ok else SCIP_RESULT.INFEASIBLE}

    def consenfolp(self, constraints, nusefulconss, solinfeasible):
        mm = self.mm
        x = mm.values(None)
        t0 = time.perf_counter()
        if np.all(np.abs(x - np.round(x)) <= _EPS):
            r = mm.enforce_integral(x)
        else:
            r = mm.separate(x, force=True)
            r = {"none": "infeasible"}.get(r, r)
        mm.extra["separation_s"] += time.perf_counter() - t0
        return {"result": {"feasible": SCIP_RESULT.FEASIBLE, "cutoff": SCIP_RESULT.CUTOFF,
                           "added": SCIP_RESULT.SEPARATED, "infeasible": SCIP_RESULT.INFEASIBLE}[r]}

    def consenfops(self, constraints, nusefulconss, solinfeasible, objinfeasible):
        ok = self.mm.feasible(self.mm.values(None))
        return {"result": SCIP_RESULT.FEASIBLE if ok else SCIP_RESULT.INFEASIBLE}

    def conssepalp(self, constraints, nusefulconss):
        mm = self.mm
        t0 = time.perf_counter()
        x = mm.values(None)
        if np.all(np.abs(x - np.round(x)) <= _EPS):
            r = mm.enforce_integral(x)
            r = {"feasible": "none", "infeasible": "none"}.get(r, r)
        else:
            r = mm.separate(x, force=False)
            node = self.model.getCurrentNode().getNumber()
            if node != mm.last_node:  # once per node: a walk guided by the LP
                mm.last_node = node
                if node > 1 and mm.pending is not None:
                    mm.extra["start_accepted"] = mm.try_order(mm.pending)
                    mm.pending = None
                w = mm.greedy(x)
                if w is not None:
                    mm.offer_walk(w, node)
        mm.extra["separation_s"] += time.perf_counter() - t0
        return {"result": {"none": SCIP_RESULT.DIDNOTFIND, "cutoff": SCIP_RESULT.CUTOFF,
                           "added": SCIP_RESULT.SEPARATED}[r]}

    def conslock(self, constraint, locktype, nlockspos, nlocksneg):
        pass


def _result(p: MissionProblem, status: str, order: list[int] | None, bound: float | None, message: str,
            extra: dict[str, Any], nodes: int = 0) -> MissionResult:
    """The result, with ``order`` re-checked by :func:`evaluate_order` (its value reported)."""
    if status == "infeasible":
        return MissionResult("infeasible", message=message, extra=extra, nodes=nodes)
    value = None
    if order is not None:
        check = evaluate_order(p, order)
        if check.feasible:
            value = check.value
        else:
            order = None
    if order is None:
        return MissionResult("unknown", bound=bound, message=message or "no walk found", extra=extra, nodes=nodes)
    if bound is not None:
        bound = min(bound, value)
    if status == "optimal":
        tol = 1e-6 * max(1.0, abs(value))
        if bound is None or value > bound + tol:
            status = "feasible"
            message = message or "the walk does not meet the proved bound"
        else:
            bound = value
    return MissionResult(status, order=order, value=value, bound=bound, message=message, extra=extra, nodes=nodes)


def solve_mission_bc(problem: MissionProblem, *, deadline: float | None = None, warm: str = "dp",
                     times: bool = True, log: bool = False) -> MissionResult:
    """Branch and cut with SCIP for a cost mission on mandatory waypoints (see the module's Notes).

    Parameters
    ----------
    deadline:
        ``time.perf_counter()`` value to stop at: the best walk found is returned with SCIP's bound
        (``feasible``), or ``unknown`` without a walk.
    warm:
        ``"dp"``: a first walk from a short run of the label-setting engine (15 % of the time, at most
        9 s; it returns at once when that run proves), offered to SCIP once the root is done;
        ``"none"``: SCIP alone.
    times:
        Start-of-service variables with big-M rows per arc (besides the infeasible-path cuts), when
        the mission has windows.
    log:
        SCIP's output.

    Examples
    --------
    >>> from mustpass.solvers.missions.problem import problem_from_matrix
    >>> p = problem_from_matrix([[0, 1, 5, 9], [1, 0, 1, 5], [5, 1, 0, 1], [9, 5, 1, 0]],
    ...                         mandatory=[1, 2], windows={1: (6, 9), 2: (0, 5)})
    >>> r = solve_mission_bc(p, warm="none")
    >>> r.status, r.order, r.value
    ('optimal', [0, 2, 1, 3], 11.0)
    """
    if not accepts(problem):
        raise MustpassError("the bc engine takes the cost objective with every waypoint mandatory and a fixed end")
    if warm not in ("dp", "none"):
        raise MustpassError(f"warm must be 'dp' or 'none', not {warm!r}")
    t0 = time.perf_counter()
    T = problem.T
    extra: dict[str, Any] = {}
    if T <= 3:
        order = list(range(T))
        check = evaluate_order(problem, order)
        extra["time_s"] = time.perf_counter() - t0
        if not check.feasible:
            return MissionResult("infeasible", message=check.reason, extra=extra)
        return MissionResult("optimal", order=order, value=check.value, bound=check.value, extra=extra)
    prep = _prepare(problem)
    extra["prepare_s"] = time.perf_counter() - t0
    if isinstance(prep, str):
        extra["time_s"] = time.perf_counter() - t0
        return MissionResult("infeasible", message=prep, extra=extra)
    first: list[int] | None = None
    if warm == "dp":
        from mustpass.solvers.missions.dp import solve_mission_dp

        left = math.inf if deadline is None else deadline - time.perf_counter()
        slice_s = min(_DP_MAX_S, _DP_SHARE * left) if math.isfinite(left) else _DP_MAX_S
        try:
            r = solve_mission_dp(problem, deadline=time.perf_counter() + max(slice_s, 0.0))
        except MustpassError as exc:  # a memory limit: SCIP goes on alone
            extra["dp_error"] = str(exc)
        else:
            extra["dp_s"] = time.perf_counter() - t0 - extra["prepare_s"]
            if r.status in ("optimal", "infeasible"):
                extra["proof"] = "dp"
                extra["time_s"] = time.perf_counter() - t0
                return _result(problem, r.status, r.order, r.bound, r.message, extra, r.nodes)
            first = r.order
            extra["dp_value"] = r.value
    plain = _plain(problem)
    if plain:
        left = math.inf if deadline is None else deadline - time.perf_counter()
        search_s = min(_SEARCH_MAX_S, _SEARCH_SHARE * left) if math.isfinite(left) else _SEARCH_MAX_S
        t_search = time.perf_counter()
        found = _search(problem, prep, first, t_search + max(search_s, 0.0))
        extra["search_s"] = time.perf_counter() - t_search
        if found is not None:
            extra["search_value"] = evaluate_order(problem, found).value
            first = found
    mm = _Model(problem, prep, deadline, log, times)
    if first is not None:
        # offered once the root is done: a walk given to SCIP before the root made it slower (on
        # ESC63 187 nodes and 16 s against 1 node and 0.1 s; p43.1 15 s against 9.7 s)
        if not plain:  # without windows the search above has done or-opt already
            first = _improve(problem, first, time.perf_counter() + 5 * _IMPROVE_S)
        mm.pending = first
    extra["proof"] = "bc"
    mm.solve()
    m = mm.m
    status = m.getStatus()
    extra.update(mm.extra)
    extra.update({"scip_status": status, "tree_nodes": int(m.getNNodes()), "time_s": time.perf_counter() - t0})
    order = mm.best_order()
    if first is not None and (order is None or evaluate_order(problem, first).value
                              < evaluate_order(problem, order).value):
        order = first  # the first walk, when SCIP did not reach it
    nodes = int(m.getNNodes())
    if status == "infeasible":
        return _result(problem, "infeasible", None, None, "SCIP proved that no walk meets every constraint",
                       extra, nodes)
    bound = mm.dual_bound()
    bound_or_none = bound if math.isfinite(bound) else None
    if status == "optimal":
        return _result(problem, "optimal", order, bound_or_none, "", extra, nodes)
    msg = "time limit reached" if status in ("timelimit", "userinterrupt") else f"SCIP stopped: {status}"
    return _result(problem, "feasible", order, bound_or_none, msg, extra, nodes)


load_kernels(__name__, bc_kernel._warm)
