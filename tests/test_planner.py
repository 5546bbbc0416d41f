"""mustpass.Planner against a fresh mustpass.solve on the changed graph."""

from __future__ import annotations

import math
import random

import networkx as nx
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.sparse.csgraph import dijkstra

import mustpass
from mustpass.planner import remaining_waypoints


class ChangedGraph:
    """The test's own model of the changes: a weight per edge and a blocked set,
    rebuilt into a fresh networkx graph for every comparison."""

    def __init__(self, G: nx.Graph) -> None:
        self.G = G
        self.w = {(u, v): d["weight"] for u, v, d in G.edges(data=True)}
        self.blocked: set = set()

    def key(self, u, v):
        if (u, v) in self.w or self.G.is_directed():
            return (u, v)
        return (v, u)

    def graph(self) -> nx.Graph:
        H = nx.DiGraph() if self.G.is_directed() else nx.Graph()
        H.add_nodes_from(self.G.nodes)
        H.add_edges_from((u, v, {"weight": w}) for (u, v), w in self.w.items() if (u, v) not in self.blocked)
        return H


def random_graph(rng: random.Random, directed: bool, n: int, integral: bool) -> nx.Graph:
    G = nx.gnp_random_graph(n, 0.35, seed=rng.randrange(2**31), directed=directed)
    if not directed:  # mostly connected
        order = list(G.nodes)
        rng.shuffle(order)
        G.add_edges_from(zip(order, order[1:]))
    for u, v in G.edges:
        G[u][v]["weight"] = rng.randint(0, 6) if integral else round(rng.uniform(0.1, 10.0), 3)
    return G


def assert_same(planner: mustpass.Planner, model: ChangedGraph, s, d, M) -> mustpass.Solution:
    got = planner.solve(s, d, M)
    H = model.graph()
    want = mustpass.solve(H, s, d, M)
    assert got.status == want.status
    if want.cost is None:
        assert got.cost is None and got.path == []
    else:
        assert math.isclose(got.cost, want.cost, rel_tol=1e-9, abs_tol=1e-9)
        assert math.isclose(mustpass.verify(H, s, d, M, got.path), got.cost, rel_tol=1e-9, abs_tol=1e-9)
        assert set(got.mandatory_order) == set(M)
    return got


def assert_rows_exact(planner: mustpass.Planner, model: ChangedGraph) -> None:
    """White box: every cached row equals a fresh Dijkstra on the changed graph."""
    cg = mustpass.compile_graph(model.graph())
    assert cg.nodes == planner._base.nodes
    for src, (dist, pred) in planner._rows.items():
        fresh = dijkstra(cg.csr, directed=True, indices=src)
        np.testing.assert_allclose(dist, fresh, rtol=1e-12, atol=1e-12)
        for v in np.flatnonzero(np.isfinite(dist)):  # the tree is a shortest-path tree
            if v != src:
                u = int(pred[v])
                assert math.isclose(dist[u] + cg.arc_weight(u, int(v)), dist[v], rel_tol=1e-12, abs_tol=1e-12)


ops = st.lists(
    st.tuples(st.sampled_from(["block", "unblock", "up", "down", "solve"]),
              st.integers(0, 10**6), st.floats(0.0, 1.0)),
    min_size=1, max_size=25,
)


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 10**6), directed=st.booleans(), integral=st.booleans(), steps=ops)
def test_random_change_sequences_match_a_fresh_solve(seed, directed, integral, steps):
    rng = random.Random(seed)
    G = random_graph(rng, directed, rng.randint(4, 12), integral)
    if G.number_of_edges() == 0:
        return
    planner = mustpass.Planner(G)
    model = ChangedGraph(G)
    edges = list(model.w)
    nodes = list(G.nodes)

    def query():
        s, d = rng.choice(nodes), rng.choice(nodes)
        M = rng.sample(nodes, rng.randint(0, min(4, len(nodes))))
        assert_same(planner, model, s, d, M)

    query()  # fill the cache before the first change
    for kind, pick, x in steps:
        u, v = edges[pick % len(edges)]
        if kind == "block":
            planner.block(u, v)
            model.blocked.add((u, v))
        elif kind == "unblock":
            planner.unblock(u, v)
            model.blocked.discard((u, v))
        elif kind in ("up", "down"):
            old = model.w[(u, v)]
            w = old + 10 * x if kind == "up" else old * x
            w = float(round(w)) if integral else w
            planner.set_weight(u, v, w)
            model.w[(u, v)] = w
        else:
            query()
        assert_rows_exact(planner, model)
    query()


def rows(sol: mustpass.Solution) -> tuple[int, int, int]:
    """(computed from scratch, repaired in place, reused) rows of a planner's solve."""
    x = sol.stats.extra
    return x["rows_computed"], x["rows_repaired"], x["rows_reused"]


def test_block_off_every_tree_keeps_the_rows():
    G = nx.Graph()
    G.add_weighted_edges_from([("s", "a", 1), ("a", "d", 1), ("s", "b", 5), ("b", "d", 6)])
    planner = mustpass.Planner(G)
    assert rows(planner.solve("s", "d", ["a"])) == (2, 0, 0)
    planner.block("b", "d")  # on no shortest-path tree out of s or a (b is reached from s)
    assert rows(planner.solve("s", "d", ["a"])) == (0, 0, 2)
    planner.block("a", "d")  # on both trees
    sol = planner.solve("s", "d", ["a"])
    assert rows(sol) == (0, 2, 2) and sol.status is mustpass.Status.INFEASIBLE
    planner.unblock("b", "d")
    sol = planner.solve("s", "d", ["a"])
    assert rows(sol) == (0, 2, 2) and sol.path == ["s", "a", "s", "b", "d"]
    planner.unblock("s", "b")  # already open: nothing to do
    assert rows(planner.solve("s", "d", ["a"])) == (0, 0, 2)
    planner.solve("b", "d")  # s's and a's rows are no longer the last solve's ...
    planner.set_weight("s", "a", 3)  # ... so the change drops them, and repairs b's (b-s-a)
    assert rows(planner.solve("s", "d", ["a"])) == (2, 1, 0)


def test_decrease_recomputes_only_the_rows_it_shortens():
    G = nx.path_graph(["a", "b", "c", "d", "e"])
    nx.set_edge_attributes(G, 1.0, "weight")
    G.add_edge("a", "e", weight=10.0)
    planner = mustpass.Planner(G)
    planner.solve("a", "e", ["b", "c"])
    planner.set_weight("a", "e", 4.5)  # a -> e: 4 along the path, 4.5 direct: no row shortened
    assert rows(planner.solve("a", "e", ["b", "c"])) == (0, 0, 3)
    planner.set_weight("a", "e", 1.0)  # shortens the rows out of a and b, not c's (2 either way)
    sol = planner.solve("a", "e", ["b", "c"])
    assert rows(sol) == (0, 2, 3)
    assert sol.cost == mustpass.solve(planner.current_graph(), "a", "e", ["b", "c"]).cost


def test_same_solution_as_mustpass_solve_before_any_change():
    G = mustpass.scenario("exploration")
    planner = mustpass.Planner(G)
    for M in (["3", "5", "9"], [], ["0", "21"], [str(i) for i in range(2, 12)]):
        a, b = planner.solve("0", "21", M).to_dict(), mustpass.solve(G, "0", "21", M).to_dict()
        for d in (a, b):
            d.pop("stats")
        assert a == b


def test_scenario_block_an_edge_of_each_new_walk():
    G = mustpass.scenario("maneuver")
    planner = mustpass.Planner(G)
    model = ChangedGraph(G)
    M = ["3", "7", "11"]
    new = planner.solve("0", "14", M)
    for _ in range(4):
        u, v = new.path[len(new.path) // 2 - 1], new.path[len(new.path) // 2]
        planner.block(u, v)
        model.blocked.add(model.key(u, v))
        new = assert_same(planner, model, "0", "14", M)
        assert (u, v) not in zip(new.path, new.path[1:]) and (v, u) not in zip(new.path, new.path[1:])
        assert planner.is_blocked(v, u) and planner.edge_weight(u, v) == math.inf
    assert len(planner.blocked_edges()) == 4


def test_block_can_make_the_mission_infeasible_and_unblock_restores_it():
    G = nx.path_graph(4, create_using=nx.DiGraph)
    nx.set_edge_attributes(G, 2, "weight")
    planner = mustpass.Planner(G)
    planner.block(1, 2)
    sol = planner.solve(0, 3, [2])
    assert sol.status is mustpass.Status.INFEASIBLE and sol.path == []
    planner.set_weight(1, 2, 7)  # still blocked; the weight applies once open
    assert planner.solve(0, 3).status is mustpass.Status.INFEASIBLE
    planner.unblock(1, 2)
    sol = planner.solve(0, 3, [2])
    assert sol.status is mustpass.Status.OPTIMAL and sol.cost == 11


def test_replan_visits_exactly_the_waypoints_not_yet_visited():
    G = mustpass.scenario("exploration")
    planner = mustpass.Planner(G)
    M = ["3", "5", "9", "14", "17"]
    sol = planner.solve("0", "21", M)
    rng = random.Random(3)
    for at in range(len(sol.path)):
        todo = remaining_waypoints(sol, at)
        assert set(todo) == set(M) - set(sol.path[: at + 1])
        add = rng.sample([v for v in G if v not in M], 1)
        rest = planner.replan(sol, at=at, add=add, remove=todo[:1])
        want = set(todo[1:]) | set(add)
        assert set(rest.mandatory_order) == want
        assert rest.path[0] == sol.path[at] and rest.path[-1] == "21"
        assert rest.cost == mustpass.solve(G, sol.path[at], "21", list(want)).cost
    # driving on along the plan itself keeps the plan's cost
    at = len(sol.path) // 2
    driven = sum(G[a][b]["weight"] for a, b in zip(sol.path[: at + 1], sol.path[1 : at + 1]))
    assert driven + planner.replan(sol, at=at).cost == sol.cost


def test_replan_after_a_block_matches_a_fresh_solve():
    G = mustpass.scenario("exploration")
    planner = mustpass.Planner(G)
    sol = planner.solve("0", "21", ["3", "5", "9"])
    at = 2
    u, v = sol.path[at], sol.path[at + 1]
    planner.block(u, v)
    rest = planner.replan(sol, at=at)
    H = G.copy()
    H.remove_edge(u, v)
    assert rest.cost == mustpass.solve(H, u, "21", remaining_waypoints(sol, at)).cost


def test_bad_input_is_refused_with_a_named_error():
    G = mustpass.scenario("maneuver")
    planner = mustpass.Planner(G)
    for w in (-1, math.nan, math.inf, "fast", None, True):
        with pytest.raises(mustpass.WeightError, match="finite and >= 0|must be a number"):
            planner.set_weight("0", "1", w)
    with pytest.raises(mustpass.UnknownNodeError, match="'nowhere'"):
        planner.block("0", "nowhere")
    u = next(v for v in G if not G.has_edge("0", v) and v != "0")
    with pytest.raises(mustpass.GraphError, match="is not in the graph"):
        planner.block("0", u)
    with pytest.raises(mustpass.UnknownNodeError, match="mandatory node 'x'"):
        planner.solve("0", "14", ["x"])
    sol = planner.solve("0", "14", ["3"])
    with pytest.raises(mustpass.MustpassError, match="at must be an index"):
        planner.replan(sol, at=len(sol.path))
    with pytest.raises(mustpass.MustpassError, match="not a waypoint still to visit"):
        planner.replan(sol, at=0, remove=["7"])
    with pytest.raises(mustpass.SolverError):
        planner.solve("0", "14", ["3"], solver="nope")
    planner.block("0", next(iter(G["0"])))
    empty = mustpass.Solution(mustpass.Status.INFEASIBLE, None, [], [], math.inf, "dp")
    with pytest.raises(mustpass.MustpassError, match="without a walk"):
        planner.replan(empty)


def test_multigraph_and_unit_weights():
    G = nx.MultiGraph()
    G.add_edge("a", "b", weight=5)
    G.add_edge("a", "b", weight=1)
    G.add_edge("b", "c", weight=1)
    G.add_edge("a", "c", weight=4)
    planner = mustpass.Planner(G)
    assert planner.solve("a", "c", ["b"]).cost == 2
    planner.set_weight("a", "b", 3)  # both parallel edges now weigh 3
    assert planner.solve("a", "c", ["b"]).cost == 4
    planner.block("b", "a")
    assert planner.solve("a", "c", ["b"]).cost == 6  # a-c-b-c
    unit = mustpass.Planner(G, weight=None)
    unit.block("a", "c")
    assert unit.solve("a", "c").cost == 2


def test_compiled_graph_input_and_other_solvers():
    G = mustpass.scenario("maneuver")
    planner = mustpass.Planner(mustpass.compile_graph(G))
    planner.set_weight("0", next(iter(G["0"])), 1000)
    H = planner.current_graph()
    for solver in ("dp", "bnb", "brute", "ilp"):
        assert planner.solve("0", "14", ["3", "7"], solver=solver).cost == mustpass.solve(H, "0", "14", ["3", "7"]).cost


@pytest.mark.shared_data
def test_cal_block_on_the_walk(shared_data):
    path = shared_data / "roads/li_spatial/cal.cnode"
    if not path.exists():
        pytest.skip(f"{path} not found")
    G = mustpass.read_graph(path)
    G = G.subgraph(max(nx.connected_components(G), key=len)).copy()
    rng = random.Random(0)
    nodes = list(G)
    s, d, *M = rng.sample(nodes, 12)
    planner = mustpass.Planner(G)
    sol = planner.solve(s, d, M)
    u, v = sol.path[len(sol.path) // 2], sol.path[len(sol.path) // 2 + 1]
    planner.block(u, v)
    new = planner.solve(s, d, M)
    assert rows(new)[0] == 0
    H = G.copy()
    H.remove_edge(u, v)
    assert math.isclose(new.cost, mustpass.solve(H, s, d, M).cost, rel_tol=1e-9)
