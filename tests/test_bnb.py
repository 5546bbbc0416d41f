"""bnb: agreement with brute and dp, any ordering gives the same optimum, limits
give feasible/unknown with a valid bound."""

from __future__ import annotations

import math

import pytest

import mustpass
from mustpass import Status
from mustpass.random_graphs import random_geometric, random_instance
from mustpass.search.ordering import RandomOrder, ReversedOrder

from _instances import random_case


@pytest.mark.parametrize("block", range(6))
def test_bnb_agrees_with_brute(block):
    for seed in range(block * 50, block * 50 + 50):
        G, s, d, M = random_case(seed)
        ref = mustpass.solve(G, s, d, M, solver="brute")
        sol = mustpass.solve(G, s, d, M, solver="bnb")
        assert sol.status == ref.status, seed
        if ref.status is Status.OPTIMAL:
            assert math.isclose(sol.cost, ref.cost, abs_tol=1e-9), seed
            mustpass.verify(G, s, d, M, sol.path, cost=sol.cost)


@pytest.mark.parametrize("directed", [False, True])
def test_bnb_agrees_with_dp_beyond_brute(directed):
    G = random_geometric(400, seed=21, directed=directed, one_way=0.4 if directed else 0.0)
    cg = mustpass.compile_graph(G)
    for k in (10, 12, 14, 16):
        for seed in range(3):
            s, d, M = random_instance(G, k, seed=100 * k + seed)
            a = mustpass.solve(cg, s, d, M, solver="bnb")
            b = mustpass.solve(cg, s, d, M, solver="dp")
            assert a.status is Status.OPTIMAL and a.cost == b.cost, (k, seed)


def test_bnb_closed_walks_and_random_inner_order():
    G = random_geometric(200, seed=4)
    for k in (6, 11):
        s, _, M = random_instance(G, k, seed=k)
        ref = mustpass.solve(G, s, s, M, solver="dp").cost
        for opts in ({}, {"inner": "random", "seed": 3}, {"ordering": RandomOrder(5)},
                     {"ordering": ReversedOrder()}, {"ordering": "reversed", "inner": "random"}):
            assert mustpass.solve(G, s, s, M, solver="bnb", **opts).cost == ref, opts


def test_bnb_time_limit_bound_is_valid():
    G = random_geometric(1000, seed=8)
    cg = mustpass.compile_graph(G)
    s, d, M = random_instance(G, 18, seed=3)
    opt = mustpass.solve(cg, s, d, M, solver="dp").cost
    sol = mustpass.solve(cg, s, d, M, solver="bnb", time_limit=1e-4, subgradient_iters=5)
    assert sol.status in (Status.FEASIBLE, Status.OPTIMAL)
    assert sol.lower_bound <= opt + 1e-9 <= sol.cost + 1e-9



def test_bnb_stopped_on_a_large_instance_keeps_its_bound_below_its_walk(monkeypatch):
    """250 mandatory nodes, stopped after n reads of a clock that ticks per read: the
    engine's own bound (before the driver clamps it) never exceeds its walk's cost,
    and the walk is the incumbent it reports."""
    from mustpass.problem import make_instance
    from mustpass.solvers import bnb

    class Ticks:
        now = 0.0

        def perf_counter(self) -> float:
            self.now += 1.0
            return self.now

    G = random_geometric(1000, seed=8)
    s, d, M = random_instance(G, 250, seed=1)
    inst = make_instance(G, s, d, M)
    inst.closure  # noqa: B018
    bounds = 0
    for n in (6, 12, 40):
        monkeypatch.setattr(bnb, "time", Ticks())
        res = bnb.solve_bnb(inst, deadline=float(n))
        assert res.status is Status.FEASIBLE, (n, res)
        assert math.isclose(res.cost, inst.closure.order_cost(res.order))
        if res.lower_bound is not None:
            bounds += 1
            assert res.lower_bound <= res.cost + 1e-9, (n, res.lower_bound, res.cost)
        assert res.extra["incumbents"] >= 1 and math.isclose(res.incumbents[-1][1], res.cost)
    assert bounds, "a stopped run reports a bound"


def test_bnb_counters():
    G = random_geometric(300, seed=9)
    s, d, M = random_instance(G, 25, seed=2)
    sol = mustpass.solve(G, s, d, M, solver="bnb")
    ex = sol.stats.extra
    assert sol.status is Status.OPTIMAL
    for key in ("nodes", "pruned", "incumbents", "time_to_first_incumbent_s", "root_bound"):
        assert key in ex
    assert ex["root_bound"] <= sol.cost + 1e-6
