"""``bac``: branch and cut over the metric closure, SCIP running the tree.

Notes
-----
Circuit nodes are the terminals ``0 = s, 1..k, k+1 = d`` (``T = k + 2``); a
Hamiltonian path ``s -> d`` is a Hamiltonian circuit through the link ``d -> s``.
Undirected graphs take the symmetric model (a binary per pair, degree 2, the
link ``{s, d}`` fixed to 1 at cost 0, distinct circuit nodes even when ``s`` and
``d`` are one graph node; cuts ``x(delta(S)) >= 2``); directed graphs the ATSP
model (a binary per usable arc, out- and in-degree 1 with the link implicit;
cuts ``x(delta-(S)) >= 1``).

1. First incumbent: :func:`~mustpass.search.heuristics.heuristic_order`; on the
   symmetric model it is then improved by iterated local search
   (:func:`~mustpass.search.heuristics.iterated_order`) for at most 1 s and 5 %
   of the time left, stopping sooner once 5,000 kicks in a row gain nothing
   (on TSPLIB up to 1,002 cities: 0.21 % above the optimum on average, against
   2.57 % before, ``benchmarks/incumbent_tsplib.py``).
2. Root (``T >= 40`` with a finite incumbent): the subtour LP on a sparse core
   (each node's ``core_neighbours`` nearest columns and the incumbent's), cut
   and priced over every column of the closure with HiGHS
   (:mod:`~mustpass.solvers.bac.root`). Its dual bound holds for every tour;
   when it meets the incumbent the instance is settled there, otherwise the
   columns whose reduced cost lifts the bound above the incumbent are dropped
   (no better tour uses them).
3. Tree: SCIP over the surviving columns (:mod:`~mustpass.solvers.bac.tree`),
   the root's cuts as initial rows, a constraint handler separating subtour
   cuts exactly on fractional points (support components, Padberg–Rinaldi
   shrinking and Stoer–Wagner on the symmetric model, max-flow on the directed
   one) and by cycles on integral points; the incumbent is SCIP's first solution.

A tour that leaves the surviving columns costs more than the incumbent ``U``
at the elimination, so every tour costs at least
``max(L_root, min(L_tree, U))``: that is the reported bound.

Proof: ``optimal`` only when SCIP reports optimal (or the root bound meets the
incumbent) *and* the walk meets the bound: with integral weights
``cost <= ceil(bound - 1e-6)``; with float weights
``cost <= bound + 1e-6 + 1e-9 |cost|`` (the tolerance is in
``extra["tolerance"]``). Under a deadline the run stops with ``feasible`` and
the bound; a SCIP or HiGHS error gives ``unknown`` with its message.
PySCIPOpt is imported only when this module is.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from mustpass.errors import SolverError
from mustpass.problem import Instance
from mustpass.search import ils_kernel  # noqa: F401 - its kernels load with the solver, before any clock
from mustpass.search.heuristics import heuristic_order, iterated_order
from mustpass.solvers.result import REPORT_MARGIN, SolverResult, Status, single_order_result
from mustpass.solvers.spec import MISSION_CONSTRAINTS, SolverSpec

__all__ = ["solve_bac"]

_ROOT_MIN_T = 40  # smaller closures go to SCIP on every column
_FIRST_TREE_RATIO = 1.5  # more survivors than this many times the LP's columns: a first tree on those
_FIRST_TREE_S = 6.0  # the first tree's most seconds
_FIRST_TREE_SHARE = 0.15  # and its most share of the time left
_ILS_MAX_S = 1.0  # the most seconds of iterated local search on the first incumbent (symmetric model)
_ILS_SHARE = 0.05  # and its most share of the time left


def solve_bac(
    inst: Instance,
    *,
    deadline: float | None = None,
    core_neighbours: int = 10,
    pricing: bool = True,
    max_price: int | None = None,
    root_from: int = _ROOT_MIN_T,
    blossom_cuts: bool = True,
    scip_cuts: bool | None = None,
    log: bool = False,
    **_: Any,
) -> SolverResult:
    """Branch and cut with SCIP over the closure of ``inst``.

    Parameters
    ----------
    core_neighbours:
        Columns per node in the root LP's core before pricing.
    pricing:
        Run the root LP on the core and drop columns by reduced cost (``False``:
        SCIP on every column).
    max_price:
        Columns priced into the root LP per round (``None``: ``T``).
    root_from:
        Least number of circuit nodes (``k + 2``) for the priced root LP; smaller
        closures go to SCIP on every column.
    blossom_cuts:
        Separate blossom inequalities (odd-component heuristic) in the tree.
    scip_cuts:
        SCIP's own separators (``None``: on trees of at most 6,000 columns).
    log:
        SCIP's output.
    """
    t0 = time.perf_counter()
    closure = inst.closure
    D = np.asarray(closure.dist, dtype=np.float64)
    T = D.shape[0]
    symmetric = not inst.graph.directed
    if T <= 3:
        return single_order_result(inst, {"model": "trivial"})
    stop = None if deadline is None else deadline - REPORT_MARGIN
    fin = D[np.isfinite(D)]
    integral = bool(np.all(fin == np.round(fin)))
    extra: dict[str, Any] = {"model": "symmetric" if symmetric else "directed",
                             "tolerance": "integral" if integral else 1e-6}
    best: dict[str, Any] = {"order": None, "cost": math.inf}
    incumbents: list[tuple[float, float]] = []

    def offer(order: list[int]) -> bool:
        if len(order) != T or order[0] != 0 or order[-1] != T - 1 or len(set(order)) != T:
            return False
        c = closure.order_cost(order)
        if c < best["cost"] - 1e-12 * max(1.0, abs(c)):
            best["order"], best["cost"] = list(order), c
            incumbents.append((time.perf_counter() - t0, c))
            return True
        return False

    def proved(lower: float) -> bool:
        c = best["cost"]
        if best["order"] is None or not math.isfinite(lower):
            return False
        return c <= math.ceil(lower - 1e-6) if integral else c <= lower + 1e-6 + 1e-9 * abs(c)

    def result(status: Status, lower: float, message: str = "") -> SolverResult:
        extra["time_s"] = time.perf_counter() - t0
        if status is Status.INFEASIBLE:
            return SolverResult(status, lower_bound=math.inf, extra=extra, message=message,
                                nodes=int(extra.get("tree_nodes", 0)))
        lb = lower if math.isfinite(lower) else None
        if best["order"] is None or status is Status.UNKNOWN:
            return SolverResult(Status.UNKNOWN, lower_bound=lb, extra=extra, incumbents=incumbents,
                                message=message, nodes=int(extra.get("tree_nodes", 0)))
        c = best["cost"]
        lb = c if status is Status.OPTIMAL else (None if lb is None else min(lb, c))
        return SolverResult(status, order=best["order"], cost=c, lower_bound=lb, extra=extra,
                            incumbents=incumbents, message=message, nodes=int(extra.get("tree_nodes", 0)))

    offer(heuristic_order(D, deadline=stop))
    extra["heuristic_cost"] = best["cost"]
    if symmetric and T >= 8 and best["order"] is not None:
        left = math.inf if stop is None else stop - time.perf_counter()
        t_ils = time.perf_counter()
        offer(iterated_order(D, best["order"], t_ils + max(0.0, min(_ILS_MAX_S, _ILS_SHARE * left))))
        extra["ils_cost"] = best["cost"]
        extra["ils_s"] = time.perf_counter() - t_ils
    try:
        return _run(D, symmetric, stop, offer, proved, result, best, extra,
                    core_neighbours, pricing and T >= root_from, max_price or T,
                    {"log": log, "blossom_cuts": blossom_cuts, "scip_cuts": scip_cuts})
    except Exception as exc:  # noqa: BLE001 - a SCIP or HiGHS failure: reported, never a proof
        extra["error"] = f"{type(exc).__name__}: {exc}"
        return result(Status.UNKNOWN, -math.inf, f"bac stopped by a solver error: {type(exc).__name__}: {exc}")


def _run(D: np.ndarray, symmetric: bool, stop: float | None, offer: Any, proved: Any, result: Any,
         best: dict[str, Any], extra: dict[str, Any], q: int, pricing: bool, max_price: int,
         tree_options: dict[str, Any]) -> SolverResult:
    from mustpass.solvers.bac.edges import make_edges, usable
    from mustpass.solvers.bac.root import RootLP, core_mask

    T = D.shape[0]
    lower = -math.inf
    ub0 = math.inf  # the incumbent's cost when columns were dropped
    cuts: list[np.ndarray] = []
    keep = usable(D, symmetric)
    if pricing and math.isfinite(best["cost"]):
        ub0 = best["cost"]
        lp = RootLP(D, symmetric, core_mask(D, symmetric, q, best["order"]))
        if extra["tolerance"] == "integral":
            target = ub0 - 1.0 + 1e-6  # an integral tour below the incumbent costs at most ub0 - 1
        else:
            target = ub0 - 1e-6 - 1e-9 * abs(ub0)
        status = lp.run(stop, target, max_price)
        extra.update(lp.extra)
        lower = lp.bound
        extra["root_bound"] = lower if math.isfinite(lower) else None
        if proved(lower):
            return result(Status.OPTIMAL, lower)
        if status == "time" or (stop is not None and time.perf_counter() >= stop):
            return result(Status.FEASIBLE, lower, "time limit reached in the root LP")
        if status not in ("done", "target"):
            return result(Status.UNKNOWN, lower, f"the root LP stopped: HiGHS {status}")
        _lp_tour(lp, offer, stop)
        ub0 = best["cost"]
        keep = lp.survivors(ub0, 1e-6 * max(1.0, abs(ub0)))
        cuts = lp.cuts
        core = keep & lp.inlp
        extra["survivors"] = int(keep.sum())
        if keep.sum() > _FIRST_TREE_RATIO * core.sum():
            # A first tree on the LP's own columns: its tours are tours, and a better
            # incumbent drops more columns before the tree over the survivors.
            from mustpass.solvers.bac.tree import Tree

            left = math.inf if stop is None else stop - time.perf_counter()
            first = Tree(D, make_edges(D, symmetric, core), offer, time.perf_counter()
                         + min(_FIRST_TREE_S, left * _FIRST_TREE_SHARE), cuts,
                         **{**tree_options, "scip_cuts": False})  # fast nodes: it is there for tours
            first.add_tour(best["order"])
            first.solve()
            t = first.tour()
            if t is not None:
                offer(t)
            extra["first_tree"] = {k: first.counters()[k] for k in ("tree_nodes", "tree_columns", "scip_status")}
            ub0 = best["cost"]
            keep = lp.survivors(ub0, 1e-6 * max(1.0, abs(ub0)))
            if not (keep & ~core).any() and first.m.getStatus() == "optimal":
                # every column a better tour may use was in the first tree
                lower = max(lower, min(first.dual_bound(), ub0))
                if proved(lower):
                    extra.update(first.counters())
                    return result(Status.OPTIMAL, lower)
    edges = make_edges(D, symmetric, keep)
    extra["tree_columns"] = edges.n
    if symmetric:
        stranded = bool(np.any(np.bincount(np.concatenate([edges.tails, edges.heads]), minlength=T) < 2))
    else:
        stranded = bool(np.any(np.bincount(edges.tails, minlength=T)[:-1] == 0)
                        or np.any(np.bincount(edges.heads, minlength=T)[1:] == 0))
    if stranded and not math.isfinite(ub0):  # every column is in: no circuit exists
        return result(Status.INFEASIBLE, math.inf,
                      "no order of the mandatory nodes can be walked (a terminal has no usable arc)")
    from mustpass.solvers.bac.tree import Tree

    tree = Tree(D, edges, offer, stop, cuts, **tree_options)
    if best["order"] is not None:
        tree.add_tour(best["order"])
    if stop is not None and stop - time.perf_counter() <= 0:
        return result(Status.FEASIBLE, lower, "time limit reached before the tree search")
    tree.solve()
    extra.update(tree.counters())
    status = extra["scip_status"]
    t = tree.tour()
    if t is not None:
        offer(t)
    lb_tree = tree.dual_bound()
    if status == "infeasible":
        if not math.isfinite(ub0):
            return result(Status.INFEASIBLE, math.inf, "SCIP proved that no order of the mandatory nodes can be walked")
        lb_tree = ub0
    lower = max(lower, min(lb_tree, ub0))
    extra["tree_bound"] = lb_tree if math.isfinite(lb_tree) else None
    if status == "optimal":
        if proved(lower):
            return result(Status.OPTIMAL, lower)
        return result(Status.FEASIBLE, lower, "SCIP reported optimal but the walk does not meet its bound")
    if status in ("timelimit", "userinterrupt"):
        return result(Status.FEASIBLE, lower, "time limit reached")
    return result(Status.FEASIBLE, lower, f"SCIP stopped: {status}")


def _lp_tour(lp: Any, offer: Any, stop: float | None) -> None:
    """Offer the LP-guided greedy tour of the root LP (then local search), before
    the columns are dropped against the incumbent."""
    from types import SimpleNamespace

    from mustpass.solvers.ilp.separation import greedy_from_lp

    e = lp.edges
    if lp.x.size != e.n:
        return
    index = np.full((e.T, e.T), -1, dtype=np.int64)
    index[e.tails, e.heads] = np.arange(e.n)
    if e.symmetric:
        index[e.heads, e.tails] = np.arange(e.n)
    view = SimpleNamespace(T=e.T, tails=e.tails, heads=e.heads, cost=e.cost, n=e.n, index=index, D=lp.D,
                           symmetric=e.symmetric)
    g = greedy_from_lp(view, lp.x, deadline=stop)  # type: ignore[arg-type]
    if g is not None:
        offer(g)


def solve_mission(problem: Any, *, deadline: float | None = None) -> Any:
    """The mission engines of ``bac``, both branch and cut on SCIP: optional waypoints (prize
    collecting and orienteering, :mod:`~mustpass.solvers.missions.orienteering`) when the
    mission has no time window and no precedence; time windows, service times and precedence
    (:mod:`~mustpass.solvers.missions.bc`) when every waypoint is mandatory, the end fixed and the
    objective the cost. A deadline already passed answers ``unknown`` before SCIP is imported."""
    from mustpass.solvers.missions.problem import MissionResult

    if deadline is not None and time.perf_counter() >= deadline:
        return MissionResult("unknown", message="deadline reached before the solve")
    from mustpass.solvers.missions import bc, orienteering

    if orienteering.accepts(problem):
        return orienteering.solve_orienteering(problem, deadline=deadline)
    if bc.accepts(problem):
        return bc.solve_mission_bc(problem, deadline=deadline)
    raise SolverError("solver 'bac' does not take this mix: optional waypoints, an open end or the reward "
                      "objective together with time windows or precedence, or the arrival objective; "
                      "solvers that do: dp, cpsat")


SPEC = SolverSpec(
    name="bac",
    run=solve_bac,
    constraints=MISSION_CONSTRAINTS,
    mission_run=solve_mission,
    exact=True,
    anytime=True,
    max_k=None,
    estimate=None,
    description="SCIP branch and cut over the closure (priced sparse core, exact subtour separation); "
                "missions: optional waypoints, or windows and precedence on mandatory ones; exact and anytime",
)
