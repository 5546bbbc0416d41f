"""``cpsat``: OR-Tools CP-SAT with ``AddCircuit`` over the metric closure.

Notes
-----
Circuit nodes are the terminals ``0 = s, 1..k, k+1 = d``. A Hamiltonian path
``s -> d`` is a Hamiltonian circuit that uses the fixed arc ``d -> s``; arcs into
``s`` other than it, and out of ``d`` other than it, are left out. CP-SAT needs
integer costs: integral closures are used as they are (exact); otherwise costs are
scaled by ``cost_scale`` (recorded in ``stats.extra``) and rounded, so the proof is
exact up to that resolution, and the driver recomputes the true cost of the walk.

The model is written into CP-SAT's protocol buffer in bulk (one literal per arc,
the circuit, the objective and the hint as whole arrays): on 500 terminals that is
a quarter of a second where one Python call per arc took seconds.

Time limits: the hint (the heuristic's order, or the caller's) is the walk in
hand from the start. OR-Tools is imported in the background and not waited for
past the deadline (:mod:`mustpass.warmup`), the clock is read between
building and solving, and CP-SAT gets the time left (its ``max_time_in_seconds``;
it runs in a thread of its own, told to ``stop_search`` at the deadline if still
running), without presolve probing when that would take more than a tenth of it. Whenever CP-SAT has no walk when it
stops, or is never started, the hint is returned as ``feasible``.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from mustpass.errors import SolverError
from mustpass.problem import Instance
from mustpass.search.costs import integer_costs
from mustpass.search.heuristics import heuristic_order
from mustpass.search.ordering import HintOrdering
from mustpass.solvers.calibration import estimator
from mustpass.solvers.spec import MISSION_CONSTRAINTS, SolverSpec
from mustpass.solvers.result import SolverResult, Status
from mustpass.solvers.backends import BACKENDS, backend, run_until
from mustpass.solvers.result import REPORT_MARGIN, walk_result

__all__ = ["solve_cpsat"]

#: Below this many seconds left, CP-SAT is not started (it needs about as much to
#: load a model of a few thousand arcs and return).
_MIN_SOLVE_S = 0.02
#: Seconds per arc to build the model (0.5 s for 253,009 arcs on the 2-core machine).
_BUILD_S_PER_ARC = 2e-6
#: Seconds per arc of CP-SAT's presolve probing (two passes; measured on 150 terminals,
#: 22,650 arcs: 2.2 s on the 2-core reference machine).
_PROBING_S_PER_ARC = 1e-4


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
        counts in the solve). Without it, a heuristic order is hinted. Either is
        the walk returned (``feasible``) when the time limit stops CP-SAT before it
        has one of its own.
    use_heuristic_hint:
        Hint the heuristic order when no ``hint`` is given (without a hint, a
        walk returned on time-out is the heuristic walk, as far as the deadline let it
        get: the nearest-neighbour order at the least).
    """
    stop = None if deadline is None else deadline - REPORT_MARGIN
    D = inst.closure.dist
    T = D.shape[0]
    hint = _hint_order(inst, hint, T)
    if hint is None and use_heuristic_hint:
        hint = heuristic_order(D, deadline=stop)
    C, scale = integer_costs(D, T)
    extra: dict[str, Any] = {"cpsat_status": "NOT_STARTED", "cost_scale": scale, "workers": int(workers)}
    # Not waited for, nor built, past the time that building and a first solve need.
    arcs = int(np.isfinite(D).sum())
    start_s = _BUILD_S_PER_ARC * arcs + _MIN_SOLVE_S
    cp_model = backend(BACKENDS["cpsat"], None if stop is None else stop - time.perf_counter() - start_s)
    if cp_model is None or _left(stop) < start_s:
        loading = " (OR-Tools not loaded yet)" if cp_model is None else ""
        return _hinted(inst, hint, stop, f"time limit reached: too little time left to start CP-SAT{loading}", extra)
    model, tails, heads = _model(cp_model, D, C, hint)
    left = _left(stop)
    if left < _MIN_SOLVE_S:
        return _hinted(inst, hint, stop, "time limit reached while building the CP-SAT model", extra)
    solver = cp_model.CpSolver()
    solver.parameters.num_workers = max(1, int(workers))
    solver.parameters.log_search_progress = bool(log)
    if math.isfinite(left):
        solver.parameters.max_time_in_seconds = left - min(0.05, 0.1 * left)  # to return by ``left``
        if left < 10 * _PROBING_S_PER_ARC * tails.size:
            # Probing would take a large share of the time (on 150 terminals it took 2.2 s
            # of a 3 s limit and CP-SAT stopped after presolve, with no walk and no bound).
            solver.parameters.cp_model_probing_level = 0
    # CP-SAT checks its limit coarsely while it loads and presolves a large model: it
    # runs in a thread of its own, told to stop at the deadline and left to end alone.
    done, code = run_until(lambda: solver.solve(model), None if stop is None else left, "mustpass-cpsat")
    if not done:
        solver.stop_search()
        extra["cpsat_status"] = "STOPPED_AT_DEADLINE"
        return _hinted(inst, hint, stop, "time limit reached before CP-SAT returned; the hint", extra)
    extra.update(cpsat_status=solver.status_name(code), branches=int(solver.num_branches),
                 conflicts=int(solver.num_conflicts))
    counters = {"nodes": int(solver.num_branches), "backtracks": int(solver.num_conflicts), "extra": extra}
    if code == cp_model.MODEL_INVALID:
        raise RuntimeError(f"CP-SAT rejected the model: {model.validate()}")
    if code == cp_model.INFEASIBLE:
        return SolverResult(Status.INFEASIBLE, lower_bound=math.inf, message="CP-SAT proved that no order of the "
                            "mandatory nodes can be walked", **counters)
    # A proved bound on the true costs: the rounding of each of the T - 1 arcs of a
    # walk moves its scaled cost by at most 1/2.
    bound = (solver.best_objective_bound - (0.0 if scale == 1.0 else 0.5 * (T - 1))) / scale
    if code not in (cp_model.OPTIMAL, cp_model.FEASIBLE):
        return _hinted(inst, hint, stop, "time limit reached before CP-SAT had a walk of its own; the hint",
                       extra, lower_bound=bound, nodes=counters["nodes"], backtracks=counters["backtracks"])
    on = np.array(solver.response_proto.solution, dtype=np.int64)[: tails.size] > 0
    succ = dict(zip(tails[on].tolist(), heads[on].tolist()))
    order = [0]
    while order[-1] != T - 1:
        order.append(succ[order[-1]])
    if code == cp_model.OPTIMAL:
        cost = solver.objective_value / scale
        return SolverResult(Status.OPTIMAL, order=order, cost=cost, lower_bound=cost, **counters)
    if hint is not None and inst.closure.order_cost(hint) < inst.closure.order_cost(order):
        order = list(hint)  # stopped before it took up the hint
    return walk_result(inst, order, "time limit reached", lower_bound=bound, **counters)


def _left(stop: float | None) -> float:
    return math.inf if stop is None else stop - time.perf_counter()


def _hint_order(inst: Instance, hint: list[int] | HintOrdering | None, T: int) -> list[int] | None:
    """The caller's hint as a terminal order (computed by a :class:`HintOrdering`);
    :class:`SolverError` when it is not an order of the ``T`` terminals from ``0`` to ``T - 1``."""
    if isinstance(hint, HintOrdering):
        hint = list(hint.hint(inst))
    elif hint is not None and not isinstance(hint, (list, tuple, np.ndarray)):
        raise SolverError(f"cpsat's hint is a terminal order or an object with hint(inst), got {hint!r}")
    if hint is None:
        return None
    order = [int(v) for v in hint]
    if sorted(order) != list(range(T)) or order[0] != 0 or order[-1] != T - 1:
        raise SolverError(f"cpsat's hint must order the {T} terminals 0..{T - 1} from 0 (the start) to "
                          f"{T - 1} (the end), got {order[:8]}{'...' if len(order) > 8 else ''}")
    return order


def _hinted(inst: Instance, hint: list[int] | None, stop: float | None, message: str, extra: dict[str, Any],
            **fields: Any) -> SolverResult:
    """Stopped with no walk of CP-SAT's own: the hint as ``feasible`` (without one,
    the heuristic walk, as far as ``stop`` lets it get: the nearest-neighbour order
    when ``stop`` has passed)."""
    order = hint if hint is not None else heuristic_order(inst.closure.dist, deadline=stop)
    return walk_result(inst, order, message, extra=extra, **fields)


def _model(cp_model: Any, D: np.ndarray, C: np.ndarray, hint: list[int] | None) -> tuple[Any, np.ndarray, np.ndarray]:
    """The circuit model over the usable arcs ``tails[i] -> heads[i]`` (literal ``i``)
    and the fixed arc ``d -> s``, written into CP-SAT's proto as whole arrays."""
    T = D.shape[0]
    usable = np.isfinite(D)
    np.fill_diagonal(usable, False)
    usable[:, 0] = False
    usable[T - 1, :] = False
    tails, heads = np.nonzero(usable)
    n = tails.size
    model = cp_model.CpModel()
    proto = model.proto
    if n:
        var = proto.variables.add()
        var.domain.extend([0, 1])
        proto.variables.extend([var] * (n - 1))
    back = proto.variables.add()  # literal n: the fixed arc d -> s
    back.domain.extend([1, 1])
    circuit = proto.constraints.add().circuit
    circuit.tails.extend([*tails.tolist(), T - 1])
    circuit.heads.extend([*heads.tolist(), 0])
    circuit.literals.extend(range(n + 1))
    proto.objective.vars.extend(range(n))
    proto.objective.coeffs.extend(C[tails, heads].tolist())
    if hint is not None:
        nxt = np.full(T, -1, dtype=np.int64)
        nxt[hint[:-1]] = hint[1:]
        proto.solution_hint.vars.extend(range(n))
        proto.solution_hint.values.extend((nxt[tails] == heads).astype(np.int64).tolist())
    return model, tails, heads


def solve_mission(problem: Any, *, deadline: float | None = None, workers: int = 1) -> Any:
    """The mission engine of ``cpsat``: :func:`mustpass.solvers.missions.cpsat.solve_mission_cpsat`."""
    from mustpass.solvers.missions.cpsat import solve_mission_cpsat

    return solve_mission_cpsat(problem, deadline=deadline, workers=workers)


SPEC = SolverSpec(
    name="cpsat",
    run=solve_cpsat,
    constraints=MISSION_CONSTRAINTS,
    mission_run=solve_mission,
    exact=True,
    anytime=True,
    max_k=None,
    estimate=estimator("cpsat"),
    description="OR-Tools CP-SAT, AddCircuit over the closure; exact and anytime",
)
