"""``paper``: the paper's reference planner (section 3), on OR-Tools' original CP solver.

Model (on the raw graph, not the closure)
-----------------------------------------
One flow variable ``phi_a`` per arc ``a`` (an undirected edge gives two arcs), over
the nodes that lie on some ``s -> d`` walk (reachable from ``s``, reaching ``d``):

1. flow balance and visit bound (paper eq. 1): ``out(x) - in(x) = b_x`` with
   ``b_s = 1``, ``b_d = -1`` (0 for a closed walk) and ``out(x) <= N``;
2. start and end (eq. 2): ``out(s) >= 1`` and ``in(d) >= 1`` when the walk must move;
3. mandatory visits (eq. 3): ``in(m) >= 1`` for every ``m`` in ``M``;
4. cost (eq. 4): ``sum_a w_a phi_a``, minimised by branch and bound (``Minimize``).

Deviations, each needed for exactness (tests cross-check against ``dp``):

* The paper's eq. 2 fixes ``out(start) = 1`` and ``in(end) = 1``, which forbids
  walking back through ``s`` or ``d``; when ``s`` is a cut node with mandatory
  nodes on both sides that loses the optimum. The balance form above allows it.
* Arcs are 0/1 on undirected graphs, as in the paper: an optimal walk never uses
  an edge twice in the same direction (the loop between the two passes could be
  walked backwards, saving both passes). On directed graphs that argument fails
  (a one-way entrance to two dead-end petals must be used twice), so arcs range
  over ``0..N``. ``N`` defaults to ``k + 1``: each leg between consecutive first
  visits is a shortest path and passes a node at most once.
* **Connectivity.** Eqs. 1-4 admit cycles detached from the path (a cheap 2-cycle
  at a mandatory node "visits" it). We add the constraint that every arc with
  flow is reachable from ``s`` through arcs with flow; with the balance equations
  this is exactly the existence of an Euler walk ``s -> d`` through the chosen
  arcs (so a walk visiting ``M``). It is bound, by a final decision builder that fails on disconnected assignments — a
  checker constraint, adding no pruning of its own, so the bounding stays the
  paper's: cost so far plus what the propagation of the linear flow and cost
  constraints gives (OR-Tools' bound reasoning, comparable to CLP(FD)'s).

Search
------
Complete depth-first branch and bound with backtracking:

1. the root: the arc out of ``s`` (the first node after the start), children in
   the order of a pluggable :class:`~mustpass.search.ordering.Ordering` (the
   Dijkstra probe by default; a learned ordering plugs in here);
2. the probe (computed before the search): its arcs labelled first, flow on first.
   The paper's probe is Dijkstra's shortest path ``s -> d``. By default
   (``probe_path="follow"``) it is the shortest path from the root child being
   searched on to ``d`` (all of them from one Dijkstra into ``d``): under the
   Dijkstra root ordering the first child is the probe's first step, so both agree,
   but when another ordering (the network) picks a different first node the static
   path would immediately send a second unit of flow out of ``s`` and contradict it;
   ``probe_path="dijkstra"`` keeps the static path (measured in the README);
3. first-fail: the most constrained arc (out of a node whose balance still
   needs flow, at the node with the fewest free arcs), flow on first; arcs
   nobody needs get no flow;

all in one decision builder that also propagates connectivity.

``stats.backtracks`` counts the CP solver's failures, ``stats.nodes`` its branches.
The default time-out is 3 s, as in the paper. Under a limit, OR-Tools is imported in
the background and the model is only built when it can be in time
(:mod:`mustpass.warmup`); the labeling fails every open node at the
deadline, and the incumbent, if any, is returned (the baseline has no heuristic
walk of its own: without an incumbent the status is ``unknown``).

Why OR-Tools' original CP solver: it is a real CP engine of the paper's family
(propagation to a fixed point, ``Minimize`` branch and bound, failure counts, time
limits, custom decision builders), so the baseline is not a strawman of our own;
only the labeling (root ordering, probe, first-fail) and the connectivity
propagation run in Python, once per search node.
"""

from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.sparse.csgraph import breadth_first_order, dijkstra

from mustpass.errors import SolverError
from mustpass.problem import Instance
from mustpass.search.costs import integer_costs
from mustpass.search.ordering import Ordering, make_ordering
from mustpass.solvers.spec import SolverSpec
from mustpass.solvers.result import SolverResult, Status
from mustpass.solvers.backends import BACKENDS, backend
from mustpass.solvers.result import REPORT_MARGIN

__all__ = ["solve_paper", "DEFAULT_TIME_LIMIT", "PROBE_PATHS"]

DEFAULT_TIME_LIMIT = 3.0
#: Seconds per arc to build the flow model and the plan (0.39 s for the 9,662 arcs of
#: rome99 on the 2-core machine).
_BUILD_S_PER_ARC = 4e-5


def _useful_nodes(inst: Instance) -> np.ndarray:
    """Mask of nodes reachable from ``s`` that also reach ``d``."""
    cg = inst.graph
    fwd = np.zeros(cg.n, dtype=bool)
    fwd[breadth_first_order(cg.csr, inst.start, directed=True, return_predecessors=False)] = True
    bwd = np.zeros(cg.n, dtype=bool)
    bwd[breadth_first_order(cg.reverse_csr, inst.end, directed=True, return_predecessors=False)] = True
    return fwd & bwd


def _euler_walk(n_arcs: int, tails: np.ndarray, heads: np.ndarray, flow: np.ndarray, s: int, d: int) -> list[int]:
    """Hierholzer: an Euler walk ``s -> d`` using arc ``a`` ``flow[a]`` times."""
    out: dict[int, list[int]] = {}
    for a in range(n_arcs):
        for _ in range(int(flow[a])):
            out.setdefault(int(tails[a]), []).append(int(heads[a]))
    stack, walk = [s], []
    while stack:
        v = stack[-1]
        nxt = out.get(v)
        if nxt:
            stack.append(nxt.pop())
        else:
            walk.append(stack.pop())
    walk.reverse()
    if walk[-1] != d:
        raise RuntimeError("flow does not form an Euler walk from start to end")
    return walk


@dataclass(frozen=True)
class _Arcs:
    """The arcs between useful nodes (an undirected edge gives two arcs).

    Arc ``a`` is ``tails[a] -> heads[a]`` of weight ``w[a]``; ``tl``/``hl`` are the
    same ends as Python lists (read once per search node), ``arc_of`` maps
    ``(tail, head)`` to the arc, ``out_arcs``/``in_arcs`` a node to its arcs.
    """

    tails: np.ndarray
    heads: np.ndarray
    w: np.ndarray
    tl: list[int]
    hl: list[int]
    arc_of: dict[tuple[int, int], int]
    out_arcs: dict[int, list[int]]
    in_arcs: dict[int, list[int]]

    @property
    def n(self) -> int:
        return self.tails.size


def _useful_arcs(inst: Instance, keep: np.ndarray) -> _Arcs:
    """The arcs of ``inst.graph`` between nodes of the mask ``keep``."""
    coo = inst.graph.csr.tocoo()
    sel = keep[coo.row] & keep[coo.col]
    tails, heads, w = coo.row[sel].astype(np.int64), coo.col[sel].astype(np.int64), coo.data[sel]
    out_arcs: dict[int, list[int]] = {}
    in_arcs: dict[int, list[int]] = {}
    for a in range(tails.size):
        out_arcs.setdefault(int(tails[a]), []).append(a)
        in_arcs.setdefault(int(heads[a]), []).append(a)
    tl, hl = tails.tolist(), heads.tolist()
    arc_of = {(tl[a], hl[a]): a for a in range(tails.size)}
    return _Arcs(tails, heads, w, tl, hl, arc_of, out_arcs, in_arcs)


def _flow_model(
    solver: Any, inst: Instance, arcs: _Arcs, nodes: np.ndarray, N: int, W: np.ndarray, bound: int | None = None
) -> tuple[list[Any], Any] | None:
    """The paper's flow model (eqs. 1-4) on ``solver``: the flow variables and the
    objective; ``None`` when a terminal has no arc (no walk exists). ``bound``: the
    cost may not exceed it (the integer cost of a walk the model holds)."""
    s, d = inst.start, inst.end
    upper = 1 if not inst.graph.directed else N
    x = [solver.IntVar(0, upper, f"phi{a}") for a in range(arcs.n)]
    out_arcs, in_arcs = arcs.out_arcs, arcs.in_arcs
    for v in nodes:
        v = int(v)
        o = solver.Sum([x[a] for a in out_arcs.get(v, [])]) if v in out_arcs else None
        i = solver.Sum([x[a] for a in in_arcs.get(v, [])]) if v in in_arcs else None
        b = (1 if v == s else 0) - (1 if v == d else 0)
        lhs_o = o if o is not None else 0
        lhs_i = i if i is not None else 0
        if o is None and i is None:
            if b != 0:
                return None
            continue
        solver.Add(lhs_o - lhs_i == b)
        if o is not None:
            solver.Add(o <= N)
    for m in set(inst.mandatory):
        solver.Add(solver.Sum([x[a] for a in in_arcs.get(m, [])]) >= 1)
    if inst.k > 0 or s != d:
        solver.Add(solver.Sum([x[a] for a in out_arcs.get(s, [])]) >= 1)
        solver.Add(solver.Sum([x[a] for a in in_arcs.get(d, [])]) >= 1)
    cost = solver.ScalProd(x, [int(c) for c in W]).Var()
    if bound is not None:
        solver.Add(cost <= int(bound))
    return x, solver.Minimize(cost, 1)


def _good_walk(closure: Any) -> tuple[list[int], float] | None:
    """The heuristic walk over ``closure``'s terminals
    (:func:`~mustpass.search.heuristics.heuristic_order`) as graph indices, and its
    cost; ``None`` when it cannot be walked."""
    from mustpass.search.heuristics import heuristic_order

    order = heuristic_order(closure.dist)
    cost = closure.order_cost(order)
    return (closure.expand(order), cost) if math.isfinite(cost) else None


def _walk_bound(inst: Instance, arcs: _Arcs, W: np.ndarray, N: int) -> tuple[int, list[int], float] | None:
    """The integer cost of the heuristic walk over the instance's terminals, the walk
    and its cost, when the flow model holds it (every arc in the model, within the
    arc and visit bounds): a bound on the optimum from the start. ``None`` otherwise."""
    good = _good_walk(inst.closure)
    if good is None:
        return None
    walk, cost = good
    used: dict[int, int] = {}
    for u, v in zip(walk, walk[1:]):
        a = arcs.arc_of.get((u, v))
        if a is None:
            return None
        used[a] = used.get(a, 0) + 1
    upper = 1 if not inst.graph.directed else N
    out: dict[int, int] = {}
    for a, c in used.items():
        out[arcs.tl[a]] = out.get(arcs.tl[a], 0) + c
    if any(c > upper for c in used.values()) or any(c > N for c in out.values()):
        return None
    return int(sum(int(W[a]) * c for a, c in used.items())), walk, cost


@dataclass(frozen=True)
class _Plan:
    """What the labeling decides by, all fixed before the search.

    Attributes
    ----------
    start, mandatory:
        ``s`` and the mandatory nodes.
    must_reach:
        ``d`` and the mandatory nodes: they must stay reachable from ``s``.
    balance:
        ``out - in`` required at ``s`` and ``d`` (absent: 0).
    root_arcs:
        The arcs out of ``s`` in the ordering's order (the root's children).
    probe_arcs:
        The static probe (``probe_path="dijkstra"``): Dijkstra's shortest path ``s -> d``.
    follow:
        The following probe, per root arc: that arc and the shortest path on from its
        head to ``d`` (``probe_path="follow"``), or a good walk on from its head through
        the other mandatory nodes to ``d`` (``probe_path="walk"``).
    out_ranked, in_ranked:
        A node's out- and in-arcs in the static value order (arc weight plus its
        head's distance to ``d``).
    """

    start: int
    mandatory: tuple[int, ...]
    must_reach: list[int]
    balance: dict[int, int]
    root_arcs: list[int]
    probe_arcs: list[int]
    follow: dict[int, list[int]]
    out_ranked: dict[int, list[int]]
    in_ranked: dict[int, list[int]]


def _plan(inst: Instance, arcs: _Arcs, order_obj: Ordering, probe_path: str) -> _Plan:
    """Root children (ranked by ``order_obj``), probe paths and the static value order."""
    cg = inst.graph
    s, d = inst.start, inst.end
    tl, hl, arc_of = arcs.tl, arcs.hl, arcs.arc_of
    # 1. root: which arc leaves the start, children in the ordering's order
    succ = {int(arcs.heads[a]): a for a in arcs.out_arcs.get(s, [])}
    ranked = order_obj.rank(inst, s, list(inst.mandatory), list(succ))
    if sorted(ranked) != sorted(succ):
        raise SolverError("the ordering must return a permutation of the candidates")
    root_arcs = [succ[v] for v in ranked]
    # 2. the static probe: arcs of Dijkstra's shortest path s -> d
    probe_arcs: list[int] = []
    if probe_path == "dijkstra" and s != d:
        _, pred = dijkstra(cg.csr, directed=True, indices=s, return_predecessors=True)
        v = d
        while v != s and pred[v] >= 0:
            probe_arcs.append(arc_of[(int(pred[v]), v)])
            v = int(pred[v])
        probe_arcs.reverse()
    to_end, toward = dijkstra(cg.reverse_csr, directed=True, indices=d, return_predecessors=True)
    # probe_path == "follow": per root arc, that arc and then the shortest path on to d
    follow: dict[int, list[int]] = {}
    if probe_path == "follow":
        for a in root_arcs:
            path, v = [a], hl[a]
            while v != d and toward[v] >= 0 and (v, int(toward[v])) in arc_of:
                path.append(arc_of[(v, int(toward[v]))])
                v = int(toward[v])
            follow[a] = path
    elif probe_path == "walk":
        for a in root_arcs:
            follow[a] = [a, *_walk_arcs(inst, int(hl[a]), arc_of)]
    # static value order: an arc ranks by its weight plus its head's distance to d
    arc_rank = np.lexsort((np.arange(arcs.n), arcs.w + to_end[arcs.heads])).tolist()  # ties: by arc
    out_ranked: dict[int, list[int]] = {v: [] for v in arcs.out_arcs}
    in_ranked: dict[int, list[int]] = {v: [] for v in arcs.in_arcs}
    for a in arc_rank:  # one pass: each node's arcs in rank order
        out_ranked[tl[a]].append(a)
        in_ranked[hl[a]].append(a)
    balance = {s: 1}
    balance[d] = balance.get(d, 0) - 1
    return _Plan(s, tuple(inst.mandatory), [d, *inst.mandatory], balance, root_arcs, probe_arcs, follow,
                 out_ranked, in_ranked)


def _walk_arcs(inst: Instance, v: int, arc_of: dict[tuple[int, int], int]) -> list[int]:
    """Arcs of a good walk from ``v`` through the mandatory nodes other than ``v`` to
    the end (:func:`_good_walk` on their own closure); cut at the first arc the model
    lacks, empty when the walk cannot be completed (directed graphs)."""
    from mustpass.closure import Closure

    good = _good_walk(Closure.build(inst.graph, [v, *(m for m in inst.mandatory if m != v), inst.end]))
    if good is None:
        return []
    walk = good[0]
    out: list[int] = []
    for u, w in zip(walk, walk[1:]):
        a = arc_of.get((u, w))
        if a is None:
            break
        out.append(a)
    return out


class _Labeling:
    """Root branching, probe, first-fail and the connectivity constraint.

    Connectivity is propagated at every search node: ``d``, every mandatory
    node and the tail of every arc with flow must stay reachable from ``s``
    through arcs whose flow may still be positive; once every variable is
    bound this is exactly connectivity of the chosen arcs.

    First-fail picks the most constrained flow variable: an arc out of a node
    whose balance still needs outgoing flow (or into a mandatory node still
    unvisited), at the node with the fewest free arcs; flow on first, arcs in
    the static value order. When no balance is open, the free arcs get no flow.

    The logic of an OR-Tools decision builder; :func:`_decision_builder` makes
    one of it (OR-Tools is imported on first use only).

    Parameters
    ----------
    x:
        The flow variables, one per arc.
    tl, hl:
        Arc ``a`` is ``tl[a] -> hl[a]``.
    plan:
        Root children, probes and value order.
    deadline:
        ``time.perf_counter()`` value at which every open node fails.
    backtrack_limit:
        Backtracks (the solver's failures) after which every open node fails
        (``None``: no limit): a limit that does not depend on the machine's speed.
    """

    def __init__(self, x: list[Any], tl: list[int], hl: list[int], plan: _Plan, deadline: float | None,
                 backtrack_limit: int | None = None) -> None:
        super().__init__()
        self.x = x
        self.tl = tl
        self.hl = hl
        self.plan = plan
        self.deadline = deadline
        self.backtrack_limit = backtrack_limit
        self.connectivity_failures = 0
        self.timed_out = False
        self.limit_reached = False

    def Next(self, slv: Any) -> Any:  # noqa: N802 - OR-Tools' name
        x, tl, hl, plan, deadline = self.x, self.tl, self.hl, self.plan, self.deadline
        if self.limit_reached or (self.backtrack_limit is not None and slv.Failures() >= self.backtrack_limit):
            self.limit_reached = True  # as out of time, below
            slv.Fail()
        if self.timed_out or (deadline is not None and time.perf_counter() > deadline):
            # Out of time: fail every open node; depth-first, the search unwinds
            # in as many steps as it has open choice points.
            self.timed_out = True
            slv.Fail()
        A = len(x)
        mins = [v.Min() for v in x]
        maxs = [v.Max() for v in x]
        live: dict[int, list[int]] = {}
        out_min: dict[int, int] = {}
        in_min: dict[int, int] = {}
        forced = []
        for a in range(A):
            if maxs[a] > 0:
                t = tl[a]
                live.setdefault(t, []).append(hl[a])
                if mins[a] > 0:
                    forced.append(t)
                    out_min[t] = out_min.get(t, 0) + mins[a]
                    in_min[hl[a]] = in_min.get(hl[a], 0) + mins[a]
        s = plan.start
        seen, todo = {s}, [s]
        while todo:
            for u in live.get(todo.pop(), ()):
                if u not in seen:
                    seen.add(u)
                    todo.append(u)
        if not (all(v in seen for v in plan.must_reach) and all(t in seen for t in forced)):
            self.connectivity_failures += 1
            slv.Fail()
        root_arcs = plan.root_arcs
        chosen = next((a for a in root_arcs if mins[a] >= 1), -1)
        if chosen < 0:
            for a in root_arcs:  # root children: "flow on this arc" in ranked order
                if maxs[a] > 0:
                    return slv.SplitVariableDomain(x[a], 0, False)
        follow = plan.follow
        for a in (follow.get(chosen, ()) if follow else plan.probe_arcs):  # flow on the probe's arcs first
            if mins[a] == 0 and maxs[a] > 0:
                return slv.SplitVariableDomain(x[a], 0, False)
        balance, out_ranked, in_ranked = plan.balance, plan.out_ranked, plan.in_ranked
        pick, fewest = -1, None
        for v in seen:  # nodes whose flow arrived but has not all left
            if in_min.get(v, 0) + balance.get(v, 0) > out_min.get(v, 0):
                free = [a for a in out_ranked.get(v, ()) if maxs[a] > mins[a]]
                if free and (fewest is None or len(free) < fewest):
                    pick, fewest = free[0], len(free)
        if pick < 0:
            for m in plan.mandatory:  # mandatory nodes not entered yet
                if in_min.get(m, 0) == 0:
                    free = [a for a in in_ranked.get(m, ()) if maxs[a] > mins[a]]
                    if free and (fewest is None or len(free) < fewest):
                        pick, fewest = free[0], len(free)
        if pick >= 0:
            return slv.SplitVariableDomain(x[pick], mins[pick], False)  # more flow first
        for a in range(A):
            if maxs[a] > mins[a]:
                return slv.AssignVariableValue(x[a], mins[a])  # no (more) flow
        return None


@functools.cache
def _decision_builder() -> type:
    """:class:`_Labeling` as an OR-Tools ``PyDecisionBuilder`` (imports OR-Tools)."""
    from ortools.constraint_solver import pywrapcp

    class Labeling(_Labeling, pywrapcp.PyDecisionBuilder):
        __doc__ = _Labeling.__doc__

    return Labeling


def _search(solver: Any, x: list[Any], objective: Any, labeling: _Labeling, w: np.ndarray,
            deadline: float | None, t_start: float) -> tuple[np.ndarray | None, float, list[tuple[float, float]], int]:
    """Branch and bound to the end or the deadline: the best flow (``None``: none
    found), its cost, the ``(seconds, cost)`` of each improvement and the backtracks
    when the last one was found (the rest of the search only proves it)."""
    monitors = [objective]
    if deadline is not None:  # a safety net only: the labeling stops the search on time
        monitors.append(solver.TimeLimit(int(max(0.0, deadline - time.perf_counter()) * 1000) + 1000))
    best_flow = None
    best_cost = math.inf
    incumbents: list[tuple[float, float]] = []
    found_at = 0
    solver.NewSearch(labeling, monitors)
    while solver.NextSolution():
        best_flow = np.array([v.Value() for v in x], dtype=np.int64)
        best_cost = float(np.dot(best_flow, w))
        incumbents.append((time.perf_counter() - t_start, best_cost))
        found_at = int(solver.Failures())
    solver.EndSearch()
    return best_flow, best_cost, incumbents, found_at


def _stop_reason(timed_out: bool) -> str:
    """Why a search stopped before its proof: the time limit or the backtrack limit."""
    return "time limit reached" if timed_out else "backtrack limit reached"


def _report(inst: Instance, solver: Any, labeling: _Labeling, arcs: _Arcs, N: int, scale: float,
            best_flow: np.ndarray | None, best_cost: float, incumbents: list[tuple[float, float]],
            found_at: int, deadline: float | None) -> SolverResult:
    """The result of the search: status, walk (an Euler walk of the best flow), counters."""
    timed_out = labeling.timed_out or (deadline is not None and time.perf_counter() >= deadline)
    stopped = timed_out or labeling.limit_reached
    why = _stop_reason(timed_out)
    extra = {
        "failures": int(solver.Failures()),
        "branches": int(solver.Branches()),
        "connectivity_failures": labeling.connectivity_failures,
        "arcs": arcs.n,
        "visit_bound": N,
        "cost_scale": scale,
        "timed_out": bool(timed_out),
        "backtrack_limit_reached": bool(labeling.limit_reached),
        "backtracks_to_best": found_at,  # backtracks when the returned walk was found
    }
    nodes_, backtracks = int(solver.Branches()), int(solver.Failures())
    if best_flow is None:
        if stopped:
            return SolverResult(Status.UNKNOWN, nodes=nodes_, backtracks=backtracks, extra=extra,
                                message=f"{why} before a first walk")
        return SolverResult(Status.INFEASIBLE, lower_bound=math.inf, nodes=nodes_, backtracks=backtracks,
                            extra=extra, message="the CP search proved that no walk exists")
    walk = _euler_walk(arcs.n, arcs.tails, arcs.heads, best_flow, inst.start, inst.end)
    status = Status.FEASIBLE if stopped else Status.OPTIMAL
    return SolverResult(status, path=walk, cost=best_cost, lower_bound=best_cost if not stopped else None,
                        nodes=nodes_, backtracks=backtracks, extra=extra, incumbents=incumbents,
                        message=why if stopped else "")


#: The probe paths ``probe_path`` takes.
PROBE_PATHS = ("follow", "walk", "dijkstra", "none")


def solve_paper(
    inst: Instance,
    *,
    deadline: float | None = None,
    ordering: Ordering | str | None = None,
    visit_bound: int | None = None,
    probe_path: str = "follow",
    walk_bound: bool = False,
    backtrack_limit: int | None = None,
    **_: Any,
) -> SolverResult:
    """The paper's CP planner: flow model, probe, first-fail, branch and bound.

    Parameters
    ----------
    ordering:
        Orders the root's children (the first node after the start); an
        :class:`~mustpass.search.ordering.Ordering` or a name (``dijkstra``,
        ``nearest``, ``random``, ``reversed``). Default: the Dijkstra probe.
    visit_bound:
        ``N``, the most times a node may be passed (default ``k + 1``, never binding
        for an optimal walk).
    probe_path:
        The probe's path, labelled flow-first after the root decision: ``follow``
        (default: the root arc chosen, then the shortest path on from its
        head to ``d``: the probe continues the root decision instead of contradicting
        it when the ordering picks another first node), ``walk`` (the root arc chosen,
        then the heuristic walk on from its head through the other mandatory nodes to
        ``d``: local search on the closure from three start orders, so the first walk
        found is near-optimal and bounds the search from the start), ``dijkstra`` (the paper's
        static shortest path ``s -> d``, labelled flow-first after the root decision)
        or ``none`` (first-fail from the start).
    walk_bound:
        Bound the cost from the start by the heuristic walk's (local search on the
        closure from three start orders; when the flow model holds that walk): branch and
        bound prunes with a near-optimal bound before its first walk, and the labeling
        stays as it is. ``extra["walk_bound"]`` is that cost (``None``: not posted).
    backtrack_limit:
        Stop after that many backtracks (the CP solver's failures), as the time limit
        stops it: the walk found so far comes back ``feasible``. Unlike the time limit
        it does not depend on the machine's speed or load, so counts of instances
        proved within it can be reproduced on any machine. ``None``: no limit.
    """
    t_start = time.perf_counter()
    stop = None if deadline is None else deadline - REPORT_MARGIN
    order_obj = make_ordering(ordering, "dijkstra")
    if probe_path not in PROBE_PATHS:
        raise SolverError(f"unknown probe_path {probe_path!r}; known: {', '.join(PROBE_PATHS)}")
    if backtrack_limit is not None and (isinstance(backtrack_limit, bool) or not isinstance(backtrack_limit, int)
                                        or backtrack_limit < 1):
        raise SolverError(f"backtrack_limit must be a positive integer, got {backtrack_limit!r}")
    N = int(visit_bound) if visit_bound is not None else inst.k + 1
    if N < 1:
        raise SolverError(f"visit_bound must be >= 1, got {visit_bound!r}")
    keep = _useful_nodes(inst)
    arcs = _useful_arcs(inst, keep)
    # OR-Tools is imported in the background, and neither waited for nor modelled
    # with past the time the flow model and the plan need (mustpass.warmup).
    build_s = _BUILD_S_PER_ARC * arcs.n
    pywrapcp = backend(BACKENDS["paper"], None if stop is None else stop - time.perf_counter() - build_s)
    if pywrapcp is None or (stop is not None and stop - time.perf_counter() < build_s):
        loading = " (OR-Tools not loaded yet)" if pywrapcp is None else ""
        return SolverResult(Status.UNKNOWN, extra={"arcs": arcs.n, "timed_out": True},
                            message=f"time limit reached before the search could start{loading}")
    W, scale = integer_costs(arcs.w, max(arcs.n, 1) * N)
    solver = pywrapcp.Solver("mustpass-paper")
    bound_walk = _walk_bound(inst, arcs, W, N) if walk_bound else None
    bound = None if bound_walk is None else bound_walk[0]
    model = _flow_model(solver, inst, arcs, np.flatnonzero(keep), N, W, bound)
    if model is None:
        return SolverResult(Status.INFEASIBLE, lower_bound=math.inf, message="isolated terminal")
    x, objective = model
    labeling = _decision_builder()(x, arcs.tl, arcs.hl, _plan(inst, arcs, order_obj, probe_path), stop,
                                   backtrack_limit)
    best_flow, best_cost, incumbents, found_at = _search(solver, x, objective, labeling, arcs.w, deadline, t_start)
    res = _report(inst, solver, labeling, arcs, N, scale, best_flow, best_cost, incumbents, found_at, deadline)
    if walk_bound:
        res.extra["walk_bound"] = None if bound is None else float(bound) / scale
        if bound_walk is not None and res.status is Status.UNKNOWN:  # stopped before a walk below it
            _, walk, cost = bound_walk
            why = _stop_reason(bool(res.extra.get("timed_out")))
            return SolverResult(Status.FEASIBLE, path=walk, cost=cost, nodes=res.nodes, backtracks=res.backtracks,
                                extra=res.extra, message=f"{why}; the bounding heuristic walk")
    return res


SPEC = SolverSpec(
    name="paper",
    run=solve_paper,
    exact=True,
    anytime=True,
    max_k=None,
    estimate=None,  # a baseline: auto never picks it
    default_time_limit=DEFAULT_TIME_LIMIT,
    raw_graph=True,
    description="the paper's CP planner: flow model on the raw graph, Dijkstra probe, B&B (3 s default)",
)
