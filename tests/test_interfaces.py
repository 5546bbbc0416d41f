"""Strict, declared interfaces: each case here was silently accepted before."""

from __future__ import annotations

import json
import subprocess
import sys

import networkx as nx
import pytest

import mustpass
from mustpass.cli import main
from mustpass.search.ordering import HintOrdering, Ordering, PriorityOrdering, TowardsEnd
from mustpass.solvers.registry import get_solver
from mustpass.solvers.spec import SolverSpec


@pytest.fixture
def G() -> nx.Graph:
    g = nx.cycle_graph(6)
    nx.set_edge_attributes(g, 1, "weight")
    return g


@pytest.mark.parametrize("solver", ["dp", "bnb", "ilp", "cpsat", "paper", "brute"])
def test_unknown_option_is_refused_naming_the_accepted_ones(G, solver):
    with pytest.raises(mustpass.SolverError, match=r"does not take option 'bogus_option'; it takes: "):
        mustpass.solve(G, 0, 3, [1], solver=solver, bogus_option=5)


def test_a_typo_of_a_solve_parameter_is_refused_with_a_suggestion(G):
    with pytest.raises(mustpass.SolverError, match=r"'time_limt' \(did you mean 'time_limit'\?\)"):
        mustpass.solve(G, 0, 3, [1], time_limt=0.001)


def test_an_option_of_another_solver_is_refused(G):
    with pytest.raises(mustpass.SolverError, match=r"solver 'dp' does not take option 'ordering'"):
        mustpass.solve(G, 0, 3, [1], solver="dp", ordering="nearest")
    with pytest.raises(mustpass.SolverError, match=r"solver 'ilp' does not take option 'workers'"):
        mustpass.solve(G, 0, 3, [1], solver="ilp", workers=2)


def test_options_are_the_engine_keyword_parameters():
    assert get_solver("dp").accepted_options == ("memory_limit", "chunk")
    assert "workers" in get_solver("cpsat").accepted_options
    assert get_solver("brute").accepted_options == ()

    def engine(inst, *, deadline=None, depth=3, **_):
        raise NotImplementedError

    spec = SolverSpec(name="mine", run=engine, exact=True, anytime=False)
    assert spec.accepted_options == ("depth",)
    with pytest.raises(mustpass.SolverError, match="declares options"):
        SolverSpec(name="mine", run=engine, exact=True, anytime=False, options=("width",))


def test_register_refuses_what_is_not_a_spec():
    with pytest.raises(mustpass.SolverError, match="register\\(\\) takes a SolverSpec"):
        mustpass.register("x")


def test_weight_on_a_compiled_graph_must_match(G):
    cg = mustpass.compile_graph(G)
    with pytest.raises(mustpass.SolverError, match="compiled with weight='weight', not 'other'"):
        mustpass.solve(cg, 0, 3, [1], weight="other")
    assert mustpass.solve(cg, 0, 3, [1]).cost == 3


def test_any_iterable_for_mandatory_is_read_once(G):
    sol = mustpass.solve(G, 0, 2, (v for v in [4, 5]))
    assert sol.mandatory_order == [5, 4] and sol.cost == 4  # 0-5-4-5-0-1-2 or the like
    assert mustpass.solve(G, 0, 2, iter([4])).mandatory_order == [4]


def test_stats_extra_never_overwrites_the_fixed_keys(G):
    sol = mustpass.solve(G, 0, 3, [1, 4], solver="ilp")
    st = sol.to_dict()["stats"]
    assert st["time_s"] == sol.stats.time_s and st["nodes"] == sol.stats.nodes
    assert set(st) == {"nodes", "backtracks", "time_s", "extra"}
    assert st["extra"]["k"] == 2
    s = mustpass.Stats(nodes=3, time_s=1.0, extra={"nodes": 99, "time_s": 0.5})
    assert s.to_dict()["nodes"] == 3 and s.to_dict()["time_s"] == 1.0


def test_scenario_at_the_top_level():
    assert mustpass.scenario("maneuver").number_of_nodes() == 15
    assert "exploration" in mustpass.scenario_names()


def test_ordering_protocols_are_runtime_checkable():
    assert isinstance(TowardsEnd(), Ordering)
    assert not isinstance(TowardsEnd(), PriorityOrdering)
    assert not isinstance(TowardsEnd(), HintOrdering)


def test_cpsat_hint_takes_an_order_or_a_hint_ordering(G):
    class Hint:
        def hint(self, inst):
            return list(range(inst.k + 2))

    ref = mustpass.solve(G, 0, 3, [1, 4], solver="dp").cost
    assert mustpass.solve(G, 0, 3, [1, 4], solver="cpsat", hint=Hint()).cost == ref
    with pytest.raises(mustpass.SolverError, match="cpsat's hint"):
        mustpass.solve(G, 0, 3, [1, 4], solver="cpsat", hint=TowardsEnd())


def test_import_mustpass_loads_no_solver_backend():
    code = ("import sys, mustpass; mustpass.scenario('maneuver'); "
            "print([m for m in ('numba', 'highspy', 'ortools', 'torch') if m in sys.modules])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_cli_version(capsys):
    assert main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"mustpass {mustpass.__version__}"


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["evaluate", "maneuver", "--model", "m", "--out", "o", "--per-cardinality", "0"],
         "--per-cardinality: must be at least 1, got 0"),
        (["evaluate", "maneuver", "--model", "m", "--out", "o", "--per-cardinality", "-1"],
         "--per-cardinality: must be at least 1, got -1"),
        (["evaluate", "maneuver", "--model", "m", "--out", "o", "--workers", "0"], "--workers: must be at least 1"),
        (["evaluate", "maneuver", "--model", "m", "--out", "o", "--json"], "unrecognized arguments: --json"),
        (["solve", "maneuver", "--start", "0", "--time-limit", "soon"], "--time-limit: 'soon' is not a number"),
        (["generate", "maneuver", "--out", "x", "--per-pair", "0"], "--per-pair: must be at least 1, got 0"),
        (["generate", "maneuver", "--out", "x", "--decimation", "1.5"], "--decimation: must be between 0 and 1"),
        (["label", "x", "--workers", "0"], "--workers: must be at least 1, got 0"),
        (["dataset", "x", "--holdout", "-1"], "--holdout: must be at least 0, got -1"),
    ],
)
def test_cli_numbers_are_validated_on_one_line(capsys, argv, needle):
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 2 and needle in err and len(err.strip().splitlines()) == 1


def test_cli_probe_is_a_deprecated_alias_of_ordering(capsys):
    argv = ["solve", "maneuver", "--start", "2", "--end", "9", "--mandatory", "0,5", "--solver", "paper", "--json",
            "--time-limit", "120"]
    assert main([*argv, "--ordering", "nearest"]) == 0
    new = json.loads(capsys.readouterr().out)
    assert main([*argv, "--probe", "nearest"]) == 0
    cap = capsys.readouterr()
    assert "--probe is deprecated" in cap.err
    assert new["status"] == json.loads(cap.out)["status"] == "optimal"
    assert json.loads(cap.out)["cost"] == new["cost"]


def test_every_module_imports_first_without_a_cycle():
    """Each module imported first, in a fresh module table: a hidden import cycle
    fails with a partially-initialised module in one of these orders."""
    code = r'''
import importlib, pkgutil, sys
import mustpass
names = [m.name for m in pkgutil.walk_packages(mustpass.__path__, "mustpass.") if m.name != "mustpass.__main__"]
try:
    import torch  # noqa: F401
except ImportError:
    names = [n for n in names if not n.startswith("mustpass.learn")]
bad = []
for name in names:
    for key in [k for k in sys.modules if k == "mustpass" or k.startswith("mustpass.")]:
        del sys.modules[key]
    try:
        importlib.import_module(name)
    except Exception as e:
        bad.append(f"{name}: {type(e).__name__}: {e}")
print(len(names))
print("\n".join(bad))
'''
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    count, *bad = out.strip().splitlines()
    assert int(count) > 30 and bad == []


def test_cli_page_names_every_flag():
    """Every sub-command and every long flag of the parser is on the documentation's CLI page."""
    from pathlib import Path

    from mustpass.cli import _parser

    section = (Path(__file__).resolve().parents[1] / "docs" / "cli.md").read_text()
    sub = next(a for a in _parser()._actions if a.__class__.__name__ == "_SubParsersAction")
    missing = []
    for name, parser in sub.choices.items():
        if f"mustpass {name}" not in section:
            missing.append(name)
        for action in parser._actions:
            for flag in action.option_strings:
                if flag.startswith("--") and flag != "--help" and flag not in section:
                    missing.append(f"{name} {flag}")
    assert missing == []


def test_building_the_parser_imports_no_torch():
    code = "import sys, mustpass.cli; mustpass.cli._parser(); print('torch' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"


def test_the_cli_train_choices_are_the_library_ones():
    pytest.importorskip("torch")
    from mustpass import cli
    from mustpass.learn.model import ARCHS
    from mustpass.learn.train import ARCH_DEFAULTS, LOSSES

    assert cli.ARCHS == tuple(ARCHS) and cli.LOSSES == tuple(LOSSES) and cli.ARCH_DEFAULTS == ARCH_DEFAULTS


def test_every_cli_flag_has_help():
    from mustpass.cli import _parser

    sub = next(a for a in _parser()._actions if a.__class__.__name__ == "_SubParsersAction")
    empty = [f"{name} {max(a.option_strings, key=len)}" for name, q in sub.choices.items()
             for a in q._actions if a.option_strings and not a.help]
    assert empty == []


def test_builtin_traits_match_the_solver_modules():
    """auto ranks built-in solvers by registry.BUILTIN_TRAITS without importing them:
    the traits must be what each module's SPEC declares."""
    from mustpass.solvers import registry

    assert set(registry.BUILTIN_TRAITS) == set(registry.BUILTIN)
    for name, traits in registry.BUILTIN_TRAITS.items():
        spec = registry.get_solver(name)
        if traits is None:
            assert spec.estimate is None, name
        else:
            assert spec.estimate is not None and (spec.exact, spec.anytime, spec.max_k) == traits, name


def test_a_small_auto_solve_in_a_fresh_process_imports_no_numba_and_no_backend():
    """The cold path: auto on 3 mandatory nodes takes dp, which costs every order with
    numpy; nothing else is imported (a cold `mustpass solve` pays no numba start-up)."""
    code = ("import sys, mustpass; G = mustpass.scenario('exploration'); "
            "sol = mustpass.solve(G, '0', '21', ['3', '5', '9']); "
            "print(sol.solver, sol.status.value, [m for m in ('numba', 'highspy', 'ortools', 'torch') if m in sys.modules], "
            "sorted(m.rsplit('.', 1)[1] for m in sys.modules if m.startswith('mustpass.solvers.')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split(" ", 3)
    assert out[:3] == ["auto:dp", "optimal", "[]"], out
    assert "bnb" not in out[3] and "cpsat" not in out[3] and "ilp" not in out[3], out


def test_induced_subgraph_keeps_the_parent_order_whatever_the_hash_seed():
    """``induced_subgraph`` lists the nodes in the parent's order (with data); networkx's
    ``G.subgraph(set)`` follows the set's order, which for string ids changes with
    ``PYTHONHASHSEED``: checked in two fresh processes."""
    import os

    from mustpass.graph import induced_subgraph

    code = ("import networkx as nx; from mustpass.graph import induced_subgraph as f; "
            "G = nx.DiGraph(); G.add_weighted_edges_from((str(i), str((7 * i) % 500), i) for i in range(500)); "
            "keep = {str(i) for i in range(0, 500, 3)}; "
            "print(list(f(G, keep).nodes)[:20], list(G.subgraph(keep).copy().nodes)[:20])")
    outs = [subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                           env={**os.environ, "PYTHONHASHSEED": seed}).stdout for seed in ("1", "2")]
    ours = [o.split("] [")[0] for o in outs]
    theirs = [o.split("] [")[1] for o in outs]
    assert ours[0] == ours[1]
    assert theirs[0] != theirs[1]  # what the helper is for
    G = nx.Graph()
    G.graph["name"] = "g"
    G.add_node("a", x=1)
    G.add_weighted_edges_from([("a", "b", 2), ("b", "c", 3), ("c", "d", 4)])
    H = induced_subgraph(G, ["d", "a", "b"])
    assert list(H.nodes) == ["a", "b", "d"] and H.nodes["a"] == {"x": 1} and H.graph["name"] == "g"
    assert sorted(H.edges(data="weight")) == [("a", "b", 2)]
