"""The mission engine of :mod:`mustpass.solvers.ilp`: precedences, direct legs and a budget.

The mission is reduced to its served terminals (:func:`~mustpass.solvers.precedence.reduce_mission`)
and solved by the same branch and cut as the bare problem
(:func:`~mustpass.solvers.ilp.loop.branch_and_cut`) over its leg costs, with the precedences
separated as cuts (see the package notes). The budget is checked against the proved optimum.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from mustpass.solvers.ilp.loop import branch_and_cut, highs_in_time
from mustpass.solvers.precedence import (
    closed_pairs,
    only_order,
    order_cost,
    reduce_mission,
    start_order,
)
from mustpass.solvers.result import REPORT_MARGIN, Status

__all__ = ["solve_mission"]

_STATUS = {Status.OPTIMAL: "optimal", Status.FEASIBLE: "feasible", Status.INFEASIBLE: "infeasible",
           Status.UNKNOWN: "unknown"}


def solve_mission(
    problem: Any,
    *,
    deadline: float | None = None,
    root_cuts: bool = True,
    reduced_cost_fixing: bool = True,
    formulation: str = "auto",
    highs_options: dict[str, Any] | None = None,
    log: bool = False,
    heuristic: bool = True,
    positions: bool | None = None,
) -> Any:
    """The mission engine of ``ilp``: precedences (and direct legs, a budget) with the cost objective.

    ``problem`` is a :class:`~mustpass.solvers.missions.problem.MissionProblem` whose waypoints are
    all mandatory, with a fixed end and no windows or service times (else
    :class:`~mustpass.errors.SolverError` names what is not taken). ``formulation``: ``"auto"``
    (the directed model when there are precedences or the leg costs are not symmetric, else the
    symmetric one), ``"symmetric"`` or ``"directed"``; ``positions``: the directed model also gets
    position columns (Miller–Tucker–Zemlin rows and ``u_a < u_b`` per precedence), so that every
    integer solution meets the precedences and one MIP solve settles the mission (default: with
    precedences; ``False``: the precedences by cuts only); ``heuristic=False``: no first walk from
    :func:`~mustpass.solvers.precedence.start_order` (the walks come from the relaxations); the
    other options are those of :func:`~mustpass.solvers.ilp.solve_ilp`.
    Returns a :class:`~mustpass.solvers.missions.problem.MissionResult`.

    Examples
    --------
    >>> from mustpass.solvers.missions.problem import problem_from_matrix
    >>> p = problem_from_matrix([[0, 1, 5, 9, 9], [1, 0, 1, 5, 9], [5, 1, 0, 1, 5], [9, 5, 1, 0, 1],
    ...                          [9, 9, 5, 1, 0]], mandatory=[1, 2, 3], precedence=[(3, 1)])
    >>> r = solve_mission(p)
    >>> r.status, r.order, r.value
    ('optimal', [0, 2, 3, 1, 4], 20.0)
    """
    from mustpass.errors import SolverError
    from mustpass.solvers.missions.problem import MissionResult

    t0 = time.perf_counter()
    red = reduce_mission(problem, "ilp")
    if isinstance(red, str):
        return MissionResult("infeasible", message=red, extra={"seconds": time.perf_counter() - t0})
    if formulation not in ("auto", "symmetric", "directed"):
        raise SolverError(f"ilp: formulation must be 'auto', 'symmetric' or 'directed', got {formulation!r}")
    if formulation == "symmetric" and not red.symmetric:
        raise SolverError("ilp: the symmetric formulation needs symmetric leg costs")
    symmetric = formulation == "symmetric" or (formulation == "auto" and red.symmetric
                                               and not (red.pairs and positions is not False))
    if positions is None:
        positions = bool(red.pairs)
    D = np.ascontiguousarray(red.cost, dtype=np.float64)
    T = red.n
    budget = red.budget

    def cost_of(order: list[int]) -> float:
        return order_cost(D, order)

    def done(status: str, order: list[int] | None = None, value: float | None = None, bound: float | None = None,
             message: str = "", nodes: int = 0, extra: dict[str, Any] | None = None) -> Any:
        extra = dict(extra or {})
        extra["seconds"] = time.perf_counter() - t0
        return MissionResult(status, order=None if order is None else red.order_of(order), value=value,
                             bound=bound, message=message, nodes=nodes, extra=extra)

    if T <= 3:
        order, c, why = only_order(red)
        return done("infeasible", message=why) if why else done("optimal", order, c, c)
    stop = None if deadline is None else deadline - REPORT_MARGIN
    first = start_order(red, deadline=stop) if heuristic else list(range(T))
    first_cost = cost_of(first) if heuristic else math.inf
    if not highs_in_time(T, symmetric, stop):
        if math.isfinite(first_cost) and (budget is None or first_cost <= budget):
            return done("feasible", first, first_cost, message="time limit reached before HiGHS could start")
        return done("unknown", message="time limit reached before HiGHS could start")
    res = branch_and_cut(D, symmetric, cost_of, first if heuristic else None, stop, t0, pairs=closed_pairs(red), preds=red.preds,
                         root_cuts=root_cuts, reduced_cost_fixing=reduced_cost_fixing, highs_options=highs_options,
                         log=log, positions=bool(positions) and not symmetric)
    extra = dict(res.extra)
    status = _STATUS[res.status]
    lower = res.lower_bound
    if status == "infeasible":
        return done("infeasible", message="no order of the mandatory terminals meets the precedences on these legs",
                    nodes=res.nodes, extra=extra)
    if budget is not None:
        if status == "optimal" and res.cost > budget:
            return done("infeasible", message=f"the cheapest order that meets the precedences costs {res.cost:g}, "
                        f"over the budget {budget:g}", nodes=res.nodes, extra=extra)
        if lower is not None and lower > budget + 1e-6 + 1e-9 * abs(budget):
            return done("infeasible", message=f"every order costs at least {lower:g}, over the budget {budget:g}",
                        nodes=res.nodes, extra=extra)
        if res.order is not None and res.cost > budget:  # stopped with a walk over the budget only
            return done("unknown", bound=lower, message=res.message, nodes=res.nodes, extra=extra)
    if res.order is None:
        return done("unknown", bound=lower, message=res.message, nodes=res.nodes, extra=extra)
    return done(status, list(res.order), float(res.cost), lower, res.message, res.nodes, extra)
