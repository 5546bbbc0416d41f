"""Tests of mustpass.io: every shared data file, distances by hand, known optima,
malformed input and round trips."""

from __future__ import annotations

import csv
import math
import tempfile
from pathlib import Path

import networkx as nx
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mustpass.errors import GraphFormatError, MustpassError, WeightError
from mustpass.io import (
    FORMATS,
    TsplibProblem,
    detect_format,
    parse_tsplib,
    read_contest_case,
    read_graph,
    write_graph,
)

from conftest import shared_data_dir

SMALL = 150  # build complete networkx graphs only up to this many nodes

# --------------------------------------------------------------------------------------
# helpers that read the raw files independently of mustpass.io
# --------------------------------------------------------------------------------------


def _write(tmp_path: Path, name: str, text: str) -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def raw_section_numbers(path: Path, section: str) -> list[float]:
    """The numbers after ``section`` up to the next keyword, read naively."""
    toks = path.read_text().split()
    i = toks.index(section)
    out = []
    for t in toks[i + 1 :]:
        if t[0].isalpha():
            break
        out.append(float(t))
    return out


def raw_coords(path: Path) -> dict[int, tuple[float, float]]:
    out = {}
    in_sec = False
    for line in path.read_text().splitlines():
        s = line.strip()
        if s.startswith("NODE_COORD_SECTION"):
            in_sec = True
            continue
        if in_sec:
            if not s or s[0].isalpha():
                break
            i, x, y = s.split()
            out[int(i)] = (float(x), float(y))
    return out


def raw_tour(path: Path) -> list[int]:
    toks = path.read_text().split()
    i = toks.index("TOUR_SECTION")
    out = []
    for t in toks[i + 1 :]:
        if t == "-1":
            break
        out.append(int(t))
    return out


def _opt_table():
    d = shared_data_dir() / "tsplib" / "optimal_values_saved_instances.csv"
    if not d.exists():
        return {}
    with open(d) as fh:
        return {r["name"]: r for r in csv.DictReader(fh)}


OPT = _opt_table()


def _tsplib_file(data: Path, name: str) -> Path:
    kind = OPT[name]["kind"] if name in OPT else "TSP"
    return data / "tsplib" / ("atsp" if kind == "ATSP" else "tsp") / (name + (".atsp" if kind == "ATSP" else ".tsp"))


# --------------------------------------------------------------------------------------
# TSPLIB: every shared instance
# --------------------------------------------------------------------------------------


@pytest.mark.shared_data
@pytest.mark.skipif(not OPT, reason="shared TSPLIB data absent")
@pytest.mark.parametrize("name", sorted(OPT))
def test_tsplib_every_instance(shared_data, name):
    row = OPT[name]
    path = _tsplib_file(shared_data, name)
    prob = parse_tsplib(path)
    n = int(row["dimension"])
    assert isinstance(prob, TsplibProblem)
    assert prob.dimension == n
    assert prob.type == row["kind"]
    assert prob.edge_weight_type == row["edge_weight_type"]
    assert (prob.edge_weight_format or "") == row["edge_weight_format"]
    assert prob.matrix.shape == (n, n) and prob.matrix.dtype == np.int64
    assert (np.diag(prob.matrix) == 0).all()
    assert (prob.matrix >= 0).all()
    if prob.type == "TSP":
        assert np.array_equal(prob.matrix, prob.matrix.T)
    if prob.edge_weight_type != "EXPLICIT":
        assert prob.coords is not None and prob.coords.shape == (n, 2)
        assert prob.coords_source == "NODE_COORD_SECTION"
    if name.startswith("ftv"):
        assert n == int(name[3:]) + 1  # ftvN has N+1 nodes
    if n <= SMALL:
        G = read_graph(path)
        assert G.number_of_nodes() == n
        assert sorted(G.nodes, key=int) == [str(i) for i in range(1, n + 1)]
        if prob.type == "ATSP":
            assert G.is_directed() and G.number_of_edges() == n * (n - 1)
            assert G.graph["format"] == "atsp"
        else:
            assert not G.is_directed() and G.number_of_edges() == n * (n - 1) // 2
            assert G.graph["format"] == "tsp"
        assert G.graph["name"] == prob.name
        assert G.graph["dropped_self_loops"] == 0
        u, v = "1", str(n)
        assert G[u][v]["weight"] == prob.matrix[0, n - 1]
        assert type(G[u][v]["weight"]) is int
        if prob.coords is not None:
            assert G.nodes["1"]["x"] == prob.coords[0, 0] and G.nodes["1"]["y"] == prob.coords[0, 1]


@pytest.mark.shared_data
def test_tsplib_quirks(shared_data):
    tsp = shared_data / "tsplib" / "tsp"
    assert parse_tsplib(tsp / "pa561.tsp").name == "pa561"  # NAME: pa561.tsp
    assert "EOF" not in (tsp / "pr1002.tsp").read_text()
    assert parse_tsplib(tsp / "pr1002.tsp").matrix.shape == (1002, 1002)
    p = parse_tsplib(tsp / "bays29.tsp")  # EXPLICIT with DISPLAY_DATA_SECTION
    assert p.coords_source == "DISPLAY_DATA_SECTION" and p.coords.shape == (29, 2)
    G = read_graph(tsp / "bays29.tsp")
    assert "x" in G.nodes["1"] and "y" in G.nodes["1"]
    assert G.graph["comment"].startswith("29 cities in Bavaria")
    si = parse_tsplib(tsp / "si175.tsp")  # TYPE: TSP (M.~Hofmeister)
    assert si.type == "TSP" and si.coords is None
    lin = parse_tsplib(tsp / "linhp318.tsp")
    assert lin.fixed_edges == ((1, 214),)
    br17 = read_graph(shared_data / "tsplib" / "atsp" / "br17.atsp")
    assert br17.is_directed()
    assert min(w for *_, w in br17.edges(data="weight")) == 0  # zero-cost arcs


@pytest.mark.shared_data
def test_tsplib_big_instances_read_whole(shared_data):
    """pr1002 (EUC_2D): the full 1002 x 1002 matrix, symmetric, entries as by hand.
    (Its reading time is a figure for the benchmarks, not a threshold here.)"""
    path = shared_data / "tsplib" / "tsp" / "pr1002.tsp"
    m = parse_tsplib(path).matrix
    assert m.shape == (1002, 1002) and (m == m.T).all() and (np.diag(m) == 0).all()
    c = raw_coords(path)
    for i, j in [(0, 1), (17, 998), (500, 1001)]:
        (a, b), (cc, d) = c[i + 1], c[j + 1]
        assert m[i, j] == _nint(math.sqrt((a - cc) ** 2 + (b - d) ** 2)), (i, j)


# --------------------------------------------------------------------------------------
# distances by hand
# --------------------------------------------------------------------------------------


def _nint(x: float) -> int:
    return int(x + 0.5)


@pytest.mark.shared_data
def test_euc_2d_by_hand(shared_data):
    path = shared_data / "tsplib" / "tsp" / "berlin52.tsp"
    c = raw_coords(path)
    (x1, y1), (x2, y2) = c[1], c[2]
    assert (x1, y1) == (565.0, 575.0) and (x2, y2) == (25.0, 185.0)
    expected = _nint(math.sqrt((x1 - x2) ** 2 + (y1 - y2) ** 2))
    assert expected == 666  # sqrt(540² + 390²) = 666.1
    m = parse_tsplib(path).matrix
    assert m[0, 1] == m[1, 0] == expected
    for i, j in [(4, 17), (30, 51)]:
        (a, b), (cc, d) = c[i + 1], c[j + 1]
        assert m[i, j] == _nint(math.sqrt((a - cc) ** 2 + (b - d) ** 2))


@pytest.mark.shared_data
def test_att_by_hand(shared_data):
    path = shared_data / "tsplib" / "tsp" / "att48.tsp"
    c = raw_coords(path)
    m = parse_tsplib(path).matrix
    for i, j in [(1, 2), (5, 40)]:
        (x1, y1), (x2, y2) = c[i], c[j]
        r = math.sqrt(((x1 - x2) ** 2 + (y1 - y2) ** 2) / 10.0)
        t = _nint(r)
        expected = t + 1 if t < r else t
        assert m[i - 1, j - 1] == expected
    # att48: nodes 1 (6734, 1453) and 2 (2233, 10): r = sqrt((4501² + 1443²)/10) = 1494.7...
    assert m[0, 1] == 1495


def _geo_by_hand(a: tuple[float, float], b: tuple[float, float]) -> int:
    PI, RRR = 3.141592, 6378.388

    def rad(v):
        deg = int(v)
        return PI * (deg + 5.0 * (v - deg) / 3.0) / 180.0

    lat_i, lon_i, lat_j, lon_j = rad(a[0]), rad(a[1]), rad(b[0]), rad(b[1])
    q1 = math.cos(lon_i - lon_j)
    q2 = math.cos(lat_i - lat_j)
    q3 = math.cos(lat_i + lat_j)
    return int(RRR * math.acos(0.5 * ((1.0 + q1) * q2 - (1.0 - q1) * q3)) + 1.0)


@pytest.mark.shared_data
@pytest.mark.parametrize("name", ["ulysses16", "burma14"])
def test_geo_by_hand(shared_data, name):
    path = shared_data / "tsplib" / "tsp" / f"{name}.tsp"
    c = raw_coords(path)
    m = parse_tsplib(path).matrix
    for i, j in [(1, 2), (3, 9), (2, 14)]:
        assert m[i - 1, j - 1] == _geo_by_hand(c[i], c[j]), (i, j)


def _explicit_offset(fmt: str, n: int, i: int, j: int) -> int:
    """Position of entry (i, j) (0-based) in the file's number stream."""
    if fmt == "FULL_MATRIX":
        return i * n + j
    if fmt == "UPPER_ROW":  # i < j
        return sum(n - 1 - r for r in range(i)) + (j - i - 1)
    if fmt == "UPPER_DIAG_ROW":  # i <= j
        return sum(n - r for r in range(i)) + (j - i)
    if fmt == "LOWER_DIAG_ROW":  # i >= j
        return i * (i + 1) // 2 + j
    if fmt == "LOWER_ROW":  # i > j
        return i * (i - 1) // 2 + j
    raise AssertionError(fmt)


@pytest.mark.shared_data
@pytest.mark.parametrize(
    "file, fmt, i, j",
    [
        ("tsp/bays29.tsp", "FULL_MATRIX", 3, 7),
        ("atsp/br17.atsp", "FULL_MATRIX", 0, 1),
        ("atsp/ftv33.atsp", "FULL_MATRIX", 30, 2),
        ("tsp/bayg29.tsp", "UPPER_ROW", 2, 5),
        ("tsp/brazil58.tsp", "UPPER_ROW", 40, 57),
        ("tsp/gr17.tsp", "LOWER_DIAG_ROW", 5, 2),
        ("tsp/pa561.tsp", "LOWER_DIAG_ROW", 560, 300),
        ("tsp/si175.tsp", "UPPER_DIAG_ROW", 2, 5),
        ("tsp/si535.tsp", "UPPER_DIAG_ROW", 100, 534),
    ],
)
def test_explicit_entry_by_hand(shared_data, file, fmt, i, j):
    path = shared_data / "tsplib" / file
    prob = parse_tsplib(path)
    assert prob.edge_weight_format == fmt
    raw = raw_section_numbers(path, "EDGE_WEIGHT_SECTION")
    n = prob.dimension
    expected = raw[_explicit_offset(fmt, n, i, j)]
    assert prob.matrix[i, j] == expected
    if prob.type == "TSP":
        assert prob.matrix[j, i] == expected
    if fmt == "FULL_MATRIX":
        assert prob.matrix[0, 0] == 0  # the file's diagonal is ignored
        if prob.type == "ATSP":
            assert raw[0] != 0


# --------------------------------------------------------------------------------------
# known optima: the opt tours have the published length
# --------------------------------------------------------------------------------------

OPT_TOURS = sorted(n for n, r in OPT.items() if r["opt_tour_file"] == "yes")


@pytest.mark.shared_data
@pytest.mark.skipif(not OPT_TOURS, reason="shared TSPLIB data absent")
@pytest.mark.parametrize("name", OPT_TOURS)
def test_opt_tour_has_published_length(shared_data, name):
    path = _tsplib_file(shared_data, name)
    tour_path = path.with_name(name + ".opt.tour")
    prob = parse_tsplib(path)
    try:
        tour = raw_tour(tour_path)
    except (ValueError, IndexError):
        pytest.skip(f"{tour_path.name} is malformed")
    if sorted(tour) != list(range(1, prob.dimension + 1)):
        pytest.skip(f"{tour_path.name} is not a permutation of 1..{prob.dimension}")
    assert prob.tour_length(tour) == int(OPT[name]["published_optimum"])


# --------------------------------------------------------------------------------------
# DIMACS rome99
# --------------------------------------------------------------------------------------


@pytest.mark.shared_data
def test_dimacs_rome99(shared_data):
    path = shared_data / "roads" / "dimacs9" / "rome99.gr"
    arcs = []
    for line in path.read_text().splitlines():
        if line.startswith("p "):
            _, _, n, m = line.split()
        elif line.startswith("a "):
            _, u, v, w = line.split()
            arcs.append((u, v, int(w)))
    assert (int(n), int(m)) == (3353, 8870) and len(arcs) == 8870
    pairs = {(u, v) for u, v, _ in arcs if u != v}
    assert len(arcs) - len(pairs) == 11  # the README's 11 duplicate arcs
    G = read_graph(path)
    assert G.is_directed()
    assert G.number_of_nodes() == 3353
    assert set(G.nodes) == {str(i) for i in range(1, 3354)}
    assert G.number_of_edges() == len(pairs)
    assert G.graph["merged_duplicates"] == 11
    assert G.graph["declared_arcs"] == 8870
    cheapest: dict = {}
    for u, v, w in arcs:
        cheapest[(u, v)] = min(w, cheapest.get((u, v), w))
    assert all(G[u][v]["weight"] == w for (u, v), w in cheapest.items())
    first = read_graph(path, duplicates="first")
    firsts: dict = {}
    for u, v, w in arcs:
        firsts.setdefault((u, v), w)
    assert all(first[u][v]["weight"] == w for (u, v), w in firsts.items())
    assert read_graph(path, format="gr").number_of_edges() == len(pairs)


# --------------------------------------------------------------------------------------
# Li's road networks
# --------------------------------------------------------------------------------------


@pytest.mark.shared_data
@pytest.mark.parametrize("name, n_nodes, n_lines", [("OL", 6105, 7029), ("TG", 18263, 23874), ("cal", 21048, 21693)])
def test_li_networks(shared_data, name, n_nodes, n_lines):
    base = shared_data / "roads" / "li_spatial" / name
    lines = Path(str(base) + ".cedge").read_text().split("\n")
    edges = [ln.split() for ln in lines if ln.strip()]
    assert len(edges) == n_lines
    pairs = {frozenset((e[1], e[2])) for e in edges if e[1] != e[2]}
    G = read_graph(Path(str(base) + ".cnode"))
    assert not G.is_directed()
    assert G.number_of_nodes() == n_nodes
    assert G.number_of_edges() == len(pairs)
    assert G.graph["merged_duplicates"] + G.graph["dropped_self_loops"] == n_lines - len(pairs)
    if name == "TG":
        assert len(pairs) < n_lines  # TG has parallel edges
    x, y = G.nodes["0"]["x"], G.nodes["0"]["y"]
    first_node = Path(str(base) + ".cnode").read_text().split("\n")[0].split()
    assert (x, y) == (float(first_node[1]), float(first_node[2]))
    e = edges[0]
    assert isinstance(G[e[1]][e[2]]["weight"], float)
    # the other file of the pair and the bare stem give the same graph
    H = read_graph(Path(str(base) + ".cedge"))
    assert H.number_of_edges() == G.number_of_edges()
    assert detect_format(base) == "li"
    assert read_graph(base).number_of_nodes() == n_nodes


# --------------------------------------------------------------------------------------
# Steiner TSP
# --------------------------------------------------------------------------------------


def _sttsp_files():
    d = shared_data_dir() / "sttsp" / "INSTANCES"
    return sorted(p.name for p in d.glob("*.sttsp")) if d.is_dir() else []


STTSP_FILES = _sttsp_files()


def _raw_sttsp(path: Path):
    lines = [ln.strip() for ln in path.read_text().splitlines()]
    dim = int(next(ln for ln in lines if ln.startswith("DIMENSION")).split(":")[1])
    i = lines.index("EDGE_DATA_SECTION")
    edges = []
    for ln in lines[i + 1 :]:
        if ln == "-1":
            break
        u, v, w = ln.split()
        edges.append((u, v, int(w)))
    j = lines.index("REQUIRED_NODES_SECTION")
    req = []
    for ln in lines[j + 1 :]:
        if ln == "-1":
            break
        req.extend(ln.split())
    return dim, edges, req


@pytest.mark.shared_data
def test_sttsp_all_thirty_present(shared_data):
    assert len(STTSP_FILES) == 30


@pytest.mark.shared_data
@pytest.mark.skipif(not STTSP_FILES, reason="shared STTSP data absent")
@pytest.mark.parametrize("fname", STTSP_FILES)
def test_sttsp_instance(shared_data, fname):
    path = shared_data / "sttsp" / "INSTANCES" / fname
    dim, edges, req = _raw_sttsp(path)
    G = read_graph(path)
    stem = fname[: -len(".sttsp")]
    assert not G.is_directed()
    assert G.graph["format"] == "sttsp" and G.graph["name"] == stem
    assert G.number_of_nodes() == dim
    assert set(G.nodes) == {str(i) for i in range(1, dim + 1)}
    pairs = {frozenset((u, v)) for u, v, _ in edges if u != v}
    assert G.number_of_edges() == len(pairs)
    required = G.graph["required"]
    assert required == list(dict.fromkeys(req))
    assert all(r in G for r in required)
    k = len(required)
    if stem.startswith("STSP_"):
        n = int(stem.split("_")[1].split("-")[0])
        assert 50 <= n <= 300 and dim == n
        base = n // 3 if stem.endswith("1over3") else 2 * n // 3
        assert base <= k <= base + 1
        assert 16 <= k <= 201
    else:
        family, pct = stem.rsplit("_", 1)
        p = int(pct[:2]) / 100
        assert k == math.floor(p * dim)
        lo, hi, nodes = {"euroroad": (58, 234, 1174), "tech-routers": (105, 316, 2113), "rome99": (167, 502, 3353)}[family]
        assert dim == nodes and lo <= k <= hi
        if family == "euroroad":
            comp = nx.node_connected_component(G, required[0])
            assert set(required) <= comp and not nx.is_connected(G)


@pytest.mark.shared_data
def test_sttsp_duplicate_rules_on_rome99(shared_data):
    path = shared_data / "sttsp" / "INSTANCES" / "rome99_10percent.sttsp"
    _, edges, _ = _raw_sttsp(path)
    cheapest: dict = {}
    first: dict = {}
    for u, v, w in edges:
        key = frozenset((u, v))
        cheapest[key] = min(w, cheapest.get(key, w))
        first.setdefault(key, w)
    differ = [k for k in cheapest if cheapest[k] != first[k]]
    assert differ  # the README: some pairs are listed twice with different weights
    Gmin = read_graph(path)
    Gfirst = read_graph(path, duplicates="first")
    assert Gmin.graph["duplicates"] == "min" and Gfirst.graph["duplicates"] == "first"
    for key in differ:
        u, v = tuple(key)
        assert Gmin[u][v]["weight"] == cheapest[key]
        assert Gfirst[u][v]["weight"] == first[key]


def _lkh_tours():
    d = shared_data_dir() / "sttsp" / "TOURS"
    return sorted(p.name for p in d.glob("*.tour")) if d.is_dir() else []


LKH_TOURS = _lkh_tours()
_STTSP_CACHE: dict = {}


@pytest.mark.shared_data
@pytest.mark.skipif(not LKH_TOURS, reason="shared STTSP tours absent")
@pytest.mark.parametrize("tname", LKH_TOURS)
def test_lkh_tour_length_under_first_rule(shared_data, tname):
    """LKH-3's closed walks have the length in their file name when duplicate edges
    keep the first listed weight (LKH-3's rule)."""
    inst = tname.split(".")[0]
    length = int(tname.split(".")[-2])
    tour_path = shared_data / "sttsp" / "TOURS" / tname
    assert f"Length = {length}" in tour_path.read_text()
    if inst not in _STTSP_CACHE:
        _STTSP_CACHE[inst] = read_graph(shared_data / "sttsp" / "INSTANCES" / f"{inst}.sttsp", duplicates="first")
    G = _STTSP_CACHE[inst]
    walk = [str(t) for t in raw_tour(tour_path)]
    closed = list(zip(walk, walk[1:] + walk[:1]))
    assert all(G.has_edge(a, b) for a, b in closed)
    assert set(G.graph["required"]) <= set(walk)
    assert sum(G[a][b]["weight"] for a, b in closed) == length


# --------------------------------------------------------------------------------------
# contest cases
# --------------------------------------------------------------------------------------

CONTEST_OPTIMA = {0: 4, 1: 71, 2: 99, 3: 375, 4: 447}


@pytest.mark.shared_data
@pytest.mark.parametrize("case", range(5))
def test_contest_case(shared_data, case):
    d = shared_data / "mustpass-contest-2016" / f"case{case}"
    rows = [ln.strip().split(",") for ln in (d / "topo.csv").read_text().splitlines() if ln.strip()]
    arcs = {}
    for link, u, v, w in rows:
        if u != v and ((u, v) not in arcs or int(w) < arcs[(u, v)][1]):
            arcs[(u, v)] = (int(link), int(w))
    nodes = {x for _, u, v, _ in rows for x in (u, v)}
    demand = (d / "demand.csv").read_text().splitlines()[0].strip().split(",")
    G, s, t, mand = read_contest_case(d)
    assert G.is_directed()
    assert (s, t) == (demand[0], demand[1])
    assert mand == demand[2].split("|")
    assert set(G.nodes) == nodes | {s, t, *mand}
    assert G.number_of_edges() == len(arcs)
    for (u, v), (link, w) in arcs.items():
        assert G[u][v]["weight"] == w and G[u][v]["link_id"] == link
    if case == 0:
        assert G.number_of_nodes() == 4 and len(mand) == 2
    if case == 4:
        assert G.number_of_nodes() == 500 and len(mand) == 22
    # the champion's simple path, as link ids, has the published optimum
    result = (d / "champion_team_result.csv").read_text().strip()
    if result and result != "NA":
        by_link = {data["link_id"]: (u, v, data["weight"]) for u, v, data in G.edges(data=True)}
        path_arcs = [by_link[int(x)] for x in result.split("|")]
        assert path_arcs[0][0] == s and path_arcs[-1][1] == t
        assert all(a[1] == b[0] for a, b in zip(path_arcs, path_arcs[1:]))
        visited = {s} | {a[1] for a in path_arcs}
        assert set(mand) <= visited
        assert sum(a[2] for a in path_arcs) == CONTEST_OPTIMA[case]
    # read_graph on the directory, or on topo.csv with format="contest"
    H = read_graph(d)
    assert H.graph["format"] == "contest" and H.graph["start"] == s and H.graph["mandatory"] == mand
    assert read_graph(d / "topo.csv", format="contest").number_of_edges() == len(arcs)


def test_contest_synthetic(tmp_path):
    d = tmp_path / "case"
    d.mkdir()
    (d / "topo.csv").write_text("0,0,1,5\n1,0,1,3\n2,1,2,1\n3,2,2,4\n4,1,0,9\n")
    (d / "demand.csv").write_text("0,2,1\nhehe\n")
    G, s, t, m = read_contest_case(d)
    assert (s, t, m) == ("0", "2", ["1"])
    assert G["0"]["1"] == {"weight": 3, "link_id": 1}
    assert G.graph["dropped_self_loops"] == 1 and G.graph["merged_duplicates"] == 1
    G, *_ = read_contest_case(d, duplicates="first")
    assert G["0"]["1"] == {"weight": 5, "link_id": 0}
    (d / "demand.csv").write_text("0,2,NA\n")
    assert read_contest_case(d)[3] == []
    (d / "demand.csv").write_text("0,7,1|8\n")
    G, *_ = read_contest_case(d)
    assert "7" in G and "8" in G  # unreachable demand nodes: infeasible, not malformed
    (d / "demand.csv").write_text("start,end\n")
    with pytest.raises(GraphFormatError, match="demand.csv:1"):
        read_contest_case(d)
    (d / "demand.csv").write_text("0,2,1\n1,2,0\n")
    with pytest.raises(GraphFormatError, match="second demand"):
        read_contest_case(d)
    (d / "demand.csv").write_text("0,2,1\n")
    (d / "topo.csv").write_text("0,0,1,5\n1,0,1\n")
    with pytest.raises(GraphFormatError, match=r"topo.csv:2: expected 4 columns"):
        read_contest_case(d)
    (d / "topo.csv").write_text("0,0,1,x\n")
    with pytest.raises(GraphFormatError, match="non-numeric cost"):
        read_contest_case(d)
    (d / "topo.csv").write_text("0,0,1,-2\n")
    with pytest.raises(WeightError, match=r"topo.csv:1.*\(0, 1\)"):
        read_contest_case(d)
    (d / "demand.csv").unlink()
    with pytest.raises(GraphFormatError, match="no such file"):
        read_contest_case(d)
    with pytest.raises(GraphFormatError, match="no such file"):
        read_contest_case(tmp_path / "nope")


# --------------------------------------------------------------------------------------
# small synthetic files: every format, rules and conversions
# --------------------------------------------------------------------------------------


def test_formats_and_detection(tmp_path):
    for name in ("graphml", "json", "csv", "dimacs", "li", "tsp", "atsp", "sttsp", "contest"):
        assert name in FORMATS
    assert detect_format("a/b.GRAPHML") == "graphml"
    assert detect_format("x.gr") == "dimacs"
    assert detect_format("x.cedge") == "li"
    assert detect_format("x.atsp") == "atsp"
    with pytest.raises(GraphFormatError, match=r"unknown format.*known: graphml, json, csv"):
        detect_format("x.xyz")
    with pytest.raises(GraphFormatError, match=r"unknown format 'xyz'; known: graphml, json, csv"):
        read_graph(_write(tmp_path, "g.csv", "a,b,1\n"), format="xyz")
    with pytest.raises(GraphFormatError, match="no extension"):
        read_graph(tmp_path / "noext")
    with pytest.raises(GraphFormatError, match="no such file"):
        read_graph(tmp_path / "missing.gr")
    with pytest.raises(GraphFormatError, match="no such file"):
        read_graph(tmp_path / "missing.cnode")
    with pytest.raises(GraphFormatError, match="is a directory"):
        read_graph(tmp_path, format="csv")
    with pytest.raises(GraphFormatError, match="not a contest case"):
        read_graph(tmp_path)
    with pytest.raises(ValueError, match="duplicates"):
        read_graph(_write(tmp_path, "g.csv", "a,b,1\n"), duplicates="max")


@pytest.mark.parametrize("ext", ["csv", "gr", "tsp", "atsp", "sttsp", "json", "graphml", "cnode"])
def test_empty_file(tmp_path, ext):
    p = _write(tmp_path, f"e.{ext}", "  \n\n")
    if ext == "cnode":
        _write(tmp_path, "e.cedge", "")
    with pytest.raises(GraphFormatError, match="empty"):
        read_graph(p)


def test_csv_reading(tmp_path):
    p = _write(tmp_path, "g.csv", "u,v,cost\na,b,3\n\nb,c,2.5\nb,a,1\nc,c,7\n d , a ,4\n")
    G = read_graph(p)
    assert not G.is_directed()
    assert set(G.nodes) == {"a", "b", "c", "d"}
    assert G["a"]["b"]["weight"] == 1 and type(G["a"]["b"]["weight"]) is int
    assert G["b"]["c"]["weight"] == 2.5
    assert G.graph["dropped_self_loops"] == 1 and G.graph["merged_duplicates"] == 1
    assert G.graph["name"] == "g" and G.graph["format"] == "csv"
    assert read_graph(p, duplicates="first")["a"]["b"]["weight"] == 3
    D = read_graph(p, directed=True, weight="len")
    assert D.is_directed() and D["a"]["b"]["len"] == 3 and D["b"]["a"]["len"] == 1
    H = read_graph(_write(tmp_path, "h.csv", "source,target,weight\n1,2,5\n"))
    assert list(H.edges(data="weight")) == [("1", "2", 5)]
    headerless = read_graph(_write(tmp_path, "k.csv", "1,2,5\n2,3,1e3\n"))
    assert headerless["2"]["3"]["weight"] == 1000.0


@pytest.mark.parametrize(
    "text, exc, match",
    [
        ("u,v,w\na,b\n", GraphFormatError, r"g.csv:2: expected 3 columns \(u,v,weight\), got 2"),
        ("a,b,1,2\n", GraphFormatError, r"g.csv:1: expected 3 columns.*got 4.*contest"),
        ("u,v,w\na,b,1\nb,c,x\n", GraphFormatError, r"g.csv:3: non-numeric weight 'x'"),
        ("a,b,x\n", GraphFormatError, r"g.csv:1: non-numeric weight"),
        ("a,,1\n", GraphFormatError, r"g.csv:1: empty node id"),
        ("u,v,w\na,b,1\nb,c,-1\n", WeightError, r"g.csv:3: edge \(b, c\) has negative weight -1"),
        ("a,b,nan\n", WeightError, r"g.csv:1: edge \(a, b\) has NaN weight"),
        ("a,b,inf\n", WeightError, r"g.csv:1: edge \(a, b\) has infinite weight"),
        ('a,"b,1\n', GraphFormatError, r"g.csv"),
    ],
)
def test_csv_malformed(tmp_path, text, exc, match):
    with pytest.raises(exc, match=match):
        read_graph(_write(tmp_path, "g.csv", text))


def test_dimacs_synthetic(tmp_path):
    text = "c test\np sp 4 4\na 1 2 3\na 2 3 1.5\na 1 2 2\na 3 3 1\n"
    G = read_graph(_write(tmp_path, "t.gr", text))
    assert G.is_directed() and set(G.nodes) == {"1", "2", "3", "4"}  # isolated 4 too
    assert G["1"]["2"]["weight"] == 2 and G["2"]["3"]["weight"] == 1.5
    assert G.graph["dropped_self_loops"] == 1 and G.graph["merged_duplicates"] == 1
    U = read_graph(_write(tmp_path, "u.gr", "p sp 2 2\na 1 2 5\na 2 1 3\n"), directed=False)
    assert not U.is_directed() and U["1"]["2"]["weight"] == 3


@pytest.mark.parametrize(
    "text, match",
    [
        ("p sp 3 3\na 1 2 1\na 2 3 1\n", r"t.gr:3: file ends after 2 of the 3 arcs declared on line 1"),
        ("p sp 3 1\na 1 2 1\na 2 3 1\n", r"t.gr:3: more arcs than the 1 declared"),
        ("p sp 3 1\na 1 2\n", r"t.gr:2: expected 'a u v w' \(3 numbers per arc\), got 2"),
        ("p sp 3 1\na 1 x 4\n", r"t.gr:2: expected an integer node id, got 'x'"),
        ("p sp 3 1\na 1 2 w\n", r"t.gr:2: non-numeric arc weight 'w'"),
        ("p sp 3 1\na 1 9 4\n", r"t.gr:2: node id 9 outside 1..3"),
        ("a 1 2 4\np sp 3 1\n", r"t.gr:1: arc before"),
        ("c only comments\n", r"no 'p sp N M' line"),
        ("p sp 3 1\nx 1 2 4\n", r"t.gr:2: unknown line type 'x'"),
        ("p sp 3\n", r"t.gr:1: expected 'p sp N M'"),
    ],
)
def test_dimacs_malformed(tmp_path, text, match):
    with pytest.raises(GraphFormatError, match=match):
        read_graph(_write(tmp_path, "t.gr", text))


def test_dimacs_negative_weight(tmp_path):
    with pytest.raises(WeightError, match=r"t.gr:2: edge \(1, 2\) has negative weight -4"):
        read_graph(_write(tmp_path, "t.gr", "p sp 2 1\na 1 2 -4\n"))


def test_li_synthetic(tmp_path):
    _write(tmp_path, "r.cnode", "0 0.0 0.0\n1 3.0 4.0\n2 1 1\n")
    _write(tmp_path, "r.cedge", "0 0 1 5.0\n1 1 0 4.5\n2 1 2 2\n")
    G = read_graph(tmp_path / "r")
    assert not G.is_directed()
    assert G["0"]["1"] == {"weight": 4.5, "edge_id": 1}
    assert G.nodes["1"] == {"x": 3.0, "y": 4.0}
    assert read_graph(tmp_path / "r.cnode", duplicates="first")["0"]["1"]["edge_id"] == 0
    _write(tmp_path, "r.cedge", "0 0 7 5.0\n")
    with pytest.raises(GraphFormatError, match=r"r.cedge:1: edge 0 refers to node 7"):
        read_graph(tmp_path / "r.cedge")
    _write(tmp_path, "r.cedge", "0 0 1\n")
    with pytest.raises(GraphFormatError, match=r"r.cedge:1: expected 4 numbers per edge"):
        read_graph(tmp_path / "r.cedge")
    _write(tmp_path, "r.cnode", "0 0.0\n")
    with pytest.raises(GraphFormatError, match=r"r.cnode:1: expected 3 numbers per node"):
        read_graph(tmp_path / "r.cnode")
    (tmp_path / "r.cedge").unlink()
    with pytest.raises(GraphFormatError, match=r"r.cedge: no such file"):
        read_graph(tmp_path / "r.cnode")


# --- TSPLIB synthetic ------------------------------------------------------------------

TSP_HEAD = "NAME : tiny.tsp \nCOMMENT : test\nTYPE: TSP\nDIMENSION :  {n}\nEDGE_WEIGHT_TYPE:{ewt}\n"


def test_tsplib_coordinate_types(tmp_path):
    coords = "NODE_COORD_SECTION\n1 0 0\n2 3 4.2\n3 -1.5 2\n"
    d = {}
    for ewt in ("EUC_2D", "CEIL_2D", "MAN_2D", "MAX_2D", "ATT"):
        d[ewt] = parse_tsplib(_write(tmp_path, f"{ewt}.tsp", TSP_HEAD.format(n=3, ewt=ewt) + coords)).matrix
    r12 = math.sqrt(3**2 + 4.2**2)  # 5.16
    assert d["EUC_2D"][0, 1] == 5 and d["CEIL_2D"][0, 1] == 6
    assert d["MAN_2D"][0, 1] == 7 and d["MAX_2D"][0, 1] == 4
    assert d["ATT"][0, 1] == (lambda r: _nint(r) + 1 if _nint(r) < r else _nint(r))(r12 / math.sqrt(10))
    assert d["EUC_2D"][1, 2] == _nint(math.sqrt(4.5**2 + 2.2**2))
    p = parse_tsplib(_write(tmp_path, "e3.tsp", TSP_HEAD.format(n=2, ewt="EUC_3D") + "NODE_COORD_SECTION\n1 0 0 0\n2 1 2 2\n"))
    assert p.matrix[0, 1] == 3 and p.coords.shape == (2, 3)
    p = parse_tsplib(_write(tmp_path, "tiny.tsp", TSP_HEAD.format(n=3, ewt="EUC_2D") + coords + "EOF\n"))
    assert p.name == "tiny" and p.comment == "test"
    G = read_graph(tmp_path / "tiny.tsp")
    assert G.nodes["3"] == {"x": -1.5, "y": 2.0}
    assert G.graph["comment"] == "test"


def _explicit_file(tmp_path, fmt, numbers, n=4, ptype="TSP", wrap=3):
    body = ""
    for k in range(0, len(numbers), wrap):  # numbers wrap across lines anywhere
        body += " ".join(str(x) for x in numbers[k : k + wrap]) + "\n"
    text = (
        f"NAME: m\nTYPE: {ptype}\nDIMENSION: {n}\nEDGE_WEIGHT_TYPE: EXPLICIT\n"
        f"EDGE_WEIGHT_FORMAT: {fmt}\nEDGE_WEIGHT_SECTION\n{body}EOF\n"
    )
    return _write(tmp_path, f"m_{fmt}.{'atsp' if ptype == 'ATSP' else 'tsp'}", text)


def test_tsplib_explicit_formats(tmp_path):
    full = np.array([[0, 1, 2, 3], [1, 0, 4, 5], [2, 4, 0, 6], [3, 5, 6, 0]])
    iu = np.triu_indices(4, 1)
    il = np.tril_indices(4, -1)
    cases = {
        "FULL_MATRIX": full.ravel().tolist(),
        "UPPER_ROW": full[iu].tolist(),
        "LOWER_ROW": full[il].tolist(),
        "UPPER_DIAG_ROW": full[np.triu_indices(4)].tolist(),
        "LOWER_DIAG_ROW": full[np.tril_indices(4)].tolist(),
        "UPPER_COL": full.T[il].tolist(),  # column j of the upper triangle, top down
        "LOWER_COL": full.T[iu].tolist(),
    }
    for fmt, nums in cases.items():
        for wrap in (1, 5, 100):
            m = parse_tsplib(_explicit_file(tmp_path, fmt, nums, wrap=wrap)).matrix
            assert np.array_equal(m, full), fmt
    m = parse_tsplib(_explicit_file(tmp_path, "FULL_MATRIX", [99, 1, 2, 3, 99, 4, 5, 6, 99], n=3, ptype="ATSP")).matrix
    assert m.tolist() == [[0, 1, 2], [3, 0, 4], [5, 6, 0]]
    G = read_graph(tmp_path / "m_FULL_MATRIX.atsp")
    assert G.is_directed() and G["1"]["2"]["weight"] == 1 and G["2"]["1"]["weight"] == 3
    assert not G.has_edge("1", "1")


@pytest.mark.parametrize(
    "fmt, numbers, exc, match",
    [
        ("UPPER_ROW", [1, 2, 3, 4, 5], GraphFormatError, r"EDGE_WEIGHT_SECTION ends after 5 of 6 numbers"),
        ("UPPER_ROW", [1, 2, 3, 4, 5, 6, 7], GraphFormatError, r"m_UPPER_ROW.tsp:9: EDGE_WEIGHT_SECTION has 7 numbers"),
        ("UPPER_ROW", [1, 2, "x", 4, 5, 6], GraphFormatError, r"m_UPPER_ROW.tsp:7: non-numeric token 'x'"),
        ("UPPER_ROW", [1, 2, -3, 4, 5, 6], WeightError, r"m_UPPER_ROW.tsp:7: edge \(1, 4\) has negative weight -3"),
        ("UPPER_ROW", [1, 2, 3.5, 4, 5, 6], GraphFormatError, r"not an integer"),
        ("FULL_MATRIX", list(range(16)), GraphFormatError, r"not symmetric"),
        ("UPPER_COLUMN", [1], GraphFormatError, r"unsupported EDGE_WEIGHT_FORMAT 'UPPER_COLUMN'"),
    ],
)
def test_tsplib_explicit_malformed(tmp_path, fmt, numbers, exc, match):
    with pytest.raises(exc, match=match):
        parse_tsplib(_explicit_file(tmp_path, fmt, numbers))


@pytest.mark.parametrize(
    "text, match",
    [
        (TSP_HEAD.format(n=3, ewt="EUC_2D") + "NODE_COORD_SECTION\n1 0 0\n2 1 1\nEOF\n", r"x.tsp:8: NODE_COORD_SECTION ends after 2 of 3 nodes"),
        (TSP_HEAD.format(n=2, ewt="EUC_2D") + "NODE_COORD_SECTION\n1 0 0\n2 1\n", r"x.tsp:8: expected 3 numbers per line"),
        (TSP_HEAD.format(n=2, ewt="EUC_2D") + "NODE_COORD_SECTION\n1 0 0\n2 1 y\n", r"x.tsp:8: non-numeric coordinate 'y'"),
        (TSP_HEAD.format(n=2, ewt="EUC_2D") + "NODE_COORD_SECTION\n1 0 0\n1 1 1\n", r"x.tsp:8: node 1 listed twice"),
        (TSP_HEAD.format(n=2, ewt="EUC_2D") + "NODE_COORD_SECTION\n1 0 0\n5 1 1\n", r"x.tsp:8: node id 5 outside 1..2"),
        (TSP_HEAD.format(n=2, ewt="XRAY1") + "NODE_COORD_SECTION\n1 0 0\n2 1 1\n", r"x.tsp:5: unsupported EDGE_WEIGHT_TYPE 'XRAY1'"),
        (TSP_HEAD.format(n=2, ewt="EUC_2D"), r"EDGE_WEIGHT_TYPE EUC_2D needs a NODE_COORD_SECTION"),
        (TSP_HEAD.format(n="two", ewt="EUC_2D"), r"x.tsp:4: expected an integer DIMENSION, got 'two'"),
        ("NAME: a\nTYPE: TSP\nEDGE_WEIGHT_TYPE: EUC_2D\n", r"missing DIMENSION"),
        ("NAME: a\nTYPE: CVRP\nDIMENSION: 2\nEDGE_WEIGHT_TYPE: EUC_2D\n", r"x.tsp:2: unsupported TYPE 'CVRP'"),
        ("NAME: a\nTYPE: TSP\nDIMENSION: 2\nEDGE_WEIGHT_TYPE: EXPLICIT\nEDGE_WEIGHT_SECTION\n1\n", r"needs an EDGE_WEIGHT_FORMAT"),
        ("NAME: a\n1 2 3\n", r"x.tsp:2: data line outside any section"),
        ("NAME: a\nhello world\n", r"x.tsp:2: unexpected line 'hello world'"),
        ("DIMENSION: 2\nDIMENSION: 3\n", r"x.tsp:2: DIMENSION given twice"),
    ],
)
def test_tsplib_malformed(tmp_path, text, match):
    with pytest.raises(GraphFormatError, match=match):
        read_graph(_write(tmp_path, "x.tsp", text))


# --- STTSP synthetic -------------------------------------------------------------------

STTSP = (
    "NAME: s\nTYPE: STTSP\nDIMENSION: 5\nEDGE_DATA_FORMAT: EDGE_LIST\nEDGE_DATA_SECTION\n"
    "1 2 4\n2 3 1\n2 1 3\n3 3 2\n-1\nREQUIRED_NODES_SECTION\n3\n1\n-1\nEOF\n"
)


def test_sttsp_synthetic(tmp_path):
    G = read_graph(_write(tmp_path, "s.sttsp", STTSP))
    assert set(G.nodes) == {"1", "2", "3", "4", "5"}
    assert G.graph["required"] == ["3", "1"]
    assert G["1"]["2"]["weight"] == 3
    assert G.graph["dropped_self_loops"] == 1 and G.graph["merged_duplicates"] == 1
    assert read_graph(tmp_path / "s.sttsp", duplicates="first")["1"]["2"]["weight"] == 4


@pytest.mark.parametrize(
    "text, exc, match",
    [
        (STTSP.replace("3 3 2\n-1\n", "3 3 2\n"), GraphFormatError, r"s.sttsp:9: EDGE_DATA_SECTION not ended by -1"),
        (STTSP.split("-1")[0], GraphFormatError, r"EDGE_DATA_SECTION not ended by -1"),
        (STTSP.split("REQUIRED")[0], GraphFormatError, r"no REQUIRED_NODES_SECTION"),
        (STTSP.replace("\n1\n-1\nEOF", "\n1\n"), GraphFormatError, r"REQUIRED_NODES_SECTION not ended by -1"),
        (STTSP.replace("2 3 1\n", "2 3\n"), GraphFormatError, r"s.sttsp:7: expected 3 numbers per edge, got 2"),
        (STTSP.replace("2 3 1\n", "2 3 z\n"), GraphFormatError, r"s.sttsp:7: non-numeric edge weight 'z'"),
        (STTSP.replace("2 3 1\n", "2 9 1\n"), GraphFormatError, r"s.sttsp:7: node id 9 outside 1..5"),
        (STTSP.replace("\n3\n1\n-1", "\n3\n8\n-1"), GraphFormatError, r"s.sttsp:13: required node 8 outside"),
        (STTSP.replace("-1\nREQ", "-1\n4 5 1\nREQ"), GraphFormatError, r"s.sttsp:11: unexpected data after the -1"),
        (STTSP.replace("2 3 1\n", "2 3 -1\n"), WeightError, r"s.sttsp:7: edge \(2, 3\) has negative weight"),
    ],
)
def test_sttsp_malformed(tmp_path, text, exc, match):
    with pytest.raises(exc, match=match):
        read_graph(_write(tmp_path, "s.sttsp", text))


# --- GraphML / JSON ------------------------------------------------------------------


def _sample_graph(directed: bool) -> nx.Graph:
    G = nx.DiGraph() if directed else nx.Graph()
    G.graph["name"] = "sample"
    G.graph["required"] = ["a", "c"]
    G.add_node("a", x=1.5, y=-2.0)
    G.add_node("b", x=0.0, y=0.0, label="hub")
    G.add_node("c", x=3.0, y=1.0)
    G.add_node("lonely")
    G.add_edge("a", "b", weight=3)
    G.add_edge("b", "c", weight=2.25)
    G.add_edge("c", "a", weight=0)
    return G


@pytest.mark.parametrize("ext", ["graphml", "json"])
@pytest.mark.parametrize("directed", [False, True])
def test_round_trip_full_formats(tmp_path, ext, directed):
    G = _sample_graph(directed)
    p = tmp_path / f"g.{ext}"
    write_graph(G, p)
    H = read_graph(p)
    assert H.is_directed() == directed
    assert set(H.nodes) == set(G.nodes)
    assert dict(H.nodes(data=True)) == dict(G.nodes(data=True))
    assert {(u, v): d for u, v, d in H.edges(data=True)} == {(u, v): d for u, v, d in G.edges(data=True)}
    assert type(H["a"]["b"]["weight"]) is int and type(H["b"]["c"]["weight"]) is float
    assert H.graph["name"] == "sample" and H.graph["required"] == ["a", "c"]
    assert H.graph["format"] == ext


@pytest.mark.parametrize("directed", [False, True])
def test_round_trip_csv(tmp_path, directed):
    G = _sample_graph(directed)
    G.remove_node("lonely")  # an edge list cannot hold isolated nodes
    p = tmp_path / "g.csv"
    write_graph(G, p)
    H = read_graph(p, directed=directed)
    assert H.is_directed() == directed
    assert {(u, v): d["weight"] for u, v, d in H.edges(data=True)} == {
        (u, v): d["weight"] for u, v, d in G.edges(data=True)
    }
    assert type(H["a"]["b"]["weight"]) is int


@pytest.mark.shared_data
def test_round_trip_shared_sttsp(shared_data, tmp_path):
    G = read_graph(shared_data / "sttsp" / "INSTANCES" / "STSP_100-1over3.sttsp")
    for ext in ("graphml", "json", "csv"):
        p = tmp_path / f"r.{ext}"
        write_graph(G, p)
        H = read_graph(p)
        assert H.number_of_edges() == G.number_of_edges()
        assert all(H[u][v]["weight"] == w for u, v, w in G.edges(data="weight"))
        if ext != "csv":
            assert H.graph["required"] == G.graph["required"]
            assert H.number_of_nodes() == G.number_of_nodes()


def test_write_graph_errors(tmp_path):
    G = _sample_graph(False)
    with pytest.raises(GraphFormatError, match="cannot write format 'tsp'"):
        write_graph(G, tmp_path / "g.tsp")
    with pytest.raises(GraphFormatError, match="unknown format"):
        write_graph(G, tmp_path / "g.bin")
    G.add_edge("a", "lonely")
    with pytest.raises(WeightError, match="no 'weight'"):
        write_graph(G, tmp_path / "g.csv")
    write_graph(G, tmp_path / "g.out", format="json")
    assert read_graph(tmp_path / "g.out", format="json").has_edge("a", "lonely")


def test_multigraph_and_conversions(tmp_path):
    M = nx.MultiGraph()
    M.add_edge("a", "b", weight=5, tag="slow")
    M.add_edge("a", "b", weight=2, tag="fast")
    M.add_edge("b", "b", weight=1)
    for ext in ("graphml", "json"):
        p = tmp_path / f"m.{ext}"
        write_graph(M, p)
        G = read_graph(p)
        assert type(G) is nx.Graph
        assert G["a"]["b"] == {"weight": 2, "tag": "fast"}
        assert G.graph["merged_duplicates"] == 1 and G.graph["dropped_self_loops"] == 1
        assert read_graph(p, duplicates="first")["a"]["b"]["tag"] == "slow"
        D = read_graph(p, directed=True)
        assert type(D) is nx.DiGraph and D["b"]["a"]["weight"] == 2
    Dg = nx.DiGraph()
    Dg.add_edge("u", "v", weight=4)
    Dg.add_edge("v", "u", weight=1)
    write_graph(Dg, tmp_path / "d.json")
    U = read_graph(tmp_path / "d.json", directed=False)
    assert type(U) is nx.Graph and U["u"]["v"]["weight"] == 1


def test_json_and_graphml_foreign_files(tmp_path):
    import json as _json

    # networkx's own node-link output, integer ids, 'edges' key
    G = nx.path_graph(3)
    nx.set_edge_attributes(G, 7, "weight")
    (tmp_path / "nx.json").write_text(_json.dumps(nx.node_link_data(G)))
    H = read_graph(tmp_path / "nx.json")
    assert set(H.nodes) == {"0", "1", "2"} and H["0"]["1"]["weight"] == 7
    nx.write_graphml(G, tmp_path / "nx.graphml")
    H = read_graph(tmp_path / "nx.graphml")
    assert set(H.nodes) == {"0", "1", "2"} and H["1"]["2"]["weight"] == 7
    assert H.graph["name"] == "nx"


@pytest.mark.parametrize(
    "name, text, exc, match",
    [
        ("b.json", '{"nodes": [', GraphFormatError, r"b.json:1: not valid JSON"),
        ("b.json", '[1, 2]', GraphFormatError, r"not a node-link document"),
        ("b.json", '{"nodes": [{"x": 1}], "links": []}', GraphFormatError, r"node #0 has no 'id'"),
        ("b.json", '{"nodes": [], "links": [{"source": 1}]}', GraphFormatError, r"link #0 needs"),
        ("b.json", '{"nodes": [{"id": 1}, {"id": "1"}], "links": []}', GraphFormatError, r"both '1'"),
        ("b.json", '{"nodes": [], "links": [{"source": 1, "target": 2, "weight": -1}]}', WeightError, r"negative"),
        ("b.graphml", "<graphml><graph><node id='a'>", GraphFormatError, r"b.graphml:1: not valid GraphML XML"),
        ("b.graphml", "hello", GraphFormatError, r"not valid GraphML"),
    ],
)
def test_json_graphml_malformed(tmp_path, name, text, exc, match):
    with pytest.raises(exc, match=match):
        read_graph(_write(tmp_path, name, text))


# --------------------------------------------------------------------------------------
# fuzz: no parsing failure may escape as a bare ValueError/IndexError/KeyError
# --------------------------------------------------------------------------------------

SEEDS = {
    "tsp": TSP_HEAD.format(n=3, ewt="EUC_2D") + "NODE_COORD_SECTION\n1 0 0\n2 3 4\n3 1 1\nEOF\n",
    "xtsp": "NAME: m\nTYPE: TSP\nDIMENSION: 3\nEDGE_WEIGHT_TYPE: EXPLICIT\nEDGE_WEIGHT_FORMAT: LOWER_DIAG_ROW\n"
    "EDGE_WEIGHT_SECTION\n0 1 0\n2 3 0\nDISPLAY_DATA_SECTION\n1 0 0\n2 1 1\n3 2 2\nEOF\n",
    "gr": "c x\np sp 3 2\na 1 2 3\na 2 3 4\n",
    "sttsp": STTSP,
    "csv": "u,v,weight\na,b,1\nb,c,2.5\n",
    "json": '{"directed": false, "nodes": [{"id": "a"}, {"id": "b"}], "links": [{"source": "a", "target": "b", "weight": 1}]}',
    "graphml": "<?xml version='1.0'?><graphml xmlns='http://graphml.graphdrawing.org/xmlns'>"
    "<key id='d0' for='edge' attr.name='weight' attr.type='int'/><graph edgedefault='undirected'>"
    "<node id='a'/><node id='b'/><edge source='a' target='b'><data key='d0'>3</data></edge></graph></graphml>",
}
_ALPHABET = "0123456789 -.:\nabcxyzEOF_,|\"{}[]<>/'=-1"


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    kind=st.sampled_from(sorted(SEEDS)),
    edits=st.lists(
        st.tuples(st.floats(0, 1), st.integers(0, 6), st.text(alphabet=_ALPHABET, max_size=4)), max_size=4
    ),
)
def test_fuzzed_files_fail_cleanly(kind, edits):
    text = SEEDS[kind]
    for pos, cut, ins in edits:
        k = int(pos * len(text))
        text = text[:k] + ins + text[k + cut :]
    ext = {"xtsp": "tsp"}.get(kind, kind)
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / f"f.{ext}"
        p.write_text(text)
        try:
            G = read_graph(p)
        except MustpassError:
            return
        assert isinstance(G, nx.Graph)
        assert all(isinstance(n, str) for n in G.nodes)
