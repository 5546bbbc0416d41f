"""Bounded memory and numbers that cannot lie, for every reader of mustpass.io.

The memory cases run in a child process under a low ``RLIMIT_AS`` (1.5 GB of address
space), so that a reader that allocates what a header declares fails with a
``MemoryError`` in the child instead of taking the machine down; on the code before
these checks each of them grew to many GB. The child reports the exception it saw
(or its result) and its peak resident memory as one JSON line.
"""

from __future__ import annotations

import json
import math
import random
import resource
import subprocess
import sys
import textwrap
import warnings
from pathlib import Path

import networkx as nx
import numpy as np
import pytest

from mustpass.errors import GraphFormatError, MustpassError, WeightError
from mustpass.io import MAX_MEMORY_ENV, max_memory, parse_tsplib, read_graph
from mustpass.io._limits import DEFAULT_MAX_MEMORY, format_bytes

LIMIT = 1_500_000_000  # bytes of address space per child

_CHILD = """\
import json, resource
try:
{body}
    out = {{"result": result}}
except BaseException as exc:
    out = {{"error": type(exc).__name__, "message": str(exc)}}
# the peak of this process's own memory: VmHWM belongs to the exec'd image, whereas
# getrusage's ru_maxrss survives exec and would report the forking parent's peak
hwm = [ln for ln in open("/proc/self/status") if ln.startswith("VmHWM:")]
out["maxrss_mb"] = (int(hwm[0].split()[1]) if hwm else resource.getrusage(resource.RUSAGE_SELF).ru_maxrss) / 1024
print(json.dumps(out))
"""


def _limit_memory(limit: int):
    def apply() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))

    return apply


def run_limited(body: str, *, env: dict[str, str] | None = None, timeout: float = 120) -> dict:
    """Run ``body`` (Python that sets ``result`` to something JSON can hold) in a child
    under :data:`LIMIT`; its exception type and message, or its result, and its peak RSS."""
    code = _CHILD.format(body=textwrap.indent(textwrap.dedent(body), "    "))
    import os

    child_env = {**os.environ, **(env or {})}
    proc = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        timeout=timeout,
        preexec_fn=_limit_memory(LIMIT),
        env=child_env,
    )
    lines = proc.stdout.strip().splitlines()
    assert proc.returncode == 0 and lines, f"child died (rc {proc.returncode}): {proc.stderr[-2000:]}"
    return json.loads(lines[-1])


def _cities(path: Path, n: int, ewt: str = "EUC_2D", seed: int = 1) -> Path:
    rng = random.Random(seed)
    with open(path, "w") as f:
        f.write(f"NAME: {path.stem}\nTYPE: TSP\nDIMENSION: {n}\nEDGE_WEIGHT_TYPE: {ewt}\nNODE_COORD_SECTION\n")
        for i in range(n):
            f.write(f"{i + 1} {rng.uniform(0, 1e6):.1f} {rng.uniform(0, 1e6):.1f}\n")
        f.write("EOF\n")
    return path


# --------------------------------------------------------------------------------------
# memory: the reproductions, each in a child under RLIMIT_AS
# --------------------------------------------------------------------------------------


def test_dimacs_header_of_a_billion_nodes_is_one_line_error_from_the_cli(tmp_path):
    path = tmp_path / "huge.gr"
    path.write_text("p sp 1000000000 3\na 1 2 1\na 2 3 1\na 3 1 1\n")
    proc = subprocess.run(
        [sys.executable, "-m", "mustpass", "info", str(path)],
        capture_output=True,
        text=True,
        timeout=120,
        preexec_fn=_limit_memory(LIMIT),
    )
    assert proc.returncode == 2, proc.stderr[-2000:]
    err = proc.stderr.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("mustpass: error:"), proc.stderr[-2000:]
    assert "huge.gr:1:" in err[0] and "1,000,000,000 nodes" in err[0] and MAX_MEMORY_ENV in err[0]


def test_sttsp_dimension_of_a_billion_is_refused(tmp_path):
    path = tmp_path / "huge.sttsp"
    path.write_text(
        "NAME: h\nTYPE: STTSP\nDIMENSION: 1000000000\nEDGE_DATA_FORMAT: EDGE_LIST\n"
        "EDGE_DATA_SECTION\n1 2 1\n-1\nREQUIRED_NODES_SECTION\n1\n-1\nEOF\n"
    )
    out = run_limited(f"from mustpass.io import read_graph\nresult = len(read_graph({str(path)!r}))")
    assert out.get("error") == "GraphFormatError", out
    assert "1,000,000,000 nodes" in out["message"] and "memory ceiling" in out["message"]


@pytest.mark.parametrize(
    "body, match",
    [
        ("EDGE_WEIGHT_TYPE: EUC_2D\nNODE_COORD_SECTION\n1 0 0\n2 1 1\n3 2 2\n", "ends after 3 of 1000000000 nodes"),
        (
            "EDGE_WEIGHT_TYPE: EXPLICIT\nEDGE_WEIGHT_FORMAT: FULL_MATRIX\nEDGE_WEIGHT_SECTION\n0 1 2\n",
            "ends after 3 of 1000000000000000000 numbers",
        ),
        (
            "EDGE_WEIGHT_TYPE: EXPLICIT\nEDGE_WEIGHT_FORMAT: UPPER_ROW\nEDGE_WEIGHT_SECTION\n1 2 3\n",
            "ends after 3 of",
        ),
    ],
)
def test_tsplib_dimension_of_a_billion_is_checked_against_the_file(tmp_path, body, match):
    path = tmp_path / "huge.tsp"
    path.write_text("NAME: h\nTYPE: TSP\nDIMENSION: 1000000000\n" + body + "EOF\n")
    out = run_limited(f"from mustpass.io import read_graph\nresult = len(read_graph({str(path)!r}))")
    assert out.get("error") == "GraphFormatError", out
    assert match in out["message"]


def test_dimacs_arc_count_beyond_the_file_is_truncation_not_memory(tmp_path):
    path = tmp_path / "t.gr"
    path.write_text("p sp 3 1000000000\na 1 2 1\na 2 3 1\n")
    out = run_limited(f"from mustpass.io import read_graph\nresult = len(read_graph({str(path)!r}))")
    assert out.get("error") == "GraphFormatError", out
    assert "file ends after 2 of the 1000000000 arcs" in out["message"]


def test_twenty_thousand_cities_are_refused_by_default_and_load_sparse_on_request(tmp_path):
    path = _cities(tmp_path / "c20k.tsp", 20_000)
    out = run_limited(f"from mustpass.io import read_graph\nresult = len(read_graph({str(path)!r}))")
    assert out.get("error") == "GraphFormatError", out
    msg = out["message"]
    assert "20,000 nodes" in msg and "199,990,000 edges" in msg and "memory ceiling of 4 GiB" in msg
    assert "candidate='knn'" in msg
    assert out["maxrss_mb"] < 500  # the refusal comes before anything of that size

    out = run_limited(
        f"""
        from mustpass.io import read_graph, parse_tsplib
        import networkx as nx
        G = read_graph({str(path)!r}, candidate="knn", neighbours=8)
        prob = parse_tsplib({str(path)!r})
        u, v, w = next(iter(G.edges(data="weight")))
        exact = int(prob.distances(int(u) - 1, int(v) - 1))
        result = [G.number_of_nodes(), G.number_of_edges(), nx.is_connected(G), G.graph["candidate"], w == exact,
                  "matrix" in vars(prob)]
        """
    )
    assert "error" not in out, out
    nodes, edges, connected, candidate, exact, matrix_built = out["result"]
    assert nodes == 20_000 and 8 * 20_000 / 2 <= edges <= 8 * 20_000 and connected and candidate == "knn"
    assert exact and not matrix_built
    assert out["maxrss_mb"] < 500, out  # a few hundred MB, against 24 GB before


def test_the_ceiling_is_the_environment_variable(tmp_path):
    path = tmp_path / "g.gr"
    path.write_text("p sp 100000 1\na 1 2 1\n")  # 100,000 isolated nodes: about 57 MiB
    body = f"from mustpass.io import read_graph\nresult = len(read_graph({str(path)!r}))"
    assert run_limited(body)["result"] == 100_000
    out = run_limited(body, env={MAX_MEMORY_ENV: "10M"})
    assert out.get("error") == "GraphFormatError" and "memory ceiling of 10 MiB" in out["message"], out
    out = run_limited(body, env={MAX_MEMORY_ENV: "lots"})
    assert out.get("error") == "MustpassError" and "MUSTPASS_MAX_MEMORY='lots'" in out["message"], out


@pytest.mark.parametrize("ext", ["json", "graphml", "csv", "gr", "tsp", "sttsp"])
def test_a_file_too_large_to_read_is_refused_before_reading(tmp_path, monkeypatch, ext):
    path = tmp_path / f"big.{ext}"
    path.write_bytes(b"0" * 2_000_000)  # content irrelevant: the size alone is refused
    monkeypatch.setenv(MAX_MEMORY_ENV, "20M")
    with pytest.raises(GraphFormatError, match=r"reading this file of 1.9 MiB needs about .* 20 MiB"):
        read_graph(path)


def test_max_memory_parses_sizes(monkeypatch):
    monkeypatch.delenv(MAX_MEMORY_ENV, raising=False)
    assert max_memory() == DEFAULT_MAX_MEMORY == 4 * 2**30
    for text, value in [("8G", 8 * 2**30), ("512m", 512 * 2**20), ("1.5GiB", 3 * 2**29), ("1000", 1000)]:
        monkeypatch.setenv(MAX_MEMORY_ENV, text)
        assert max_memory() == value
    for text in ["0", "-1G", "G", "4 X"]:
        monkeypatch.setenv(MAX_MEMORY_ENV, text)
        with pytest.raises(MustpassError, match="not a positive size"):
            max_memory()
    assert format_bytes(4 * 2**30) == "4 GiB" and format_bytes(1.5 * 2**20) == "1.5 MiB"


def test_coordinate_problems_stay_implicit_and_the_matrix_is_checked(tmp_path, monkeypatch):
    path = _cities(tmp_path / "c3k.tsp", 3000)
    prob = parse_tsplib(path)
    assert prob.explicit is None and "matrix" not in vars(prob)
    i = np.arange(3000)
    row = prob.distances(7, i)
    c = prob.coords
    expected = np.floor(np.sqrt(((c[7] - c) ** 2).sum(axis=1)) + 0.5).astype(np.int64)
    assert row.dtype == np.int64 and np.array_equal(row, expected) and row[7] == 0
    assert prob.tour_length(range(1, 3001)) == int(prob.distances(i, np.roll(i, -1)).sum())
    monkeypatch.setenv(MAX_MEMORY_ENV, "50M")  # 3000 x 3000 int64 is 69 MiB
    with pytest.raises(GraphFormatError, match=r"3,000 x 3,000 distance matrix of c3k needs about 68.7 MiB"):
        prob.matrix
    with pytest.raises(GraphFormatError, match=r"complete graph of c3k \(3,000 nodes, 4,498,500 edges\)"):
        read_graph(path)
    monkeypatch.setenv(MAX_MEMORY_ENV, "100M")
    assert np.array_equal(prob.matrix[7], row)


def test_knn_graph_is_connected_and_exactly_weighted_on_clustered_cities(tmp_path):
    # two clusters a million apart: 3 nearest neighbours never cross, the spanning tree must
    lines = [f"{i + 1} {i % 5} {i // 5}" for i in range(30)]
    lines += [f"{i + 31} {1e6 + i % 5} {i // 5}" for i in range(30)]
    path = tmp_path / "two.tsp"
    path.write_text("NAME: two\nTYPE: TSP\nDIMENSION: 60\nEDGE_WEIGHT_TYPE: EUC_2D\nNODE_COORD_SECTION\n"
                    + "\n".join(lines) + "\nEOF\n")
    G = read_graph(path, candidate="knn", neighbours=3)
    full = read_graph(path)
    assert nx.is_connected(G) and G.number_of_edges() < full.number_of_edges()
    assert all(w == full[u][v]["weight"] for u, v, w in G.edges(data="weight"))
    # the bridge is the spanning tree's: the cheapest pair across the clusters
    cross = [(u, v) for u, v in G.edges if (int(u) <= 30) != (int(v) <= 30)]
    assert len(cross) == 1
    best = min(full[u][v]["weight"] for u in map(str, range(1, 31)) for v in map(str, range(31, 61)))
    assert G.edges[cross[0]]["weight"] == best


@pytest.mark.parametrize("ewt", ["MAN_2D", "MAX_2D", "GEO", "ATT", "CEIL_2D"])
def test_knn_neighbours_are_the_nearest_by_the_files_distance(tmp_path, ewt):
    rng = random.Random(ewt)
    n, k = 80, 4
    scale = 90 if ewt == "GEO" else 1000
    text = "".join(f"{i + 1} {rng.uniform(-scale, scale):.2f} {rng.uniform(-scale, scale):.2f}\n" for i in range(n))
    path = tmp_path / f"{ewt}.tsp"
    path.write_text(f"NAME: x\nTYPE: TSP\nDIMENSION: {n}\nEDGE_WEIGHT_TYPE: {ewt}\nNODE_COORD_SECTION\n{text}EOF\n")
    prob = parse_tsplib(path)
    G = read_graph(path, candidate="knn", neighbours=k)
    m = prob.matrix
    for u, v, w in G.edges(data="weight"):
        assert w == m[int(u) - 1, int(v) - 1]
    for i in range(n):  # every node keeps edges at least as cheap as its k-th nearest
        kth = np.sort(np.delete(m[i], i))[k - 1]
        near = {str(j + 1) for j in np.flatnonzero(m[i] < kth) if j != i}
        assert near <= set(G[str(i + 1)])


def test_knn_is_refused_where_it_does_not_apply(tmp_path, shared_data):
    with pytest.raises(ValueError, match="candidate='knn' applies to TSPLIB files only"):
        read_graph(shared_data / "roads" / "dimacs9" / "rome99.gr", candidate="knn")
    with pytest.raises(ValueError, match="needs a symmetric"):
        read_graph(shared_data / "tsplib" / "atsp" / "br17.atsp", candidate="knn")
    with pytest.raises(ValueError, match="candidate must be one of"):
        read_graph(shared_data / "tsplib" / "atsp" / "br17.atsp", candidate="delaunay")
    with pytest.raises(ValueError, match="neighbours must be a positive int"):
        read_graph(shared_data / "tsplib" / "atsp" / "br17.atsp", candidate="knn", neighbours=0)


# --------------------------------------------------------------------------------------
# numbers that cannot lie
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("ewt", ["EUC_2D", "MAN_2D", "MAX_2D", "CEIL_2D", "ATT", "GEO"])
def test_overflowing_coordinates_name_the_nodes(tmp_path, ewt):
    path = tmp_path / "o.tsp"
    path.write_text(
        f"NAME: o\nTYPE: TSP\nDIMENSION: 3\nEDGE_WEIGHT_TYPE: {ewt}\nNODE_COORD_SECTION\n"
        "1 0 0\n2 1e308 1e308\n3 -1e308 -1e308\nEOF\n"
    )
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no numpy overflow warnings on the way
        with pytest.raises(WeightError, match=rf"o.tsp: the {ewt} distance between nodes \d and \d overflows") as e:
            read_graph(path)
    assert "negative" not in str(e.value) and "2**53" in str(e.value)


def test_distances_up_to_two_to_the_53_are_kept_exactly(tmp_path):
    path = tmp_path / "ok.tsp"
    path.write_text("NAME: ok\nTYPE: TSP\nDIMENSION: 2\nEDGE_WEIGHT_TYPE: MAN_2D\nNODE_COORD_SECTION\n"
                    "1 0 0\n2 4e15 5e15\nEOF\n")
    assert read_graph(path)["1"]["2"]["weight"] == 9 * 10**15
    path.write_text(path.read_text().replace("5e15", "6e15"))
    with pytest.raises(WeightError, match="between nodes 1 and 2 overflows"):
        read_graph(path)


def test_explicit_weight_beyond_two_to_the_53_is_an_error(tmp_path):
    path = tmp_path / "x.tsp"
    path.write_text("NAME: x\nTYPE: TSP\nDIMENSION: 3\nEDGE_WEIGHT_TYPE: EXPLICIT\nEDGE_WEIGHT_FORMAT: UPPER_ROW\n"
                    "EDGE_WEIGHT_SECTION\n1 1e300\n2\nEOF\n")
    with pytest.raises(WeightError, match=r"x.tsp:7: edge \(1, 3\) has weight 1e\+300, beyond"):
        read_graph(path)


def _graphml(weight: str, attr_type: str) -> str:
    return (
        "<?xml version='1.0'?><graphml xmlns='http://graphml.graphdrawing.org/xmlns'>"
        f"<key id='d0' for='edge' attr.name='weight' attr.type='{attr_type}'/>"
        "<graph edgedefault='undirected'><node id='a'/><node id='b'/>"
        f"<edge source='a' target='b'><data key='d0'>{weight}</data></edge></graph></graphml>"
    )


@pytest.mark.parametrize(
    "name, text",
    [
        ("w.json", json.dumps({"nodes": [{"id": 1}, {"id": 2}], "links": [{"source": 1, "target": 2, "weight": 10**400}]})),
        ("w.graphml", _graphml(str(10**400), "long")),
        ("w.graphml", _graphml(str(10**400), "int")),
        ("w.gr", f"p sp 2 1\na 1 2 {10**400}\n"),
        ("w.csv", f"u,v,weight\na,b,{10**400}\n"),
        ("w.sttsp", f"NAME: w\nTYPE: STTSP\nDIMENSION: 2\nEDGE_DATA_SECTION\n1 2 {10**400}\n-1\n"
                    "REQUIRED_NODES_SECTION\n1\n-1\nEOF\n"),
    ],
)
def test_an_integer_weight_of_ten_to_the_400_is_a_weight_error(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text)
    with pytest.raises(WeightError, match=r"edge \((a|1), (b|2)\) has weight 100000\.\.\. \(401 digits\), beyond the float"):
        read_graph(path)


def test_json_nested_100000_deep_is_a_format_error(tmp_path):
    path = tmp_path / "deep.json"
    path.write_text('{"nodes": ' + "[" * 100_000 + "]" * 100_000 + ', "links": []}')
    with pytest.raises(GraphFormatError, match="deep.json: not readable JSON: nested too deeply"):
        read_graph(path)


def test_json_ids_nested_near_the_recursion_limit_never_escape_as_recursion_errors(tmp_path):
    # json.loads and the id's str() recurse to the same limit: either may be the one that fails
    path = tmp_path / "ids.json"
    outcomes = set()
    for depth in range(700, 1300, 50):
        deep = "[" * depth + "1" + "]" * depth
        path.write_text('{"nodes": [{"id": ' + deep + '}], "links": []}')
        try:
            G = read_graph(path)
        except GraphFormatError as exc:
            assert "nested too deeply" in str(exc)
            outcomes.add("refused")
        else:
            assert [len(n) for n in G.nodes] == [2 * depth + 2]  # "([[...[1]...]],)" as a string id
            outcomes.add("read")
    assert "refused" in outcomes


def test_json_integer_of_5000_digits_is_a_format_error(tmp_path):
    path = tmp_path / "digits.json"
    path.write_text('{"nodes": [], "links": [{"source": 1, "target": 2, "weight": ' + "9" * 5000 + "}]}")
    with pytest.raises(GraphFormatError, match="digits.json: not readable JSON: Exceeds the limit"):
        read_graph(path)


def test_graphml_entity_expansion_is_a_format_error(tmp_path):
    ents = '<!ENTITY a0 "xxxxxxxxxx">' + "".join(
        f'<!ENTITY a{k} "{("&a" + str(k - 1) + ";") * 10}">' for k in range(1, 10)
    )
    path = tmp_path / "lol.graphml"
    path.write_text(f'<?xml version="1.0"?><!DOCTYPE g [{ents}]><graphml xmlns="http://graphml.graphdrawing.org/xmlns">'
                    '<graph edgedefault="undirected"><node id="&a9;"/></graph></graphml>')
    with pytest.raises(GraphFormatError, match="not valid GraphML XML"):
        read_graph(path)


def test_a_weight_just_inside_the_float_range_is_kept(tmp_path):
    path = tmp_path / "ok.gr"
    path.write_text(f"p sp 2 1\na 1 2 {10**300}\n")
    G = read_graph(path)
    assert G["1"]["2"]["weight"] == 10**300 and math.isfinite(float(G["1"]["2"]["weight"]))


@pytest.mark.parametrize("big", ["1" * 400, "1e400", "nan"])
def test_coordinates_that_are_no_finite_float_are_format_errors(tmp_path, big):
    (tmp_path / "r.cnode").write_text(f"0 0 0\n1 {big} 1\n")
    (tmp_path / "r.cedge").write_text("0 0 1 1\n")
    with pytest.raises(GraphFormatError, match=r"r.cnode:2: x coordinate .* is not finite"):
        read_graph(tmp_path / "r.cnode")
    path = tmp_path / "c.tsp"
    path.write_text(f"NAME: c\nTYPE: TSP\nDIMENSION: 2\nEDGE_WEIGHT_TYPE: EUC_2D\nNODE_COORD_SECTION\n1 0 0\n2 1 {big}\nEOF\n")
    with pytest.raises(GraphFormatError, match=r"c.tsp:7: coordinate .* is not finite"):
        read_graph(path)


def test_graphml_with_an_unknown_encoding_is_a_format_error(tmp_path):
    # found by benchmarks/fuzz_volume.py: ElementTree raised LookupError
    path = tmp_path / "enc.graphml"
    path.write_text("<?xml version='1.0' encoding='utf-9'?>\n<graphml xmlns='http://graphml.graphdrawing.org/xmlns'>"
                    "<graph edgedefault='undirected'><node id='a'/></graph></graphml>")
    with pytest.raises(GraphFormatError, match="enc.graphml: not valid GraphML XML: unknown encoding: utf-9"):
        read_graph(path)


def test_a_header_past_the_float_range_is_a_format_error(tmp_path):
    """A DIMACS header asking for a graph whose size overflows a float is refused on one
    line (a finding of benchmarks/fuzz_volume.py: OverflowError before)."""
    from mustpass.errors import GraphFormatError
    from mustpass.io import read_graph

    p = tmp_path / "g.gr"
    p.write_text("p sp " + "1" * 400 + " 3\na 1 2 1\n")
    with pytest.raises(GraphFormatError, match="1e300"):
        read_graph(p)
    assert format_bytes(10**400) == "1e300+ bytes"
