"""``cpsat`` for missions: OR-Tools CP-SAT over the terminals of a :class:`MissionProblem`.

Notes
-----
Reductions first, all valid for every feasible walk: with ``A`` the quickest times between terminals
(leg time plus the service at its tail, Floyd-Warshall), a window becomes ``[max(earliest[v], S0 +
A[0, v]), min(latest[v], latest[end] - A[v, end])]`` (``S0 = max(start_time, earliest[0])``); two
always-served waypoints with ``earliest[v] + A[v, u] > latest[u]`` must come ``u`` first, a derived
precedence; the precedence relation is closed transitively, a cycle among always-served terminals
is infeasible, and a leg ``u -> v`` goes when ``v`` must precede ``u`` or some terminal is forced
between them. With a budget, a leg goes when the cheapest walk through it exceeds the budget.

One Boolean per remaining leg ``u -> v`` (finite cost and time, not into the start, not out of the
end, not ruled out by the windows: ``earliest[u] + service[u] + time[u, v] > latest[v]``), the closing
arc ``end -> start`` fixed true, and for every optional waypoint a self-loop literal meaning *not
served*; ``AddCircuit`` over these is a walk ``start -> end`` that serves each mandatory waypoint once
and each optional one at most once. Waypoints neither mandatory nor optional get a self-loop fixed
true. A terminal that must be served but keeps no leg in or out makes the mission infeasible (CP-SAT
would leave a node without arcs out of the circuit).

Time (only when a window is finite or the objective is ``"arrival"``): an integer ``S[v]``, the start
of service at ``v``, within the tightened window, and ``S[v] >= S[u] + service[u] + time[u, v]``
enforced by the leg's literal (arriving early waits, so ``>=``); the end's ``S`` is the arrival there.
Precedence ``(a, b)``: a served ``b`` implies a served ``a``, and a rank variable per terminal
(``rank[v] = rank[u] + 1`` on each leg) orders them, ``rank[a] < rank[b]``, which also holds where legs
take no time; with time variables ``S[a] <= S[b]`` is added as a redundant cut, and the derived
precedences are rank rows too. The budget is a row over the leg literals. CP-SAT's linearization level
is 2 with a budget (the circuit's LP relaxation pays there) and 1 otherwise.

Objectives: ``"cost"`` minimises the leg costs plus the rewards of the optional waypoints left out;
``"arrival"`` minimises ``S[end]``; ``"reward"`` maximises ``reward * M - cost`` with ``M`` one more
than any feasible walk's cost, so the reward comes first and ties go to the lower cost.

Numbers: CP-SAT needs integers. All data (costs, times, windows, service, rewards, budget, start time)
are multiplied by the smallest power of ten ``10**k`` (``k <= 6``) that makes them integral; the model is
then exact. Otherwise ``k`` is chosen so that the largest finite value stays below ``10**9`` (at most
``10**6``), and rounding is *conservative* for feasibility (leg times, service and costs in the budget
row rounded up, latest times and the budget down, earliest times up), so that every walk CP-SAT returns
is feasible with the float data; ``extra["tolerance"]`` then bounds how far the scaled objective may lie
from the true one (``T / 2`` units of ``10**-k``), and the proof holds up to it. The returned order is
always re-evaluated with the float data (:func:`~mustpass.solvers.missions.problem.evaluate_order`):
``value`` is that evaluation, never the scaled objective.

Status: CP-SAT's OPTIMAL is ``"optimal"``, FEASIBLE is ``"feasible"`` with ``bound`` the unscaled best
bound, INFEASIBLE is ``"infeasible"``, anything else (no walk by the deadline) ``"unknown"``.

Example::

    from mustpass.solvers.missions.problem import problem_from_matrix
    p = problem_from_matrix([[0, 2, 5], [2, 0, 1], [5, 1, 0]], mandatory=[1], windows={1: (4, 6)})
    r = solve_mission_cpsat(p)
    r.status, r.order, r.value       # "optimal", [0, 1, 2], 3.0
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from mustpass.errors import SolverError
from mustpass.solvers.missions.problem import (OBJECTIVES, MissionProblem, MissionResult, evaluate_order,
                                               shortest_legs, transitive)

__all__ = ["solve_mission_cpsat"]

#: The largest power of ten tried to make the data integral, and the largest scaled value aimed at.
_MAX_DIGITS = 6
_MAX_SCALED = 1e9
#: Relative slack under which a scaled value counts as integral (float noise of ``x * 10**k``).
_INTEGRAL_EPS = 1e-9
#: CP-SAT's linearization level with a budget row (2: the circuit's LP relaxation with cuts, which
#: proves orienteering instances of 21-33 points in seconds where level 1 times out) and without
#: (1: on windows and precedence alone level 2 was slower on every instance tried).
_LINEARIZATION_BUDGET = 2
_LINEARIZATION = 1


def _values(p: MissionProblem) -> np.ndarray:
    """Every finite number the model scales."""
    parts = [p.cost[np.isfinite(p.cost)], p.time[np.isfinite(p.time)], p.service, p.reward,
             p.earliest[np.isfinite(p.earliest)], p.latest[np.isfinite(p.latest)], np.array([p.start_time])]
    if p.budget is not None and math.isfinite(p.budget):
        parts.append(np.array([p.budget]))
    return np.concatenate([np.asarray(x, dtype=float).ravel() for x in parts])


def _is_integral(x: np.ndarray) -> bool:
    r = np.round(x)
    return bool(np.all(np.abs(x - r) <= _INTEGRAL_EPS * np.maximum(1.0, np.abs(x))))


def _choose_scale(p: MissionProblem) -> tuple[int, bool]:
    """``(10**k, exact)``: the smallest power of ten making the data integral, or the largest one
    keeping the data below :data:`_MAX_SCALED` (``exact=False``)."""
    vals = _values(p)
    top = float(np.max(np.abs(vals))) if vals.size else 0.0
    for k in range(_MAX_DIGITS + 1):
        s = 10**k
        if top * s > _MAX_SCALED:
            return max(10 ** (k - 1), 1), False
        if _is_integral(vals * s):
            return s, True
    return 10**_MAX_DIGITS, False


def _scaled(x: float, s: int, mode: str) -> int:
    """``x * s`` as an integer: exact when integral up to float noise, else rounded ``up``,
    ``down`` or to the ``nearest``."""
    y = float(x) * s
    r = round(y)
    if abs(y - r) <= _INTEGRAL_EPS * max(1.0, abs(y)):
        return int(r)
    if mode == "up":
        return int(math.ceil(y))
    if mode == "down":
        return int(math.floor(y))
    return int(r)


def _check(problem: MissionProblem) -> None:
    if not isinstance(problem, MissionProblem):
        raise SolverError(f"solve_mission_cpsat needs a MissionProblem, not {type(problem).__name__}")
    if problem.objective not in OBJECTIVES:
        raise SolverError(f"unknown objective {problem.objective!r} (one of {', '.join(OBJECTIVES)})")
    bad = np.flatnonzero(problem.earliest > problem.latest)
    if bad.size:
        v = int(bad[0])
        raise SolverError(f"terminal {v}: its window ({problem.earliest[v]:g}, {problem.latest[v]:g}) "
                          "has earliest > latest")


def solve_mission_cpsat(
    problem: MissionProblem,
    *,
    deadline: float | None = None,
    workers: int = 1,
) -> MissionResult:
    """Solve ``problem`` with CP-SAT (see the module Notes for the model).

    Parameters
    ----------
    problem:
        The mission.
    deadline:
        Absolute ``time.perf_counter()`` by which to return; ``None``: no limit.
    workers:
        CP-SAT's search workers.

    Returns
    -------
    MissionResult
        ``order`` (served terminals from 0 to ``T-1``), ``value`` (re-evaluated with the float data),
        ``bound`` and ``status``; ``extra`` holds ``scale``, ``exact``, ``tolerance`` and CP-SAT's
        ``cpsat_status``, wall time and model size.
    """
    t0 = time.perf_counter()
    _check(problem)
    if workers < 1:
        raise SolverError(f"workers must be >= 1, not {workers}")
    from ortools.sat.python import cp_model

    p = problem
    T = p.T
    end = T - 1
    s, exact = _choose_scale(p)
    extra: dict[str, Any] = {"scale": s, "exact": exact, "tolerance": 0.0 if exact else T / (2 * s)}

    lb0 = max(float(p.start_time), float(p.earliest[0]))
    timed = p.objective == "arrival" or p.has_windows
    always = np.zeros(T, dtype=bool)
    always[[0, end]] = True
    always |= p.mandatory
    usable = always | p.optional
    leg = np.isfinite(p.cost) & np.isfinite(p.time)
    leg[:, 0] = False
    leg[end, :] = False
    np.fill_diagonal(leg, False)
    leg &= usable[:, None] & usable[None, :]

    # windows tightened by the quickest way from the start and to the end (service included)
    E, L = p.earliest.astype(float).copy(), p.latest.astype(float).copy()
    E[0] = lb0
    if timed:
        A = shortest_legs(np.where(leg, p.service[:, None] + p.time, np.inf))
        E = np.maximum(E, lb0 + A[0])
        E[0] = lb0
        with np.errstate(invalid="ignore"):
            L = np.minimum(L, np.where(np.isfinite(A[:, end]), L[end] - A[:, end], -np.inf))
        L[end] = p.latest[end]
    dead = E > L
    if np.any(dead & always):
        v = int(np.flatnonzero(dead & always)[0])
        return _infeasible(t0, extra, f"terminal {v} cannot be reached within its window")
    usable &= ~dead
    leg &= usable[:, None] & usable[None, :]

    # precedence: the given pairs, and among always-served terminals the orders the windows force
    prec = [(int(a), int(b)) for a, b in p.precedence if int(a) != 0]
    P = np.zeros((T, T), dtype=bool)
    for a, b in prec:
        P[a, b] = True
    derived: list[tuple[int, int]] = []
    if timed:
        for v in np.flatnonzero(always[1:end]) + 1:
            late = E[v] + A[v] > L  # v cannot come before these
            for u in np.flatnonzero(late & always):
                if 0 < u < end and u != v and not P[u, v]:
                    P[u, v] = True
                    derived.append((int(u), int(v)))
    if P.any():
        P = transitive(P)
        if np.any(np.diag(P) & always):
            return _infeasible(t0, extra, "the precedence pairs (with the windows) form a cycle")
        usable &= ~np.diag(P)
        leg &= usable[:, None] & usable[None, :]
        Pi = P.astype(np.int32)
        leg &= ~P.T  # u -> v with v before u
        leg &= ~((Pi @ Pi) > 0)  # u -> v with some terminal forced between them
    extra["derived_precedence"] = len(derived)

    # a leg that cannot fit the budget on the cheapest way from the start and to the end goes
    if p.budget is not None and math.isfinite(p.budget):
        D = shortest_legs(np.where(leg, p.cost, np.inf))
        slack = float(p.budget) * (1 + 1e-12) + 1e-12
        leg &= (D[0][:, None] + np.where(leg, p.cost, np.inf) + D[:, end][None, :]) <= slack
    if timed:  # a leg that breaks the window of its head even when leaving as early as possible
        with np.errstate(invalid="ignore"):
            leg &= (E[:, None] + p.service[:, None] + p.time) <= L[None, :]

    lo = np.full(T, 0, dtype=np.int64)
    hi = np.full(T, 0, dtype=np.int64)
    serv = np.array([_scaled(p.service[v], s, "up") if v != end else 0 for v in range(T)], dtype=np.int64)
    arcs = [(int(u), int(v)) for u, v in zip(*np.nonzero(leg))]

    # CP-SAT leaves a node without arcs out of the circuit: a terminal that must be served needs both
    has_out = {u for u, _ in arcs}
    has_in = {v for _, v in arcs}
    for v in [0, *np.flatnonzero(p.mandatory).tolist(), end]:
        if (v != end and v not in has_out) or (v != 0 and v not in has_in):
            return _infeasible(t0, extra, f"terminal {v} must be served but has no usable leg "
                               f"{'out of' if v != end and v not in has_out else 'into'} it")

    if timed:
        finite_e = [float(e) for e in E if math.isfinite(e)]
        out_time = np.zeros(T)
        for u, v in arcs:
            out_time[u] = max(out_time[u], float(p.time[u, v]))
        # no service starts later than this in a schedule that never waits needlessly
        horizon = max([lb0] + finite_e) + float(np.sum(p.service)) + float(np.sum(out_time))
        h = _scaled(horizon, s, "up") + 2 * T + 2
        floor0 = _scaled(lb0, s, "up")
        for v in range(T):
            e = _scaled(E[v], s, "up") if math.isfinite(E[v]) else floor0
            lo[v] = max(e, floor0)
            hi[v] = min(_scaled(L[v], s, "down"), h) if math.isfinite(L[v]) else h
        if np.any(lo[[0, end]] > hi[[0, end]]):
            return _infeasible(t0, extra, "the start or the end has no feasible service time")

    m = cp_model.CpModel()
    lit: dict[tuple[int, int], Any] = {}
    circuit = []
    for u, v in arcs:
        x = m.new_bool_var(f"x{u}_{v}")
        lit[u, v] = x
        circuit.append((u, v, x))
    circuit.append((end, 0, m.new_constant(1)))
    served: dict[int, Any] = {}
    for v in range(1, end):
        if p.mandatory[v]:
            continue
        if p.optional[v]:
            skip = m.new_bool_var(f"skip{v}")
            served[v] = ~skip
            circuit.append((v, v, skip))
        else:
            circuit.append((v, v, m.new_constant(1)))
    m.add_circuit(circuit)

    def is_served(v: int):
        return served.get(v)  # None: always served (start, end, mandatory)

    S = None
    if timed:
        S = [m.new_int_var(int(min(lo[v], hi[v])), int(hi[v]), f"S{v}") for v in range(T)]
        for v in range(T):
            if lo[v] > hi[v]:  # no service time fits: the terminal cannot be served
                if is_served(v) is None:
                    return _infeasible(t0, extra, f"terminal {v} has no feasible service time")
                m.add_bool_or([~served[v]])
        for (u, v), x in lit.items():
            d = int(serv[u]) + _scaled(p.time[u, v], s, "up")
            m.add(S[v] >= S[u] + d).only_enforce_if(x)

    if prec or derived:
        rank = [m.new_int_var(0, end, f"r{v}") for v in range(T)]
        m.add(rank[0] == 0)
        for (u, v), x in lit.items():
            m.add(rank[v] == rank[u] + 1).only_enforce_if(x)
        for a, b in derived:
            m.add(rank[a] + 1 <= rank[b])
        for a, b in prec:
            enf = [x for x in (is_served(b),) if x is not None]
            if is_served(a) is not None:
                if enf:
                    m.add_implication(enf[0], is_served(a))
                else:
                    m.add_bool_or([is_served(a)])
            for c in ([rank[a] + 1 <= rank[b]] + ([S[a] <= S[b]] if S is not None else [])):
                if enf:
                    m.add(c).only_enforce_if(enf)
                else:
                    m.add(c)

    keys = list(lit)
    xs = [lit[k] for k in keys]
    if p.budget is not None and math.isfinite(p.budget):
        cup = [_scaled(p.cost[u, v], s, "up") for u, v in keys]
        m.add(cp_model.LinearExpr.weighted_sum(xs, cup) <= _scaled(p.budget, s, "down"))
    cnear = [_scaled(p.cost[u, v], s, "nearest") for u, v in keys]
    walk_cost = cp_model.LinearExpr.weighted_sum(xs, cnear)
    opt = [v for v in served]
    rw = [_scaled(p.reward[v], s, "nearest") for v in opt]
    big = 0
    if p.objective == "cost":
        skipped = [~served[v] for v in opt]
        m.minimize(walk_cost + cp_model.LinearExpr.weighted_sum(skipped, rw))
    elif p.objective == "arrival":
        m.minimize(S[end])
    else:
        out_max: dict[int, int] = {}
        for (u, _v), c in zip(keys, cnear):
            out_max[u] = max(out_max.get(u, 0), c)
        cmax = sum(out_max.values())
        if p.budget is not None and math.isfinite(p.budget):
            cmax = min(cmax, _scaled(p.budget, s, "down") + T)
        big = cmax + 1
        m.maximize(cp_model.LinearExpr.weighted_sum([served[v] for v in opt], [r * big for r in rw]) - walk_cost)

    solver = cp_model.CpSolver()
    solver.parameters.num_workers = int(workers)
    budgeted = p.budget is not None and math.isfinite(p.budget)
    solver.parameters.linearization_level = _LINEARIZATION_BUDGET if budgeted else _LINEARIZATION
    if deadline is not None:
        left = deadline - time.perf_counter()
        if left <= 0:
            extra["seconds"] = time.perf_counter() - t0
            return MissionResult("unknown", message="deadline reached before the solve", extra=extra)
        solver.parameters.max_time_in_seconds = left
    extra["arcs"] = len(arcs)
    extra["build_s"] = time.perf_counter() - t0
    code = solver.solve(m)
    name = solver.status_name(code)
    extra["cpsat_status"] = name
    extra["seconds"] = time.perf_counter() - t0
    nodes = int(solver.num_branches)
    if code == cp_model.INFEASIBLE:
        msg = "CP-SAT proved the mission infeasible"
        if not exact:
            msg += f" (with data rounded to 1/{s}, conservatively)"
        return MissionResult("infeasible", message=msg, nodes=nodes, extra=extra)
    if code not in (cp_model.OPTIMAL, cp_model.FEASIBLE):
        return MissionResult("unknown", message=f"CP-SAT stopped with status {name} and no walk",
                             nodes=nodes, extra=extra)

    succ = {u: v for (u, v), x in lit.items() if solver.boolean_value(x)}
    order = [0]
    while order[-1] != end and len(order) <= T:
        order.append(succ[order[-1]])
    check = evaluate_order(p, order)
    if not check.feasible:  # pragma: no cover - conservative rounding rules this out
        return MissionResult("unknown", order=order, message=f"CP-SAT's walk fails the float data: {check.reason}",
                             nodes=nodes, extra=extra)
    raw_bound = float(solver.best_objective_bound)
    if p.objective == "reward":
        bound = math.floor((raw_bound + big - 1) / big) / s if big else raw_bound / s
    else:
        bound = raw_bound / s
    if code == cp_model.OPTIMAL:
        return MissionResult("optimal", order=order, value=check.value,
                             bound=check.value if exact else bound, nodes=nodes, extra=extra)
    return MissionResult("feasible", order=order, value=check.value, bound=bound, nodes=nodes,
                         message="CP-SAT stopped before proving optimality", extra=extra)


def _infeasible(t0: float, extra: dict[str, Any], why: str) -> MissionResult:
    extra["seconds"] = time.perf_counter() - t0
    return MissionResult("infeasible", message=why, extra=extra)
