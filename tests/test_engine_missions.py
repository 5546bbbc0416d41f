"""Mission engines prove infeasibility themselves: windows or precedences that no order meets.

Every waypoint's window, taken alone, can be met (the start reaches it in time), and the
precedences name no cycle the driver could spot; only the order fails: two waypoints
whose windows both close before the second can be reached after the first; a
precedence ``a`` before ``b`` whose ``b`` closes before ``a`` then ``b`` can be walked; or
a waypoint ``c`` whose window makes it first, and ``a`` before ``b`` where ``b`` closes
before ``c, a, b`` can be walked (no pass over the precedences alone can tell: only a
search over orders can).
The missions are built on the index-based problem (``_mission_build``, legs from
networkx) and handed straight to each engine's ``mission_run``, so the proof is the
engine's; ``_mission_oracle`` (nothing of mustpass) says that no walk exists. ``solve()``
with the same keywords answers ``infeasible`` too.
"""

from __future__ import annotations

import random

import networkx as nx
import pytest

import mustpass
from mustpass import Status
from mustpass.solvers.registry import get_solver

from _mission_build import build_mission
from _mission_oracle import mission_oracle

MISSION_ENGINES = ("dp", "cpsat")
CASES = 60


def infeasible_mission(seed: int) -> tuple[nx.Graph, dict, str]:
    """A mission with no walk that each constraint, taken alone, allows: ``(G, keywords, how)``."""
    rng = random.Random(30_000 + seed)
    n = rng.randint(6, 10)
    directed = rng.random() < 0.5
    G: nx.Graph = nx.DiGraph() if directed else nx.Graph()
    G.add_nodes_from(range(n))
    order = list(range(n))
    rng.shuffle(order)
    for u, v in zip(order, order[1:] + order[:1]):  # a cycle: every node reaches every other
        G.add_edge(u, v, weight=rng.randint(1, 9))
    for _ in range(rng.randint(n, 3 * n)):
        u, v = rng.sample(range(n), 2)
        G.add_edge(u, v, weight=rng.randint(1, 9))
    dist = dict(nx.all_pairs_dijkstra_path_length(G))
    s = rng.randrange(n)
    end = rng.choice([s, None, *[v for v in range(n) if v != s]])
    waypoints = rng.sample([v for v in range(n) if v not in (s, end)], rng.randint(3, min(6, n - 2)))
    a, b = waypoints[:2]
    windows = {w: (0, 10_000) for w in waypoints}
    precedence: list[tuple[int, int]] = []
    how = rng.choice(["windows", "precedence", "forced"])
    if how == "forced":  # c must come first (its window), a before b, and b closes before c, a, b is walked
        c = waypoints[2]
        first_c = min(dist[s][x] + dist[x][c] for x in waypoints if x != c)
        late_b = max(dist[s][a] + dist[a][b], dist[s][c] + dist[c][b])
        if dist[s][c] < first_c and late_b < dist[s][c] + dist[c][a] + dist[a][b]:
            windows[c] = (0, dist[s][c])
            windows[b] = (0, late_b)
            return G, dict(start=s, end=end, mandatory=waypoints, time_windows=windows, precedence=[(a, b)]), how
        how = "windows"
    if how == "windows":  # a and b both close before the second one can be reached
        first = max(dist[s][a], dist[s][b])
        both = min(dist[s][a] + dist[a][b], dist[s][b] + dist[b][a])
        if first < both:
            windows[a] = windows[b] = (0, rng.randint(first, both - 1))
        else:  # zero-cost legs: a service time at a and b makes the second late
            windows[a] = windows[b] = (0, first)
            return G, dict(start=s, end=end, mandatory=waypoints, time_windows=windows,
                           service_time={a: 1, b: 1}), how
    else:  # a before b, but b closes before a, then b, can be walked
        windows[b] = (0, rng.randint(dist[s][b], dist[s][b] + max(0, dist[s][a] + dist[a][b] - dist[s][b] - 1)))
        if windows[b][1] >= dist[s][a] + dist[a][b]:
            windows[b] = (0, dist[s][b])
            return G, dict(start=s, end=end, mandatory=waypoints, time_windows=windows,
                           service_time={a: dist[s][b] + 1}, precedence=[(a, b)]), how
        precedence = [(a, b)]
    return G, dict(start=s, end=end, mandatory=waypoints, time_windows=windows, precedence=precedence), how


def test_each_constraint_alone_allows_a_walk():
    """The generator's missions are infeasible only as a whole: without the windows, or
    without the precedence, or with one of the two tight windows opened, a walk exists."""
    hows = set()
    for seed in range(CASES):
        G, kw, how = infeasible_mission(seed)
        hows.add(how)
        assert mission_oracle(G, **kw) == (None, None), (seed, kw)
        loose = {k: v for k, v in kw.items() if k not in ("time_windows", "precedence")}
        assert mission_oracle(G, **loose)[0] is not None, (seed, kw)
        windows = dict(kw["time_windows"])
        a, b = kw["mandatory"][:2]
        windows[a if how == "windows" else b] = (0, 10_000)
        assert mission_oracle(G, **{**kw, "time_windows": windows})[0] is not None, (seed, kw)
        if kw.get("precedence"):
            assert mission_oracle(G, **{**kw, "precedence": []})[0] is not None, (seed, kw)
    assert hows == {"windows", "precedence", "forced"}


@pytest.mark.parametrize("name", MISSION_ENGINES)
def test_mission_engines_prove_infeasibility(name):
    """Each mission engine, handed the problem directly, proves every such mission
    ``infeasible`` (never a walk, never ``unknown`` without a limit); ``solve()`` agrees."""
    spec = get_solver(name)
    assert {"time_windows", "precedence", "service_time"} <= spec.constraints
    for seed in range(CASES):
        G, kw, how = infeasible_mission(seed)
        problem, _ = build_mission(G, **kw)
        res = spec.mission_run(problem, deadline=None)
        assert res.status == "infeasible" and res.order is None, (name, seed, how, res)
        sol = mustpass.solve(G, kw["start"], kw["end"], kw["mandatory"], solver=name,
                             **{k: v for k, v in kw.items() if k not in ("start", "end", "mandatory")})
        assert sol.status is Status.INFEASIBLE and sol.path == [], (name, seed, sol.message)
