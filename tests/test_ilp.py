"""The ``ilp`` solver (HiGHS branch and cut): agreement with ``brute`` and ``dp``,
time limits and bounds."""

from __future__ import annotations

import math
import time

import networkx as nx
import pytest

import mustpass
from mustpass import Status
from mustpass.problem import make_instance
from mustpass.random_graphs import random_geometric, random_instance
from mustpass.solvers.ilp import solve_ilp

from _instances import check_solution as _check, random_case


def _same(a: float, b: float) -> bool:
    return math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-9)


@pytest.mark.parametrize("block", range(4))
def test_agreement_random(block):
    """300 random instances (directed or not, closed walks, ties, zero and float
    weights, infeasible ones): ilp equals brute and dp, status and cost."""
    for seed in range(block * 75, block * 75 + 75):
        G, s, d, M = random_case(seed)
        ref = mustpass.solve(G, s, d, M, solver="brute")
        dp = mustpass.solve(G, s, d, M, solver="dp")
        sol = mustpass.solve(G, s, d, M, solver="ilp")
        _check(G, s, d, M, sol)
        assert sol.status == ref.status == dp.status, seed
        if ref.status is Status.OPTIMAL:
            assert _same(sol.cost, ref.cost) and _same(sol.cost, dp.cost), seed
            assert _same(sol.lower_bound, sol.cost), seed
        if ref.status is Status.INFEASIBLE:
            assert sol.lower_bound == math.inf


def test_directed_formulation_on_undirected_graphs():
    """The asymmetric model is also exact on symmetric closures."""
    for seed in range(60):
        G, s, d, M = random_case(seed)
        if G.is_directed():
            continue
        ref = mustpass.solve(G, s, d, M, solver="brute")
        sol = mustpass.solve(G, s, d, M, solver="ilp", formulation="directed")
        _check(G, s, d, M, sol)
        assert sol.status == ref.status, seed
        if ref.status is Status.OPTIMAL:
            assert _same(sol.cost, ref.cost), seed


@pytest.mark.parametrize("directed", [False, True])
def test_geometric_agreement_with_dp(directed):
    """Beyond brute: k = 12..16 on random geometric graphs agree with dp."""
    G = random_geometric(400, seed=7, directed=directed, one_way=0.5 if directed else 0.0)
    cg = mustpass.compile_graph(G)
    for k in range(12, 17):
        s, d, M = random_instance(G, k, seed=k, closed=(k == 14))
        a = mustpass.solve(cg, s, d, M, solver="dp")
        b = mustpass.solve(cg, s, d, M, solver="ilp")
        assert a.status is b.status is Status.OPTIMAL, k
        assert _same(a.cost, b.cost), (k, a.cost, b.cost)
        mustpass.verify(G, s, d, M, b.path, cost=b.cost)
        assert b.stats.extra["model"] == ("directed" if directed else "symmetric")
        for key in ("rounds", "root_rounds", "cuts", "lp_iterations", "mip_nodes", "mip_gap"):
            assert key in b.stats.extra, key


def test_infeasible_directed_order():
    """Each mandatory node is reachable from s and reaches d, but no order works."""
    G = nx.DiGraph()
    G.add_weighted_edges_from([("s", "a", 1), ("a", "d", 1), ("s", "b", 1), ("b", "d", 1)])
    sol = mustpass.solve(G, "s", "d", ["a", "b"], solver="ilp")
    assert sol.status is Status.INFEASIBLE and sol.lower_bound == math.inf
    # Needs a subtour cut: a and b can only be visited as a 2-cycle after s.
    G = nx.DiGraph()
    G.add_weighted_edges_from([("s", "a", 1), ("a", "b", 1), ("b", "a", 1), ("s", "c", 1),
                               ("c", "d", 1), ("a", "d", 5), ("b", "d", 5), ("c", "b", 1)])
    ref = mustpass.solve(G, "s", "d", ["a", "b", "c"], solver="brute")
    sol = mustpass.solve(G, "s", "d", ["a", "b", "c"], solver="ilp")
    assert sol.status is ref.status
    if ref.status is Status.OPTIMAL:
        assert sol.cost == ref.cost


# ---- time limits and bounds ------------------------------------------------------


@pytest.fixture(scope="module")
def hard():
    G = random_geometric(1000, seed=1)
    s, d, M = random_instance(G, 150, seed=1)  # > 60 s to prove on a laptop core
    return G, mustpass.compile_graph(G), s, d, M


def test_time_limit_returns_feasible_on_time(hard):
    G, cg, s, d, M = hard
    mustpass.solve(cg, s, d, M[:20], solver="ilp")  # warm-up: imports, JIT
    t = time.perf_counter()
    sol = mustpass.solve(cg, s, d, M, solver="ilp", time_limit=0.5)
    elapsed = time.perf_counter() - t
    assert elapsed < 0.5 + 2.0
    assert sol.status in (Status.FEASIBLE, Status.UNKNOWN)
    if sol.status is Status.FEASIBLE:
        mustpass.verify(G, s, d, M, sol.path, cost=sol.cost)
        assert sol.lower_bound is not None and sol.lower_bound <= sol.cost
        assert 0 <= sol.gap <= 1
        assert "time limit" in sol.message


def test_lower_bound_below_optimum_under_limits():
    """Bounds returned on time-out or round limit never exceed dp's optimum."""
    G = random_geometric(600, seed=4, directed=True, one_way=0.5)
    cg = mustpass.compile_graph(G)
    s, d, M = random_instance(G, 18, seed=3)
    opt = mustpass.solve(cg, s, d, M, solver="dp").cost
    inst = make_instance(cg, s, d, M)
    inst.closure  # noqa: B018  (build it outside the timed part)
    seen_bound = False
    for limit in (0.0, 0.002, 0.005, 0.01, 0.02, 0.05):
        res = solve_ilp(inst, deadline=time.perf_counter() + limit)
        assert res.status in (Status.OPTIMAL, Status.FEASIBLE, Status.UNKNOWN)
        if res.lower_bound is not None:
            assert res.lower_bound <= opt + 1e-6, (limit, res.lower_bound, opt)
        if res.status.has_path:
            assert res.cost >= opt - 1e-6
            assert math.isclose(res.cost, inst.closure.order_cost(res.order))
        if res.status is Status.OPTIMAL:
            assert _same(res.cost, opt)
    # Deterministic early stops: one MIP round, with and without root cuts.
    for root_cuts in (False, True):
        res = solve_ilp(inst, deadline=None, max_rounds=1, root_cuts=root_cuts)
        assert res.status in (Status.OPTIMAL, Status.FEASIBLE)
        assert res.lower_bound is not None and res.lower_bound <= opt + 1e-6
        assert res.cost >= opt - 1e-6
        if res.status is Status.FEASIBLE:
            seen_bound = True
            assert "round limit" in res.message and res.extra["rounds"] == 1
    assert seen_bound  # the weak model (no root cuts) needs more than one round here
    full = solve_ilp(inst, deadline=None)
    assert full.status is Status.OPTIMAL and _same(full.cost, opt) and _same(full.lower_bound, opt)
