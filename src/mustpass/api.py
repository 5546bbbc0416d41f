"""The public entry point :func:`solve`: validation, closure, solver, expansion, check."""

from __future__ import annotations

import difflib
import math
import time
from typing import Any, Hashable, Iterable, Mapping

import networkx as nx

from mustpass.errors import GraphError, SolverError, WeightError
from mustpass.graph import CompiledGraph, compile_graph
from mustpass.missions import check_mission, has_constraints, solve_mission
from mustpass.problem import Instance, make_instance, node_list
from mustpass.solvers.portfolio import choose_solver
from mustpass.solvers.registry import get_solver
from mustpass.solvers.result import Solution, SolverResult, Stats, Status
from mustpass.solvers.spec import SolverSpec
from mustpass.verify import verify

__all__ = ["solve", "solve_instance", "check_time_limit", "check_options"]


#: Time limits from this many seconds on (about 32 years) mean "no limit" (``inf``).
NO_LIMIT_ABOVE = 1e9


def check_time_limit(time_limit: Any) -> float | None:
    """``time_limit`` as float seconds (``None``: no limit; ``inf`` from
    :data:`NO_LIMIT_ABOVE` on); :class:`SolverError` if invalid."""
    if time_limit is None:
        return None
    try:
        value = float(time_limit)
    except (TypeError, ValueError):
        raise SolverError(f"time_limit must be a number of seconds, got {time_limit!r}") from None
    if math.isnan(value) or value < 0:
        raise SolverError(f"time_limit must be >= 0 seconds, got {time_limit!r}")
    return math.inf if value >= NO_LIMIT_ABOVE else value


def solve(
    G: nx.Graph | CompiledGraph,
    start: Hashable,
    end: Hashable,
    mandatory: Iterable[Hashable] = (),
    solver: str = "auto",
    time_limit: float | None = None,
    weight: str | None = "weight",
    *,
    check: bool = True,
    time_windows: Mapping[Hashable, tuple[float, float]] | None = None,
    service_time: Mapping[Hashable, float] | None = None,
    start_time: float = 0.0,
    precedence: Iterable[tuple[Hashable, Hashable]] | None = None,
    optional: Mapping[Hashable, float] | None = None,
    objective: str = "cost",
    budget: float | None = None,
    legs: str = "shortest",
    **options: Any,
) -> Solution:
    """Cheapest walk from ``start`` to ``end`` through every node of ``mandatory``,
    meeting a mission's clock, order and choices when they are given.

    Parameters
    ----------
    G:
        networkx graph (directed or not, multigraphs collapse to the cheapest
        parallel edge) or a :class:`~mustpass.CompiledGraph` for repeated queries.
    start, end:
        Node ids; equal for a closed walk. ``end=None`` is an open end: the walk
        ends at its last served waypoint (at ``start`` when nothing is served).
    mandatory:
        Nodes to visit at least once, any order; may contain ``start``/``end``.
    solver:
        A registered solver name (:func:`mustpass.solver_names`) or ``"auto"``.
    time_limit:
        Seconds for the whole solve, closure included; ``None`` for no limit.
        On time-out the status is ``feasible`` (with a walk) or ``unknown``.
    weight:
        Edge attribute of the weights; ``None`` for unit weights. A
        :class:`~mustpass.CompiledGraph` keeps the attribute it was compiled
        with: any value here but that one or the default is an error.
    check:
        Re-check the returned walk with :func:`mustpass.verify` (on by default).
    time_windows:
        ``{node: (earliest, latest)}``: service at the node starts in ``[earliest,
        latest]``; arriving early waits; a window on ``end`` bounds the arrival there.
        Travel time is the weight.
    service_time:
        ``{node: t >= 0}``: time spent serving before leaving (default 0).
    start_time:
        Departure time from ``start``.
    precedence:
        ``[(a, b), ...]``: if ``b`` is served, ``a`` is served before ``b`` (an optional
        pick-up makes its delivery optional too).
    optional:
        ``{node: reward >= 0}``: waypoints the walk may serve (not in ``mandatory``).
    objective:
        ``"cost"``: the walk's cost plus the rewards of the optional waypoints left
        unserved; ``"arrival"``: the arrival time at ``end``; ``"reward"``: the reward
        served, maximised with the walk's cost at most ``budget`` (ties: lower cost).
    budget:
        The walk's cost may not exceed it (required by ``"reward"``).
    legs:
        ``"shortest"``: legs between served waypoints are cheapest paths (walks);
        ``"direct"``: a leg is the single arc ``u -> v`` as given (tour semantics).
    **options:
        Options of the solver: the keyword parameters of its engine (for example
        ``workers=`` and ``hint=`` for ``cpsat``; ``get_solver(name).accepted_options``).
        An option the solver does not take is an error naming the ones it takes.

    Returns
    -------
    Solution

    Raises
    ------
    MustpassError
        For bad input: unknown node, bad weight, unknown solver or option,
        instance beyond the solver's reach. Infeasibility and time-outs are
        statuses, not errors.

    Examples
    --------
    >>> import networkx as nx, mustpass
    >>> G = nx.cycle_graph(5)
    >>> nx.set_edge_attributes(G, 1, "weight")
    >>> sol = mustpass.solve(G, 0, 0, [2, 3])
    >>> sol.status.value, sol.cost
    ('optimal', 5.0)
    """
    t0 = time.perf_counter()
    time_limit = check_time_limit(time_limit)
    if isinstance(G, CompiledGraph) and weight != G.weight and weight != "weight":
        raise SolverError(f"this CompiledGraph was compiled with weight={G.weight!r}, not {weight!r}: "
                          "compile the graph again with that attribute")
    mandatory = node_list(mandatory)  # read once: any iterable
    keywords = {"time_windows": time_windows, "service_time": service_time, "start_time": start_time,
                "precedence": precedence, "optional": optional, "objective": objective, "budget": budget,
                "legs": legs}
    if has_constraints(end, keywords):
        return solve_mission_keywords(G, start, end, mandatory, solver, time_limit, weight, check, t0,
                                      keywords, options)
    inst = make_instance(G, start, end, mandatory, weight)
    requested = [inst.graph.node_index(v, "mandatory node") for v in dict.fromkeys(mandatory)]
    return solve_instance(inst, solver, time_limit, requested=requested, check=check, t0=t0, **options)


def solve_mission_keywords(
    G: nx.Graph | CompiledGraph,
    start: Hashable,
    end: Hashable | None,
    mandatory: list[Hashable],
    solver: str,
    time_limit: float | None,
    weight: str | None,
    check: bool,
    t0: float,
    keywords: dict[str, Any],
    options: dict[str, Any],
) -> Solution:
    """:func:`solve` for a mission (constraints given or an open end)."""
    cg = compile_graph(G, weight)
    mission = check_mission(cg.index, start, end, mandatory, **keywords)
    deadline = None if time_limit is None or math.isinf(time_limit) else t0 + time_limit
    return solve_mission(cg, start, end, mandatory, mission, solver=solver, deadline=deadline, check=check,
                         t0=t0, **options)


def solve_instance(
    inst: Instance,
    solver: str = "auto",
    time_limit: float | None = None,
    *,
    requested: list[int] | None = None,
    check: bool = True,
    t0: float | None = None,
    **options: Any,
) -> Solution:
    """:func:`solve` on an already validated :class:`~mustpass.problem.Instance`."""
    t0 = time.perf_counter() if t0 is None else t0
    reason = ""
    if solver == "auto":
        spec, reason = choose_solver(inst, time_limit)
        label = f"auto:{spec.name}"
    else:
        spec = get_solver(solver)
        label = spec.name  # a solver beyond its reach raises SolverLimitError itself
        if time_limit is None:
            time_limit = spec.default_time_limit
    check_options(spec, options, chosen_by_auto=solver == "auto")
    if not math.isfinite((inst.k + 1) * inst.graph.weight_sum):
        raise WeightError(f"a walk through {inst.k} mandatory nodes could cost beyond the float range "
                          f"(the weights sum to {inst.graph.weight_sum:g}): rescale the weights")
    deadline = None if time_limit is None or math.isinf(time_limit) else t0 + time_limit
    cg = inst.graph
    closure = inst.closure
    why = closure.unreachable(lambda i: repr(cg.nodes[i]))
    if why is not None:
        res = SolverResult(Status.INFEASIBLE, lower_bound=math.inf, message=why)
    elif inst.k == 0 and not spec.raw_graph:
        res = SolverResult(Status.OPTIMAL, order=[0, 1], cost=float(closure.dist[0, 1]),
                           lower_bound=float(closure.dist[0, 1]), message="no mandatory node: shortest path")
    else:
        res = spec.run(inst, deadline=deadline, **options)
    return _finish(inst, res, label, reason, requested, check, t0)


#: solve()'s own keyword parameters (suggested when an option looks like a typo of one).
_SOLVE_PARAMETERS = ("solver", "time_limit", "weight", "check", "time_windows", "service_time", "start_time",
                     "precedence", "optional", "objective", "budget", "legs")


def check_options(spec: SolverSpec, options: dict[str, Any], *, chosen_by_auto: bool = False) -> None:
    """:class:`SolverError` naming every option ``spec`` does not take, and those it takes."""
    unknown = sorted(set(options) - set(spec.accepted_options))
    if unknown:
        takes = ", ".join(spec.accepted_options) or "no options"
        who = f"auto chose {spec.name!r}, which" if chosen_by_auto else f"solver {spec.name!r}"
        known = [*spec.accepted_options, *_SOLVE_PARAMETERS]
        near = [m for u in unknown for m in difflib.get_close_matches(u, known, n=1, cutoff=0.8)]
        hint = f" (did you mean {', '.join(map(repr, near))}?)" if near else ""
        raise SolverError(f"{who} does not take option{'s' if len(unknown) > 1 else ''} "
                          f"{', '.join(map(repr, unknown))}{hint}; it takes: {takes}")


def _simple_bound(inst: Instance) -> float:
    """Valid lower bound: the walk passes every mandatory node ``m``, so costs at least
    ``dist(s, m) + dist(m, d)``."""
    D = inst.closure.dist
    T = D.shape[0]
    b = D[0, T - 1]
    if T > 2:
        b = max(b, float((D[0, 1 : T - 1] + D[1 : T - 1, T - 1]).max()))
    return float(b)


def _finish(
    inst: Instance,
    res: SolverResult,
    label: str,
    reason: str,
    requested: list[int] | None,
    check: bool,
    t0: float,
) -> Solution:
    cg = inst.graph
    idx_path: list[int] = []
    if res.status.has_path:
        idx_path = res.path if res.path is not None else inst.closure.expand(res.order or [])
    path = [cg.nodes[i] for i in idx_path]
    cost: float | None = None
    if path:
        cost = cg.walk_cost(idx_path)  # the snapshot's
        if check and cg.source is not None:
            m_nodes = [cg.nodes[i] for i in inst.mandatory]
            now = verify(cg.source, cg.nodes[inst.start], cg.nodes[inst.end], m_nodes, path, weight=cg.weight)
            if not math.isclose(now, cost, rel_tol=1e-9, abs_tol=1e-9):
                raise GraphError(f"the graph changed after compile_graph: the walk found costs {cost:g} as "
                                 f"compiled but {now:g} in the graph now; compile the graph again")
    req = requested if requested is not None else list(inst.mandatory)
    first: dict[int, int] = {}
    for pos, v in enumerate(idx_path):
        first.setdefault(v, pos)
    order = sorted((i for i in dict.fromkeys(req) if i in first), key=lambda i: first[i])
    if res.status is Status.OPTIMAL:
        bound: float | None = cost
    elif res.status is Status.INFEASIBLE:
        bound = math.inf
    else:  # stopped by a limit: the solver's bound, never below the simple one
        bound = _simple_bound(inst)
        if res.lower_bound is not None and math.isfinite(res.lower_bound):
            bound = max(bound, res.lower_bound)
        if cost is not None:
            bound = min(bound, cost)
    stats = Stats(
        nodes=res.nodes,
        backtracks=res.backtracks,
        time_s=time.perf_counter() - t0,
        extra={"closure_time_s": inst.closure.time_s, "k": inst.k, **res.extra},
    )
    return Solution(
        status=res.status,
        cost=cost,
        path=path,
        mandatory_order=[cg.nodes[i] for i in order],
        lower_bound=bound,
        solver=label,
        stats=stats,
        solver_reason=reason,
        incumbents=res.incumbents,
        message=res.message,
    )
