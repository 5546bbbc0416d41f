"""``bnb``: anytime depth-first branch and bound over the closure.

Notes
-----
A search node is a prefix ``s = t_0, t_1, ..., t_j`` of distinct mandatory
terminals; its children append one unvisited terminal, ordered by a pluggable
value ordering. A node with cost ``g`` is pruned when ``g + LB(t_j, U) >= best``
where ``U`` is the unvisited set and ``LB`` the larger of

* the Held–Karp (Lagrangian 1-tree) path bound over ``{t_j} ∪ U ∪ {d}``, with
  multipliers from subgradient ascent at the root, reused at every node
  (:mod:`mustpass.search.bounds`), and
* on directed closures, the cheapest-entry bound.

Two dominance rules prune prefixes that a cheaper prefix with the same visited
set and the same last terminal already covers:

* swap: ``... x, a, b, c`` is pruned when ``... x, b, a, c`` is strictly cheaper;
* a transposition table keyed by (visited set, last terminal) -- Zobrist hashing,
  64-bit keys in a 2^20-slot table -- prunes a prefix no cheaper than one seen.
  (A false match needs a 64-bit hash collision.)

The initial incumbent is the heuristic walk (2-opt/or-opt from three start orders,
:func:`~mustpass.search.heuristics.heuristic_order`). The DFS runs in
a numba kernel that stops every ``chunk`` nodes (and at each new incumbent) so that
the Python driver can honour the time limit and log incumbents; on time-out the
lower bound is the least bound among the still-open children (when computing it
fits before the deadline; else the root bound). The kernels are loaded when this
module is imported (:mod:`mustpass.warmup`).

Value ordering: the root's children are ranked by a
:class:`~mustpass.search.ordering.Ordering` (``nearest`` by default, any object with
``rank``); each ranked child is searched in turn with the shared incumbent. Inside
the kernel children come nearest-first (``inner="nearest"``) or in a seeded random
order (``inner="random"``), or by the ordering's own priority matrix
(``inner="ordering"``, e.g. the network applied at every terminal, batched).

Precedence (:func:`solve_mission`): a mission with precedences ``a`` before ``b``
(and, optionally, direct legs and a budget; cost objective, every waypoint
mandatory, a fixed end) is searched over its leg costs by the same kernel. A child
``v`` is taken only when every predecessor of ``v`` is on the path (a list per
terminal). The rest stays sound: the Held–Karp bound over the unvisited terminals
ignores precedence and so bounds the precedence-feasible completions too; the
transposition table's (visited set, last terminal) allows the same completions
whatever the order inside the set; the swap rule is skipped when ``a`` must precede
``cur`` (the swapped prefix ``x, cur, a`` would break it, and the rest of the
order is unchanged). A precedence cycle is refused before the search. The first
incumbent is the heuristic walk made to meet the precedences (a stable topological
sort of it, then precedence-keeping or-opt,
:func:`~mustpass.solvers.precedence.start_order`); with a budget, a walk over it
is no incumbent and the search looks for one below the budget. On time-out the
bound is the least over the open children, as for the bare problem.
"""

from __future__ import annotations

import math
import time
from typing import Any

import networkx as nx
import numba
import numpy as np

from mustpass.problem import Instance, make_instance
from mustpass.search.bounds import entry_bound, held_karp_multipliers, mst_bound
from mustpass.search.heuristics import heuristic_order
from mustpass.search.ordering import Ordering, PriorityOrdering, make_ordering
from mustpass.solvers.calibration import estimator
from mustpass.solvers.spec import SolverSpec
from mustpass.solvers.result import SolverResult, Status
from mustpass._kernels import load_kernels
from mustpass.solvers.result import REPORT_MARGIN, walk_result

__all__ = ["solve_bnb", "solve_mission"]

_TABLE_BITS = 20

# The precedence arguments of :func:`_dfs` for the bare problem (none).
_NO_PREDS = np.zeros(0, dtype=np.int64)
_NO_BEFORE = np.zeros((1, 1), dtype=np.bool_)

# Slots of the int64 ``state`` array that carries the DFS's position and counters
# between calls of the resumable kernel (plain module-level ints: numba reads them
# as compile-time constants).
_DEPTH = 0  # stack depth to resume at (0: the tree is exhausted)
_NODES = 1  # search nodes expanded (complete orders included)
_PRUNED = 2  # children pruned by the incumbent (cost or bound)
_SWAPS = 3  # children pruned by swap dominance
_TABLE_HITS = 4  # children pruned by the transposition table
_STATUS = 5  # why the kernel returned, one of the three values below
_PRECEDENCE = 6  # children skipped because a predecessor is still unvisited
_STATE_SIZE = 7

# Values of ``state[_STATUS]``.
_BUDGET_USED = 0  # ``budget`` bound evaluations done: call again to resume
_NEW_INCUMBENT = 1  # ``best`` improved: call again to resume
_FINISHED = 2  # the tree is exhausted: ``best`` is optimal


@numba.njit(cache=True)
def _lb(C, D, pi, directed, nodes, m, cur, end):
    b = mst_bound(C, pi, nodes, m, cur, end)
    if directed:
        e = entry_bound(D, nodes, m, cur, end)
        if e > b:
            b = e
    return b


@numba.njit(cache=True)
def _dfs(D, C, P, pi, directed, zob, tkeys, tvals, state, path, g, cand, ncand, pos, inpath,
         best_path, best, budget, eps, has_prec, pstart, plist, before):
    """Resumable DFS over the stack ``path, g, cand, ncand, pos``.

    ``state`` holds the depth to resume at and the counters, in the slots
    ``_DEPTH, _NODES, _PRUNED, _SWAPS, _TABLE_HITS, _PRECEDENCE``; on return
    ``state[_STATUS]`` says why: ``_BUDGET_USED`` or ``_NEW_INCUMBENT`` (call again
    to resume) or ``_FINISHED`` (tree exhausted).

    With ``has_prec`` a child ``c`` is taken only when its predecessors
    ``plist[pstart[c]:pstart[c + 1]]`` are all on the path, and the swap rule
    skips a pair ``a, cur`` with ``before[a, cur]`` (the swapped order breaks it).
    """
    T = D.shape[0]
    end = T - 1
    k = T - 2
    nodes_buf = np.empty(T, dtype=np.int64)
    mask_bits = _TABLE_BITS
    tmask = (1 << mask_bits) - 1
    depth = state[_DEPTH]
    used = 0
    while depth >= 1:
        cur = path[depth - 1]
        if pos[depth - 1] >= ncand[depth - 1]:
            # all children of the node at depth-1 done: backtrack
            depth -= 1
            if depth >= 1:
                inpath[path[depth]] = False
            continue
        c = cand[depth - 1, pos[depth - 1]]
        pos[depth - 1] += 1
        if has_prec:
            ready = True
            for q in range(pstart[c], pstart[c + 1]):
                if not inpath[plist[q]]:
                    ready = False
                    break
            if not ready:
                state[_PRECEDENCE] += 1
                continue
        gc = g[depth - 1] + D[cur, c]
        if gc >= best[0] - eps:
            state[_PRUNED] += 1
            continue
        # swap dominance: ... x, a, cur, c  vs  ... x, cur, a, c
        if depth >= 3:
            a = path[depth - 2]
            x = path[depth - 3]
            if (not (has_prec and before[a, cur])
                    and D[x, cur] + D[cur, a] + D[a, c] < D[x, a] + D[a, cur] + D[cur, c] - eps):
                state[_SWAPS] += 1
                continue
        # the remaining set after moving to c
        m = 0
        nodes_buf[m] = c
        m += 1
        h = zob[c]
        for v in range(1, k + 1):
            if not inpath[v] and v != c:
                nodes_buf[m] = v
                m += 1
            elif inpath[v] or v == c:
                h ^= zob[T + v]
        nodes_buf[m] = end
        m += 1
        if m == 2:  # every mandatory terminal visited: close at d
            total = gc + D[c, end]
            state[_NODES] += 1
            if total < best[0] - eps:
                best[0] = total
                for i in range(depth):
                    best_path[i] = path[i]
                best_path[depth] = c
                best_path[depth + 1] = end
                state[_DEPTH] = depth
                state[_STATUS] = _NEW_INCUMBENT
                return
            state[_PRUNED] += 1
            continue
        slot = h & tmask
        if tkeys[slot] == h and tvals[slot] <= gc + eps:
            state[_TABLE_HITS] += 1
            continue
        lb = _lb(C, D, pi, directed, nodes_buf, m, c, end)
        used += 1
        if used >= budget:  # resume this child later: undo its consumption
            pos[depth - 1] -= 1
            state[_DEPTH] = depth
            state[_STATUS] = _BUDGET_USED
            return
        if gc + lb >= best[0] - eps:
            state[_PRUNED] += 1
            continue
        tkeys[slot] = h
        tvals[slot] = gc
        # expand c: children = unvisited terminals, by priority P[c, v]
        path[depth] = c
        inpath[c] = True
        g[depth] = gc
        n = 0
        for i in range(1, m - 1):
            cand[depth, n] = nodes_buf[i]
            n += 1
        # insertion sort by priority (n is small)
        for i in range(1, n):
            v = cand[depth, i]
            pv = P[c, v]
            j = i - 1
            while j >= 0 and P[c, cand[depth, j]] > pv:
                cand[depth, j + 1] = cand[depth, j]
                j -= 1
            cand[depth, j + 1] = v
        ncand[depth] = n
        pos[depth] = 0
        depth += 1
        state[_NODES] += 1
    state[_DEPTH] = 0
    state[_STATUS] = _FINISHED


@numba.njit(cache=True)
def _open_bound(D, C, pi, directed, path, g, cand, ncand, pos, depth, best, work_limit):
    """Least ``g + LB`` over the children still open on the stack (for the gap).

    Returns ``-inf`` when that would cost more than ``work_limit`` operations
    (the caller then falls back on the root bound).
    """
    T = D.shape[0]
    end = T - 1
    k = T - 2
    work = 0
    for lvl in range(depth):
        work += (ncand[lvl] - pos[lvl]) * T * T
    if work > work_limit:
        return -np.inf
    nodes_buf = np.empty(T, dtype=np.int64)
    visited = np.zeros(T, dtype=np.bool_)
    low = best
    for lvl in range(depth):
        cur = path[lvl]
        visited[cur] = True
        for t in range(pos[lvl], ncand[lvl]):
            c = cand[lvl, t]
            gc = g[lvl] + D[cur, c]
            m = 0
            nodes_buf[m] = c
            m += 1
            for v in range(1, k + 1):
                if not visited[v] and v != c:
                    nodes_buf[m] = v
                    m += 1
            nodes_buf[m] = end
            m += 1
            if m == 2:
                val = gc + D[c, end]
            else:
                val = gc + _lb(C, D, pi, directed, nodes_buf, m, c, end)
            if val < low:
                low = val
    return low


def solve_bnb(
    inst: Instance,
    *,
    deadline: float | None = None,
    ordering: Ordering | str | None = None,
    inner: str = "nearest",
    seed: int = 0,
    subgradient_iters: int = 300,
    chunk: int | None = None,
    **_: Any,
) -> SolverResult:
    """Depth-first branch and bound over "which mandatory node next" (see module notes).

    Parameters
    ----------
    ordering:
        Ranks the root's children (the first mandatory node after ``s``): an
        :class:`~mustpass.search.ordering.Ordering` or a name; default ``nearest``.
    inner:
        Child order inside the search: ``nearest``, ``random`` (seeded by ``seed``),
        or ``ordering``: the ordering's ``priorities(inst)`` matrix (``P[i, j]``, lower
        first: terminal ``j`` after terminal ``i``), computed once before the search
        (:meth:`mustpass.learn.GCNRolloutOrdering.priorities`: the network for every
        terminal in one batched pass).

    Under a ``deadline`` every phase is bounded: the heuristic's local search stops at
    it, the subgradient ascent gets at most a quarter of the time left, the clock is
    read between phases and every ``chunk`` bound evaluations (about 4 ms of work),
    and the bound over the open children is only computed when it fits before the
    deadline. The incumbent (the heuristic walk at the least) is returned as ``feasible``.
    """
    from mustpass.errors import SolverError

    t_start = time.perf_counter()
    stop = None if deadline is None else deadline - REPORT_MARGIN
    D = np.ascontiguousarray(inst.closure.dist, dtype=np.float64)
    T = D.shape[0]
    directed = bool(inst.graph.directed)
    C = np.minimum(D, D.T) if directed else D.copy()
    fin = np.isfinite(D)
    scale = float(np.abs(D[fin]).max()) if fin.any() else 1.0
    eps = 1e-9 * max(1.0, scale)
    order0 = heuristic_order(D, deadline=stop)
    ub = inst.closure.order_cost(order0)
    best = np.array([ub])
    best_path = np.array(order0 if math.isfinite(ub) else [0] * T, dtype=np.int64)
    incumbents: list[tuple[float, float]] = []
    if math.isfinite(ub):
        incumbents.append((time.perf_counter() - t_start, ub))
    extra: dict[str, Any] = {"heuristic_cost": float(ub)}
    progress = _Progress(inst, extra, incumbents)
    if _past(stop):
        return progress.stopped(best, best_path, -math.inf, "before the root bound")
    pi, root_lb, mst_s = _root_bound(C, ub if math.isfinite(ub) else 1e18, subgradient_iters, stop)
    extra["root_bound"] = float(root_lb)
    if not math.isfinite(root_lb):
        return SolverResult(Status.INFEASIBLE, lower_bound=math.inf, extra=extra,
                            message="the closure has no spanning path through the mandatory nodes")
    rank = make_ordering(ordering, "nearest")
    if inner == "nearest":
        P = D.copy()
    elif inner == "random":
        P = np.random.default_rng(seed).random((T, T))
    elif inner == "ordering":
        if not isinstance(rank, PriorityOrdering):
            raise SolverError(f"inner='ordering' needs an ordering with priorities(inst) (a learned one); "
                              f"{type(rank).__name__} has none")
        P = np.ascontiguousarray(rank.priorities(inst), dtype=np.float64)
        if P.shape != (T, T):
            raise SolverError(f"the ordering's priorities have shape {P.shape}, expected {(T, T)}")
    else:
        raise SolverError(f"unknown inner ordering {inner!r}; known: nearest, random, ordering")
    terms = inst.closure.terminals
    cands = [int(terms[j]) for j in range(1, T - 1)]
    ranked = rank.rank(inst, inst.start, list(inst.mandatory), cands)
    if sorted(ranked) != sorted(cands):
        raise SolverError("the ordering must return a permutation of the candidates")
    if _past(stop):
        return progress.stopped(best, best_path, root_lb, "before the search")
    pos_of = {int(terms[j]): j for j in range(1, T - 1)}
    root_children = np.array([pos_of[v] for v in ranked], dtype=np.int64)

    zob, tkeys, tvals, path, g, cand, ncand, pos, inpath, state = _search_arrays(T, root_children)
    if chunk is None:  # bound evaluations between clock checks: ~4 ms of work
        chunk = max(16, int(1e6 // (T * T)))
    timed_out = False
    while True:
        _dfs(D, C, P, pi, directed, zob, tkeys, tvals, state, path, g, cand, ncand, pos, inpath,
             best_path, best, chunk, eps, False, _NO_PREDS, _NO_PREDS, _NO_BEFORE)
        if state[_STATUS] == _NEW_INCUMBENT:
            incumbents.append((time.perf_counter() - t_start, float(best[0])))
        if state[_STATUS] == _FINISHED:
            break
        if _past(stop):
            timed_out = True
            break
    extra.update(nodes=int(state[_NODES]), pruned=int(state[_PRUNED]), swap_pruned=int(state[_SWAPS]),
                 table_pruned=int(state[_TABLE_HITS]))
    progress.nodes, progress.backtracks = int(state[_NODES]), int(state[_PRUNED] + state[_SWAPS] + state[_TABLE_HITS])
    cost = float(best[0])
    if not timed_out:
        progress.close()
        if not math.isfinite(cost):
            return SolverResult(Status.INFEASIBLE, lower_bound=math.inf, nodes=progress.nodes,
                                backtracks=progress.backtracks, extra=extra,
                                message="no order of the mandatory nodes can be walked")
        return SolverResult(Status.OPTIMAL, order=[int(v) for v in best_path], cost=cost, lower_bound=cost,
                            nodes=progress.nodes, backtracks=progress.backtracks, extra=extra, incumbents=incumbents)
    # The open children's bound, if it fits in half the time to the deadline
    # (one bound evaluation costs about one root MST, ``mst_s`` per T^2 operations).
    work = 0.5 * max(0.0, deadline - time.perf_counter()) * T * T / mst_s
    low = _open_bound(D, C, pi, directed, path, g, cand, ncand, pos, int(state[_DEPTH]), cost, min(work, 5e7))
    return progress.stopped(best, best_path, max(min(low, cost), min(root_lb, cost)), "")


def solve_mission(
    problem: Any,
    *,
    deadline: float | None = None,
    subgradient_iters: int = 300,
    chunk: int | None = None,
    heuristic: bool = True,
) -> Any:
    """The mission engine of ``bnb``: precedences (and direct legs, a budget) with the cost objective.

    ``problem`` is a :class:`~mustpass.solvers.missions.problem.MissionProblem` whose waypoints are
    all mandatory, with a fixed end and no windows or service times (else
    :class:`~mustpass.errors.SolverError` names what is not taken). The search is the one of
    :func:`solve_bnb` over the problem's leg costs, a child taken only once its predecessors are
    on the path (see the module notes); ``heuristic=False`` starts it without the first walk
    (:func:`~mustpass.solvers.precedence.start_order`), so that the search finds its own. Returns a
    :class:`~mustpass.solvers.missions.problem.MissionResult`: ``"optimal"``, ``"infeasible"``
    (proved), or on time-out ``"feasible"`` / ``"unknown"`` with a lower bound.

    Examples
    --------
    >>> from mustpass.solvers.missions.problem import problem_from_matrix
    >>> p = problem_from_matrix([[0, 1, 5, 9], [1, 0, 1, 5], [5, 1, 0, 1], [9, 5, 1, 0]],
    ...                         mandatory=[1, 2], precedence=[(2, 1)])
    >>> r = solve_mission(p)
    >>> r.status, r.order, r.value
    ('optimal', [0, 2, 1, 3], 11.0)
    """
    from mustpass.solvers.missions.problem import MissionResult
    from mustpass.solvers.precedence import only_order, order_cost, reduce_mission, start_order

    t_start = time.perf_counter()
    red = reduce_mission(problem, "bnb")
    extra: dict[str, Any] = {}

    def done(status: str, order: list[int] | None = None, value: float | None = None,
             bound: float | None = None, message: str = "", nodes: int = 0) -> Any:
        extra["seconds"] = time.perf_counter() - t_start
        return MissionResult(status, order=None if order is None else red.order_of(order), value=value,
                             bound=bound, message=message, nodes=nodes, extra=extra)

    if isinstance(red, str):
        return MissionResult("infeasible", message=red, extra={"seconds": time.perf_counter() - t_start})
    stop = None if deadline is None else deadline - REPORT_MARGIN
    D = np.ascontiguousarray(red.cost, dtype=np.float64)
    T = red.n
    budget = red.budget
    over = f"no order that meets the precedences costs at most the budget {budget:g}" if budget is not None else ""
    if T <= 3:
        order, c, why = only_order(red)
        return done("infeasible", message=why) if why else done("optimal", order, c, c)
    directed = not red.symmetric
    C = np.minimum(D, D.T) if directed else D.copy()
    fin = np.isfinite(D)
    scale = float(np.abs(D[fin]).max()) if fin.any() else 1.0
    eps = 1e-9 * max(1.0, scale)
    order0 = start_order(red, deadline=stop) if heuristic else list(range(T))
    ub = order_cost(D, order0) if heuristic else math.inf
    extra["heuristic_cost"] = ub if math.isfinite(ub) else None  # None: no first walk (JSON has no inf)
    found = math.isfinite(ub) and (budget is None or ub <= budget)
    # Without a first walk the search looks for one within the budget (a cap just above it).
    best = np.array([ub if found else (math.inf if budget is None else budget + 2 * eps)])
    best_path = np.array(order0 if found else [0] * T, dtype=np.int64)
    if _past(stop):
        return _mission_stopped(done, found, best, best_path, -math.inf)
    upper = ub if found else (budget if budget is not None else float(np.where(fin, D, 0.0).max(axis=1).sum()) + 1.0)
    pi, root_lb, mst_s = _root_bound(C, upper, subgradient_iters, stop)
    if not math.isfinite(root_lb):
        return done("infeasible", message="no order of the mandatory terminals can be walked on these legs")
    extra["root_bound"] = float(root_lb)
    if budget is not None and root_lb > budget + eps:
        return done("infeasible", message=f"every order costs at least {root_lb:g}, over the budget {budget:g}")
    pstart, plist, before = red.pred_arrays()
    nearest = 1 + np.argsort(D[0, 1 : T - 1], kind="stable")
    zob, tkeys, tvals, path, g, cand, ncand, pos, inpath, state = _search_arrays(T, nearest)
    if chunk is None:
        chunk = max(16, int(1e6 // (T * T)))
    P = D.copy()
    timed_out = False
    while True:
        _dfs(D, C, P, pi, directed, zob, tkeys, tvals, state, path, g, cand, ncand, pos, inpath,
             best_path, best, chunk, eps, bool(red.pairs), pstart, plist, before)
        if state[_STATUS] == _NEW_INCUMBENT:
            found = True
        if state[_STATUS] == _FINISHED:
            break
        if _past(stop):
            timed_out = True
            break
    nodes = int(state[_NODES])
    extra.update(nodes=nodes, pruned=int(state[_PRUNED]), swap_pruned=int(state[_SWAPS]),
                 table_pruned=int(state[_TABLE_HITS]), precedence_skipped=int(state[_PRECEDENCE]))
    cost = float(best[0])
    order = [int(v) for v in best_path]
    if found and budget is not None and cost > budget:  # within the tolerance above the budget
        found = False
    if not timed_out:
        if not found:
            return done("infeasible", nodes=nodes,
                        message=over or "no order of the mandatory terminals meets the precedences on these legs")
        return done("optimal", order, cost, cost, nodes=nodes)
    work = 0.5 * max(0.0, deadline - time.perf_counter()) * T * T / mst_s if deadline is not None else 0.0
    low = _open_bound(D, C, pi, directed, path, g, cand, ncand, pos, int(state[_DEPTH]), cost, min(work, 5e7))
    return _mission_stopped(done, found, best, best_path, max(low, root_lb), nodes)


def _mission_stopped(done: Any, found: bool, best: np.ndarray, best_path: np.ndarray, bound: float,
                     nodes: int = 0) -> Any:
    """A mission search stopped by the deadline: the walk found as ``feasible``, else ``unknown``."""
    if found:
        cost = float(best[0])
        return done("feasible", [int(v) for v in best_path], cost,
                    min(bound, cost) if math.isfinite(bound) else None, "time limit reached", nodes)
    return done("unknown", bound=bound if math.isfinite(bound) else None,
                message="time limit reached before a walk was found", nodes=nodes)


def _past(stop: float | None) -> bool:
    return stop is not None and time.perf_counter() >= stop


def _root_bound(C: np.ndarray, upper: float, iters: int, stop: float | None) -> tuple[np.ndarray, float, float]:
    """Held–Karp multipliers and root bound (``held_karp_multipliers``) and the seconds
    one subgradient iteration (one MST over every terminal) takes.

    Under ``stop`` the iterations are capped to a quarter of the time left, measured
    by one-iteration runs (the quickest of three, against a descheduled one; their
    bound is kept when no more fits).
    """
    T = C.shape[0]
    t = time.perf_counter()
    if stop is None:
        pi, lb = held_karp_multipliers(C, 0, T - 1, upper, iters)
        return pi, lb, max(time.perf_counter() - t, 1e-9) / max(iters, 1)
    per = math.inf
    for _ in range(3):
        pi, lb = held_karp_multipliers(C, 0, T - 1, upper, 1)
        now = time.perf_counter()
        per, t = min(per, max(now - t, 1e-9)), now
    fit = min(iters, int(0.25 * (stop - time.perf_counter()) / per))
    if fit > 1:
        pi, lb = held_karp_multipliers(C, 0, T - 1, upper, fit)
    return pi, lb, per


class _Progress:
    """Counters and incumbents of one run, and the result when a limit stops it."""

    def __init__(self, inst: Instance, extra: dict[str, Any], incumbents: list[tuple[float, float]]) -> None:
        self.inst = inst
        self.extra = extra
        self.incumbents = incumbents
        self.nodes = 0
        self.backtracks = 0

    def close(self) -> None:
        self.extra.update(incumbents=len(self.incumbents),
                          time_to_first_incumbent_s=self.incumbents[0][0] if self.incumbents else None)

    def stopped(self, best: np.ndarray, best_path: np.ndarray, bound: float, when: str) -> SolverResult:
        """Stopped by the deadline (``when``: the phase it stopped before, or empty in
        the search): the incumbent as ``feasible`` with ``bound``, or ``unknown``."""
        self.close()
        order = [int(v) for v in best_path] if math.isfinite(best[0]) else None
        return walk_result(self.inst, order, f"time limit reached {when}".rstrip(),
                           lower_bound=bound if math.isfinite(bound) else None, nodes=self.nodes,
                           backtracks=self.backtracks, extra=self.extra, incumbents=self.incumbents)

def _search_arrays(T: int, root_children: np.ndarray) -> tuple[np.ndarray, ...]:
    """The DFS kernel's arrays for ``T`` terminals, its root's children in the order given:
    ``zob, tkeys, tvals, path, g, cand, ncand, pos, inpath, state`` (Zobrist keys from a fixed
    seed, so that runs repeat)."""
    rng = np.random.default_rng(12345)
    zob = rng.integers(1, 2**63 - 1, size=2 * T, dtype=np.int64)
    tkeys = np.zeros(1 << _TABLE_BITS, dtype=np.int64)
    tvals = np.full(1 << _TABLE_BITS, np.inf)
    path = np.zeros(T, dtype=np.int64)
    g = np.zeros(T)
    cand = np.zeros((T, T), dtype=np.int64)
    ncand = np.zeros(T, dtype=np.int64)
    pos = np.zeros(T, dtype=np.int64)
    inpath = np.zeros(T, dtype=np.bool_)
    inpath[0] = True
    cand[0, : T - 2] = root_children
    ncand[0] = T - 2
    state = np.zeros(_STATE_SIZE, dtype=np.int64)
    state[_DEPTH] = 1
    return zob, tkeys, tvals, path, g, cand, ncand, pos, inpath, state



def _warm() -> None:
    """The kernels on a 4-terminal closure, with the engine's argument types."""
    G = nx.cycle_graph(4)
    nx.set_edge_attributes(G, 1, "weight")
    inst = make_instance(G, 0, 3, [1, 2])
    solve_bnb(inst)  # _dfs, _lb, the bounds, held_karp_multipliers, the heuristics
    T = 4
    D = np.ascontiguousarray(inst.closure.dist, dtype=np.float64)
    z = np.zeros(T, dtype=np.int64)
    _open_bound(D, D.copy(), np.zeros(T), False, z, np.zeros(T), np.zeros((T, T), dtype=np.int64), z, z, 1, 1.0, 5e7)


load_kernels("bnb", _warm)


SPEC = SolverSpec(
    name="bnb",
    run=solve_bnb,
    exact=True,
    anytime=True,
    max_k=None,
    estimate=estimator("bnb"),
    description="depth-first branch and bound over the closure, Held–Karp bounds, dominance; anytime",
    constraints=frozenset({"precedence", "legs", "budget", "start_time"}),
    mission_run=solve_mission,
)
