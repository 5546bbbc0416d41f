"""Missions through the public interface: :func:`mustpass.solve` with time windows, service
times, precedence, optional rewards, budgets, open ends, the three objectives and both leg
kinds, against the independent brute-force oracle of ``tests/_mission_oracle.py``.

Every answer must agree with the oracle on the status and the objective, and every walk must
pass :func:`mustpass.verify` with the mission's constraints and its schedule.
"""

from __future__ import annotations

import math

import networkx as nx
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import mustpass
from _mission_oracle import mission_oracle
from mustpass.errors import MustpassError, UnknownNodeError
from mustpass.missions import ConstraintError

SETTINGS = settings(max_examples=1500, deadline=None, derandomize=True, database=None,
                    suppress_health_check=[HealthCheck.too_slow])


def _graph(rnd: np.random.Generator) -> nx.Graph:
    n = int(rnd.integers(3, 9))
    G: nx.Graph = nx.DiGraph() if rnd.random() < 0.5 else nx.Graph()
    G.add_nodes_from(range(n))
    density = float(rnd.choice([0.3, 0.6, 1.0]))
    for u in range(n):
        for v in range(n):
            if u != v and (G.is_directed() or u < v) and rnd.random() < density:
                G.add_edge(u, v, weight=int(rnd.integers(0, 12)))
    return G


def _mission(seed: int) -> tuple[nx.Graph, int, int | None, list[int], dict]:
    """A random mission: windows, service, precedence, optional rewards, budget, objective, legs."""
    rnd = np.random.default_rng(seed)
    G = _graph(rnd)
    n = G.number_of_nodes()
    start = int(rnd.integers(n))
    end = [None, start, int(rnd.integers(n))][int(rnd.integers(3))]
    perm = [int(v) for v in rnd.permutation(n)]
    mandatory = perm[: int(rnd.integers(0, min(n, 6) + 1))]
    rest = [v for v in perm if v not in mandatory and v != start]
    optional = {v: int(rnd.integers(0, 15)) for v in rest[: int(rnd.integers(0, 4))]} if rnd.random() < 0.5 else {}
    kw: dict = {"legs": str(rnd.choice(["shortest", "direct"]))}
    if optional:
        kw["optional"] = optional
    if rnd.random() < 0.6:
        width = float(rnd.choice([3, 10, 30, 100]))
        kw["time_windows"] = {v: (float(e), float(e + width * rnd.random()))
                              for v in rnd.choice(n, size=int(rnd.integers(1, n + 1)), replace=False)
                              for e in [rnd.integers(0, 40)]}
    if rnd.random() < 0.4:
        kw["service_time"] = {int(v): int(rnd.integers(0, 5)) for v in rnd.choice(n, size=2)}
    if rnd.random() < 0.3:
        kw["start_time"] = int(rnd.integers(0, 10))
    ways = [v for v in dict.fromkeys([*mandatory, *optional, start] + ([end] if end is not None else []))]
    if rnd.random() < 0.5 and len(ways) >= 2:
        kw["precedence"] = [tuple(int(x) for x in rnd.choice(ways, size=2, replace=False))
                            for _ in range(int(rnd.integers(1, 4)))]
    objective = str(rnd.choice(["cost", "cost", "arrival", "reward"]))
    if objective == "arrival" and end is None:
        objective = "cost"
    kw["objective"] = objective
    if objective == "reward" or rnd.random() < 0.3:
        kw["budget"] = int(rnd.integers(0, 60))
    return G, start, end, mandatory, kw


def _check(G: nx.Graph, start: int, end: int | None, mandatory: list[int], kw: dict, solver: str) -> str:
    value, _ = mission_oracle(G, start, end, mandatory, **kw)
    try:
        sol = mustpass.solve(G, start, end, mandatory, solver=solver, **kw)
    except ConstraintError as exc:  # a forced direct leg with no arc: refused, never a feasible mission
        assert "legs='direct'" in str(exc) and value is None, (str(exc), value)
        return "refused"
    if value is None:
        assert sol.status is mustpass.Status.INFEASIBLE, (sol.status, sol.message, sol.path)
        assert not sol.path
        return "infeasible"
    assert sol.status is mustpass.Status.OPTIMAL, (sol.status, sol.message, value)
    assert math.isclose(sol.objective, value, rel_tol=1e-9, abs_tol=1e-9), (sol.objective, value, sol.path)
    assert sol.objective_bound == sol.objective
    cost = mustpass.verify(G, start, end, mandatory, sol.path, schedule=sol.schedule,
                           time_windows=kw.get("time_windows"), service_time=kw.get("service_time"),
                           start_time=kw.get("start_time", 0.0), precedence=kw.get("precedence"),
                           optional=kw.get("optional"), budget=kw.get("budget"))
    assert math.isclose(cost, sol.cost, abs_tol=1e-9)
    if kw["objective"] == "cost" and not kw.get("optional"):
        assert math.isclose(sol.objective, sol.cost, abs_tol=1e-9)
    if sol.schedule:  # missions; a bare instance (no constraint, fixed end) has none
        assert sol.schedule[-1]["index"] == len(sol.path) - 1
        assert set(mandatory) - {start} <= set(sol.served)
    return "optimal"


@SETTINGS
@given(st.integers(0, 2**32 - 1))
def test_solve_matches_the_oracle_with_dp(seed: int) -> None:
    G, start, end, mandatory, kw = _mission(seed)
    _check(G, start, end, mandatory, kw, "auto")


@settings(SETTINGS, max_examples=300)
@given(st.integers(0, 2**32 - 1))
def test_solve_matches_the_oracle_with_cpsat(seed: int) -> None:
    G, start, end, mandatory, kw = _mission(seed)
    _check(G, start, end, mandatory, kw, "cpsat")


def test_the_random_missions_reach_the_engines_and_mix_outcomes() -> None:
    """The generator is not trivial: both outcomes occur, with every constraint kind."""
    outcomes = {"optimal": 0, "infeasible": 0, "refused": 0}
    for seed in range(300):
        G, start, end, mandatory, kw = _mission(seed)
        outcomes[_check(G, start, end, mandatory, kw, "dp")] += 1
    assert outcomes["optimal"] >= 100 and outcomes["infeasible"] >= 30, outcomes


def _line() -> nx.Graph:
    G = nx.path_graph(5)
    nx.set_edge_attributes(G, 1, "weight")
    return G


def test_window_waits_and_schedule() -> None:
    sol = mustpass.solve(_line(), 0, 4, [2], time_windows={2: (5, 6)}, service_time={2: 1})
    assert sol.status is mustpass.Status.OPTIMAL and sol.cost == 4
    first = sol.schedule[0]
    assert first == {"node": 2, "index": 2, "arrival": 2.0, "start": 5.0, "departure": 6.0}
    assert sol.schedule[-1]["node"] == 4 and sol.schedule[-1]["arrival"] == 8.0
    assert sol.served == [2]
    d = sol.to_dict()
    assert d["schedule"][0]["start"] == 5 and d["objective"] == 4 and d["served"] == ["2"]


def test_window_on_the_end_bounds_the_arrival() -> None:
    G = _line()
    assert mustpass.solve(G, 0, 4, [], time_windows={4: (0, 3)}).status is mustpass.Status.INFEASIBLE
    sol = mustpass.solve(G, 0, 4, [], time_windows={4: (9, 10)}, objective="arrival")
    assert sol.objective == 9.0 and sol.cost == 4


def test_precedence_cycle_and_impossible_window_are_infeasible_with_a_reason() -> None:
    G = _line()
    sol = mustpass.solve(G, 0, 4, [1, 3], precedence=[(1, 3), (3, 1)])
    assert sol.status is mustpass.Status.INFEASIBLE and "cycle" in sol.message
    sol = mustpass.solve(G, 0, 4, [3], time_windows={3: (0, 2)})
    assert sol.status is mustpass.Status.INFEASIBLE and "3" in sol.message


def test_precedence_orders_the_visits() -> None:
    G = _line()
    sol = mustpass.solve(G, 2, 2, [1, 3], precedence=[(3, 1)])
    assert sol.served == [3, 1] and sol.cost == 4


def test_direct_legs_equal_shortest_legs_on_a_metric_graph() -> None:
    rnd = np.random.default_rng(3)
    pts = rnd.random((7, 2)) * 100
    G = nx.complete_graph(7)
    for u, v in G.edges:
        G[u][v]["weight"] = float(np.hypot(*(pts[u] - pts[v])))
    windows = {v: (0.0, 400.0) for v in range(7)}
    a = mustpass.solve(G, 0, 0, range(1, 7), time_windows=windows, legs="shortest")
    b = mustpass.solve(G, 0, 0, range(1, 7), time_windows=windows, legs="direct")
    assert a.status is b.status is mustpass.Status.OPTIMAL
    assert math.isclose(a.cost, b.cost)


def test_open_end_and_optional_rewards() -> None:
    G = _line()
    sol = mustpass.solve(G, 0, None, [2])
    assert sol.path == [0, 1, 2] and sol.cost == 2
    sol = mustpass.solve(G, 0, None, [2], optional={4: 10}, objective="cost")
    assert sol.path[-1] == 4 and sol.objective == 4  # serving 4 (cost 2 more) beats its penalty 10
    sol = mustpass.solve(G, 0, None, [], optional={1: 1, 4: 5}, objective="reward", budget=3)
    assert sol.objective == 1 and sol.served == [1]
    sol = mustpass.solve(G, 0, None, [], optional={1: 1, 4: 5}, objective="reward", budget=4)
    assert sol.objective == 6


def test_budget_below_the_cheapest_walk_is_infeasible() -> None:
    assert mustpass.solve(_line(), 0, 4, [2], budget=3).status is mustpass.Status.INFEASIBLE


@pytest.mark.parametrize(
    "kw, words",
    [
        ({"time_windows": {2: (5, 1)}}, ["time_windows[2]", "earliest"]),
        ({"time_windows": {9: (0, 1)}}, ["time_windows", "9"]),
        ({"time_windows": {2: "soon"}}, ["time_windows[2]"]),
        ({"service_time": {2: -1}}, ["service_time[2]"]),
        ({"service_time": {2: float("nan")}}, ["service_time[2]", "NaN"]),
        ({"precedence": [(1, 3)]}, ["precedence", "1", "neither mandatory nor optional"]),
        ({"precedence": [(2, 2)]}, ["precedence"]),
        ({"optional": {2: 1}}, ["optional", "2", "mandatory"]),
        ({"optional": {0: 1}}, ["optional", "start"]),
        ({"optional": {3: -1}}, ["optional[3]", "reward"]),
        ({"objective": "reward"}, ["budget"]),
        ({"objective": "fastest"}, ["objective"]),
        ({"legs": "straight"}, ["legs"]),
        ({"budget": "lots"}, ["budget"]),
    ],
)
def test_bad_mission_input_is_one_line_naming_the_field(kw: dict, words: list[str]) -> None:
    with pytest.raises(MustpassError) as e:
        mustpass.solve(_line(), 0, 4, [2], **kw)
    text = str(e.value)
    assert "\n" not in text
    for w in words:
        assert w in text, (w, text)


def test_arrival_objective_needs_an_end() -> None:
    with pytest.raises(MustpassError, match="end"):
        mustpass.solve(_line(), 0, None, [2], objective="arrival")


def test_unknown_node_in_a_constraint() -> None:
    with pytest.raises(UnknownNodeError, match="service_time"):
        mustpass.solve(_line(), 0, 4, [2], service_time={"x": 1})


@pytest.mark.parametrize(
    ("start", "mandatory", "role"),
    [(None, [2], "start node"), (0, [None], "mandatory node"), (0, [2, 9], "mandatory node")],
)
def test_a_none_or_unknown_start_or_mandatory_node_is_refused_on_an_open_end(start, mandatory, role) -> None:
    """``end=None`` means an open end; None anywhere else is an unknown node."""
    with pytest.raises(UnknownNodeError, match=role):
        mustpass.solve(_line(), start, None, mandatory)


def test_a_solver_without_mission_support_is_refused_by_name() -> None:
    with pytest.raises(MustpassError, match="bnb.*time_windows"):
        mustpass.solve(_line(), 0, 4, [2], solver="bnb", time_windows={2: (0, 9)})


def test_direct_legs_need_the_arcs_of_a_forced_order() -> None:
    """One waypoint, or a precedence chain through all of them, leaves one order: a missing arc
    in it is an error naming both nodes; with a choice of orders it is a proved infeasible."""
    with pytest.raises(ConstraintError, match=r"legs='direct'.*no arc 0 -> 2"):
        mustpass.solve(_line(), 0, 4, [2], legs="direct")
    with pytest.raises(ConstraintError, match=r"no arc 1 -> 3"):
        mustpass.solve(_line(), 0, 4, [1, 3], legs="direct", precedence=[(1, 3)])
    with pytest.raises(ConstraintError, match=r"no arc 0 -> 4"):
        mustpass.solve(_line(), 0, 4, [], legs="direct", budget=10)
    sol = mustpass.solve(_line(), 0, 4, [1, 3], legs="direct")  # either order misses an arc
    assert sol.status is mustpass.Status.INFEASIBLE
    sol = mustpass.solve(_line(), 0, 4, [1, 2, 3], legs="direct", precedence=[(1, 2), (2, 3)])
    assert sol.status is mustpass.Status.OPTIMAL and sol.path == [0, 1, 2, 3, 4]


def _k4() -> nx.Graph:
    G = nx.complete_graph(4)
    nx.set_edge_attributes(G, 1, "weight")
    return G


def _tenths() -> nx.Graph:
    """A path whose legs 0.1, 0.2, 0.3 sum a hair above 0.6 in floats."""
    G = nx.Graph()
    G.add_weighted_edges_from([(0, 1, 0.1), (1, 2, 0.2), (2, 3, 0.3)])
    return G


@pytest.mark.parametrize(("G", "start", "end", "mandatory", "kw"), [
    # an optional end node with a precedence cycle through it: served as a waypoint or not at all
    (_k4(), 0, 2, [], {"optional": {2: 9, 3: 13, 1: 10}, "precedence": [(2, 1), (1, 2)], "objective": "reward",
                       "budget": 59, "legs": "direct"}),
    # the end before an optional node: never served, its reward left unserved under the cost objective
    (_line(), 0, 2, [1], {"optional": {3: 5}, "precedence": [(2, 3)]}),
    (_line(), 0, 1, [], {"optional": {2: 0, 3: 5}, "precedence": [(1, 3), (2, 3)]}),
    # a walk whose legs sum to the budget, a hair above it in floats, meets it
    (_tenths(), 0, 3, [], {"budget": 0.6}),
])
@pytest.mark.parametrize("solver", ["dp", "cpsat"])
def test_edge_cases_of_the_end_and_the_budget_agree_with_the_oracle(G, start, end, mandatory, kw, solver) -> None:
    assert _check(G, start, end, mandatory, {"objective": "cost", **kw}, solver) == "optimal"


def test_verify_names_the_broken_constraint() -> None:
    G = _line()
    sol = mustpass.solve(G, 0, 4, [2], time_windows={2: (0, 5)})
    with pytest.raises(mustpass.InvalidPathError, match="time window of 2"):
        mustpass.verify(G, 0, 4, [2], sol.path, time_windows={2: (0, 1)}, schedule=sol.schedule)
    with pytest.raises(mustpass.InvalidPathError, match="precedence"):
        mustpass.verify(G, 0, 4, [1, 3], [0, 1, 2, 3, 4], precedence=[(3, 1)])
    with pytest.raises(mustpass.InvalidPathError, match="budget"):
        mustpass.verify(G, 0, 4, [2], [0, 1, 2, 3, 4], budget=3)


def test_planner_mission_replans_with_the_clock_carried_on() -> None:
    G = mustpass.scenario("exploration")
    planner = mustpass.Planner(G)
    windows = {"3": (0, 400), "5": (0, 900), "9": (100, 2000)}
    kw = {"time_windows": windows, "service_time": {"5": 10}}
    sol = planner.solve("0", "21", ["3", "5", "9"], **kw)
    direct = mustpass.solve(G, "0", "21", ["3", "5", "9"], **kw)
    assert sol.status is mustpass.Status.OPTIMAL and sol.objective == direct.objective
    at = next(e["index"] for e in sol.schedule if e["node"] == sol.served[1])
    rest = planner.replan(sol, at=at)
    assert rest.path[0] == sol.path[at] and rest.served == sol.served[2:]
    # the clock carried on: the rest arrives when the whole plan said it would
    assert math.isclose(rest.schedule[-1]["arrival"], sol.schedule[-1]["arrival"])
    # the vehicle's own clock replaces the plan's, and late it can break a window
    late = planner.replan(sol, at=at, start_time=windows["9"][1] + 1)
    assert late.status is mustpass.Status.INFEASIBLE
    # a blocked edge of the rest: a dearer walk that still meets every window, checked on the changed graph
    k = rest.schedule[0]["index"]
    u, v = rest.path[max(k - 1, 0)], rest.path[max(k - 1, 0) + 1]
    planner.block(u, v)
    again = planner.replan(sol, at=at)
    assert again.status in (mustpass.Status.OPTIMAL, mustpass.Status.INFEASIBLE)
    if again.path:
        assert (u, v) not in zip(again.path, again.path[1:]) and again.cost >= rest.cost
        H = planner.current_graph()
        mustpass.verify(H, again.path[0], "21", ["9"], again.path, schedule=again.schedule, time_windows=windows,
                        start_time=again.mission.start_time)


def test_planner_mission_replan_after_a_weight_change_runs_the_clock_on_the_new_weights() -> None:
    """With a weight set, the walk and its schedule are checked on the changed weights: the
    arrival at the end moves by the change when the walk still takes the edge."""
    G = _line()
    planner = mustpass.Planner(G)
    windows = {2: (0, 10), 4: (0, 10)}
    sol = planner.solve(0, 4, [2], time_windows=windows)
    assert sol.schedule[-1]["arrival"] == 4
    planner.set_weight(2, 3, 3.0)
    rest = planner.replan(sol, at=2)
    assert rest.status is mustpass.Status.OPTIMAL and rest.path == [2, 3, 4]
    assert rest.schedule[-1]["arrival"] == 6 and rest.cost == 4
    planner.set_weight(2, 3, 9.0)  # the end's window closes before the walk can arrive
    assert planner.replan(sol, at=2).status is mustpass.Status.INFEASIBLE


def test_planner_mission_budget_shrinks_with_the_cost_driven() -> None:
    G = _line()
    planner = mustpass.Planner(G)
    sol = planner.solve(0, None, [], optional={2: 5, 4: 1}, objective="reward", budget=4)
    assert sol.objective == 6 and sol.path == [0, 1, 2, 3, 4]
    rest = planner.replan(sol, at=2)
    assert rest.mission.budget == 2 and rest.objective == 1 and rest.served == [4]


def test_loose_windows_take_the_bare_optimum_and_binding_ones_the_mission_engine() -> None:
    G = mustpass.scenario("exploration")
    bare = mustpass.solve(G, "0", "21", ["3", "5", "9"])
    loose = mustpass.solve(G, "0", "21", ["3", "5", "9"], time_windows={"9": (0, 1e9)})
    assert "relaxation" in loose.stats.extra and loose.cost == bare.cost
    first = bare.mandatory_order[0]
    tight = mustpass.solve(G, "0", "21", ["3", "5", "9"], precedence=[(bare.mandatory_order[-1], first)])
    assert "relaxation" not in tight.stats.extra and tight.served[0] != first
    assert tight.cost >= bare.cost


def test_auto_takes_the_branch_and_cut_first_for_sequential_ordering() -> None:
    """Precedence without windows on 17 or more waypoints goes to bac's branch and cut (which
    runs dp first); with a window it stays with dp; both give dp's optimum."""
    rnd = np.random.default_rng(5)
    pts = rnd.random((19, 2)) * 100
    G = nx.DiGraph()
    G.add_weighted_edges_from((u, v, float(np.hypot(*(pts[u] - pts[v])))) for u in range(19) for v in range(19)
                              if u != v)
    M = list(range(1, 18))
    prec = [(i, i + 4) for i in range(1, 12, 2)]
    sop = mustpass.solve(G, 0, 18, M, precedence=prec, legs="direct")
    ref = mustpass.solve(G, 0, 18, M, precedence=prec, legs="direct", solver="dp")
    assert sop.solver == "auto:bac" and sop.status is mustpass.Status.OPTIMAL
    assert math.isclose(sop.objective, ref.objective)
    windowed = mustpass.solve(G, 0, 18, M, precedence=prec, legs="direct", time_windows={5: (0, 1e6)})
    assert windowed.solver == "auto:dp" and math.isclose(windowed.objective, ref.objective)


def test_auto_takes_the_branch_and_cut_for_orienteering_beyond_dp() -> None:
    rnd = np.random.default_rng(7)
    pts = rnd.random((24, 2)) * 10
    G = nx.complete_graph(24)
    for u, v in G.edges:
        G[u][v]["weight"] = float(np.hypot(*(pts[u] - pts[v])))
    few = mustpass.solve(G, 0, 1, [], optional={v: 1 for v in range(2, 12)}, objective="reward", budget=15)
    many = mustpass.solve(G, 0, 1, [], optional={v: 1 for v in range(2, 24)}, objective="reward", budget=15)
    assert few.solver == "auto:dp" and many.solver == "auto:bac"
    assert many.status is mustpass.Status.OPTIMAL and many.objective >= few.objective
    ref = mustpass.solve(G, 0, 1, [], optional={v: 1 for v in range(2, 24)}, objective="reward", budget=15,
                         solver="cpsat")
    assert ref.status is mustpass.Status.OPTIMAL and math.isclose(ref.objective, many.objective)
    # a deadline already passed: unknown at once, with no walk
    late = mustpass.solve(G, 0, 1, [], optional={v: 1 for v in range(2, 24)}, objective="reward", budget=15,
                          time_limit=0)
    assert late.status is mustpass.Status.UNKNOWN and late.solver == "auto:bac" and not late.path
    # prize collecting: past 12 waypoints the branch and cut, the same optimum as dp's
    pc = {v: 3.0 for v in range(2, 16)}
    got = mustpass.solve(G, 0, 1, [], optional=pc)
    assert got.solver == "auto:bac" and math.isclose(got.objective, mustpass.solve(G, 0, 1, [], optional=pc,
                                                                                   solver="dp").objective)
