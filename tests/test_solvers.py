"""Exact solvers agree with the brute-force oracle and with each other; every walk
passes the independent validator."""

from __future__ import annotations

import math

import networkx as nx
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import mustpass
from mustpass import Status
from mustpass.problem import make_instance
from mustpass.random_graphs import random_geometric, random_instance
from mustpass.solvers.registry import get_solver

import _oracle
from _clocks import Ticks
from _instances import check_solution as _check, engine_case, infeasible_case, random_case

EXACT = ["dp", "cpsat"]


@pytest.mark.parametrize("block", range(6))
def test_agreement_random(block):
    """300 random instances that reach the engines (every fifth one directed with no
    walk, the others ``engine_case``), more than a third with k > 6 (dp's numba sweep):
    dp, cpsat and auto equal the independent oracle, status and cost."""
    big = 0
    for seed in range(block * 50, block * 50 + 50):
        G, s, d, M = infeasible_case(seed) if seed % 5 == 4 else engine_case(seed)
        opt = _oracle.optimum(G, s, d, M)
        big += len(set(M) - {s, d}) > 6
        for name in [*EXACT, "auto"]:
            sol = mustpass.solve(G, s, d, M, solver=name)
            _check(G, s, d, M, sol, opt)
            assert sol.status is (Status.OPTIMAL if math.isfinite(opt) else Status.INFEASIBLE), (seed, name)
        assert sol.solver.startswith("auto:")
    assert big >= 50 / 3, big


@st.composite
def instances(draw):
    n = draw(st.integers(2, 9))
    directed = draw(st.booleans())
    pairs = [(u, v) for u in range(n) for v in range(n) if u != v and (directed or u < v)]
    edges = draw(st.lists(st.sampled_from(pairs), unique=True, max_size=len(pairs))) if pairs else []
    ws = draw(st.lists(st.integers(0, 20), min_size=len(edges), max_size=len(edges)))
    G = nx.DiGraph() if directed else nx.Graph()
    G.add_nodes_from(range(n))
    G.add_weighted_edges_from((u, v, w) for (u, v), w in zip(edges, ws))
    s = draw(st.integers(0, n - 1))
    d = draw(st.integers(0, n - 1))
    M = draw(st.lists(st.integers(0, n - 1), max_size=6))
    return G, s, d, M


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(instances())
def test_agreement_property(case):
    """Every exact closure solver against the oracle on hypothesis-drawn graphs."""
    G, s, d, M = case
    opt = _oracle.optimum(G, s, d, M)
    for name in [*EXACT, "bnb", "ilp"]:
        sol = mustpass.solve(G, s, d, M, solver=name)
        _check(G, s, d, M, sol, opt)
        assert sol.status is (Status.OPTIMAL if math.isfinite(opt) else Status.INFEASIBLE)


def test_geometric_agreement_dp_cpsat():
    """Larger instances, beyond brute: dp and cpsat agree on 1000-node graphs."""
    G = random_geometric(300, seed=3)
    cg = mustpass.compile_graph(G)
    for k in (8, 11, 13):
        s, d, M = random_instance(G, k, seed=k)
        a = mustpass.solve(cg, s, d, M, solver="dp")
        b = mustpass.solve(cg, s, d, M, solver="cpsat")
        assert a.status is b.status is Status.OPTIMAL
        assert a.cost == b.cost


def test_directed_geometric_agreement():
    G = random_geometric(120, seed=5, directed=True, one_way=0.5)
    for k in (3, 6):
        s, d, M = random_instance(G, k, seed=k)
        costs = {name: mustpass.solve(G, s, d, M, solver=name).cost for name in ["brute", *EXACT]}
        assert len(set(costs.values())) == 1, costs


def test_trivial_cases():
    G = nx.Graph()
    G.add_weighted_edges_from([(0, 1, 2), (1, 2, 3), (2, 0, 4)])
    sol = mustpass.solve(G, 0, 0, [])
    assert sol.status is Status.OPTIMAL and sol.cost == 0 and sol.path == [0]
    sol = mustpass.solve(G, 0, 2, [])
    assert sol.cost == 4 and sol.path == [0, 2]
    sol = mustpass.solve(G, 0, 2, [0, 2, 2])  # M = {s, d}: nothing extra to visit
    assert sol.cost == 4 and sol.mandatory_order == [0, 2]
    sol = mustpass.solve(G, 0, 0, [1])  # closed walk
    assert sol.cost == 4 and sol.path in ([0, 1, 0],)
    single = nx.Graph()
    single.add_node("x")
    assert mustpass.solve(single, "x", "x", ["x"]).cost == 0


def test_multigraph_collapses_to_cheapest_and_ignores_self_loops():
    G = nx.MultiGraph()
    G.add_edge("a", "b", weight=5)
    G.add_edge("a", "b", weight=2)
    G.add_edge("b", "b", weight=0)
    G.add_edge("b", "c", weight=1)
    sol = mustpass.solve(G, "a", "c", ["b"])
    assert sol.cost == 3
    mustpass.verify(G, "a", "c", ["b"], sol.path, cost=3)


def test_unit_weights():
    G = nx.path_graph(5)
    sol = mustpass.solve(G, 0, 0, [4], weight=None)
    assert sol.cost == 8


def test_infeasible_unreachable_mandatory():
    G = nx.Graph()
    G.add_weighted_edges_from([(0, 1, 1), (2, 3, 1)])
    for name in ["auto", "dp", "cpsat", "brute"]:
        sol = mustpass.solve(G, 0, 1, [3], solver=name)
        assert sol.status is Status.INFEASIBLE
        assert "3" in sol.message and "not reachable" in sol.message
        _check(G, 0, 1, [3], sol)  # the oracle finds no walk either
        assert sol.gap is None


def test_infeasible_directed_order():
    """Each mandatory node is reachable from s and reaches d, but no order works."""
    G = nx.DiGraph()
    G.add_weighted_edges_from([("s", "a", 1), ("a", "d", 1), ("s", "b", 1), ("b", "d", 1)])
    inst = make_instance(G, "s", "d", ["a", "b"])
    assert inst.closure.unreachable() is None  # past the driver's pairwise check: the engine proves it
    for name in ["dp", "cpsat", "bnb", "ilp", "paper", "brute"]:
        res = get_solver(name).run(inst, deadline=None)
        assert res.status is Status.INFEASIBLE and res.lower_bound == math.inf, (name, res)
        assert mustpass.solve(G, "s", "d", ["a", "b"], solver=name).status is Status.INFEASIBLE, name


def test_directed_respects_arc_direction():
    G = nx.DiGraph()
    G.add_weighted_edges_from([(0, 1, 1), (1, 2, 1), (2, 0, 1)])
    sol = mustpass.solve(G, 1, 0, [])
    assert sol.cost == 2 and sol.path == [1, 2, 0]


def test_compiled_graph_reuse_matches_networkx_graph():
    G = random_geometric(200, seed=2)
    cg = mustpass.compile_graph(G)
    for k in (0, 4, 9):
        s, d, M = random_instance(G, k, seed=k)
        opt = _oracle.optimum(G, s, d, M)
        for graph in (cg, G):
            assert math.isclose(mustpass.solve(graph, s, d, M).cost, opt, rel_tol=1e-9), (k, graph)


# ---- time limits -------------------------------------------------------------------


@pytest.fixture(scope="module")
def hard():
    G = random_geometric(400, seed=11)
    s, d, M = random_instance(G, 60, seed=1)
    return mustpass.compile_graph(G), s, d, M


def test_cpsat_time_limit_returns_feasible(hard, monkeypatch):
    """CP-SAT stopped by a deadline a few clock reads away (a clock that ticks per read):
    a walk at its cost, with a bound (the engine's own, before the driver clamps it)
    not above that walk's cost."""
    from mustpass.solvers import cpsat

    cg, s, d, M = hard
    mustpass.solve(cg, s, d, M[:3], solver="cpsat")  # warm-up: imports
    inst = make_instance(cg, s, d, M)
    inst.closure  # noqa: B018
    monkeypatch.setattr(cpsat, "time", Ticks())
    res = cpsat.solve_cpsat(inst, deadline=3.0)
    assert res.status is Status.FEASIBLE, res
    assert math.isclose(res.cost, inst.closure.order_cost(res.order))
    assert res.lower_bound is None or res.lower_bound <= res.cost + 1e-9
    mustpass.verify(cg.source, s, d, M, [inst.node(i) for i in inst.closure.expand(res.order)], cost=res.cost)


def test_dp_time_limit_returns_heuristic_walk(hard, monkeypatch):
    """dp stopped inside its sweep (a clock that ticks per read, small chunks): the
    heuristic walk as feasible; through the driver, its bound stays below cpsat's optimum."""
    from mustpass.api import _finish
    from mustpass.solvers import dp

    cg, s, d, M = hard
    inst = make_instance(cg, s, d, M[:21])
    inst.closure  # noqa: B018
    monkeypatch.setattr(dp, "time", Ticks())
    res = dp.solve_dp(inst, deadline=3.0, chunk=1 << 10)
    assert res.status is Status.FEASIBLE and "DP masks" in res.message, res
    sol = _finish(inst, res, "dp", "", None, True, 0.0)
    ref = mustpass.solve(cg, s, d, M[:21], solver="cpsat", workers=2)
    assert ref.status is Status.OPTIMAL and ref.cost <= sol.cost and sol.lower_bound <= ref.cost


def test_auto_under_time_limit_picks_anytime_solver(hard):
    cg, s, d, _ = hard
    M = [v for v in cg.nodes if v not in (s, d)][:300]  # far beyond a 1 s proof
    sol = mustpass.solve(cg, s, d, M, time_limit=1.0)
    chosen = mustpass.get_solver(sol.solver.removeprefix("auto:"))
    assert chosen.anytime and "limit" in sol.solver_reason
    assert sol.status.has_path


def test_auto_picks_dp_for_small_k(hard):
    cg, s, d, M = hard
    sol = mustpass.solve(cg, s, d, M[:8])
    assert sol.solver == "auto:dp" and sol.status is Status.OPTIMAL


# ---- bad input ----------------------------------------------------------------------


def test_bad_input_errors():
    G = nx.Graph()
    G.add_weighted_edges_from([(0, 1, 1), (1, 2, 1)])
    with pytest.raises(mustpass.UnknownNodeError, match="start node 9"):
        mustpass.solve(G, 9, 1, [])
    with pytest.raises(mustpass.UnknownNodeError, match="end node 'x'"):
        mustpass.solve(G, 0, "x", [])
    with pytest.raises(mustpass.UnknownNodeError, match="mandatory node 7"):
        mustpass.solve(G, 0, 1, [7])
    with pytest.raises(mustpass.MustpassError, match="not the string"):
        mustpass.solve(G, 0, 1, "12")
    with pytest.raises(mustpass.SolverError, match="unknown solver 'nope'"):
        mustpass.solve(G, 0, 1, [2], solver="nope")
    with pytest.raises(mustpass.SolverError, match="time_limit"):
        mustpass.solve(G, 0, 1, [2], time_limit=-1)
    with pytest.raises(mustpass.GraphError, match="no nodes"):
        mustpass.solve(nx.Graph(), 0, 0, [])
    with pytest.raises(mustpass.GraphError, match="networkx graph"):
        mustpass.solve({0: [1]}, 0, 1, [])


@pytest.mark.parametrize(
    "w, pattern",
    [(-1, "negative"), (float("nan"), "NaN"), (float("inf"), "infinite"), ("abc", "non-numeric")],
)
def test_bad_weights(w, pattern):
    G = nx.Graph()
    G.add_edge(0, 1, weight=1)
    G.add_edge(1, 2, weight=w)
    with pytest.raises(mustpass.WeightError, match=pattern):
        mustpass.solve(G, 0, 2, [])


def test_missing_weight_attribute():
    G = nx.Graph()
    G.add_edge(0, 1, weight=1)
    G.add_edge(1, 2)
    with pytest.raises(mustpass.WeightError, match="no 'weight' attribute"):
        mustpass.solve(G, 0, 2, [])
    with pytest.raises(mustpass.WeightError, match="no 'cost' attribute"):
        mustpass.solve(G, 0, 2, [], weight="cost")


def test_memory_guard_and_oracle_limit():
    G = random_geometric(100, seed=1)
    s, d, M = random_instance(G, 30, seed=0)
    with pytest.raises(mustpass.SolverLimitError, match="dp .* mandatory nodes"):
        mustpass.solve(G, s, d, M, solver="dp")
    with pytest.raises(mustpass.SolverLimitError, match="brute"):
        mustpass.solve(G, s, d, M, solver="brute")


# ---- the validator -------------------------------------------------------------------


def test_verify_names_each_fault():
    G = nx.DiGraph()
    G.add_weighted_edges_from([(0, 1, 1), (1, 2, 2), (2, 0, 1)])
    assert mustpass.verify(G, 0, 2, [1], [0, 1, 2]) == 3
    cases = [
        ([], "empty"),
        ([0, 5, 2], "node 5 is not in the graph"),
        ([1, 2], "starts at 1"),
        ([0, 1], "ends at 1"),
        ([0, 1, 0, 2], "step 1 -> 0 is not an edge"),  # only 0 -> 1 exists
        ([0, 1, 2, 0, 1, 2], None),
    ]
    for path, msg in cases:
        if msg is None:
            mustpass.verify(G, 0, 2, [1], path)
            continue
        with pytest.raises(mustpass.InvalidPathError, match=msg):
            mustpass.verify(G, 0, 2, [1], path)
    with pytest.raises(mustpass.InvalidPathError, match="misses mandatory node"):
        mustpass.verify(G, 0, 0, [2], [0])
    with pytest.raises(mustpass.InvalidPathError, match="claimed"):
        mustpass.verify(G, 0, 2, [1], [0, 1, 2], cost=4)


def test_dp_small_k_enumeration_equals_the_sweep(monkeypatch):
    """Up to dp.SMALL_K mandatory nodes dp costs every order with numpy; forced onto
    the numba sweep (SMALL_K = 0) it must return the same status and cost, and every
    walk passes the validator (ties, zero weights, directed dead ends included)."""
    from mustpass.solvers import dp

    cases = [random_case(seed) for seed in range(400)]
    cases = [c for c in cases if 1 <= len(set(c[3]) - {c[1], c[2]}) <= dp.SMALL_K]
    assert len(cases) >= 150
    small = [mustpass.solve(G, s, d, M, solver="dp") for G, s, d, M in cases]
    monkeypatch.setattr(dp, "SMALL_K", 0)
    swept = [mustpass.solve(G, s, d, M, solver="dp") for G, s, d, M in cases]
    for (G, s, d, M), a, b in zip(cases, small, swept):
        _check(G, s, d, M, a)
        assert a.status == b.status
        if a.status is Status.OPTIMAL:
            assert math.isclose(a.cost, b.cost, rel_tol=1e-12, abs_tol=1e-12)
    assert {a.status for a in small} >= {Status.OPTIMAL, Status.INFEASIBLE}
    # the enumeration reports the orders it costed, the sweep its states
    assert any(a.stats.nodes != b.stats.nodes for a, b in zip(small, swept))
