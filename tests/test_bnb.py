"""bnb: agreement with brute and dp, any ordering gives the same optimum, limits
give feasible/unknown with a valid bound."""

from __future__ import annotations

import math
import time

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
    big_s, big_d, big_M = random_instance(G, 250, seed=1)
    t = time.perf_counter()
    sol = mustpass.solve(cg, big_s, big_d, big_M, solver="bnb", time_limit=0.5)
    assert time.perf_counter() - t < 0.5 + 1.5
    assert sol.status in (Status.FEASIBLE, Status.OPTIMAL)
    assert sol.lower_bound <= sol.cost
    assert sol.stats.extra["incumbents"] >= 1 and sol.incumbents


def test_bnb_counters():
    G = random_geometric(300, seed=9)
    s, d, M = random_instance(G, 25, seed=2)
    sol = mustpass.solve(G, s, d, M, solver="bnb")
    ex = sol.stats.extra
    assert sol.status is Status.OPTIMAL
    for key in ("nodes", "pruned", "incumbents", "time_to_first_incumbent_s", "root_bound"):
        assert key in ex
    assert ex["root_bound"] <= sol.cost + 1e-6
