"""Random instances for the agreement tests: sparse and dense, directed or not,
ties and zero weights, closed walks, empty M, M containing s or d.

``random_case`` draws every kind of instance, the ones the driver settles before any
solver runs included (no mandatory node; a mandatory node the start cannot reach or
that cannot reach the end). ``engine_case`` draws past those shortcuts: every instance
reaches the engine, and more than a third have more than six mandatory nodes (dp's
numba sweep). ``infeasible_case`` draws directed instances that pass the driver's
pairwise check yet have no walk: two mandatory nodes reach neither one another.
``check_solution`` checks a solution against the independent oracle of ``_oracle``.
"""

from __future__ import annotations

import math
import random

import networkx as nx

import mustpass
from mustpass import Status

import _oracle


def random_case(seed: int) -> tuple[nx.Graph, object, object, list]:
    rng = random.Random(seed)
    n = rng.randint(2, 14)
    directed = rng.random() < 0.4
    density = rng.choice([0.15, 0.3, 0.6, 1.0])
    G: nx.Graph = nx.DiGraph() if directed else nx.Graph()
    G.add_nodes_from(range(n))
    style = rng.choice(["ties", "zeros", "float", "wide"])
    for u in range(n):
        for v in range(n):
            if u == v or (not directed and v < u) or rng.random() > density:
                continue
            if style == "ties":
                w = rng.choice([1, 2])
            elif style == "zeros":
                w = rng.choice([0, 0, 1, 3])
            elif style == "float":
                w = round(rng.uniform(0, 10), 3)
            else:
                w = rng.randint(1, 1000)
            G.add_edge(u, v, weight=w)
    if not directed and rng.random() < 0.7:  # mostly connected, sometimes not
        order = list(range(n))
        rng.shuffle(order)
        for a, b in zip(order, order[1:]):
            if not G.has_edge(a, b):
                G.add_edge(a, b, weight=rng.randint(1, 9))
    s = rng.randrange(n)
    d = s if rng.random() < 0.25 else rng.randrange(n)
    k = rng.randint(0, min(7, n))
    M = rng.sample(range(n), k)
    if rng.random() < 0.2:
        M.append(s)
    if rng.random() < 0.2:
        M.append(d)
    if M and rng.random() < 0.1:
        M.append(M[0])  # duplicates are ignored
    return G, s, d, M


def _weight(rng: random.Random, style: str) -> float:
    if style == "ties":
        return rng.choice([1, 2])
    if style == "zeros":
        return rng.choice([0, 0, 1, 3])
    if style == "float":
        return round(rng.uniform(0, 10), 3)
    return rng.randint(1, 1000)


def _reach(G: nx.Graph, u, reverse: bool = False) -> set:
    if not G.is_directed():
        return nx.node_connected_component(G, u)
    return nx.ancestors(G, u) | {u} if reverse else nx.descendants(G, u) | {u}


def engine_case(seed: int, max_k: int = 10) -> tuple[nx.Graph, object, object, list]:
    """A random instance that reaches the engine: at least one mandatory node other
    than the start and the end, each reachable from the start and reaching the end
    (arcs are added until it is so; directed instances may still have no walk).
    ``k`` is above 6 on about 40 % of the seeds (up to 10), or at most ``max_k``."""
    rng = random.Random(10_000 + seed)
    k = rng.randint(7, 10) if rng.random() < 0.4 else rng.randint(1, 6)
    k = min(k, max_k)
    n = rng.randint(k + 2, k + 8)
    directed = rng.random() < 0.5
    density = rng.choice([0.15, 0.3, 0.6, 1.0])
    style = rng.choice(["ties", "zeros", "float", "wide"])
    G: nx.Graph = nx.DiGraph() if directed else nx.Graph()
    G.add_nodes_from(range(n))
    for u in range(n):
        for v in range(n):
            if u != v and (directed or u < v) and rng.random() < density:
                G.add_edge(u, v, weight=_weight(rng, style))
    nodes = list(range(n))
    s = rng.randrange(n)
    d = s if rng.random() < 0.2 else rng.choice([v for v in nodes if v != s])
    M = rng.sample([v for v in nodes if v not in (s, d)], k)
    if rng.random() < 0.15:
        M.append(s)
    if rng.random() < 0.15:
        M.append(d)
    rng.shuffle(M)
    for m in M:  # the start reaches m, and m reaches the end
        seen = _reach(G, s)
        if m not in seen:
            G.add_edge(rng.choice(sorted(seen)), m, weight=_weight(rng, style))
        back = _reach(G, d, reverse=True)
        if m not in back:
            G.add_edge(m, rng.choice(sorted(back)), weight=_weight(rng, style))
    if d not in _reach(G, s):
        G.add_edge(s, d, weight=_weight(rng, style))
    return G, s, d, M


def infeasible_case(seed: int) -> tuple[nx.DiGraph, object, object, list]:
    """A directed instance with no walk that no pairwise check can tell: the nodes fall
    into a part P holding the start, two branches A and B, and a part Q holding the end;
    arcs run within a part, from P to every part, and from A and B to Q only. Every
    part is strongly connected, so the start reaches every node and every node reaches
    the end, but a node of A never reaches one of B nor back. Mandatory nodes lie in
    both branches (and elsewhere); node ids are shuffled."""
    rng = random.Random(20_000 + seed)
    k = rng.randint(7, 10) if rng.random() < 0.4 else rng.randint(2, 6)
    sizes = [rng.randint(1, 3), rng.randint(1, 4), rng.randint(1, 4), rng.randint(1, 3)]
    n = sum(sizes)
    ids = list(range(max(n, k + 2)))
    rng.shuffle(ids)
    while sum(sizes) < len(ids):
        sizes[rng.randrange(4)] += 1
    parts, at = [], 0
    for size in sizes:
        parts.append(ids[at:at + size])
        at += size
    P, A, B, Q = parts
    allowed = {(0, 0), (1, 1), (2, 2), (3, 3), (0, 1), (0, 2), (0, 3), (1, 3), (2, 3)}
    style = rng.choice(["ties", "zeros", "float", "wide"])
    density = rng.choice([0.2, 0.4, 0.8])
    G = nx.DiGraph()
    G.add_nodes_from(ids)
    for part in parts:  # a cycle through each part: strongly connected
        for u, v in zip(part, part[1:] + part[:1]):
            if u != v:
                G.add_edge(u, v, weight=_weight(rng, style))
    for a, b in ((0, 1), (0, 2), (1, 3), (2, 3)):
        G.add_edge(rng.choice(parts[a]), rng.choice(parts[b]), weight=_weight(rng, style))
    for i, pu in enumerate(parts):
        for j, pv in enumerate(parts):
            if (i, j) in allowed:
                for u in pu:
                    for v in pv:
                        if u != v and rng.random() < density / 2:
                            G.add_edge(u, v, weight=_weight(rng, style))
    s, d = rng.choice(P), rng.choice(Q)
    M = [rng.choice(A), rng.choice(B)]
    rest = [v for v in ids if v not in (s, d, *M)]
    M += rng.sample(rest, min(len(rest), k - 2))
    rng.shuffle(M)
    return G, s, d, M


def reaches_engine(G: nx.Graph, s, d, M) -> bool:
    """Whether the driver hands the instance to a closure engine: a mandatory node other
    than the start and the end, each reachable from the start and reaching the end."""
    rest = [m for m in M if m not in (s, d)]
    if not rest:
        return False
    ahead, back = _reach(G, s), _reach(G, d, reverse=True)
    return d in ahead and all(m in ahead and m in back for m in rest)


def check_solution(G, s, d, M, sol, opt: float | None = None) -> None:
    """A solution against the independent optimum ``opt`` (computed when not given):
    a walk passes the validator at its claimed cost, never below the optimum, and
    equals it when ``optimal``; the bound never exceeds the optimum; ``infeasible``
    exactly when the oracle finds no walk."""
    opt = _oracle.optimum(G, s, d, M) if opt is None else opt
    tol = _oracle.tolerance(opt)
    if sol.status.has_path:
        c = mustpass.verify(G, s, d, M, sol.path, cost=sol.cost)
        assert c >= opt - tol, (c, opt)
        if sol.status is Status.OPTIMAL:
            assert math.isclose(c, opt, rel_tol=1e-9, abs_tol=1e-9), (c, opt)
        assert sol.lower_bound is not None and sol.lower_bound <= opt + tol, (sol.lower_bound, opt)
        assert set(sol.mandatory_order) == set(M)
    else:
        assert sol.path == [] and sol.cost is None
        if sol.status is Status.INFEASIBLE:
            assert opt == math.inf, opt
            assert sol.lower_bound == math.inf
        elif sol.lower_bound is not None:
            assert sol.lower_bound <= opt + tol, (sol.lower_bound, opt)
