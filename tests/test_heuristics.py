"""The incumbent heuristic: three start orders, local search from each, the cheapest kept."""

from __future__ import annotations

import math
import time

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from mustpass.data.oracle import fresh_instances
from mustpass.problem import make_instance
from mustpass.scenarios import scenario
from mustpass.search.heuristics import (heuristic_order, improve_order, iterated_order, nearest_neighbour_order,
                                        order_cost, start_orders)

import _oracle


def _brute(D: np.ndarray) -> float:
    """The optimum over the matrix by the independent oracle (no mustpass code)."""
    return _oracle.matrix_optimum(D.tolist())


def test_start_orders_on_a_line():
    """Terminals on a line at 0 (start), 1, 4, 2, 9 (end), 6: forwards nearest neighbour
    goes 0 -> 1 -> 2 -> 4 -> 6; backwards from 9 it picks 6, 4, 2, 1; insertion takes
    6 first (farthest from the start), then 4, 2, 1, each in its cheapest gap."""
    x = np.array([0.0, 1.0, 4.0, 2.0, 6.0, 9.0])
    D = np.abs(x[:, None] - x[None])
    fwd, bwd, ins = start_orders(D)
    assert fwd == [0, 1, 3, 2, 4, 5] == nearest_neighbour_order(D)
    assert bwd == [0, 1, 3, 2, 4, 5]
    assert ins == [0, 1, 3, 2, 4, 5]
    # ties: two terminals at the same point 6 are inserted lowest first (1), then 2 into
    # the earliest of its two cheapest gaps (both lengthen the walk by 0)
    x = np.array([0.0, 6.0, 6.0, 9.0])
    assert start_orders(np.abs(x[:, None] - x[None]))[2] == [0, 2, 1, 3]
    # asymmetric: the backwards walk reads D[j, cur] (distances *to* the last placed)
    D = np.array([[0, 1, 5, 9], [9, 0, 1, 1], [9, 9, 0, 2], [9, 9, 0.5, 0]], dtype=float)
    fwd, bwd, ins = start_orders(D)
    assert fwd == [0, 1, 2, 3]
    assert bwd == [0, 2, 1, 3]  # 1 is nearest *to* the end (1 against 2), though 2 is nearest *from* it
    assert ins == [0, 1, 2, 3]  # 2 is farther from the start: inserted first, then 1 before it


def test_backwards_start_differs_where_forwards_is_greedy():
    """Terminal 1 lies behind the start, terminal 2 near the end. Made cheap to reach
    first, terminal 2 lures forwards nearest neighbour, which then walks back for 1
    and on to the end; built backwards from the end, the walk takes 1 first."""
    # points: start 0 at 0, terminal 1 at -1, terminal 2 at 5, end 3 at 6
    x = np.array([0.0, -1.0, 5.0, 6.0])
    D = np.abs(x[:, None] - x[None])
    fwd, bwd, ins = start_orders(D)
    assert fwd == [0, 1, 2, 3] and bwd == [0, 1, 2, 3]
    D2 = D.copy()
    D2[0, 2] = 0.5  # now forwards goes to b first, then back to a, then to the end
    fwd, bwd, _ = start_orders(D2)
    assert fwd == [0, 2, 1, 3]
    assert bwd == [0, 1, 2, 3]  # 2 is nearest to the end, 1 is left for the first place
    assert order_cost(D2, bwd) == 8.0 and order_cost(D2, fwd) == 13.5
    assert heuristic_order(D2) == [0, 1, 2, 3]


_points = st.integers(4, 8).flatmap(lambda T: st.lists(st.tuples(st.floats(0, 100), st.floats(0, 100)),
                                                       min_size=T, max_size=T))


@settings(max_examples=150, deadline=None)
@given(_points, st.booleans(), st.integers(0, 2**31 - 1))
def test_heuristic_is_a_walk_no_worse_than_any_start_and_not_below_the_optimum(pts, skew, seed):
    P = np.array(pts)
    D = np.sqrt(((P[:, None] - P[None]) ** 2).sum(-1))
    if skew:  # asymmetric costs (directed graphs)
        D = D * np.random.default_rng(seed).uniform(0.5, 2.0, D.shape)
        np.fill_diagonal(D, 0.0)
    T = D.shape[0]
    order = heuristic_order(D)
    assert order[0] == 0 and order[-1] == T - 1 and sorted(order) == list(range(T))
    cost = order_cost(D, order)
    assert math.isclose(cost, _oracle.matrix_order_cost(D.tolist(), order), rel_tol=1e-12)
    for start in start_orders(D):
        assert start[0] == 0 and start[-1] == T - 1 and sorted(start) == list(range(T))
        assert cost <= order_cost(D, improve_order(D, start)) + 1e-9
    assert cost >= _brute(D) - 1e-9


def test_a_passed_deadline_leaves_the_nearest_neighbour_order():
    rng = np.random.default_rng(3)
    P = rng.random((30, 2))
    D = np.sqrt(((P[:, None] - P[None]) ** 2).sum(-1))
    assert heuristic_order(D, deadline=time.perf_counter() - 1.0) == nearest_neighbour_order(D)
    assert order_cost(D, heuristic_order(D)) < order_cost(D, nearest_neighbour_order(D))


def test_unreachable_pairs_are_avoided():
    """Forwards nearest neighbour walks into a dead end (from terminal 1 only the end can
    be reached); the walk returned puts terminal 1 last, where it can be walked."""
    inf = math.inf
    D = np.array([[0, 1, 3, 9], [inf, 0, inf, 1], [inf, 1, 0, 2], [inf, inf, inf, 0]], dtype=float)
    assert math.isinf(order_cost(D, nearest_neighbour_order(D)))
    order = heuristic_order(D)
    assert order == [0, 2, 1, 3] and order_cost(D, order) == 5.0


def test_more_optimal_walks_on_the_scenarios_than_one_start():
    """On 60 maneuver instances with |M| = 9 (the paper's largest), the multi-start walk
    is optimal at least as often as nearest neighbour and local search from it, never
    dearer on any instance, and optimal on at least 50."""
    G = scenario("maneuver")
    one = multi = 0
    for x in fresh_instances(G, 60, "longest", (9, 9), seed=5):
        D = make_instance(G, x.start, x.end, list(x.mandatory)).closure.dist
        opt = _oracle.optimum(G, x.start, x.end, list(x.mandatory))
        single = order_cost(D, improve_order(D, nearest_neighbour_order(D)))
        best = order_cost(D, heuristic_order(D))
        assert opt - 1e-9 <= best <= single + 1e-9
        one += math.isclose(single, opt)
        multi += math.isclose(best, opt)
    assert multi >= one and multi >= 50, (one, multi)


@settings(max_examples=150, deadline=None)
@given(st.integers(5, 9).flatmap(lambda T: st.lists(st.tuples(st.floats(0, 100), st.floats(0, 100)),
                                                    min_size=T, max_size=T)), st.booleans(),
       st.integers(0, 2**31 - 1))
def test_iterated_search_keeps_the_ends_is_never_worse_and_is_2_opt_optimal(pts, closed, seed):
    """Up to 9 terminals every other one is a neighbour, so the descent's stop is exact: no reversal
    of a stretch between the fixed ends shortens the walk (checked by brute force); a closed walk
    (the end a copy of the start) as well."""
    P = np.array(pts)
    if closed:
        P[-1] = P[0]
    D = np.sqrt(((P[:, None] - P[None]) ** 2).sum(-1))
    T = D.shape[0]
    first = heuristic_order(D)
    rng = np.random.default_rng(seed)
    start = [0, *rng.permutation(np.arange(1, T - 1)).tolist(), T - 1]
    for order in (first, start):
        got = iterated_order(D, order, time.perf_counter() + 0.05, seed=seed % 1000)
        assert got[0] == 0 and got[-1] == T - 1 and sorted(got) == list(range(T))
        cost = order_cost(D, got)
        assert cost <= order_cost(D, order) + 1e-9 and cost >= _brute(D) - 1e-9
        for i in range(1, T - 2):
            for j in range(i + 1, T - 1):
                rev = got[:i] + got[i:j + 1][::-1] + got[j + 1:]
                assert order_cost(D, rev) >= cost - 1e-9, (got, i, j)


def test_iterated_search_improves_a_large_walk_within_its_deadline():
    rng = np.random.default_rng(7)
    P = rng.random((300, 2))
    D = np.sqrt(((P[:, None] - P[None]) ** 2).sum(-1))
    first = heuristic_order(D)
    iterated_order(D, first, time.perf_counter())  # the kernels loaded
    t = time.perf_counter()
    got = iterated_order(D, first, t + 0.3)
    assert time.perf_counter() - t < 5.0  # the deadline stops it (a generous bound for a loaded machine)
    assert sorted(got) == list(range(300)) and got[0] == 0 and got[-1] == 299
    assert order_cost(D, got) < 0.99 * order_cost(D, first)
