"""The ``bac`` engine (SCIP branch and cut): optima against ``dp`` on random small
instances (directed and undirected, zero weights, ties, float weights), the priced
root and reduced-cost elimination forced on small closures, infeasible directed
instances, raw bounds under a deadline never above the optimum, and TSPLIB files."""

from __future__ import annotations

import csv
import itertools
import math
import random
import time

import networkx as nx
import pytest

import mustpass
from mustpass import Status
from mustpass.problem import make_instance
from mustpass.random_graphs import random_geometric, random_instance
from mustpass.solvers.registry import BUILTIN, BUILTIN_TRAITS, get_solver

pytest.importorskip("pyscipopt")


def _case(seed: int) -> tuple[nx.Graph, int, int, list[int]]:
    rng = random.Random(seed)
    n = rng.randint(5, 16)
    directed = rng.random() < 0.45
    style = rng.choice(["ties", "zeros", "float", "wide"])
    G: nx.Graph = nx.DiGraph() if directed else nx.Graph()
    G.add_nodes_from(range(n))
    for u in range(n):  # a ring keeps every node reachable
        G.add_edge(u, (u + 1) % n, weight=rng.randint(1, 9))
        if directed:
            G.add_edge((u + 1) % n, u, weight=rng.randint(1, 9))
    for _ in range(rng.randint(0, 3 * n)):
        u, v = rng.randrange(n), rng.randrange(n)
        if u == v:
            continue
        w: float = {"ties": rng.choice([1, 2]), "zeros": rng.choice([0, 0, 1, 3]),
                    "float": round(rng.uniform(0.1, 5.0), 3), "wide": rng.randint(1, 1000)}[style]
        G.add_edge(u, v, weight=w)
    s = rng.randrange(n)
    d = s if rng.random() < 0.3 else rng.randrange(n)
    k = rng.randint(1, min(9, n))
    M = rng.sample(range(n), k)
    return G, s, d, M


def _same(a: float, b: float) -> bool:
    return math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-6)


def test_registered_and_traits_match():
    assert "bac" in BUILTIN
    spec = get_solver("bac")
    assert spec.exact and spec.anytime and spec.estimate is None
    assert BUILTIN_TRAITS["bac"] is None  # auto never picks it without a calibration model


@pytest.mark.parametrize("seed", range(120))
def test_agrees_with_dp(seed):
    G, s, d, M = _case(seed)
    ref = mustpass.solve(G, s, d, M, solver="dp")
    got = mustpass.solve(G, s, d, M, solver="bac")
    assert got.status == ref.status, (seed, got.message)
    if ref.status is Status.OPTIMAL:
        assert _same(got.cost, ref.cost), (seed, got.cost, ref.cost)
        assert _same(got.lower_bound, ref.cost)


@pytest.mark.parametrize("seed", range(40))
def test_priced_root_and_elimination_agree_with_dp(seed):
    """The root LP on a core of 1-2 columns a node, priced over the closure, then
    columns dropped by reduced cost: still the optimum."""
    G, s, d, M = _case(1000 + seed)
    inst = make_instance(G, s, d, M)
    if inst.closure.dist.shape[0] <= 3:
        pytest.skip("a single order: settled before the root")
    ref = mustpass.solve(G, s, d, M, solver="dp")
    got = get_solver("bac").run(inst, deadline=None, root_from=4, core_neighbours=1 + seed % 2)
    if ref.status is Status.OPTIMAL:
        assert got.status is Status.OPTIMAL, got.message
        assert _same(inst.closure.order_cost(got.order), ref.cost)
        assert got.lower_bound <= ref.cost + 1e-6
    else:
        assert got.status is ref.status


def test_prices_columns_into_the_core():
    G = random_geometric(120, seed=7, mean_degree=6)
    s, d, M = random_instance(G, 45, seed=3)
    inst = make_instance(G, s, d, M)
    ref = get_solver("ilp").run(inst, deadline=None)
    got = get_solver("bac").run(inst, deadline=None, core_neighbours=2)
    assert got.status is Status.OPTIMAL and ref.status is Status.OPTIMAL
    assert _same(got.cost, ref.cost)
    assert got.extra["priced_columns"] > 0


def _infeasible_directed() -> nx.DiGraph:
    G = nx.DiGraph()
    G.add_weighted_edges_from([("s", "a", 1), ("s", "b", 1), ("a", "d", 1), ("b", "d", 1)])
    return G


def test_infeasible_directed():
    sol = mustpass.solve(_infeasible_directed(), "s", "d", ["a", "b"], solver="bac")
    assert sol.status is Status.INFEASIBLE


def test_infeasible_directed_larger():
    """Two mandatory nodes that reach neither one another inside a larger graph,
    through the engine (past the driver's pairwise check)."""
    G = nx.DiGraph()
    chain = [f"c{i}" for i in range(40)]
    nx.add_path(G, ["s", *chain], weight=1)
    G.add_weighted_edges_from([(chain[-1], "a", 1), (chain[-1], "b", 1), ("a", "d", 1), ("b", "d", 1)])
    inst = make_instance(G, "s", "d", [*chain, "a", "b"])
    got = get_solver("bac").run(inst, deadline=None)
    assert got.status is Status.INFEASIBLE


@pytest.mark.parametrize("directed", [False, True])
def test_raw_bound_never_above_the_optimum(directed):
    G = random_geometric(300, seed=11, mean_degree=5, directed=directed)
    s, d, M = random_instance(G, 70, seed=5)
    inst = make_instance(G, s, d, M)
    opt = get_solver("ilp").run(inst, deadline=None)
    assert opt.status is Status.OPTIMAL
    for limit in (0.05, 0.4, 2.0):
        got = get_solver("bac").run(inst, deadline=time.perf_counter() + limit)
        if got.lower_bound is not None:
            assert got.lower_bound <= opt.cost + 1e-6, (limit, got.lower_bound, opt.cost)
        if got.status is Status.OPTIMAL:
            assert _same(got.cost, opt.cost)
        elif got.cost is not None:
            assert got.cost >= opt.cost - 1e-6


def test_float_weights_state_a_tolerance():
    G = random_geometric(80, seed=2, mean_degree=5)
    for u, v, a in G.edges(data=True):
        a["weight"] = a["weight"] / 7.0
    s, d, M = random_instance(G, 8, seed=1)
    got = mustpass.solve(G, s, d, M, solver="bac")
    ref = mustpass.solve(G, s, d, M, solver="dp")
    assert got.status is Status.OPTIMAL and _same(got.cost, ref.cost)
    assert got.stats.extra["tolerance"] == 1e-6


def test_solver_error_is_unknown(monkeypatch):
    from mustpass.solvers.bac import tree

    def broken(self):
        raise RuntimeError("SCIP failed")

    monkeypatch.setattr(tree.Tree, "solve", broken)
    G = random_geometric(60, seed=3, mean_degree=5)
    s, d, M = random_instance(G, 10, seed=2)
    got = get_solver("bac").run(make_instance(G, s, d, M), deadline=None)
    assert got.status is Status.UNKNOWN
    assert "SCIP failed" in got.message


@pytest.mark.parametrize("name", ["burma14", "ulysses22", "att48", "eil51", "berlin52", "st70"])
def test_tsplib_published_optima(shared_data, name):
    path = shared_data / "tsplib" / "tsp" / f"{name}.tsp"
    if not path.exists():
        pytest.skip(f"{path.name} not in the shared data")
    with open(shared_data / "tsplib" / "optimal_values_saved_instances.csv") as f:
        pub = {r["name"]: int(r["published_optimum"]) for r in csv.DictReader(f)}
    G = mustpass.read_graph(path)
    nodes = list(G.nodes)
    sol = mustpass.solve(G, nodes[0], nodes[0], nodes[1:], solver="bac", time_limit=60)
    assert sol.status is Status.OPTIMAL
    assert sol.cost <= pub[name]  # a walk may beat the tour where the matrix breaks the triangle inequality
    assert sol.cost == pub[name] or name in ("burma14", "ulysses22")


def test_small_sizes_do_not_import_scip():
    """The paper-size path (auto, |M| <= 10) never loads PySCIPOpt."""
    import subprocess
    import sys

    code = ("import sys, mustpass; from mustpass.random_graphs import random_geometric, random_instance; "
            "G = random_geometric(50, seed=1); s, d, M = random_instance(G, 8, seed=1); "
            "mustpass.solve(G, s, d, M); print('pyscipopt' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip().splitlines()[-1] == "False"



def test_blossoms_hold_for_tours_and_cut_a_fractional_point():
    """No tour violates a blossom the heuristic returns; the classic fractional
    point on two triangles joined by three 1-edges (x = 1/2 on the triangles) is cut."""
    import numpy as np

    from mustpass.solvers.bac.edges import blossoms, make_edges, usable

    T = 6
    D = np.ones((T, T))
    np.fill_diagonal(D, 0)
    e = make_edges(D, True, usable(D, True))
    col = {(int(a), int(b)): c for c, (a, b) in enumerate(zip(e.tails, e.heads))}
    rng = random.Random(0)
    for _ in range(50):
        mid = list(range(1, T - 1))
        rng.shuffle(mid)
        order = [0, *mid, T - 1]
        x = np.zeros(e.n)
        for a, b in [*itertools.pairwise(order), (0, T - 1)]:
            x[col[min(a, b), max(a, b)]] = 1.0
        assert blossoms(e, x) == []
    x = np.zeros(e.n)
    for a, b in [(0, 1), (1, 2), (0, 2), (3, 4), (4, 5), (3, 5)]:
        x[col[a, b]] = 0.5
    for a, b in [(0, 5), (1, 3), (2, 4)]:  # (0, 5) is the fixed link
        x[col[a, b]] = 1.0
    cut = blossoms(e, x)
    assert cut and all(float(x[c].sum()) > rhs for c, rhs in cut)


def test_auto_picks_bac_from_its_threshold_on_undirected_graphs():
    from mustpass.solvers.portfolio import BAC_FROM_K, BAC_MIN_LIMIT_S, choose_solver

    G = random_geometric(400, seed=4, mean_degree=5)
    s, d, M = random_instance(G, BAC_FROM_K, seed=1)
    inst = make_instance(G, s, d, M)
    assert inst.k >= BAC_FROM_K
    spec, why = choose_solver(inst)
    assert spec.name == "bac" and "bac" in why
    assert choose_solver(inst, BAC_MIN_LIMIT_S / 10)[0].name != "bac"  # too short a limit for SCIP's start
    small = make_instance(G, s, d, M[: BAC_FROM_K - 1])
    assert choose_solver(small)[0].name != "bac"



def test_auto_picks_bac_from_its_threshold_on_directed_graphs():
    from mustpass.solvers.portfolio import BAC_DIRECTED_FROM_K, BAC_DIRECTED_MIN_LIMIT_S, choose_solver

    D = random_geometric(400, seed=4, mean_degree=5, directed=True, one_way=0.3)
    s, d, M = random_instance(D, BAC_DIRECTED_FROM_K, seed=1)
    inst = make_instance(D, s, d, M)
    spec, why = choose_solver(inst)
    assert spec.name == "bac" and "directed" in why
    assert choose_solver(inst, BAC_DIRECTED_MIN_LIMIT_S / 10)[0].name != "bac"
    assert choose_solver(make_instance(D, s, d, M[: BAC_DIRECTED_FROM_K - 1]))[0].name != "bac"


def test_auto_leaves_bac_below_its_upper_threshold_on_directed_graphs():
    from mustpass.solvers.portfolio import BAC_DIRECTED_BELOW_K, choose_solver

    D = random_geometric(400, seed=4, mean_degree=5, directed=True, one_way=0.3)
    s, d, M = random_instance(D, BAC_DIRECTED_BELOW_K, seed=1)
    spec, why = choose_solver(make_instance(D, s, d, M))
    assert spec.name != "bac", why
    spec, why = choose_solver(make_instance(D, s, d, M[:-1]))
    assert spec.name == "bac" and f"to {BAC_DIRECTED_BELOW_K - 1}" in why


def test_auto_does_not_rank_bnb_from_its_tail_threshold():
    """From BNB_TAIL_FROM_K mandatory nodes bnb is left out of auto's provers (its heavy tail)."""
    from mustpass.solvers.portfolio import BNB_TAIL_FROM_K, choose_solver

    G = random_geometric(400, seed=5, mean_degree=5)
    s, d, M = random_instance(G, BNB_TAIL_FROM_K, seed=2)
    spec, why = choose_solver(make_instance(G, s, d, M))
    assert spec.name != "bnb" and "bnb" in why and "heavy tail" in why
    spec, why = choose_solver(make_instance(G, s, d, M[:20]))
    assert "heavy tail" not in why
