"""``ilp``: branch and cut over the metric closure with HiGHS.

Notes
-----
Circuit nodes are the terminals ``0 = s, 1..k, k+1 = d`` (``T = k + 2``); a
Hamiltonian path ``s -> d`` is a Hamiltonian circuit through a fixed link
``d -> s``. Two formulations:

* Directed graphs (asymmetric closure): a binary ``x_ij`` per usable arc (finite
  distance, not into ``s``, not out of ``d``, not ``s -> d`` since ``k >= 1``).
  The fixed arc ``d -> s`` is implicit: out-degree 1 for every terminal but
  ``d``, in-degree 1 for every terminal but ``s``. Only sets ``S`` of mandatory
  terminals need subtour elimination (by flow conservation a set holding ``s``
  or ``d`` but not both is always entered); the cut ``x(delta-(S)) >= 1`` and
  the clique form ``x(E(S)) <= |S| - 1`` are equivalent under the degree rows,
  and the one with fewer non-zeros is added.
* Undirected graphs (symmetric closure): one binary per unordered pair, degree
  2 everywhere, the edge ``{s, d}`` fixed to 1 at cost 0 (distinct circuit nodes
  even when ``s`` and ``d`` are the same graph node). Subtour cuts
  ``x(delta(S)) >= 2``, or ``x(E(S)) <= |S| - 1`` on ``S`` or its complement,
  whichever is sparsest.

``T = 3`` (one mandatory node) has a single order and is answered directly.

Subtour cuts are added lazily. At the root, LP relaxations are separated exactly
(support components, then Stoer–Wagner minimum cuts — every phase cut below 2 is
added — for the symmetric model, or a max-flow ``s -> t`` per terminal with
``scipy.sparse.csgraph.maximum_flow`` for the directed one) until no cut is
violated or the bound stalls for 20 rounds. The last root LP gives a greedy tour
(arcs by decreasing LP value) and reduced costs: before each MIP a column whose
reduced cost lifts the root bound above the incumbent is fixed (it is 0 in every
better tour; a MIP made infeasible by this proves the incumbent optimal). Then
a loop of MIP solves: HiGHS 1.16's Python interface cannot add lazy rows from a
callback (``kCallbackMipDefineLazyConstraints`` exists but
``HighsCallbackInput`` carries no cut fields), so each MIP is solved to
optimality over the current cuts, the subtours of its optimum *and* of every
integer solution HiGHS met on the way (``cbMipSolution``) are cut off, and the
MIP is solved again. Subtour solutions are patched into tours (cheapest splice
of each cycle into the ``s -> d`` path, then 2-opt/or-opt) to improve the
incumbent, whose first value is
:func:`~mustpass.search.heuristics.heuristic_order`. The deadline reaches HiGHS
as ``time_limit`` and through ``cbMipInterrupt``.

Measurements (seconds to prove optimality, median of 5 instances
``random_instance(random_geometric(1000, seed=1), k, seed=1..5)``, 2 shared
cores; "directed" is ``directed=True, one_way=0.5``):

===  ==========  ========  ========================  ======================
k    undirected  directed  undirected, no root cuts  directed, no root cuts
===  ==========  ========  ========================  ======================
10   0.003       0.004
20   0.007       0.012     0.11                      0.07
30   0.007       0.020
40   0.036       0.038     0.23                      0.23
60   0.060       0.082     1.2                       0.67
100  0.16        0.27      7.1                       5.3
150  0.35        1.5
200  12          3.1
===  ==========  ========  ========================  ======================

So fractional separation at the root pays: 6x at k = 40, 8-20x at k = 60,
20-44x at k = 100 (``root_cuts=False`` still solves one LP, for the fixing and
the greedy tour). The tail is heavy on undirected graphs: one instance of five
took over 60 s at k = 150 and at k = 200 (several MIP rounds of 2-20 s each,
closing a 1.7 % gap between the subtour bound and the optimum). Reduced-cost
fixing gains about 2x on undirected k = 60-100 and 15 % on directed; cutting the subtours of intermediate solutions is neutral at
k <= 100 and kept. Tried and dropped: a MIP start (``setSolution``) — with
presolve on, HiGHS 1.16 can then declare a wrong optimum when presolve removes
fixed columns (the start's objective is compared in the reduced space without
the offset; seen on a 7-terminal instance), and with presolve off it gains
nothing; interrupting a MIP at its first subtour solution to restart (each MIP
costs >= 1 s of root work at k = 150, so restarts lose); 2-matching (blossom) cuts
at the root (bound 16119.5 -> 16178 of 16397 at k = 150, no faster); the
directed model on undirected graphs (slower, still exact: ``formulation=``).

Tolerances: an arc is "in" an integer solution when ``x > 0.5``; HiGHS runs with
``mip_rel_gap = 0`` and its default ``mip_abs_gap = 1e-6``, so optimality is
exact for integral costs and up to ``1e-6`` for float costs. A tour is declared
optimal when its closure cost is within ``1e-6 + 1e-9 |cost|`` of the best
bound. ``lower_bound`` is the largest bound proved by any relaxation (root LP,
or a MIP's dual bound, which with fixed columns bounds every tour better than
the incumbent), capped at the incumbent's cost; the reported cost is
``inst.closure.order_cost(order)``.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numba
import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import breadth_first_order, connected_components, maximum_flow

from mustpass.errors import SolverError
from mustpass.problem import Instance
from mustpass.search.heuristics import heuristic_order, improve_order
from mustpass.solvers.registry import SolverSpec, register
from mustpass.solvers.result import SolverResult, Status

__all__ = ["solve_ilp"]

_ON = 0.5  # integrality threshold for a binary
_SUPPORT = 1e-6  # LP values below this are treated as 0 in separation
_VIOLATION = 1e-3  # a fractional cut must be violated by this much to be added
_FLOW_SCALE = 1 << 20  # integer capacities for scipy's max-flow


# ---- separation ------------------------------------------------------------------


@numba.njit(cache=True)
def _stoer_wagner_cuts(W: np.ndarray, thresh: float) -> np.ndarray:
    """Phase cuts of Stoer–Wagner on dense symmetric ``W`` with value below ``thresh``.

    Returns a ``(m, n)`` boolean array, one shore per row (the global minimum cut
    is among them whenever it is below ``thresh``).
    """
    n = W.shape[0]
    W = W.copy()
    group = np.arange(n)
    alive = np.ones(n, dtype=np.bool_)
    out = np.zeros((n, n), dtype=np.bool_)
    m = 0
    key = np.zeros(n)
    inA = np.zeros(n, dtype=np.bool_)
    for phase in range(n - 1):
        start = -1
        for v in range(n):
            if alive[v]:
                start = v
                break
        inA[:] = False
        inA[start] = True
        cnt = 0
        for v in range(n):
            if alive[v]:
                cnt += 1
            key[v] = W[start, v]
        prev = start
        last = start
        cut = 0.0
        for step in range(1, cnt):
            sel = -1
            best = -1.0
            for v in range(n):
                if alive[v] and not inA[v] and key[v] > best:
                    best = key[v]
                    sel = v
            inA[sel] = True
            prev = last
            last = sel
            cut = key[sel]
            for v in range(n):
                if alive[v] and not inA[v]:
                    key[v] += W[sel, v]
        if cut < thresh:
            for v in range(n):
                out[m, v] = group[v] == last
            m += 1
        for v in range(n):
            W[prev, v] += W[last, v]
            W[v, prev] += W[v, last]
        W[prev, prev] = 0.0
        alive[last] = False
        for v in range(n):
            if group[v] == last:
                group[v] = prev
    return out[:m]


def _components(T: int, tails: np.ndarray, heads: np.ndarray) -> list[np.ndarray]:
    """Node sets of the weak components of the graph on ``T`` nodes with these arcs."""
    g = csr_matrix((np.ones(tails.size), (tails, heads)), shape=(T, T))
    n, lab = connected_components(g, directed=False)
    return [np.flatnonzero(lab == c) for c in range(n)]


_banner_done = False


def _new_highs() -> Any:
    """A ``highspy.Highs``; the first one in the process is created with file
    descriptor 1 pointed at ``/dev/null`` so that HiGHS's start-up banner (printed
    by the C++ library, whatever ``output_flag`` says) cannot corrupt the CLI's
    ``--json`` output."""
    global _banner_done
    import highspy

    if _banner_done:
        return highspy.Highs()
    import os
    import sys

    sys.stdout.flush()
    try:
        saved = os.dup(1)
    except OSError:
        _banner_done = True
        return highspy.Highs()
    try:
        null = os.open(os.devnull, os.O_WRONLY)
        os.dup2(null, 1)
        os.close(null)
        h = highspy.Highs()
    finally:
        os.dup2(saved, 1)
        os.close(saved)
        _banner_done = True
    return h


class _Model:
    """The HiGHS model, its columns and the cuts added so far."""

    def __init__(self, D: np.ndarray, symmetric: bool, log: bool) -> None:
        import highspy

        T = D.shape[0]
        self.T = T
        self.D = D
        self.symmetric = symmetric
        ii, jj = np.meshgrid(np.arange(T), np.arange(T), indexing="ij")
        fin = np.isfinite(D)
        if symmetric:
            use = (ii < jj) & fin
            use[0, T - 1] = True
        else:
            use = (ii != jj) & fin
            use[:, 0] = False
            use[T - 1, :] = False
            use[0, T - 1] = False
        self.tails = ii[use].astype(np.int64)
        self.heads = jj[use].astype(np.int64)
        n = self.tails.size
        self.n = n
        cost = D[self.tails, self.heads].astype(np.float64)
        lo = np.zeros(n)
        hi = np.ones(n)
        self.index = np.full((T, T), -1, dtype=np.int64)
        self.index[self.tails, self.heads] = np.arange(n)
        if symmetric:
            self.index[self.heads, self.tails] = np.arange(n)
            f = self.index[0, T - 1]
            cost[f] = 0.0
            lo[f] = 1.0
        self.cost = cost
        h = _new_highs()
        h.setOptionValue("output_flag", bool(log))
        h.setOptionValue("mip_rel_gap", 0.0)
        h.addCols(n, cost, lo, hi, 0, np.zeros(0, np.int32), np.zeros(0, np.int32), np.zeros(0))
        rows: list[tuple[np.ndarray, float, float]] = []
        if symmetric:
            for v in range(T):
                rows.append((np.flatnonzero((self.tails == v) | (self.heads == v)), 2.0, 2.0))
        else:
            for v in range(T - 1):
                rows.append((np.flatnonzero(self.tails == v), 1.0, 1.0))
            for v in range(1, T):
                rows.append((np.flatnonzero(self.heads == v), 1.0, 1.0))
        for cols, _, _ in rows:
            if cols.size == 0:  # a terminal with no usable arc: no circuit exists
                self.empty_degree = True
                break
        else:
            self.empty_degree = False
        self._add(rows, h)
        self.h = h
        self.cuts = 0
        self.seen: set[bytes] = set()
        self.inf = highspy.kHighsInf

    @staticmethod
    def _add(rows: list[tuple[np.ndarray, float, float]], h: Any) -> None:
        if not rows:
            return
        starts = np.zeros(len(rows), dtype=np.int32)
        pos = 0
        for r, (cols, _, _) in enumerate(rows):
            starts[r] = pos
            pos += cols.size
        idx = np.concatenate([c for c, _, _ in rows]).astype(np.int32)
        lo = np.array([a for _, a, _ in rows], dtype=np.float64)
        hi = np.array([b for _, _, b in rows], dtype=np.float64)
        h.addRows(len(rows), lo, hi, idx.size, starts, idx, np.ones(idx.size))

    def add_cuts(self, sets: list[np.ndarray]) -> int:
        """Subtour cuts for the node sets ``sets`` (boolean masks); returns how many."""
        rows = []
        seen = self.seen
        for S in sets:
            S = np.asarray(S, dtype=bool)
            if S[0]:  # normalise to the shore without s
                S = ~S
            key = S.tobytes()
            if key in seen or S.sum() < 2 or S.all():
                continue
            seen.add(key)
            rows.append(self._cut_row(S))
        self._add(rows, self.h)
        self.cuts += len(rows)
        return len(rows)

    def _cut_row(self, S: np.ndarray) -> tuple[np.ndarray, float, float]:
        """The sparsest of the equivalent forms of the subtour cut for ``S``.

        An empty form is never chosen: it would drop a cut that proves infeasibility.
        """
        ins_t, ins_h = S[self.tails], S[self.heads]
        size = int(S.sum())
        forms: list[tuple[np.ndarray, float, float]] = [(np.flatnonzero(ins_t & ins_h), -self.inf, size - 1.0)]
        if self.symmetric:
            forms.append((np.flatnonzero(~ins_t & ~ins_h), -self.inf, self.T - size - 1.0))
            forms.append((np.flatnonzero(ins_t != ins_h), 2.0, self.inf))
        else:
            forms.append((np.flatnonzero(~ins_t & ins_h), 1.0, self.inf))
        nonempty = [f for f in forms if f[0].size] or forms[-1:]
        return min(nonempty, key=lambda f: f[0].size)

    # -- separation --

    def separate_fractional(self, x: np.ndarray) -> list[np.ndarray]:
        """Violated subtour cuts of an LP solution (exact separation)."""
        T = self.T
        on = x > _SUPPORT
        comps = _components(T, self.tails[on], self.heads[on])
        if len(comps) > 1:
            out = []
            for c in comps:
                S = np.zeros(T, dtype=bool)
                S[c] = True
                out.append(S)
            return out
        if self.symmetric:
            W = np.zeros((T, T))
            W[self.tails, self.heads] = x
            W[self.heads, self.tails] = x
            return list(_stoer_wagner_cuts(W, 2.0 - _VIOLATION))
        cap = np.zeros((T, T), dtype=np.int64)
        cap[self.tails[on], self.heads[on]] = np.round(x[on] * _FLOW_SCALE).astype(np.int64)
        g = csr_matrix(cap.astype(np.int32))
        need = (1.0 - _VIOLATION) * _FLOW_SCALE
        covered = np.zeros(T, dtype=bool)
        out = []
        for t in range(1, T - 1):
            if covered[t]:
                continue
            res = maximum_flow(g, 0, t)
            if res.flow_value >= need:
                continue
            R = cap - res.flow.toarray()
            reach = breadth_first_order(csr_matrix(R > 0), 0, directed=True, return_predecessors=False)
            S = np.ones(T, dtype=bool)
            S[reach] = False
            if S[T - 1]:  # cannot happen under the degree rows; be safe
                continue
            covered |= S
            out.append(S)
        return out

    def decompose(self, x: np.ndarray) -> tuple[list[int], list[list[int]]] | None:
        """``s -> d`` path and the cycles of an integer solution; ``None`` if malformed."""
        T = self.T
        adj: list[list[int]] = [[] for _ in range(T)]
        for c in np.flatnonzero(x > _ON):
            a, b = int(self.tails[c]), int(self.heads[c])
            adj[a].append(b)
            if self.symmetric:
                adj[b].append(a)
        if self.symmetric:
            if any(len(n) != 2 for n in adj):
                return None
            adj[0].remove(T - 1)
            adj[T - 1].remove(0)
        elif any(len(adj[v]) != 1 for v in range(T - 1)) or adj[T - 1]:
            return None
        seen = np.zeros(T, dtype=bool)

        def follow(v: int, stop: int) -> list[int] | None:
            out = [v]
            seen[v] = True
            prev = -1
            while True:
                nxt = [b for b in adj[out[-1]] if b != prev] if self.symmetric else adj[out[-1]]
                if not nxt:
                    return None
                b = nxt[0]
                if b == stop:
                    return out if stop == v else out + [b]
                if seen[b]:
                    return None
                prev = out[-1]
                out.append(b)
                seen[b] = True

        path = follow(0, T - 1)
        if path is None:
            return None
        seen[T - 1] = True
        cycles = []
        for v in range(T):
            if not seen[v]:
                cyc = follow(v, v)
                if cyc is None or len(cyc) < 2:
                    return None
                cycles.append(cyc)
        return path, cycles


def _greedy_from_lp(model: _Model, x: np.ndarray) -> list[int] | None:
    """A tour built greedily from an LP solution: arcs by decreasing LP value, then
    by cost, kept when they extend a set of disjoint paths towards one ``s -> d``
    path (the greedy-edge heuristic steered by the LP); then local search."""
    T = model.T
    tails, heads = model.tails, model.heads
    keep = np.ones(model.n, dtype=bool)
    if model.symmetric:
        keep[model.index[0, T - 1]] = False
    cand = np.flatnonzero(keep)
    cand = cand[np.lexsort((model.cost[cand], -np.round(x[cand], 6)))]
    parent = list(range(T))

    def find(v: int) -> int:
        while parent[v] != v:
            parent[v] = parent[parent[v]]
            v = parent[v]
        return v

    cap_out = np.ones(T, dtype=np.int64)
    cap_in = np.ones(T, dtype=np.int64)
    if model.symmetric:  # one degree budget per node: 2 inside, 1 at the ends
        cap_out[:] = 2
        cap_out[0] = cap_out[T - 1] = 1
    cap_out[T - 1] = 0 if not model.symmetric else cap_out[T - 1]
    cap_in[0] = 0
    comps = T
    chosen: list[tuple[int, int]] = []
    for c in cand:
        a, b = int(tails[c]), int(heads[c])
        if model.symmetric:
            if cap_out[a] == 0 or cap_out[b] == 0:
                continue
        elif cap_out[a] == 0 or cap_in[b] == 0:
            continue
        ra, rb = find(a), find(b)
        if ra == rb:
            continue
        ends = {find(0), find(T - 1)}
        if comps > 2 and ra in ends and rb in ends:
            continue  # would close the s -> d path before it holds every terminal
        parent[ra] = rb
        comps -= 1
        if model.symmetric:
            cap_out[a] -= 1
            cap_out[b] -= 1
        else:
            cap_out[a] -= 1
            cap_in[b] -= 1
        chosen.append((a, b))
        if comps == 1:
            break
    if comps != 1:
        return None
    adj: list[list[int]] = [[] for _ in range(T)]
    for a, b in chosen:
        adj[a].append(b)
        if model.symmetric:
            adj[b].append(a)
    order = [0]
    prev = -1
    while order[-1] != T - 1:
        nxt = [v for v in adj[order[-1]] if v != prev]
        if not nxt:
            return None
        prev = order[-1]
        order.append(nxt[0])
    if len(order) != T:
        return None
    return improve_order(model.D, order)


def _patch(D: np.ndarray, path: list[int], cycles: list[list[int]], symmetric: bool) -> list[int]:
    """Splice each cycle into the path where it costs least, then local search.

    Breaking cycle arc ``c[r-1] -> c[r]`` and inserting the segment
    ``c[r] .. c[r-1]`` between path neighbours ``a -> b`` changes the cost by
    ``D[a, c[r]] + D[c[r-1], b] - D[a, b] - D[c[r-1], c[r]]`` (reversed segment
    too on symmetric closures); all ``(r, position)`` pairs are scored at once.
    """
    Df = np.where(np.isfinite(D), D, 1e300)
    order = list(path)
    for cyc in sorted(cycles, key=len, reverse=True):
        c = np.asarray(cyc, dtype=np.int64)
        prev = np.roll(c, 1)  # prev[r] = c[r-1]
        o = np.asarray(order, dtype=np.int64)
        a, b = o[:-1], o[1:]
        base = Df[a, b][None, :] + Df[prev, c][:, None]
        fwd = Df[a[None, :], c[:, None]] + Df[prev[:, None], b[None, :]] - base
        r, p = np.unravel_index(int(np.argmin(fwd)), fwd.shape)
        best, rev = fwd[r, p], False
        if symmetric:
            bwd = Df[a[None, :], prev[:, None]] + Df[c[:, None], b[None, :]] - base
            r2, p2 = np.unravel_index(int(np.argmin(bwd)), bwd.shape)
            if bwd[r2, p2] < best:
                r, p, rev = r2, p2, True
        seg = cyc[r:] + cyc[:r]
        if rev:
            seg = seg[::-1]
        order = order[: p + 1] + seg + order[p + 1 :]
    return improve_order(D, order)


# ---- the solver ------------------------------------------------------------------


def solve_ilp(
    inst: Instance,
    *,
    deadline: float | None = None,
    root_cuts: bool = True,
    max_root_rounds: int = 500,
    max_rounds: int | None = None,
    solution_cuts: bool = True,
    reduced_cost_fixing: bool = True,
    formulation: str = "auto",
    highs_options: dict[str, Any] | None = None,
    log: bool = False,
    log_rounds: bool = False,
    **_: Any,
) -> SolverResult:
    """Branch and cut with HiGHS over the closure of ``inst``.

    Parameters
    ----------
    root_cuts:
        Separate subtour cuts from fractional LP solutions at the root (exact,
        min-cut based) before the MIP rounds.
    max_root_rounds:
        At most this many LP re-solves at the root.
    reduced_cost_fixing:
        Fix columns by their root LP reduced costs against the incumbent.
    max_rounds:
        Stop after this many MIP solves (``None``: until proved), returning the
        best tour and the bound reached.
    solution_cuts:
        Also cut the subtours of every integer solution HiGHS finds during a MIP
        solve (not only of its optimum).
    formulation:
        ``"auto"`` (symmetric model on undirected graphs, directed otherwise),
        ``"symmetric"`` or ``"directed"`` (exact on either kind of graph).
    highs_options:
        Extra HiGHS options, set before the first solve.
    log:
        HiGHS output.
    log_rounds:
        Record ``(time, status, bound, nodes, solutions)`` of each MIP solve in
        ``extra["round_log"]``.
    """
    import highspy

    t0 = time.perf_counter()
    closure = inst.closure
    D = closure.dist
    T = D.shape[0]
    if formulation not in ("auto", "symmetric", "directed"):
        raise SolverError(f"ilp: formulation must be 'auto', 'symmetric' or 'directed', got {formulation!r}")
    symmetric = formulation == "symmetric" or (formulation == "auto" and not inst.graph.directed)
    if symmetric and inst.graph.directed:
        raise SolverError("ilp: the symmetric formulation needs an undirected graph")
    if T <= 3:
        order = list(range(T))
        c = closure.order_cost(order)
        if not math.isfinite(c):
            return SolverResult(Status.INFEASIBLE, lower_bound=math.inf,
                                message="no order of the mandatory nodes can be walked")
        return SolverResult(Status.OPTIMAL, order=order, cost=c, lower_bound=c, extra={"rounds": 0})

    def left() -> float:
        return math.inf if deadline is None else deadline - time.perf_counter()

    best_order: list[int] | None = None
    best_cost = math.inf
    incumbents: list[tuple[float, float]] = []

    def offer(order: list[int]) -> None:
        nonlocal best_order, best_cost
        if len(order) != T or order[0] != 0 or order[-1] != T - 1 or len(set(order)) != T:
            return  # not a permutation of the terminals: never hand it out
        c = closure.order_cost(order)
        if c < best_cost - 1e-12 * max(1.0, abs(c)):
            best_order, best_cost = list(order), c
            incumbents.append((time.perf_counter() - t0, c))

    offer(heuristic_order(D))
    model = _Model(D, symmetric, log)
    h = model.h
    for key, val in (highs_options or {}).items():
        h.setOptionValue(key, val)
    Hs = highspy.HighsModelStatus
    lower = -math.inf
    extra: dict[str, Any] = {"rounds": 0, "root_rounds": 0, "cuts": 0,
                             "lp_iterations": 0, "mip_nodes": 0, "model": "symmetric" if symmetric else "directed",
                             "columns": model.n}

    def tol(c: float) -> float:
        return 1e-6 + 1e-9 * abs(c)

    def interrupt(e: Any) -> None:
        # Set the flag either way: HiGHS keeps it from an earlier run otherwise.
        e.interrupt(deadline is not None and time.perf_counter() > deadline)

    h.cbMipInterrupt.subscribe(interrupt)
    found: list[np.ndarray] = []

    def on_solution(e: Any) -> None:
        if len(found) < 200:
            found.append(np.array(e.data_out.mip_solution, dtype=np.float64))

    if solution_cuts:
        h.cbMipSolution.subscribe(on_solution)

    def result(status: Status, message: str) -> SolverResult:
        extra["cuts"] = model.cuts
        extra.setdefault("root_cuts", model.cuts)
        extra["time_s"] = time.perf_counter() - t0
        if status is Status.INFEASIBLE:
            return SolverResult(status, lower_bound=math.inf, nodes=extra["mip_nodes"], extra=extra,
                                incumbents=incumbents, message=message)
        lb = best_cost if status is Status.OPTIMAL else (lower if math.isfinite(lower) else None)
        if lb is not None and best_order is not None:
            lb = min(lb, best_cost)
        if best_order is not None and math.isfinite(best_cost):
            extra["mip_gap"] = 0.0 if status is Status.OPTIMAL else (
                None if lb is None else (best_cost - lb) / max(abs(best_cost), 1e-12))
            return SolverResult(status, order=best_order, cost=best_cost, lower_bound=lb,
                                nodes=extra["mip_nodes"], extra=extra, incumbents=incumbents, message=message)
        return SolverResult(Status.UNKNOWN, lower_bound=lb, nodes=extra["mip_nodes"], extra=extra,
                            incumbents=incumbents, message=message)

    root_L, root_rc = -math.inf, None
    root_x: np.ndarray | None = None
    greedy_done = [False]

    def try_greedy() -> None:
        """Offer the LP-guided greedy tour once, from the last root LP solution."""
        if not greedy_done[0] and root_x is not None:
            greedy_done[0] = True
            g = _greedy_from_lp(model, root_x)
            if g is not None:
                offer(g)

    def timed_out() -> SolverResult:
        try_greedy()
        return result(Status.FEASIBLE if best_order is not None else Status.UNKNOWN, "time limit reached")

    if model.empty_degree:
        return result(Status.INFEASIBLE, "no order of the mandatory nodes can be walked (a terminal has no usable arc)")

    def set_time() -> bool:
        rem = left()
        if rem <= 0:
            return False
        h.setOptionValue("time_limit", float(rem) if math.isfinite(rem) else model.inf)
        return True

    # -- root: LP relaxation with exact fractional separation --
    stall = 0
    for _ in range(max_root_rounds if root_cuts else 1):
        if not set_time():
            return timed_out()
        h.run()
        st = h.getModelStatus()
        extra["root_rounds"] += 1
        extra["lp_iterations"] += int(h.getInfo().simplex_iteration_count)
        if st in (Hs.kInfeasible, Hs.kUnboundedOrInfeasible):
            return result(Status.INFEASIBLE, "the LP relaxation is infeasible: no order of the mandatory nodes can be walked")
        if st != Hs.kOptimal:
            if left() <= 0:
                return timed_out()
            break
        val = float(h.getInfo().objective_function_value)
        stall = stall + 1 if val <= lower + 1e-9 * max(1.0, abs(val)) else 0
        lower = max(lower, val)
        sol_lp = h.getSolution()
        root_x = np.asarray(sol_lp.col_value, dtype=np.float64)
        if sol_lp.dual_valid:
            root_L, root_rc = val, np.asarray(sol_lp.col_dual, dtype=np.float64)
        if best_order is not None and best_cost <= lower + tol(best_cost):
            extra["root_bound"] = lower
            return result(Status.OPTIMAL, "")
        if not root_cuts or stall >= 20:
            break
        sets = model.separate_fractional(root_x)
        if not sets or model.add_cuts(sets) == 0:
            break
    extra["root_bound"] = lower
    extra["root_cuts"] = model.cuts
    try_greedy()
    fixed = np.zeros(model.n, dtype=bool)
    extra["fixed_columns"] = 0

    def fix_columns() -> None:
        """Reduced-cost fixing against the incumbent: a column whose reduced cost
        lifts the root LP bound above the incumbent cost is 0 in every better tour
        (and one at its upper bound whose removal would do so is 1)."""
        if root_rc is None or not reduced_cost_fixing or not math.isfinite(best_cost):
            return
        slack = best_cost + tol(best_cost) - root_L
        to0 = ~fixed & (root_rc > slack)
        to1 = ~fixed & (-root_rc > slack)
        if model.symmetric:
            to0[model.index[0, T - 1]] = to1[model.index[0, T - 1]] = False
        for mask, v in ((to0, 0.0), (to1, 1.0)):
            idx = np.flatnonzero(mask).astype(np.int32)
            if idx.size:
                h.changeColsBounds(idx.size, idx, np.full(idx.size, v), np.full(idx.size, v))
                fixed[idx] = True
        extra["fixed_columns"] = int(fixed.sum())

    # -- MIP rounds with lazily added subtour cuts --
    h.changeColsIntegrality(model.n, np.arange(model.n, dtype=np.int32), np.ones(model.n, dtype=np.uint8))
    while True:
        if not set_time():
            return timed_out()
        fix_columns()
        found.clear()
        h.run()
        extra["rounds"] += 1
        info = h.getInfo()
        extra["mip_nodes"] += int(info.mip_node_count)
        extra["lp_iterations"] += int(info.simplex_iteration_count)
        st = h.getModelStatus()
        bound = float(info.mip_dual_bound)
        if math.isfinite(bound) and st in (Hs.kOptimal, Hs.kTimeLimit, Hs.kInterrupt):
            lower = max(lower, bound)
        if st == Hs.kInfeasible:
            if best_order is not None and fixed.any():  # no tour beats the incumbent
                lower = max(lower, best_cost)
                return result(Status.OPTIMAL, "")
            if best_order is None:
                return result(Status.INFEASIBLE, "HiGHS proved that no order of the mandatory nodes can be walked")
            return result(Status.FEASIBLE, "HiGHS reported infeasible with a tour in hand (numerical trouble)")
        sols = list(found)
        if log_rounds:
            extra.setdefault("round_log", []).append(
                (round(time.perf_counter() - t0, 3), h.modelStatusToString(st), bound, int(info.mip_node_count), len(sols)))
        if st == Hs.kOptimal:
            x_opt = np.asarray(h.getSolution().col_value)
            sols.append(x_opt)
            lower = max(lower, float(info.objective_function_value) - 1e-6 if not math.isfinite(bound) else bound)
        elif st not in (Hs.kTimeLimit, Hs.kInterrupt):
            return result(Status.FEASIBLE if best_order is not None else Status.UNKNOWN,
                          f"HiGHS stopped: {h.modelStatusToString(st)}")
        cut_sets = []
        final_is_tour = False
        for k_, x in enumerate(sols):
            dec = model.decompose(x)
            if dec is None:
                continue
            path, cycles = dec
            if not cycles:
                offer(path)
                if k_ == len(sols) - 1 and st == Hs.kOptimal:
                    final_is_tour = True
                continue
            for cyc in cycles:
                S = np.zeros(T, dtype=bool)
                S[cyc] = True
                cut_sets.append(S)
            offer(_patch(D, path, cycles, symmetric))
        if st != Hs.kOptimal:
            model.add_cuts(cut_sets)
            return timed_out()
        if final_is_tour or (best_order is not None and best_cost <= lower + tol(best_cost)):
            return result(Status.OPTIMAL, "")
        if model.add_cuts(cut_sets) == 0:
            # An optimum that is neither a tour nor cut off: should not happen.
            return result(Status.FEASIBLE if best_order is not None else Status.UNKNOWN,
                          "HiGHS returned a solution that could not be separated")
        if max_rounds is not None and extra["rounds"] >= max_rounds:
            return result(Status.FEASIBLE if best_order is not None else Status.UNKNOWN,
                          f"round limit reached after {extra['rounds']} MIP solves")


def _estimate(inst: Instance) -> float:
    # Median seconds to prove optimality on 1000-node random geometric graphs (5
    # instances per k, 2 shared cores; see the module notes): undirected /
    # directed 0.003/0.004 s at k=10, 0.04/0.04 at k=40, 0.06/0.08 at k=60,
    # 0.16/0.27 at k=100, 0.35/1.5 at k=150, 12/3 at k=200 (heavy tail: 1 of 5
    # undirected instances at k=150 and k=200 took over 60 s).
    k = inst.k
    return 2e-3 + 2e-5 * k * k + 1e-3 * math.exp(k / 22.0)


register(
    SolverSpec(
        name="ilp",
        run=solve_ilp,
        exact=True,
        anytime=True,
        max_k=None,
        estimate=_estimate,
        description="HiGHS branch and cut over the closure (lazy subtour cuts, min-cut separation at the root); exact and anytime",
        options=("root_cuts", "max_root_rounds", "max_rounds", "solution_cuts", "reduced_cost_fixing",
                 "formulation", "highs_options", "log", "log_rounds"),
    )
)
