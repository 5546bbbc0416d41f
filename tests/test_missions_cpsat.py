"""The CP-SAT mission engine against a brute-force enumeration written here (every subset of the
optional waypoints, every order), on small random missions: each constraint alone and all together,
integral and float data, and the status mapping."""

from __future__ import annotations

import itertools
import math
import time

import numpy as np
import pytest

pytest.importorskip("ortools")

from mustpass.errors import MustpassError, SolverError  # noqa: E402
from mustpass.solvers.missions.cpsat import solve_mission_cpsat  # noqa: E402
from mustpass.solvers.missions.problem import MissionProblem, problem_from_matrix  # noqa: E402


def walk(p: MissionProblem, order):
    """``(feasible, cost, arrival, reward)`` of ``order`` under the mission semantics, from the
    problem's arrays alone."""
    T, end = p.T, p.T - 1
    pos = {v: i for i, v in enumerate(order)}
    if any(p.mandatory[v] and v not in pos for v in range(T)):
        return False, math.inf, math.inf, 0.0
    for a, b in p.precedence:
        if b in pos and a != 0 and not (a in pos and pos[a] < pos[b]):
            return False, math.inf, math.inf, 0.0
    t = max(p.start_time, p.earliest[0])
    if t > p.latest[0]:
        return False, math.inf, math.inf, 0.0
    dep = t + p.service[0]
    cost = 0.0
    for u, v in zip(order, order[1:]):
        c, d = (0.0, 0.0) if (p.open_end and v == end) else (p.cost[u, v], p.time[u, v])
        if not (math.isfinite(c) and math.isfinite(d)):
            return False, math.inf, math.inf, 0.0
        cost += c
        st = max(dep + d, p.earliest[v])
        if st > p.latest[v]:
            return False, math.inf, math.inf, 0.0
        dep = st + (0.0 if v == end else p.service[v])
    if p.budget is not None and cost > p.budget:
        return False, math.inf, math.inf, 0.0
    reward = sum(p.reward[v] for v in order if p.optional[v])
    return True, cost, st, reward


def key(p: MissionProblem, order):
    """The value to minimise (the reward objective: ``(-reward, cost)``), or None when infeasible."""
    ok, cost, arrival, reward = walk(p, order)
    if not ok:
        return None
    if p.objective == "cost":
        left = sum(p.reward[v] for v in range(1, p.T - 1) if p.optional[v] and v not in order)
        return (cost + left,)
    if p.objective == "arrival":
        return (arrival,)
    return (-reward, cost)


def brute(p: MissionProblem):
    """The best key over every walk, or None when no walk is feasible."""
    T = p.T
    mand = [v for v in range(1, T - 1) if p.mandatory[v]]
    opt = [v for v in range(1, T - 1) if p.optional[v]]
    best = None
    for r in range(len(opt) + 1):
        for sub in itertools.combinations(opt, r):
            for perm in itertools.permutations(mand + list(sub)):
                k = key(p, [0, *perm, T - 1])
                if k is not None and (best is None or k < best):
                    best = k
    return best


def random_problem(rng: np.random.Generator, features: set[str], floats: bool = False) -> MissionProblem:
    T = int(rng.integers(3, 8))
    w = T - 2
    C = rng.integers(0, 20, size=(T, T)).astype(float)
    if floats:
        C = C + rng.random((T, T)).round(3) if rng.random() < 0.5 else C + rng.random((T, T))
    np.fill_diagonal(C, 0)
    if "missing" in features:
        C[rng.random((T, T)) < 0.2] = math.inf
    kw: dict = {}
    if "time" in features:
        Tm = rng.integers(0, 15, size=(T, T)).astype(float)
        Tm[~np.isfinite(C)] = math.inf
        kw["time"] = Tm
    waypoints = list(range(1, T - 1))
    optional = {}
    if "optional" in features:
        for v in waypoints:
            if rng.random() < 0.5:
                optional[v] = float(rng.integers(0, 30)) + (round(float(rng.random()), 2) if floats else 0)
    mandatory = [v for v in waypoints if v not in optional]
    if "windows" in features:
        windows = {}
        for v in range(T):
            if rng.random() < 0.6:
                e = float(rng.integers(0, 40))
                windows[v] = (e, e + float(rng.integers(0, 40)))
        kw["windows"] = windows
    if "service" in features:
        kw["service"] = {v: float(rng.integers(0, 6)) for v in range(T) if rng.random() < 0.6}
    if "start_time" in features:
        kw["start_time"] = float(rng.integers(0, 10))
    if "precedence" in features and w >= 2:
        pairs = set()
        for _ in range(int(rng.integers(1, w + 1))):
            a, b = rng.choice(waypoints, size=2, replace=False)
            pairs.add((int(a), int(b)))
        if rng.random() < 0.2:
            pairs.add((0, int(rng.choice(waypoints))))
        kw["precedence"] = sorted(pairs)
    objective = "cost"
    if "reward" in features:
        objective = "reward"
        if not optional:
            optional = {v: float(rng.integers(1, 30)) for v in waypoints}
            mandatory = []
    elif "arrival" in features:
        objective = "arrival"
    if "budget" in features or objective == "reward":
        fin = C[np.isfinite(C)]
        kw["budget"] = float(rng.integers(0, int(fin.sum() / T) + 5)) + (0.37 if floats else 0)
    if "open_end" in features:
        kw["open_end"] = True
    return problem_from_matrix(C, mandatory=mandatory, optional=optional, objective=objective, **kw)


def check(p: MissionProblem, tol: float = 1e-9) -> str:
    r = solve_mission_cpsat(p)
    best = brute(p)
    if best is None:
        assert r.status == "infeasible", (r, p)
        assert r.order is None
        return r.status
    assert r.status == "optimal", (r, best)
    k = key(p, r.order)
    assert k is not None, f"returned order {r.order} is infeasible"
    if p.objective == "reward":
        assert r.value == pytest.approx(-best[0], abs=tol)
        assert -k[0] == pytest.approx(r.value, abs=tol)
        assert k[1] == pytest.approx(best[1], abs=max(tol, 1e-9) if r.extra["exact"] else r.extra["tolerance"] * 2)
    else:
        assert r.value == pytest.approx(best[0], abs=tol), (r, best)
        assert k[0] == pytest.approx(r.value, abs=1e-9)
    assert r.order[0] == 0 and r.order[-1] == p.T - 1
    return r.status


FEATURES = ["missing", "time", "optional", "windows", "service", "start_time", "precedence", "budget",
            "open_end", "arrival", "reward"]


@pytest.mark.parametrize("feature", FEATURES)
def test_each_constraint_alone(feature):
    rng = np.random.default_rng(100 + FEATURES.index(feature))
    statuses = [check(random_problem(rng, {feature})) for _ in range(20)]
    assert "optimal" in statuses


def test_constraints_together():
    rng = np.random.default_rng(7)
    seen = {"optimal": 0, "infeasible": 0}
    for i in range(90):
        feats = {f for f in FEATURES if rng.random() < 0.5}
        if "reward" in feats:
            feats.discard("arrival")
        seen[check(random_problem(rng, feats))] += 1
    for f in [{"windows", "service", "precedence", "optional", "budget", "time"},
              {"windows", "service", "precedence", "optional", "arrival", "open_end"},
              {"windows", "precedence", "reward", "time", "service"}]:
        for _ in range(10):
            seen[check(random_problem(rng, f))] += 1
    assert seen["optimal"] > 30 and seen["infeasible"] > 5, seen


def test_float_data_within_tolerance():
    rng = np.random.default_rng(11)
    inexact = 0
    for _ in range(40):
        feats = {f for f in FEATURES if rng.random() < 0.4} - {"arrival"}
        p = random_problem(rng, feats, floats=True)
        r = solve_mission_cpsat(p)
        inexact += not r.extra["exact"]
        best = brute(p)
        if best is None:
            assert r.status == "infeasible"
            continue
        assert r.status == "optimal"
        k = key(p, r.order)
        assert k is not None  # conservative rounding: the walk holds with the float data
        tol = r.extra["tolerance"] * 2 + 1e-9
        target = -best[0] if p.objective == "reward" else best[0]
        assert r.value == pytest.approx(target, abs=tol)
    assert inexact > 10


def test_three_decimals_are_exact():
    C = [[0, 1.25, 3.5], [1.25, 0, 1.125], [3.5, 1.125, 0]]
    r = solve_mission_cpsat(problem_from_matrix(C, mandatory=[1]))
    assert r.extra["scale"] == 1000 and r.extra["exact"] and r.extra["tolerance"] == 0
    assert r.status == "optimal" and r.value == 2.375 and r.bound == 2.375


def test_window_forces_a_costlier_order():
    # 0 -> 1 -> 2 -> 3 is cheapest, but 2 closes at 4: only 0 -> 2 -> 1 -> 3 keeps it
    C = np.array([[0, 1, 3, 9], [1, 0, 1, 1], [3, 1, 0, 5], [9, 1, 5, 0]], dtype=float)
    p = problem_from_matrix(C, mandatory=[1, 2], windows={2: (0, 3)})
    r = solve_mission_cpsat(p)
    assert r.status == "optimal" and r.order == [0, 2, 1, 3] and r.value == 5


def test_window_met_exactly_keeps_the_order():
    # 0 -> 1 -> 2 reaches 2 exactly at its latest time 2: the only feasible order
    C = np.array([[0, 1, 5, 9], [9, 0, 1, 1], [9, 1, 0, 1], [9, 9, 9, 0]], dtype=float)
    p = problem_from_matrix(C, mandatory=[1, 2], windows={2: (0, 2)})
    r = solve_mission_cpsat(p)
    assert r.status == "optimal" and r.order == [0, 1, 2, 3] and r.value == 3
    p = problem_from_matrix(C, mandatory=[1, 2], windows={2: (0, 1.999)})
    assert solve_mission_cpsat(p).status == "infeasible"


def test_precedence_with_zero_time_legs():
    C = np.zeros((4, 4))
    p = problem_from_matrix(C, mandatory=[1, 2], precedence=[(2, 1)], objective="arrival")
    r = solve_mission_cpsat(p)
    assert r.status == "optimal" and r.order == [0, 2, 1, 3]


def test_infeasible_and_unknown():
    C = np.array([[0, 5, 9], [5, 0, 5], [9, 5, 0]], dtype=float)
    r = solve_mission_cpsat(problem_from_matrix(C, mandatory=[1], windows={1: (0, 2)}))
    assert r.status == "infeasible" and r.order is None
    r = solve_mission_cpsat(problem_from_matrix(C, mandatory=[1], budget=9))
    assert r.status == "infeasible"
    r = solve_mission_cpsat(problem_from_matrix(C, mandatory=[1]), deadline=time.perf_counter() - 1)
    assert r.status == "unknown" and r.order is None


def test_feasible_with_bound_on_time_out():
    rng = np.random.default_rng(3)
    T = 60
    pts = rng.random((T, 2)) * 1000
    C = np.rint(np.hypot(*(pts[:, None, :] - pts[None, :, :]).transpose(2, 0, 1)))
    p = problem_from_matrix(C, mandatory=range(1, T - 1))
    r = solve_mission_cpsat(p, deadline=time.perf_counter() + 1.0)
    assert r.status in ("feasible", "optimal", "unknown")
    if r.status == "feasible":
        assert r.bound is not None and r.bound <= r.value
        assert key(p, r.order)[0] == pytest.approx(r.value)


def test_bad_input():
    C = np.array([[0, 1, 2], [1, 0, 1], [2, 1, 0]], dtype=float)
    with pytest.raises(SolverError, match="earliest > latest"):
        solve_mission_cpsat(problem_from_matrix(C, mandatory=[1], windows={1: (5, 2)}))
    with pytest.raises(SolverError, match="workers"):
        solve_mission_cpsat(problem_from_matrix(C, mandatory=[1]), workers=0)
    with pytest.raises(MustpassError, match="MissionProblem"):
        solve_mission_cpsat(C)
