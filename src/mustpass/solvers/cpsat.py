"""``cpsat``: OR-Tools CP-SAT with ``AddCircuit`` over the metric closure.

Notes
-----
Circuit nodes are the terminals ``0 = s, 1..k, k+1 = d``. A Hamiltonian path
``s -> d`` is a Hamiltonian circuit that uses the fixed arc ``d -> s``; arcs into
``s`` other than it, and out of ``d`` other than it, are left out. CP-SAT needs
integer costs: integral closures are used as they are (exact); otherwise costs are
scaled by ``cost_scale`` (recorded in ``stats.extra``) and rounded, so the proof is
exact up to that resolution, and the driver recomputes the true cost of the walk.
"""

from __future__ import annotations

import math
import time
from typing import Any


from mustpass.errors import SolverError
from mustpass.problem import Instance
from mustpass.search.costs import integer_costs
from mustpass.search.heuristics import heuristic_order
from mustpass.search.ordering import HintOrdering
from mustpass.solvers.calibration import estimate_time
from mustpass.solvers.spec import SolverSpec
from mustpass.solvers.result import SolverResult, Status

__all__ = ["solve_cpsat"]


def solve_cpsat(
    inst: Instance,
    *,
    deadline: float | None = None,
    workers: int = 1,
    hint: list[int] | HintOrdering | None = None,
    use_heuristic_hint: bool = True,
    log: bool = False,
    **_: Any,
) -> SolverResult:
    """Solve the closure with CP-SAT's circuit constraint.

    Parameters
    ----------
    workers:
        CP-SAT search workers (1: deterministic, the benchmark setting).
    hint:
        A terminal order ``[0, ..., k+1]`` given to CP-SAT as a solution hint, or
        a :class:`~mustpass.search.ordering.HintOrdering` that computes one (a
        learned probe: :class:`mustpass.learn.GCNRolloutOrdering`; its time
        counts in the solve). Without it, a heuristic order is hinted.
    """
    from ortools.sat.python import cp_model

    D = inst.closure.dist
    T = D.shape[0]
    C, scale = integer_costs(D, T)
    model = cp_model.CpModel()
    arcs = []
    lits: dict[tuple[int, int], Any] = {}
    obj = []
    for i in range(T):
        for j in range(T):
            if i == j or j == 0 or i == T - 1 or not math.isfinite(D[i, j]):
                continue
            lit = model.new_bool_var(f"x{i}_{j}")
            lits[i, j] = lit
            arcs.append((i, j, lit))
            obj.append(int(C[i, j]) * lit)
    back = model.new_constant(1)
    arcs.append((T - 1, 0, back))
    model.add_circuit(arcs)
    model.minimize(sum(obj))
    if isinstance(hint, HintOrdering):
        hint = list(hint.hint(inst))
    elif hint is not None and not isinstance(hint, (list, tuple)):
        raise SolverError(f"cpsat's hint is a terminal order or an object with hint(inst), got {hint!r}")
    if hint is None and use_heuristic_hint:
        hint = heuristic_order(D)
    if hint is not None:
        on = set(zip(hint, hint[1:]))
        for key, lit in lits.items():
            model.add_hint(lit, key in on)
    solver = cp_model.CpSolver()
    solver.parameters.num_workers = max(1, int(workers))
    solver.parameters.log_search_progress = bool(log)
    if deadline is not None:
        solver.parameters.max_time_in_seconds = max(0.0, deadline - time.perf_counter())
    code = solver.solve(model)
    extra = {
        "cpsat_status": solver.status_name(code),
        "branches": int(solver.num_branches),
        "conflicts": int(solver.num_conflicts),
        "cost_scale": scale,
        "workers": int(workers),
    }
    nodes, backtracks = int(solver.num_branches), int(solver.num_conflicts)
    if code == cp_model.INFEASIBLE:
        return SolverResult(Status.INFEASIBLE, lower_bound=math.inf, nodes=nodes, backtracks=backtracks,
                            extra=extra, message="CP-SAT proved that no order of the mandatory nodes can be walked")
    if code not in (cp_model.OPTIMAL, cp_model.FEASIBLE):
        if code == cp_model.MODEL_INVALID:
            raise RuntimeError(f"CP-SAT rejected the model: {model.validate()}")
        return SolverResult(Status.UNKNOWN, nodes=nodes, backtracks=backtracks, extra=extra,
                            lower_bound=solver.best_objective_bound / scale, message="time limit reached")
    succ = {i: j for (i, j), lit in lits.items() if solver.boolean_value(lit)}
    order = [0]
    while order[-1] != T - 1:
        order.append(succ[order[-1]])
    cost = solver.objective_value / scale
    status = Status.OPTIMAL if code == cp_model.OPTIMAL else Status.FEASIBLE
    bound = cost if status is Status.OPTIMAL else solver.best_objective_bound / scale
    return SolverResult(status, order=order, cost=cost, lower_bound=bound, nodes=nodes,
                        backtracks=backtracks, extra=extra,
                        message="" if status is Status.OPTIMAL else "time limit reached")


def _estimate(inst: Instance) -> float:
    """Seconds to prove optimality, from the fitted calibration (``benchmarks/calibrate.py``)."""
    return estimate_time("cpsat", inst)


SPEC = SolverSpec(
    name="cpsat",
    run=solve_cpsat,
    exact=True,
    anytime=True,
    max_k=None,
    estimate=_estimate,
    description="OR-Tools CP-SAT, AddCircuit over the closure; exact and anytime",
)
