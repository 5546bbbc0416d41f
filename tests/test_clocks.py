"""Clocks that hold: stopped solvers return their best walk, a deadline in the past never
raises, one-off costs are paid at import or by ``warm_up``.

No test here depends on the machine's speed: deadlines are already in the past,
clocks are replaced by ones that tick per read (or stand still), and the only real
waits are on imports and calls that sleep far longer than the wait.
"""

from __future__ import annotations

import math
import sys
import time

import networkx as nx
import numpy as np
import pytest

import mustpass
from mustpass import Status
from mustpass.problem import make_instance
from mustpass.random_graphs import random_geometric, random_instance
from mustpass.solvers import warmup
from mustpass.solvers.registry import get_solver

from _clocks import Ticks
from _instances import check_solution, random_case

CLOSURE_ANYTIME = ("dp", "bnb", "ilp", "cpsat")


@pytest.fixture(scope="module")
def terrain():
    G = random_geometric(400, seed=21)
    return G, mustpass.compile_graph(G)


@pytest.fixture(scope="module")
def warm():
    """Backends loaded, so that the engines reach them under any deadline."""
    return warmup.warm_up("dp", "bnb", "ilp", "cpsat", "paper")


class _Frozen:
    """A clock that stands still."""

    def __init__(self, now: float = 0.0) -> None:
        self.now = now

    def perf_counter(self) -> float:
        return self.now


def _check_order(inst, res) -> None:
    """A stopped engine's result: a walk (a permutation of the terminals) at its cost."""
    assert res.status in (Status.FEASIBLE, Status.OPTIMAL), res
    T = inst.closure.dist.shape[0]
    assert res.order[0] == 0 and res.order[-1] == T - 1 and sorted(res.order) == list(range(T))
    assert math.isclose(res.cost, inst.closure.order_cost(res.order))


# ---- a deadline already passed ------------------------------------------------------


@pytest.fixture(scope="module")
def twenty(terrain):
    """20 mandatory nodes on the terrain, and their optimum (dp, no limit)."""
    G, cg = terrain
    s, d, M = random_instance(G, 20, seed=5)
    return s, d, M, mustpass.solve(cg, s, d, M, solver="dp").cost


@pytest.mark.parametrize("name", CLOSURE_ANYTIME)
def test_time_limit_zero_returns_the_heuristic_walk(terrain, twenty, name):
    """time_limit=0: every anytime closure solver still returns a walk, as feasible,
    no cheaper than the optimum, with a bound not above the optimum."""
    G, cg = terrain
    s, d, M, opt = twenty
    sol = mustpass.solve(cg, s, d, M, solver=name, time_limit=0)
    assert sol.status is Status.FEASIBLE
    assert "time limit" in sol.message
    mustpass.verify(G, s, d, M, sol.path, cost=sol.cost)
    assert sol.lower_bound <= opt + 1e-9 <= sol.cost + 2e-9, (sol.lower_bound, opt, sol.cost)


@pytest.mark.parametrize("name", CLOSURE_ANYTIME)
def test_engines_under_a_deadline_in_the_past(terrain, name):
    """The engine itself, handed a deadline long gone, returns a walk without raising."""
    G, cg = terrain
    s, d, M = random_instance(G, 18, seed=6)
    inst = make_instance(cg, s, d, M)
    res = get_solver(name).run(inst, deadline=time.perf_counter() - 10.0)
    _check_order(inst, res)
    assert res.status is Status.FEASIBLE
    assert res.lower_bound is None or res.lower_bound <= res.cost + 1e-9  # the engine's own, unclamped


@pytest.mark.parametrize("block", range(3))
def test_a_deadline_in_the_past_never_raises(block):
    """Every solver (auto included) on random cases, directed or not, closed walks,
    unreachable nodes: a valid status and, with a walk, a walk that verifies."""
    names = ["auto", "dp", "bnb", "ilp", "cpsat", "paper", "brute"]
    for seed in range(block * 25, block * 25 + 25):
        G, s, d, M = random_case(seed)
        for name in names:
            sol = mustpass.solve(G, s, d, M, solver=name, time_limit=0)
            check_solution(G, s, d, M, sol)


def test_dp_past_deadline_skips_the_sweep(terrain):
    G, cg = terrain
    s, d, M = random_instance(G, 22, seed=2)
    inst = make_instance(cg, s, d, M)
    res = get_solver("dp").run(inst, deadline=time.perf_counter() - 1.0)
    _check_order(inst, res)
    assert res.nodes == 0 and "0 of" in res.message


# ---- clocks that tick: every phase boundary --------------------------------------------


@pytest.mark.parametrize("name", ["bnb", "ilp", "cpsat", "dp"])
def test_every_phase_boundary_returns_a_walk(terrain, warm, name, monkeypatch):
    """With a clock that ticks per read in the engine's module, a deadline of n ticks
    stops the engine after n clock reads, between some two of its phases: for every n
    up to past the end of the run, the result is a walk (feasible, or optimal once
    the run completes)."""
    import importlib

    G, cg = terrain
    s, d, M = random_instance(G, {"dp": 16, "cpsat": 12}.get(name, 40), seed=9)
    inst = make_instance(cg, s, d, M)
    inst.closure  # noqa: B018
    module = importlib.import_module({"ilp": "mustpass.solvers.ilp.loop"}.get(name, f"mustpass.solvers.{name}"))
    engine = get_solver(name).run
    statuses = set()
    for n in range(1, 40):
        monkeypatch.setattr(module, "time", Ticks())
        res = engine(inst, deadline=float(n))
        _check_order(inst, res)
        statuses.add(res.status)
    assert Status.FEASIBLE in statuses


# ---- cpsat's hint -------------------------------------------------------------------------


@pytest.fixture(scope="module")
def hard_cpsat():
    G = random_geometric(1000, seed=3)
    s, d, M = random_instance(G, 150, seed=150)
    inst = make_instance(G, s, d, M)
    inst.closure  # noqa: B018
    return G, s, d, M, inst


def test_cpsat_returns_the_callers_hint_when_stopped(hard_cpsat):
    G, s, d, M, inst = hard_cpsat
    T = inst.closure.dist.shape[0]
    hint = [0, *reversed(range(1, T - 1)), T - 1]
    res = get_solver("cpsat").run(inst, deadline=time.perf_counter() - 1.0, hint=hint)
    assert res.status is Status.FEASIBLE and res.order == hint
    sol = mustpass.solve(G, s, d, M, solver="cpsat", time_limit=0, hint=hint)
    assert sol.status is Status.FEASIBLE
    assert math.isclose(sol.cost, inst.closure.order_cost(hint))


def test_cpsat_returns_its_heuristic_hint_when_cpsat_found_nothing(hard_cpsat, warm, monkeypatch):
    """CP-SAT runs (its clock stands still: it gets a few hundredths of a second on 150
    terminals, too little to find a walk) or is left running at the deadline: either
    way the heuristic hint comes back as feasible."""
    from mustpass.search.heuristics import nearest_neighbour_order
    from mustpass.solvers import cpsat

    G, s, d, M, inst = hard_cpsat
    nn = inst.closure.order_cost(nearest_neighbour_order(inst.closure.dist))
    arcs = int(np.isfinite(inst.closure.dist).sum())  # as the engine counts them
    start_s = cpsat._BUILD_S_PER_ARC * arcs + cpsat._MIN_SOLVE_S
    monkeypatch.setattr(cpsat, "time", _Frozen(0.0))
    res = cpsat.solve_cpsat(inst, deadline=warmup.REPORT_MARGIN + start_s + 0.01)
    _check_order(inst, res)
    assert res.status is Status.FEASIBLE and res.cost <= nn  # the hint (NN: its local search had no time) or better

    monkeypatch.setattr(cpsat, "run_until", lambda fn, seconds, name="": (False, None))  # still running at the deadline
    res = cpsat.solve_cpsat(inst, deadline=warmup.REPORT_MARGIN + start_s + 0.01)
    _check_order(inst, res)
    assert res.status is Status.FEASIBLE and res.extra["cpsat_status"] == "STOPPED_AT_DEADLINE"
    assert "hint" in res.message


def test_cpsat_rejects_a_hint_that_is_not_an_order(hard_cpsat):
    inst = hard_cpsat[4]
    T = inst.closure.dist.shape[0]
    for bad in ([0, 1, T - 1], [1, 0, *range(2, T)], [0, *range(1, T - 1), 1]):
        with pytest.raises(mustpass.SolverError, match="hint must order"):
            get_solver("cpsat").run(inst, deadline=None, hint=bad)


# ---- paper ------------------------------------------------------------------------------


def test_paper_under_any_tick_deadline_keeps_a_valid_status(warm, monkeypatch):
    """The paper's planner, stopped after n clock reads for every n: a valid status,
    its incumbent (a walk that verifies) when it has one; never an exception."""
    from mustpass.solvers import paper

    G = mustpass.scenario("exploration")
    s, d, M = random_instance(G, 6, seed=3)
    inst = make_instance(G, s, d, M)
    for n in (1, 2, 3, 5, 8, 13, 40, 200, 1000):
        monkeypatch.setattr(paper, "time", Ticks())
        res = paper.solve_paper(inst, deadline=float(n))
        assert res.status in (Status.OPTIMAL, Status.FEASIBLE, Status.UNKNOWN)
        if res.status.has_path:
            assert mustpass.verify(G, s, d, M, [inst.node(i) for i in res.path]) == pytest.approx(res.cost)


def test_paper_plan_ranks_arcs_as_the_per_node_scan(terrain):
    """The one-pass rank lists equal the per-node scans they replaced (same arcs, same order)."""
    from mustpass.search.ordering import make_ordering
    from mustpass.solvers import paper

    G, cg = terrain
    s, d, M = random_instance(G, 5, seed=4)
    inst = make_instance(cg, s, d, M)
    arcs = paper._useful_arcs(inst, paper._useful_nodes(inst))
    plan = paper._plan(inst, arcs, make_ordering(None, "dijkstra"), "follow")
    from scipy.sparse.csgraph import dijkstra

    to_end = dijkstra(cg.reverse_csr, directed=True, indices=inst.end)
    rank = sorted(range(arcs.n), key=lambda a: (float(arcs.w[a]) + float(to_end[arcs.hl[a]]), a))
    assert plan.out_ranked == {v: [a for a in rank if arcs.tl[a] == v] for v in arcs.out_arcs}
    assert plan.in_ranked == {v: [a for a in rank if arcs.hl[a] == v] for v in arcs.in_arcs}


# ---- one-off costs: kernels at import, backends in the background -------------------------


def test_kernels_loaded_at_import_are_the_ones_the_engines_call(terrain, monkeypatch):
    """Importing a solver module loads its numba kernels with the argument types the
    engine passes: solves afterwards (the time-out paths included) compile nothing new."""
    from mustpass.search import bounds, heuristics
    from mustpass.solvers import bnb, dp_kernel
    from mustpass.solvers.ilp import separation

    kernels = [heuristics._nn, heuristics._local_search, dp_kernel.sweep, bnb._dfs, bnb._open_bound,
               bounds.held_karp_multipliers, separation.stoer_wagner_cuts]
    before = [len(f.signatures) for f in kernels]
    assert all(before), "every kernel is loaded at import"
    assert {"heuristics", "dp", "bnb", "ilp"} <= set(warmup.KERNEL_LOAD_S)
    G, cg = terrain
    for directed in (False, True):
        H = random_geometric(200, seed=3, directed=directed, one_way=0.3 if directed else 0.0)
        s, d, M = random_instance(H, 14, seed=1)
        for name in ("dp", "bnb", "ilp"):
            assert mustpass.solve(H, s, d, M, solver=name).status is Status.OPTIMAL
    s, d, M = random_instance(G, 80, seed=2)
    inst = make_instance(cg, s, d, M)
    monkeypatch.setattr(bnb, "time", Ticks())
    assert bnb.solve_bnb(inst, deadline=12.0).status is Status.FEASIBLE  # stopped in the search: _open_bound
    assert [len(f.signatures) for f in kernels] == before


def test_backend_imports_in_the_background(tmp_path, monkeypatch):
    (tmp_path / "mustpass_slow_backend.py").write_text("import time\ntime.sleep(0.5)\nVALUE = 7\n")
    (tmp_path / "mustpass_unused_backend.py").write_text("VALUE = 8\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    name = "mustpass_slow_backend"
    assert warmup.backend(name, wait=warmup.IMPORT_GUARD + 0.01) is None  # started, not waited for
    assert name in warmup._loads
    assert warmup.backend(name).VALUE == 7  # no limit: waits for it
    assert warmup.backend(name, wait=0.0).VALUE == 7  # loaded: returned at once
    assert warmup.backend("mustpass_unused_backend", wait=0.0) is None  # no time to wait: not started
    assert "mustpass_unused_backend" not in warmup._loads and "mustpass_unused_backend" not in sys.modules
    with pytest.raises(ModuleNotFoundError):
        warmup.backend("mustpass_no_such_backend", wait=5.0)
    assert warmup.backend("json") is sys.modules["json"]


def test_run_until():
    assert warmup.run_until(lambda: 3, None) == (True, 3)
    assert warmup.run_until(lambda: 4, 5.0) == (True, 4)
    assert warmup.run_until(lambda: time.sleep(0.5), 0.01) == (False, None)
    with pytest.raises(ZeroDivisionError):
        warmup.run_until(lambda: 1 / 0, 5.0)


def test_warm_up_reports_every_solver(monkeypatch):
    """Every solver, and for each the time between two readings of the clock around it
    (a clock that ticks per read: exactly one unit, so each figure is that solver's own)."""
    import mustpass.warmup as warmup_module

    warmup.warm_up()
    monkeypatch.setattr(warmup_module, "time", Ticks())
    from mustpass.solvers.registry import BUILTIN

    costs = warmup.warm_up()
    assert set(costs) == set(BUILTIN) >= {"bnb", "brute", "cpsat", "dp", "ilp", "paper"}
    assert costs == dict.fromkeys(costs, 1.0)
    for name in warmup.BACKENDS.values():
        assert name in sys.modules


def test_warm_up_loads_the_mission_engines():
    """A solver that takes missions is warmed on missions too: its engines (and their kernels) are
    imported before any clock starts, the prize-collecting tree among them."""
    import subprocess

    code = ("import sys, mustpass; mustpass.warm_up('bac', 'dp'); "
            "print(' '.join(m for m in ('orienteering', 'prize_lp', 'bc', 'dp') "
            "if 'mustpass.solvers.missions.' + m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, check=True)
    assert out.stdout.split() == ["orienteering", "prize_lp", "bc", "dp"], out.stderr


def test_walk_result():
    G = nx.path_graph(4)
    nx.set_edge_attributes(G, 1, "weight")
    inst = make_instance(G, 0, 3, [1, 2])
    res = warmup.walk_result(inst, [0, 1, 2, 3], "stopped", nodes=5)
    assert res.status is Status.FEASIBLE and res.cost == 3 and res.nodes == 5 and res.message == "stopped"
    assert warmup.walk_result(inst, None, "stopped").status is Status.UNKNOWN
