"""The orienteering engine (:func:`mustpass.solvers.missions.orienteering.solve_orienteering`).

Against the brute-force oracle (``tests/_mission_oracle.py``) on a few hundred small random missions
with optional waypoints: both objectives (``"reward"`` with a budget, ``"cost"`` prize collecting,
with or without a budget), open, closed and fixed ends, directed and undirected graphs, direct and
shortest-path legs, missing legs, integral weights (ties) and float ones, budgets planted around a
walk and budgets too small for the mandatory waypoints. The engine must prove the oracle's value,
its walk must pass ``evaluate_order`` with that value, and with ``"reward"`` it must cost what the
oracle's walk costs (ties go to the cheaper walk). On the published Tsiligirides sets (shared data),
a few instances must be proved at their best-known scores.
"""

from __future__ import annotations

import dataclasses
import math
import time

import networkx as nx
import numpy as np
import pytest
from _mission_build import build_mission, terminal_order
from _mission_oracle import mission_oracle

from mustpass.errors import MustpassError
from mustpass.io import read_orienteering
from mustpass.solvers.missions.orienteering import accepts, solve_orienteering
from mustpass.solvers.missions.problem import evaluate_order, problem_from_matrix


def _mission(seed: int) -> dict:
    """A random mission with optional waypoints (keyword arguments of the oracle and the builder)."""
    rnd = np.random.default_rng(seed)
    n = int(rnd.integers(3, 10))
    directed = bool(rnd.random() < 0.5)
    G: nx.Graph = nx.DiGraph() if directed else nx.Graph()
    G.add_nodes_from(range(n))
    density = float(rnd.choice([0.5, 0.8, 1.0]))
    floats = bool(rnd.random() < 0.5)
    for u in range(n):
        for v in range(n):
            if u != v and (directed or u < v) and rnd.random() < density:
                w = float(rnd.uniform(0, 20)) if floats else int(rnd.integers(0, 20))
                G.add_edge(u, v, weight=w)
    legs = str(rnd.choice(["shortest", "direct"]))
    start = int(rnd.integers(n))
    end = [None, start, int(rnd.integers(n))][int(rnd.integers(3))]
    others = [int(v) for v in rnd.permutation(n) if v != start]
    n_mand = int(rnd.choice([0, 0, 1, 2]))
    mandatory = others[:n_mand]
    rest = others[n_mand:]
    n_opt = int(rnd.integers(1, min(6, len(rest)) + 1)) if rest else 0
    rewards = rnd.uniform(0, 30, n_opt) if rnd.random() < 0.3 else rnd.integers(0, 6, n_opt) * 5
    optional = {int(v): float(r) for v, r in zip(rest[:n_opt], rewards)}
    objective = str(rnd.choice(["reward", "reward", "cost"]))
    budget: float | None = None
    if objective == "reward" or rnd.random() < 0.3:
        # planted around one random walk; now and then far too small
        scale = float(rnd.choice([0.0, 0.3, 0.6, 1.0, 1.5]))
        total = sum(d["weight"] for _, _, d in G.edges(data=True)) / max(1, G.number_of_edges())
        budget = scale * total * (1 + len(optional) + len(mandatory)) * float(rnd.uniform(0.5, 1.0))
        if not floats:
            budget = float(int(budget))
    return {"G": G, "start": start, "end": end, "mandatory": mandatory, "optional": optional,
            "objective": objective, "budget": budget, "legs": legs}


def _agree(case: dict) -> str:
    G = case.pop("G")
    value, order = mission_oracle(G, **case)
    problem, nodes = build_mission(G, **case)
    assert accepts(problem)
    res = solve_orienteering(problem)
    if value is None:
        assert res.status == "infeasible", (res, case)
        assert res.order is None
        return "infeasible"
    assert res.status == "optimal", (res, value, order, case)
    check = evaluate_order(problem, res.order)
    assert check.feasible, (check.reason, res, case)
    assert math.isclose(res.value, value, rel_tol=1e-9, abs_tol=1e-9), (res, value, order, case)
    assert res.value == check.value and res.bound == res.value
    ref = evaluate_order(problem, terminal_order(nodes, order, case["end"] is None))
    assert ref.feasible and math.isclose(ref.value, value, rel_tol=1e-9, abs_tol=1e-9), (ref, order, case)
    if case["objective"] == "reward":  # ties go to the cheaper walk
        # (with float rewards the oracle compares sums taken in different orders, so a tie may
        # fall to its costlier walk by the last bit of the reward: the engine's is never costlier)
        assert check.cost <= ref.cost + 1e-9 * max(1.0, ref.cost), (res, order, case)
        if all(float(r).is_integer() for r in case["optional"].values()):
            assert math.isclose(check.cost, ref.cost, rel_tol=1e-9, abs_tol=1e-9), (res, order, case)
    return "optimal"


@pytest.mark.parametrize("block", range(10))
def test_matches_oracle(block: int) -> None:
    seen = {"optimal": 0, "infeasible": 0}
    for seed in range(30 * block, 30 * block + 30):
        seen[_agree(_mission(seed))] += 1
    assert seen["optimal"] > 0


def test_random_missions_cover_the_cases() -> None:
    """The generator reaches every kind the engine must handle (so the oracle test means something)."""
    kinds = set()
    for seed in range(300):
        c = _mission(seed)
        kinds.add(("directed", c["G"].is_directed()))
        kinds.add(("end", "open" if c["end"] is None else "closed" if c["end"] == c["start"] else "fixed"))
        kinds.add(("objective", c["objective"]))
        kinds.add(("mandatory", bool(c["mandatory"])))
        kinds.add(("budget", c["budget"] is not None))
        value, _ = mission_oracle(c["G"], c["start"], c["end"], c["mandatory"], optional=c["optional"],
                                  objective=c["objective"], budget=c["budget"], legs=c["legs"])
        kinds.add(("infeasible", value is None))
        if value is None and c["mandatory"]:
            kinds.add(("infeasible with mandatory", True))
    for k in [("directed", True), ("directed", False), ("end", "open"), ("end", "closed"), ("end", "fixed"),
              ("objective", "reward"), ("objective", "cost"), ("mandatory", True), ("budget", True),
              ("budget", False), ("infeasible", True), ("infeasible", False), ("infeasible with mandatory", True)]:
        assert k in kinds, k


def test_budget_is_checked_as_the_reference_sums_it() -> None:
    """A walk over the budget by less than the LP tolerance is refused (cut off by its legs)."""
    C = [[0, 1.0, 1.5], [1.0, 0, 1.0 + 1e-8], [1.5, 1.0 + 1e-8, 0]]
    p = problem_from_matrix(C, optional={1: 10.0}, objective="reward", budget=2.0)
    res = solve_orienteering(p)
    assert res.status == "optimal" and res.order == [0, 2] and res.value == 0.0
    p = problem_from_matrix(C, optional={1: 10.0}, objective="reward", budget=2.0 + 1e-8)
    res = solve_orienteering(p)
    assert res.status == "optimal" and res.order == [0, 1, 2] and res.value == 10.0


def test_budget_met_by_rounding_only() -> None:
    """Legs of 0.1, 0.2 and 0.3 sum to a hair over 0.6 in floats: the reference (and the engine) take
    them as meeting a budget of 0.6."""
    C = np.full((4, 4), 10.0)
    np.fill_diagonal(C, 0.0)
    C[0, 1], C[1, 2], C[2, 3] = 0.1, 0.2, 0.3
    p = problem_from_matrix(C, optional={1: 1.0, 2: 1.0}, objective="reward", budget=0.6)
    assert 0.1 + 0.2 + 0.3 > 0.6 and evaluate_order(p, [0, 1, 2, 3]).feasible
    res = solve_orienteering(p)
    assert res.status == "optimal" and res.order == [0, 1, 2, 3] and res.value == 2.0


def test_prize_collecting_skips_a_waypoint_worth_less_than_its_detour() -> None:
    C = [[0, 5, 1], [5, 0, 5], [1, 5, 0]]
    res = solve_orienteering(problem_from_matrix(C, optional={1: 8.0}, objective="cost"))
    assert res.status == "optimal" and res.order == [0, 2] and res.value == 9.0
    res = solve_orienteering(problem_from_matrix(C, optional={1: 10.0}, objective="cost"))
    assert res.status == "optimal" and res.order == [0, 1, 2] and res.value == 10.0


def test_mandatory_out_of_budget_is_infeasible() -> None:
    C = [[0, 5, 1], [5, 0, 5], [1, 5, 0]]
    res = solve_orienteering(problem_from_matrix(C, mandatory=[1], objective="reward", budget=9.0))
    assert res.status == "infeasible" and res.order is None and "budget" in res.message


def test_accepts_and_refuses() -> None:
    C = [[0, 1, 2], [1, 0, 1], [2, 1, 0]]
    assert accepts(problem_from_matrix(C, optional={1: 1.0}, objective="reward", budget=3))
    assert accepts(problem_from_matrix(C, optional={1: 1.0}, objective="cost", open_end=True))
    for p in (problem_from_matrix(C, optional={1: 1.0}, windows={1: (0, 4)}, objective="reward", budget=3),
              problem_from_matrix(C, optional={1: 1.0}, precedence=[(1, 2)], objective="cost"),
              problem_from_matrix(C, optional={1: 1.0}, objective="arrival")):
        assert not accepts(p)
        with pytest.raises(MustpassError, match="solve_orienteering takes"):
            solve_orienteering(p)
    with pytest.raises(MustpassError, match="needs a MissionProblem"):
        solve_orienteering(C)  # type: ignore[arg-type]


def _tsiligirides(shared_data, name: str):
    set_no = name.split("_")[2]
    d = read_orienteering(shared_data / "orienteering" / f"Tsiligirides_{set_no}" / f"{name}.txt")
    kw = d.kwargs
    problem, _ = build_mission(d.graph, d.start, d.end, d.mandatory, optional=kw["optional"],
                               objective=kw["objective"], budget=kw["budget"], legs="direct")
    return problem, d.published


@pytest.mark.shared_data
@pytest.mark.parametrize("name", ["tsiligirides_problem_1_budget_05", "tsiligirides_problem_1_budget_40",
                                  "tsiligirides_problem_2_budget_25", "tsiligirides_problem_2_budget_40",
                                  "tsiligirides_problem_3_budget_050", "tsiligirides_problem_3_budget_110"])
def test_tsiligirides_best_known(shared_data, name: str) -> None:
    problem, published = _tsiligirides(shared_data, name)
    res = solve_orienteering(problem, deadline=time.perf_counter() + 30)
    assert res.status == "optimal", res
    assert res.value == published
    assert res.extra["model"] == "edges"  # the budget reduction keeps the legs symmetric
    check = evaluate_order(problem, res.order)
    assert check.feasible and check.reward == published and check.cost <= problem.budget


@pytest.mark.shared_data
def test_tsiligirides_deadline_gives_a_walk_and_a_bound(shared_data) -> None:
    problem, published = _tsiligirides(shared_data, "tsiligirides_problem_3_budget_095")
    res = solve_orienteering(problem, deadline=time.perf_counter() + 0.05)
    assert res.status in ("feasible", "optimal", "unknown")
    if res.order is not None:
        assert evaluate_order(problem, res.order).feasible
        assert res.value <= published
    assert res.bound is not None and res.bound >= published - 1e-9
    res = solve_orienteering(problem, deadline=time.perf_counter() - 1.0)
    assert res.status == "unknown" and res.order is None
    # stopped before SCIP had a bound: every reward, a proved upper bound however weak
    assert res.bound == float(problem.reward[problem.optional].sum())
    cost = dataclasses.replace(problem, objective="cost", budget=None)
    assert solve_orienteering(cost, deadline=time.perf_counter() - 1.0).bound == 0.0


def test_no_waypoints() -> None:
    res = solve_orienteering(problem_from_matrix([[0, 3], [3, 0]], objective="reward", budget=5))
    assert res.status == "optimal" and res.order == [0, 1] and res.value == 0.0
    res = solve_orienteering(problem_from_matrix([[0, 3], [3, 0]], objective="reward", budget=2))
    assert res.status == "infeasible"


def test_open_end_walks_into_the_end_for_nothing() -> None:
    """With an open end the legs into the virtual end cost 0, whatever the matrix holds there."""
    C = [[0, 2, 4, 0], [2, 0, 3, 0], [4, 3, 0, 0], [0, 0, 0, 0]]
    p = problem_from_matrix(C, optional={1: 5.0, 2: 7.0}, objective="reward", budget=5, open_end=True)
    q = dataclasses.replace(p, cost=np.where(np.arange(4) == 3, 9.0, p.cost))
    for problem in (p, q):
        res = solve_orienteering(problem)
        assert res.status == "optimal" and res.order == [0, 1, 2, 3] and res.value == 12.0


# ---- prize collecting on edges: the HiGHS tree in front of SCIP (mustpass.solvers.missions.prize_lp)

def _prize_mission(seed: int) -> dict:
    """A random mission of :func:`_mission` made prize collecting on an undirected graph."""
    case = _mission(20_000 + seed)
    if case["G"].is_directed():
        case["G"] = case["G"].to_undirected()
    case["objective"] = "cost"
    if seed % 2:
        case["budget"] = None
    return case


@pytest.mark.parametrize("block", range(4))
def test_prize_tree_matches_oracle(block: int) -> None:
    """Prize collecting on edges goes to the tree, which proves the oracle's value (or infeasibility)."""
    by_tree = 0
    for seed in range(50 * block, 50 * block + 50):
        case = _prize_mission(seed)
        problem, _ = build_mission(case["G"], **{k: v for k, v in case.items() if k != "G"})
        by_tree += solve_orienteering(problem).extra.get("tree") == "highs"
        _agree(case)
    assert by_tree >= 35  # most of them: the rest have direct legs that miss an edge one way


def test_prize_tree_hands_over_to_scip_at_its_node_limit(monkeypatch) -> None:
    """A tree stopped at its node limit leaves the mission to SCIP, from its best walk: still proved."""
    from mustpass.solvers.missions import prize_lp

    monkeypatch.setattr(prize_lp, "NODE_LIMIT", 1)
    stopped = 0
    for seed in range(200):
        case = _prize_mission(seed)
        problem, _ = build_mission(case["G"], **{k: v for k, v in case.items() if k != "G"})
        stopped += solve_orienteering(problem).extra.get("tree_stopped") == "node limit"
        _agree(case)
    assert stopped > 0


def test_prize_tree_agrees_with_scip_alone() -> None:
    """On scenario missions too large for the oracle (20 waypoints), the tree and SCIP alone agree."""
    import random

    import mustpass

    G = mustpass.scenario("exploration")
    cg = mustpass.compile_graph(G)
    rng = random.Random(7)
    nodes = list(G.nodes)
    for trial in range(6):
        s, d, *rest = rng.sample(nodes, 22)
        M, O = rest[: 2 * trial], rest[2 * trial:]
        rewards = {v: rng.randint(0, 1500) for v in O}
        end = None if trial % 2 else d
        sol = mustpass.solve(cg, s, end, M, optional=rewards, solver="bac")
        problem, _ = build_mission(G, s, end, M, optional=rewards, objective="cost")
        alone = solve_orienteering(problem, tree=False)
        assert sol.status is mustpass.Status.OPTIMAL and alone.status == "optimal"
        assert sol.stats.extra["tree"] == "highs" and "tree_cuts" in sol.stats.extra
        assert math.isclose(sol.objective, alone.value, rel_tol=1e-9), (trial, sol.objective, alone.value)


def test_prize_tree_budget_is_checked_as_the_reference_sums_it() -> None:
    """A walk over the budget by less than the LP's tolerance is refused."""
    C = [[0, 1.0, 1.5], [1.0, 0, 1.0 + 1e-8], [1.5, 1.0 + 1e-8, 0]]
    res = solve_orienteering(problem_from_matrix(C, optional={1: 10.0}, objective="cost", budget=2.0))
    assert res.extra["tree"] == "highs"
    assert res.status == "optimal" and res.order == [0, 2] and res.value == 11.5
    res = solve_orienteering(problem_from_matrix(C, optional={1: 10.0}, objective="cost", budget=2.0 + 1e-8))
    assert res.status == "optimal" and res.order == [0, 1, 2] and res.value == 2.0 + 1e-8


def test_prize_tree_proves_infeasible_under_the_budget() -> None:
    C = [[0, 5, 1], [5, 0, 5], [1, 5, 0]]
    res = solve_orienteering(problem_from_matrix(C, mandatory=[1], optional={}, objective="cost", budget=9.0))
    assert res.status == "infeasible" and res.order is None


def test_prize_tree_cuts_off_a_walk_over_the_budget_by_rounding() -> None:
    """Straight to the tree (no reductions before it): the LP takes the walk 0-1-2 at 1e-8 over the
    budget, within its feasibility tolerance; the reference refuses it, and the tree cuts its legs off."""
    from mustpass.solvers.missions.prize_lp import solve_prize_lp

    C = [[0, 1.0, 1.5], [1.0, 0, 1.0 + 1e-8], [1.5, 1.0 + 1e-8, 0]]
    p = problem_from_matrix(C, optional={1: 10.0}, objective="cost", budget=2.0)
    leg = np.array([[False, True, True], [False, False, True], [False, True, False]])
    state, order, value, extra = solve_prize_lp(p, leg, np.ones(3, dtype=bool), None)
    assert state == "optimal" and order == [0, 2] and value == 11.5
    assert extra["budget_nogoods"] == 1


def test_prize_tree_runs_after_another_highs_solve_in_the_process() -> None:
    """A HiGHS MIP solved first (which starts HiGHS's thread scheduler) leaves the tree's LP working:
    it must not set an option that HiGHS refuses once the scheduler runs."""
    import mustpass
    from mustpass.random_graphs import random_geometric, random_instance

    G = random_geometric(200, seed=1)
    s, d, M = random_instance(G, 30, seed=1)
    assert mustpass.solve(G, s, d, M, solver="ilp").status is mustpass.Status.OPTIMAL
    C = [[0, 5, 1], [5, 0, 5], [1, 5, 0]]
    res = solve_orienteering(problem_from_matrix(C, optional={1: 10.0}, objective="cost"))
    assert res.status == "optimal" and res.extra["tree"] == "highs" and "tree_stopped" not in res.extra


def test_prize_tree_hands_over_to_scip_when_its_lp_fails(monkeypatch) -> None:
    """An LP that HiGHS does not solve stops the tree; SCIP proves the mission."""
    from mustpass.solvers.missions import prize_lp

    monkeypatch.setattr(prize_lp._Tree, "solve", lambda self: ("failed", math.nan, np.empty(0), np.empty(0)))
    C = [[0, 5, 1], [5, 0, 5], [1, 5, 0]]
    res = solve_orienteering(problem_from_matrix(C, optional={1: 10.0}, objective="cost"))
    assert res.extra["tree_stopped"] == "LP failed"
    assert res.status == "optimal" and res.order == [0, 1, 2] and res.value == 10.0
