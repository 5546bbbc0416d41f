"""Missions: one :class:`~mustpass.Planner` per vehicle, changed by events.

A mission is a walk being driven: where the vehicle is, where it must end, the
waypoints it has still to visit, the edges found blocked or re-weighted, and the
current plan. Every event (block, unblock, set_weight, advance, add_waypoint,
remove_waypoint) updates that state and replans from where the vehicle is. This
module knows nothing of HTTP; :mod:`mustpass.service.app` serves it.
"""

from __future__ import annotations

import time
import uuid
from dataclasses import dataclass, field
from typing import Any, Hashable

from mustpass.errors import MustpassError, UnknownNodeError
from mustpass.graph import CompiledGraph
from mustpass.missions import rest_of_mission
from mustpass.planner import Planner, remaining_waypoints
from mustpass.solvers.result import Solution

__all__ = ["Mission", "EVENT_TYPES", "UnknownEdgeError"]


class UnknownEdgeError(MustpassError):
    """An event names an edge the graph does not have."""

#: The events a mission takes, and the fields each needs.
EVENT_TYPES = {
    "block": ("u", "v"),
    "unblock": ("u", "v"),
    "set_weight": ("u", "v", "weight"),
    "advance": (),  # "at" (an index of the plan's walk) or "node" (its first visit after the start)
    "add_waypoint": ("node",),
    "remove_waypoint": ("node",),
}


@dataclass(eq=False)
class Mission:
    """The state of one mission.

    Parameters
    ----------
    graph_name:
        The name the graph was loaded under.
    graph:
        The compiled graph (shared with other missions; the planner copies what it
        changes).
    ids:
        Node id as text -> node id.
    position, end:
        Where the vehicle is and where the mission ends (node ids).
    waypoints:
        Mandatory nodes still to visit, in the order given.
    solver, time_limit:
        As in :func:`mustpass.solve`, for every replan.
    constraints:
        The mission keywords of :func:`mustpass.solve` (time windows, service times,
        start time, precedence, optional rewards, objective, budget, legs); with them
        (or an open end, ``end=None``) the mission's clock moves with the vehicle: each
        advance starts the rest at the schedule's time there (or the event's ``time``),
        with the waypoints served so far done and the budget less the cost driven.
    max_replans:
        How many replans the mission keeps in :attr:`replans` (oldest dropped): an
        answer stays the same size however long the mission runs; its whole history
        is ``GET /missions/{id}/events``.
    """

    graph_name: str
    graph: CompiledGraph
    ids: dict[str, Hashable]
    position: Hashable
    end: Hashable
    waypoints: list[Hashable]
    solver: str = "auto"
    time_limit: float | None = None
    constraints: dict[str, Any] = field(default_factory=dict)
    max_replans: int = 20
    id: str = field(default_factory=lambda: uuid.uuid4().hex)
    planner: Planner = field(init=False, repr=False)
    plan: Solution | None = field(default=None, init=False)
    driven: list[Hashable] = field(default_factory=list, init=False)
    replans: list[dict[str, Any]] = field(default_factory=list, init=False)
    touched: float = field(default_factory=time.monotonic, init=False)
    passing: bool = field(default=False, init=False)  # the position is mid-walk: its window does not apply
    version: int = field(default=0, init=False)  # events applied since the start

    @property
    def state(self) -> str:
        """``finished`` once no waypoint is pending and the vehicle is at the end (any
        node, for an open end); ``active`` before."""
        done = not self.waypoints and (self.end is None or self.position == self.end)
        return "finished" if done else "active"

    def __post_init__(self) -> None:
        self.planner = Planner(self.graph, self.graph.weight)
        self.driven = [self.position]

    def node(self, text: str, role: str = "node") -> Hashable:
        """The node id written ``text``; :class:`~mustpass.UnknownNodeError` if none."""
        try:
            return self.ids[str(text)]
        except KeyError:
            raise UnknownNodeError(f"{role} {text!r} is not in graph {self.graph_name!r}") from None

    def start(self, blocked: list[tuple[str, str]] = ()) -> dict[str, Any]:
        """Apply the initially ``blocked`` edges and make the first plan."""
        for u, v in blocked:
            a, b = self.node(u, "edge end"), self.node(v, "edge end")
            if not self.planner.has_edge(a, b):
                raise UnknownEdgeError(f"edge ({u!r}, {v!r}) is not in graph {self.graph_name!r}")
            self.planner.block(a, b)
        return self._replan({"type": "start"})

    def apply(self, event: dict[str, Any]) -> dict[str, Any]:
        """Apply one event and replan; returns the replan's record.

        Raises
        ------
        UnknownNodeError
            An unknown node.
        MustpassError
            An event that does not apply (no such edge, nothing to advance along, a
            waypoint added twice or removed when not pending, a bad weight).
        """
        kind = event["type"]
        if kind in ("block", "unblock", "set_weight"):
            u, v = self.node(event["u"], "edge end"), self.node(event["v"], "edge end")
            if not self.planner.has_edge(u, v):
                raise UnknownEdgeError(f"edge ({event['u']!r}, {event['v']!r}) is not in graph {self.graph_name!r}")
            if kind == "block":
                self.planner.block(u, v)
            elif kind == "unblock":
                self.planner.unblock(u, v)
            else:
                self.planner.set_weight(u, v, event["weight"])
            return self._replan(event)
        if kind == "advance":
            at = self._advance_index(event)
            plan = self.plan
            assert plan is not None
            if plan.mission is not None:
                rest = rest_of_mission(plan, at, self.planner.step_costs(plan.path[: at + 1]), event.get("time"))
                position, waypoints = plan.path[at], rest.pop("mandatory")
                record = self._replan(event, position, waypoints, rest, passing=True)
            else:
                if event.get("time") is not None:
                    raise MustpassError("advance: 'time' applies only to a mission with constraints")
                position, waypoints = plan.path[at], remaining_waypoints(plan, at)
                record = self._replan(event, position, waypoints)
            self.driven.extend(plan.path[1 : at + 1])
            return record
        node = self.node(event["node"], "waypoint")
        if kind == "add_waypoint":
            if node in self.waypoints:
                raise MustpassError(f"{event['node']!r} is already a waypoint")
            return self._replan(event, self.position, [*self.waypoints, node])
        if node not in self.waypoints:
            pending = ", ".join(map(str, self.waypoints)) or "none"
            raise MustpassError(f"{event['node']!r} is not a waypoint still to visit (pending: {pending})")
        return self._replan(event, self.position, [w for w in self.waypoints if w != node])

    def _advance_index(self, event: dict[str, Any]) -> int:
        plan = self.plan
        if plan is None or not plan.path:
            raise MustpassError("the mission has no walk to advance along (replan after unblocking an edge)")
        at, node = event.get("at"), event.get("node")
        if (at is None) == (node is None):
            raise MustpassError("advance takes exactly one of 'at' (an index of the walk) or 'node'")
        if node is not None:
            target = self.node(node)
            if target not in plan.path[1:]:
                raise MustpassError(f"node {node!r} is not on the rest of the walk")
            return plan.path.index(target, 1)
        if not 0 <= at < len(plan.path):
            raise MustpassError(f"at must be an index of the walk, 0 to {len(plan.path) - 1}, got {at}")
        return int(at)

    def _replan(self, event: dict[str, Any], position: Hashable | None = None,
                waypoints: list[Hashable] | None = None, constraints: dict[str, Any] | None = None,
                passing: bool | None = None) -> dict[str, Any]:
        """Plan from ``position`` through ``waypoints`` under ``constraints`` (default: the
        current ones) and only then make them the mission's: an event whose plan fails
        changes nothing."""
        position = self.position if position is None else position
        waypoints = self.waypoints if waypoints is None else waypoints
        constraints = self.constraints if constraints is None else constraints
        passing = self.passing if passing is None else passing
        t0 = time.perf_counter()
        extra = {"_start_window": False} if passing else {}
        plan = self.planner.solve(position, self.end, waypoints, self.solver, self.time_limit, **constraints,
                                  **extra)
        self.plan, self.position, self.waypoints = plan, position, list(waypoints)
        self.constraints, self.passing = dict(constraints), passing
        self.touched = time.monotonic()
        record = {
            "event": event,
            "from": str(position),
            "status": plan.status.value,
            "cost": plan.to_dict()["cost"],
            "solver": plan.solver,
            "time_s": time.perf_counter() - t0,
        }
        self.replans.append(record)
        del self.replans[: -self.max_replans]
        return record

    def to_dict(self) -> dict[str, Any]:
        """The mission as JSON: state, current plan (the ``--json`` object), replans."""
        return {
            **self.summary(),
            "plan": self.plan.to_dict() if self.plan is not None else None,
            "replans": list(self.replans),
        }

    def summary(self) -> dict[str, Any]:
        """:meth:`to_dict` without the plan and the replans."""
        return {
            "id": self.id,
            "version": self.version,
            "state": self.state,
            "graph": self.graph_name,
            "position": str(self.position),
            "end": None if self.end is None else str(self.end),
            "clock": float(self.constraints.get("start_time", 0.0)),
            "constraints": _constraints_json(self.constraints),
            "waypoints": [str(v) for v in self.waypoints],
            "driven": [str(v) for v in self.driven],
            "blocked": [[str(u), str(v)] for u, v in self.planner.blocked_edges()],
            "solver": self.solver,
            "time_limit": self.time_limit,
        }


def _constraints_json(kw: dict[str, Any]) -> dict[str, Any]:
    """Mission keywords as JSON: node ids as text, windows as ``[earliest, latest]``."""
    out: dict[str, Any] = {}
    for name, value in kw.items():
        if name in ("time_windows", "service_time", "optional"):
            out[name] = {str(v): (list(x) if isinstance(x, tuple) else x) for v, x in value.items()}
        elif name == "precedence":
            out[name] = [[str(a), str(b)] for a, b in value]
        else:
            out[name] = value
    return out
