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

import _oracle
from _instances import check_solution as _check, infeasible_case, random_case, reaches_engine


def _same(a: float, b: float) -> bool:
    return math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-9)


@pytest.mark.parametrize("block", range(4))
def test_agreement_random(block):
    """300 random instances (directed or not, closed walks, ties, zero and float
    weights, infeasible ones): ilp equals the independent oracle and dp, status and
    cost; where the instance reaches the engine, ilp's own bound (before the driver
    clamps it) is not above the optimum, and its infeasibility is its own proof."""
    for seed in range(block * 75, block * 75 + 75):
        G, s, d, M = random_case(seed)
        opt = _oracle.optimum(G, s, d, M)
        dp = mustpass.solve(G, s, d, M, solver="dp")
        sol = mustpass.solve(G, s, d, M, solver="ilp")
        _check(G, s, d, M, sol, opt)
        assert sol.status is dp.status is (Status.OPTIMAL if math.isfinite(opt) else Status.INFEASIBLE), seed
        if sol.status is Status.OPTIMAL:
            assert _same(sol.cost, dp.cost), seed
        if reaches_engine(G, s, d, M):
            res = solve_ilp(make_instance(G, s, d, M), deadline=None)
            assert res.status is sol.status, seed
            assert res.lower_bound <= opt + _oracle.tolerance(opt), (seed, res.lower_bound, opt)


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
    res = solve_ilp(make_instance(G, "s", "d", ["a", "b"]), deadline=None)
    assert res.status is Status.INFEASIBLE and res.lower_bound == math.inf
    for seed in range(20):  # larger ones, past the driver's pairwise check
        G2, s, d, M = infeasible_case(seed)
        res = solve_ilp(make_instance(G2, s, d, M), deadline=None)
        assert res.status is Status.INFEASIBLE and res.lower_bound == math.inf, seed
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


def test_time_limit_returns_feasible(hard):
    """150 mandatory nodes, stopped by one MIP round (no clock): a walk that verifies,
    with the engine's own bound (before the driver clamps it) not above its cost, and
    through the driver a gap between 0 and 1."""
    from mustpass.api import _finish

    G, cg, s, d, M = hard
    inst = make_instance(cg, s, d, M)
    res = solve_ilp(inst, deadline=None, max_rounds=1)
    assert res.status is Status.FEASIBLE and "round limit" in res.message, res
    assert res.lower_bound is not None and res.lower_bound <= res.cost + 1e-9, (res.lower_bound, res.cost)
    sol = _finish(inst, res, "ilp", "", None, True, 0.0)
    mustpass.verify(G, s, d, M, sol.path, cost=sol.cost)
    assert 0 <= sol.gap <= 1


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
