"""Engines against an independent optimum, before the driver touches their answer.

``solve()`` clamps what an engine returns (an ``optimal`` answer gets ``bound = cost``,
an ``infeasible`` one ``inf``, a stopped one ``min(bound, cost)``), so a bound above the
optimum, a wrong proof, shows only in the engine's own :class:`SolverResult`. Here each
exact engine runs on instances that pass the driver's shortcuts (``engine_case``: at
least one mandatory node, every one reachable from the start and reaching the end;
``infeasible_case``: the same, with no walk), and its raw result is checked against
``_oracle`` (networkx's Dijkstra and a plain-Python Held-Karp; nothing of mustpass):

* a walk costs no less than the optimum, exactly the optimum when ``optimal``;
* the bound never exceeds the optimum (within the weights' tolerance), at optimality
  and when a fake clock stops the engine after any number of clock reads;
* a ``feasible`` answer's gap, from the engine's bound and from the driver's, is at
  least the true gap recomputed from the optimum;
* ``infeasible`` exactly when the oracle finds no walk: each engine's own proof.
"""

from __future__ import annotations

import ast
import functools
import importlib
import math
import subprocess
import sys
import time
from pathlib import Path

import pytest

import mustpass
from mustpass import Status
from mustpass.api import _finish
from mustpass.problem import make_instance
from mustpass.solvers import warmup
from mustpass.solvers.registry import get_solver

import _oracle
from _clocks import Ticks
from _instances import engine_case, infeasible_case, reaches_engine

TESTS = Path(__file__).resolve().parent

#: Every exact engine, its module (where it reads the clock), the cases it gets and its options.
ENGINES = {
    "dp": ("mustpass.solvers.dp", {"chunk": 64}),
    "bnb": ("mustpass.solvers.bnb", {}),
    "cpsat": ("mustpass.solvers.cpsat", {}),
    "ilp": ("mustpass.solvers.ilp.loop", {}),
    "brute": ("mustpass.solvers.brute", {}),
    "paper": ("mustpass.solvers.paper", {"backtrack_limit": 1000}),
}
CASES = 120
PAPER_CASES = 30  # the CP planner is slow: fewer and smaller instances
INFEASIBLE_CASES = 60
#: The most mandatory nodes an engine gets: brute tries k! orders in Python, paper is a CP search.
MAX_K = {"paper": 4, "brute": 7}


@pytest.fixture
def warm(name):
    """The engine's backend loaded, so that it reaches it under any deadline (one engine
    at a time: a fault in one engine fails its own tests only)."""
    return warmup.warm_up(name)


def _case(name: str, seed: int):
    return engine_case(seed, max_k=MAX_K.get(name, 10))


@functools.lru_cache(maxsize=None)
def _optimum(kind: str, seed: int, max_k: int) -> float:
    G, s, d, M = engine_case(seed, max_k=max_k) if kind == "engine" else infeasible_case(seed)
    return _oracle.optimum(G, s, d, M)


def _opt(name: str, seed: int) -> float:
    return _optimum("engine", seed, MAX_K.get(name, 10))


def _walk_cost(inst, res) -> float:
    """The engine's walk costed on the graph: its terminal order by the oracle's
    distances, or its raw path edge by edge."""
    G = inst.graph.source
    if res.path is not None:
        nodes = [inst.node(i) for i in res.path]
        return mustpass.verify(G, nodes[0], nodes[-1], [inst.node(m) for m in inst.mandatory], nodes)
    terminals = [inst.start, *inst.mandatory, inst.end]
    return _oracle.order_cost(G, [inst.node(terminals[t]) for t in res.order])


def check_raw(inst, res, opt: float, where: str) -> None:
    """One raw engine result against the optimum ``opt``."""
    tol = _oracle.tolerance(opt)
    lb = res.lower_bound
    if res.status is Status.INFEASIBLE:
        assert opt == math.inf, f"{where}: infeasible, but the oracle walks it at {opt}"
        return
    if lb is not None:
        assert lb <= opt + tol, f"{where}: bound {lb} above the optimum {opt} ({res.status.value})"
    if not res.status.has_path:
        return
    assert math.isfinite(opt), f"{where}: {res.status.value} walk where the oracle finds none"
    cost = _walk_cost(inst, res)
    assert math.isclose(cost, res.cost, rel_tol=1e-9, abs_tol=1e-9), f"{where}: claims {res.cost}, walks {cost}"
    assert cost >= opt - tol, f"{where}: walk {cost} below the optimum {opt}"
    if res.status is Status.OPTIMAL:
        assert math.isclose(cost, opt, rel_tol=1e-9, abs_tol=1e-9), f"{where}: 'optimal' {cost}, optimum {opt}"
        return
    true_gap = (cost - opt) / cost if cost else 0.0
    if lb is not None and math.isfinite(lb) and cost:
        assert (cost - lb) / cost >= true_gap - 1e-9, f"{where}: gap below the true gap {true_gap}"
    sol = _finish(inst, res, "engine", "", None, True, 0.0)
    assert sol.lower_bound <= opt + tol, f"{where}: the driver's bound {sol.lower_bound} above {opt}"
    assert sol.gap is not None and sol.gap >= true_gap - 1e-9, f"{where}: gap {sol.gap} below {true_gap}"


# ---- the oracle and the generators --------------------------------------------------------


@pytest.mark.parametrize("name", ["_oracle.py", "_mission_oracle.py"])
def test_the_oracles_import_nothing_of_mustpass(name):
    """The oracles share no code with what they check: no import of mustpass (the
    solvers, the closure, the search code), neither written nor at run time."""
    tree = ast.parse((TESTS / name).read_text())
    imported = {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    imported |= {n.module or "" for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
    assert imported, name
    imported.discard("__future__")
    assert not {m for m in imported if m == "mustpass" or m.startswith(("mustpass.", "_"))}, imported
    module = name.removesuffix(".py")
    code = (f"import sys; sys.path.insert(0, {str(TESTS)!r}); import {module}; "
            "print(sorted(m for m in sys.modules if m.split('.')[0] == 'mustpass'))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]", out


def test_the_oracle_on_hand_made_cases():
    import networkx as nx

    G = nx.Graph()
    G.add_weighted_edges_from([(0, 1, 1), (1, 2, 1), (0, 3, 5), (3, 2, 1), (1, 3, 1)])
    assert _oracle.optimum(G, 0, 2, [3]) == 3  # 0-1-3-2
    assert _oracle.optimum(G, 0, 0, [2, 3]) == 5  # 0-1-2-3-1-0
    assert _oracle.optimum(G, 0, 2, []) == 2
    assert _oracle.optimal_next(G, 0, 2, [3]) == [1]
    D = nx.DiGraph()
    D.add_weighted_edges_from([("s", "a", 1), ("a", "d", 1), ("s", "b", 1), ("b", "d", 1)])
    assert _oracle.optimum(D, "s", "d", ["a"]) == 2
    assert _oracle.optimum(D, "s", "d", ["a", "b"]) == math.inf
    assert _oracle.matrix_optimum([[0, 5, 1, 9], [9, 0, 9, 1], [9, 1, 0, 9], [9, 9, 9, 0]]) == 3


def test_the_generators_reach_the_engines(record_property):
    """The driver settles no instance of ``engine_case`` or ``infeasible_case`` itself
    (judged by the driver's own checks): at least 90 % reach an engine; more than a
    third of ``engine_case`` have k > 6 (dp's numba sweep); every ``infeasible_case``
    has no walk."""
    shares = {}
    for gen in (engine_case, infeasible_case):
        reach = big = 0
        for seed in range(CASES):
            G, s, d, M = gen(seed)
            inst = make_instance(G, s, d, M)
            driver = inst.k > 0 and inst.closure.unreachable() is None
            assert driver == reaches_engine(G, s, d, M), (gen.__name__, seed)
            reach += driver
            big += inst.k > 6
            if gen is infeasible_case:
                assert _optimum("infeasible", seed, 10) == math.inf, seed
        shares[gen.__name__] = reach / CASES
        record_property(f"{gen.__name__}_reaching_an_engine", reach / CASES)
        print(f"{gen.__name__}: {reach}/{CASES} reach an engine, {big} with k > 6")
        assert reach >= 0.9 * CASES, shares
        if gen is engine_case:
            assert big >= CASES / 3, big


# ---- at optimality --------------------------------------------------------------------------


@pytest.mark.parametrize("name", list(ENGINES))
def test_engine_results_bracket_the_optimum(warm, name):
    """Each engine's raw result on random instances: ``optimal`` at the oracle's
    optimum with a bound not above it (``paper``: stopped by its backtrack limit now
    and then, its walk no cheaper than the optimum)."""
    _, options = ENGINES[name]
    run = get_solver(name).run
    cases = PAPER_CASES if name == "paper" else CASES
    statuses = []
    for seed in range(cases):
        G, s, d, M = _case(name, seed)
        inst = make_instance(G, s, d, M)
        res = run(inst, deadline=None, **options)
        check_raw(inst, res, _opt(name, seed), f"{name} seed {seed}")
        statuses.append(res.status)
    optimal = statuses.count(Status.OPTIMAL)
    assert optimal >= (0.6 if name == "paper" else 0.97) * cases, (name, optimal, cases)


@pytest.mark.parametrize("name", list(ENGINES))
def test_engines_prove_infeasibility(warm, name):
    """Directed instances past the driver's pairwise check with no walk: every engine
    proves them ``infeasible`` itself (``paper``: or stops at its backtrack limit
    without a walk), with an infinite bound; ``solve()`` reports the engine's proof."""
    _, options = ENGINES[name]
    run = get_solver(name).run
    proved, tried = [], 0
    target = INFEASIBLE_CASES if name != "paper" else INFEASIBLE_CASES // 2
    for seed in range(400):
        G, s, d, M = infeasible_case(seed)
        inst = make_instance(G, s, d, M)
        if inst.k > MAX_K.get(name, 10):
            continue
        if tried == target:
            break
        tried += 1
        res = run(inst, deadline=None, **options)
        where = f"{name} infeasible seed {seed}"
        check_raw(inst, res, _optimum("infeasible", seed, 10), where)
        assert not res.status.has_path, where
        if res.status is Status.INFEASIBLE:
            proved.append(seed)
            assert res.lower_bound == math.inf, where
        else:
            assert name == "paper" and res.status is Status.UNKNOWN, (where, res)
    assert tried == target and len(proved) >= (0.6 if name == "paper" else 1.0) * tried, (name, len(proved), tried)
    G, s, d, M = infeasible_case(proved[0])
    sol = mustpass.solve(G, s, d, M, solver=name, **options)
    assert sol.status is Status.INFEASIBLE and "not reachable" not in sol.message, sol.message


# ---- under time limits (fake clocks) ----------------------------------------------------------


TICKS = (1, 2, 3, 4, 6, 9, 14, 22, 35, 60)


@pytest.mark.parametrize("name", [name for name in ENGINES if name != "brute"])  # brute: no clock below 4096 orders
def test_stopped_engines_keep_their_bound_below_the_optimum(warm, name, monkeypatch):
    """Each engine with a clock that ticks per read in its module, stopped after n reads
    for n from 1 to past the end of the run: whatever it returns (``unknown``, a
    ``feasible`` walk with a bound, ``optimal``), its bound is not above the oracle's
    optimum and a ``feasible`` gap is at least the true one."""
    module_name, options = ENGINES[name]
    module = importlib.import_module(module_name)
    run = get_solver(name).run
    statuses = set()
    seeds = [seed for seed in range(60) if len(set(_case(name, seed)[3])) >= 4][:8 if name != "paper" else 4]
    for seed in seeds:
        G, s, d, M = _case(name, seed)
        inst = make_instance(G, s, d, M)
        inst.closure  # noqa: B018  (built before the clock is replaced)
        for n in TICKS:
            monkeypatch.setattr(module, "time", Ticks())
            res = run(inst, deadline=float(n), **options)
            check_raw(inst, res, _opt(name, seed), f"{name} seed {seed} after {n} ticks")
            statuses.add(res.status)
        monkeypatch.setattr(module, "time", time)
    assert Status.OPTIMAL in statuses and len(statuses) >= 2, (name, statuses)
