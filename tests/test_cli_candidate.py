"""The command line's way past the memory ceiling for TSPLIB coordinate files:
``--candidate knn`` (the sparse nearest-neighbour graph), named by the error message,
and ``mustpass info`` reporting such a file's size without building its complete graph."""

from __future__ import annotations

import contextlib
import io
import json
import random

import pytest

import mustpass.cli

N = 3000


@pytest.fixture()
def big(tmp_path, monkeypatch):
    monkeypatch.setenv("MUSTPASS_MAX_MEMORY", "64M")  # the complete graph of 3,000 nodes needs more
    rng = random.Random(0)
    path = tmp_path / "big3k.tsp"
    lines = ["NAME: big3k", "TYPE: TSP", f"DIMENSION: {N}", "EDGE_WEIGHT_TYPE: EUC_2D", "NODE_COORD_SECTION"]
    lines += [f"{i + 1} {rng.randint(0, 10000)} {rng.randint(0, 10000)}" for i in range(N)]
    path.write_text("\n".join(lines + ["EOF", ""]))
    return path


def run(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = mustpass.cli.main(argv)
    return code, out.getvalue(), err.getvalue()


def test_info_reports_the_size_without_building_the_graph(big):
    code, out, err = run(["info", str(big), "--json"])
    assert code == 0, err
    info = json.loads(out)
    assert info["nodes"] == N and info["edges"] == N * (N - 1) // 2 and info["directed"] is False
    assert "not built" in info["complete_graph"] and "--candidate knn" in info["complete_graph"]
    code, out, err = run(["info", str(big), "--json", "--candidate", "knn", "--neighbours", "5"])
    assert code == 0, err
    knn = json.loads(out)
    assert knn["nodes"] == N and N * 5 // 2 <= knn["edges"] <= N * 5


def test_the_error_names_the_flag_and_the_flag_works(big):
    code, out, err = run(["solve", str(big), "--start", "1", "--end", "2", "--mandatory", "3,4"])
    assert code == 2 and "--candidate knn" in err and "candidate='knn'" not in err and len(err.splitlines()) == 1
    code, out, err = run(["solve", str(big), "--start", "1", "--end", "2", "--mandatory", "3,4", "--candidate",
                          "knn", "--json"])
    assert code == 0, err
    assert json.loads(out)["status"] == "optimal"


def test_knn_on_what_is_not_a_tsplib_file_is_a_usage_error(tmp_path):
    code, _, err = run(["info", "maneuver", "--candidate", "knn"])
    assert code == 2 and "TSPLIB" in err and len(err.splitlines()) == 1
