"""The CLI through main([...]): output, --json, exit codes, errors without tracebacks."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from mustpass.cli import main

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "figure3.json"


@pytest.fixture
def csv_graph(tmp_path):
    p = tmp_path / "g.csv"
    p.write_text("u,v,weight\na,b,1\nb,c,2\nc,d,1\na,d,10\nx,y,1\n")
    return p


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_solve_json(capsys, csv_graph):
    code, out, err = run(capsys, "solve", csv_graph, "--start", "a", "--end", "d", "--mandatory", "c", "--json")
    assert code == 0, err
    obj = json.loads(out)
    assert obj["status"] == "optimal" and obj["cost"] == 4
    assert obj["path"] == ["a", "b", "c", "d"] and obj["mandatory_order"] == ["c"]
    assert set(obj) >= {"status", "cost", "path", "mandatory_order", "lower_bound", "gap", "solver", "stats"}
    assert set(obj["stats"]) >= {"nodes", "backtracks", "time_s"}


def test_solve_human_summary_and_plot(capsys, tmp_path):
    png = tmp_path / "walk.png"
    code, out, err = run(capsys, "solve", EXAMPLE, "--start", "3", "--end", "1", "--mandatory", "0,6",
                         "--plot", png)
    assert code == 0, err
    assert "status: optimal" in out and "path (" in out
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_mandatory_all_and_file(capsys, csv_graph, tmp_path):
    code, out, _ = run(capsys, "solve", csv_graph, "--start", "a", "--end", "a", "--mandatory", "b,c,d", "--json")
    cost = json.loads(out)["cost"]
    f = tmp_path / "m.txt"
    f.write_text("b\n\nc\nd\n")
    code, out, _ = run(capsys, "solve", csv_graph, "--start", "a", "--mandatory", f"@{f}", "--json")
    assert code == 0 and json.loads(out)["cost"] == cost
    # `all` includes x and y, unreachable from a: proved infeasible, exit 1
    code, out, err = run(capsys, "solve", csv_graph, "--start", "a", "--mandatory", "all", "--json")
    assert code == 1 and json.loads(out)["status"] == "infeasible"
    assert "not reachable" in json.loads(out)["message"]


def test_directed_csv(capsys, tmp_path):
    p = tmp_path / "arcs.csv"
    p.write_text("u,v,weight\n1,2,1\n2,3,1\n3,1,1\n")
    code, out, _ = run(capsys, "solve", p, "--start", "2", "--end", "1", "--directed", "--json")
    assert code == 0 and json.loads(out)["cost"] == 2
    code, out, _ = run(capsys, "solve", p, "--start", "2", "--end", "1", "--json")
    assert json.loads(out)["cost"] == 1


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["--start", "zz", "--end", "a"], "start node 'zz' is not in the graph"),
        (["--start", "a", "--end", "a", "--mandatory", "q"], "mandatory node 'q'"),
        (["--start", "a", "--solver", "nope"], "unknown solver 'nope'"),
        (["--start", "a", "--mandatory", "required"], "names no required nodes"),
        (["--start", "a", "--mandatory", "@/no/such/file"], "cannot read"),
        (["--start", "a", "--time-limit", "-2"], "--time-limit: must be at least 0"),
        (["--start", "a", "--workers", "0"], "--workers: must be at least 1"),
        (["--start", "a", "--solver", "dp", "--workers", "2"], "--workers is not an option of solver 'dp'"),
        (["--start", "a", "--solver", "dp", "--ordering", "nearest"], "--ordering is not an option of solver 'dp'"),
        (["--start", "a", "--workers", "2"], "--workers needs a named --solver"),
    ],
)
def test_bad_usage_exit_2_one_line(capsys, csv_graph, argv, needle):
    code, out, err = run(capsys, "solve", csv_graph, *argv)
    assert code == 2
    assert needle in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1


def test_bad_files_exit_2(capsys, tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("u,v,weight\na,b,-3\n")
    code, _, err = run(capsys, "solve", bad, "--start", "a")
    assert code == 2 and "negative" in err
    code, _, err = run(capsys, "info", tmp_path / "missing.graphml")
    assert code == 2 and "Traceback" not in err
    weird = tmp_path / "g.xyz"
    weird.write_text("1 2 3\n")
    code, _, err = run(capsys, "info", weird)
    assert code == 2 and "format" in err


def test_argparse_errors_exit_2(capsys, csv_graph):
    code, _, err = run(capsys, "solve", csv_graph)  # --start missing
    assert code == 2 and "--start" in err
    code, _, _ = run(capsys, "frobnicate")
    assert code == 2


def test_time_limit_exit_codes(capsys, tmp_path):
    from mustpass.io import write_graph
    from mustpass.random_graphs import random_geometric, random_instance

    G = random_geometric(300, seed=4)
    p = tmp_path / "geo.graphml"
    write_graph(G, p)
    s, d, M = random_instance(G, 80, seed=2)
    code, out, _ = run(capsys, "solve", p, "--start", s, "--end", d, "--mandatory", ",".join(map(str, M)),
                       "--solver", "cpsat", "--time-limit", "0.3", "--json")
    obj = json.loads(out)
    assert obj["status"] in ("feasible", "unknown", "optimal")
    assert code == (0 if obj["status"] != "unknown" else 1)


def test_info_and_solvers(capsys, csv_graph):
    code, out, _ = run(capsys, "info", csv_graph, "--json")
    info = json.loads(out)
    assert code == 0 and info["nodes"] == 6 and info["edges"] == 5 and info["connected_components"] == 2
    assert info["weight_min"] == 1 and info["weight_max"] == 10 and info["instance_count_C_n"] == 2**4 * 30
    code, out, _ = run(capsys, "solvers")
    assert code == 0 and "dp" in out and "cpsat" in out


def test_info_instance_count_stays_readable(capsys, tmp_path):
    p = tmp_path / "path70.csv"
    p.write_text("u,v,weight\n" + "".join(f"{i},{i + 1},1\n" for i in range(69)))
    assert main(["info", str(p), "--json"]) == 0
    count = json.loads(capsys.readouterr().out)["instance_count_C_n"]
    assert count.startswith("1.43e+24") and "2^68 * 70 * 69" in count  # C_70 = 1.4256e24


def test_solve_probe_path_option(capsys):
    from mustpass.cli import main

    argv = ["solve", "maneuver", "--start", "2", "--end", "9", "--mandatory", "0,5,8", "--json"]
    assert main([*argv, "--solver", "dp"]) == 0
    ref = json.loads(capsys.readouterr().out)["cost"]
    for path in ("follow", "dijkstra", "none"):
        assert main([*argv, "--solver", "paper", "--probe-path", path, "--ordering", "reversed",
                     "--time-limit", "120"]) == 0
        got = json.loads(capsys.readouterr().out)
        assert got["status"] == "optimal" and got["cost"] == ref, path
    assert main([*argv, "--solver", "bnb", "--probe-path", "follow"]) == 2
    assert "--probe-path is not an option of solver 'bnb'" in capsys.readouterr().err


def test_walk_bound_flag_is_the_paper_solvers(capsys):
    argv = ["solve", "exploration", "--start", "0", "--end", "21", "--mandatory", "3,7,11,15", "--json"]
    assert main([*argv, "--solver", "paper", "--walk-bound", "--time-limit", "60"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["status"] == "optimal" and out["stats"]["extra"]["walk_bound"] >= out["cost"]
    assert main([*argv, "--solver", "dp", "--walk-bound"]) == 2
    assert "--walk-bound is not an option of solver 'dp'" in capsys.readouterr().err
