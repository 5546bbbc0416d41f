"""The branch-and-cut mission engine (:func:`mustpass.solvers.missions.bc.solve_mission_bc`) against a
brute force over :func:`evaluate_order` and the label-setting engine.

Random small missions (every waypoint mandatory, the cost objective): directed and symmetric matrices
with missing legs, windows that bind and windows that hardly do, service times, precedence chains and
cycles, budgets, tours (the end a copy of the start). The engine must agree with the brute force on the
value, prove infeasibility exactly when no order works, and return orders that ``evaluate_order``
accepts at the value reported. On the shared data, a few small Solomon-Potvin-Bengio and SOP instances
reach their published values.
"""

from __future__ import annotations

import importlib.util
import itertools
import math
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from mustpass.errors import MustpassError
from mustpass.solvers.missions.bc import accepts, solve_mission_bc
from mustpass.solvers.missions.dp import solve_mission_dp
from mustpass.solvers.missions.problem import (
    MissionProblem,
    evaluate_order,
    problem_from_matrix,
)

ROOT = Path(__file__).resolve().parents[1]


def _brute(p: MissionProblem) -> tuple[float | None, list[int] | None]:
    best: tuple[float | None, list[int] | None] = (None, None)
    for perm in itertools.permutations(range(1, p.T - 1)):
        order = [0, *perm, p.T - 1]
        check = evaluate_order(p, order)
        if check.feasible and (best[0] is None or check.value < best[0]):
            best = (check.value, order)
    return best


def _random_mission(seed: int) -> MissionProblem:
    """A random mission of 3 to 8 terminals (see the module docstring for the mix)."""
    rng = np.random.default_rng(seed)
    k = int(rng.integers(1, 7))  # waypoints
    tour = rng.random() < 0.3
    T = k + 2
    n = k + 1 if tour else k + 2  # places: with a tour the end is the start's copy
    pts = rng.uniform(0, 20, size=(n, 2))
    D = np.sqrt(((pts[:, None, :] - pts[None, :, :]) ** 2).sum(-1))
    if rng.random() < 0.4:
        D = D * rng.uniform(0.7, 1.5, size=D.shape)  # directed
    if rng.random() < 0.5:
        D = np.round(D)
    else:
        D = np.round(D, 2)
    if tour:
        C = np.zeros((T, T))
        C[:n, :n] = D
        C[:n, T - 1] = D[:, 0]
        C[T - 1, :n] = D[0, :]
        C[0, T - 1] = C[T - 1, 0] = 0.0
    else:
        C = D
    if rng.random() < 0.3:
        holes = rng.random(C.shape) < 0.15
        C = np.where(holes, np.inf, C)
    np.fill_diagonal(C, 0.0)
    time_m = None
    if rng.random() < 0.2:
        time_m = np.where(np.isfinite(C), np.round(C * rng.uniform(0.5, 1.5, size=C.shape), 1), np.inf)
        np.fill_diagonal(time_m, 0.0)
    windows: dict[int, tuple[float, float]] = {}
    kind = rng.choice(["none", "loose", "binding"])
    if kind != "none":
        # windows around a random order's schedule
        perm = [0, *(rng.permutation(k) + 1).tolist(), T - 1]
        Tm = C if time_m is None else time_m
        t, at = 0.0, {}
        for u, v in itertools.pairwise(perm):
            leg = Tm[u, v] if math.isfinite(Tm[u, v]) else 10.0
            t += leg + 1.0
            at[v] = t
        width = 4.0 if kind == "binding" else 40.0
        for v in range(1, T):
            if rng.random() < 0.8:
                lo = max(0.0, at[v] - float(rng.uniform(0, width)))
                windows[v] = (round(lo, 2), round(at[v] + float(rng.uniform(0, width)), 2))
        if tour and T - 1 in windows and rng.random() < 0.5:
            windows[0] = (0.0, windows[T - 1][1])
    service = {v: float(rng.choice([0.0, 1.0, 2.5])) for v in range(T - 1)} if rng.random() < 0.5 else None
    if service is not None and kind == "none":
        service = None if rng.random() < 0.5 else service
    precedence: list[tuple[int, int]] = []
    r = rng.random()
    if k >= 2 and r < 0.5:
        for _ in range(int(rng.integers(1, k + 1))):
            a, b = (int(v) for v in rng.choice(np.arange(1, T - 1), size=2, replace=False))
            if (b, a) not in precedence or rng.random() < 0.3:  # a cycle now and then
                precedence.append((a, b))
    if r > 0.9:
        precedence.append((0, int(rng.integers(1, T - 1))))
    budget = None
    if rng.random() < 0.2:
        budget = float(rng.uniform(10, 80))
    return problem_from_matrix(C, time=time_m, mandatory=range(1, T - 1), windows=windows, service=service,
                               precedence=precedence, budget=budget, start_time=float(rng.choice([0.0, 0.0, 3.0])))


def _agree(p: MissionProblem, **kwargs: object) -> str:
    value, _ = _brute(p)
    r = solve_mission_bc(p, **kwargs)
    if value is None:
        assert r.status == "infeasible", (r.status, r.value, r.message)
        return "infeasible"
    assert r.status == "optimal", (r.status, r.message, value)
    check = evaluate_order(p, r.order)
    assert check.feasible, check.reason
    assert r.value == check.value
    assert abs(r.value - value) <= 1e-9 * max(1.0, abs(value)), (r.value, value)
    assert r.bound is not None and r.bound <= r.value + 1e-9
    return "optimal"


@pytest.mark.parametrize("block", range(8))
def test_bc_matches_brute_force(block: int) -> None:
    seen = {"optimal": 0, "infeasible": 0}
    for seed in range(block * 40, block * 40 + 40):
        seen[_agree(_random_mission(seed), warm="none")] += 1
    assert seen["optimal"] > 0


def test_the_random_missions_cover_both_outcomes() -> None:
    outcomes = {_brute(_random_mission(s))[0] is None for s in range(80)}
    assert outcomes == {True, False}


@pytest.mark.parametrize("seed", range(40))
def test_bc_agrees_with_dp(seed: int) -> None:
    p = _random_mission(1000 + seed)
    a = solve_mission_bc(p, warm="none")
    b = solve_mission_dp(p)
    assert a.status == b.status
    if a.status == "optimal":
        assert abs(a.value - b.value) <= 1e-9 * max(1.0, abs(b.value))


@pytest.mark.parametrize("seed", range(20))
def test_bc_with_the_dp_start(seed: int) -> None:
    _agree(_random_mission(2000 + seed))


def _windows_ring(n: int, width: float, seed: int = 0) -> MissionProblem:
    """A tour over ``n`` random places with windows of ``width`` around a random order's schedule."""
    rng = np.random.default_rng(seed)
    pts = rng.uniform(0, 100, size=(n, 2))
    D = np.round(np.sqrt(((pts[:, None, :] - pts[None, :, :]) ** 2).sum(-1)))
    T = n + 1
    C = np.zeros((T, T))
    C[:n, :n] = D
    C[:n, n] = D[:, 0]
    C[n, :n] = D[0, :]
    perm = [0, *(rng.permutation(n - 1) + 1).tolist(), n]
    t, windows = 0.0, {}
    for u, v in itertools.pairwise(perm):
        t += C[u, v]
        windows[v] = (max(0.0, t - width), t + width)
    return problem_from_matrix(C, mandatory=range(1, n), windows=windows)


def test_windows_and_precedence_need_cuts() -> None:
    p = _windows_ring(12, 100.0, seed=1)
    r = solve_mission_bc(p, warm="none")
    d = solve_mission_dp(p)
    assert r.status == d.status == "optimal"
    assert r.value == pytest.approx(d.value)
    lazy = solve_mission_bc(p, warm="none", times=False)  # the windows by infeasible-path cuts alone
    assert lazy.status == "optimal" and lazy.value == pytest.approx(d.value)
    assert lazy.extra["path_cuts"] > 0


def test_deadline_gives_a_valid_bound() -> None:
    p = _windows_ring(30, 300.0, seed=1)
    exact = solve_mission_dp(p)
    r = solve_mission_bc(p, deadline=time.perf_counter() + 0.3, warm="none")
    assert r.status in ("optimal", "feasible", "unknown")
    if exact.status == "optimal" and r.bound is not None:
        assert r.bound <= exact.value + 1e-6
    if r.order is not None:
        assert evaluate_order(p, r.order).value == r.value


def test_precedence_cycle_is_infeasible() -> None:
    C = np.ones((5, 5))
    p = problem_from_matrix(C, mandatory=[1, 2, 3], precedence=[(1, 2), (2, 3), (3, 1)])
    r = solve_mission_bc(p, warm="none")
    assert r.status == "infeasible" and "cycle" in r.message


def test_windows_force_a_precedence() -> None:
    C = np.array([[0, 1, 5, 9], [1, 0, 1, 5], [5, 1, 0, 1], [9, 5, 1, 0]], dtype=float)
    p = problem_from_matrix(C, mandatory=[1, 2], windows={1: (6, 9), 2: (0, 5)})
    r = solve_mission_bc(p, warm="none")
    assert r.status == "optimal" and r.order == [0, 2, 1, 3] and r.value == 11.0


def test_budget_below_every_walk_is_infeasible() -> None:
    C = np.array([[0, 2, 2, 9], [2, 0, 1, 2], [2, 1, 0, 2], [9, 2, 2, 0]], dtype=float)
    assert solve_mission_bc(problem_from_matrix(C, mandatory=[1, 2], budget=5.0), warm="none").value == 5.0
    r = solve_mission_bc(problem_from_matrix(C, mandatory=[1, 2], budget=4.99), warm="none")
    assert r.status == "infeasible"


def test_tiny_missions() -> None:
    assert solve_mission_bc(problem_from_matrix([[0, 3], [3, 0]])).value == 3.0
    r = solve_mission_bc(problem_from_matrix([[0, 1, 9], [1, 0, 1], [9, 1, 0]], mandatory=[1],
                                             windows={1: (0, 0.5)}))
    assert r.status == "infeasible"


def test_accepts() -> None:
    C = [[0, 1, 2], [1, 0, 1], [2, 1, 0]]
    assert accepts(problem_from_matrix(C, mandatory=[1], windows={1: (0, 4)}, precedence=[(1, 2)]))
    assert not accepts(problem_from_matrix(C, optional={1: 3.0}))
    assert not accepts(problem_from_matrix(C, mandatory=[1], objective="arrival"))
    assert not accepts(problem_from_matrix(C, mandatory=[1], open_end=True))
    with pytest.raises(MustpassError, match="bc engine takes"):
        solve_mission_bc(problem_from_matrix(C, optional=[1]))
    with pytest.raises(MustpassError, match="warm must be"):
        solve_mission_bc(problem_from_matrix(C, mandatory=[1]), warm="greedy")


# --------------------------------------------------------------------------------------
# Published instances


def _bench() -> object:
    spec = importlib.util.spec_from_file_location("_bench_missions", ROOT / "benchmarks" / "missions.py")
    mod = importlib.util.module_from_spec(spec)
    sys.path.insert(0, str(ROOT / "benchmarks"))
    try:
        spec.loader.exec_module(mod)  # type: ignore[union-attr]
    finally:
        sys.path.remove(str(ROOT / "benchmarks"))
    return mod


@pytest.mark.shared_data
@pytest.mark.parametrize("folder,name", [("tsptw/instances/SolomonPotvinBengio", "rc_202.2.txt"),
                                         ("tsptw/instances/SolomonPotvinBengio", "rc_205.1.txt"),
                                         ("sop", "ESC11.sop"), ("sop", "br17.10.sop")])
def test_published_values(shared_data: Path, folder: str, name: str) -> None:
    from mustpass.io import read_sop, read_tsptw

    bench = _bench()
    reader = read_sop if folder == "sop" else read_tsptw
    d = reader(shared_data / folder / name)
    p = bench.to_problem(d)  # type: ignore[attr-defined]
    r = solve_mission_bc(p, deadline=time.perf_counter() + 60, warm="none")
    assert r.status == "optimal" and r.extra["proof"] == "bc"
    assert abs(r.value - d.published) <= 0.006
    assert evaluate_order(p, r.order).feasible


# ---------------------------------------------------------------------------- the or-opt kernels


def _random_order_problem(seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """An asymmetric cost matrix, a transitively closed precedence matrix (the start before all, all
    before the end) and a random order that keeps it."""
    from mustpass.solvers.missions.problem import transitive

    rng = np.random.default_rng(seed)
    T = int(rng.integers(4, 12))
    C = rng.integers(1, 100, size=(T, T)).astype(float)
    before = np.zeros((T, T), dtype=bool)
    before[0, 1:] = True
    before[:-1, T - 1] = True
    rank = rng.permutation(np.arange(1, T - 1))  # the pairs follow one hidden order, so they are acyclic
    if T > 4:
        for _ in range(int(rng.integers(0, T))):
            a, b = sorted(rng.choice(T - 2, size=2, replace=False))
            before[rank[a], rank[b]] = True
    before = transitive(before)
    order = [0]
    left = set(range(1, T - 1))
    while left:  # a random order that keeps the precedences
        ready = [v for v in left if not any(before[u, v] for u in left if u != v)]
        v = int(rng.choice(ready))
        order.append(v)
        left.remove(v)
    return C, before, np.array([*order, T - 1], dtype=np.int64)


def _keeps(before: np.ndarray, o: list[int]) -> bool:
    return all(not before[o[j], o[i]] for i in range(len(o)) for j in range(i + 1, len(o)))


def _cost(C: np.ndarray, o: list[int]) -> float:
    return float(sum(C[a, b] for a, b in itertools.pairwise(o)))


@pytest.mark.parametrize("seed", range(40))
def test_or_opt_kernels_keep_the_precedences_and_end_at_a_local_optimum(seed: int) -> None:
    from mustpass.solvers.missions import bc_kernel

    C, before, start = _random_order_problem(seed)
    assert _keeps(before, start.tolist())
    o = start.copy()
    got = bc_kernel.run_moves(C, before, o, 3, 1e-9, np.empty_like(o))
    walk = o.tolist()
    assert sorted(walk) == sorted(start.tolist()) and walk[0] == 0 and walk[-1] == len(walk) - 1
    assert _keeps(before, walk) and got == _cost(C, walk) <= _cost(C, start.tolist())
    # no move of a run of 1 to 3 waypoints to any place that keeps the precedences gains (checked by brute force)
    n = len(walk)
    for i in range(1, n - 1):
        for j in range(i, min(i + 3, n - 1)):
            seg, rest = walk[i:j + 1], walk[:i] + walk[j + 1:]
            for k in range(1, len(rest)):
                cand = rest[:k] + seg + rest[k:]
                if _keeps(before, cand):
                    assert _cost(C, cand) >= got - 1e-9, (walk, cand)
    best = start.copy()
    value = bc_kernel.iterated_moves(C, before, best, 50, 3, 3, 1e-9, seed)
    assert _keeps(before, best.tolist()) and value == _cost(C, best.tolist()) <= got


@pytest.mark.shared_data
@pytest.mark.parametrize("name", ["p43.2.sop", "ESC78.sop"])
def test_the_search_reaches_published_sop_values(shared_data: Path, name: str) -> None:
    """From a cheapest-next walk, 2 s of iterated or-opt come within 1 % of the published value
    (it reaches it on both on this machine; dp's first walks were 1-13 % above)."""
    from mustpass.io import read_sop
    from mustpass.solvers.missions import bc

    d = read_sop(shared_data / "sop" / name)
    p = _bench().to_problem(d)  # type: ignore[attr-defined]
    prep = bc._prepare(p)
    walk = bc._search(p, prep, None, time.perf_counter() + 2.0)
    check = evaluate_order(p, walk)
    assert check.feasible and check.value <= 1.01 * d.published, check.value
