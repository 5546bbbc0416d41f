"""Random instances for the agreement tests: sparse and dense, directed or not,
ties and zero weights, closed walks, empty M, M containing s or d."""

from __future__ import annotations

import random

import networkx as nx

import mustpass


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


def check_solution(G, s, d, M, sol) -> None:
    """A walk passes the validator at its claimed cost, with a bound below it."""
    if sol.status.has_path:
        c = mustpass.verify(G, s, d, M, sol.path, cost=sol.cost)
        assert sol.lower_bound is not None and sol.lower_bound <= c + 1e-6
        assert set(sol.mandatory_order) == set(M)
    else:
        assert sol.path == [] and sol.cost is None
