"""The dense subset sweep of the mission DP (``mustpass.solvers.missions.small_kernel``).

Missions with at most ``dp._SMALL_MAX`` servable waypoints go to the dense sweep. Here it is
checked against the brute-force oracle (``tests/_mission_oracle.py``) and against the stage-wise
sweep (forced by ``_SMALL_MAX = -1``; so forced, after a beam search, it is checked against the
oracle too), on random missions with windows, service times, precedences, optional rewards,
budgets, open ends and the three objectives; with costs and times that pull against each other,
so that a state holds many Pareto labels and a small label buffer overflows (the stage-wise sweep
must then take over, with the same answer); and under a deadline anywhere in the sweep (a clock
that ticks per reading).
"""

from __future__ import annotations

import math
from unittest import mock

import networkx as nx
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from _clocks import Ticks
from _mission_build import build_mission
from _mission_oracle import mission_oracle
from mustpass.solvers.missions import dp
from mustpass.solvers.missions.dp import solve_mission_dp
from mustpass.solvers.missions.problem import MissionProblem, evaluate_order, problem_from_matrix


def _settings(n: int) -> settings:
    return settings(max_examples=n, deadline=None, derandomize=True, database=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                           HealthCheck.filter_too_much])


@st.composite
def missions(draw: st.DrawFn, max_waypoints: int = 7, against: bool = False) -> dict:
    """A random mission on a random small graph (keyword arguments of the oracle and the builder).

    ``against``: at least 3 waypoints, and every arc takes ``30 - weight`` time, so cheap walks are
    slow and a state holds many Pareto labels; loose windows make the time count.
    """
    rnd = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    n = int(rnd.integers(5 if against else 3, max_waypoints + 3))
    directed = bool(rnd.random() < 0.6)
    G: nx.Graph = nx.DiGraph() if directed else nx.Graph()
    G.add_nodes_from(range(n))
    density = 1.0 if against else float(rnd.choice([0.5, 0.8, 1.0]))
    for u in range(n):
        for v in range(n):
            if u != v and (directed or u < v) and rnd.random() < density:
                w = int(rnd.integers(0, 25))
                G.add_edge(u, v, weight=w, time=30 - w if against else int(rnd.integers(0, 15)))
    two_weights = against or bool(rnd.random() < 0.5)
    legs = "direct" if against else str(rnd.choice(["shortest", "direct"]))
    start = int(rnd.integers(n))
    end = [None, start, int(rnd.integers(n))][int(rnd.integers(3))]
    others = [int(v) for v in rnd.permutation(n) if v != start]
    k = int(rnd.integers(3 if against else 0, min(max_waypoints, len(others)) + 1))
    n_opt = int(rnd.integers(0, min(3, k) + 1))
    optional = {v: int(rnd.integers(0, 40)) for v in others[:n_opt]}
    mandatory = others[n_opt:k] + ([start] if rnd.random() < 0.2 else [])
    service = {int(v): int(rnd.integers(0, 5)) for v in rnd.permutation(n)[: int(rnd.integers(0, 4))]}
    start_time = int(rnd.integers(0, 10))
    objective = str(rnd.choice(["cost", "arrival", "reward"]))
    windows: dict[int, tuple[int, int]] = {}
    budget: int | None = None
    if against:
        windows[others[0]] = (0, 10_000)
        if end is not None:
            windows[end] = (0, 10_000)
        if rnd.random() < 0.5:
            budget = int(rnd.integers(20, 15 * (k + 1) + 20))
    elif rnd.random() < 0.5:  # windows around the arrivals of one random order along cheapest legs
        order = [start] + [v for v in others[:k]]
        t = float(start_time + service.get(start, 0))
        tw = "time" if two_weights else "weight"
        for u, v in zip(order, order[1:]):
            try:
                t += nx.shortest_path_length(G, u, v, weight=tw)
            except nx.NetworkXNoPath:
                break
            if rnd.random() < 0.7:
                windows[v] = (int(t) - int(rnd.integers(0, 10)), int(t) + int(rnd.integers(0, 10)))
            t += service.get(v, 0)
        if rnd.random() < 0.3:
            budget = int(rnd.integers(10, 150))
    else:
        width = int(rnd.choice([5, 20, 60, 300]))
        for v in rnd.permutation(n)[: int(rnd.integers(0, n + 1))]:
            e = int(rnd.integers(0, 80))
            windows[int(v)] = (e, e + int(rnd.integers(0, width + 1)))
        if rnd.random() < 0.3:
            budget = int(rnd.integers(0, 150))
    ends = [start] + sorted((set(mandatory) | set(optional)) - {start})
    precedence = []
    if len(ends) > 2:
        for _ in range(int(rnd.choice([0, 0, 1, 2, 3]))):
            a = ends[int(rnd.integers(len(ends)))]
            b = ends[int(rnd.integers(1, len(ends)))]
            if a != b:
                precedence.append((a, b))
    return {"G": G, "start": start, "end": end, "mandatory": mandatory, "optional": optional,
            "time_windows": windows, "service_time": service, "start_time": start_time,
            "precedence": precedence, "objective": objective, "budget": budget, "legs": legs,
            "time_weight": "time" if two_weights else None}


def _close(a: float | None, b: float | None) -> bool:
    if a is None or b is None:
        return a is b
    return math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-9)


def _agree(case: dict, sweep: str | None = "dense") -> MissionProblem:
    """The engine (and the sweep that ran, when ``sweep`` names one) against the oracle."""
    G = case.pop("G")
    value, _ = mission_oracle(G, **case)
    problem, _ = build_mission(G, **case)
    res = solve_mission_dp(problem)
    if value is None:
        assert res.status == "infeasible", (res, case)
        return problem
    assert res.status == "optimal" and _close(res.value, value), (res, value, case)
    assert res.bound == res.value
    check = evaluate_order(problem, res.order)
    assert check.feasible and _close(check.value, value), (check.reason, res, case)
    if sweep is not None and "sweep" in res.extra:  # proved infeasible up front: no sweep ran
        assert res.extra["sweep"] == sweep, res.extra
    return problem


@_settings(1200)
@given(missions())
def test_dense_matches_oracle(case: dict) -> None:
    _agree(case)


@_settings(250)
@given(missions(max_waypoints=6, against=True))
def test_dense_matches_oracle_with_many_labels(case: dict) -> None:
    # costs and times pull against each other: with 16 labels a state, the dense sweep mostly holds
    # them all; when it cannot, the stage-wise sweep answers
    _agree(case, sweep=None)


@_settings(800)
@given(missions())
def test_dense_with_completion_bounds_from_the_start_matches_oracle(case: dict) -> None:
    # the bounds and the first walk join a sweep only once it passes _SMALL_BOUND_FROM labels: here
    # from its first subset on, so they cut on every mission
    with mock.patch.object(dp, "_SMALL_BOUND_FROM", -1000):
        _agree(case)


@_settings(250)
@given(missions(max_waypoints=6, against=True))
def test_dense_with_completion_bounds_and_many_labels_matches_oracle(case: dict) -> None:
    with mock.patch.object(dp, "_SMALL_BOUND_FROM", -1000):
        _agree(case, sweep=None)


@_settings(250)
@given(missions(max_waypoints=6, against=True))
def test_label_overflow_falls_back_to_the_stagewise_sweep(case: dict) -> None:
    # a buffer of 2 labels overflows on most of these missions; the answer must not change
    with mock.patch.object(dp, "_SMALL_LABELS", 2):
        _agree(case, sweep=None)


@_settings(400)
@given(missions())
def test_stagewise_sweep_with_a_beam_incumbent_matches_oracle(case: dict) -> None:
    # the dense sweep takes every small mission: here the stage-wise sweep, after a beam, does
    with mock.patch.object(dp, "_SMALL_MAX", -1), mock.patch.object(dp, "_BEAM_MIN", 0), \
            mock.patch.object(dp, "BEAM_WIDTH", 2):
        _agree(case, sweep="stages")


def _random_problem(rnd: np.random.Generator, n: int) -> MissionProblem:
    """A random index-based mission on ``n`` waypoints (direct legs, some missing)."""
    T = n + 2
    xy = rnd.random((T, 2)) * 100
    C = np.round(np.hypot(*(xy[:, None, :] - xy[None, :, :]).transpose(2, 0, 1)))
    if rnd.random() < 0.3:
        Tm = np.round(rnd.random((T, T)) * 60)
    elif rnd.random() < 0.3:
        Tm = np.maximum(0.0, 150.0 - C)  # against the cost
    else:
        Tm = C.copy()
    C[rnd.random((T, T)) < 0.1] = np.inf
    kinds = rnd.random(n)
    mandatory = [v for v in range(1, T - 1) if kinds[v - 1] < 0.75]
    optional = {v: float(rnd.integers(0, 80)) for v in range(1, T - 1) if kinds[v - 1] >= 0.75}
    order = [0, *rnd.permutation(range(1, T - 1)), T - 1]
    windows: dict[int, tuple[float, float]] = {}
    t = 0.0
    width = float(rnd.choice([10, 40, 150, 1000]))
    for u, v in zip(order, order[1:]):
        t += float(Tm[u, v])
        if rnd.random() < 0.8:
            windows[int(v)] = (t - width * rnd.random(), t + width * rnd.random())
    precedence = [(int(a), int(b)) for a, b in rnd.integers(1, T - 1, size=(int(rnd.integers(0, 3)), 2))
                  if a != b]
    objective = str(rnd.choice(["cost", "arrival", "reward"]))
    budget = float(rnd.integers(100, 600)) if objective == "reward" or rnd.random() < 0.2 else None
    return problem_from_matrix(C, time=Tm, mandatory=mandatory, optional=optional, windows=windows,
                               service={int(v): float(rnd.integers(0, 5)) for v in range(T) if rnd.random() < 0.2},
                               precedence=precedence, objective=objective, budget=budget,
                               open_end=bool(rnd.random() < 0.2))


@_settings(150)
@given(st.integers(0, 2**32 - 1), st.integers(5, 12))
def test_dense_matches_the_stagewise_sweep(seed: int, n: int) -> None:
    # beyond the oracle's reach: the two sweeps of the engine must agree
    # (a state with more than 16 labels hands the mission over: then again with room for 127)
    problem = _random_problem(np.random.default_rng(seed), n)
    a = solve_mission_dp(problem)
    if a.extra.get("sweep") == "stages":
        with mock.patch.object(dp, "_SMALL_LABELS", 127):
            a = solve_mission_dp(problem)
    with mock.patch.object(dp, "_SMALL_MAX", -1):
        b = solve_mission_dp(problem)
    assert a.status == b.status and _close(a.value, b.value), (a, b)
    if a.status == "optimal":
        assert b.extra["sweep"] == "stages"
        check = evaluate_order(problem, a.order)
        assert check.feasible and _close(check.value, a.value), check.reason


def test_prize_collecting_dense_sweep_from_a_beam_seed_matches_the_stagewise_sweep() -> None:
    """With optional waypoints under the cost objective the dense sweep starts from a beam's
    walk: the optimum is the same as the stage-wise sweep's, and a seed that is optimal stands."""
    sources = {"beam0": 0, "dense": 0}
    for seed in range(60):
        rnd = np.random.default_rng(seed)
        T = int(rnd.integers(10, 15))
        xy = rnd.random((T, 2)) * 100
        C = np.round(np.hypot(*(xy[:, None, :] - xy[None, :, :]).transpose(2, 0, 1)))
        ways = list(rnd.permutation(range(1, T - 1)))
        k = int(rnd.integers(0, 5))
        problem = problem_from_matrix(C, mandatory=[int(v) for v in ways[:k]],
                                      optional={int(v): float(rnd.integers(0, 60)) for v in ways[k:]},
                                      objective="cost", open_end=bool(seed % 3 == 0))
        a = solve_mission_dp(problem)
        with mock.patch.object(dp, "_SMALL_MAX", -1):
            b = solve_mission_dp(problem)
        assert a.status == b.status == "optimal" and _close(a.value, b.value), (seed, a, b)
        assert a.extra["sweep"] == "dense" and evaluate_order(problem, a.order).feasible
        sources[a.extra["incumbent_from"]] += 1
    assert sources["beam0"] > 0 and sources["dense"] > 0, sources


@_settings(300)
@given(missions(), st.integers(1, 40))
def test_dense_deadline_bound_brackets_the_optimum(case: dict, ticks: int) -> None:
    # one subset per kernel call: the deadline can stop the sweep after any subset
    _deadline(case, ticks)


@_settings(300)
@given(missions(), st.integers(1, 12))
def test_stagewise_deadline_bound_brackets_the_optimum(case: dict, ticks: int) -> None:
    # the same contract for the stage-wise sweep and its beams, stopped anywhere
    with mock.patch.object(dp, "_SMALL_MAX", -1), mock.patch.object(dp, "_BEAM_MIN", 0):
        _deadline(case, ticks)


@_settings(200)
@given(missions().filter(lambda c: len(c["optional"]) > 1 and not set(c["mandatory"]) - {c["start"]}),
       st.integers(3, 9))
def test_dense_deadline_with_optional_waypoints(case: dict, ticks: int) -> None:
    # optional waypoints only: every subset completes walks, so the sweep mostly stops with one
    _deadline(case, ticks)


def _deadline(case: dict, ticks: int) -> None:
    G = case.pop("G")
    value, _ = mission_oracle(G, **case)
    problem, _ = build_mission(G, **case)
    with mock.patch.object(dp, "_time", Ticks()), mock.patch.object(dp, "_SMALL_CHUNK", 1):
        res = solve_mission_dp(problem, deadline=float(ticks))
    maximise = case["objective"] == "reward"
    tol = 1e-9 * max(1.0, abs(value or 0.0))
    if value is None:
        assert res.status in ("infeasible", "unknown"), res
        return
    assert res.status != "infeasible", (res, value, case)
    if res.status in ("optimal", "feasible"):
        check = evaluate_order(problem, res.order)
        assert check.feasible and check.value == res.value
        assert (res.value <= value + tol) if maximise else (res.value >= value - tol)
    if res.status == "optimal":
        assert _close(res.value, value)
    else:
        assert res.message.startswith("deadline reached")
        assert res.bound is not None
        assert (res.bound >= value - tol) if maximise else (res.bound <= value + tol), (res, value, case)


# ---- hand-made cases -------------------------------------------------------------------------------

def test_completion_bounds_are_the_cheapest_orders() -> None:
    from itertools import permutations

    from mustpass.solvers.missions import small_kernel

    rnd = np.random.default_rng(3)
    T = 7
    D = rnd.integers(1, 30, size=(T, T)).astype(float)
    np.fill_diagonal(D, 0.0)
    n, end = 5, T - 1
    term = np.arange(1, 6, dtype=np.int64)  # local waypoint j is terminal j + 1
    mlist = np.array([0, 2, 3], dtype=np.int64)  # three of them mandatory
    hk = small_kernel.completion_bounds(n, term, mlist, D, end)
    for R in range(1 << mlist.size):
        left = [int(term[mlist[r]]) for r in range(mlist.size) if R >> r & 1]
        for j in range(n + 1):
            if j in mlist and R >> int(np.flatnonzero(mlist == j)[0]) & 1:
                assert hk[R, j] == np.inf  # a state's last waypoint is served: never in R
                continue
            u = 0 if j == n else int(term[j])
            best = min(sum(D[a, b] for a, b in zip([u, *p], [*p, end])) for p in permutations(left))
            assert hk[R, j] == best, (R, j)


def test_a_wide_sweep_starts_from_the_first_walk_and_cuts_by_the_bounds() -> None:
    # ten waypoints on a line with windows that bind nothing: the sweep outgrows _SMALL_BOUND_FROM
    # labels, then the walk along the line is its incumbent and the bounds cut all but that walk
    T = 12
    x = np.arange(T, dtype=float)
    C = np.abs(x[:, None] - x[None, :])
    p = problem_from_matrix(C, mandatory=range(1, T - 1), windows={v: (0.0, 100.0) for v in range(1, T - 1)})
    r = solve_mission_dp(p)
    assert r.status == "optimal" and r.order == list(range(T)) and r.value == T - 1
    assert r.extra["incumbent_from"] == "walk"
    with mock.patch.object(dp, "_SMALL_BOUND_FROM", 10**9):  # no bounds: the full sweep
        full = solve_mission_dp(p)
    assert full.order == r.order and full.nodes > 4 * r.nodes, (full.nodes, r.nodes)


def _against(k: int, seed: int = 0) -> MissionProblem:
    """``k`` waypoints on direct legs whose time is ``100 - cost``: every order of a subset costs and
    takes its own amount, along one line, so a state's labels are all Pareto-optimal (the earliest
    arrival within a budget that binds no walk: no bound on the cost still to pay cuts a label)."""
    rnd = np.random.default_rng(seed)
    T = k + 2
    C = rnd.integers(1, 60, size=(T, T)).astype(float)
    return problem_from_matrix(C, time=100.0 - C, mandatory=range(1, T - 1), windows={T - 1: (0, 1e6)},
                               objective="arrival", budget=1e6)


def _brute(problem: MissionProblem) -> float:
    from itertools import permutations

    T = problem.T
    values = [evaluate_order(problem, [0, *p, T - 1]) for p in permutations(range(1, T - 1))]
    return min(c.value for c in values if c.feasible)


def test_many_pareto_labels_overflow_to_the_stagewise_sweep() -> None:
    p = _against(6)
    r = solve_mission_dp(p)
    assert r.extra["sweep"] == "stages"  # 5! orders reach each full state: more than 16 labels
    assert r.status == "optimal" and r.value == _brute(p)
    with mock.patch.object(dp, "_SMALL_LABELS", 120):  # room for every order
        d = solve_mission_dp(p)
    assert d.extra["sweep"] == "dense" and d.status == "optimal" and d.value == r.value


def test_few_labels_stay_dense() -> None:
    p = _against(3)
    r = solve_mission_dp(p)
    assert r.extra["sweep"] == "dense" and r.status == "optimal" and r.value == _brute(p)


def test_dense_deadline_at_once_is_unknown_with_the_start_bound() -> None:
    C = np.array([[abs(i - j) for j in range(6)] for i in range(6)], dtype=float)
    p = problem_from_matrix(C, mandatory=[1, 2, 3, 4])
    with mock.patch.object(dp, "_time", Ticks()):
        r = solve_mission_dp(p, deadline=1.5)  # the clock reads 1 at the start, 2 at the first check
    assert r.status == "unknown" and r.order is None
    assert r.bound is not None and r.bound <= solve_mission_dp(p).value


def test_a_near_deadline_leaves_large_missions_to_the_beams() -> None:
    import time

    p = _tight(12)
    assert solve_mission_dp(p, deadline=time.perf_counter() + 60).extra["sweep"] == "dense"
    r = solve_mission_dp(p, deadline=time.perf_counter() + 1e-4)  # the dense sweep may need ~25 ms
    assert r.extra["sweep"] == "stages" and r.status in ("optimal", "feasible", "unknown")


def _tight(k: int) -> MissionProblem:
    """``k`` random points, each with a window of width 2 around its arrival in index order."""
    rnd = np.random.default_rng(3)
    xy = rnd.random((k + 2, 2)) * 100
    C = np.round(np.hypot(*(xy[:, None, :] - xy[None, :, :]).transpose(2, 0, 1)))
    t, windows = 0.0, {}
    for v in range(1, k + 2):
        t += C[v - 1, v]
        windows[v] = (t - 1, t + 1)
    return problem_from_matrix(C, mandatory=range(1, k + 1), windows=windows)


def test_memory_limit_skips_the_dense_tables() -> None:
    # 12 waypoints: the dense tables take 2**12 * 12 states; a limit below them leaves the mission to
    # the stage-wise sweep, which answers when its own labels fit
    p = _tight(12)
    full = solve_mission_dp(p)
    low = solve_mission_dp(p, memory_limit=200_000)
    assert full.extra["sweep"] == "dense" and low.extra["sweep"] == "stages"
    assert full.status == low.status == "optimal" and full.value == low.value


@pytest.mark.parametrize("objective", ["cost", "arrival", "reward"])
def test_optional_open_end_and_precedence(objective: str) -> None:
    # a line 0..5, 5 the virtual end; 4 (reward 10) must come after 2
    C = np.array([[abs(i - j) for j in range(6)] for i in range(6)], dtype=float)
    p = problem_from_matrix(C, mandatory=[1, 3], optional={2: 10, 4: 10}, precedence=[(3, 2)],
                            objective=objective, budget=8, open_end=True)
    r = solve_mission_dp(p)
    assert r.extra["sweep"] == "dense" and r.status == "optimal"
    check = evaluate_order(p, r.order)
    assert check.feasible and check.value == r.value
    with mock.patch.object(dp, "_SMALL_MAX", -1):
        s = solve_mission_dp(p)
    assert s.extra["sweep"] == "stages" and s.value == r.value


@_settings(600)
@given(missions())
def test_stagewise_sweep_with_completion_bounds_matches_oracle(case: dict) -> None:
    # the stage-wise sweep, with completion bounds from its first stage over at most 2 of the
    # mandatory waypoints (a lower bound through some of those left), against the oracle
    with mock.patch.object(dp, "_SMALL_MAX", -1), mock.patch.object(dp, "_STAGE_BOUND_FROM", 0), \
            mock.patch.object(dp, "_STAGE_BOUND_MAX", 2):
        _agree(case, sweep="stages")


@_settings(300)
@given(missions())
def test_stagewise_sweep_with_completion_bounds_over_every_mandatory_waypoint_matches_oracle(case: dict) -> None:
    with mock.patch.object(dp, "_SMALL_MAX", -1), mock.patch.object(dp, "_STAGE_BOUND_FROM", 0):
        _agree(case, sweep="stages")


def test_stagewise_completion_bounds_cut_a_wide_mission() -> None:
    # 12 waypoints in the plane, windows that bind nothing, the stage-wise sweep forced: past
    # _STAGE_BOUND_FROM labels a stage, the cheapest order through the waypoints left cuts most of
    # what the legs into them cannot
    rnd = np.random.default_rng(5)
    T = 14
    xy = rnd.uniform(0, 100, size=(T, 2))
    C = np.rint(np.hypot(*(xy[:, None, :] - xy[None, :, :]).transpose(2, 0, 1)))
    p = problem_from_matrix(C, mandatory=range(1, T - 1), windows={v: (0.0, 1e4) for v in range(1, T - 1)})
    with mock.patch.object(dp, "_SMALL_MAX", -1):
        with mock.patch.object(dp, "_STAGE_BOUND_FROM", 64):
            r = solve_mission_dp(p)
        with mock.patch.object(dp, "_STAGE_BOUND_FROM", 10**12):
            full = solve_mission_dp(p)
    assert r.extra["sweep"] == full.extra["sweep"] == "stages"
    assert r.status == full.status == "optimal" and r.value == full.value
    assert full.nodes > 3 * r.nodes, (full.nodes, r.nodes)  # 12,418 labels against 3,749


def test_stagewise_completion_bounds_stay_within_their_table_size() -> None:
    # a table of 2 ** 14 rows per terminal would pass the byte cap: fewer waypoints are bounded
    T = 14
    x = np.arange(T, dtype=float)
    C = np.abs(x[:, None] - x[None, :])
    p = problem_from_matrix(C, mandatory=range(1, T - 1))
    P = dp._prepare(p)
    sweep = dp._Sweep(P, np.zeros(4), dp.DEFAULT_MEMORY_LIMIT, None)
    with mock.patch.object(dp, "_STAGE_BOUND_BYTES", (1 << 5) * (T + 1) * 8):
        sweep._bounds()
    assert sweep.qterm.size == 5 and sweep.hk.shape == (1 << 5, T + 1)
    assert list(sweep.qterm) == list(P.mord[-5:])
