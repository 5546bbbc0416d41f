"""Separation for :mod:`mustpass.solvers.ilp`: subtour cuts and tours from LP and MIP solutions.

* :func:`separate_fractional`: violated subtour cuts of an LP solution, exactly
  (support components, then Stoer–Wagner minimum cuts on the symmetric model or
  one max-flow ``s -> t`` per terminal on the directed one);
* :func:`separate_precedence`: violated precedence cuts of an LP solution, exactly
  (one max-flow per precedence);
* :func:`violated_prefixes`: precedence cuts of an integer solution;
* :func:`decompose`: the ``s -> d`` path and the subtours of an integer solution;
* :func:`patch_cycles`: a tour from such a path and its subtours;
* :func:`greedy_from_lp`: a tour built greedily from an LP solution.
"""

from __future__ import annotations

import numba
import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import breadth_first_order, connected_components, maximum_flow

from mustpass.search.heuristics import improve_order
from mustpass.solvers.ilp.model import Model
from mustpass._kernels import load_kernels

__all__ = ["stoer_wagner_cuts", "components", "separate_fractional", "separate_precedence", "violated_prefixes",
           "decompose", "patch_cycles", "greedy_from_lp"]

_ON = 0.5  # integrality threshold for a binary
_SUPPORT = 1e-6  # LP values below this are treated as 0 in separation
_VIOLATION = 1e-3  # a fractional cut must be violated by this much to be added
_FLOW_SCALE = 1 << 20  # integer capacities for scipy's max-flow
_FLOW_UNBOUNDED = 1 << 30  # an arc no minimum cut may cross (a flow never exceeds a few T * _FLOW_SCALE)


@numba.njit(cache=True)
def stoer_wagner_cuts(W: np.ndarray, thresh: float) -> np.ndarray:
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


def components(T: int, tails: np.ndarray, heads: np.ndarray) -> list[np.ndarray]:
    """Node sets of the weak components of the graph on ``T`` nodes with these arcs."""
    g = csr_matrix((np.ones(tails.size), (tails, heads)), shape=(T, T))
    n, lab = connected_components(g, directed=False)
    return [np.flatnonzero(lab == c) for c in range(n)]


def separate_fractional(model: Model, x: np.ndarray) -> list[np.ndarray]:
    """Violated subtour cuts of an LP solution (exact separation)."""
    T = model.T
    on = x > _SUPPORT
    comps = components(T, model.tails[on], model.heads[on])
    if len(comps) > 1:
        out = []
        for c in comps:
            S = np.zeros(T, dtype=bool)
            S[c] = True
            out.append(S)
        return out
    if model.symmetric:
        W = np.zeros((T, T))
        W[model.tails, model.heads] = x
        W[model.heads, model.tails] = x
        return list(stoer_wagner_cuts(W, 2.0 - _VIOLATION))
    cap = np.zeros((T, T), dtype=np.int64)
    cap[model.tails[on], model.heads[on]] = np.round(x[on] * _FLOW_SCALE).astype(np.int64)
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


def separate_precedence(model: Model, x: np.ndarray) -> list[np.ndarray]:
    """Violated precedence cuts of an LP solution, exactly: for each pair ``(a, b)`` the least
    ``x(delta+(S))`` (symmetric: ``x(delta(S))`` without the fixed edge) over the sets ``S``
    holding ``s`` and ``b`` but neither ``a`` nor ``d``, a maximum flow ``s -> d`` with
    unbounded arcs ``s -> b`` and ``a -> d``; a set whose cut is below 2 (symmetric: 3) is
    returned (see :meth:`~mustpass.solvers.ilp.model.Model.add_precedence_cuts`)."""
    T = model.T
    on = x > _SUPPORT
    tails, heads = model.tails[on], model.heads[on]
    flow = np.round(x[on] * _FLOW_SCALE).astype(np.int64)
    cap = np.zeros((T, T), dtype=np.int64)
    cap[tails, heads] = flow
    if model.symmetric:
        cap[heads, tails] = flow
        cap[0, T - 1] = cap[T - 1, 0] = 0
    need = ((3.0 if model.symmetric else 2.0) - _VIOLATION) * _FLOW_SCALE
    out: list[np.ndarray] = []
    seen: set[bytes] = set()
    for a, b in model.pairs:
        c = cap.copy()
        c[0, b] = c[a, T - 1] = _FLOW_UNBOUNDED
        res = maximum_flow(csr_matrix(c.astype(np.int32)), 0, T - 1)
        if res.flow_value >= need:
            continue
        R = c - res.flow.toarray()
        reach = breadth_first_order(csr_matrix(R > 0), 0, directed=True, return_predecessors=False)
        S = np.zeros(T, dtype=bool)
        S[reach] = True
        key = S.tobytes()
        if S[T - 1] or S[a] or not S[b] or key in seen:  # cannot happen: the unbounded arcs keep them
            continue
        seen.add(key)
        out.append(S)
    return out


def violated_prefixes(T: int, path: list[int], pairs: tuple[tuple[int, int], ...]) -> list[np.ndarray]:
    """For each pair ``(a, b)`` with ``b`` on the ``s -> d`` path of an integer solution and ``a``
    not before it (later on the path, or on a subtour), the prefix of the path up to ``b``: a set
    holding ``s`` and ``b`` but neither ``a`` nor ``d``, that the solution leaves once only."""
    pos = {v: i for i, v in enumerate(path)}
    out = []
    for a, b in pairs:
        if b in pos and not (a in pos and pos[a] < pos[b]):
            S = np.zeros(T, dtype=bool)
            S[path[: pos[b] + 1]] = True
            out.append(S)
    return out


def decompose(model: Model, x: np.ndarray) -> tuple[list[int], list[list[int]]] | None:
    """``s -> d`` path and the cycles of an integer solution; ``None`` if malformed."""
    T = model.T
    adj: list[list[int]] = [[] for _ in range(T)]
    for c in np.flatnonzero(x > _ON):
        a, b = int(model.tails[c]), int(model.heads[c])
        adj[a].append(b)
        if model.symmetric:
            adj[b].append(a)
    if model.symmetric:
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
            nxt = [b for b in adj[out[-1]] if b != prev] if model.symmetric else adj[out[-1]]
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


def patch_cycles(D: np.ndarray, path: list[int], cycles: list[list[int]], symmetric: bool, *,
                 deadline: float | None = None) -> list[int]:
    """Splice each cycle into the path where it costs least, then local search
    (until ``deadline``, see :func:`~mustpass.search.heuristics.improve_order`).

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
    return improve_order(D, order, deadline=deadline)


def greedy_from_lp(model: Model, x: np.ndarray, *, deadline: float | None = None) -> list[int] | None:
    """A tour built greedily from an LP solution: arcs by decreasing LP value, then
    by cost, kept when they extend a set of disjoint paths towards one ``s -> d``
    path (the greedy-edge heuristic steered by the LP); then local search (until
    ``deadline``)."""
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
    return improve_order(model.D, order, deadline=deadline)


load_kernels("ilp", lambda: stoer_wagner_cuts(np.ones((3, 3)), 2.0 - _VIOLATION))
