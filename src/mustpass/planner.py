"""Just-in-time replanning: a long-lived :class:`Planner` over one graph.

A vehicle team plans once, then the terrain changes under it: a bridge is found
blocked, a track dries out, a waypoint is added, the vehicle has moved on. A
:class:`Planner` compiles the graph once and keeps one single-source shortest-path
row (distances and predecessors) per terminal it has seen. A change to an edge
touches only the rows it can affect: those of the last solve are repaired in place
(the part of the tree the change invalidates is settled again), others are dropped
and recomputed when next needed (one batched Dijkstra). :meth:`Planner.solve` then
runs the same solvers as :func:`mustpass.solve` on the closure built from the rows.

>>> import networkx as nx, mustpass
>>> G = nx.Graph()
>>> G.add_weighted_edges_from([("s", "a", 1), ("a", "d", 1), ("s", "b", 2), ("b", "d", 2)])
>>> planner = mustpass.Planner(G)
>>> planner.solve("s", "d", ["a"]).path
['s', 'a', 'd']
>>> planner.block("a", "d")
>>> sol = planner.solve("s", "d", ["a"])
>>> sol.path, sol.cost
(['s', 'a', 's', 'b', 'd'], 6.0)

Notes
-----
Which rows a change can affect. Let row ``r`` hold the distances ``D`` from source
``r`` and a shortest-path tree ``P`` (``P[v]``: the predecessor of ``v``). Every
arc ``a -> b`` satisfies ``D[b] <= D[a] + w(a, b)``, and ``D[v]`` is the length of
the tree path to ``v``.

* The arc ``u -> v`` gets *dearer* (a weight increase, or blocked: ``w = inf``).
  If ``P[v] != u`` the tree does not use the arc: every tree path keeps its length,
  and no inequality is weakened (weights only went up), so ``D`` and ``P`` stay
  exact. Only rows with ``P[v] == u`` are affected, and in them only the subtree
  under ``v``: the repair resets it and settles it again from the arcs entering it.
* The arc ``u -> v`` gets *cheaper* (a decrease, or unblocked) with new weight ``w``.
  If ``D[u] + w >= D[v]`` the new inequality already holds; the other arcs are
  untouched, and the tree cannot use the arc (that would mean ``D[v] = D[u] + w_old
  > D[u] + w``), so the tree paths keep their lengths: ``D`` is still feasible and
  attained, hence exact. A row is affected iff ``D[u] + w < D[v]``; the repair
  lowers ``D[v]`` and propagates the improvement (Dijkstra from ``v``).

An undirected edge is the two arcs ``u -> v`` and ``v -> u``; a row is affected
when either test fires. The tests in ``tests/test_planner.py`` check the planner
against a fresh :func:`mustpass.solve` on the changed graph over random change
sequences, directed and undirected.
"""

from __future__ import annotations

import functools
import math
import time
from collections import OrderedDict
from typing import Any, Hashable, Iterable

import networkx as nx
import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import dijkstra

from mustpass.api import check_time_limit, solve_instance
from mustpass.closure import Closure
from mustpass.errors import GraphError, InvalidPathError, MustpassError, WeightError
from mustpass.graph import CompiledGraph, compile_graph
from mustpass.missions import MISSION_KEYWORDS, check_mission, has_constraints, rest_of_mission, solve_mission
from mustpass.problem import make_instance, node_list
from mustpass.solvers.result import Solution
from mustpass.verify import verify

__all__ = ["Planner", "remaining_waypoints"]


def remaining_waypoints(sol: Solution, at: int) -> list[Hashable]:
    """The mandatory nodes of ``sol`` not on ``sol.path[: at + 1]``, in planned order.

    Raises
    ------
    MustpassError
        ``sol`` has no walk, or ``at`` is not an index of it.
    """
    if not sol.path:
        raise MustpassError(f"cannot replan from a solution without a walk (status {sol.status.value})")
    if isinstance(at, bool) or not isinstance(at, (int, np.integer)) or not 0 <= at < len(sol.path):
        raise MustpassError(f"at must be an index of the walk, 0 to {len(sol.path) - 1}, got {at!r}")
    driven = set(sol.path[: int(at) + 1])
    return [m for m in sol.mandatory_order if m not in driven]


class Planner:
    """Replan on one graph as its edges change.

    Parameters
    ----------
    G:
        A networkx graph (any of the four kinds) or a :class:`~mustpass.CompiledGraph`;
        compiled once. The caller's graph is never modified: changes go through
        :meth:`block`, :meth:`unblock` and :meth:`set_weight`.
    weight:
        Edge attribute of the weights (``None``: unit weights), as in :func:`mustpass.solve`.
    max_rows:
        At most this many shortest-path rows are kept (least recently used dropped);
        each row is ``12 n`` bytes.

    Notes
    -----
    Parallel edges of a multigraph act as one edge of the cheapest weight: blocking
    or re-weighting ``(u, v)`` acts on all of them. A planner is not thread-safe:
    use one per thread, or a lock.

    Examples
    --------
    >>> import mustpass
    >>> planner = mustpass.Planner(mustpass.scenario("exploration"))
    >>> sol = planner.solve("0", "21", ["3", "5", "9"])
    >>> u, v = sol.path[1], sol.path[2]
    >>> planner.block(u, v)
    >>> after = planner.solve("0", "21", ["3", "5", "9"])
    >>> after.cost >= sol.cost and (u, v) not in zip(after.path, after.path[1:])
    True
    >>> rest = planner.replan(after, at=3)          # the vehicle is at after.path[3]
    >>> rest.path[0] == after.path[3] and rest.path[-1] == "21"
    True
    """

    def __init__(self, G: nx.Graph | CompiledGraph, weight: str | None = "weight", *, max_rows: int = 256) -> None:
        self.G = G
        self.weight = weight
        self.max_rows = max_rows
        cg = compile_graph(G, weight)
        self._base = cg
        csr = cg.csr
        self._indptr = np.asarray(csr.indptr)
        self._indices = np.asarray(csr.indices)
        self._tail = np.repeat(np.arange(cg.n), np.diff(self._indptr))  # tail node of each arc
        self._w = np.array(csr.data, dtype=np.float64)  # current weight of each arc, blocked or not
        self._blocked = np.zeros(self._w.size, dtype=bool)
        self._w_open = self._w.copy()  # the same with inf on blocked arcs: what the repairs read
        if cg.directed:  # in-arcs of each node, for the repairs: tails and forward positions
            order = np.argsort(self._indices, kind="stable")
            self._rindptr = np.zeros(cg.n + 1, dtype=np.int64)
            np.cumsum(np.bincount(self._indices, minlength=cg.n), out=self._rindptr[1:])
            self._rindices, self._rpos = self._tail[order].astype(np.int32), order
        else:  # symmetric: the in-arc y -> x weighs what x -> y does
            self._rindptr, self._rindices, self._rpos = self._indptr, self._indices, np.arange(self._w.size)
        self._rows: OrderedDict[int, tuple[np.ndarray, np.ndarray]] = OrderedDict()
        self._hot: set[int] = set()  # the rows of the last solve: repaired in place, others dropped
        self._repaired = 0  # rows repaired since the last solve
        self._current: CompiledGraph | None = cg
        self._changed = False  # any change since compiling: the caller's graph no longer applies
        # The change log by node ids, for the independent check of returned walks.
        self._edge_weight: dict[tuple[Hashable, Hashable], float] = {}
        self._blocked_edges: set[tuple[Hashable, Hashable]] = set()

    # ------------------------------------------------------------------ changes

    @property
    def directed(self) -> bool:
        """Whether the graph's edges are one-way arcs."""
        return self._base.directed

    def block(self, u: Hashable, v: Hashable) -> None:
        """Make edge ``(u, v)`` impassable (both directions on an undirected graph).

        Blocking a blocked edge does nothing. Raises :class:`~mustpass.UnknownNodeError`
        for an unknown node and :class:`~mustpass.GraphError` when there is no such edge.
        """
        arcs = [(pos, a, b) for pos, a, b in self._arcs(u, v) if not self._blocked[pos]]
        self._blocked[[pos for pos, _, _ in arcs]] = True
        self._change(arcs)
        self._note(u, v, blocked=True)

    def unblock(self, u: Hashable, v: Hashable) -> None:
        """Make a blocked edge ``(u, v)`` passable again, at its current weight.

        Unblocking an open edge does nothing.
        """
        arcs = [(pos, a, b) for pos, a, b in self._arcs(u, v) if self._blocked[pos]]
        self._blocked[[pos for pos, _, _ in arcs]] = False
        self._change(arcs)
        self._note(u, v, blocked=False)

    def set_weight(self, u: Hashable, v: Hashable, w: float) -> None:
        """Set the weight of edge ``(u, v)`` to ``w`` (a terrain update).

        ``w`` must be a finite number ``>= 0`` (:class:`~mustpass.WeightError`
        otherwise). A blocked edge stays blocked and gets ``w`` when unblocked.
        """
        w = _check_weight(w, u, v)
        arcs = [(pos, a, b) for pos, a, b in self._arcs(u, v) if self._w[pos] != w]
        self._w[[pos for pos, _, _ in arcs]] = w
        self._change([arc for arc in arcs if not self._blocked[arc[0]]])
        for e in ((u, v),) if self.directed else ((u, v), (v, u)):
            self._edge_weight[e] = w
        self._touch()

    def has_edge(self, u: Hashable, v: Hashable) -> bool:
        """Whether ``(u, v)`` is an edge of the graph (blocked or not)."""
        try:
            self._arcs(u, v)
        except (GraphError, MustpassError):
            return False
        return True

    def is_blocked(self, u: Hashable, v: Hashable) -> bool:
        """Whether edge ``(u, v)`` is blocked."""
        return bool(self._blocked[self._arcs(u, v)[0][0]])

    def edge_weight(self, u: Hashable, v: Hashable) -> float:
        """The current weight of edge ``(u, v)`` (``inf`` while blocked)."""
        pos = self._arcs(u, v)[0][0]
        return math.inf if self._blocked[pos] else float(self._w[pos])

    def blocked_edges(self) -> list[tuple[Hashable, Hashable]]:
        """The blocked edges, each once, as node-id pairs."""
        nodes = self._base.nodes
        out = []
        for pos in np.flatnonzero(self._blocked):
            a, b = int(self._tail[pos]), int(self._indices[pos])
            if self.directed or a < b:
                out.append((nodes[a], nodes[b]))
        return out

    def step_costs(self, path: list[Hashable]) -> list[float]:
        """The cost of each step ``path[i] -> path[i + 1]`` on the graph as changed so far
        (``inf`` for a step that is not an arc)."""
        cg = self._compiled()
        idx = [cg.index[v] for v in path]
        return [cg.arc_weight(a, b) for a, b in zip(idx, idx[1:])]

    def current_graph(self) -> nx.Graph:
        """A networkx copy of the graph with every change applied (blocked edges
        removed, weights set; parallel edges collapsed to the cheapest)."""
        cg = self._compiled()
        H = nx.DiGraph() if self.directed else nx.Graph()
        H.add_nodes_from(cg.nodes)
        coo = cg.csr.tocoo()
        attr = self.weight or "weight"
        H.add_edges_from((cg.nodes[a], cg.nodes[b], {attr: float(w)})
                         for a, b, w in zip(coo.row.tolist(), coo.col.tolist(), coo.data.tolist()))
        return H

    # ------------------------------------------------------------------ solving

    def solve(
        self,
        start: Hashable,
        end: Hashable,
        mandatory: Iterable[Hashable] = (),
        solver: str = "auto",
        time_limit: float | None = None,
        *,
        check: bool = True,
        **options: Any,
    ) -> Solution:
        """Cheapest walk ``start ... end`` through ``mandatory`` on the graph as changed so far.

        Same arguments and the same :class:`~mustpass.Solution` as :func:`mustpass.solve`.
        ``stats.extra`` also holds ``rows_computed`` (shortest-path rows computed
        anew for this solve), ``rows_reused`` (taken from the cache) and
        ``rows_repaired`` (cached rows repaired in place by the changes since the
        previous solve); ``closure_time_s`` is the time spent on rows for this solve.
        """
        t0 = time.perf_counter()
        time_limit = check_time_limit(time_limit)
        mandatory = node_list(mandatory)
        cg = self._compiled()
        mission_kw = {k: options.pop(k) for k in MISSION_KEYWORDS if k in options}
        start_window = options.pop("_start_window", True)
        if has_constraints(end, mission_kw):
            return self._solve_mission(cg, start, end, mandatory, solver, time_limit, check, t0, mission_kw,
                                       start_window, options)
        inst = make_instance(cg, start, end, mandatory)
        requested = [cg.node_index(v, "mandatory node") for v in dict.fromkeys(mandatory)]
        closure, computed, reused = self._closure(cg, [inst.start, *inst.mandatory, inst.end])
        inst.__dict__["closure"] = closure  # Instance.closure is a cached_property: seed it
        # Unchanged, the caller's graph checks the walk as in mustpass.solve; changed, the
        # change log does (the caller's graph is stale).
        sol = solve_instance(inst, solver, time_limit, requested=requested, check=check and not self._changed,
                             t0=t0, **options)
        if check and self._changed and sol.path:
            self._verify(start, end, mandatory, sol)
        sol.stats.extra.update(rows_computed=computed, rows_reused=reused, rows_repaired=self._repaired)
        self._repaired = 0
        return sol

    def _solve_mission(self, cg: CompiledGraph, start: Hashable, end: Hashable | None, mandatory: list[Hashable],
                       solver: str, time_limit: float | None, check: bool, t0: float,
                       keywords: dict[str, Any], start_window: bool, options: dict[str, Any]) -> Solution:
        """:meth:`solve` for a mission: the closure from the cached rows, the walk checked
        with the mission's constraints on the graph as changed so far."""
        mission = check_mission(cg.index, start, end, mandatory, **keywords)
        deadline = None if time_limit is None or math.isinf(time_limit) else t0 + time_limit
        rows: list[int] = []

        def closure(idx: list[int]) -> Closure:
            c, computed, reused = self._closure(cg, idx)
            rows[:] = [computed, reused]
            return c

        # Unchanged, cg is the caller's graph compiled (solve_mission checks the walk on it);
        # changed, it has no source and the walk is checked on the graph as changed below.
        sol = solve_mission(cg, start, end, mandatory, mission, solver=solver, deadline=deadline,
                            check=check and not self._changed, t0=t0, closure=closure, start_window=start_window,
                            **options)
        if check and self._changed and sol.path:
            self._verify_mission(start, end, mandatory, mission, sol)
        if rows:
            sol.stats.extra.update(rows_computed=rows[0], rows_reused=rows[1], rows_repaired=self._repaired)
        self._repaired = 0
        return sol

    def replan(
        self,
        sol: Solution,
        at: int = 0,
        add: Iterable[Hashable] = (),
        remove: Iterable[Hashable] = (),
        solver: str = "auto",
        time_limit: float | None = None,
        **options: Any,
    ) -> Solution:
        """Plan the rest of a mission: the vehicle has driven ``sol.path[: at + 1]``.

        The new walk starts at ``sol.path[at]``, ends where ``sol`` ends and visits the
        mandatory nodes of ``sol`` not yet driven through, plus ``add``, minus
        ``remove``, on the graph as changed so far.

        A mission (``sol`` solved with constraints or an open end) carries on: the
        waypoints served up to ``at`` are done, the windows keep their absolute times,
        the clock at ``sol.path[at]`` is the schedule's (or ``start_time=`` when given:
        the vehicle's own clock), the budget shrinks by the cost driven, and any mission
        keyword given here replaces the mission's.

        Raises
        ------
        MustpassError
            ``sol`` has no walk, ``at`` is out of range, or a node of ``remove`` is not
            a waypoint still to visit; :class:`~mustpass.UnknownNodeError` for an
            unknown node of ``add``.
        """
        if sol.mission is not None:
            return self._replan_mission(sol, at, add, remove, solver, time_limit, options)
        todo = remaining_waypoints(sol, at)
        drop = node_list(remove)
        stray = [r for r in drop if r not in todo]
        if stray:
            raise MustpassError(f"cannot remove {', '.join(map(repr, stray))}: not a waypoint still to visit "
                                f"(still to visit: {', '.join(map(repr, todo)) or 'none'})")
        mandatory = [m for m in todo if m not in set(drop)] + node_list(add)
        return self.solve(sol.path[at], sol.path[-1], mandatory, solver, time_limit, **options)

    def _replan_mission(self, sol: Solution, at: int, add: Iterable[Hashable], remove: Iterable[Hashable],
                        solver: str, time_limit: float | None, options: dict[str, Any]) -> Solution:
        remaining_waypoints(sol, at)  # validates sol and at
        # the steps driven so far: the rest of the walk is replanned, so its costs are never read
        rest = rest_of_mission(sol, at, self.step_costs(sol.path[: at + 1]), options.pop("start_time", None))
        todo = rest.pop("mandatory")
        drop = node_list(remove)
        stray = [r for r in drop if r not in todo]
        if stray:
            raise MustpassError(f"cannot remove {', '.join(map(repr, stray))}: not a waypoint still to visit "
                                f"(still to visit: {', '.join(map(repr, todo)) or 'none'})")
        mandatory = [m for m in todo if m not in set(drop)] + node_list(add)
        rest.update({k: options.pop(k) for k in MISSION_KEYWORDS if k in options})
        return self.solve(sol.path[at], sol.mission.end, mandatory, solver, time_limit, _start_window=False,
                          **rest, **options)

    # ------------------------------------------------------------------ internals

    def _arcs(self, u: Hashable, v: Hashable) -> list[tuple[int, int, int]]:
        """``(position in the arc arrays, tail, head)`` of the arcs of edge ``(u, v)``."""
        a = self._base.node_index(u)
        b = self._base.node_index(v)
        out = []
        for x, y in ((a, b),) if self.directed else ((a, b), (b, a)):
            lo, hi = int(self._indptr[x]), int(self._indptr[x + 1])
            hit = np.flatnonzero(self._indices[lo:hi] == y)
            if hit.size == 0:
                arrow = "->" if self.directed else "--"
                raise GraphError(f"edge {u!r} {arrow} {v!r} is not in the graph")
            out.append((lo + int(hit[0]), x, y))
        return out

    def _note(self, u: Hashable, v: Hashable, *, blocked: bool) -> None:
        for e in ((u, v),) if self.directed else ((u, v), (v, u)):
            if blocked:
                self._blocked_edges.add(e)
            else:
                self._blocked_edges.discard(e)
        self._touch()

    def _touch(self) -> None:
        self._current = None
        self._changed = True

    def _change(self, arcs: list[tuple[int, int, int]]) -> None:
        """Bring the cached rows up to date after the weights of ``arcs`` changed.

        See the module's Notes for which rows a change affects. An affected row of
        the last solve is repaired in place; any other affected row is dropped.
        """
        if not arcs:
            return
        old = self._w_open[[pos for pos, _, _ in arcs]]
        for pos, _, _ in arcs:  # every arc first: a repair may read the reverse arc
            self._w_open[pos] = math.inf if self._blocked[pos] else self._w[pos]
        for (pos, a, b), was in zip(arcs, old):
            now = self._w_open[pos]
            for r, (dist, pred) in list(self._rows.items()):
                if now > was:
                    affected = pred[b] == a
                else:
                    affected = dist[a] + now < dist[b]
                if not affected:
                    continue
                if r not in self._hot:
                    del self._rows[r]
                    continue
                dearer, cheaper = _kernels()
                if now > was:
                    dearer(self._indptr, self._indices, self._w_open, self._rindptr, self._rindices, self._rpos,
                           dist, pred, b)
                else:
                    cheaper(self._indptr, self._indices, self._w_open, dist, pred, a, b, now)
                self._repaired += 1

    def _compiled(self) -> CompiledGraph:
        """The graph as changed so far, compiled (rebuilt after a change)."""
        if self._current is None:
            base = self._base
            open_ = ~self._blocked
            indptr = np.zeros(base.n + 1, dtype=np.int32)
            indptr[1:] = np.cumsum(np.bincount(self._tail[open_], minlength=base.n))
            csr = sp.csr_array((self._w[open_], self._indices[open_], indptr), shape=(base.n, base.n))
            self._current = CompiledGraph(base.nodes, base.index, base.directed, csr, base.weight, None)
        return self._current

    def _closure(self, cg: CompiledGraph, terminals: list[int]) -> tuple[Closure, int, int]:
        """The closure over ``terminals`` from cached rows, computing the missing ones."""
        t0 = time.perf_counter()
        sources = list(dict.fromkeys(terminals[:-1]))
        missing = [s for s in sources if s not in self._rows]
        if missing:
            full, pred = dijkstra(cg.csr, directed=True, indices=missing, return_predecessors=True)
            full, pred = np.atleast_2d(full), np.atleast_2d(pred)
            for i, s in enumerate(missing):
                self._rows[s] = (full[i].copy(), pred[i].copy())
        for s in sources:
            self._rows.move_to_end(s)
        while len(self._rows) > max(self.max_rows, len(sources)):
            self._rows.popitem(last=False)
        self._hot = set(sources)
        term = np.asarray(terminals, dtype=np.int64)
        source_row = {s: i for i, s in enumerate(sources)}
        full = np.stack([self._rows[s][0] for s in sources])
        pred = np.stack([self._rows[s][1] for s in sources])
        # The same matrix as Closure.build from these rows.
        T = term.size
        dist = np.full((T, T), math.inf)
        for i in range(T - 1):
            dist[i] = full[source_row[int(term[i])], term]
        end = int(term[-1])
        if end in source_row:
            dist[T - 1] = full[source_row[end], term]
        elif not cg.directed:
            dist[T - 1] = dist[:, T - 1]
        np.fill_diagonal(dist, 0.0)
        closure = Closure(term, dist, pred, source_row, time.perf_counter() - t0)
        return closure, len(missing), len(sources) - len(missing)

    def _refuse_blocked_steps(self, path: list[Hashable]) -> list[tuple[Hashable, Hashable]]:
        """The steps of ``path``; :class:`InvalidPathError` naming the first blocked one."""
        steps = list(zip(path, path[1:]))
        for a, b in steps:
            if (a, b) in self._blocked_edges:
                raise InvalidPathError(f"step {a!r} -> {b!r} of the walk is a blocked edge")
        return steps

    def _verify_mission(self, start: Hashable, end: Hashable | None, mandatory: list[Hashable], mission: Any,
                        sol: Solution) -> None:
        """Re-check a mission's walk and schedule with every constraint on the graph as changed.

        With edges only blocked (no weight set), that is the caller's graph with the blocked
        steps refused by name, as in :meth:`_verify`; with weights set, the schedule runs on the
        changed weights, so the walk is checked on :meth:`current_graph`.
        """
        kw = {k: v for k, v in mission.keywords().items() if k not in ("objective", "legs")}
        G = self.G.source if isinstance(self.G, CompiledGraph) else self.G
        if G is None or self._edge_weight:
            G = self.current_graph()
        else:
            self._refuse_blocked_steps(sol.path)
        verify(G, start, end, mandatory, sol.path, weight=self.weight, cost=sol.cost, schedule=sol.schedule, **kw)

    def _verify(self, start: Hashable, end: Hashable, mandatory: list[Hashable], sol: Solution) -> None:
        """Re-check ``sol`` on the caller's graph with the change log applied.

        Shares nothing with the arrays the solvers saw: :func:`mustpass.verify`
        checks the walk on the caller's graph, a blocked step is refused by name, and
        the cost is corrected by the weights :meth:`set_weight` changed.
        """
        G = self.G.source if isinstance(self.G, CompiledGraph) else self.G
        if G is None:  # compiled without a source graph: nothing independent to check against
            return
        steps = self._refuse_blocked_steps(sol.path)
        total = verify(G, start, end, mandatory, sol.path, weight=self.weight)
        for a, b in steps:
            w = self._edge_weight.get((a, b))
            if w is not None:
                parallel = G[a][b].values() if G.is_multigraph() else (G[a][b],)
                total += w - (1.0 if self.weight is None else min(float(d[self.weight]) for d in parallel))
        if not math.isclose(total, sol.cost or 0.0, rel_tol=1e-9, abs_tol=1e-9):
            raise InvalidPathError(f"the walk costs {total!r} on the changed graph, not the claimed {sol.cost!r}")


def _check_weight(w: Any, u: Hashable, v: Hashable) -> float:
    try:
        value = float(w)
    except (TypeError, ValueError):
        raise WeightError(f"weight of edge ({u!r}, {v!r}) must be a number, got {w!r}") from None
    if isinstance(w, bool) or math.isnan(value) or math.isinf(value) or value < 0:
        raise WeightError(f"weight of edge ({u!r}, {v!r}) must be finite and >= 0, got {w!r}")
    return value


# ---------------------------------------------------------------------- row repair
#
# Dynamic single-source shortest paths on one cached row (distances ``dist`` and the
# tree ``pred``), in place. Plain Python here, compiled with numba on first use
# (mustpass.planner is imported by ``import mustpass``, which must not load numba).
# ``w`` holds the arcs' current weights with ``inf`` for a blocked arc.

_NONE = -9999  # scipy's "no predecessor"


def _settle(indptr, indices, w, dist, pred, heap_d, heap_v, size):  # pragma: no cover - numba
    """Dijkstra from the entries already on the heap (lazy deletion); returns the
    number of nodes settled."""
    settled = 0
    while size > 0:
        d, x = heap_d[0], heap_v[0]
        size -= 1
        # pop: move the last entry to the root and sift it down
        ld, lv = heap_d[size], heap_v[size]
        i = 0
        while True:
            c = 2 * i + 1
            if c >= size:
                break
            if c + 1 < size and heap_d[c + 1] < heap_d[c]:
                c += 1
            if heap_d[c] >= ld:
                break
            heap_d[i], heap_v[i] = heap_d[c], heap_v[c]
            i = c
        heap_d[i], heap_v[i] = ld, lv
        if d > dist[x]:
            continue
        settled += 1
        for k in range(indptr[x], indptr[x + 1]):
            z = indices[k]
            nd = d + w[k]
            if nd < dist[z]:
                dist[z] = nd
                pred[z] = x
                size = _push(heap_d, heap_v, size, nd, z)
    return settled


def _push(heap_d, heap_v, size, d, v):  # pragma: no cover - numba
    i = size
    while i > 0:
        p = (i - 1) // 2
        if heap_d[p] <= d:
            break
        heap_d[i], heap_v[i] = heap_d[p], heap_v[p]
        i = p
    heap_d[i], heap_v[i] = d, v
    return size + 1


def _repair_dearer(indptr, indices, w, rindptr, rindices, rpos, dist, pred, v):  # pragma: no cover - numba
    """The tree arc into ``v`` got dearer: recompute the subtree under ``v``.

    Nodes outside the subtree keep their tree paths, which do not use the arc, and
    no distance can fall; the subtree is reset and settled again from the arcs that
    enter it from outside. Returns the subtree size.
    """
    n = dist.size
    state = np.zeros(n, dtype=np.int8)  # 0 unknown, 1 under v, 2 not under v
    state[v] = 1
    for x in range(n):
        y = x
        while state[y] == 0:
            p = pred[y]
            if p < 0:
                state[y] = 2
                break
            y = p
        s = state[y]
        y = x
        while state[y] == 0:
            state[y] = s
            y = pred[y]
    heap_d = np.empty(indices.size + n + 1, dtype=np.float64)
    heap_v = np.empty(indices.size + n + 1, dtype=np.int64)
    size = 0
    count = 0
    for x in range(n):
        if state[x] == 1:
            dist[x] = np.inf
            pred[x] = _NONE
            count += 1
    for x in range(n):
        if state[x] != 1:
            continue
        for k in range(rindptr[x], rindptr[x + 1]):
            y = rindices[k]
            if state[y] == 2:
                c = dist[y] + w[rpos[k]]
                if c < dist[x]:
                    dist[x] = c
                    pred[x] = y
        if dist[x] < np.inf:
            size = _push(heap_d, heap_v, size, dist[x], x)
    _settle(indptr, indices, w, dist, pred, heap_d, heap_v, size)
    return count


def _repair_cheaper(indptr, indices, w, dist, pred, u, v, wuv):  # pragma: no cover - numba
    """Arc ``u -> v`` got cheaper (weight ``wuv``) and shortens ``v``: settle from ``v``
    the nodes that get closer. Returns how many did."""
    heap_d = np.empty(indices.size + 2, dtype=np.float64)
    heap_v = np.empty(indices.size + 2, dtype=np.int64)
    dist[v] = dist[u] + wuv
    pred[v] = u
    size = _push(heap_d, heap_v, 0, dist[v], v)
    return _settle(indptr, indices, w, dist, pred, heap_d, heap_v, size)


@functools.cache
def _kernels():
    """The repair kernels, compiled with numba (cached on disk) on first use."""
    import numba

    g = globals()
    for name in ("_push", "_settle", "_repair_dearer", "_repair_cheaper"):
        g[name] = numba.njit(cache=True)(g[name])
    return g["_repair_dearer"], g["_repair_cheaper"]
