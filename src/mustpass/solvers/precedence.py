"""Precedence missions for the order solvers (``bnb``, ``ilp``): validation, reduction, repair.

A mission that only adds precedences (and, optionally, direct legs and a budget) to the bare
problem keeps its shape: a cheapest Hamiltonian path ``0 -> T-1`` through the mandatory
terminals of a leg-cost matrix, with some orders forbidden. :func:`reduce_mission` checks that a
:class:`~mustpass.solvers.missions.problem.MissionProblem` is of that kind (naming what is not)
and returns it over its served terminals only, with the precedences as pairs of those and
predecessor lists; :func:`repair_order` turns any order into one that meets them.

Notes
-----
A pair ``(a, b)`` of the problem means: if ``b`` is served, ``a`` is served before it. With every
waypoint mandatory a pair is settled at once unless both are waypoints: ``a = 0`` always holds;
``b = 0`` never does; ``b`` the end holds when ``a`` is mandatory; ``a`` the end fails when ``b``
is served; a ``b`` never served (neither mandatory nor optional) holds. Of the rest, a cycle of
pairs admits no order (found by Kahn's algorithm); an acyclic set always admits one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mustpass.errors import SolverError
from mustpass.solvers.missions.problem import budget_slack

__all__ = [
    "PrecedenceMission",
    "closed_pairs",
    "meets_precedence",
    "only_order",
    "order_cost",
    "reduce_mission",
    "repair_order",
    "start_order",
]


@dataclass(frozen=True, eq=False)
class PrecedenceMission:
    """A precedence mission over its served terminals ``0 .. n-1`` (``0`` the start, ``n-1`` the end).

    Attributes
    ----------
    cost:
        ``(n, n)`` leg costs (``inf``: no leg), the diagonal 0.
    terminals:
        ``terminals[i]`` is the problem's terminal that reduced terminal ``i`` stands for.
    pairs:
        ``(a, b)`` reduced terminal pairs, both waypoints: ``a`` is served before ``b``.
    preds:
        ``preds[b]``: the ``a`` of every pair ``(a, b)``, as a sorted list.
    budget:
        The cap on the walk's cost, or ``None``: the problem's budget and the rounding slack
        :func:`~mustpass.solvers.missions.problem.budget_slack` that
        :func:`~mustpass.solvers.missions.problem.evaluate_order` allows.
    symmetric:
        ``cost`` equals its transpose.
    """

    cost: np.ndarray
    terminals: list[int]
    pairs: tuple[tuple[int, int], ...]
    preds: tuple[tuple[int, ...], ...]
    budget: float | None
    symmetric: bool

    @property
    def n(self) -> int:
        return int(self.cost.shape[0])

    def order_of(self, order: list[int]) -> list[int]:
        """A reduced order as the problem's terminals."""
        return [self.terminals[int(v)] for v in order]

    def pred_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(start, flat, before)``: the predecessors of ``b`` are ``flat[start[b]:start[b + 1]]``;
        ``before[a, b]`` says whether ``(a, b)`` is a pair."""
        n = self.n
        start = np.zeros(n + 1, dtype=np.int64)
        for b in range(n):
            start[b + 1] = start[b] + len(self.preds[b])
        flat = np.array([a for p in self.preds for a in p], dtype=np.int64)
        before = np.zeros((n, n), dtype=np.bool_)
        for a, b in self.pairs:
            before[a, b] = True
        return start, flat, before


def reduce_mission(problem: object, engine: str) -> PrecedenceMission | str:
    """``problem`` (a :class:`~mustpass.solvers.missions.problem.MissionProblem`) over its served
    terminals, or the reason it has no walk (a string naming the terminals).

    Raises :class:`~mustpass.errors.SolverError` naming the first constraint ``engine`` does not
    take: another objective, optional waypoints, an open end, time windows or service times.

    Examples
    --------
    >>> from mustpass.solvers.missions.problem import problem_from_matrix
    >>> p = problem_from_matrix([[0, 1, 2, 3], [1, 0, 1, 2], [2, 1, 0, 1], [3, 2, 1, 0]],
    ...                         mandatory=[1, 2], precedence=[(2, 1)])
    >>> r = reduce_mission(p, "bnb")
    >>> r.pairs, r.preds
    (((2, 1),), ((), (2,), (), ()))
    >>> reduce_mission(problem_from_matrix([[0, 1, 1], [1, 0, 1], [1, 1, 0]], mandatory=[1],
    ...                                    precedence=[(1, 0)]), "bnb")
    'precedence (1, 0): terminal 0 (the start) cannot be served after terminal 1'
    """
    p = problem
    T = int(p.cost.shape[0])  # type: ignore[attr-defined]
    C = np.asarray(p.cost, dtype=np.float64)  # type: ignore[attr-defined]
    if C.shape != (T, T) or T < 2:
        raise SolverError(f"{engine}: the cost matrix must be square with at least 2 terminals, not {C.shape}")
    if np.isnan(C).any() or (C < 0).any():
        raise SolverError(f"{engine}: the cost matrix has a negative or NaN entry")
    refused = []
    if p.objective != "cost":  # type: ignore[attr-defined]
        refused.append(f"objective={p.objective!r}")  # type: ignore[attr-defined]
    if np.asarray(p.optional).any():  # type: ignore[attr-defined]
        refused.append("optional")
    if p.open_end:  # type: ignore[attr-defined]
        refused.append("open_end")
    if np.isfinite(np.asarray(p.earliest)).any() or np.isfinite(np.asarray(p.latest)).any():  # type: ignore[attr-defined]
        refused.append("time_windows")
    if (np.asarray(p.service) > 0).any():  # type: ignore[attr-defined]
        refused.append("service_time")
    if refused:
        raise SolverError(f"solver {engine!r} does not take {', '.join(refused)}; it takes precedence, "
                          "legs and budget (with the cost objective)")
    mand = np.asarray(p.mandatory, dtype=bool)  # type: ignore[attr-defined]
    end = T - 1
    terminals = [0, *[int(v) for v in np.flatnonzero(mand) if 0 < v < end], end]
    at = {t: i for i, t in enumerate(terminals)}
    pairs: list[tuple[int, int]] = []
    for a, b in p.precedence:  # type: ignore[attr-defined]
        a, b = int(a), int(b)
        if not (0 <= a < T and 0 <= b < T):
            raise SolverError(f"{engine}: precedence ({a}, {b}) names a terminal outside 0..{T - 1}")
        if a == 0 or b not in at:
            continue  # always holds, or b is never served
        if b == 0:
            return f"precedence ({a}, {b}): terminal 0 (the start) cannot be served after terminal {a}"
        if a == end:
            return f"precedence ({a}, {b}): nothing can be served after the end, terminal {a}"
        if a not in at:
            return f"precedence ({a}, {b}): terminal {a} is never served, so terminal {b} cannot be"
        if b != end and (at[a], at[b]) not in pairs:
            pairs.append((at[a], at[b]))
    n = len(terminals)
    preds: list[list[int]] = [[] for _ in range(n)]
    for a, b in pairs:
        preds[b].append(a)
    cycle = _cycle(n, pairs)
    if cycle:
        names = ", ".join(f"terminal {terminals[v]}" for v in cycle)
        return f"the precedences form a cycle through {names}"
    D = C[np.ix_(terminals, terminals)].copy()
    np.fill_diagonal(D, 0.0)
    fin = np.isfinite(D)
    symmetric = bool(np.array_equal(fin, fin.T) and np.array_equal(D[fin], D.T[fin]))
    budget = None if p.budget is None else float(p.budget) + budget_slack(float(p.budget))  # type: ignore[attr-defined]
    return PrecedenceMission(D, terminals, tuple(pairs), tuple(tuple(sorted(q)) for q in preds), budget, symmetric)


def only_order(mission: PrecedenceMission) -> tuple[list[int], float, str]:
    """For at most one waypoint, the single order: ``(order, cost, reason)``, ``reason`` empty
    when it can be walked within the budget."""
    order = list(range(mission.n))
    c = order_cost(mission.cost, order)
    if not math.isfinite(c):
        return order, c, "no walk: a leg of the only order is missing"
    if mission.budget is not None and c > mission.budget:
        return order, c, f"the only order costs {c:g}, over the budget {mission.budget:g}"
    return order, c, ""


def closed_pairs(mission: PrecedenceMission) -> tuple[tuple[int, int], ...]:
    """The pairs closed under transitivity (``a`` before ``b`` before ``c``: ``a`` before ``c``),
    sorted.

    >>> m = PrecedenceMission(np.zeros((5, 5)), [0, 1, 2, 3, 4], ((1, 2), (2, 3)), ((), (), (1,), (2,), ()),
    ...                       None, True)
    >>> closed_pairs(m)
    ((1, 2), (1, 3), (2, 3))
    """
    n = mission.n
    R = np.zeros((n, n), dtype=bool)
    for a, b in mission.pairs:
        R[a, b] = True
    for v in range(n):
        R |= R[:, v : v + 1] & R[v : v + 1, :]
    return tuple((int(a), int(b)) for a, b in zip(*np.nonzero(R)))


def _cycle(n: int, pairs: list[tuple[int, int]]) -> list[int]:
    """The terminals left on cycles of ``pairs`` after Kahn's algorithm (sorted; empty: acyclic)."""
    indeg = [0] * n
    out: list[list[int]] = [[] for _ in range(n)]
    for a, b in pairs:
        out[a].append(b)
        indeg[b] += 1
    ready = [v for v in range(n) if indeg[v] == 0]
    seen = 0
    while ready:
        v = ready.pop()
        seen += 1
        for w in out[v]:
            indeg[w] -= 1
            if indeg[w] == 0:
                ready.append(w)
    return [v for v in range(n) if indeg[v] > 0] if seen < n else []


def meets_precedence(order: list[int], pairs: tuple[tuple[int, int], ...]) -> bool:
    """Whether ``order`` (every terminal once) serves ``a`` before ``b`` for each pair."""
    pos = {int(v): i for i, v in enumerate(order)}
    return all(pos[a] < pos[b] for a, b in pairs)


def repair_order(order: list[int], preds: tuple[tuple[int, ...], ...]) -> list[int]:
    """``order`` made to meet the precedences (acyclic ``preds``): the terminals in ``order``'s order,
    each one held back until its predecessors are placed (a stable topological sort; an order that
    meets them comes back unchanged).

    >>> repair_order([0, 2, 1, 3], ((), (), (1,), ()))
    [0, 1, 2, 3]
    """
    placed: set[int] = set()
    out: list[int] = []
    waiting = [int(v) for v in order]
    while waiting:
        for i, v in enumerate(waiting):
            if all(a in placed for a in preds[v]):
                out.append(v)
                placed.add(v)
                del waiting[i]
                break
        else:  # a cycle: cannot happen for reduced missions
            raise SolverError("the precedences form a cycle")
    return out


def order_cost(D: np.ndarray, order: list[int]) -> float:
    """The cost of ``order`` on ``D`` (``inf`` when it takes a missing leg)."""
    total = 0.0
    for a, b in zip(order, order[1:]):
        total += float(D[a, b])
    return total if math.isfinite(total) else math.inf


def _or_opt(D: np.ndarray, order: list[int], preds: tuple[tuple[int, ...], ...], deadline: float | None,
            rounds: int = 50) -> list[int]:
    """Or-opt (move a segment of 1-3 waypoints elsewhere, forward) that keeps the precedences,
    first improvement, until no move improves (or ``rounds`` moves, or ``deadline``).

    Moving ``o[i:i+L]`` (between ``p`` and ``q``) to between ``u`` and ``w`` changes the cost by
    ``D[u, s0] + D[sL, w] - D[u, w] - (D[p, s0] + D[sL, q] - D[p, q])``; a missing leg counts as
    a large finite penalty so that moves stay comparable.
    """
    import time

    fin = np.isfinite(D)
    big = (float(D[fin].max()) + 1.0) * D.shape[0] * 4.0 if fin.any() else 1.0
    Df = np.where(fin, D, big)
    best = [int(v) for v in order]
    n = len(best)
    for _ in range(rounds):
        if deadline is not None and time.perf_counter() >= deadline:
            break
        moved = False
        for length in (1, 2, 3):
            for i in range(1, n - length):
                s0, sl = best[i], best[i + length - 1]
                p, q = best[i - 1], best[i + length]
                gain = Df[p, s0] + Df[sl, q] - Df[p, q]
                rest = best[:i] + best[i + length :]
                for j in range(1, len(rest)):
                    if j == i:
                        continue
                    u, w = rest[j - 1], rest[j]
                    delta = Df[u, s0] + Df[sl, w] - Df[u, w] - gain
                    if delta < -1e-9 * max(1.0, abs(gain)):
                        cand = rest[:j] + best[i : i + length] + rest[j:]
                        if _meets(cand, preds):
                            best, moved = cand, True
                            break
                if moved:
                    break
            if moved:
                break
        if not moved:
            break
    return best


def _meets(order: list[int], preds: tuple[tuple[int, ...], ...]) -> bool:
    seen: set[int] = set()
    for v in order:
        if any(a not in seen for a in preds[v]):
            return False
        seen.add(v)
    return True


def start_order(mission: PrecedenceMission, *, deadline: float | None = None) -> list[int]:
    """A first order that meets the precedences: the heuristic walk of the bare problem
    (:func:`~mustpass.search.heuristics.heuristic_order`) and each of its start orders, each
    repaired (:func:`repair_order`) and improved by precedence-keeping or-opt; the cheapest.
    Its cost may be ``inf`` (direct legs) or over the budget: the caller checks."""
    from mustpass.search.heuristics import heuristic_order, start_orders

    D = mission.cost
    n = mission.n
    if n <= 3:
        return list(range(n))
    orders = [heuristic_order(D, deadline=deadline)]
    if mission.pairs:
        orders += start_orders(D)
    best: list[int] | None = None
    best_cost = math.inf
    for order in orders:
        order = repair_order(order, mission.preds)
        if mission.pairs:
            order = _or_opt(D, order, mission.preds, deadline)
        c = order_cost(D, order)
        if best is None or c < best_cost:
            best, best_cost = order, c
    assert best is not None
    return best
