"""``mustpass solve`` with mission flags: windows, service times, precedence, optional
rewards, objectives, budgets, leg kinds and an open end; errors are one line, exit 2."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from mustpass.cli import main

FIGURE3 = Path(__file__).resolve().parents[1] / "examples" / "figure3.json"


def run(capsys, *argv) -> tuple[int, str, str]:
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def _file(tmp_path: Path, name: str, text: str) -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def test_windows_and_service_reach_the_schedule(capsys, tmp_path):
    tw = _file(tmp_path, "tw.csv", "node,earliest,latest\n6,20,30\n")
    st = _file(tmp_path, "st.csv", "node,time\n0,2\n")
    code, out, _ = run(capsys, "solve", FIGURE3, "--start", 3, "--end", 1, "--mandatory", "0,6",
                       "--time-windows", tw, "--service-time", st, "--objective", "arrival", "--json")
    assert code == 0
    d = json.loads(out)
    assert d["status"] == "optimal" and d["objective_kind"] == "arrival"
    six = next(e for e in d["schedule"] if e["node"] == "6")
    assert six["start"] >= 20 and six["start"] <= 30
    zero = next(e for e in d["schedule"] if e["node"] == "0")
    assert zero["departure"] - zero["start"] == 2
    assert d["schedule"][-1]["node"] == "1" and d["objective"] == d["schedule"][-1]["start"]


def test_open_end_optional_reward_and_budget(capsys, tmp_path):
    opt = _file(tmp_path, "opt.csv", "node,reward\n6,10\n4,1\n")
    code, out, _ = run(capsys, "solve", FIGURE3, "--start", 3, "--end", "any", "--optional", opt,
                       "--objective", "reward", "--budget", 100)
    assert code == 0
    assert "objective (reward): 11" in out and "schedule:" in out


def test_precedence_file_and_direct_legs(capsys, tmp_path):
    pre = _file(tmp_path, "pre.csv", "6,0\n")
    code, out, _ = run(capsys, "solve", FIGURE3, "--start", 3, "--end", 1, "--mandatory", "0,6",
                       "--precedence", pre, "--json")
    assert code == 0
    assert json.loads(out)["served"] == ["6", "0"]
    code, out, _ = run(capsys, "solve", FIGURE3, "--start", 3, "--end", 1, "--mandatory", "0,6",
                       "--legs", "direct", "--json")
    assert json.loads(out)["status"] == "infeasible" and code == 1


@pytest.mark.parametrize(
    "flags, words",
    [
        (["--time-windows", "tw_bad.csv"], ["earliest"]),
        (["--time-windows", "tw_unknown.csv"], ["--time-windows", "99"]),
        (["--objective", "reward"], ["budget"]),
        (["--end", "any", "--objective", "arrival"], ["end"]),
        (["--service-time", "missing.csv"], ["missing.csv"]),
    ],
)
def test_bad_mission_flags_exit_2_with_one_line(capsys, tmp_path, flags, words):
    _file(tmp_path, "tw_bad.csv", "node,earliest,latest\n6,30,20\n")
    _file(tmp_path, "tw_unknown.csv", "node,earliest,latest\n99,0,20\n")
    flags = [str(tmp_path / f) if f.endswith(".csv") else f for f in flags]
    code, out, err = run(capsys, "solve", FIGURE3, "--start", 3, "--end", 1, "--mandatory", "0,6", *flags)
    assert code == 2 and out == ""
    line = err.strip()
    assert "\n" not in line and "Traceback" not in line
    for w in words:
        assert w in line, (w, line)


@pytest.mark.shared_data
@pytest.mark.parametrize("fmt, rel", [("tsptw", "tsptw/instances/Dumas/n20w20.001.txt"), ("sop", "sop/ESC07.sop"),
                                      ("orienteering", "orienteering/Tsiligirides_1/tsiligirides_problem_1_budget_05.txt")])
def test_published_mission_files_solve_to_their_value(capsys, shared_data, fmt, rel):
    path = shared_data / rel
    assert path.is_file(), path
    code, out, _ = run(capsys, "solve", path, "--format", fmt)
    assert code == 0 and "status: optimal" in out
    published = next(line for line in out.splitlines() if line.startswith("published value:")).split(":")[1]
    objective = next(line for line in out.splitlines() if line.startswith("objective")).split(":")[1].split()[0]
    assert float(objective) == float(published)


def test_mission_files_name_their_own_ends(capsys, tmp_path):
    code, _, err = run(capsys, "solve", tmp_path / "x.txt", "--format", "tsptw", "--start", "1")
    assert code == 2 and "--start" in err and "\n" not in err.strip()
