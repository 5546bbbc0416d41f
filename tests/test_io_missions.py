"""Readers of the published constrained sets (TSPTW, SOP, orienteering) and of the small
constraint files: every shared file read, malformed inputs refused on one line, published
TSPTW tours re-costed with a loop of our own."""

from __future__ import annotations

import math

import networkx as nx
import pytest

from mustpass.errors import GraphFormatError, MustpassError, WeightError
from mustpass.io import (
    MissionData,
    read_optional,
    read_orienteering,
    read_precedence,
    read_service_times,
    read_sop,
    read_time_windows,
    read_tsptw,
    write_optional,
    write_precedence,
    write_service_times,
    write_time_windows,
)

TSPTW_SETS = {"Dumas": 135, "Langevin": 70, "SolomonPotvinBengio": 30}

#: Dumas instances whose listed best tour misses a time window (its cost is still the one
#: listed): under the published semantics, service may not start after ``due``.
DUMAS_INFEASIBLE_LISTED = {
    "n150w20.001.txt", "n150w20.004.txt", "n150w40.001.txt", "n200w20.001.txt",
    "n200w20.002.txt", "n200w20.003.txt", "n200w20.005.txt", "n200w40.005.txt",
}


def _files(folder, pattern):
    files = sorted(folder.glob(pattern))
    assert files, f"no {pattern} files in {folder}"
    return files


# --------------------------------------------------------------------------------------
# Shared files


@pytest.mark.shared_data
@pytest.mark.parametrize("family", sorted(TSPTW_SETS))
def test_read_tsptw_every_shared_file(shared_data, family):
    files = _files(shared_data / "tsptw" / "instances" / family, "*")
    assert len(files) == TSPTW_SETS[family]
    variant = {"Dumas": "integer", "Langevin": "decimal", "SolomonPotvinBengio": "service in matrix"}[family]
    for f in files:
        d = read_tsptw(f)
        assert isinstance(d, MissionData)
        G = d.graph
        n = G.number_of_nodes()
        assert isinstance(G, nx.DiGraph) and G.number_of_edges() == n * (n - 1)
        assert d.start == d.end == "0"
        assert d.mandatory == [str(i) for i in range(1, n)]
        assert set(d.kwargs["time_windows"]) == set(G.nodes)
        assert d.kwargs["objective"] == "cost" and d.kwargs["legs"] == "direct"
        assert G.graph["variant"] == variant, f.name
        assert d.published is not None and d.published > 0


@pytest.mark.shared_data
def test_read_sop_every_shared_file(shared_data):
    files = _files(shared_data / "sop", "*.sop")
    assert len(files) == 33
    for f in files:
        d = read_sop(f)
        G = d.graph
        n = G.number_of_nodes()
        assert d.start == "1" and d.end == str(n)
        assert d.mandatory == [str(i) for i in range(2, n)]
        assert d.published is not None
        assert G.graph["published_lower"] <= d.published
        for a, b in d.kwargs["precedence"]:
            assert not G.has_edge(b, a), (f.name, a, b)  # b -> a would serve b first
            assert a != d.start and b != d.end
        assert not G.has_edge(d.start, d.end)  # blocked by 1000000 in every file
        assert G.graph["blocked_arcs"] == 1


@pytest.mark.shared_data
def test_read_sop_precedence_direction(shared_data):
    # ESC07 row 6 (node 6): "-1 -1 100 200 -1 0 -1 -1 0": nodes 5, 7 and 8 precede node 6.
    d = read_sop(shared_data / "sop" / "ESC07.sop")
    prec = set(d.kwargs["precedence"])
    assert {("5", "6"), ("7", "6"), ("8", "6")} <= prec
    assert ("6", "5") not in prec
    assert d.graph["6"]["3"]["weight"] == 100 and not d.graph.has_edge("6", "5")
    assert d.published == 2125


@pytest.mark.shared_data
def test_read_orienteering_every_shared_file(shared_data):
    files = _files(shared_data / "orienteering", "Tsiligirides_*/*.txt")
    assert len(files) == 49
    for f in files:
        d = read_orienteering(f)
        G = d.graph
        n = G.number_of_nodes()
        assert not G.is_directed() and G.number_of_edges() == n * (n - 1) // 2
        assert d.start == "1" and d.end == "2" and d.mandatory == []
        assert set(d.kwargs["optional"]) == {str(i) for i in range(3, n + 1)}
        assert d.kwargs["objective"] == "reward"
        assert d.kwargs["budget"] == int(f.stem.rsplit("_", 1)[1])
        assert d.published is not None


@pytest.mark.shared_data
def test_orienteering_distances_are_unrounded_euclidean(shared_data):
    d = read_orienteering(shared_data / "orienteering" / "Tsiligirides_1" / "tsiligirides_problem_1_budget_05.txt")
    G = d.graph
    a, b = G.nodes["1"], G.nodes["3"]
    assert G["1"]["3"]["weight"] == pytest.approx(math.hypot(a["x"] - b["x"], a["y"] - b["y"]), abs=0)
    assert (a["x"], a["y"]) == (10.5, 14.4)


def _tour_cost_and_feasible(path):
    """The listed tour's cost and feasibility, from the file's text alone."""
    toks = path.read_text().split()
    n = int(toks[0])
    vals = [float(t) for t in toks[1:]]
    M = [vals[i * n:(i + 1) * n] for i in range(n)]
    W = [(vals[n * n + 2 * i], vals[n * n + 2 * i + 1]) for i in range(n)]
    listing = path.parent.parent.parent / "best_known_solutions" / f"{path.parent.name}.txt"
    for line in listing.read_text().splitlines():
        parts = line.split()
        if parts and parts[0] == path.name:
            listed, tour = float(parts[1]), [0] + [int(t) for t in parts[3:]] + [0]
            break
    else:  # pragma: no cover
        raise AssertionError(f"{path.name} not listed")
    assert sorted(tour[1:-1]) == list(range(1, n))
    cost, t, feasible = 0.0, 0.0, True
    for a, b in zip(tour, tour[1:]):
        cost += M[a][b]
        t = max(t + M[a][b], W[b][0])
        feasible &= t <= W[b][1]
    return listed, cost, feasible, [str(v) for v in tour]


@pytest.mark.shared_data
@pytest.mark.parametrize(
    "family,name",
    [
        ("Dumas", "n20w20.001.txt"),
        ("Dumas", "n60w100.003.txt"),
        ("Dumas", "n150w40.001.txt"),
        ("Langevin", "N20ft301.dat"),
        ("Langevin", "N60ft410.dat"),
        ("SolomonPotvinBengio", "rc_201.1.txt"),
        ("SolomonPotvinBengio", "rc_208.3.txt"),
    ],
)
def test_published_tsptw_value_recomputed(shared_data, family, name):
    path = shared_data / "tsptw" / "instances" / family / name
    listed, cost, feasible, tour = _tour_cost_and_feasible(path)
    assert cost == pytest.approx(listed, abs=0.006)  # listed to two decimals
    assert feasible == (name not in DUMAS_INFEASIBLE_LISTED)
    d = read_tsptw(path)
    assert d.published == pytest.approx(listed)
    assert d.graph.graph["best_known_tour"] == tour
    G = d.graph
    assert sum(G[a][b]["weight"] for a, b in zip(tour, tour[1:])) == pytest.approx(listed, abs=0.006)


@pytest.mark.shared_data
def test_listed_dumas_tours_that_miss_a_window(shared_data):
    folder = shared_data / "tsptw" / "instances" / "Dumas"
    bad = {f.name for f in _files(folder, "*.txt") if not _tour_cost_and_feasible(f)[2]}
    assert bad == DUMAS_INFEASIBLE_LISTED


# --------------------------------------------------------------------------------------
# Malformed files


def _write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return p


TSPTW_OK = "3\n0 1 2\n1 0 3\n2 3 0\n0 100\n5 10\n0 50\n"


def test_tsptw_small_file(tmp_path):
    d = read_tsptw(_write(tmp_path, "t.txt", TSPTW_OK))
    assert d.kwargs["time_windows"] == {"0": (0, 100), "1": (5, 10), "2": (0, 50)}
    assert d.graph["1"]["2"]["weight"] == 3 and d.published is None
    # earliest > latest parses: the solver refuses it, not the reader
    d = read_tsptw(_write(tmp_path, "u.txt", TSPTW_OK.replace("5 10", "10 5")))
    assert d.kwargs["time_windows"]["1"] == (10, 5)


@pytest.mark.parametrize(
    "text,err,match",
    [
        ("", GraphFormatError, "empty"),
        ("x\n", GraphFormatError, "node count 'x' is not an integer"),
        ("1\n0\n0 1\n", GraphFormatError, "below 2"),
        ("3\n0 1 2\n1 0 3\n2 3 0\n0 100\n5 10\n", GraphFormatError, "truncated"),
        ("3\n0 1 2\n1 0 abc\n2 3 0\n0 100\n5 10\n0 50\n", GraphFormatError, r":3: non-numeric travel time 'abc'"),
        ("3\n0 1 2\n1 0 3\n2 3 0\n0 100\n5 ten\n0 50\n", GraphFormatError, r":6: non-numeric due time"),
        ("3\n0 1 2\n1 0 -3\n2 3 0\n0 100\n5 10\n0 50\n", WeightError, r":3: arc \(1, 2\) has negative"),
        ("3\n0 1 2\n1 0 inf\n2 3 0\n0 100\n5 10\n0 50\n", WeightError, "non-finite"),
        (TSPTW_OK + "7\n", GraphFormatError, r":8: unexpected data '7'"),
    ],
)
def test_tsptw_malformed(tmp_path, text, err, match):
    p = _write(tmp_path, "bad.txt", text)
    with pytest.raises(err, match=match) as info:
        read_tsptw(p)
    assert isinstance(info.value, MustpassError)
    assert "\n" not in str(info.value) and str(p) in str(info.value)


SOP_OK = (
    "NAME: tiny.sop\nTYPE: SOP\nDIMENSION: 4\nEDGE_WEIGHT_TYPE: EXPLICIT\n"
    "EDGE_WEIGHT_FORMAT: FULL_MATRIX\nEDGE_WEIGHT_SECTION\n4\n"
    "0 5 6 1000000\n-1 0 -1 2\n-1 3 0 4\n-1 -1 -1 0\nEOF\n"
)


def test_sop_small_file(tmp_path):
    d = read_sop(_write(tmp_path, "tiny.sop", SOP_OK))
    assert d.kwargs["precedence"] == [("3", "2")]  # -1 at (2, 3): 3 before 2
    assert set(d.graph.edges) == {("1", "2"), ("1", "3"), ("2", "4"), ("3", "2"), ("3", "4")}
    # without the repeated dimension
    d2 = read_sop(_write(tmp_path, "t2.sop", SOP_OK.replace("SECTION\n4\n", "SECTION\n")))
    assert d2.kwargs["precedence"] == d.kwargs["precedence"]


@pytest.mark.parametrize(
    "text,match",
    [
        (SOP_OK.replace("DIMENSION: 4\n", ""), "no DIMENSION"),
        (SOP_OK.replace("EDGE_WEIGHT_SECTION\n4\n0 5 6 1000000\n-1 0 -1 2\n-1 3 0 4\n-1 -1 -1 0\n", ""),
         "no EDGE_WEIGHT_SECTION"),
        (SOP_OK.replace("-1 3 0 4\n", "-1 3 0\n"), "truncated"),
        (SOP_OK.replace("-1 3 0 4", "-1 3 0 four"), r":10: non-numeric weight 'four'"),
        (SOP_OK.replace("FULL_MATRIX", "UPPER_ROW"), "UPPER_ROW is not supported"),
        (SOP_OK.replace("TYPE: SOP\n", "TYPE SOP\n"), ":2: expected 'KEY: value'"),
    ],
)
def test_sop_malformed(tmp_path, text, match):
    p = _write(tmp_path, "bad.sop", text)
    with pytest.raises(GraphFormatError, match=match) as info:
        read_sop(p)
    assert "\n" not in str(info.value) and str(p) in str(info.value)


def test_sop_negative_weight(tmp_path):
    with pytest.raises(WeightError, match=r"arc \(3, 2\) has negative travel time -3"):
        read_sop(_write(tmp_path, "neg.sop", SOP_OK.replace("-1 3 0 4", "-1 -3 0 4")))


OP_OK = "10\t1\n0\t0\t0\n3\t4\t0\n1\t1\t5\n2.5\t0\t7\n"


def test_orienteering_small_file(tmp_path):
    d = read_orienteering(_write(tmp_path, "op.txt", OP_OK))
    assert d.kwargs["budget"] == 10 and d.kwargs["optional"] == {"3": 5, "4": 7}
    assert d.graph["1"]["2"]["weight"] == 5.0


@pytest.mark.parametrize(
    "text,match",
    [
        ("10\n0 0 0\n", r":1: first line must be 'Tmax P'"),
        ("10 2\n0 0 0\n1 1 0\n", "only single-path"),
        ("ten 1\n0 0 0\n1 1 0\n", r":1: non-numeric Tmax 'ten'"),
        ("10 1\n0 0 0\n1 1\n", r":3: expected 'x y S', got 2 fields"),
        ("10 1\n0 0 0\n1 y 0\n", r":3: non-numeric y 'y'"),
        ("10 1\n0 0 0\n", "1 point"),
        ("10 1\n0 0 0\n1 1 inf\n", "score inf is not finite"),
    ],
)
def test_orienteering_malformed(tmp_path, text, match):
    p = _write(tmp_path, "bad.txt", text)
    with pytest.raises(GraphFormatError, match=match) as info:
        read_orienteering(p)
    assert "\n" not in str(info.value)


# --------------------------------------------------------------------------------------
# Constraint files


def test_constraint_files_round_trip(tmp_path):
    tw = {"a": (0, 10), "b": (2.5, math.inf), "7": (3, 3)}
    write_time_windows(tmp_path / "tw.csv", tw)
    assert read_time_windows(tmp_path / "tw.csv") == tw
    st = {"a": 1, "b": 0.5}
    write_service_times(tmp_path / "st.csv", st)
    assert read_service_times(tmp_path / "st.csv") == st
    pr = [("a", "b"), ("7", "a")]
    write_precedence(tmp_path / "pr.csv", pr)
    assert read_precedence(tmp_path / "pr.csv") == pr
    op = {"x": 3, "y": 0.25}
    write_optional(tmp_path / "op.csv", op)
    assert read_optional(tmp_path / "op.csv") == op
    assert (tmp_path / "tw.csv").read_text().splitlines()[0] == "node,earliest,latest"


def test_constraint_files_without_header_with_comments(tmp_path):
    p = _write(tmp_path, "tw.csv", "# windows\n\n1, 0, 5\n2,3,4\n")
    assert read_time_windows(p) == {"1": (0, 5), "2": (3, 4)}
    assert read_time_windows(_write(tmp_path, "w.csv", "1,9,2\n")) == {"1": (9, 2)}  # the solver's error
    assert read_precedence(_write(tmp_path, "p.csv", "1,2\n2,3\n")) == [("1", "2"), ("2", "3")]


@pytest.mark.parametrize(
    "reader,text,match",
    [
        (read_time_windows, "1,0\n", r":1: expected 3 fields"),
        (read_time_windows, "node,earliest,latest\n1,zero,5\n", r":2: non-numeric earliest 'zero'"),
        (read_time_windows, "1,0,nan\n", r":1: latest is NaN"),
        (read_time_windows, "1,0,5\n1,2,3\n", r":2: node '1' listed twice \(first on line 1\)"),
        (read_service_times, "1,fast\n", r"non-numeric time 'fast'"),
        (read_optional, "1,2,3\n", r"expected 2 fields"),
        (read_optional, ",2\n", "empty node id"),
        (read_precedence, "1\n", r"expected 2 fields"),
        (read_precedence, "1,\n", "empty node id"),
        (read_service_times, "", "empty"),
    ],
)
def test_constraint_files_malformed(tmp_path, reader, text, match):
    p = _write(tmp_path, "c.csv", text)
    with pytest.raises(GraphFormatError, match=match) as info:
        reader(p)
    assert "\n" not in str(info.value) and str(p) in str(info.value)


def test_constraint_file_missing(tmp_path):
    with pytest.raises(GraphFormatError, match="no such file"):
        read_time_windows(tmp_path / "none.csv")
