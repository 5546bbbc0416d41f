"""Missions with a clock, an order and choices: the constrained form of :func:`mustpass.solve`.

A *mission* adds to the bare instance ``(G, s, d, M)`` any of: time windows and service
times on waypoints, a start time, precedences (pick-up before delivery), optional
waypoints with rewards, a budget on the walk's cost, an open end (``end=None``), and one
of three objectives. This module validates those keywords (one-line errors naming the
node and the field), builds the index-based :class:`~mustpass.solvers.missions.problem.MissionProblem`
on the metric closure (``legs="shortest"``) or on the arcs as given (``legs="direct"``),
runs an engine that takes the constraints, and turns its answer into a
:class:`~mustpass.Solution` with ``objective``, ``served`` and ``schedule``.

Semantics
---------
* Travel time is the weight: a leg takes as long as it costs. Arriving early at a
  waypoint waits for its window to open; service starts in ``[earliest, latest]`` and
  lasts ``service_time``. A window on the end bounds the arrival there.
* A waypoint is *served* at one occurrence of the walk; passing through it without
  serving is allowed. A mandatory node equal to the start is served at the start (its
  window and service apply before departure); one equal to the end is served on arrival.
* ``precedence=[(a, b)]``: if ``b`` is served, ``a`` is served before ``b``. A pick-up
  that is optional therefore makes its delivery optional too: the delivery can only be
  served after the pick-up.
* ``objective="cost"``: the walk's cost plus the rewards of the optional waypoints left
  unserved; ``"arrival"``: the arrival time at the end; ``"reward"``: the reward served,
  maximised, with the walk's cost at most ``budget`` (ties: the cheaper walk).
* ``legs="shortest"``: a leg between two served waypoints is a cheapest path of the
  graph. ``legs="direct"``: a leg is the single arc ``u -> v`` (tour semantics on a
  matrix that need not satisfy the triangle inequality).
"""

from __future__ import annotations

import functools
import inspect
import math
import re
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Hashable, Iterable, Mapping

import numpy as np

from mustpass.errors import MustpassError, SolverError, SolverLimitError, UnknownNodeError

__all__ = [
    "MISSION_KEYWORDS",
    "ConstraintError",
    "MissionSpec",
    "check_mission",
    "has_constraints",
]

#: The keywords of :func:`mustpass.solve` that make an instance a mission, with their defaults.
MISSION_KEYWORDS: dict[str, Any] = {
    "time_windows": None,
    "service_time": None,
    "start_time": 0.0,
    "precedence": None,
    "optional": None,
    "objective": "cost",
    "budget": None,
    "legs": "shortest",
}

OBJECTIVES = ("cost", "arrival", "reward")
LEGS = ("shortest", "direct")

#: The engines ``auto`` tries for a mission, in order (the next when one is beyond its memory guard).
_AUTO_ORDER = ("dp", "cpsat")

#: Optional waypoints (orienteering, prize collecting) with no window and no precedence, and more
#: waypoints that may be served than dp takes fast (:data:`_CHOICES_DP_MAX`, by objective): ``bac``'s
#: branch and cut first (:mod:`~mustpass.solvers.missions.orienteering`). On the 49 Tsiligirides
#: instances (21-33 points) it proves all 49 with a median of 0.08 s, against CP-SAT's 0.33 s and
#: dp's 19 at 10 s; on exploration walk instances its SCIP model costs 10-30 ms, where dp takes
#: 1-4 ms up to 15 waypoints under a budget, and dp's prize collecting passes 0.5 s from 18
#: waypoints. Prize collecting goes to bac's HiGHS tree (:mod:`~mustpass.solvers.missions.prize_lp`)
#: from 12 waypoints, where on the scenarios the two engines named take about the same time and from
#: 15 the tree is several times faster (``benchmarks/missions_choices.py`` gives auto's times).
_CHOICES_ORDER = ("bac", "dp", "cpsat")
_CHOICES_DP_MAX = {"reward": 18, "cost": 11}

#: Precedence without windows on more mandatory waypoints than dp's dense sweep takes (sequential
#: ordering): ``bac``'s windows-and-precedence branch and cut first, which runs dp for a share of
#: the time before SCIP. On the TSPLIB SOP instances up to 100 nodes at 60 s it proves 12 of 22
#: (p43.1, rbg048a, rbg050c, ESC63 and ESC78 by SCIP), against dp's 7 at 10 s
#: (``benchmarks/results/missions_bc_sop.md``); with windows it adds nothing over dp.
_ORDERING_MIN = 17

#: Up to this many mandatory nodes the bare relaxation runs dp without asking the calibration
#: (dp is its fastest prover there on every calibrated graph; the choice costs as much as the solve).
_RELAX_DP_MAX = 10


class ConstraintError(MustpassError):
    """A mission constraint is malformed: a bad window, service time, precedence, reward,
    objective, budget or leg kind; the message names the node and the field."""


def has_constraints(end: Hashable | None, keywords: Mapping[str, Any]) -> bool:
    """Whether any mission keyword differs from its default, or the end is open."""
    if end is None:
        return True
    for name, default in MISSION_KEYWORDS.items():
        value = keywords.get(name, default)
        if name == "start_time":
            if value is not None and value != 0:
                return True
        elif value is not None and value != default:
            return True
    return False


@dataclass
class MissionSpec:
    """Validated mission keywords, by node id (see the module docstring).

    ``windows``: node -> ``(earliest, latest)``; ``service``: node -> seconds;
    ``precedence``: ``(a, b)`` pairs; ``optional``: node -> reward.
    """

    windows: dict[Hashable, tuple[float, float]] = field(default_factory=dict)
    service: dict[Hashable, float] = field(default_factory=dict)
    start_time: float = 0.0
    precedence: list[tuple[Hashable, Hashable]] = field(default_factory=list)
    optional: dict[Hashable, float] = field(default_factory=dict)
    objective: str = "cost"
    budget: float | None = None
    legs: str = "shortest"
    mandatory: list[Hashable] = field(default_factory=list)
    end: Hashable | None = None

    def keywords(self) -> dict[str, Any]:
        """The mission as keyword arguments of :func:`mustpass.solve`."""
        return {"time_windows": dict(self.windows), "service_time": dict(self.service),
                "start_time": self.start_time, "precedence": list(self.precedence),
                "optional": dict(self.optional), "objective": self.objective, "budget": self.budget,
                "legs": self.legs}

    def constraints(self) -> list[str]:
        """Names of the constraints this mission uses (for solver capability checks)."""
        out = []
        if self.windows:
            out.append("time_windows")
        if self.service:
            out.append("service_time")
        if self.start_time:
            out.append("start_time")
        if self.precedence:
            out.append("precedence")
        if self.optional:
            out.append("optional")
        if self.objective != "cost":
            out.append("objective")
        if self.budget is not None:
            out.append("budget")
        if self.legs != "shortest":
            out.append("legs")
        return out


def _number(value: Any, what: str) -> float:
    """``value`` as a float, or :class:`ConstraintError` naming ``what``."""
    if isinstance(value, bool):
        raise ConstraintError(f"{what} must be a number, got {value!r}")
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ConstraintError(f"{what} must be a number, got {value!r}") from None
    if math.isnan(x):
        raise ConstraintError(f"{what} is NaN")
    return x


def _known(index: Mapping[Hashable, int], v: Hashable) -> bool:
    try:
        return v in index
    except TypeError:  # unhashable
        return False


def _node(index: Mapping[Hashable, int], v: Hashable, field_name: str) -> Hashable:
    if not _known(index, v):
        raise UnknownNodeError(f"{field_name}: node {v!r} is not in the graph")
    return v


def _mapping(value: Any, field_name: str) -> Mapping[Hashable, Any]:
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise ConstraintError(f"{field_name} must be a mapping {{node: ...}}, got {type(value).__name__}")
    return value


def check_mission(
    index: Mapping[Hashable, int],
    start: Hashable,
    end: Hashable | None,
    mandatory: Iterable[Hashable],
    *,
    time_windows: Any = None,
    service_time: Any = None,
    start_time: Any = 0.0,
    precedence: Any = None,
    optional: Any = None,
    objective: Any = "cost",
    budget: Any = None,
    legs: Any = "shortest",
) -> MissionSpec:
    """Validate a mission against the graph's nodes: the start, the end and the mandatory
    nodes, then the mission keywords of :func:`mustpass.solve`.

    ``index`` maps node ids to graph indices (``CompiledGraph.index``). Raises
    :class:`ConstraintError` or :class:`~mustpass.UnknownNodeError` naming the node and
    the field.
    """
    mandatory = list(mandatory)
    ends = () if end is None else ((end, "end node"),)  # None: an open end
    for v, role in ((start, "start node"), *ends, *((m, "mandatory node") for m in mandatory)):
        if not _known(index, v):
            raise UnknownNodeError(f"{role} {v!r} is not in the graph")
    mset = set(mandatory)
    if objective not in OBJECTIVES:
        raise ConstraintError(f"objective must be one of {', '.join(map(repr, OBJECTIVES))}, got {objective!r}")
    if legs not in LEGS:
        raise ConstraintError(f"legs must be one of {', '.join(map(repr, LEGS))}, got {legs!r}")
    if objective == "arrival" and end is None:
        raise ConstraintError("objective='arrival' needs an end node (the arrival time is taken there), got end=None")
    t0 = _number(0.0 if start_time is None else start_time, "start_time")
    if math.isinf(t0):
        raise ConstraintError(f"start_time must be finite, got {start_time!r}")
    m = MissionSpec(start_time=t0, objective=objective, legs=legs, mandatory=list(dict.fromkeys(mandatory)),
                    end=end)
    for v, win in _mapping(time_windows, "time_windows").items():
        _node(index, v, "time_windows")
        try:
            e, l = win
        except (TypeError, ValueError):
            raise ConstraintError(f"time_windows[{v!r}] must be a pair (earliest, latest), got {win!r}") from None
        e = _number(-math.inf if e is None else e, f"time_windows[{v!r}] earliest")
        l = _number(math.inf if l is None else l, f"time_windows[{v!r}] latest")
        if e > l:
            raise ConstraintError(f"time_windows[{v!r}]: earliest {e:g} is after latest {l:g}")
        m.windows[v] = (e, l)
    for v, s in _mapping(service_time, "service_time").items():
        _node(index, v, "service_time")
        x = _number(s, f"service_time[{v!r}]")
        if x < 0 or math.isinf(x):
            raise ConstraintError(f"service_time[{v!r}] must be a finite number >= 0, got {s!r}")
        if x:
            m.service[v] = x
    for v, r in _mapping(optional, "optional").items():
        _node(index, v, "optional")
        x = _number(r, f"optional[{v!r}] reward")
        if x < 0 or math.isinf(x):
            raise ConstraintError(f"optional[{v!r}]: the reward must be a finite number >= 0, got {r!r}")
        if v in mset:
            raise ConstraintError(f"optional: node {v!r} is also mandatory")
        if v == start:
            raise ConstraintError(f"optional: node {v!r} is the start node (it is always visited)")
        m.optional[v] = x
    waypoints = mset | set(m.optional) | {start} | ({end} if end is not None else set())
    if precedence is not None:
        if isinstance(precedence, (str, bytes)) or not isinstance(precedence, Iterable):
            raise ConstraintError(f"precedence must be a list of (a, b) pairs, got {precedence!r}")
        for pair in precedence:
            try:
                a, b = pair
            except (TypeError, ValueError):
                raise ConstraintError(f"precedence: each entry must be a pair (a, b), got {pair!r}") from None
            for v in (a, b):
                _node(index, v, "precedence")
                if v not in waypoints:
                    raise ConstraintError(f"precedence: node {v!r} is neither mandatory nor optional "
                                          "(nor the start or the end)")
            if a == b:
                raise ConstraintError(f"precedence: ({a!r}, {b!r}) asks a node to precede itself")
            m.precedence.append((a, b))
    if budget is not None:
        x = _number(budget, "budget")
        if x < 0:
            raise ConstraintError(f"budget must be >= 0, got {budget!r}")
        m.budget = x
    if objective == "reward" and m.budget is None:
        raise ConstraintError("objective='reward' needs a budget (the walk's cost may not exceed it)")
    return m


def _needs(mission: MissionSpec, open_end: bool) -> dict[str, str]:
    """The constraint names a mission uses (:data:`~mustpass.solvers.spec.MISSION_CONSTRAINTS`),
    each with how to say it."""
    out = {name: name for name in mission.constraints()}
    if "objective" in out:
        out["objective"] = f"objective={mission.objective!r}"
    if "legs" in out:
        out["legs"] = f"legs={mission.legs!r}"
    if open_end:
        out["open_end"] = "an open end (end=None)"
    return out


def choose_engine(solver: str, mission: MissionSpec, open_end: bool, problem: Any = None) -> list[Any]:
    """The solvers to try for ``mission``, in order (specs, or names for ``auto``): ``auto`` tries ``dp`` then, when
    the instance is beyond dp's memory guard, ``cpsat``, and ``bac`` first for many optional waypoints
    (:data:`_CHOICES_ORDER`, when ``problem`` is given); a named solver must declare every
    constraint the mission uses (:attr:`~mustpass.solvers.spec.SolverSpec.constraints`)."""
    from mustpass.solvers.registry import get_solver, solver_specs

    needs = _needs(mission, open_end)
    if solver != "auto":
        spec = get_solver(solver)
        missing = [say for name, say in needs.items() if name not in spec.constraints]
        if missing:
            able = [s.name for s in solver_specs() if set(needs) <= s.constraints]
            raise SolverError(f"solver {spec.name!r} does not take {', '.join(missing)}; "
                              f"solvers that do: {', '.join(able) or 'none'}")
        return [spec]
    # names: each solver module is imported only when it runs
    if problem is not None and (_choices_first(problem) or _ordering_first(problem)):
        return list(_CHOICES_ORDER)
    return list(_AUTO_ORDER)


def _ordering_first(problem: Any) -> bool:
    """Whether ``auto`` takes ``bac``'s precedence branch and cut first: precedence, no window, the
    cost objective, every waypoint mandatory, a fixed end, at least :data:`_ORDERING_MIN` of them."""
    T = problem.T
    return (bool(problem.precedence) and not problem.has_windows and problem.objective == "cost" and not problem.open_end
            and not problem.optional.any() and T - 2 >= _ORDERING_MIN and bool(problem.mandatory[1 : T - 1].all()))


def _choices_first(problem: Any) -> bool:
    """Whether ``auto`` takes ``bac``'s orienteering branch and cut first: optional waypoints (or
    the reward objective), no window and no precedence, more waypoints that may be served than
    :data:`_CHOICES_DP_MAX` gives for the objective."""
    servable = int(problem.mandatory.sum() + problem.optional.sum())
    choices = problem.objective == "reward" or bool(problem.optional.any())
    most = _CHOICES_DP_MAX.get(problem.objective)
    return choices and most is not None and not problem.has_windows and not problem.precedence and servable > most


@functools.lru_cache(maxsize=None)
def _engine_options(run: Callable[..., Any]) -> tuple[str, ...]:
    """The options a mission engine takes: its keyword parameters but ``deadline``."""
    return tuple(p for p in list(inspect.signature(run).parameters)[1:] if p != "deadline")


def run_engine(spec: Any, problem: Any, deadline: float | None, options: Mapping[str, Any]) -> Any:
    """Run the mission engine of ``spec`` on ``problem`` (a ``MissionProblem``)."""
    allowed = _engine_options(spec.mission_run)
    unknown = sorted(set(options) - set(allowed))
    if unknown:
        raise SolverError(f"solver {spec.name!r} with mission constraints does not take option(s) "
                          f"{', '.join(map(repr, unknown))}; it takes: {', '.join(allowed) or 'no options'}")
    return spec.mission_run(problem, deadline=deadline, **options)


@dataclass(eq=False)
class Terminals:
    """The terminals of a mission on a compiled graph: ``nodes[0]`` the start, ``nodes[-1]``
    the end (the start again, as a placeholder, for an open end), the waypoints between."""

    nodes: list[Hashable]
    indices: list[int]
    open_end: bool
    closure: Any = None  # a Closure for legs="shortest"
    infeasible: str = ""  # a reason found while building, if any


def build_problem(cg: Any, start: Hashable, end: Hashable | None, mandatory: list[Hashable],
                  mission: MissionSpec, closure: Callable[[list[int]], Any] | None = None,
                  start_window: bool = True) -> tuple[Any, Terminals]:
    """The :class:`~mustpass.solvers.missions.problem.MissionProblem` of a mission on the
    compiled graph ``cg``, with its :class:`Terminals`. ``closure(indices)`` builds the
    metric closure over those graph indices (default: :meth:`Closure.build`; a
    :class:`~mustpass.Planner` passes its cached rows). ``start_window=False``: the start's
    window and service do not apply at departure unless the start is mandatory (a vehicle
    replanning mid-walk from a node it only passes)."""
    from mustpass.closure import Closure
    from mustpass.solvers.missions.problem import MissionProblem

    open_end = end is None
    way = [v for v in dict.fromkeys(mandatory) if v != start]
    mset = set(way)
    opt = [v for v in mission.optional if v not in mset]
    nodes = [start, *way, *opt, start if open_end else end]
    T = len(nodes)
    idx = [cg.index[v] for v in nodes]
    term = Terminals(nodes, idx, open_end)
    if mission.legs == "shortest":
        term.closure = Closure.build(cg, idx) if closure is None else closure(idx)
        cost = term.closure.dist.copy()
    else:
        sub = cg.csr[idx][:, idx].tocoo()
        cost = np.full((T, T), math.inf)
        cost[sub.row, sub.col] = sub.data
        same = np.asarray(idx)[:, None] == np.asarray(idx)[None, :]
        cost[same] = 0.0
    if open_end:
        cost[:, T - 1] = 0.0
    np.fill_diagonal(cost, 0.0)
    mand = np.zeros(T, dtype=bool)
    mand[1 : 1 + len(way)] = True
    optional = np.zeros(T, dtype=bool)
    reward = np.zeros(T)
    for i, v in enumerate(opt, start=1 + len(way)):
        optional[i] = True
        reward[i] = mission.optional[v]
    earliest = np.full(T, -math.inf)
    latest = np.full(T, math.inf)
    service = np.zeros(T)
    for i, v in enumerate(nodes):
        if (open_end and i == T - 1) or (i == 0 and not start_window and start not in mandatory):
            continue
        if v in mission.windows:
            earliest[i], latest[i] = mission.windows[v]
        if i < T - 1:
            service[i] = mission.service.get(v, 0.0)
    position = {v: i for i, v in enumerate(nodes[1:-1], start=1)}

    def terminal(v: Hashable) -> int:  # the start, else the waypoint, else the end
        return 0 if v == start else position.get(v, T - 1)

    pairs = []
    for a, b in mission.precedence:
        ia, ib = terminal(a), terminal(b)
        if ib == 0:
            term.infeasible = f"precedence ({a!r}, {b!r}): nothing can be served before the start node"
        elif ia == T - 1:  # a is the end: b can never be served
            if ib == T - 1 or mand[ib]:
                term.infeasible = f"precedence ({a!r}, {b!r}): nothing can be served after the end node"
            else:  # no leg into b: never served, its reward left unserved under the cost objective
                cost[:, ib] = math.inf
        elif ia != 0:
            pairs.append((ia, ib))
    problem = MissionProblem(
        cost=cost, time=cost, mandatory=mand, optional=optional, reward=reward, earliest=earliest,
        latest=latest, service=service, start_time=mission.start_time, precedence=tuple(pairs),
        objective=mission.objective, budget=mission.budget, open_end=open_end,
    )
    if mission.legs == "direct" and not open_end and not optional.any():
        for u, v in _forced_legs(T, pairs):
            if math.isinf(cost[u, v]):
                raise ConstraintError(f"legs='direct': node {nodes[v]!r} must directly follow node {nodes[u]!r} "
                                      f"(no other order is possible), but there is no arc {nodes[u]!r} -> {nodes[v]!r}")
    return problem, term


def _forced_legs(T: int, pairs: list[tuple[int, int]]) -> list[tuple[int, int]]:
    """The legs ``(u, v)`` of terminals that every order allows must contain: ``v`` directly after
    ``u`` because every other terminal comes before ``u`` or after ``v`` (the start first, the end
    last, the precedence pairs between; all waypoints served). None when the pairs form a cycle."""
    from mustpass.solvers.missions.problem import transitive

    before = np.zeros((T, T), dtype=bool)  # before[u, v]: u precedes v in every order
    before[0, 1:] = True
    before[:-1, T - 1] = True
    for a, b in pairs:
        before[a, b] = True
    before = transitive(before)
    if before.diagonal().any():
        return []
    # acyclic: the terminals before u and those after v are disjoint and exclude u and v
    covered = before.sum(axis=0)[:, None] + before.sum(axis=1)[None, :]
    return [(int(u), int(v)) for u, v in zip(*np.nonzero(before & (covered == T - 2)))]


def _expand(term: Terminals, order: list[int]) -> tuple[list[int], list[int]]:
    """The walk (graph indices) of a terminal order, and the walk position of each terminal."""
    served = order[:-1] if term.open_end else order
    walk = [term.indices[served[0]]]
    where = [0]
    for a, b in zip(served, served[1:]):
        if term.closure is not None:
            walk.extend(term.closure.leg(a, b)[1:])
        elif term.indices[b] != walk[-1]:
            walk.append(term.indices[b])
        where.append(len(walk) - 1)
    if term.open_end:
        where.append(len(walk) - 1)
    return walk, where


#: "terminal N" in an engine's message, renamed to the node it stands for.
_TERMINAL = re.compile(r"\bterminal (\d+)\b")

_STATUS = {"optimal": "OPTIMAL", "feasible": "FEASIBLE", "infeasible": "INFEASIBLE", "unknown": "UNKNOWN"}


def solve_mission(
    cg: Any,
    start: Hashable,
    end: Hashable | None,
    mandatory: list[Hashable],
    mission: MissionSpec,
    *,
    solver: str = "auto",
    deadline: float | None = None,
    check: bool = True,
    t0: float | None = None,
    closure: Callable[[list[int]], Any] | None = None,
    start_window: bool = True,
    **options: Any,
) -> Any:
    """Solve a validated mission on the compiled graph ``cg``; a :class:`~mustpass.Solution`.

    ``deadline`` is an absolute ``time.perf_counter()`` value or ``None``; ``closure`` and
    ``start_window`` as in :func:`build_problem`.
    """
    from mustpass.solvers.missions.problem import MissionResult, evaluate_order
    from mustpass.solvers.result import Solution, Stats, Status

    t0 = time.perf_counter() if t0 is None else t0
    # a named solver is refused before the problem is built; auto chooses from the problem
    specs = None if solver == "auto" else choose_engine(solver, mission, end is None)
    problem, term = build_problem(cg, start, end, mandatory, mission, closure, start_window)
    if specs is None:
        specs = choose_engine(solver, mission, end is None, problem)
    engine = specs[0] if isinstance(specs[0], str) else specs[0].name
    reason = ""
    if term.infeasible:
        res = MissionResult("infeasible", message=term.infeasible)
    elif why := _unreachable(problem, term):
        res = MissionResult("infeasible", message=why)
    elif solver == "auto" and (res := _relaxation(cg, term, problem, mission, deadline)) is not None:
        engine = res.extra["engine"]
    else:
        from mustpass.solvers.registry import get_solver

        for i, spec in enumerate(specs):
            spec = get_solver(spec) if isinstance(spec, str) else spec
            engine = spec.name
            try:
                res = run_engine(spec, problem, deadline, options if solver != "auto" else {})
                break
            except SolverLimitError as e:
                if i == len(specs) - 1:
                    raise
                reason = f"{spec.name}: {e}"
    label = f"auto:{engine}" if solver == "auto" else engine
    status = Status[_STATUS[res.status]]
    message = _TERMINAL.sub(lambda m: f"node {term.nodes[int(m.group(1))]!r}"
                            if int(m.group(1)) < len(term.nodes) else m.group(0), res.message)
    path: list[Hashable] = []
    served: list[Hashable] = []
    schedule: list[dict[str, Any]] = []
    cost = value = None
    if status.has_path:
        if not res.order:
            raise SolverError(f"engine {engine!r} answered {res.status!r} without a walk")
        got = evaluate_order(problem, res.order)
        if not got.feasible:
            raise SolverError(f"engine {engine!r} returned a walk that breaks a constraint: {got.reason}")
        walk, where = _expand(term, res.order)
        path = [cg.nodes[i] for i in walk]
        cost = cg.walk_cost(walk)
        value = float(got.value)
        mset = set(mandatory)
        at = {t: k for k, t in enumerate(res.order)}
        for terminal, arrival, begin, departure in got.schedule:
            last = terminal == problem.T - 1
            node = path[-1] if (last and term.open_end) else term.nodes[terminal]
            if terminal == 0 and node not in mset:
                continue  # the start is a waypoint only when it is listed
            schedule.append({"node": node, "index": where[at[terminal]], "arrival": float(arrival),
                             "start": float(begin), "departure": float(departure)})
            if not last:
                served.append(node)
        if check and cg.source is not None:
            from mustpass.verify import verify

            now = verify(cg.source, start, end, mandatory, path, weight=cg.weight,
                         time_windows=mission.windows, service_time=mission.service,
                         start_time=mission.start_time, precedence=mission.precedence,
                         optional=mission.optional, budget=mission.budget, schedule=schedule)
            if not math.isclose(now, cost, rel_tol=1e-9, abs_tol=1e-9):
                raise MustpassError(f"the graph changed after compile_graph: the walk costs {cost:g} as compiled "
                                    f"but {now:g} in the graph now; compile the graph again")
    first: dict[Hashable, int] = {}
    for pos, v in enumerate(path):
        first.setdefault(v, pos)
    order = sorted((v for v in dict.fromkeys(mandatory) if v in first), key=lambda v: first[v])
    bound = res.bound
    if status is Status.OPTIMAL:
        bound = value
    elif status is Status.INFEASIBLE:
        bound = -math.inf if mission.objective == "reward" else math.inf
    stats = Stats(nodes=res.nodes, time_s=time.perf_counter() - t0,
                  extra={"k": int(problem.mandatory.sum()), "optional": int(problem.optional.sum()),
                         "legs": mission.legs, **res.extra})
    if term.closure is not None:
        stats.extra["closure_time_s"] = term.closure.time_s
    return Solution(
        status=status,
        cost=cost,
        path=path,
        mandatory_order=order,
        lower_bound=(cost if status is Status.OPTIMAL else (math.inf if status is Status.INFEASIBLE else None)),
        solver=label,
        solver_reason=reason,
        stats=stats,
        message=message,
        objective=value,
        objective_bound=bound,
        objective_kind=mission.objective,
        served=served,
        schedule=schedule,
        mission=mission,
    )


def _relaxation(cg: Any, term: Terminals, problem: Any, mission: MissionSpec, deadline: float | None) -> Any:
    """The bare problem's optimum, when it meets the mission's constraints; else ``None``.

    With the cost objective, no optional waypoint, a fixed end and cheapest-path legs, a mission
    only removes walks from the bare problem (same waypoints, same costs): so the bare optimum,
    when its order meets every window, precedence and the budget, is the mission's optimum. The
    exact core finds it in well under a millisecond at the paper's sizes; the mission engine
    runs only when the constraints bind.
    """
    from mustpass.problem import Instance
    from mustpass.solvers.missions.problem import MissionResult, evaluate_order
    from mustpass.solvers.portfolio import choose_solver
    from mustpass.solvers.registry import get_solver, solver_names
    from mustpass.solvers.result import Status

    T = problem.T
    if (mission.objective != "cost" or problem.optional.any() or term.open_end or term.closure is None
            or term.indices[T - 1] in term.indices[1 : T - 1] or T < 3):
        return None
    inst = Instance(cg, term.indices[0], term.indices[T - 1], tuple(term.indices[1 : T - 1]))
    inst.__dict__["closure"] = term.closure  # the same terminals, in the same order
    if T - 2 <= _RELAX_DP_MAX and "dp" in solver_names():
        spec = get_solver("dp")
    else:
        spec, _ = choose_solver(inst, None)
    try:
        res = spec.run(inst, deadline=deadline)
    except MustpassError:  # beyond its reach (a memory guard): let the mission engine try
        return None
    if res.status is not Status.OPTIMAL or not res.order:
        return None
    got = evaluate_order(problem, res.order)
    if not got.feasible:
        return None
    return MissionResult("optimal", order=list(res.order), value=got.value, bound=got.value, nodes=res.nodes,
                         extra={"engine": spec.name, "relaxation": "the bare optimum meets every constraint"})


def _unreachable(problem: Any, term: Terminals) -> str:
    """A cheap reason why no walk exists: a mandatory waypoint (or the end) the start cannot
    reach, or one from which the end cannot be reached (pairwise, on the closure), or, for
    direct legs, one with no leg into it."""
    T = problem.T
    cost = problem.cost
    names = term.nodes
    if term.closure is None:
        for j in range(1, T):
            if (problem.mandatory[j] or j == T - 1) and not np.isfinite(np.delete(cost[:, j], j)).any():
                what = "end node" if j == T - 1 else "mandatory node"
                return f"{what} {names[j]!r} has no direct leg into it from the start or a waypoint"
        return ""
    for j in range(1, T):
        if (problem.mandatory[j] or j == T - 1) and not math.isfinite(cost[0, j]):
            what = "end node" if j == T - 1 else "mandatory node"
            return f"{what} {names[j]!r} is not reachable from start node {names[0]!r}"
        if problem.mandatory[j] and not math.isfinite(cost[j, T - 1]):
            return f"end node {names[T - 1]!r} is not reachable from mandatory node {names[j]!r}"
    return ""


def rest_of_mission(sol: Any, at: int, steps: list[float], clock: float | None = None) -> dict[str, Any]:
    """The rest of ``sol``'s mission once the vehicle is at ``sol.path[at]``.

    ``steps[i]`` is the cost (and time) of step ``sol.path[i] -> sol.path[i + 1]``, for ``i < at``
    at least (the steps after ``at`` are not read). Waypoints
    served at positions up to ``at`` are done and their precedences hold; windows carry on
    (absolute times); the clock is ``clock`` when given, else the schedule's last departure at
    or before ``at`` plus the steps driven since; the budget shrinks by the cost driven. Returns
    ``mandatory`` (still to serve) with the keywords of :func:`mustpass.solve`; solve it with
    ``start_window=False`` (the vehicle is passing ``sol.path[at]``; if that node is still to
    serve, it is served there, as a mandatory start is).
    """
    m: MissionSpec = sol.mission
    past = [e for e in sol.schedule[:-1] if e["index"] <= at]
    done = {e["node"] for e in past}
    kw = m.keywords()
    if clock is None:
        last = max(past, key=lambda e: e["index"], default=None)
        since = 0 if last is None else last["index"]
        clock = (m.start_time if last is None else last["departure"]) + float(sum(steps[since:at]))
    kw["start_time"] = float(clock)
    kw["optional"] = {v: r for v, r in m.optional.items() if v not in done}
    kw["precedence"] = [(a, b) for a, b in m.precedence if a not in done and b not in done]
    mandatory = [v for v in m.mandatory if v not in done]
    if m.budget is not None:
        kw["budget"] = max(0.0, m.budget - float(sum(steps[:at])))
    return {"mandatory": mandatory, **kw}
