"""``benchmarks/missions_crosscheck.py``: the mission solvers against the mission oracle, in its quick
mode on 30 instances, and the proof that it can fail (a planted wrong oracle value is reported as a
disagreement with its reproducer)."""

from __future__ import annotations

import dataclasses
import importlib.util
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def bench():
    """``benchmarks/missions_crosscheck.py`` as a module."""
    spec = importlib.util.spec_from_file_location("_missions_crosscheck",
                                                  ROOT / "benchmarks" / "missions_crosscheck.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def _run(bench, out: Path, *extra: str) -> tuple[int, str]:
    code = bench.main(["--quick", "--n", "30", "--out", str(out), *extra])
    return code, out.read_text()


def test_quick_mode_agrees_with_the_oracle_on_30_instances(bench, tmp_path) -> None:
    code, text = _run(bench, tmp_path / "x.md")
    assert text.startswith("commit ")
    assert "30 instances" in text and "**0 disagreement(s), 0 error(s)**" in text, text
    assert code == 0
    assert "| dp | 30 | 30 |" in text and "| cpsat | 30 | 30 |" in text and "| auto | 30 | 30 |" in text
    assert "## Coverage" in text and "Disagreements and errors" not in text


def _plant(bench, monkeypatch, wrong_value) -> list[int]:
    """Make the oracle answer ``wrong_value(value)`` on the first feasible instance; the seeds it
    planted (one)."""
    right = bench.oracle
    planted: list[int] = []

    def wrong(case, drop=None):
        value = right(case, drop)
        if drop is None and value is not None and not planted:
            planted.append(case.seed)
            return wrong_value(value)
        return value

    monkeypatch.setattr(bench, "oracle", wrong)
    return planted


def test_a_planted_wrong_value_is_a_disagreement_with_its_reproducer(bench, tmp_path, monkeypatch) -> None:
    planted = _plant(bench, monkeypatch, lambda value: value + 1.0)
    code, text = _run(bench, tmp_path / "x.md")
    assert planted and code == 1
    seed = planted[0]
    assert "**0 disagreement(s)" not in text
    entry = next(line for line in text.splitlines() if line.startswith(f"* seed {seed}: "))
    assert "`dp`: objective" in entry and "`auto`: objective" in entry and "!= the oracle's" in entry
    assert "| objective N != the oracle's N |" in text  # the kinds table
    assert f"--seed {seed} --n 1 " in text and "mustpass.solve(G, " in text


def test_a_planted_infeasible_is_a_disagreement(bench, tmp_path, monkeypatch) -> None:
    planted = _plant(bench, monkeypatch, lambda value: None)
    code, text = _run(bench, tmp_path / "x.md", "--solvers", "dp")
    assert code == 1 and f"* seed {planted[0]}: `dp`: status optimal" in text
    assert "the oracle finds no walk" in text


def test_ctrl_c_keeps_the_tally_so_far(bench, tmp_path, monkeypatch) -> None:
    run_one = bench.run_one

    def stop_at_the_fifth(case, solvers, tally):
        if tally.done == 4:
            raise KeyboardInterrupt
        run_one(case, solvers, tally)

    monkeypatch.setattr(bench, "run_one", stop_at_the_fifth)
    code, text = _run(bench, tmp_path / "x.md")
    assert code == 130
    assert "interrupted: 4 of 30" in text and "| dp | 4 |" in text


def test_the_solvers_come_from_the_registry(bench, monkeypatch) -> None:
    """A solver that declares the constraints of an instance joins; one that lacks one does not."""
    from mustpass.solvers.registry import get_solver

    dp = get_solver("dp")
    some = dataclasses.replace(dp, name="some", constraints=frozenset({"time_windows"}))
    monkeypatch.setattr(bench, "solver_specs", lambda: [dp, some])
    assert bench.mission_solvers({"time_windows"}) == ["dp", "some", "auto"]
    assert bench.mission_solvers({"time_windows", "budget"}) == ["dp", "auto"]
    assert bench.mission_solvers(set(), only=["auto"]) == ["auto"]


def test_the_instances_mix_every_constraint(bench) -> None:
    used: set[str] = set()
    tags: set[str] = set()
    for seed in range(200):
        case = bench.instance(seed)
        used |= bench.used_constraints(case)
        tags |= case.tags | {f"legs={case.kw['legs']}", f"objective={case.kw['objective']}"}
    from mustpass.solvers.spec import MISSION_CONSTRAINTS

    assert used == set(MISSION_CONSTRAINTS), set(MISSION_CONSTRAINTS) - used
    assert set(bench.COVERAGE) - {"no constraint", *MISSION_CONSTRAINTS} <= tags
