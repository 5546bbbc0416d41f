"""Fuzzing: every reader and ``mustpass.solve`` on hostile input.

The only outcomes allowed are success or a :class:`~mustpass.errors.MustpassError`:
never another exception, never a hang (a per-call alarm), never a ``MemoryError``
(the readers run under a 64 MiB ``MUSTPASS_MAX_MEMORY`` and a soft ``RLIMIT_AS`` a
little above the process's current size, so a reader that allocates what a mutated
header declares fails here instead of taking the machine down).

* readers: mutations of a valid file of each format (bytes inserted, deleted,
  duplicated, replaced by "interesting" tokens: huge counts, ``1e308``, ``nan``,
  ``10**400``, deep brackets, entity references), and random bytes under each
  extension;
* ``solve``: random small graphs (directed or not, multigraphs, zero weights,
  unreachable nodes, sometimes a bad weight) with random start, end and mandatory
  nodes (unknown ids too) and any solver; a returned walk must pass
  :func:`mustpass.verify`, an ``optimal`` cost must equal an independent brute-force
  oracle's and ``infeasible`` must be the oracle's verdict too.

In CI the suite takes about a minute. ``MUSTPASS_FUZZ_SCALE`` multiplies every
``max_examples`` (``benchmarks/fuzz_volume.py`` runs it at volume); :data:`CALLS`
counts the inputs tried.
"""

from __future__ import annotations

import collections
import contextlib
import itertools
import math
import os
import resource
import signal
import tempfile
from pathlib import Path
from typing import Any, Callable, Iterator

import networkx as nx
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import mustpass
from mustpass.errors import MustpassError
from mustpass.io import MAX_MEMORY_ENV, read_graph

# networkx warns about the GraphML keys the mutations break; expected, not a finding
pytestmark = pytest.mark.filterwarnings("ignore:No key type for id:UserWarning")

SCALE = float(os.environ.get("MUSTPASS_FUZZ_SCALE", "1") or 1)

#: Inputs tried per test, for benchmarks/fuzz_volume.py.
CALLS: collections.Counter[str] = collections.Counter()

READ_SECONDS = 10  # one read of a file of a few KB: far above any honest read
SOLVE_SECONDS = 120  # one solve of <= 7 nodes, first numba compilation included
FUZZ_MEMORY = "64M"


def _examples(n: int) -> int:
    return max(1, int(n * SCALE))


def _settings(n: int) -> settings:
    return settings(
        max_examples=_examples(n),
        deadline=None,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large, HealthCheck.filter_too_much],
    )


class Hang(BaseException):
    """Raised by the alarm; a BaseException so that no reader's ``except`` swallows it."""


def _vm_size() -> int:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmSize:"):
                return int(line.split()[1]) * 1024
    return 0  # pragma: no cover - Linux only


@contextlib.contextmanager
def guarded(seconds: float, headroom: int) -> Iterator[None]:
    """Alarm after ``seconds``, address space limited to the current size plus
    ``headroom`` bytes, memory ceiling of the readers at :data:`FUZZ_MEMORY`."""

    def ring(signum, frame):
        raise Hang(f"no answer after {seconds} s")

    old_handler = signal.signal(signal.SIGALRM, ring)
    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    cap = _vm_size() + headroom
    if hard != resource.RLIM_INFINITY:
        cap = min(cap, hard)
    old_env = os.environ.get(MAX_MEMORY_ENV)
    os.environ[MAX_MEMORY_ENV] = FUZZ_MEMORY
    resource.setrlimit(resource.RLIMIT_AS, (cap, hard))
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old_handler)
        resource.setrlimit(resource.RLIMIT_AS, (soft, hard))
        if old_env is None:
            os.environ.pop(MAX_MEMORY_ENV, None)
        else:
            os.environ[MAX_MEMORY_ENV] = old_env


# --------------------------------------------------------------------------------------
# valid seed files, one (or more) per reader
# --------------------------------------------------------------------------------------

_GRAPHML = (
    "<?xml version='1.0' encoding='utf-8'?>\n<graphml xmlns='http://graphml.graphdrawing.org/xmlns'>\n"
    "<key id='d0' for='edge' attr.name='weight' attr.type='long'/>\n"
    "<key id='d1' for='node' attr.name='x' attr.type='double'/>\n"
    "<graph edgedefault='undirected'>\n<node id='a'><data key='d1'>1.5</data></node>\n<node id='b'/>\n"
    "<node id='c'/>\n<edge source='a' target='b'><data key='d0'>3</data></edge>\n"
    "<edge source='b' target='c'><data key='d0'>0</data></edge>\n</graph>\n</graphml>\n"
)

#: kind -> (file name, {file: text}); a kind whose files are a directory reads the directory.
SEEDS: dict[str, dict[str, str]] = {
    "graphml": {"g.graphml": _GRAPHML},
    "json": {
        "g.json": '{"directed": true, "multigraph": true, "graph": {"name": "g"}, "nodes": [{"id": 1, "x": 0.5},'
        ' {"id": "b"}, {"id": 3}], "links": [{"source": 1, "target": "b", "weight": 2, "key": 0},'
        ' {"source": 1, "target": "b", "weight": 1, "key": 1}, {"source": "b", "target": 3, "weight": 0.5}]}\n'
    },
    "csv": {"g.csv": "u,v,weight\na,b,1\nb,c,2.5\nc,a,0\na,a,4\n"},
    "dimacs": {"g.gr": "c a comment\np sp 4 4\na 1 2 3\na 2 3 4\na 3 1 0\na 3 4 7\n"},
    "li": {"g.cnode": "0 1.5 2.5\n1 3.0 4.0\n2 0 0\n", "g.cedge": "0 0 1 2.5\n1 1 2 1\n2 0 2 7.25\n"},
    "tsp": {
        "g.tsp": "NAME : g.tsp\nCOMMENT : fuzz\nTYPE : TSP\nDIMENSION : 4\nEDGE_WEIGHT_TYPE : EUC_2D\n"
        "NODE_COORD_SECTION\n1 0 0\n2 3 4\n3 1.5 -2\n4 10 10\nEOF\n"
    },
    "tsp_geo": {
        "g.tsp": "NAME: geo\nTYPE: TSP\nDIMENSION: 3\nEDGE_WEIGHT_TYPE: GEO\nNODE_COORD_SECTION\n"
        "1 38.24 20.42\n2 39.57 26.15\n3 40.56 25.32\nFIXED_EDGES_SECTION\n1 2\n-1\nEOF\n"
    },
    "tsp_explicit": {
        "g.tsp": "NAME: x\nTYPE: TSP\nDIMENSION: 4\nEDGE_WEIGHT_TYPE: EXPLICIT\nEDGE_WEIGHT_FORMAT: LOWER_DIAG_ROW\n"
        "EDGE_WEIGHT_SECTION\n0\n1 0\n2 3 0\n4 5 6 0\nDISPLAY_DATA_SECTION\n1 0 0\n2 1 1\n3 2 2\n4 3 3\nEOF\n"
    },
    "atsp": {
        "g.atsp": "NAME: a\nTYPE: ATSP\nDIMENSION: 3\nEDGE_WEIGHT_TYPE: EXPLICIT\nEDGE_WEIGHT_FORMAT: FULL_MATRIX\n"
        "EDGE_WEIGHT_SECTION\n9999 1 2\n3 9999 4\n5 6 9999\nEOF\n"
    },
    "sttsp": {
        "g.sttsp": "NAME: s\nTYPE: STTSP\nDIMENSION: 5\nEDGE_DATA_FORMAT: EDGE_LIST\nEDGE_DATA_SECTION\n"
        "1 2 4\n2 3 1\n2 1 3\n3 3 2\n4 5 0\n-1\nREQUIRED_NODES_SECTION\n3\n1\n-1\nEOF\n"
    },
    "contest": {
        "case/topo.csv": "0,0,1,1\n1,0,2,2\n2,0,1,3\n3,2,1,1\n4,1,3,1\n5,2,3,1\n",
        "case/demand.csv": "0,3,1|2\nhehe\n",
    },
}

#: What read_graph is given for each kind (a path relative to the temporary folder).
_TARGET = {"li": "g.cnode", "contest": "case"}

_INTERESTING = [
    b"-1", b"0", b"1", b"-0", b"1e308", b"-1e308", b"1e400", b"nan", b"NaN", b"inf", b"-inf", b"Infinity",
    b"1000000000", b"99999999999999999999", b"1" * 400, b"9" * 5000, b"0x1f", b"1_000", b"\x00", b"\xff\xfe",
    b"\r\n", b"\n", b" ", b"\t", b",", b"|", b":", b"EOF", b"-1\n", b"p sp 1000000000 1000000000\n",
    b"DIMENSION: 1000000000\n", b"DIMENSION: 50000\n", b"EDGE_WEIGHT_TYPE: GEO\n", b"NODE_COORD_SECTION\n",
    b"EDGE_WEIGHT_SECTION\n", b"[" * 3000, b"{" * 3000, b'{"a":' * 2000, b"]", b"}", b'"', b"<x>" * 3000,
    b"&lol;", b"<!DOCTYPE x [<!ENTITY a 'aaaaaaaaaa'>]>", b"<![CDATA[", b"-->", b"\xef\xbb\xbf", b"\xc3\x28",
]

_mutation = st.one_of(
    st.tuples(st.just("insert"), st.floats(0, 1), st.binary(max_size=8)),
    st.tuples(st.just("token"), st.floats(0, 1), st.sampled_from(_INTERESTING)),
    st.tuples(st.just("replace"), st.floats(0, 1), st.sampled_from(_INTERESTING)),
    st.tuples(st.just("replace"), st.floats(0, 1), st.sampled_from(_INTERESTING)),
    st.tuples(st.just("line"), st.floats(0, 1), st.sampled_from(_INTERESTING)),
    st.tuples(st.just("delete"), st.floats(0, 1), st.integers(1, 40)),
    st.tuples(st.just("duplicate"), st.floats(0, 1), st.integers(1, 200)),
    st.tuples(st.just("flip"), st.floats(0, 1), st.integers(0, 255)),
)


def mutate(data: bytes, mutations: list[tuple[str, float, Any]]) -> bytes:
    """Apply ``mutations`` to ``data`` in order; each names an operation, a position
    (fraction of the current length) and its argument."""
    for op, where, arg in mutations:
        k = int(where * len(data))
        if op in ("insert", "token"):
            data = data[:k] + arg + data[k:]
        elif op == "line":  # a line of its own, before the line holding k
            lo = data.rfind(b"\n", 0, k) + 1
            data = data[:lo] + arg + b"\n" + data[lo:]
        elif op == "replace":  # the whitespace-delimited token at k
            lo = max(data.rfind(b" ", 0, k), data.rfind(b"\n", 0, k)) + 1
            hi = min((x for x in (data.find(b" ", k), data.find(b"\n", k)) if x >= 0), default=len(data))
            data = data[:lo] + arg + data[hi:]
        elif op == "delete":
            data = data[:k] + data[k + arg :]
        elif op == "duplicate":
            data = data[:k] + data[k : k + arg] * 2 + data[k + arg :]
        elif data:  # flip
            k = min(k, len(data) - 1)
            data = data[:k] + bytes([data[k] ^ (arg or 1)]) + data[k + 1 :]
    return data


def check_read(path: Path, tally: str, format: str | None = None) -> None:  # noqa: A002
    """``read_graph(path)`` may succeed or raise MustpassError; anything else fails.

    A graph read must hold string node ids and finite, non-negative numeric weights.
    """
    CALLS[tally] += 1
    try:
        with guarded(READ_SECONDS, headroom=1 << 30):
            G = read_graph(path, format=format)
    except MustpassError:
        return
    assert isinstance(G, nx.Graph)
    assert all(isinstance(v, str) for v in G.nodes)
    for *_, w in G.edges(data="weight"):
        if isinstance(w, (int, float)) and not isinstance(w, bool):
            assert math.isfinite(w) and w >= 0, w


@pytest.fixture(scope="module")
def workdir() -> Iterator[Path]:
    with tempfile.TemporaryDirectory(prefix="mustpass-fuzz-") as d:
        yield Path(d)


def _write_kind(root: Path, kind: str, files: dict[str, bytes]) -> Path:
    for name, data in files.items():
        p = root / kind / name
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_bytes(data)
    return root / kind / _TARGET.get(kind, next(iter(files)))


def test_every_seed_is_read(workdir):
    for kind, files in SEEDS.items():
        path = _write_kind(workdir, kind, {k: v.encode() for k, v in files.items()})
        G = read_graph(path, format="contest" if kind == "contest" else None)
        assert G.number_of_edges() >= 1, kind


@pytest.mark.parametrize("kind", sorted(SEEDS))
@_settings(250)
@given(data=st.data())
def test_mutated_files_fail_cleanly(workdir, kind, data):
    files = {k: v.encode() for k, v in SEEDS[kind].items()}
    which = data.draw(st.sampled_from(sorted(files)), label="file")
    files[which] = mutate(files[which], data.draw(st.lists(_mutation, min_size=1, max_size=6), label="mutations"))
    path = _write_kind(workdir, kind, files)
    check_read(path, f"mutated {kind}", format="contest" if kind == "contest" else None)


_EXTENSIONS = ["graphml", "json", "csv", "gr", "cnode", "tsp", "atsp", "sttsp"]


@pytest.mark.parametrize("ext", _EXTENSIONS)
@_settings(100)
@given(blob=st.binary(max_size=3000))
def test_random_bytes_fail_cleanly(workdir, ext, blob):
    folder = workdir / f"random-{ext}"
    folder.mkdir(exist_ok=True)
    path = folder / f"r.{ext}"
    path.write_bytes(blob)
    if ext == "cnode":
        path.with_suffix(".cedge").write_bytes(blob[::-1])
    check_read(path, f"random .{ext}")


def test_random_bytes_as_a_contest_case_fail_cleanly(workdir):
    @_settings(100)
    @given(topo=st.binary(max_size=2000), demand=st.binary(max_size=200))
    def run(topo: bytes, demand: bytes) -> None:
        case = workdir / "random-contest"
        case.mkdir(exist_ok=True)
        (case / "topo.csv").write_bytes(topo)
        (case / "demand.csv").write_bytes(demand)
        check_read(case, "random contest", format="contest")

    run()


def test_the_guard_catches_a_hang_and_a_memory_hog():
    with pytest.raises(Hang):
        with guarded(0.2, headroom=1 << 30):
            while True:
                pass
    with pytest.raises(MemoryError):
        with guarded(10, headroom=1 << 28):
            bytearray(1 << 30)
    assert os.environ.get(MAX_MEMORY_ENV) != FUZZ_MEMORY  # restored


# --------------------------------------------------------------------------------------
# solve
# --------------------------------------------------------------------------------------

SOLVERS = ["auto", "dp", "bnb", "ilp", "cpsat", "brute", "paper"]
_GHOSTS = ["ghost", 99, -1, None, (1, 2)]  # ids that are not nodes of the graph
_GOOD_WEIGHTS = st.one_of(st.integers(0, 20), st.just(0), st.floats(0, 50, allow_nan=False, allow_infinity=False))
# A string weight ("3") is left out until brute stops tracebacking on it: see
# test_brute_refuses_or_reads_a_string_weight below.
_BAD_WEIGHTS = st.sampled_from([-1, -0.5, math.nan, math.inf, None, 10**400, 1e308, True, "3"])


@st.composite
def solve_inputs(draw: Callable) -> dict[str, Any]:
    kind = draw(st.sampled_from([nx.Graph, nx.DiGraph, nx.MultiGraph, nx.MultiDiGraph]))
    n = draw(st.integers(1, 7))
    G = kind()
    G.add_nodes_from(range(n))
    bad = draw(st.integers(0, 9)) == 0  # one instance in ten has a bad weight somewhere
    for _ in range(draw(st.integers(0, 16))):
        u, v = draw(st.integers(0, n - 1)), draw(st.integers(0, n - 1))
        G.add_edge(u, v, weight=draw(_GOOD_WEIGHTS))
    if bad and G.number_of_edges():
        u, v = next(iter(G.edges()))
        G.add_edge(u, v, weight=draw(_BAD_WEIGHTS))
    ids = st.one_of(st.integers(0, n - 1), st.sampled_from(_GHOSTS)) if draw(st.booleans()) else st.integers(0, n - 1)
    return {
        "G": G,
        "start": draw(ids),
        "end": draw(ids),
        "mandatory": draw(st.lists(ids, max_size=5)),
        "solver": draw(st.sampled_from(SOLVERS)),
        "time_limit": draw(st.sampled_from([None, None, 5.0, 0.0])),
    }


def _valid(case: dict[str, Any]) -> bool:
    """Whether the input is one every solver must answer without an error."""
    G = case["G"]
    known = all(_is_node(G, x) for x in (case["start"], case["end"], *case["mandatory"]))
    weights = all(
        isinstance(w, (int, float)) and not isinstance(w, bool) and 0 <= w <= 1e6  # False for nan, inf
        for *_, w in G.edges(data="weight")
    )
    return known and weights


def _is_node(G: nx.Graph, x: Any) -> bool:
    try:
        return x in G
    except TypeError:
        return False


def oracle(G: nx.Graph, start: Any, end: Any, mandatory: list[Any]) -> float:
    """The optimum by brute force over orders of first visits (``inf``: infeasible),
    on networkx's Floyd-Warshall, independent of mustpass."""
    dist = nx.floyd_warshall(G, weight="weight")
    rest = [m for m in dict.fromkeys(mandatory) if m != start and m != end]
    best = math.inf
    for order in itertools.permutations(rest):
        seq = [start, *order, end]
        best = min(best, sum(dist[a][b] for a, b in zip(seq, seq[1:])))
    return best


def check_solve(case: dict[str, Any], tally: str = "solve") -> None:
    """``solve`` returns a Solution whose walk passes ``verify`` and whose status agrees
    with the oracle, or raises MustpassError (never for a valid input)."""
    CALLS[tally] += 1
    G, s, d, M = case["G"], case["start"], case["end"], case["mandatory"]
    try:
        with guarded(SOLVE_SECONDS, headroom=2 << 30):
            sol = mustpass.solve(G, s, d, M, solver=case["solver"], time_limit=case["time_limit"])
    except MustpassError as exc:
        assert not _valid(case), f"valid input refused: {exc}"
        return
    assert isinstance(sol, mustpass.Solution)
    if sol.status.has_path:
        mustpass.verify(G, s, d, M, sol.path, cost=sol.cost)
    if not _valid(case):
        return
    best = oracle(G, s, d, M)
    if sol.lower_bound is not None:  # a proved bound: never above the optimum
        assert sol.lower_bound <= best + 1e-9 * max(1.0, abs(best)), (sol.lower_bound, best)
    if sol.status is mustpass.Status.OPTIMAL:
        assert math.isclose(sol.cost, best, rel_tol=1e-9, abs_tol=1e-9), (sol.cost, best)
    elif sol.status is mustpass.Status.INFEASIBLE:
        assert best == math.inf
    elif sol.status is mustpass.Status.FEASIBLE:
        assert sol.cost >= best - 1e-9


@_settings(400)
@given(case=solve_inputs())
def test_solve_answers_or_refuses_cleanly(case):
    check_solve(case)


def test_the_oracle_is_right_on_a_known_case():
    G = nx.cycle_graph(5)
    nx.set_edge_attributes(G, 1, "weight")
    assert oracle(G, 0, 2, [4]) == 3  # 0-4 then 4-3-2
    assert oracle(G, 0, 0, []) == 0
    G.add_node(9)
    assert oracle(G, 0, 2, [9]) == math.inf


@pytest.mark.parametrize("kind", [nx.Graph, nx.MultiGraph])
def test_brute_refuses_or_reads_a_string_weight(kind):
    G = kind()
    G.add_edge(0, 1, weight="3")
    G.add_edge(1, 2, weight=2)
    check_solve({"G": G, "start": 0, "end": 2, "mandatory": [1], "solver": "brute", "time_limit": None})
