"""A brute-force oracle for constrained missions on a graph, independent of ``mustpass``.

:func:`mission_oracle` tries every order of every admissible set of waypoints (a depth-first search
that abandons an order only once it has broken a window, a precedence or the budget, all of which only
get worse as the order grows: costs, times and service are non-negative) and returns the best value
with one order that reaches it. It imports nothing from ``mustpass``.

Semantics (the same as ``mustpass.solvers.missions.problem.evaluate_order`` on the problem a graph
yields):

* **Terminals.** The walk starts at ``start`` and ends at ``end``; ``end=None`` is an *open end*: the
  walk stops at its last served waypoint (the end is virtual: legs into it cost 0 and take no time, and
  it has no window). The waypoints are the mandatory and optional nodes other than ``start``.
* **Start.** A mandatory node equal to ``start`` is served at the start. The start's own window and
  service apply at departure: service begins at ``max(start_time, earliest)``, must not begin after
  ``latest``, and lasts ``service_time[start]``. An optional node may not be the start (``ValueError``).
* **Waypoints.** Reaching a waypoint at time ``a``, service starts at ``max(a, earliest)`` (waiting is
  free), must not start after ``latest``, and the walk leaves ``service_time`` later. Every mandatory
  waypoint is served exactly once, an optional one at most once (passing through a node on a leg does
  not serve it).
* **End.** A waypoint equal to ``end`` is a terminal of its own, served just before the end: the leg
  from it to the end costs 0 and takes no time. The end's window bounds the arrival: ``max(a,
  earliest) <= latest``; the end has no service. With ``start == end`` (a closed tour) the node's
  window applies both at departure and at the return.
* **Legs.** ``legs="shortest"``: a leg ``u -> v`` costs the shortest-path length by ``weight`` and
  takes the shortest-path length by ``time_weight`` (each minimised on its own; ``time_weight=None``:
  the leg's time is its cost); no path, no leg. ``legs="direct"``: the arc's own ``weight`` and
  ``time_weight`` attributes; a missing arc is no leg. A leg between two terminals at the same node
  costs 0 and takes no time.
* **Precedence.** ``(a, b)``: if ``b`` is served, ``a`` is served before it. A node names the start if
  it is ``start``, else its waypoint, else the end. ``a == start`` always holds; ``b == start`` (with
  ``a != start``) never does; ``b`` the end makes ``a`` required; ``a`` the end forbids ``b``.
* **Objectives.** ``"cost"``: the walk cost plus the rewards of the optional nodes left unserved,
  minimised; ``"arrival"``: the arrival time at the end, minimised; ``"reward"``: the reward served,
  maximised, ties broken by lower walk cost. ``budget``: the walk cost may not exceed it (by more than
  ``1e-9 * max(1, |budget|)``, the float rounding of a sum of legs).

Returns ``(value, order)``: ``order`` lists the nodes of the served terminals from ``start`` to
``end`` (the end left out when open), or ``(None, None)`` when no walk meets every constraint.
"""

from __future__ import annotations

import math
from collections.abc import Hashable
from typing import Any

import networkx as nx

__all__ = ["mission_oracle"]


def _legs(G: nx.Graph, nodes: list[Hashable], weight: str, time_weight: str | None,
          legs: str) -> tuple[dict, dict]:
    cost: dict = {}
    tim: dict = {}
    if legs == "shortest":
        dc = {u: nx.single_source_dijkstra_path_length(G, u, weight=weight) for u in set(nodes)}
        if time_weight is None:
            dt = dc
        else:
            dt = {u: nx.single_source_dijkstra_path_length(G, u, weight=time_weight) for u in set(nodes)}
        for u in set(nodes):
            for v in set(nodes):
                if v in dc[u] and v in dt[u]:
                    cost[u, v] = float(dc[u][v])
                    tim[u, v] = float(dt[u][v])
    elif legs == "direct":
        for u in set(nodes):
            for v in set(nodes):
                if u == v:
                    cost[u, v] = tim[u, v] = 0.0
                elif G.has_edge(u, v):
                    d = G[u][v]
                    cost[u, v] = float(d[weight])
                    tim[u, v] = float(d[weight] if time_weight is None else d[time_weight])
    else:
        raise ValueError(f"legs must be 'shortest' or 'direct', not {legs!r}")
    return cost, tim


def mission_oracle(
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
) -> tuple[float | None, list | None]:
    """The optimal value and one optimal order of served nodes (see the module docstring)."""
    windows = dict(time_windows or {})
    service = dict(service_time or {})
    optional = dict(optional or {})
    if start in optional:
        raise ValueError("an optional node may not be the start")
    mand = set(mandatory)
    waypoints = sorted((set(mand) | set(optional)) - {start}, key=repr)
    is_mand = {w: w in mand for w in waypoints}
    rew = {w: (0.0 if w in mand else float(optional[w])) for w in waypoints}
    # float rounding: a walk whose legs sum to the budget exactly may come out a hair above it
    slack = 0.0 if budget is None else 1e-9 * max(1.0, abs(float(budget)))

    def window(v: Hashable) -> tuple[float, float]:
        e, l = windows.get(v, (-math.inf, math.inf))
        return float(e), float(l)

    # terminals: ("s", start), ("w", node) per waypoint, ("e", end)
    S = ("s", start)
    E = ("e", end)

    def term(v: Hashable) -> tuple:
        if v == start:
            return S
        if v in is_mand:
            return ("w", v)
        if end is not None and v == end:
            return E
        raise ValueError(f"precedence names {v!r}, which is neither the start, a waypoint nor the end")

    before: dict[tuple, set[tuple]] = {}
    for a, b in precedence:
        ta, tb = term(a), term(b)
        if ta == S:
            continue
        if tb == S:
            return None, None
        before.setdefault(tb, set()).add(ta)

    nodes = [start] + list(waypoints) + ([] if end is None else [end])
    cost, tim = _legs(G, nodes, weight, time_weight, legs)

    e0, l0 = window(start)
    t0 = max(float(start_time), e0)
    if t0 > l0:
        return None, None
    dep0 = t0 + float(service.get(start, 0.0))

    best: list[Any] = [None, None, None]  # value, walk cost, order

    def better(value: float, c: float) -> bool:
        if best[0] is None:
            return True
        if objective == "reward":
            return value > best[0] or (value == best[0] and c < best[1])
        return value < best[0]

    def finish(seq: list[Hashable], served: set, dep: float, c: float) -> None:
        if any(m not in served for m in mand if m != start):
            return
        if any(t[0] == "w" and t[1] not in served or t[0] == "e" for t in before.get(E, ())):
            return
        u = seq[-1]
        if end is None:
            leg_c, leg_t, arrival = 0.0, 0.0, dep
        else:
            if (u, end) not in cost:
                return
            leg_c, leg_t = cost[u, end], tim[u, end]
            ee, le = window(end)
            arrival = max(dep + leg_t, ee)
            if arrival > le:
                return
        total = c + leg_c
        if budget is not None and total > budget + slack:
            return
        if objective == "cost":
            value = total + sum(rew[w] for w in waypoints if not is_mand[w] and w not in served)
        elif objective == "arrival":
            value = arrival
        elif objective == "reward":
            value = sum(rew[w] for w in served if not is_mand[w])
        else:
            raise ValueError(f"unknown objective {objective!r}")
        if better(value, total):
            best[0], best[1] = value, total
            best[2] = list(seq) + ([] if end is None else [end])

    def dfs(seq: list[Hashable], served: set, dep: float, c: float) -> None:
        finish(seq, served, dep, c)
        u = seq[-1]
        for w in waypoints:
            if w in served:
                continue
            if any(t == E or (t[0] == "w" and t[1] not in served) for t in before.get(("w", w), ())):
                continue
            if (u, w) not in cost:
                continue
            c2 = c + cost[u, w]
            if budget is not None and c2 > budget + slack:
                continue
            e, l = window(w)
            st = max(dep + tim[u, w], e)
            if st > l:
                continue
            served.add(w)
            seq.append(w)
            dfs(seq, served, st + float(service.get(w, 0.0)), c2)
            seq.pop()
            served.discard(w)

    dfs([start], set(), dep0, 0.0)
    if best[0] is None:
        return None, None
    return float(best[0]), best[2]
