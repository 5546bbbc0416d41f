"""No stale answers, numbers that cannot lie, every error a sentence (CLI and API)."""

from __future__ import annotations

import json
import math

import networkx as nx
import pytest

import mustpass
from mustpass.cli import main


def _cycle(n: int = 4) -> nx.Graph:
    G = nx.cycle_graph(n)
    nx.set_edge_attributes(G, 1, "weight")
    return G


def test_a_change_along_the_walk_after_compiling_is_refused():
    G = _cycle()
    cg = mustpass.compile_graph(G)
    sol = mustpass.solve(cg, 0, 2, [3])  # 0-3-2 in the snapshot
    assert sol.path == [0, 3, 2] and sol.cost == 2
    G[0][3]["weight"] = 100
    with pytest.raises(mustpass.GraphError, match="changed after compile_graph.*costs 2 as compiled but 101"):
        mustpass.solve(cg, 0, 2, [3])
    assert mustpass.solve(mustpass.compile_graph(G), 0, 2, [3]).cost == 4  # compiled again: 0-1-2-3-2


def test_the_snapshot_answers_for_the_graph_as_compiled():
    G = _cycle()
    cg = mustpass.compile_graph(G)
    G[0][1]["weight"] = 100  # off the walk 0-3-2 the snapshot finds
    sol = mustpass.solve(cg, 0, 2, [3])
    assert sol.status == "optimal" and sol.cost == 2 and sol.path == [0, 3, 2]
    assert mustpass.verify(G, 0, 2, [3], sol.path) == sol.cost  # still a true walk of that cost


def test_weights_that_sum_beyond_the_float_range_are_an_error_naming_an_edge():
    G = nx.path_graph(["a", "b", "c", "d"])
    nx.set_edge_attributes(G, 1e308, "weight")
    with pytest.raises(mustpass.WeightError, match=r"sum beyond the float range.*edge \('a', 'b'\)"):
        mustpass.solve(G, "a", "d", [])


def test_a_walk_that_could_overflow_is_an_error_not_infeasible():
    G = nx.path_graph(["a", "b", "c"])
    nx.set_edge_attributes(G, 4e307, "weight")  # sum 1.6e308 fits; a walk through 2 mandatory may not
    assert mustpass.solve(G, "a", "c", []).cost == pytest.approx(8e307)
    with pytest.raises(mustpass.WeightError, match="could cost beyond the float range"):
        mustpass.solve(G, "a", "a", ["b", "c"])


def test_an_integer_weight_beyond_floats_is_a_weight_error():
    G = nx.path_graph(3)
    nx.set_edge_attributes(G, 10**400, "weight")
    with pytest.raises(mustpass.WeightError, match="beyond the float range"):
        mustpass.solve(G, 0, 2, [])


def test_a_huge_time_limit_means_no_limit():
    G = _cycle(6)
    sol = mustpass.solve(G, 0, 3, [1, 4], solver="paper", time_limit=1e308)
    assert sol.status == "optimal"
    assert mustpass.api.check_time_limit(1e308) == math.inf
    assert mustpass.api.check_time_limit(2.5) == 2.5


@pytest.mark.parametrize("path, needle", [(5, "sequence of nodes, got 5"), ("ab", "not the string")])
def test_verify_names_a_path_that_is_no_sequence(path, needle):
    with pytest.raises(mustpass.InvalidPathError, match=needle):
        mustpass.verify(_cycle(), 0, 2, [], path)


def test_plot_out_must_be_png(capsys):
    assert main(["plot", "maneuver", "--out", "p.txt"]) == 2
    err = capsys.readouterr().err
    assert "the plot is a PNG file" in err and len(err.strip().splitlines()) == 1


def test_solve_prints_its_result_before_a_failing_plot(capsys, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    code = main(["solve", "maneuver", "--start", "0", "--end", "7", "--mandatory", "3", "--json",
                 "--plot", str(blocker / "walk.png")])
    cap = capsys.readouterr()
    assert code == 2 and json.loads(cap.out)["status"] == "optimal"
    assert "cannot write the plot" in cap.err and "Traceback" not in cap.err


def test_evaluate_out_must_not_be_a_file(capsys, tmp_path):
    f = tmp_path / "f"
    f.write_text("")
    assert main(["evaluate", "maneuver", "--model", "m", "--out", str(f)]) == 2
    assert "exists and is not a directory" in capsys.readouterr().err


def test_generate_refuses_more_mandatory_nodes_than_the_graph_has(capsys, tmp_path):
    assert main(["generate", "maneuver", "--out", str(tmp_path / "g"), "--cardinalities", "20"]) == 2
    assert "cardinality 20 needs 20 mandatory nodes" in capsys.readouterr().err
    assert not (tmp_path / "g").exists()  # nothing left behind


def test_dataset_out_an_existing_directory_is_one_line(capsys, tmp_path):
    from mustpass.data import generate_directory, label_directory
    from mustpass.scenarios import scenario

    d = tmp_path / "d"
    generate_directory(scenario("maneuver"), d, cardinalities=(1,), seed=0)
    label_directory(d, solver="dp", workers=1, progress=False)
    assert main(["dataset", str(d), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "is a directory" in err and "Traceback" not in err
    assert not list(tmp_path.parent.glob(tmp_path.name + ".tmp*"))  # no partial file


def test_train_refuses_a_file_that_is_not_parquet_and_an_out_that_is_a_file(capsys, tmp_path):
    bad = tmp_path / "x.parquet"
    bad.write_text("x")
    assert main(["train", str(bad), "--out", str(tmp_path / "m")]) == 2
    assert "not a Parquet file" in capsys.readouterr().err
    f = tmp_path / "f"
    f.write_text("")
    assert main(["train", str(bad), "--out", str(f)]) == 2
    assert "exists and is not a directory" in capsys.readouterr().err


def test_a_refused_scheduler_is_named(capsys, tmp_path):
    from mustpass.data import generate_directory
    from mustpass.scenarios import scenario

    d = tmp_path / "d"
    generate_directory(scenario("maneuver"), d, cardinalities=(1,), seed=0)
    assert main(["label", str(d), "--scheduler", "tcp://127.0.0.1:1", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "cannot reach the Dask scheduler at tcp://127.0.0.1:1" in err and "refused" in err.lower()


def test_walk_cost_is_the_sum_of_arc_weights_and_inf_off_the_graph():
    G = nx.DiGraph([(0, 1, {"weight": 2.5}), (1, 2, {"weight": 0}), (2, 0, {"weight": 4})])
    cg = mustpass.compile_graph(G)
    walk = [0, 1, 2, 0, 1]
    assert cg.walk_cost(walk) == sum(cg.arc_weight(a, b) for a, b in zip(walk, walk[1:])) == 9.0
    assert cg.walk_cost([0]) == cg.walk_cost([]) == 0.0
    assert cg.walk_cost([0, 2]) == math.inf  # 0 -> 2 is not an arc
