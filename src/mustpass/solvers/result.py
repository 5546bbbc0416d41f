"""The result types of a solve: what an engine hands back (:class:`SolverResult`,
built by :func:`walk_result` when a deadline stops it) and what the caller gets
(:class:`Solution`): status, walk, cost, bound, counters."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum
from typing import TYPE_CHECKING, Any, Hashable

if TYPE_CHECKING:
    from mustpass.problem import Instance

__all__ = ["Status", "Stats", "Solution", "SolverResult", "walk_result", "REPORT_MARGIN"]

#: Seconds an engine keeps back from its backend for reporting: reading the backend's
#: answer, building the result, and the driver's expansion and check of the walk.
REPORT_MARGIN = 0.01


class Status(str, Enum):
    """How a solve ended.

    ``optimal``: the walk is proved cheapest. ``feasible``: a limit stopped the
    search with a walk in hand (``lower_bound`` and ``gap`` say how good it is).
    ``infeasible``: proved that no walk exists. ``unknown``: a limit stopped the
    search with no walk.
    """

    OPTIMAL = "optimal"
    FEASIBLE = "feasible"
    INFEASIBLE = "infeasible"
    UNKNOWN = "unknown"

    @property
    def has_path(self) -> bool:
        """Whether a solution with this status carries a walk."""
        return self in (Status.OPTIMAL, Status.FEASIBLE)


@dataclass
class Stats:
    """Search counters.

    ``nodes``: search nodes (or DP states) expanded; ``backtracks``: failures /
    conflicts; ``time_s``: wall-clock seconds of the whole solve, closure included.
    ``extra`` holds solver-specific figures (closure time, CP-SAT branches, ...).
    """

    nodes: int = 0
    backtracks: int = 0
    time_s: float = 0.0
    extra: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """Counters as JSON: the solver's own ``extra`` stays under its key, so it can
        never overwrite ``nodes``, ``backtracks`` or ``time_s`` (the whole solve)."""
        return {"nodes": self.nodes, "backtracks": self.backtracks, "time_s": self.time_s, "extra": dict(self.extra)}


@dataclass
class SolverResult:
    """What a solver engine hands back to the driver (:func:`mustpass.solve`).

    A closure solver fills ``order`` with terminal positions ``[0, ..., k+1]``;
    a solver that works on the raw graph fills ``path`` with graph indices. Costs
    are in the solver's own arithmetic; the driver recomputes the real cost from
    the expanded walk.
    """

    status: Status
    order: list[int] | None = None
    path: list[int] | None = None
    cost: float | None = None
    lower_bound: float | None = None
    nodes: int = 0
    backtracks: int = 0
    extra: dict[str, Any] = field(default_factory=dict)
    incumbents: list[tuple[float, float]] = field(default_factory=list)
    message: str = ""


def walk_result(inst: Instance, order: list[int] | None, message: str, **fields: Any) -> SolverResult:
    """An engine's result when its deadline stops it with ``order`` (a terminal
    order, typically the heuristic's) as its best walk: ``feasible`` with that walk,
    or ``unknown`` when there is none or it cannot be walked. ``fields`` go to
    :class:`SolverResult` (``lower_bound``, counters, ``extra``)."""
    cost = inst.closure.order_cost(order) if order else math.inf
    if not math.isfinite(cost):
        return SolverResult(Status.UNKNOWN, message=message, **fields)
    return SolverResult(Status.FEASIBLE, order=list(order), cost=cost, message=message, **fields)


def single_order_result(inst: Instance, extra: dict[str, Any]) -> SolverResult:
    """The result for at most one mandatory terminal (``T <= 3``), whose one order settles it:
    ``optimal`` at that order's cost, or ``infeasible`` when it cannot be walked."""
    order = list(range(inst.closure.dist.shape[0]))
    c = inst.closure.order_cost(order)
    if not math.isfinite(c):
        return SolverResult(Status.INFEASIBLE, lower_bound=math.inf,
                            message="no order of the mandatory nodes can be walked")
    return SolverResult(Status.OPTIMAL, order=order, cost=c, lower_bound=c, extra=extra)


def _plain(x: float | None) -> float | int | None:
    """JSON-friendly number: ints stay ints, infinities become ``None``."""
    if x is None or not math.isfinite(x):
        return None
    return int(x) if float(x).is_integer() and abs(x) < 2**53 else float(x)


@dataclass
class Solution:
    """The answer to one instance.

    Attributes
    ----------
    status:
        See :class:`Status`.
    cost:
        Cost of :attr:`path` recomputed on the graph's own edges; ``None`` without a path.
    path:
        The walk ``s ... d`` as graph node ids joined by real edges (empty without one).
    mandatory_order:
        The mandatory nodes (``s``/``d`` included when they were listed) in the order
        the walk first reaches them.
    lower_bound:
        A proved lower bound on the optimum (equals ``cost`` when optimal; ``inf``
        when infeasible).
    solver:
        The solver that produced it; ``"auto:NAME"`` when ``auto`` chose ``NAME``.
    solver_reason:
        Why that solver (set by ``auto``).
    stats:
        Counters, see :class:`Stats`.
    incumbents:
        ``(time_s, cost)`` of each improving walk found, for anytime solvers.
    message:
        A human explanation (why infeasible, which limit stopped the search).
    objective:
        The objective's value (see :func:`mustpass.solve`'s ``objective``): the walk's
        cost for a bare instance; ``None`` without a walk.
    objective_bound:
        A proved bound on the optimal objective: a lower bound for ``"cost"`` and
        ``"arrival"``, an upper bound for ``"reward"``; equals :attr:`objective` when
        optimal.
    objective_kind:
        ``"cost"``, ``"arrival"`` or ``"reward"``.
    served:
        The waypoints served, in service order (missions only; the mandatory order
        otherwise).
    schedule:
        Missions only (empty for a bare instance): one entry per served waypoint and
        one for the end, ``{"node", "index"`` (its position in :attr:`path`),
        ``"arrival", "start", "departure"}``.
    """

    status: Status
    cost: float | None
    path: list[Hashable]
    mandatory_order: list[Hashable]
    lower_bound: float | None
    solver: str
    stats: Stats = field(default_factory=Stats)
    solver_reason: str = ""
    incumbents: list[tuple[float, float]] = field(default_factory=list)
    message: str = ""
    objective: float | None = None
    objective_bound: float | None = None
    objective_kind: str = "cost"
    served: list[Hashable] | None = None
    schedule: list[dict[str, Any]] = field(default_factory=list)
    mission: Any = field(default=None, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.mission is None:  # a bare instance: the objective is the cost
            if self.objective is None:
                self.objective = self.cost
            if self.objective_bound is None:
                self.objective_bound = self.lower_bound
            if self.served is None:
                self.served = list(self.mandatory_order)
        elif self.served is None:
            self.served = []

    @property
    def gap(self) -> float | None:
        """Relative optimality gap of the objective, ``|value - bound| / |value|``; 0 when
        proved, ``None`` when unknown."""
        if self.status is Status.OPTIMAL:
            return 0.0
        value, bound = self.objective, self.objective_bound
        if value is None or bound is None or not math.isfinite(bound):
            return None
        if value == 0:
            return 0.0 if (bound >= 0 if self.objective_kind != "reward" else bound <= 0) else None
        diff = value - bound if self.objective_kind != "reward" else bound - value
        return max(0.0, diff / abs(value))

    def to_dict(self) -> dict[str, Any]:
        """The JSON object the CLI prints with ``--json``."""
        return {
            "status": self.status.value,
            "cost": _plain(self.cost),
            "path": [str(v) for v in self.path],
            "mandatory_order": [str(v) for v in self.mandatory_order],
            "lower_bound": _plain(self.lower_bound),
            "gap": self.gap,
            "solver": self.solver,
            "solver_reason": self.solver_reason,
            "message": self.message,
            "stats": self.stats.to_dict(),
            "incumbents": [[t, _plain(c)] for t, c in self.incumbents],
            "objective": _plain(self.objective),
            "objective_bound": _plain(self.objective_bound),
            "objective_kind": self.objective_kind,
            "served": [str(v) for v in self.served or ()],
            "schedule": [{"node": str(e["node"]), "index": e["index"], "arrival": _plain(e["arrival"]),
                          "start": _plain(e["start"]), "departure": _plain(e["departure"])}
                         for e in self.schedule],
        }
