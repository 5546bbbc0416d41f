"""Precedence in the ``bnb`` and ``ilp`` solvers: the optimum of the brute-force oracle, or its proof that none exists.

Random missions (directed and undirected graphs, cheapest-path and direct legs, precedence chains,
DAGs and cycles, some with the start or the end in a pair, some with a budget) are solved by
``bnb``, ``ilp`` and ``dp`` through :func:`mustpass.solve`; each answer is checked against
``_mission_oracle`` (nothing of mustpass) and every walk against :func:`mustpass.verify` with its
constraints. The engines are also handed the index-based problem straight (``_mission_build``), and
the constraints they do not take are refused by name.
"""

from __future__ import annotations

import math
import random
import time

import networkx as nx
import pytest

import mustpass
from mustpass import Status
from mustpass.errors import MustpassError, SolverError
from mustpass.missions import ConstraintError
from mustpass.solvers.registry import get_solver

from _mission_build import build_mission
from _mission_oracle import mission_oracle

ENGINES = ("bnb", "ilp")
CASES = 400


def _graph(rng: random.Random, directed: bool, legs: str) -> nx.Graph:
    """A strongly connected graph on 6-11 nodes; for direct legs a dense one (most pairs an arc)."""
    n = rng.randint(6, 11)
    G: nx.Graph = nx.DiGraph() if directed else nx.Graph()
    G.add_nodes_from(range(n))
    order = list(range(n))
    rng.shuffle(order)
    for u, v in zip(order, order[1:] + order[:1]):
        G.add_edge(u, v, weight=rng.randint(1, 20))
    extra = rng.randint(n * (n - 1) // 2, n * (n - 1)) if legs == "direct" else rng.randint(n // 2, 2 * n)
    for _ in range(extra):
        u, v = rng.sample(range(n), 2)
        G.add_edge(u, v, weight=rng.randint(1, 20))
    return G


def _precedence(rng: random.Random, s: int, end: int, mandatory: list[int]) -> tuple[list[tuple[int, int]], str]:
    """Pairs over the waypoints, of one of five shapes (``none`` only with direct legs)."""
    way = [v for v in mandatory if v != s]
    shape = rng.choice(["chain", "dag", "dag", "cycle", "ends"])
    pairs: list[tuple[int, int]] = []
    if len(way) < 2:
        shape = "ends"
    if shape == "chain":
        seq = rng.sample(way, rng.randint(2, len(way)))
        pairs = list(zip(seq, seq[1:]))
    elif shape == "dag":
        rank = rng.sample(way, len(way))
        for i in range(len(rank)):
            for j in range(i + 1, len(rank)):
                if rng.random() < 0.35:
                    pairs.append((rank[i], rank[j]))
    elif shape == "cycle":
        seq = rng.sample(way, rng.randint(2, len(way)))
        pairs = list(zip(seq, seq[1:])) + [(seq[-1], seq[0])]
    else:  # the start or the end in a pair
        if way:
            pairs.append((s, rng.choice(way)))
        if [v for v in way if v != end]:
            pairs.append((rng.choice([v for v in way if v != end]), end))
        if way and rng.random() < 0.2:  # nothing can follow the end: infeasible unless the end is the start
            pairs.append((end, rng.choice(way)))
    return pairs, shape


def mission(seed: int) -> tuple[nx.Graph, int, int, list[int], dict]:
    """A random precedence mission ``(G, s, end, mandatory, keywords)``."""
    rng = random.Random(71_000 + seed)
    directed = rng.random() < 0.5
    legs = rng.choice(["shortest", "direct"])
    G = _graph(rng, directed, legs)
    nodes = list(G)
    s = rng.choice(nodes)
    end = rng.choice(nodes)
    others = [v for v in nodes if v not in (s, end)]
    mandatory = rng.sample(others, rng.randint(2, min(7, len(others))))
    if rng.random() < 0.1:
        mandatory.append(end)
    pairs, _ = _precedence(rng, s, end, mandatory)
    kw: dict = {"precedence": pairs, "legs": legs}
    if legs == "direct" and rng.random() < 0.15:
        kw["precedence"] = []
    if rng.random() < 0.25:
        value, _ = mission_oracle(G, s, end, mandatory, precedence=pairs, legs=legs)
        if value is not None:
            kw["budget"] = value + rng.choice([-1, 0, 0, 3])
    return G, s, end, mandatory, kw


def _check(G: nx.Graph, s: int, end: int, mandatory: list[int], kw: dict, sol: mustpass.Solution,
           expect: float | None, solver: str) -> None:
    if expect is None:
        assert sol.status is Status.INFEASIBLE, (solver, sol.status, sol.cost, sol.message)
        assert sol.message
        return
    assert sol.status is Status.OPTIMAL, (solver, sol.status, sol.message)
    assert math.isclose(sol.cost, expect, abs_tol=1e-9), (solver, sol.cost, expect)
    assert sol.lower_bound == sol.cost
    walked = mustpass.verify(G, s, end, mandatory, sol.path, precedence=kw["precedence"],
                             budget=kw.get("budget"), schedule=sol.schedule)
    assert math.isclose(walked, expect, abs_tol=1e-9)
    if kw["legs"] == "direct":  # single arcs between served waypoints: the walk visits each once at most
        assert len(sol.path) <= len(set(mandatory) | {s, end}) + 1


@pytest.mark.parametrize("block", range(8))
def test_engines_match_the_oracle(block: int) -> None:
    """bnb, ilp and dp reach the oracle's optimum, or prove infeasible where it finds no walk."""
    shapes_seen = set()
    for seed in range(block * CASES // 8, (block + 1) * CASES // 8):
        G, s, end, mandatory, kw = mission(seed)
        expect, _ = mission_oracle(G, s, end, mandatory, **kw)
        for solver in (*ENGINES, "dp"):
            try:
                sol = mustpass.solve(G, s, end, mandatory, solver=solver, **kw)
            except ConstraintError as e:  # the driver's own proof: a forced leg that no arc makes
                assert expect is None and "legs='direct'" in str(e), (solver, seed, e)
                continue
            _check(G, s, end, mandatory, kw, sol, expect, solver)
        shapes_seen.add((G.is_directed(), kw["legs"], expect is None, "budget" in kw))
    assert len(shapes_seen) >= 4  # the block mixes the kinds


def test_the_blocks_cover_every_kind() -> None:
    """Over the cases: both graph kinds and leg kinds, infeasible ones (cycles among them), budgets."""
    kinds = set()
    cycles = 0
    for seed in range(CASES):
        G, s, end, mandatory, kw = mission(seed)
        expect, _ = mission_oracle(G, s, end, mandatory, **kw)
        kinds.add((G.is_directed(), kw["legs"]))
        pairs = kw["precedence"]
        cycles += any((b, a) in pairs or len(pairs) > 1 and pairs[-1][1] == pairs[0][0] for a, b in pairs[:1])
        kinds.add(("infeasible" if expect is None else "feasible",))
        if "budget" in kw:
            kinds.add(("budget", expect is None))
    assert {(d, l) for d in (True, False) for l in ("shortest", "direct")} <= kinds
    assert {("infeasible",), ("feasible",), ("budget", True), ("budget", False)} <= kinds
    assert cycles >= 10


def test_engines_on_the_problem_match_the_oracle() -> None:
    """The engines' ``mission_run`` on the index-based problem built apart from mustpass: the
    oracle's value, a walk that ``evaluate_order`` accepts, or a proof of infeasibility."""
    from mustpass.solvers.missions.problem import evaluate_order

    variants = [("bnb", {}), ("bnb", {"heuristic": False}), ("ilp", {}), ("ilp", {"formulation": "directed"}),
                ("ilp", {"root_cuts": False, "heuristic": False}),
                ("ilp", {"positions": False, "root_cuts": False, "heuristic": False}),
                ("ilp", {"reduced_cost_fixing": False, "formulation": "directed", "positions": False,
                         "heuristic": False})]
    cut = {"symmetric": 0, "directed": 0}
    for seed in range(80):
        G, s, end, mandatory, kw = mission(1000 + seed)
        problem, _ = build_mission(G, s, end, mandatory, **kw)
        expect, _ = mission_oracle(G, s, end, mandatory, **kw)
        for name, options in variants:
            if options.get("positions") is False and not G.is_directed() and kw["legs"] == "shortest":
                options = {**options, "formulation": "symmetric"}  # the cut loop on the symmetric model
            res = get_solver(name).mission_run(problem, deadline=None, **options)
            if res.extra.get("precedence_cuts"):
                cut[res.extra["model"]] += 1
            if expect is None:
                assert res.status == "infeasible", (name, options, seed, res)
                continue
            assert res.status == "optimal", (name, options, seed, res)
            check = evaluate_order(problem, res.order)
            assert check.feasible, (name, options, seed, check.reason)
            assert math.isclose(check.value, expect, abs_tol=1e-9) and math.isclose(res.value, expect, abs_tol=1e-9)
    assert cut["symmetric"] >= 5 and cut["directed"] >= 20, cut  # the precedence cuts were needed


def _geometric(seed: int, n: int, k: int, directed: bool) -> tuple[nx.Graph, int, int, list[int], list]:
    rng = random.Random(seed)
    G0 = nx.random_geometric_graph(n, 0.3, seed=seed)
    G0 = G0.subgraph(max(nx.connected_components(G0), key=len)).copy()
    G: nx.Graph = nx.DiGraph() if directed else nx.Graph()
    for u, v in G0.edges:
        (x1, y1), (x2, y2) = G0.nodes[u]["pos"], G0.nodes[v]["pos"]
        w = round(1000 * math.hypot(x1 - x2, y1 - y2)) + 1
        G.add_edge(u, v, weight=w)
        if directed:
            G.add_edge(v, u, weight=w + rng.randint(0, 50))
    nodes = sorted(G)
    s, end, *mand = rng.sample(nodes, k + 2)
    rank = rng.sample(mand, len(mand))
    pairs = [(rank[i], rank[j]) for i in range(len(rank)) for j in range(i + 1, len(rank)) if rng.random() < 0.08]
    return G, s, end, mand, pairs


@pytest.mark.parametrize("directed", [False, True])
def test_engines_agree_with_dp_at_k_10(directed: bool) -> None:
    """Beyond the oracle's reach: bnb, ilp and dp find the same optimum on geometric graphs."""
    for seed in range(3):
        G, s, end, mand, pairs = _geometric(500 + seed, 60, 10, directed)
        costs = {}
        for solver, options in (*((e, {}) for e in ENGINES), ("bnb", {"heuristic": False}), ("dp", {})):
            sol = mustpass.solve(G, s, end, mand, solver=solver, precedence=pairs, **options)
            assert sol.status is Status.OPTIMAL, (solver, sol.message)
            mustpass.verify(G, s, end, mand, sol.path, precedence=pairs, schedule=sol.schedule)
            costs[solver, bool(options)] = sol.cost
        assert len(set(costs.values())) == 1, costs


@pytest.mark.parametrize("solver", ENGINES)
def test_a_precedence_cycle_is_infeasible(solver: str) -> None:
    G = nx.cycle_graph(6)
    nx.set_edge_attributes(G, 1, "weight")
    sol = mustpass.solve(G, 0, 3, [1, 2, 4], solver=solver, precedence=[(1, 2), (2, 4), (4, 1)])
    assert sol.status is Status.INFEASIBLE
    assert "cycle" in sol.message and "node 1" in sol.message
    # a cycle the problem states itself (no reduction by the driver): the engine proves it
    from mustpass.solvers.missions.problem import problem_from_matrix

    p = problem_from_matrix([[0, 1, 1, 1], [1, 0, 1, 1], [1, 1, 0, 1], [1, 1, 1, 0]], mandatory=[1, 2],
                            precedence=[(1, 2), (2, 1)])
    assert get_solver(solver).mission_run(p, deadline=None).status == "infeasible"


@pytest.mark.parametrize("solver", ENGINES)
def test_a_budget_below_the_optimum_is_infeasible(solver: str) -> None:
    G = nx.path_graph(5)
    nx.set_edge_attributes(G, 2, "weight")
    ok = mustpass.solve(G, 0, 4, [1, 3], solver=solver, precedence=[(3, 1)], budget=16)
    assert ok.status is Status.OPTIMAL and ok.cost == 16 and ok.served == [3, 1]
    sol = mustpass.solve(G, 0, 4, [1, 3], solver=solver, precedence=[(3, 1)], budget=15)
    assert sol.status is Status.INFEASIBLE and "budget" in sol.message


@pytest.mark.parametrize("solver", ENGINES)
@pytest.mark.parametrize("keywords, name", [
    ({"time_windows": {2: (0, 9)}}, "time_windows"),
    ({"service_time": {2: 1}}, "service_time"),
    ({"optional": {3: 5.0}}, "optional"),
    ({"objective": "arrival"}, "objective"),
])
def test_other_constraints_are_refused_by_name(solver: str, keywords: dict, name: str) -> None:
    G = nx.path_graph(5)
    nx.set_edge_attributes(G, 1, "weight")
    with pytest.raises(MustpassError, match=f"{solver}.*{name}"):
        mustpass.solve(G, 0, 4, [2], solver=solver, precedence=[(0, 2)], **keywords)
    with pytest.raises(MustpassError, match=f"{solver}.*open end"):
        mustpass.solve(G, 0, None, [2], solver=solver, precedence=[(0, 2)])


@pytest.mark.parametrize("solver", ENGINES)
def test_the_engine_refuses_windows_handed_to_it(solver: str) -> None:
    """Called straight, the engine names what it does not take (one line, no traceback of its own)."""
    from mustpass.solvers.missions.problem import problem_from_matrix

    p = problem_from_matrix([[0, 1, 2], [1, 0, 1], [2, 1, 0]], mandatory=[1], windows={1: (0, 5)})
    with pytest.raises(SolverError, match=f"'{solver}' does not take time_windows"):
        get_solver(solver).mission_run(p, deadline=None)


@pytest.mark.parametrize("solver", ENGINES)
def test_a_deadline_gives_a_walk_or_a_bound(solver: str) -> None:
    """Stopped at once: ``feasible`` with a walk that meets the precedences, or ``unknown``; any
    bound is below the optimum."""
    from mustpass.solvers.missions.problem import evaluate_order

    G, s, end, mand, pairs = _geometric(900, 80, 14, True)
    problem, _ = build_mission(G, s, end, mand, precedence=pairs)
    best = get_solver("dp").mission_run(problem, deadline=None)
    assert best.status == "optimal"
    res = get_solver(solver).mission_run(problem, deadline=time.perf_counter() + 0.02)
    assert res.status in ("feasible", "unknown", "optimal")
    if res.order is not None:
        assert evaluate_order(problem, res.order).feasible
    if res.bound is not None:
        assert res.bound <= best.value + 1e-6


def test_the_specs_declare_precedence() -> None:
    for name in ENGINES:
        spec = get_solver(name)
        assert {"precedence", "legs", "budget"} <= spec.constraints
        assert not spec.constraints & {"time_windows", "service_time", "optional", "objective", "open_end"}


@pytest.mark.parametrize("solver", (*ENGINES, "dp"))
def test_a_budget_met_up_to_float_rounding(solver: str) -> None:
    """0.1 + 0.2 + 0.3 sums to just over 0.6: the walk meets a budget of 0.6, as ``evaluate_order`` says."""
    G = nx.Graph()
    G.add_weighted_edges_from([(0, 1, 0.1), (1, 2, 0.2), (2, 3, 0.3)])
    sol = mustpass.solve(G, 0, 3, [1, 2], solver=solver, precedence=[(1, 2)], budget=0.6)
    assert sol.status is Status.OPTIMAL and sol.served == [1, 2]
