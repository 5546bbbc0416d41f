"""``orienteering``: exact branch and cut for missions with optional waypoints and no clock.

Orienteering (``objective="reward"``: the most reward served within the budget, ties to the lower
cost) and prize collecting (``objective="cost"``: walk cost plus the rewards left unserved), with
mandatory waypoints, a fixed or open end and the legs as the matrix gives them (directed or not).
Time windows and precedence are refused by :func:`accepts` (service times and the start time matter
only under windows, so they are ignored).

Notes
-----
The model is the node-selection formulation of Fischetti, Salazar and Toth (1998). A binary ``y[v]``
per optional waypoint (``y = 1`` for the start, the end and the mandatory waypoints), and a binary
per usable leg (finite cost and time, not into the start, not out of the end):

* directed legs: ``x[u, v]`` per leg, degree rows ``x(delta+(v)) = y[v]`` (every terminal but the
  end) and ``x(delta-(v)) = y[v]`` (every terminal but the start), the two-terminal subtours
  ``x[u, v] + x[v, u] <= y[u]`` as rows, and the cuts ``x(delta-(S)) >= y[k]`` for every set ``S``
  without the start and every ``k`` in ``S`` (a served ``k`` is reached from the start);
* legs between waypoints that go both ways at one cost: one ``x[e]`` per edge (legs out of the
  start and into the end are edges as they stand), ``x(delta(v)) = 2 y[v]`` at a waypoint and ``1``
  at the start and the end, and the cuts ``x(delta(S)) >= 2 y[k]`` for ``S`` without the start and
  the end;
* the budget row ``sum cost x <= budget + budget_slack(budget)`` (the reference's float rounding).

The cuts are added lazily by a SCIP constraint handler: on integral points by the cycles off the
start-end path; on fractional points by the weak components of the support graph that miss the
start, then exactly by a maximum flow from the start to each ``k`` (the end tied to the start on the
edge model), in :mod:`~mustpass.solvers.missions.orienteering_kernel`. An integral point without
cycles is one walk: the handler sums its legs in walk order with floats, as
:func:`~mustpass.solvers.missions.problem.evaluate_order` does, and when the sum exceeds that limit
(inside SCIP's feasibility tolerance but over the float limit) cuts that leg set off with
``x(walk) <= |walk| - 1`` (every walk using those legs costs at least as much). The budget then holds
exactly as the reference checks it.

Before the model: with ``D`` the shortest leg costs between terminals (Floyd-Warshall), an optional
waypoint ``v`` with ``D[0, v] + D[v, end] > budget`` goes, and so does a leg ``u -> v`` with
``D[0, u] + cost[u, v] + D[v, end] > budget``; a mandatory waypoint that cannot fit, or that keeps no
leg in or out, makes the mission infeasible.

Objectives (SCIP minimises). ``"cost"``: ``sum cost x + sum reward[v] (1 - y[v])``, one solve. On
the edge model with at most :data:`TREE_MAX_T` terminals, the small HiGHS branch and cut of
:mod:`~mustpass.solvers.missions.prize_lp` runs first (same model, no greedy walk: its LP points give
the walks); most such missions it proves in a few nodes, at a fraction of SCIP's set-up, and one that
passes its node limit goes on to SCIP from its best walk (``extra["tree_stopped"]``).
``"reward"``, two solves of one model: first ``-sum reward[v] y[v]`` alone, which proves the best
reward ``R`` (SCIP finds the objective integral when the rewards are, and prunes a node whose bound
falls below the next integer); then ``sum cost x`` subject to ``sum reward[v] y[v] >= R`` (less a
relative ``1e-9`` for the float sums), which finds the cheapest walk serving ``R``, started from the
first solve's walk. A first walk for the first solve comes from
greedy insertion (three ratios of reward to added cost), 2-opt and a drop-and-refill local search.
SCIP runs without presolve, its own separators (but for {0, 1/2}-cuts in the second solve),
propagators and its costlier primal heuristics, branches on ``y`` first, and uses steepest-edge
pricing: each of these was faster on the Tsiligirides sets.

Result: the order of SCIP's best walk, re-checked with ``evaluate_order``, whose value is reported.
``"optimal"`` when SCIP proves it (with ``"reward"``, when the first solve does; a second solve cut
short by the deadline leaves its best walk at the proved reward and says so in ``message``);
``"infeasible"`` when SCIP or the reductions prove no walk exists; else ``"feasible"`` with a proved
bound (an upper bound on the reward, a lower bound on the cost), or ``"unknown"`` without a walk by
the deadline.

Example::

    from mustpass.solvers.missions.problem import problem_from_matrix
    C = [[0, 2, 2, 3], [2, 0, 1, 2], [2, 1, 0, 2], [3, 2, 2, 0]]
    p = problem_from_matrix(C, optional={1: 5.0, 2: 4.0}, objective="reward", budget=5)
    r = solve_orienteering(p)
    r.status, r.order, r.value       # "optimal", [0, 1, 2, 3], 9.0
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import time
from typing import Any

import numpy as np

from mustpass.errors import SolverError
from mustpass.solvers.missions.legs import EPS as _EPS
from mustpass.solvers.missions.legs import Legs
from mustpass.solvers.missions.problem import (
    MissionProblem,
    MissionResult,
    budget_slack,
    evaluate_order,
    shortest_legs,
)
from mustpass.solvers.scip_rows import add_cut

__all__ = ["accepts", "solve_orienteering"]

#: Relative slack over the reference's budget limit in the reductions (the exact check is the handler's).
_BUDGET_SLACK = 1e-9
#: SCIP's primal heuristics that cost more than they found on the Tsiligirides sets (the first walk
#: comes from the greedy insertion; the others stay on).
_HEURISTICS_OFF = ("randrounding", "feaspump", "conflictdiving", "farkasdiving", "alns", "rens", "shifting",
                   "locks")
#: Relative slack of the reward row of the second phase (float sums of the rewards).
_REWARD_TOL = 1e-9
#: Most terminals for which prize collecting on edges tries the HiGHS tree before SCIP.
TREE_MAX_T = 48


def accepts(problem: MissionProblem) -> bool:
    """Whether :func:`solve_orienteering` takes ``problem``: objective ``"reward"`` or ``"cost"``, no
    finite time window and no precedence (service times and the start time only matter under windows).

    Examples
    --------
    >>> from mustpass.solvers.missions.problem import problem_from_matrix
    >>> accepts(problem_from_matrix([[0, 1], [1, 0]], objective="reward", budget=3))
    True
    >>> accepts(problem_from_matrix([[0, 1, 2], [1, 0, 1], [2, 1, 0]], mandatory=[1], windows={1: (0, 5)}))
    False
    """
    if not isinstance(problem, MissionProblem):
        return False
    return (problem.objective in ("reward", "cost") and not problem.precedence
            and not problem.has_windows)




def _symmetric(p: MissionProblem, leg: np.ndarray) -> bool:
    """Whether the legs between waypoints go both ways at one cost (legs into the start and out of the
    end are never walked, so a leg ``0 -> v`` or ``v -> end`` is an edge as it stands)."""
    W = slice(1, p.T - 1)
    L = leg[W, W]
    if p.T < 3 or not np.array_equal(L, L.T):
        return False
    C = np.where(L, p.cost[W, W], 0.0)
    return bool(np.array_equal(C, C.T))


def _walk_cost(C: np.ndarray, order: list[int]) -> float:
    """The walk's cost summed leg by leg in walk order (as the reference sums it)."""
    c = 0.0
    for u, v in itertools.pairwise(order):
        c += float(C[u, v])
    return c


def _two_opt(C: np.ndarray, o: list[int]) -> list[int]:
    """``o`` improved by segment reversals until none shortens it (directed legs: a reversed
    segment's legs run backwards, so both directions' prefix sums serve)."""
    while len(o) >= 4:
        a = np.array(o)
        fw = np.concatenate([[0.0], np.cumsum(C[a[:-1], a[1:]])])
        bw = np.concatenate([[0.0], np.cumsum(C[a[1:], a[:-1]])])
        L = len(o)
        i = np.arange(1, L - 2)[:, None]
        j = np.arange(2, L - 1)[None, :]
        with np.errstate(invalid="ignore"):
            delta = (C[a[i - 1], a[j]] + (bw[j] - bw[i]) + C[a[i], a[j + 1]]
                     - C[a[i - 1], a[i]] - (fw[j] - fw[i]) - C[a[j], a[j + 1]])
        delta = np.where((j > i) & np.isfinite(delta), delta, 0.0)
        k = int(np.argmin(delta))
        if delta.flat[k] >= -1e-9:
            break
        bi, bj = divmod(k, delta.shape[1])
        bi, bj = bi + 1, bj + 2
        cand = o[:bi] + o[bi:bj + 1][::-1] + o[bj + 1:]
        if not _walk_cost(C, cand) < _walk_cost(C, o):
            break
        o = cand
    return o


def _greedy(p: MissionProblem, C: np.ndarray, usable: np.ndarray, seconds: float = 0.01) -> list[int] | None:
    """A first walk: the mandatory waypoints by cheapest insertion, then optional ones by the best
    ratio of reward to added cost (``"cost"``: the best gain, reward less added cost) while the budget
    holds, with 2-opt whenever nothing more fits; then a local search that drops one waypoint and
    fills again, kept when the walk gets better, for about ``seconds``. ``None`` when the mandatory
    waypoints alone break the budget or find no legs."""
    t_end = time.perf_counter() + seconds
    end = p.T - 1
    budget = math.inf if p.budget is None else float(p.budget) + budget_slack(p.budget)
    reward = p.reward.astype(float)
    prize = p.objective == "cost"
    order = [0, end]
    for v in np.flatnonzero(p.mandatory).tolist():
        a, b = np.array(order[:-1]), np.array(order[1:])
        with np.errstate(invalid="ignore"):
            add = C[a, v] + C[v, b] - np.where(np.isfinite(C[a, b]), C[a, b], 0.0)  # a missing leg mended
        i = int(np.argmin(add))
        if not math.isfinite(float(add[i])):
            return None
        order = _two_opt(C, order[: i + 1] + [v] + order[i + 1:])
    first_cost = _walk_cost(C, order)
    if not (math.isfinite(first_cost) and first_cost <= budget):
        return None
    pool = np.flatnonzero(p.optional & usable & (reward > 0))

    def fill(o: list[int], alpha: float, banned: int = -1) -> list[int]:
        cost = _walk_cost(C, o)
        polished = False
        while True:
            inside = np.zeros(p.T, dtype=bool)
            inside[o] = True
            cand = pool[~inside[pool] & (pool != banned)]
            if cand.size == 0:
                return o
            a, b = np.array(o[:-1]), np.array(o[1:])
            add = C[a][:, cand] + C[cand][:, b].T - C[a, b][:, None]  # (position, candidate)
            pos = np.argmin(add, axis=0)
            best_add = add[pos, np.arange(cand.size)]
            ok = np.isfinite(best_add) & (cost + best_add <= budget)
            if prize:
                ok &= best_add < reward[cand]
            if not ok.any():
                if polished:
                    return o
                o2 = _two_opt(C, o)  # shorter, so something may fit now
                polished = True
                if _walk_cost(C, o2) < cost:
                    o, cost = o2, _walk_cost(C, o2)
                    continue
                return o
            if prize:
                key = np.where(ok, reward[cand] - best_add, -np.inf)
            else:
                key = np.where(ok, reward[cand] / np.maximum(best_add, 1e-9) ** alpha, -np.inf)
            c = int(np.argmax(key))
            i = int(pos[c])
            o = o[: i + 1] + [int(cand[c])] + o[i + 1:]
            cost += float(best_add[c])
            polished = False

    def score(o: list[int]) -> tuple[float, float]:
        cost = _walk_cost(C, o)
        got = float(reward[o[1:-1]].sum())
        return (-(cost - got), 0.0) if prize else (got, -cost)

    best = None
    for alpha in (1.0,) if prize else (1.0, 0.5, 2.0):  # the prize key does not read alpha
        o = _two_opt(C, fill(list(order), alpha))
        if best is None or score(o) > score(best):
            best = o
    # local search: drop one optional waypoint (not to come back at once), fill again
    improved = True
    while improved and time.perf_counter() < t_end:
        improved = False
        for v in [w for w in best[1:-1] if p.optional[w]]:
            o = [w for w in best if w != v]
            if not math.isfinite(_walk_cost(C, o)):  # its neighbours have no leg between them
                continue
            o = _two_opt(C, fill(_two_opt(C, o), 1.0, banned=v))
            o = _two_opt(C, fill(o, 1.0))
            if score(o) > score(best) and _walk_cost(C, o) <= budget:
                best, improved = o, True
                break
            if time.perf_counter() >= t_end:
                break
    return best


class _Model(Legs):
    """The SCIP model of one mission and its subtour constraint handler."""

    def __init__(self, p: MissionProblem, leg: np.ndarray, usable: np.ndarray, deadline: float | None,
                 log: bool, scip_params: dict[str, Any] | None = None, mode: str = "cost",
                 reward_at_least: float | None = None) -> None:
        from pyscipopt import SCIP_PARAMSETTING, Model, quicksum

        super().__init__(p.T, leg, _symmetric(p, leg))
        self.p = p
        T = self.T
        end = T - 1
        self.C = np.where(leg, p.cost, np.inf)
        self.arc = {(int(u), int(v)): c for c, (u, v) in enumerate(zip(self.tails, self.heads))}
        self.deadline = deadline
        # the walk cost may pass the budget by the reference's rounding slack
        self.budget = None if p.budget is None else float(p.budget) + budget_slack(p.budget)
        self.extra: dict[str, Any] = {"cuts_integral": 0, "cuts_lp": 0, "budget_nogoods": 0, "separation_s": 0.0}
        cost = p.cost[self.tails, self.heads].astype(float)
        self.served = np.flatnonzero(p.optional & usable)  # the waypoints with a y variable
        rew = p.reward[self.served].astype(float)
        self.cost, self.rew = cost, rew
        x_obj = cost
        if mode == "reward":  # the reward alone
            y_obj = -rew
            x_obj = np.zeros_like(cost)
        elif mode == "cost":  # the walk cost, and the rewards left out (prize collecting)
            y_obj = -rew
        else:  # "cost_at_reward": the walk cost among the walks serving at least reward_at_least
            y_obj = np.zeros_like(rew)
        m = Model()
        if not log:
            m.hideOutput()
        m.setParam("timing/clocktype", 2)
        m.setParam("misc/allowstrongdualreds", False)
        m.setParam("misc/allowweakdualreds", False)
        m.setParam("presolving/maxrestarts", 0)
        m.setPresolve(SCIP_PARAMSETTING.OFF)
        m.setSeparating(SCIP_PARAMSETTING.OFF)  # SCIP's own cuts cost more time than they save here
        m.setParam("limits/gap", 0.0)
        m.setParam("limits/absgap", 0.0)
        for h in _HEURISTICS_OFF:
            m.setParam(f"heuristics/{h}/freq", -1)
        # SCIP's propagators find little on these rows, and two strong-branching probes per candidate
        # make its pseudocosts reliable enough (each saved 15-30 % on the Tsiligirides sets)
        m.setParam("propagating/maxrounds", 0)
        m.setParam("propagating/maxroundsroot", 0)
        m.setParam("branching/relpscost/maxreliable", 2.0)
        m.setParam("lp/pricing", "s")  # steepest edge: a third fewer simplex iterations than the default
        self.x = [m.addVar(name=f"x{u}_{v}", vtype="B", obj=float(c))
                  for u, v, c in zip(self.tails.tolist(), self.heads.tolist(), x_obj.tolist())]
        self.y: dict[int, Any] = {int(v): m.addVar(name=f"y{v}", vtype="B", obj=float(o))
                                  for v, o in zip(self.served.tolist(), y_obj.tolist())}
        out: list[list[int]] = [[] for _ in range(T)]
        into: list[list[int]] = [[] for _ in range(T)]
        for c, (u, v) in enumerate(zip(self.tails.tolist(), self.heads.tolist())):
            out[u].append(c)
            into[v].append(c)
        for v in range(T):
            if self.symmetric:
                if v in (0, end):
                    m.addCons(quicksum(self.x[c] for c in out[v] + into[v]) == 1, name=f"deg{v}")
                elif v in self.y or p.mandatory[v]:
                    m.addCons(quicksum(self.x[c] for c in out[v] + into[v]) == 2 * self.y.get(v, 1.0),
                              name=f"deg{v}")
                continue
            if v != end and (v == 0 or v in self.y or p.mandatory[v]):
                yv = self.y.get(v, 1.0)
                m.addCons(quicksum(self.x[c] for c in out[v]) == yv, name=f"out{v}")
            if v != 0 and (v == end or v in self.y or p.mandatory[v]):
                yv = self.y.get(v, 1.0)
                m.addCons(quicksum(self.x[c] for c in into[v]) == yv, name=f"in{v}")
        if self.budget is not None:
            m.addCons(quicksum(c * x for c, x in zip(cost.tolist(), self.x)) <= self.budget, name="budget")
        if reward_at_least is not None:
            served = quicksum(float(r) * self.y[int(v)] for v, r in zip(self.served.tolist(), rew.tolist()))
            m.addCons(served >= reward_at_least, name="reward")
        # the two-terminal subtours: x[u, v] + x[v, u] <= y[u]
        for (u, v), c in (() if self.symmetric else self.arc.items()):
            if u < v and (v, u) in self.arc and u != 0 and v != end:
                c2 = self.arc[v, u]
                for w in (u, v):
                    m.addCons(self.x[c] + self.x[c2] <= self.y.get(w, 1.0), name=f"two{u}_{v}_{w}",
                              removable=True)
        for var in self.y.values():  # which waypoints first, then how to walk them
            m.chgVarBranchPriority(var, 10)
        for k, val in (scip_params or {}).items():
            if k == "separating":
                m.setSeparating(getattr(SCIP_PARAMSETTING, val))
            elif k == "heuristics":
                m.setHeuristics(getattr(SCIP_PARAMSETTING, val))
            else:
                m.setParam(k, val)
        self.handler = _Subtours(self)
        m.includeConshdlr(self.handler, "gsec", "generalised subtour elimination", sepapriority=1_000_000,
                          enfopriority=-1, chckpriority=-1, sepafreq=1, propfreq=-1, eagerfreq=-1,
                          maxprerounds=0, delaysepa=False, delayprop=False, needscons=False)
        self.m = m
        self.tx: list[Any] = []
        self.ty: dict[int, Any] = {}

    def cost_at_reward(self, reward_at_least: float) -> None:
        """Turn the solved model into the one of mode ``"cost_at_reward"`` (the same columns and rows)."""
        from pyscipopt import quicksum

        m = self.m
        m.freeTransform()
        m.setObjective(quicksum(float(c) * var for var, c in zip(self.x, self.cost.tolist()) if c), "minimize")
        m.addCons(quicksum(float(r) * self.y[int(v)] for v, r in zip(self.served.tolist(), self.rew.tolist()))
                  >= reward_at_least, name="reward")
        # {0, 1/2}-cuts (blossoms among them) close a quarter of this solve's time on the Tsiligirides
        # sets, where it is a shortest walk through a given reward; in the first solve they did not pay
        m.setParam("separating/zerohalf/freq", 10)
        self.tx, self.ty = [], {}
        self.extra = {k: 0 * v for k, v in self.extra.items()}

    # ---- points and walks
    def values(self, sol: Any) -> tuple[np.ndarray, np.ndarray]:
        """``(x, y)`` of ``sol`` (``None``: the current LP point); ``y`` has one entry per terminal."""
        m = self.m
        y = np.zeros(self.T)
        y[0] = y[self.T - 1] = 1.0
        y[self.p.mandatory] = 1.0
        if sol is None and self.tx:
            x = np.fromiter((v.getLPSol() for v in self.tx), dtype=np.float64, count=self.n)
            for v, var in self.ty.items():
                y[v] = var.getLPSol()
        else:
            xs = self.tx or self.x
            ys = self.ty or self.y
            x = np.array([m.getSolVal(sol, v) for v in xs], dtype=np.float64)
            for v, var in ys.items():
                y[v] = m.getSolVal(sol, var)
        return x, y

    # ---- cuts
    def add_gsec(self, S: np.ndarray, k: int, force: bool) -> bool:
        """Add ``x(delta-(S)) >= y[k]`` as a global cut; whether SCIP found the node infeasible."""
        idx = self.cut_columns(S)
        yk = self.ty.get(k)
        f = 2.0 if self.symmetric else 1.0
        terms = [(self.tx[c], 1.0) for c in idx.tolist()] + ([(yk, -f)] if yk is not None else [])
        return add_cut(self.m, "gsec", terms, 0.0 if yk is not None else f, None, force)

    def add_nogood(self, cols: list[int]) -> bool:
        infeasible = add_cut(self.m, "nogood", ((self.tx[c], 1.0) for c in cols), None, float(len(cols) - 1),
                             True, removable=False)
        self.extra["budget_nogoods"] += 1
        return infeasible

    def offer(self, order: list[int]) -> bool:
        """Give SCIP the walk ``order``; whether it took it."""
        m = self.m
        cols = []
        for a, b in itertools.pairwise(order):
            key = (min(a, b), max(a, b)) if self.symmetric else (a, b)
            if key not in self.arc:
                return False
            cols.append(self.arc[key])
        sol = m.createSol()
        for c in cols:
            m.setSolVal(sol, self.x[c], 1.0)
        for v in order[1:-1]:
            if v in self.y:
                m.setSolVal(sol, self.y[v], 1.0)
        return bool(m.addSol(sol, free=True))


def _handler_base() -> type:
    from pyscipopt import Conshdlr

    return Conshdlr


class _Subtours(_handler_base()):  # type: ignore[misc]
    """Generalised subtour elimination and the exact float budget: check, enforcement, separation."""

    def __init__(self, model: _Model) -> None:
        self.mm = model

    def consinitsol(self, constraints):
        mm = self.mm
        m = self.model
        mm.tx = [m.getTransformedVar(v) for v in mm.x]
        mm.ty = {k: m.getTransformedVar(v) for k, v in mm.y.items()}

    def _integral(self, x: np.ndarray, y: np.ndarray) -> bool:
        return bool(np.all(np.abs(x - np.round(x)) <= _EPS) and np.all(np.abs(y - np.round(y)) <= _EPS))

    def _over_budget(self, path: list[int]) -> bool:
        mm = self.mm
        return mm.budget is not None and _walk_cost(mm.p.cost, path) > mm.budget

    def conscheck(self, constraints, solution, checkintegrality, checklprows, printreason, completely):
        from pyscipopt import SCIP_RESULT

        mm = self.mm
        x, y = mm.values(solution)
        if not self._integral(x, y):
            return {"result": SCIP_RESULT.INFEASIBLE}
        path, cycles = mm.walk(x)
        ok = not cycles and path[-1] == mm.T - 1 and not self._over_budget(path)
        return {"result": SCIP_RESULT.FEASIBLE if ok else SCIP_RESULT.INFEASIBLE}

    def _enforce(self) -> dict[str, Any]:
        from pyscipopt import SCIP_RESULT

        mm = self.mm
        x, y = mm.values(None)
        if self._integral(x, y):
            path, cycles = mm.walk(x)
            if cycles:
                mm.extra["cuts_integral"] += len(cycles)
                for S in cycles:
                    k = int(np.flatnonzero(S)[0])
                    if mm.add_gsec(S, k, force=True):
                        return {"result": SCIP_RESULT.CUTOFF}
                return {"result": SCIP_RESULT.SEPARATED}
            if path[-1] != mm.T - 1:  # pragma: no cover - the degree rows rule this out
                return {"result": SCIP_RESULT.INFEASIBLE}
            if self._over_budget(path):
                cols = [mm.arc[(min(a, b), max(a, b)) if mm.symmetric else (a, b)]
                        for a, b in itertools.pairwise(path)]
                if mm.add_nogood(cols):
                    return {"result": SCIP_RESULT.CUTOFF}
                return {"result": SCIP_RESULT.SEPARATED}
            return {"result": SCIP_RESULT.FEASIBLE}
        cuts = mm.violated(x, y)
        if not cuts:
            return {"result": SCIP_RESULT.FEASIBLE}
        mm.extra["cuts_lp"] += len(cuts)
        for S, k in cuts:
            if mm.add_gsec(S, k, force=True):
                return {"result": SCIP_RESULT.CUTOFF}
        return {"result": SCIP_RESULT.SEPARATED}

    def consenfolp(self, constraints, nusefulconss, solinfeasible):
        return self._enforce()

    def consenfops(self, constraints, nusefulconss, solinfeasible, objinfeasible):
        from pyscipopt import SCIP_RESULT

        mm = self.mm
        x, y = mm.values(None)
        if not self._integral(x, y):
            return {"result": SCIP_RESULT.INFEASIBLE}
        path, cycles = mm.walk(x)
        ok = not cycles and path[-1] == mm.T - 1 and not self._over_budget(path)
        return {"result": SCIP_RESULT.FEASIBLE if ok else SCIP_RESULT.INFEASIBLE}

    def conssepalp(self, constraints, nusefulconss):
        from pyscipopt import SCIP_RESULT

        mm = self.mm
        t0 = time.perf_counter()
        x, y = mm.values(None)
        cuts = mm.violated(x, y)
        mm.extra["separation_s"] += time.perf_counter() - t0
        if not cuts:
            return {"result": SCIP_RESULT.DIDNOTFIND}
        mm.extra["cuts_lp"] += len(cuts)
        for S, k in cuts:
            if mm.add_gsec(S, k, force=False):
                return {"result": SCIP_RESULT.CUTOFF}
        return {"result": SCIP_RESULT.SEPARATED}

    def conslock(self, constraint, locktype, nlockspos, nlocksneg):
        pass


def _result(p: MissionProblem, status: str, order: list[int] | None, bound: float | None, message: str,
            nodes: int, extra: dict[str, Any], t0: float) -> MissionResult:
    extra["seconds"] = time.perf_counter() - t0
    if bound is None and status in ("feasible", "unknown"):
        # stopped before SCIP had a bound: the trivial one, every reward (reward) or nothing (cost)
        bound = float(p.reward[p.optional].sum()) if p.objective == "reward" else 0.0
    if order is None:
        return MissionResult(status, bound=bound, message=message, nodes=nodes, extra=extra)
    check = evaluate_order(p, order)
    if not check.feasible:  # pragma: no cover - the handler checks the walk as the reference does
        return MissionResult("unknown", order=order, message=f"the walk fails the reference check: {check.reason}",
                             nodes=nodes, extra=extra)
    value = float(check.value)  # type: ignore[arg-type]
    if status == "optimal":
        bound = value
    return MissionResult(status, order=order, value=value, bound=bound, message=message, nodes=nodes, extra=extra)


def solve_orienteering(problem: MissionProblem, *, deadline: float | None = None, log: bool = False,
                       scip_params: dict[str, Any] | None = None, tree: bool = True) -> MissionResult:
    """Solve an orienteering or prize-collecting ``problem`` exactly (see the module Notes).

    Parameters
    ----------
    problem:
        A mission that :func:`accepts` takes.
    deadline:
        Absolute ``time.perf_counter()`` by which to return; ``None``: no limit.
    log:
        Show SCIP's log.
    scip_params:
        SCIP parameters (name: value) set after the engine's own; ``"separating"`` and
        ``"heuristics"`` take a setting name (``"OFF"``, ``"FAST"``, ``"DEFAULT"``, ``"AGGRESSIVE"``).
    tree:
        Prize collecting on edge legs with at most :data:`TREE_MAX_T` terminals goes first to the
        HiGHS tree of :mod:`~mustpass.solvers.missions.prize_lp`; ``False``: SCIP alone.

    Returns
    -------
    MissionResult
        ``order`` (served terminals from 0 to ``T-1``), ``value`` (from ``evaluate_order``), ``bound``
        and ``status``; ``extra`` holds SCIP's status and counters, the cuts added and the seconds.

    Examples
    --------
    >>> from mustpass.solvers.missions.problem import problem_from_matrix
    >>> C = [[0, 2, 2, 3], [2, 0, 1, 2], [2, 1, 0, 2], [3, 2, 2, 0]]
    >>> r = solve_orienteering(problem_from_matrix(C, optional={1: 5.0, 2: 4.0}, objective="reward", budget=4))
    >>> r.status, r.order, r.value
    ('optimal', [0, 1, 3], 5.0)
    """
    t0 = time.perf_counter()
    if not isinstance(problem, MissionProblem):
        raise SolverError(f"solve_orienteering needs a MissionProblem, not {type(problem).__name__}")
    if not accepts(problem):
        raise SolverError("solve_orienteering takes objective 'reward' or 'cost' without time windows or "
                          f"precedence; this mission has objective {problem.objective!r}"
                          f"{', windows' if problem.has_windows else ''}"
                          f"{', precedence' if problem.precedence else ''}")
    p = problem
    T = p.T
    end = T - 1
    if p.open_end and (np.any(p.cost[:end, end] != 0) or np.any(p.time[:end, end] != 0)):
        # the reference walks the legs into a virtual end at no cost: so does the model
        cost, tm = p.cost.copy(), p.time.copy()
        cost[:, end] = tm[:, end] = 0.0
        p = dataclasses.replace(p, cost=cost, time=tm)
    extra: dict[str, Any] = {}
    if p.budget is not None and p.budget + budget_slack(p.budget) < 0:
        return _result(p, "infeasible", None, None, f"the budget {p.budget:g} is negative", 0, extra, t0)
    usable = p.mandatory | p.optional
    usable[[0, end]] = True
    leg = np.isfinite(p.cost) & np.isfinite(p.time)
    leg[:, 0] = False
    leg[end, :] = False
    np.fill_diagonal(leg, False)
    leg &= usable[:, None] & usable[None, :]
    if p.budget is not None:
        D = shortest_legs(np.where(leg, p.cost, np.inf))
        limit = float(p.budget) + budget_slack(p.budget)
        slack = limit + _BUDGET_SLACK * max(1.0, abs(limit))
        fits = D[0] + D[:, end] <= slack
        fits[0] = fits[end] = bool(D[0, end] <= slack)
        bad = np.flatnonzero(p.mandatory & ~fits)
        if bad.size or not fits[0]:
            v = int(bad[0]) if bad.size else end
            return _result(p, "infeasible", None, None,
                           f"terminal {v} cannot be reached and left within the budget {p.budget:g}", 0, extra, t0)
        symmetric = _symmetric(p, leg)
        usable &= fits
        leg &= usable[:, None] & usable[None, :]
        with np.errstate(invalid="ignore"):
            through = D[0][:, None] + np.where(leg, p.cost, np.inf) + D[:, end][None, :]
        if symmetric:  # an edge goes only when neither of its directions fits (the edge model stays)
            W = slice(1, end)
            through[W, W] = np.minimum(through[W, W], through[W, W].T)
        leg &= through <= slack
    must = [0, *np.flatnonzero(p.mandatory).tolist(), end]
    for v in must:
        if (v != end and not leg[v].any()) or (v != 0 and not leg[:, v].any()):
            side = "out of" if v != end and not leg[v].any() else "into"
            return _result(p, "infeasible", None, None, f"terminal {v} must be served but has no usable leg {side} it",
                           0, extra, t0)
    if deadline is not None and deadline <= time.perf_counter():
        return _result(p, "unknown", None, None, "deadline reached before the solve", 0, extra, t0)

    def greedy_walk() -> list[int] | None:  # SCIP's first walk, when the reference takes it
        g = _greedy(p, np.where(leg, p.cost, np.inf), usable)
        return g if g is not None and evaluate_order(p, g).feasible else None

    use_tree = tree and p.objective == "cost" and T <= TREE_MAX_T and _symmetric(p, leg)
    # the tree's LP points give its walks; a greedy walk is made only for SCIP
    first = None if use_tree else greedy_walk()
    if p.objective == "cost":
        if use_tree:
            from mustpass.solvers.missions.prize_lp import solve_prize_lp

            state, walk, bound, more = solve_prize_lp(p, leg, usable, deadline)
            extra.update(more)
            if state == "infeasible":
                return _result(p, "infeasible", None, None,
                               "no walk serves the mandatory waypoints within the budget", more["tree_nodes"],
                               extra, t0)
            if state == "optimal":
                return _result(p, "optimal", walk, bound, "", more["tree_nodes"], extra, t0)
            first = walk if walk is not None else greedy_walk()
        status, order, dual, nodes, mm = _run(p, leg, usable, deadline, log, scip_params, "cost", None, first, extra)
        if status == "infeasible":
            return _result(p, "infeasible", None, None, "no walk serves the mandatory waypoints within the budget",
                           nodes, extra, t0)
        bound = None if dual is None else dual + float(p.reward[p.optional].sum())
        return _finish(p, status, order, bound, nodes, extra, t0)
    # reward: first the best reward alone, then the lowest cost among the walks that serve it
    status, order, dual, nodes, mm = _run(p, leg, usable, deadline, log, scip_params, "reward", None, first, extra)
    extra["phase1_nodes"] = nodes
    extra["phase1_s"] = time.perf_counter() - t0
    if status == "infeasible":
        return _result(p, "infeasible", None, None, "no walk serves the mandatory waypoints within the budget",
                       nodes, extra, t0)
    bound = None if dual is None else min(float(p.reward[mm.served].sum()), -dual)
    if bound is not None and np.all(p.reward == np.round(p.reward)):
        bound = math.floor(bound + 1e-6)  # integral rewards: so is every walk's reward
    if status != "optimal" or order is None:
        return _finish(p, status, order, bound, nodes, extra, t0)
    best = evaluate_order(p, order).reward
    tol = _REWARD_TOL * max(1.0, abs(best))
    status2, order2, _, nodes2, _ = _run(p, leg, usable, deadline, log, scip_params, "cost_at_reward", best - tol,
                                         order, extra, mm)
    extra["phase2_nodes"] = nodes2
    nodes += nodes2
    if order2 is not None:
        check = evaluate_order(p, order2)
        if check.feasible and check.reward >= best and check.cost <= evaluate_order(p, order).cost:
            order = order2
    res = _result(p, "optimal", order, best, "", nodes, extra, t0)
    if status2 != "optimal":
        res.message = "the best reward is proved; the lowest cost among its walks is not"
    return res


def _run(p: MissionProblem, leg: np.ndarray, usable: np.ndarray, deadline: float | None, log: bool,
         scip_params: dict[str, Any] | None, mode: str, reward_at_least: float | None, first: list[int] | None,
         extra: dict[str, Any], again: _Model | None = None) -> tuple[str, list[int] | None, float | None, int, _Model]:
    """One SCIP solve: its status, best walk, dual bound (``None``: none), nodes and model; ``again``:
    a solved model of the same mission to solve once more with the ``"cost_at_reward"`` objective."""
    if again is not None:
        mm = again
        mm.cost_at_reward(float(reward_at_least))  # type: ignore[arg-type]
    else:
        mm = _Model(p, leg, usable, deadline, log, scip_params, mode, reward_at_least)
    extra["arcs"] = mm.n
    extra["model"] = "edges" if mm.symmetric else "arcs"
    extra["optional_kept"] = len(mm.served)
    if first is not None:
        extra[f"first_walk_{mode}"] = mm.offer(first)
    m = mm.m
    if deadline is not None:
        m.setParam("limits/time", max(0.0, deadline - time.perf_counter()))
    m.optimize()
    status = m.getStatus()
    for k, v in mm.extra.items():
        extra[k] = extra.get(k, 0) + v
    extra[f"scip_status_{mode}"] = status
    extra["lp_iterations"] = extra.get("lp_iterations", 0) + int(m.getNLPIterations())
    nodes = int(m.getNNodes())
    order = None
    if m.getNSols() > 0:
        x, _ = mm.values(m.getBestSol())
        path, cycles = mm.walk(x)
        if not cycles and path[-1] == p.T - 1:
            order = path
    dual = float(m.getDualbound())
    return status, order, (dual if math.isfinite(dual) and abs(dual) < 1e19 else None), nodes, mm


def _finish(p: MissionProblem, status: str, order: list[int] | None, bound: float | None, nodes: int,
            extra: dict[str, Any], t0: float) -> MissionResult:
    if status == "optimal" and order is not None:
        return _result(p, "optimal", order, bound, "", nodes, extra, t0)
    if order is not None:
        return _result(p, "feasible", order, bound, f"SCIP stopped ({status}) before proving optimality",
                       nodes, extra, t0)
    return _result(p, "unknown", None, bound, f"SCIP stopped ({status}) without a walk", nodes, extra, t0)
