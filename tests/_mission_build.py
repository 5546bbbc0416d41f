"""Build the index-based :class:`MissionProblem` of a mission on a graph, for the tests.

The legs come from ``networkx`` (not from ``mustpass.closure``), with the terminal rules of
``tests/_mission_oracle.py``: terminal 0 is the start (its node's window and service), then one terminal
per waypoint (the mandatory and optional nodes other than the start, in the oracle's order), then the
end (its node's window, no service; virtual with an open end). A leg between two terminals at the same
node costs 0 and takes no time.
"""

from __future__ import annotations

import math
from collections.abc import Hashable
from typing import Any

import networkx as nx
import numpy as np

from mustpass.solvers.missions.problem import MissionProblem

__all__ = ["build_mission", "terminal_order"]


def build_mission(
    G: nx.Graph,
    start: Hashable,
    end: Hashable | None,
    mandatory: Any = (),
    *,
    time_windows: dict | None = None,
    service_time: dict | None = None,
    start_time: float = 0.0,
    precedence: Any = (),
    optional: dict | None = None,
    objective: str = "cost",
    budget: float | None = None,
    legs: str = "shortest",
    weight: str = "weight",
    time_weight: str | None = None,
) -> tuple[MissionProblem, list[Hashable | None]]:
    """``(problem, nodes)``: ``nodes[i]`` is terminal ``i``'s graph node (``None``: a virtual end)."""
    windows = dict(time_windows or {})
    service = dict(service_time or {})
    optional = dict(optional or {})
    mand = set(mandatory)
    waypoints = sorted((mand | set(optional)) - {start}, key=repr)
    nodes: list[Hashable | None] = [start, *waypoints, end]
    T = len(nodes)
    C = np.full((T, T), np.inf)
    Tm = np.full((T, T), np.inf)
    real = [v for v in nodes if v is not None]
    if legs == "shortest":
        dc = {u: nx.single_source_dijkstra_path_length(G, u, weight=weight) for u in set(real)}
        dt = dc if time_weight is None else {
            u: nx.single_source_dijkstra_path_length(G, u, weight=time_weight) for u in set(real)}
    for i, u in enumerate(nodes):
        for j, v in enumerate(nodes):
            if i == j or u is None:
                continue
            if v is None or u == v:
                C[i, j] = Tm[i, j] = 0.0
            elif legs == "shortest":
                if v in dc[u] and v in dt[u]:
                    C[i, j], Tm[i, j] = dc[u][v], dt[u][v]
            elif G.has_edge(u, v):
                d = G[u][v]
                C[i, j] = d[weight]
                Tm[i, j] = d[weight if time_weight is None else time_weight]
    earliest = np.full(T, -math.inf)
    latest = np.full(T, math.inf)
    serv = np.zeros(T)
    for i, v in enumerate(nodes):
        if v is not None and v in windows:
            earliest[i], latest[i] = windows[v]
        if v is not None and i < T - 1:
            serv[i] = service.get(v, 0.0)
    is_mand = np.array([i not in (0, T - 1) and v in mand for i, v in enumerate(nodes)])
    is_opt = np.array([i not in (0, T - 1) and v not in mand and v in optional for i, v in enumerate(nodes)])
    reward = np.array([float(optional[v]) if is_opt[i] else 0.0 for i, v in enumerate(nodes)])

    def term(v: Hashable) -> int:
        if v == start:
            return 0
        if v in waypoints:
            return 1 + waypoints.index(v)
        if end is not None and v == end:
            return T - 1
        raise ValueError(f"precedence names {v!r}, which is neither the start, a waypoint nor the end")

    prec = tuple((term(a), term(b)) for a, b in precedence)
    problem = MissionProblem(
        cost=C, time=Tm, mandatory=is_mand, optional=is_opt, reward=reward, earliest=earliest,
        latest=latest, service=serv, start_time=float(start_time), precedence=prec, objective=objective,
        budget=budget, open_end=end is None,
    )
    return problem, nodes


def terminal_order(nodes: list, order: list, open_end: bool) -> list[int]:
    """The terminal indices of an oracle order (graph nodes) on :func:`build_mission`'s terminals."""
    T = len(nodes)
    idx = [0]
    for v in order[1 : len(order) if open_end else -1]:
        idx.append(next(i for i in range(1, T - 1) if nodes[i] == v))
    return idx + [T - 1]
