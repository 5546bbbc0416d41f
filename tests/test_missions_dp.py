"""The mission DP (:func:`mustpass.solvers.missions.dp.solve_mission_dp`) against a brute-force oracle.

Random small graphs with windows, service times, precedences, optional rewards, budgets, open ends,
the three objectives and both leg kinds: the engine must agree with ``tests/_mission_oracle.py`` on the
status and the value, and the order it returns must pass ``evaluate_order`` with that value. The
oracle's own order must pass ``evaluate_order`` too (the builder and the oracle read the rules alike).
"""

from __future__ import annotations

import ast
import math
import time
from pathlib import Path
from unittest import mock

import networkx as nx
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from _clocks import Ticks
from _mission_build import build_mission, terminal_order
from _mission_oracle import mission_oracle
from mustpass.errors import MustpassError, SolverLimitError
from mustpass.solvers.missions import dp
from mustpass.solvers.missions.dp import solve_mission_dp
from mustpass.solvers.missions.problem import MissionProblem, evaluate_order, problem_from_matrix

HERE = Path(__file__).resolve().parent


def _settings(n: int) -> settings:
    return settings(max_examples=n, deadline=None, derandomize=True, database=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                           HealthCheck.filter_too_much])


@st.composite
def missions(draw: st.DrawFn, max_waypoints: int = 7) -> dict:
    """A random mission on a random small graph (keyword arguments of the oracle and the builder).

    Hypothesis draws a seed and the shape; the rest comes from that seed, so sizes spread evenly.
    Half the time the windows and the budget are planted around one random walk, so that most
    missions are feasible yet tight.
    """
    rnd = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    n = int(rnd.integers(4, 10))
    directed = bool(rnd.random() < 0.5)
    G: nx.Graph = nx.DiGraph() if directed else nx.Graph()
    G.add_nodes_from(range(n))
    density = float(rnd.choice([0.35, 0.6, 1.0]))
    two_weights = bool(rnd.random() < 0.5)
    for u in range(n):
        for v in range(n):
            if u != v and (directed or u < v) and rnd.random() < density:
                G.add_edge(u, v, weight=int(rnd.integers(0, 20)), time=int(rnd.integers(0, 15)))
    legs = str(rnd.choice(["shortest", "direct"]))
    start = int(rnd.integers(n))
    end = [None, start, int(rnd.integers(n))][int(rnd.integers(3))]
    mandatory = [int(v) for v in rnd.permutation(n)[: int(rnd.integers(0, 7))]]
    rest = [v for v in range(n) if v not in mandatory and v != start]
    room = max(0, max_waypoints - len(set(mandatory) - {start}))
    n_opt = int(rnd.integers(0, min(3, len(rest), room) + 1))
    optional = {int(v): int(rnd.integers(0, 30)) for v in rnd.permutation(rest)[:n_opt]}
    service = {int(v): int(rnd.integers(0, 6)) for v in rnd.permutation(n)[: int(rnd.integers(0, 4))]}
    start_time = int(rnd.integers(0, 10))
    objective = str(rnd.choice(["cost", "arrival", "reward"]))
    windows: dict[int, tuple[int, int]] = {}
    budget: int | None = None
    planted: list[int] = []
    if rnd.random() < 0.5:  # planted around one walk through the waypoints, served in a random order
        tw = "time" if two_weights else "weight"
        order = [start] + [int(v) for v in rnd.permutation(sorted(set(mandatory) | set(optional)))
                           if v != start]
        t, c = float(start_time + service.get(start, 0)), 0.0
        for u, v in zip(order, order[1:]):
            if u == v:
                continue
            if legs == "direct":
                if not G.has_edge(u, v):
                    break
                dt, dc = G[u][v][tw], G[u][v]["weight"]
            else:
                try:
                    dt = nx.shortest_path_length(G, u, v, weight=tw)
                    dc = nx.shortest_path_length(G, u, v, weight="weight")
                except nx.NetworkXNoPath:
                    break
            t += dt
            c += dc
            if rnd.random() < 0.7:
                windows[v] = (int(t) - int(rnd.integers(0, 8)), int(t) + int(rnd.integers(0, 8)))
            t += service.get(v, 0)
        else:
            planted = order
            if rnd.random() < 0.5:
                budget = int(c * rnd.uniform(0.8, 1.3)) + int(rnd.integers(0, 10))
    else:
        width = int(rnd.choice([2, 10, 30, 200]))
        for v in rnd.permutation(n)[: int(rnd.integers(0, n + 1))]:
            e = int(rnd.integers(0, 60))
            windows[int(v)] = (e, e + int(rnd.integers(0, width + 1)))
        if rnd.random() < 0.3:
            budget = int(rnd.integers(0, 120))
    ends = [start] + sorted((set(mandatory) | set(optional)) - {start})
    precedence = []
    if len(ends) > 1:
        for _ in range(int(rnd.choice([0, 0, 1, 2, 3]))):
            a = ends[int(rnd.integers(len(ends)))]
            b = ends[int(rnd.integers(1, len(ends)))]
            if a == b and rnd.random() < 0.9:
                continue  # a node before itself: now and then
            if planted and rnd.random() < 0.8 and a in planted and b in planted \
                    and planted.index(a) > planted.index(b):
                a, b = b, a  # mostly along the planted walk
            precedence.append((a, b))
    return {"G": G, "start": start, "end": end, "mandatory": mandatory, "optional": optional,
            "time_windows": windows, "service_time": service, "start_time": start_time,
            "precedence": precedence, "objective": objective, "budget": budget, "legs": legs,
            "time_weight": "time" if two_weights else None}


def _agree(case: dict) -> None:
    G = case.pop("G")
    value, order = mission_oracle(G, **case)
    problem, nodes = build_mission(G, **case)
    res = solve_mission_dp(problem)
    if value is None:
        assert res.status == "infeasible", (res, case)
        return
    assert res.status == "optimal", (res, value, order, case)
    assert math.isclose(res.value, value, rel_tol=1e-9, abs_tol=1e-9), (res, value, order, case)
    assert res.bound == res.value
    check = evaluate_order(problem, res.order)
    assert check.feasible, (check.reason, res, case)
    assert math.isclose(check.value, value, rel_tol=1e-9, abs_tol=1e-9)
    ref = evaluate_order(problem, terminal_order(nodes, order, case["end"] is None))
    assert ref.feasible, (ref.reason, order, case)
    assert math.isclose(ref.value, value, rel_tol=1e-9, abs_tol=1e-9)
    if case["objective"] == "reward":  # ties go to the cheaper walk
        assert math.isclose(check.cost, ref.cost, rel_tol=1e-9, abs_tol=1e-9), (res, order, case)


@_settings(1500)
@given(missions())
def test_dp_matches_oracle(case: dict) -> None:
    _agree(case)


@_settings(400)
@given(missions().filter(lambda c: c["objective"] == "reward" or bool(c["optional"])))
def test_dp_matches_oracle_with_rewards(case: dict) -> None:
    _agree(case)


@_settings(300)
@given(missions().filter(lambda c: bool(c["precedence"]) or c["end"] is None))
def test_dp_matches_oracle_precedence_open_end(case: dict) -> None:
    _agree(case)


@_settings(500)
@given(missions())
def test_dp_matches_oracle_with_a_beam_incumbent(case: dict) -> None:
    # the beam search runs on every mission, so its incumbent prunes the exact (stage-wise) sweep
    with mock.patch.object(dp, "_BEAM_MIN", 0), mock.patch.object(dp, "BEAM_WIDTH", 2), \
            mock.patch.object(dp, "_SMALL_MAX", -1):
        _agree(case)


@_settings(400)
@given(missions(), st.integers(1, 12), st.booleans())
def test_deadline_bound_brackets_the_optimum(case: dict, ticks: int, beam: bool) -> None:
    # the deadline passes after `ticks` clock readings: anywhere in the beams or the sweep
    G = case.pop("G")
    value, _ = mission_oracle(G, **case)
    problem, _ = build_mission(G, **case)
    with mock.patch.object(dp, "_time", Ticks()), mock.patch.object(dp, "_BEAM_MIN", 0 if beam else 99), \
            mock.patch.object(dp, "_SMALL_MAX", -1 if beam else dp._SMALL_MAX):
        res = solve_mission_dp(problem, deadline=float(ticks))
    tol = 1e-9 * max(1.0, abs(value or 0.0))
    maximise = case["objective"] == "reward"
    if value is None:
        assert res.status in ("infeasible", "unknown"), res
        return
    assert res.status != "infeasible", (res, value, case)
    if res.status in ("optimal", "feasible"):
        check = evaluate_order(problem, res.order)
        assert check.feasible and check.value == res.value
        assert (res.value <= value + tol) if maximise else (res.value >= value - tol)
    if res.status == "optimal":
        assert math.isclose(res.value, value, rel_tol=1e-9, abs_tol=1e-9)
    elif res.bound is not None:
        assert (res.bound >= value - tol) if maximise else (res.bound <= value + tol), (res, value, case)


# ---- hand-made cases -------------------------------------------------------------------------------

def _line(n: int = 5) -> list[list[float]]:
    """Terminals on a line, one apart."""
    return [[abs(i - j) for j in range(n)] for i in range(n)]


def test_precedence_cycle_is_infeasible() -> None:
    p = problem_from_matrix(_line(), mandatory=[1, 2, 3], precedence=[(1, 2), (2, 3), (3, 1)])
    r = solve_mission_dp(p)
    assert r.status == "infeasible"
    assert "cycle" in r.message


def test_precedence_cycle_through_optional_drops_it() -> None:
    p = problem_from_matrix(_line(), mandatory=[1], optional={2: 10, 3: 10}, precedence=[(2, 3), (3, 2)])
    r = solve_mission_dp(p)
    assert r.status == "optimal" and r.order == [0, 1, 4] and r.value == 4 + 20


def test_impossible_window_is_infeasible() -> None:
    p = problem_from_matrix(_line(), mandatory=[1, 3], windows={3: (0, 2)})  # 3 is reached at 3 at best
    r = solve_mission_dp(p)
    assert r.status == "infeasible"
    assert "terminal 3" in r.message


def test_windows_contradicting_precedence_are_infeasible() -> None:
    p = problem_from_matrix(_line(), mandatory=[1, 3], windows={1: (10, 12), 3: (0, 5)}, precedence=[(1, 3)])
    r = solve_mission_dp(p)
    assert r.status == "infeasible"
    assert "precedence" in r.message


def test_window_forces_the_order() -> None:
    # without windows 0-1-2-3-4 costs 4; 3 closes at 3 and 1 opens at 5, so 3 comes before 1
    p = problem_from_matrix(_line(), mandatory=[1, 2, 3], windows={3: (0, 3), 1: (5, 20)})
    r = solve_mission_dp(p)
    assert r.status == "optimal" and r.value == 8 and r.order.index(3) < r.order.index(1)
    assert evaluate_order(p, r.order).feasible


def test_window_on_the_end() -> None:
    p = problem_from_matrix(_line(), mandatory=[2], windows={4: (10, 12)})
    r = solve_mission_dp(p)
    check = evaluate_order(p, r.order)
    assert r.status == "optimal" and r.value == 4 and check.arrival == 10
    p = problem_from_matrix(_line(), mandatory=[2], windows={4: (0, 3)})
    assert solve_mission_dp(p).status == "infeasible"
    p = problem_from_matrix(_line(), mandatory=[2], windows={4: (0, 8)}, objective="arrival",
                            service={2: 4})
    r = solve_mission_dp(p)
    assert r.status == "optimal" and r.value == 8


def test_budget_below_cheapest_walk_is_infeasible() -> None:
    p = problem_from_matrix(_line(), mandatory=[1, 2, 3], budget=3.5)
    assert solve_mission_dp(p).status == "infeasible"
    p = problem_from_matrix(_line(), mandatory=[1, 2, 3], budget=4)
    r = solve_mission_dp(p)
    assert r.status == "optimal" and r.value == 4


def test_reward_objective_picks_the_best_subset() -> None:
    # a star: the centre 0 (start and end twin), leaves 1..4 at distances 1, 2, 3, 4
    d = [0, 1, 2, 3, 4, 0]
    C = [[0 if i == j else d[i] + d[j] for j in range(6)] for i in range(6)]
    rewards = {1: 1, 2: 5, 3: 5, 4: 10}
    p = problem_from_matrix(C, optional=rewards, objective="reward", budget=14)
    r = solve_mission_dp(p)
    # round trips cost 2, 4, 6, 8: within 14, {1, 2, 4} (cost 14) earns 16, {3, 4} and {2, 4} 15
    assert r.status == "optimal" and r.value == 16
    assert sorted(r.order[1:-1]) == [1, 2, 4]
    p = problem_from_matrix(C, optional=rewards, objective="reward", budget=13)
    r = solve_mission_dp(p)
    assert r.value == 15 and sorted(r.order[1:-1]) == [2, 4]  # cost 12


def test_cost_objective_trades_rewards() -> None:
    d = [0, 1, 2, 3, 4, 0]
    C = [[0 if i == j else d[i] + d[j] for j in range(6)] for i in range(6)]
    p = problem_from_matrix(C, optional={1: 3, 2: 3, 3: 7, 4: 7})
    r = solve_mission_dp(p)
    # serving k (round trip 2 d_k) pays when 2 d_k < reward: 1 (2 < 3), 3 (6 < 7); value 2 + 6 + 3 + 7
    assert r.status == "optimal" and r.value == 18 and sorted(r.order[1:-1]) == [1, 3]


def test_open_end() -> None:
    C = np.array(_line(), dtype=float)
    p = problem_from_matrix(C, mandatory=[1, 3], open_end=True)
    r = solve_mission_dp(p)
    assert r.status == "optimal" and r.order == [0, 1, 3, 4] and r.value == 3
    p = problem_from_matrix(C, mandatory=[1, 3], open_end=True, objective="arrival", windows={1: (9, 9)})
    r = solve_mission_dp(p)
    assert r.status == "optimal" and r.order == [0, 3, 1, 4] and r.value == 9


def test_precedence_with_the_end_and_the_start() -> None:
    p = problem_from_matrix(_line(), optional={2: 0, 3: 0}, precedence=[(3, 4)])
    r = solve_mission_dp(p)
    assert r.status == "optimal" and 3 in r.order
    p = problem_from_matrix(_line(), mandatory=[2], precedence=[(4, 2)])
    assert solve_mission_dp(p).status == "infeasible"
    p = problem_from_matrix(_line(), mandatory=[2], precedence=[(2, 0)])
    assert solve_mission_dp(p).status == "infeasible"
    p = problem_from_matrix(_line(), mandatory=[2], precedence=[(0, 2)])
    assert solve_mission_dp(p).status == "optimal"


def test_start_window_and_service() -> None:
    p = problem_from_matrix(_line(), mandatory=[1], windows={0: (5, 6)}, service={0: 2, 1: 1},
                            objective="arrival")
    r = solve_mission_dp(p)
    assert r.status == "optimal" and r.value == 5 + 2 + 4 + 1
    p = problem_from_matrix(_line(), mandatory=[1], windows={0: (0, 6)}, start_time=7)
    assert solve_mission_dp(p).status == "infeasible"


def test_no_waypoints() -> None:
    p = problem_from_matrix([[0, 3], [3, 0]])
    r = solve_mission_dp(p)
    assert r.status == "optimal" and r.order == [0, 1] and r.value == 3


def _ring(n: int, seed: int = 0) -> MissionProblem:
    rnd = np.random.default_rng(seed)
    xy = rnd.random((n, 2)) * 100
    C = np.round(np.hypot(*(xy[:, None, :] - xy[None, :, :]).transpose(2, 0, 1)))
    return problem_from_matrix(C, mandatory=range(1, n - 1))


def test_deadline_gives_a_valid_bound() -> None:
    p = _ring(16)
    opt = solve_mission_dp(p)
    assert opt.status == "optimal"
    r = solve_mission_dp(p, deadline=time.perf_counter())
    assert r.status in ("feasible", "unknown")
    assert r.bound is not None and r.bound <= opt.value + 1e-9
    if r.status == "feasible":
        assert evaluate_order(p, r.order).value == r.value >= opt.value


def test_deadline_after_the_beam_returns_its_walk() -> None:
    solve_mission_dp(_ring(5))  # the kernel loaded before the clock starts
    p = _ring(40)  # no windows: the exact sweep cannot finish in time
    r = solve_mission_dp(p, deadline=time.perf_counter() + 0.5)
    assert r.status == "feasible" and r.message == "deadline reached"
    assert 0 < r.bound <= r.value == evaluate_order(p, r.order).value
    q = problem_from_matrix(p.cost, optional={i: 10.0 for i in range(1, 39)}, objective="reward",
                            budget=400)
    r = solve_mission_dp(q, deadline=time.perf_counter() + 0.5)
    assert r.status == "feasible"
    assert r.bound >= r.value == evaluate_order(q, r.order).value > 0


def test_memory_limit_raises() -> None:
    with pytest.raises(SolverLimitError, match="memory limit"):
        solve_mission_dp(_ring(14), memory_limit=10_000)


@pytest.mark.parametrize("kwargs, match", [
    ({"cost": [[0, -1], [1, 0]]}, "negative"),
    ({"cost": [[0, 1, 2]]}, "square"),
    ({"cost": [[0, 1], [1, 0]], "objective": "fastest"}, "objective"),
    ({"cost": [[0, 1, 1], [1, 0, 1], [1, 1, 0]], "mandatory": [2]}, "not a waypoint"),
])
def test_bad_input(kwargs: dict, match: str) -> None:
    with pytest.raises(MustpassError, match=match):
        solve_mission_dp(problem_from_matrix(**kwargs))


def test_bad_problem_arrays() -> None:
    p = problem_from_matrix(_line(3), mandatory=[1])
    bad = MissionProblem(cost=p.cost, time=p.time[:2], mandatory=p.mandatory, optional=p.optional,
                         reward=p.reward, earliest=p.earliest, latest=p.latest, service=p.service)
    with pytest.raises(MustpassError, match="time matrix"):
        solve_mission_dp(bad)
    neg = MissionProblem(cost=-p.cost, time=p.time, mandatory=p.mandatory, optional=p.optional,
                         reward=p.reward, earliest=p.earliest, latest=p.latest, service=p.service)
    with pytest.raises(MustpassError, match="negative"):
        solve_mission_dp(neg)


def test_evaluate_order_names_the_broken_constraint() -> None:
    p = problem_from_matrix(_line(), mandatory=[1, 3], windows={3: (0, 2)}, precedence=[(1, 3)],
                            budget=3)
    assert "terminal 3" in evaluate_order(p, [0, 1, 3, 4]).reason
    assert "precedence (1, 3)" in evaluate_order(p, [0, 3, 1, 4]).reason
    assert "mandatory terminal 3" in evaluate_order(p, [0, 1, 4]).reason
    q = problem_from_matrix(_line(), mandatory=[1, 3], budget=4)
    assert "budget" in evaluate_order(q, [0, 3, 1, 4]).reason
    check = evaluate_order(q, [0, 1, 3, 4])
    assert check.feasible and check.schedule == [(0, 0, 0, 0), (1, 1, 1, 1), (3, 3, 3, 3), (4, 4, 4, 4)]


def test_oracle_imports_nothing_from_mustpass() -> None:
    tree = ast.parse((HERE / "_mission_oracle.py").read_text())
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            names.add(node.module or "")
    assert names and not any(n == "mustpass" or n.startswith("mustpass.") for n in names), names


def _read_tsptw(path: Path) -> MissionProblem:
    tok = path.read_text().split()
    n = int(tok[0])
    M = np.array(tok[1: 1 + n * n], dtype=float).reshape(n, n)
    w = np.array(tok[1 + n * n: 1 + n * n + 2 * n], dtype=float).reshape(n, 2)
    C = np.zeros((n + 1, n + 1))  # the depot twice: start 0, end n
    C[:n, :n] = M
    C[:n, n] = M[:, 0]
    C[n, :n] = M[0, :]
    return problem_from_matrix(C, mandatory=range(1, n),
                               windows={i: (w[i % n, 0], w[i % n, 1]) for i in range(n + 1)})


@pytest.mark.shared_data
@pytest.mark.parametrize("name", ["n20w20.001", "n20w100.003", "n40w60.002", "n60w40.004"])
def test_dumas_best_known(shared_data: Path, name: str) -> None:
    d = shared_data / "tsptw"
    best = {}
    for line in (d / "best_known_solutions" / "Dumas.txt").read_text().splitlines():
        if line.strip() and not line.startswith("#"):
            f = line.split()
            best[f[0]] = float(f[1])
    p = _read_tsptw(d / "instances" / "Dumas" / f"{name}.txt")
    r = solve_mission_dp(p)
    assert r.status == "optimal" and r.value == best[f"{name}.txt"]
    assert evaluate_order(p, r.order).feasible
