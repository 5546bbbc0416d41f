"""The paper's CP planner: exact on small instances, orderings never change the
optimum, the 3 s default, limits give valid statuses, backtracks grow with the
time limit."""

from __future__ import annotations

import inspect
import math
import time

import networkx as nx
import pytest

import mustpass
from mustpass import Status
from mustpass.problem import make_instance
from mustpass.random_graphs import random_geometric, random_instance
from mustpass.search.ordering import FixedOrder, RandomOrder, ReversedOrder
from mustpass.solvers import paper

from _clocks import Ticks
from _instances import random_case


#: A backtrack limit above what the instances here need to be proved (at most about
#: 57,000, the exploration graph's): the tests stop on work done, never on the machine's speed.
PROOF_BACKTRACKS = 100_000


def _small_cases(n_cases: int, max_n: int = 10, max_k: int = 4):
    seed = 0
    while n_cases:
        G, s, d, M = random_case(seed)
        seed += 1
        if G.number_of_nodes() <= max_n and len(set(M) - {s, d}) <= max_k:
            n_cases -= 1
            yield seed - 1, G, s, d, M


@pytest.mark.parametrize("block", range(4))
def test_paper_agrees_with_dp(block):
    """200 small random instances (directed and undirected): same status and cost as dp."""
    cases = list(_small_cases(200))[block * 50 : block * 50 + 50]
    for seed, G, s, d, M in cases:
        ref = mustpass.solve(G, s, d, M, solver="dp")
        sol = mustpass.solve(G, s, d, M, solver="paper", time_limit=math.inf, backtrack_limit=PROOF_BACKTRACKS)
        assert sol.status == ref.status, seed
        if ref.status is Status.OPTIMAL:
            assert math.isclose(sol.cost, ref.cost, abs_tol=1e-9), seed
            mustpass.verify(G, s, d, M, sol.path, cost=sol.cost)


def test_cut_node_start_needs_revisits():
    """s is a cut node with mandatory nodes on both sides: the walk must pass s again
    (the paper's literal out(start) = 1 would miss this optimum)."""
    G = nx.Graph()
    G.add_weighted_edges_from([("a", "s", 1), ("s", "b", 1), ("b", "d", 1)])
    sol = mustpass.solve(G, "s", "d", ["a"], solver="paper")
    assert sol.status is Status.OPTIMAL and sol.cost == 4
    assert sol.path == ["s", "a", "s", "b", "d"]


def test_directed_petals_need_an_arc_twice():
    """A one-way entrance to two dead-end petals must be used twice: 0/1 arcs would fail."""
    G = nx.DiGraph()
    G.add_weighted_edges_from([("x", "y", 1), ("y", "p", 1), ("y", "q", 1), ("p", "x", 1), ("q", "x", 1)])
    sol = mustpass.solve(G, "x", "x", ["p", "q"], solver="paper")
    assert sol.status is Status.OPTIMAL and sol.cost == 6
    assert sol.path.count("y") == 2


@pytest.fixture(scope="module")
def terrain():
    G = random_geometric(15, seed=7, mean_degree=3.5)
    return G


@pytest.mark.parametrize("probe_path", ["follow", "dijkstra", "none"])
def test_orderings_give_the_same_optimum(terrain, probe_path):
    G = terrain
    for k, seed in ((2, 1), (3, 2), (4, 3)):
        s, d, M = random_instance(G, k, seed=seed)
        inst = make_instance(G, s, d, M)
        nbrs = list(G.neighbors(s))
        ref = mustpass.solve(G, s, d, M, solver="dp").cost
        for ordering in ["dijkstra", "nearest", "reversed", RandomOrder(seed), ReversedOrder(),
                         FixedOrder([inst.graph.index[v] for v in reversed(nbrs)])]:
            sol = mustpass.solve(G, s, d, M, solver="paper", ordering=ordering, probe_path=probe_path,
                                 time_limit=math.inf, backtrack_limit=PROOF_BACKTRACKS)
            assert sol.status is Status.OPTIMAL and sol.cost == ref, (k, ordering, probe_path)


def test_probes_agree_with_dp_on_directed_and_cut_node_cases():
    for seed, G, s, d, M in list(_small_cases(40))[::2]:
        ref = mustpass.solve(G, s, d, M, solver="dp")
        for probe_path in ("follow", "walk", "dijkstra"):
            sol = mustpass.solve(G, s, d, M, solver="paper", ordering="reversed", probe_path=probe_path,
                                 time_limit=math.inf, backtrack_limit=PROOF_BACKTRACKS)
            assert sol.status == ref.status, (seed, probe_path)
            if ref.status is Status.OPTIMAL:
                assert math.isclose(sol.cost, ref.cost, abs_tol=1e-9), (seed, probe_path)


def test_unknown_probe_path_named(terrain):
    s, d, M = random_instance(terrain, 2, seed=0)
    with pytest.raises(mustpass.SolverError, match="unknown probe_path 'astar'; known: follow, walk, dijkstra, none"):
        mustpass.solve(terrain, s, d, M, solver="paper", probe_path="astar")


def test_bad_ordering_rejected(terrain):
    s, d, M = random_instance(terrain, 2, seed=0)

    class Drops:
        def rank(self, inst, current, remaining, candidates):
            return list(candidates)[:1]

    with pytest.raises(mustpass.SolverError, match="permutation"):
        mustpass.solve(terrain, s, d, M, solver="paper", ordering=Drops())
    with pytest.raises(mustpass.SolverError, match="unknown ordering"):
        mustpass.solve(terrain, s, d, M, solver="paper", ordering="psychic")


def test_default_time_limit_is_3s(monkeypatch):
    """Without ``time_limit`` the search gets a deadline 3 s after the call; ``inf`` lifts it."""
    assert mustpass.get_solver("paper").default_time_limit == 3.0
    deadlines = []
    search = paper._search

    def spy(*args, **kwargs):
        deadlines.append(inspect.signature(search).bind(*args, **kwargs).arguments["deadline"])
        return search(*args, **kwargs)

    monkeypatch.setattr(paper, "_search", spy)
    G = nx.Graph()
    G.add_weighted_edges_from([("a", "s", 1), ("s", "b", 1), ("b", "d", 1)])
    before = time.perf_counter()
    assert mustpass.solve(G, "s", "d", ["a"], solver="paper").status is Status.OPTIMAL
    after = time.perf_counter()
    assert before + 3.0 <= deadlines[0] <= after + 3.0
    mustpass.solve(G, "s", "d", ["a"], solver="paper", time_limit=math.inf)
    assert deadlines[1] is None


def test_time_limit_gives_a_valid_status(monkeypatch):
    """Stopped by its deadline after n reads of a clock that ticks per read: a feasible
    walk no cheaper than dp's optimum, better for a later deadline, and through the
    driver a bound not above the optimum."""
    from mustpass.api import _finish

    G = random_geometric(22, seed=5, mean_degree=4)
    s, d, M = random_instance(G, 10, seed=4)
    opt = mustpass.solve(G, s, d, M, solver="dp").cost
    inst = make_instance(G, s, d, M)
    costs = []
    for n in (50, 500, 3000):
        monkeypatch.setattr(paper, "time", Ticks())
        res = paper.solve_paper(inst, deadline=float(n))
        assert res.status is Status.FEASIBLE and "time limit" in res.message, (n, res)
        sol = _finish(inst, res, "paper", "", None, True, 0.0)
        assert sol.cost >= opt - 1e-9 and sol.lower_bound <= opt + 1e-9, (n, sol.cost, sol.lower_bound, opt)
        costs.append(sol.cost)
    assert costs == sorted(costs, reverse=True) and costs[-1] < costs[0]


def test_backtracks_positive_and_monotone_in_time_limit(monkeypatch):
    G = random_geometric(22, seed=5, mean_degree=4)
    s, d, M = random_instance(G, 10, seed=3)
    inst = make_instance(G, s, d, M)
    counts = []
    for limit in (500, 2000, 6000):  # clock reads, about one per search node
        monkeypatch.setattr(paper, "time", Ticks())
        res = paper.solve_paper(inst, deadline=limit)
        assert res.status is not Status.OPTIMAL  # hard enough to time out
        counts.append(res.backtracks)
    assert counts[0] > 0
    assert counts[0] < counts[1] < counts[2]


def test_paper_reports_the_backtracks_spent_before_its_best_walk():
    """extra['backtracks_to_best']: the backtracks when the returned walk was found, at
    most all of them; the remainder is the proof."""
    import mustpass

    G = mustpass.scenario("exploration")
    seen_proof = False
    for M in (["3", "7", "11", "15"], ["2", "5", "9", "13", "17", "19"], ["1", "4", "8", "12", "16", "18", "20"]):
        sol = mustpass.solve(G, "0", "21", M, solver="paper", time_limit=math.inf, backtrack_limit=PROOF_BACKTRACKS)
        assert sol.status.value == "optimal"
        found = sol.stats.extra["backtracks_to_best"]
        assert 0 <= found <= sol.stats.backtracks
        seen_proof |= found < sol.stats.backtracks
    assert seen_proof  # some search goes on after the best walk, to prove it


def test_walk_probe_keeps_the_optimum_and_finds_a_good_walk_first():
    """probe_path='walk': the first walk found follows the heuristic walk on from the
    chosen first node, so it is near-optimal from the start; every walk is valid and a
    proof ends at the optimum (against dp), on undirected and directed graphs."""
    first = {"follow": [], "walk": []}
    proved = 0
    for seed in range(12):
        G = random_geometric(14, seed=seed, directed=seed % 3 == 0, one_way=0.2 if seed % 3 == 0 else 0.0)
        s, d, M = random_instance(G, 4, seed=seed)
        want = mustpass.solve(G, s, d, M, solver="dp")
        for probe in ("follow", "walk"):
            sol = mustpass.solve(G, s, d, M, solver="paper", probe_path=probe, time_limit=math.inf,
                                 backtrack_limit=6000)
            assert sol.cost >= want.cost - 1e-9
            if sol.status is Status.OPTIMAL:
                assert sol.cost == pytest.approx(want.cost)
                proved += probe == "walk"
            first[probe].append(sol.incumbents[0][1] / want.cost)
    assert proved >= 9
    mean = {k: sum(v) / len(v) for k, v in first.items()}
    assert mean["walk"] < 1.3 < mean["follow"], mean


def test_walk_bound_keeps_the_optimum_and_is_a_real_walk_cost():
    """walk_bound=True posts the heuristic walk's cost before the search: the proof
    still ends at dp's optimum, the bound is never below it, on small random graphs
    (directed, zero weights, ties) and float-weighted geometric ones."""
    cases = [(G, s, d, M) for _, G, s, d, M in _small_cases(40)]
    for seed in range(5):  # seed 5: a case the paper's planner does not close in 30 s with or without
        G = random_geometric(14, seed=seed, directed=seed % 2 == 1, one_way=0.2 if seed % 2 else 0.0)
        for u, v, data in G.edges(data=True):
            data["weight"] = data["weight"] / 7.0  # float weights: the scaled integer model
        cases.append((G, *random_instance(G, 4, seed=seed)))
    posted = 0
    for G, s, d, M in cases:
        ref = mustpass.solve(G, s, d, M, solver="dp")
        sol = mustpass.solve(G, s, d, M, solver="paper", walk_bound=True, time_limit=math.inf,
                             backtrack_limit=PROOF_BACKTRACKS)
        assert sol.status == ref.status
        if ref.status is Status.OPTIMAL:
            assert math.isclose(sol.cost, ref.cost, rel_tol=1e-9, abs_tol=1e-9)
            b = sol.stats.extra.get("walk_bound")
            if b is not None:
                posted += 1
                assert b >= ref.cost - 1e-6
    assert posted >= len(cases) // 2


def test_walk_bound_returns_its_walk_when_time_runs_out_first(monkeypatch):
    """Stopped before any walk under the bound (by 200 backtracks, or by its deadline
    after 50 reads of a clock that ticks per read): the bounding walk itself comes back
    (feasible, a valid walk through every mandatory node), never nothing."""
    from _instances import check_solution

    G = random_geometric(60, seed=5)
    s, d, M = random_instance(G, 12, seed=5)
    sol = mustpass.solve(G, s, d, M, solver="paper", walk_bound=True, time_limit=math.inf, backtrack_limit=200)
    assert sol.status is Status.FEASIBLE and "bounding heuristic walk" in sol.message
    check_solution(G, s, d, M, sol)
    assert sol.cost == pytest.approx(sol.stats.extra["walk_bound"])
    plain = mustpass.solve(G, s, d, M, solver="paper", time_limit=math.inf, backtrack_limit=200)
    assert plain.cost > sol.cost  # the paper's first walks are far worse here
    inst = make_instance(G, s, d, M)
    monkeypatch.setattr(paper, "time", Ticks())
    res = paper.solve_paper(inst, deadline=50.0, walk_bound=True)
    assert res.status is Status.FEASIBLE and "time limit" in res.message and "bounding heuristic walk" in res.message
    assert res.cost == pytest.approx(sol.cost)


def test_backtrack_limit_stops_the_search_reproducibly():
    """``backtrack_limit``: stopped at (just past: the open nodes fail as it unwinds) the
    limit with the walk found so far, the same backtracks and walk on every run, more
    backtracks for a larger limit; an instance proved within it is proved as without;
    a bad value is refused in one line."""
    G = random_geometric(22, seed=5, mean_degree=4)
    s, d, M = random_instance(G, 10, seed=3)
    opt = mustpass.solve(G, s, d, M, solver="dp").cost
    runs = [mustpass.solve(G, s, d, M, solver="paper", time_limit=math.inf, backtrack_limit=limit)
            for limit in (200, 200, 2000)]
    a, b, c = runs
    for r, limit in zip(runs, (200, 200, 2000)):
        assert r.status is Status.FEASIBLE and r.message == "backtrack limit reached"
        assert limit <= r.stats.backtracks < limit + 200
        assert r.stats.extra["backtrack_limit_reached"] and not r.stats.extra["timed_out"]
        assert r.cost >= opt - 1e-9 and (r.lower_bound is None or r.lower_bound <= opt + 1e-9)
    assert (a.stats.backtracks, a.cost, a.path) == (b.stats.backtracks, b.cost, b.path)
    assert c.stats.backtracks > a.stats.backtracks and c.cost <= a.cost
    s2, d2, M2 = random_instance(G, 3, seed=1)
    free = mustpass.solve(G, s2, d2, M2, solver="paper", time_limit=math.inf, backtrack_limit=PROOF_BACKTRACKS)
    capped = mustpass.solve(G, s2, d2, M2, solver="paper", time_limit=math.inf,
                            backtrack_limit=free.stats.backtracks + 50)
    assert free.status is capped.status is Status.OPTIMAL and capped.cost == free.cost
    for bad in (0, -3, 2.5, True):
        with pytest.raises(mustpass.MustpassError, match="backtrack_limit must be a positive integer"):
            mustpass.solve(G, s, d, M, solver="paper", backtrack_limit=bad)
