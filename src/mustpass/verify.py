"""An independent validator for walks.

:func:`verify` re-checks a walk against the *networkx* graph the caller gave,
sharing no code with the solvers (no compiled arrays, no closure): every step must
be a real edge (in its direction on directed graphs), the walk must start at ``s``,
end at ``d`` and visit every mandatory node. It returns the walk's cost, taking
the cheapest of parallel edges, and can compare it with a claimed cost.
"""

from __future__ import annotations

import math
from typing import Any, Hashable, Iterable, Mapping, Sequence

import networkx as nx

from mustpass.errors import InvalidPathError

__all__ = ["verify"]


def _step_cost(G: nx.Graph, u: Hashable, v: Hashable, weight: str | None) -> float:
    if not G.has_edge(u, v):
        arrow = "->" if G.is_directed() else "--"
        raise InvalidPathError(f"step {u!r} {arrow} {v!r} is not an edge of the graph")
    if weight is None:
        return 1.0
    if G.is_multigraph():
        ws = [d.get(weight) for d in G[u][v].values()]
    else:
        ws = [G[u][v].get(weight)]
    vals = []
    for w in ws:
        if w is None:
            raise InvalidPathError(f"edge ({u!r}, {v!r}) has no {weight!r} attribute")
        w = float(w)
        if math.isnan(w) or w < 0 or math.isinf(w):
            raise InvalidPathError(f"edge ({u!r}, {v!r}) has invalid weight {w!r}")
        vals.append(w)
    return min(vals)


def verify(
    G: nx.Graph,
    start: Hashable,
    end: Hashable,
    mandatory: Iterable[Hashable],
    path: Sequence[Hashable],
    *,
    weight: str | None = "weight",
    cost: float | None = None,
    rel_tol: float = 1e-9,
    time_windows: Mapping[Hashable, tuple[float, float]] | None = None,
    service_time: Mapping[Hashable, float] | None = None,
    start_time: float = 0.0,
    precedence: Iterable[tuple[Hashable, Hashable]] | None = None,
    optional: Mapping[Hashable, float] | None = None,
    budget: float | None = None,
    schedule: Sequence[Mapping[str, Any]] | None = None,
) -> float:
    """Check that ``path`` is a walk ``start ... end`` through every mandatory node,
    meeting the mission's constraints when some are given.

    Parameters
    ----------
    G:
        The graph (networkx, any of the four kinds).
    start, end, mandatory:
        The instance.
    path:
        Node ids; consecutive ones must be joined by an edge. A closed walk with
        nothing to visit may be the single node ``[start]``.
    weight:
        Edge attribute of the weights (``None``: unit weights).
    cost:
        If given, the claimed cost, compared with the recomputed one.
    time_windows, service_time, start_time, precedence, optional, budget:
        The mission's constraints, as for :func:`mustpass.solve` (``end=None``: the
        walk may end anywhere). Travel time is the weight; arriving early waits; a
        window on the end bounds the arrival there.
    schedule:
        Where each waypoint is served: entries with ``"node"`` and ``"index"`` (its
        position in ``path``), as in :attr:`mustpass.Solution.schedule`, whose last
        entry, at the end, is the end's own (not a service). Without one, each mandatory node is taken as
        served at its first occurrence and no optional node as served.

    Returns
    -------
    float
        The cost of the walk.

    Raises
    ------
    InvalidPathError
        Naming the first fault found.

    Examples
    --------
    >>> import networkx as nx
    >>> G = nx.Graph([(1, 2, {"weight": 2}), (2, 3, {"weight": 1})])
    >>> verify(G, 1, 3, [2], [1, 2, 3])
    3.0
    """
    if isinstance(path, (str, bytes)):
        raise InvalidPathError(f"the path must be a sequence of nodes, not the string {path!r}")
    try:
        path = list(path)
    except TypeError:
        raise InvalidPathError(f"the path must be a sequence of nodes, got {path!r}") from None
    if not path:
        raise InvalidPathError("the path is empty")
    for v in path:
        if v not in G:
            raise InvalidPathError(f"path node {v!r} is not in the graph")
    if path[0] != start:
        raise InvalidPathError(f"the path starts at {path[0]!r}, not at the start node {start!r}")
    if end is not None and path[-1] != end:
        raise InvalidPathError(f"the path ends at {path[-1]!r}, not at the end node {end!r}")
    mandatory = list(dict.fromkeys(mandatory))
    seen = set(path)
    missing = [m for m in mandatory if m not in seen]
    if missing:
        raise InvalidPathError(f"the path misses mandatory node(s) {', '.join(map(repr, missing))}")
    steps = [_step_cost(G, u, v, weight) for u, v in zip(path, path[1:])]
    total = float(sum(steps))
    if cost is not None and not math.isclose(total, cost, rel_tol=rel_tol, abs_tol=1e-9):
        raise InvalidPathError(f"the path costs {total!r}, not the claimed {cost!r}")
    if budget is not None and total > budget * (1 + rel_tol) + 1e-9:
        raise InvalidPathError(f"the path costs {total:g}, over the budget {budget:g}")
    if any(x for x in (time_windows, service_time, precedence, optional, schedule)) or start_time:
        _check_mission(path, steps, start, end, mandatory, dict(time_windows or {}), dict(service_time or {}),
                       float(start_time or 0.0), list(precedence or ()), dict(optional or {}), schedule, rel_tol)
    return total


def _served_positions(path: list[Hashable], start: Hashable, end: Hashable | None, mandatory: list[Hashable],
                      optional: dict[Hashable, float],
                      schedule: Sequence[Mapping[str, Any]] | None) -> dict[Hashable, int]:
    """Node -> the position in ``path`` where it is served."""
    last = len(path) - 1
    at: dict[Hashable, int] = {}
    if schedule is None:
        for m in mandatory:
            at[m] = 0 if m == start else (last if m == end and m not in path[1:last] else path.index(m, 1))
        return at
    for k, entry in enumerate(schedule):
        try:
            v, i = entry["node"], int(entry["index"])
        except (KeyError, TypeError, ValueError):
            raise InvalidPathError(f"schedule entry {entry!r} needs a node and an index") from None
        if not 0 <= i <= last or path[i] != v:
            raise InvalidPathError(f"schedule: node {v!r} is not at position {i} of the path")
        if k == len(schedule) - 1 and i == last and (end is None or v == end):
            continue  # the end's own entry closes the schedule
        if v in at and at[v] != i:
            raise InvalidPathError(f"schedule: waypoint {v!r} is served twice (positions {at[v]} and {i})")
        if v not in mandatory and v not in optional:
            raise InvalidPathError(f"schedule: node {v!r} is neither mandatory nor optional")
        at[v] = i
    for m in mandatory:
        if m not in at:
            if m == start:
                at[m] = 0
            elif end is not None and m == end:
                at[m] = last
            else:
                raise InvalidPathError(f"schedule: mandatory node {m!r} is never served")
    return at


def _check_mission(path: list[Hashable], steps: list[float], start: Hashable, end: Hashable | None,
                   mandatory: list[Hashable], windows: dict[Hashable, tuple[float, float]],
                   service: dict[Hashable, float], start_time: float, precedence: list[tuple[Hashable, Hashable]],
                   optional: dict[Hashable, float], schedule: Sequence[Mapping[str, Any]] | None,
                   rel_tol: float) -> None:
    """Walk the clock along ``path`` and check windows, service and precedence."""
    at = _served_positions(path, start, end, mandatory, optional, schedule)
    by_pos: dict[int, list[Hashable]] = {}
    for v, i in at.items():
        by_pos.setdefault(i, []).append(v)
    last = len(path) - 1
    slack = 1e-9

    def serve(v: Hashable, t: float, what: str) -> float:
        e, l = windows.get(v, (-math.inf, math.inf))
        t = max(t, e)
        if t > l + slack + rel_tol * abs(l):
            raise InvalidPathError(f"time window of {v!r} broken: {what} at {t:g}, after its latest {l:g}")
        return t

    t = serve(start, start_time, "service starts") + service.get(start, 0.0)
    for i in range(1, last + 1):
        t += steps[i - 1]
        for v in by_pos.get(i, ()):
            t = serve(v, t, "service starts") + service.get(v, 0.0)
    if end is not None:
        serve(end, t, "arrival")
    for a, b in precedence:
        if b == start:
            raise InvalidPathError(f"precedence ({a!r}, {b!r}) broken: {b!r} is the start")
        # the end node is served at the arrival, unless it is an optional waypoint of its own
        ib = at.get(b, last if b == end and b not in optional else None)
        if ib is None:
            continue  # b is not served
        ia = 0 if a == start else at.get(a)
        if ia is None or ia >= ib:
            raise InvalidPathError(f"precedence ({a!r}, {b!r}) broken: {b!r} is served"
                                   f"{' without' if ia is None else ' before'} {a!r}")
