"""The run of :func:`solve_ilp`: root LP rounds with exact separation, then MIP rounds.

One :class:`_Run` holds what a solve carries from round to round (the deadline,
the incumbent, the best bound, the root LP's solution and reduced costs, the
counters reported in ``extra``); :func:`_root` and :func:`_mip_rounds` are the two
phases, each returning the final :class:`~mustpass.solvers.result.SolverResult`
when it settles the instance.
"""

from __future__ import annotations

import math
import time
from typing import Any, Callable

import numpy as np

from mustpass.errors import SolverError
from mustpass.problem import Instance
from mustpass.search.heuristics import heuristic_order
from mustpass.solvers.ilp.model import Model
from mustpass.solvers.ilp.separation import (decompose, greedy_from_lp, patch_cycles, separate_fractional,
                                             separate_precedence, violated_prefixes)
from mustpass.solvers.precedence import repair_order
from mustpass.solvers.result import SolverResult, Status
from mustpass.solvers.backends import backend, run_until
from mustpass.solvers.result import REPORT_MARGIN, single_order_result, walk_result

__all__ = ["solve_ilp", "branch_and_cut", "highs_in_time"]

_MAX_FOUND = 200  # integer solutions kept per MIP solve for cutting their subtours
_ROOT_STALL = 20  # root rounds without bound progress before the MIP rounds start
_BUILD_S_PER_COLUMN = 2e-6  # building the model (0.13 s for 126,253 columns on the 2-core machine)
_FIRST_LP_S = 0.02  # the least worth waiting for HiGHS's import for, beyond the model
_GREEDY_S_PER_COLUMN = 6e-7  # the LP-guided greedy tour (0.08 s for 126,253 columns)


def _tol(c: float) -> float:
    """How far below a tour of cost ``c`` a bound may lie and still prove it optimal."""
    return 1e-6 + 1e-9 * abs(c)


class _Run:
    """The state of one solve over ``model``: incumbent, bound, root LP, counters.

    Attributes
    ----------
    best_order, best_cost:
        The incumbent (``None``, ``inf`` before the first tour).
    incumbents:
        ``(seconds since t0, cost)`` of each improvement.
    lower:
        The largest bound proved by any relaxation so far.
    root_x, root_L, root_rc:
        The last root LP solution, the last root LP value with dual values and
        its reduced costs (``None`` without).
    fixed:
        Columns fixed by reduced costs.
    preds:
        ``preds[b]``: the terminals to serve before ``b`` (``None``: no precedence).
    first_lp_s:
        Seconds of the first root LP solve: a MIP solve, which solves the root LP
        again after its presolve, is not started with less time left.
    found:
        Integer solutions HiGHS met during the current MIP solve.
    extra:
        The counters handed back in ``SolverResult.extra``.
    """

    def __init__(self, order_cost: Callable[[list[int]], float], model: Model, deadline: float | None, t0: float,
                 preds: tuple[tuple[int, ...], ...] | None = None) -> None:
        self.order_cost = order_cost
        self.preds = preds
        self.model = model
        self.deadline = deadline
        self.t0 = t0
        self.best_order: list[int] | None = None
        self.best_cost = math.inf
        self.incumbents: list[tuple[float, float]] = []
        self.lower = -math.inf
        self.root_x: np.ndarray | None = None
        self.root_L = -math.inf
        self.root_rc: np.ndarray | None = None
        self.fixed = np.zeros(model.n, dtype=bool)
        self.found: list[np.ndarray] = []
        self.first_lp_s = 0.0
        self.greedy_done = False
        self.extra: dict[str, Any] = {"rounds": 0, "root_rounds": 0, "cuts": 0, "lp_iterations": 0, "mip_nodes": 0,
                                      "model": "symmetric" if model.symmetric else "directed", "columns": model.n}

    # -- the clock --

    def left(self) -> float:
        """Seconds to the deadline (``inf`` without one)."""
        return math.inf if self.deadline is None else self.deadline - time.perf_counter()

    def set_time(self) -> bool:
        """Hand the time left to HiGHS; ``False`` when none is left."""
        rem = self.left()
        if rem <= 0:
            return False
        self.model.h.setOptionValue("time_limit", float(rem) if math.isfinite(rem) else self.model.inf)
        return True

    def interrupt(self, e: Any) -> None:
        """``cbMipInterrupt`` (and the simplex and IPM interrupts under a deadline):
        stop HiGHS at the deadline."""
        # Set the flag either way: HiGHS keeps it from an earlier run otherwise.
        e.interrupt(self.deadline is not None and time.perf_counter() > self.deadline)

    def solve(self) -> bool:
        """``h.run()``, waiting at most until the deadline; ``False`` if HiGHS is still
        running then.

        HiGHS does not call back while it presolves and factorises (0.3-0.6 s on 500
        terminals), so under a deadline it runs in a thread of its own
        (:func:`~mustpass.solvers.backends.run_until`; ``run`` releases the GIL): the
        solve left behind stops at its next interrupt check and must not be read or
        changed. (highspy's own ``startSolve`` allows one solve per process at a time.)
        """
        return run_until(self.model.h.run, None if self.deadline is None else self.left(), "mustpass-highs")[0]

    def on_solution(self, e: Any) -> None:
        """``cbMipSolution``: keep the integer solution to cut its subtours."""
        if len(self.found) < _MAX_FOUND:
            self.found.append(np.array(e.data_out.mip_solution, dtype=np.float64)[: self.model.n])

    # -- incumbent and bound --

    def offer(self, order: list[int]) -> None:
        """Take ``order`` as the incumbent if it is a tour cheaper than the incumbent (with
        precedences, once repaired to meet them: :func:`~mustpass.solvers.precedence.repair_order`)."""
        T = self.model.T
        if len(order) != T or order[0] != 0 or order[-1] != T - 1 or len(set(order)) != T:
            return  # not a permutation of the terminals: never hand it out
        if self.preds is not None:
            order = repair_order(order, self.preds)
        c = self.order_cost(order)
        if c < self.best_cost - 1e-12 * max(1.0, abs(c)):
            self.best_order, self.best_cost = list(order), c
            self.incumbents.append((time.perf_counter() - self.t0, c))

    def proved(self) -> bool:
        """The incumbent is within tolerance of the bound."""
        return self.best_order is not None and self.best_cost <= self.lower + _tol(self.best_cost)

    def try_greedy(self) -> None:
        """Offer the LP-guided greedy tour once, from the last root LP solution, if it
        can be built before the deadline (the report margin included: it is the last
        thing a stopped run does)."""
        if self.left() + REPORT_MARGIN < _GREEDY_S_PER_COLUMN * self.model.n:
            return
        if not self.greedy_done and self.root_x is not None:
            self.greedy_done = True
            g = greedy_from_lp(self.model, self.root_x, deadline=self.deadline)
            if g is not None:
                self.offer(g)

    def fix_columns(self) -> None:
        """Reduced-cost fixing against the incumbent: a column whose reduced cost
        lifts the root LP bound above the incumbent cost is 0 in every better tour
        (and one at its upper bound whose removal would do so is 1)."""
        if self.root_rc is None or not math.isfinite(self.best_cost):
            return
        model, fixed, T = self.model, self.fixed, self.model.T
        slack = self.best_cost + _tol(self.best_cost) - self.root_L
        to0 = ~fixed & (self.root_rc > slack)
        to1 = ~fixed & (-self.root_rc > slack)
        if model.symmetric:
            to0[model.index[0, T - 1]] = to1[model.index[0, T - 1]] = False
        for mask, v in ((to0, 0.0), (to1, 1.0)):
            idx = np.flatnonzero(mask).astype(np.int32)
            if idx.size:
                model.h.changeColsBounds(idx.size, idx, np.full(idx.size, v), np.full(idx.size, v))
                fixed[idx] = True
        self.extra["fixed_columns"] = int(fixed.sum())

    # -- results --

    def result(self, status: Status, message: str) -> SolverResult:
        """The result with ``status``, the incumbent and the bound (capped at the incumbent)."""
        extra = self.extra
        extra["cuts"] = self.model.cuts
        if self.model.pairs:
            extra["precedence_cuts"] = self.model.precedence_cuts
        extra.setdefault("root_cuts", self.model.cuts)
        extra["time_s"] = time.perf_counter() - self.t0
        nodes, incumbents = extra["mip_nodes"], self.incumbents
        if status is Status.INFEASIBLE:
            return SolverResult(status, lower_bound=math.inf, nodes=nodes, extra=extra,
                                incumbents=incumbents, message=message)
        best_order, best_cost = self.best_order, self.best_cost
        lb = best_cost if status is Status.OPTIMAL else (self.lower if math.isfinite(self.lower) else None)
        if lb is not None and best_order is not None:
            lb = min(lb, best_cost)
        if best_order is not None and math.isfinite(best_cost):
            extra["mip_gap"] = 0.0 if status is Status.OPTIMAL else (
                None if lb is None else (best_cost - lb) / max(abs(best_cost), 1e-12))
            return SolverResult(status, order=best_order, cost=best_cost, lower_bound=lb,
                                nodes=nodes, extra=extra, incumbents=incumbents, message=message)
        return SolverResult(Status.UNKNOWN, lower_bound=lb, nodes=nodes, extra=extra,
                            incumbents=incumbents, message=message)

    def stopped(self, message: str) -> SolverResult:
        """Stopped before a proof: the incumbent if any."""
        return self.result(Status.FEASIBLE if self.best_order is not None else Status.UNKNOWN, message)

    def timed_out(self) -> SolverResult:
        """Out of time: the greedy tour is still offered (it is cheap), then the incumbent."""
        self.try_greedy()
        return self.stopped("time limit reached")


def solve_ilp(
    inst: Instance,
    *,
    deadline: float | None = None,
    root_cuts: bool = True,
    max_root_rounds: int = 500,
    max_rounds: int | None = None,
    solution_cuts: bool = True,
    reduced_cost_fixing: bool = True,
    formulation: str = "auto",
    highs_options: dict[str, Any] | None = None,
    log: bool = False,
    log_rounds: bool = False,
    **_: Any,
) -> SolverResult:
    """Branch and cut with HiGHS over the closure of ``inst``.

    Parameters
    ----------
    root_cuts:
        Separate subtour cuts from fractional LP solutions at the root (exact,
        min-cut based) before the MIP rounds.
    max_root_rounds:
        At most this many LP re-solves at the root.
    reduced_cost_fixing:
        Fix columns by their root LP reduced costs against the incumbent.
    max_rounds:
        Stop after this many MIP solves (``None``: until proved), returning the
        best tour and the bound reached.
    solution_cuts:
        Also cut the subtours of every integer solution HiGHS finds during a MIP
        solve (not only of its optimum).
    formulation:
        ``"auto"`` (symmetric model on undirected graphs, directed otherwise),
        ``"symmetric"`` or ``"directed"`` (exact on either kind of graph).
    highs_options:
        Extra HiGHS options, set before the first solve.
    log:
        HiGHS output.
    log_rounds:
        Record ``(time, status, bound, nodes, solutions)`` of each MIP solve in
        ``extra["round_log"]``.
    """
    t0 = time.perf_counter()
    closure = inst.closure
    D = closure.dist
    T = D.shape[0]
    if formulation not in ("auto", "symmetric", "directed"):
        raise SolverError(f"ilp: formulation must be 'auto', 'symmetric' or 'directed', got {formulation!r}")
    symmetric = formulation == "symmetric" or (formulation == "auto" and not inst.graph.directed)
    if symmetric and inst.graph.directed:
        raise SolverError("ilp: the symmetric formulation needs an undirected graph")
    if T <= 3:
        return single_order_result(inst, {"rounds": 0})

    stop = None if deadline is None else deadline - REPORT_MARGIN
    heuristic = heuristic_order(D, deadline=stop)
    if not highs_in_time(T, symmetric, stop):
        return walk_result(inst, heuristic, "time limit reached before HiGHS could start; heuristic walk",
                           extra={"rounds": 0, "root_rounds": 0, "time_s": time.perf_counter() - t0})
    return branch_and_cut(D, symmetric, closure.order_cost, heuristic, stop, t0, root_cuts=root_cuts,
                          max_root_rounds=max_root_rounds, max_rounds=max_rounds, solution_cuts=solution_cuts,
                          reduced_cost_fixing=reduced_cost_fixing, highs_options=highs_options, log=log,
                          log_rounds=log_rounds)


def highs_in_time(T: int, symmetric: bool, stop: float | None) -> bool:
    """Whether HiGHS and a model over ``T`` terminals can be ready before ``stop``.

    HiGHS is imported in the background and not waited for past the time a model
    and a first LP need (see :mod:`mustpass.warmup`); no model is built that
    cannot be built in time.
    """
    build_s = _BUILD_S_PER_COLUMN * T * T / (2 if symmetric else 1)
    return stop is None or (backend("highspy", stop - time.perf_counter() - build_s - _FIRST_LP_S) is not None
                            and stop - time.perf_counter() >= build_s)


def branch_and_cut(
    D: np.ndarray,
    symmetric: bool,
    order_cost: Callable[[list[int]], float],
    first: list[int] | None,
    stop: float | None,
    t0: float,
    *,
    pairs: tuple[tuple[int, int], ...] = (),
    preds: tuple[tuple[int, ...], ...] | None = None,
    root_cuts: bool = True,
    max_root_rounds: int = 500,
    max_rounds: int | None = None,
    solution_cuts: bool = True,
    reduced_cost_fixing: bool = True,
    highs_options: dict[str, Any] | None = None,
    log: bool = False,
    log_rounds: bool = False,
    positions: bool = False,
) -> SolverResult:
    """The root rounds and the MIP rounds over the leg costs ``D`` (``T >= 4`` terminals), from
    the tour ``first`` (``None``: none), until ``stop``; ``order_cost`` prices a tour. ``pairs``: terminals
    ``(a, b)`` with ``a`` served before ``b`` (``preds`` the same as lists), separated as
    precedence cuts (:meth:`~mustpass.solvers.ilp.model.Model.add_precedence_cuts`);
    ``positions``: the directed model gets position columns too
    (:meth:`~mustpass.solvers.ilp.model.Model._position_rows`). The other options are those
    of :func:`solve_ilp`."""
    model = Model(D, symmetric, log, pairs, positions)
    for key, val in (highs_options or {}).items():
        model.h.setOptionValue(key, val)
    run = _Run(order_cost, model, stop, t0, preds if pairs else None)
    if first is not None:
        run.offer(first)
    model.h.cbMipInterrupt.subscribe(run.interrupt)
    if stop is not None:
        model.h.cbSimplexInterrupt.subscribe(run.interrupt)
        model.h.cbIpmInterrupt.subscribe(run.interrupt)
    if solution_cuts:
        model.h.cbMipSolution.subscribe(run.on_solution)
    if model.empty_degree:
        return run.result(Status.INFEASIBLE,
                          "no order of the mandatory nodes can be walked (a terminal has no usable arc)")
    done = _root(run, root_cuts, max_root_rounds)
    if done is not None:
        return done
    run.try_greedy()
    return _mip_rounds(run, reduced_cost_fixing, max_rounds, log_rounds)


def _root(run: _Run, root_cuts: bool, max_root_rounds: int) -> SolverResult | None:
    """LP relaxation with exact fractional separation until no cut is violated or
    the bound stalls; the result if that settles the instance, else ``None``."""
    import highspy

    Hs = highspy.HighsModelStatus
    model, h, extra = run.model, run.model.h, run.extra
    stall = 0
    separation_s = 0.0  # the last separation's seconds: the next one is not started without them
    for _ in range(max_root_rounds if root_cuts else 1):
        t = time.perf_counter()
        if not run.set_time() or not run.solve():
            return run.timed_out()
        if not extra["root_rounds"]:
            run.first_lp_s = time.perf_counter() - t
        st = h.getModelStatus()
        extra["root_rounds"] += 1
        extra["lp_iterations"] += int(h.getInfo().simplex_iteration_count)
        if st in (Hs.kInfeasible, Hs.kUnboundedOrInfeasible):
            return run.result(Status.INFEASIBLE,
                              "the LP relaxation is infeasible: no order of the mandatory nodes can be walked")
        if st != Hs.kOptimal:
            if run.left() <= 0:
                return run.timed_out()
            break
        val = float(h.getInfo().objective_function_value)
        stall = stall + 1 if val <= run.lower + 1e-9 * max(1.0, abs(val)) else 0
        run.lower = max(run.lower, val)
        sol_lp = h.getSolution()
        run.root_x = np.asarray(sol_lp.col_value, dtype=np.float64)[: model.n]
        if sol_lp.dual_valid:
            run.root_L, run.root_rc = val, np.asarray(sol_lp.col_dual, dtype=np.float64)[: model.n]
        if run.proved():
            extra["root_bound"] = run.lower
            return run.result(Status.OPTIMAL, "")
        if not root_cuts or stall >= _ROOT_STALL:
            break
        if run.left() < separation_s:
            return run.timed_out()
        t = time.perf_counter()
        sets = separate_fractional(model, run.root_x)
        added = model.add_cuts(sets) if sets else 0
        if not added and model.pairs:  # the subtours are closed: the precedences, by max-flow
            added = model.add_precedence_cuts(separate_precedence(model, run.root_x))
        separation_s = time.perf_counter() - t
        if not added:
            break
    extra["root_bound"] = run.lower
    extra["root_cuts"] = model.cuts
    return None


def _mip_rounds(run: _Run, reduced_cost_fixing: bool, max_rounds: int | None, log_rounds: bool) -> SolverResult:
    """MIP solves over the cuts so far, cutting the subtours of the solutions met,
    until the optimum is a tour (or the bound meets the incumbent)."""
    import highspy

    Hs = highspy.HighsModelStatus
    model, h, extra = run.model, run.model.h, run.extra
    extra["fixed_columns"] = 0
    h.changeColsIntegrality(model.n, np.arange(model.n, dtype=np.int32), np.ones(model.n, dtype=np.uint8))
    while True:
        if not run.set_time() or run.left() < run.first_lp_s:  # no time for the MIP to get past its root
            return run.timed_out()
        if reduced_cost_fixing:
            run.fix_columns()
        run.found.clear()
        if not run.solve():  # HiGHS still running (and not to be touched): its tours so far
            extra["rounds"] += 1
            sols = list(run.found)
            if log_rounds:
                extra.setdefault("round_log", []).append(
                    (round(time.perf_counter() - run.t0, 3), "left running at the deadline", -math.inf, 0, len(sols)))
            _take_solutions(run, sols, False)
            return run.timed_out()
        extra["rounds"] += 1
        info = h.getInfo()
        extra["mip_nodes"] += int(info.mip_node_count)
        extra["lp_iterations"] += int(info.simplex_iteration_count)
        st = h.getModelStatus()
        bound = float(info.mip_dual_bound)
        if math.isfinite(bound) and st in (Hs.kOptimal, Hs.kTimeLimit, Hs.kInterrupt):
            run.lower = max(run.lower, bound)
        if st == Hs.kInfeasible:
            if run.best_order is not None and run.fixed.any():  # no tour beats the incumbent
                run.lower = max(run.lower, run.best_cost)
                return run.result(Status.OPTIMAL, "")
            if run.best_order is None:
                return run.result(Status.INFEASIBLE, "HiGHS proved that no order of the mandatory nodes can be walked")
            return run.result(Status.FEASIBLE, "HiGHS reported infeasible with a tour in hand (numerical trouble)")
        sols = list(run.found)
        if log_rounds:
            extra.setdefault("round_log", []).append(
                (round(time.perf_counter() - run.t0, 3), h.modelStatusToString(st), bound,
                 int(info.mip_node_count), len(sols)))
        if st == Hs.kOptimal:
            sols.append(np.asarray(h.getSolution().col_value)[: model.n])
            mip_bound = float(info.objective_function_value) - 1e-6 if not math.isfinite(bound) else bound
            run.lower = max(run.lower, mip_bound)
        elif st not in (Hs.kTimeLimit, Hs.kInterrupt):
            return run.stopped(f"HiGHS stopped: {h.modelStatusToString(st)}")
        cut_sets, prec_sets, final_is_tour = _take_solutions(run, sols, st == Hs.kOptimal)
        if st != Hs.kOptimal:
            model.add_cuts(cut_sets)
            model.add_precedence_cuts(prec_sets)
            return run.timed_out()
        if final_is_tour or run.proved():
            return run.result(Status.OPTIMAL, "")
        if model.add_cuts(cut_sets) + model.add_precedence_cuts(prec_sets) == 0:
            # An optimum that is neither a tour nor cut off: should not happen.
            return run.stopped("HiGHS returned a solution that could not be separated")
        if max_rounds is not None and extra["rounds"] >= max_rounds:
            return run.stopped(f"round limit reached after {extra['rounds']} MIP solves")


def _take_solutions(run: _Run, sols: list[np.ndarray],
                    last_is_optimum: bool) -> tuple[list[np.ndarray], list[np.ndarray], bool]:
    """Offer the tours among the integer solutions ``sols`` (and the patched tour of
    each with subtours); returns the subtours' node sets, the precedence cut sets (the
    prefix of the ``s -> d`` path up to each ``b`` not served after its ``a``) and
    whether the last solution, the MIP optimum when ``last_is_optimum``, is a tour
    that meets the precedences."""
    T = run.model.T
    cut_sets = []
    prec_sets: list[np.ndarray] = []
    final_is_tour = False
    for i, x in enumerate(sols):
        dec = decompose(run.model, x)
        if dec is None:
            continue
        path, cycles = dec
        broken = violated_prefixes(T, path, run.model.pairs)
        prec_sets.extend(broken)
        if not cycles:
            run.offer(path)
            if i == len(sols) - 1 and last_is_optimum and not broken:
                final_is_tour = True
            continue
        for cyc in cycles:
            S = np.zeros(T, dtype=bool)
            S[cyc] = True
            cut_sets.append(S)
        run.offer(patch_cycles(run.model.D, path, cycles, run.model.symmetric, deadline=run.deadline))
    return cut_sets, prec_sets, final_is_tour
