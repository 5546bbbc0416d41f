"""The pipeline's first stage: instances generated (paper, section 5.2) into a dataset directory.

The instance generator and the directory it writes go together: the directory's
format is the generator's output, which every later stage reads.

A *dataset directory* is what the data pipeline passes from one stage to the next::

    DIR/
      manifest.json      format, graph id and hash, generator parameters, counts
      graph.json         the graph as node-link JSON (labelling reads only this)
      instances.jsonl    one instance a line: id, start, end, mandatory, cardinality
      labels/            shard-*.jsonl written by :func:`mustpass.data.label_directory`
      table1.md/.csv     the paper's Table 1 for this directory

The graph travels inside the directory, so labelling and dataset building never
depend on where the graph came from (a scenario name, a file that has since moved).
:func:`load_directory` checks everything a later stage relies on and rejects a
malformed or foreign directory with a :class:`DatasetError` that says what is wrong.

Example
-------
>>> import networkx as nx
>>> from mustpass.data import generate_instances
>>> G = nx.path_graph(["a", "b", "c", "d"])
>>> nx.set_edge_attributes(G, 1, "weight")
>>> recs = generate_instances(G, decimation=0.5, cardinalities=(0, 1))
>>> sorted({(r.start, r.end) for r in recs})
[('a', 'c'), ('a', 'd'), ('b', 'd'), ('c', 'a'), ('d', 'a'), ('d', 'b')]
>>> [len(r.mandatory) for r in recs[:2]]
[0, 1]
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import os
import time
from collections import Counter
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import Any, Callable, Hashable, Iterable, Iterator, Sequence

import networkx as nx
import numpy as np
from scipy.sparse.csgraph import dijkstra

from mustpass._files import package_version, write_atomic
from mustpass._json import read_json
from mustpass.errors import DatasetError, GraphFormatError
from mustpass.graph import graph_hash as _graph_hash
from mustpass.info import instance_count

__all__ = [
    "DatasetError",
    "InstanceRecord",
    "DatasetDirectory",
    "generate_instances",
    "sample_instances",
    "generate_directory",
    "load_directory",
    "kept_pairs",
    "instance_id",
    "graph_hash",
    "instance_count",
    "DEFAULT_CARDINALITIES",
    "FORMAT",
    "FORMAT_VERSION",
]

#: Manifest ``format`` and ``format_version`` of the directories this module writes.
FORMAT = "mustpass.data/instances"
FORMAT_VERSION = 1
#: The paper's Table 1 columns.
DEFAULT_CARDINALITIES = (0, 1, 2, 4, 6, 8, 10)
_SAMPLER = "balanced-least-used/v1"
_UNIFORM = "uniform-distinct/v1"
# Past this many subsets a duplicate draw is retried at random instead of enumerated.
_ENUMERATE_LIMIT = 200_000
# The uniform sampler stops after this many consecutive draws that give nothing new.
_MISS_LIMIT = 5000


@dataclass(frozen=True)
class InstanceRecord:
    """One generated instance ``(s, d, M)``; node ids are strings.

    Attributes
    ----------
    id:
        Stable id: the first 16 hex digits of SHA-256 over the graph hash, ``s``,
        ``d`` and the *sorted* mandatory ids (:func:`instance_id`), so the same
        instance on the same graph has the same id in every run and directory.
    start, end:
        ``s`` and ``d`` (``s != d``).
    mandatory:
        ``M``, a subset of ``V \\ {s, d}``, in graph node order.
    cardinality:
        ``len(mandatory)``.
    """

    id: str
    start: str
    end: str
    mandatory: tuple[str, ...]
    cardinality: int

    def to_dict(self) -> dict[str, Any]:
        """The JSON object of one ``instances.jsonl`` line."""
        return {"id": self.id, "start": self.start, "end": self.end,
                "mandatory": list(self.mandatory), "cardinality": self.cardinality}


# --------------------------------------------------------------------------------------
# graph identity
# --------------------------------------------------------------------------------------


def graph_hash(G: nx.Graph) -> str:
    """The graph's content hash, :func:`mustpass.graph.graph_hash` (structure and
    weights; not names, coordinates or node order)."""
    return _graph_hash(G)


def instance_id(graph_digest: str, start: str, end: str, mandatory: Iterable[str]) -> str:
    """Stable id of ``(s, d, M)`` on the graph whose hash is ``graph_digest``."""
    text = "\x1f".join([graph_digest, start, end, "\x1e".join(sorted(mandatory))])
    return hashlib.sha256(text.encode()).hexdigest()[:16]


# --------------------------------------------------------------------------------------
# generator
# --------------------------------------------------------------------------------------


def check_cardinalities(G: nx.Graph, cardinalities: Sequence[int], *, every: bool = True) -> None:
    """:class:`DatasetError` when mandatory-set sizes cannot be drawn on ``G`` (a set of
    ``c`` mandatory nodes besides ``s`` and ``d`` needs ``c <= n - 2``): when any of
    them cannot (``every=True``, the sizes a user asked for), or when none can
    (``every=False``: the paper's default sizes on a small graph keep those that fit).
    """
    n = G.number_of_nodes()
    most = max(n - 2, 0)
    too_big = [c for c in cardinalities if c > most]
    if too_big and (every or len(too_big) == len(cardinalities)):
        raise DatasetError(f"cardinality {too_big[0]} needs {too_big[0]} mandatory nodes besides start and end, "
                           f"but the graph has {n} nodes (at most {most})")


def _check_params(decimation: float, cardinalities: Sequence[int], per_pair: int) -> tuple[int, ...]:
    try:
        dec = float(decimation)
    except (TypeError, ValueError):
        raise DatasetError(f"decimation must be a number in [0, 1), got {decimation!r}") from None
    if not 0.0 <= dec < 1.0:
        raise DatasetError(f"decimation must be in [0, 1), got {decimation!r}")
    cards = tuple(cardinalities)
    if not cards:
        raise DatasetError("cardinalities must name at least one mandatory-set size")
    for c in cards:
        if isinstance(c, bool) or not isinstance(c, (int, np.integer)) or c < 0:
            raise DatasetError(f"cardinalities must be integers >= 0, got {c!r}")
    if len(set(cards)) != len(cards):
        raise DatasetError(f"cardinalities repeat a value: {list(cards)}")
    if isinstance(per_pair, bool) or not isinstance(per_pair, (int, np.integer)) or per_pair < 1:
        raise DatasetError(f"per_pair must be an integer >= 1, got {per_pair!r}")
    return tuple(int(c) for c in cards)


def _distances(G: nx.Graph) -> tuple[list[Hashable], np.ndarray]:
    from mustpass.graph import compile_graph

    cg = compile_graph(G)
    return list(cg.nodes), dijkstra(cg.csr, directed=True)


def kept_pairs(G: nx.Graph, decimation: float = 0.9) -> list[tuple[Hashable, Hashable, float]]:
    """The ordered pairs ``(s, d, dist)`` that survive decimation, longest first.

    Every ordered pair ``s != d`` with a finite shortest-path *cost* (edge weights,
    not hops) is a candidate; unreachable pairs are dropped first. Of the ``P``
    candidates, ``ceil((1 - decimation) * P)`` are kept, computed in exact rational
    arithmetic on the decimal value of ``decimation`` (``0.9`` of 210 pairs keeps
    exactly 21, not 22 from float round-off), so at least one pair survives whenever
    ``decimation < 1``. Pairs are ranked by decreasing distance; ties are broken by
    the graph's node order (``s`` first, then ``d``), so the cut is deterministic,
    keeps exactly that many pairs, and does not depend on the seed.
    """
    _check_params(decimation, (0,), 1)
    nodes, D = _distances(G)
    n = len(nodes)
    cand = [(i, j) for i in range(n) for j in range(n) if i != j and math.isfinite(D[i, j])]
    keep = math.ceil((1 - Fraction(str(float(decimation)))) * len(cand))
    cand.sort(key=lambda p: (-D[p], p[0], p[1]))
    return [(nodes[i], nodes[j], float(D[i, j])) for i, j in cand[:keep]]


def _pick(rng: np.random.Generator, cands: np.ndarray, c: int, counts: np.ndarray,
          used: set[frozenset[int]]) -> tuple[int, ...]:
    """``c`` candidates, least used first (random among equals), not yet drawn for this pair."""
    for attempt in range(64):
        # counts are integers: noise below 1 only orders equals; larger noise on
        # retries loosens the preference until an unused subset comes out
        keys = counts[cands] + rng.random(cands.size) * (1 + attempt)
        pick = tuple(sorted(int(v) for v in cands[np.argsort(keys, kind="stable")[:c]]))
        if frozenset(pick) not in used:
            return pick
    if math.comb(cands.size, c) <= _ENUMERATE_LIMIT:
        free = [s for s in itertools.combinations(cands.tolist(), c) if frozenset(s) not in used]
        load = np.array([counts[list(s)].sum() for s in free], dtype=float)
        best = np.flatnonzero(load == load.min())
        return tuple(sorted(free[int(rng.choice(best))]))
    while True:  # huge space, few used: a uniform draw is almost surely new
        pick = tuple(sorted(int(v) for v in rng.choice(cands, size=c, replace=False)))
        if frozenset(pick) not in used:
            return pick


def _uniform_draws(pairs: Sequence[tuple[int, int]], cardinalities: Sequence[int],
                   candidates: Callable[[int, int], np.ndarray], rng: np.random.Generator,
                   other_pairs: Sequence[tuple[int, int]] = (), other_share: float = 0.0,
                   ) -> Iterator[tuple[int, int, tuple[int, ...]]]:
    """Endless stream of distinct ``(s, d, M)`` by index: pair, then size, then set, uniformly.

    A pair is drawn uniformly from ``pairs`` (from ``other_pairs`` with probability
    ``other_share``), ``|M|`` uniformly from ``cardinalities``, ``M`` uniformly among
    the ``|M|``-subsets of ``candidates(s, d)`` (returned increasing). A draw made
    before, or a size above what the pair offers, is drawn again; the stream ends
    after ``_MISS_LIMIT`` consecutive draws that give nothing new (the space is
    exhausted, or nearly).
    """
    cache: dict[tuple[int, int], np.ndarray] = {}
    drawn: set[tuple[int, int, tuple[int, ...]]] = set()
    misses = 0
    while misses < _MISS_LIMIT:
        src = other_pairs if other_share > 0 and rng.random() < other_share else pairs
        s, d = src[int(rng.integers(len(src)))]
        k = int(cardinalities[int(rng.integers(len(cardinalities)))])
        c = cache.get((s, d))
        if c is None:
            c = cache[(s, d)] = candidates(s, d)
        if k > c.size:
            misses += 1
            continue
        M = tuple(sorted(int(v) for v in rng.choice(c, size=k, replace=False)))
        if (s, d, M) in drawn:
            misses += 1
            continue
        misses = 0
        drawn.add((s, d, M))
        yield s, d, M


def _walk_candidates(D: np.ndarray) -> Callable[[int, int], np.ndarray]:
    """``V_sd`` from the all-pairs distances: nodes on some ``s -> d`` walk, not ``s`` or ``d``."""
    def cands(i: int, j: int) -> np.ndarray:
        ok = np.isfinite(D[i]) & np.isfinite(D[:, j])
        ok[[i, j]] = False
        return np.flatnonzero(ok)

    return cands


def sample_instances(
    G: nx.Graph,
    count: int,
    *,
    decimation: float = 0.9,
    cardinalities: Sequence[int] = tuple(range(1, 11)),
    all_pairs_share: float = 0.0,
    seed: int = 0,
) -> list[InstanceRecord]:
    """``count`` distinct instances drawn uniformly, for datasets of any size.

    Each draw takes a pair uniformly among the pairs kept by ``decimation``
    (:func:`kept_pairs`; with probability ``all_pairs_share`` among *all* reachable
    pairs instead), ``|M|`` uniformly among ``cardinalities`` and ``M`` uniformly
    among the ``|M|``-subsets of ``V_sd`` (see :func:`generate_instances`). Repeats
    are drawn again, so a size with few subsets (``|M| = 1``: ``|V_sd|`` of them) runs
    out and the others fill the count; fewer than ``count`` come back only when the
    space is exhausted. Unlike :func:`generate_instances` nothing is balanced: the
    draws are independent, as the fresh instances of evaluation
    (:func:`mustpass.data.oracle.fresh_instances`, the same stream for the same seed).
    """
    recs, _ = _sample(G, count, decimation, cardinalities, all_pairs_share, seed)
    return recs


def _index_pairs(G: nx.Graph, decimation: float, index: dict[Hashable, int]) -> list[tuple[int, int]]:
    return [(index[s], index[d]) for s, d, _ in kept_pairs(G, decimation)]


def _sample(G: nx.Graph, count: int, decimation: float, cardinalities: Sequence[int], all_pairs_share: float,
            seed: int) -> tuple[list[InstanceRecord], dict[str, Any]]:
    cards = _check_params(decimation, cardinalities, 1)
    if isinstance(count, bool) or not isinstance(count, (int, np.integer)) or count < 1:
        raise DatasetError(f"count must be an integer >= 1, got {count!r}")
    share = float(all_pairs_share)
    if not 0.0 <= share <= 1.0:
        raise DatasetError(f"all_pairs_share must be in [0, 1], got {all_pairs_share!r}")
    if G.number_of_nodes() < 2:
        raise DatasetError("the graph needs at least two nodes to have a pair (s, d)")
    nodes, D = _distances(G)
    index = {v: i for i, v in enumerate(nodes)}
    pairs = _index_pairs(G, decimation, index)
    every = _index_pairs(G, 0.0, index) if share > 0 else []
    if not pairs:
        raise DatasetError("the graph has no reachable pair (s, d)")
    digest = graph_hash(G)
    names = [str(v) for v in nodes]
    draws = _uniform_draws(pairs, cards, _walk_candidates(D), np.random.default_rng(seed), every, share)
    recs = []
    for i, j, pick in itertools.islice(draws, int(count)):
        M = tuple(names[v] for v in pick)
        recs.append(InstanceRecord(instance_id(digest, names[i], names[j], M), names[i], names[j], M, len(M)))
    kept = set(pairs)
    per_card = Counter(r.cardinality for r in recs)
    stats = {
        "graph_hash": digest,
        "pairs": _pair_stats(D, pairs, nodes),
        "counts": {str(c): per_card.get(c, 0) for c in cards},
        "instances_from_kept_pairs": sum((index[r.start], index[r.end]) in kept for r in recs),
        "pairs_short_of_per_pair": {},
        "pairs_without_cardinality": {},
    }
    return recs, stats


def _pair_stats(D: np.ndarray, pairs: Sequence[tuple[int, int]], nodes: Sequence[Hashable]) -> dict[str, Any]:
    n = len(nodes)
    return {
        "ordered": n * (n - 1),
        "reachable": sum(1 for a in range(n) for b in range(n) if a != b and math.isfinite(D[a, b])),
        "kept": len(pairs),
        "shortest_kept_distance": float(D[pairs[-1]]) if pairs else None,
        "longest_distance": float(D[pairs[0]]) if pairs else None,
    }


def generate_instances(
    G: nx.Graph,
    *,
    decimation: float = 0.9,
    cardinalities: Sequence[int] = DEFAULT_CARDINALITIES,
    per_pair: int = 1,
    seed: int = 0,
) -> list[InstanceRecord]:
    """Sample instances ``(s, d, M)`` of ``G`` as the paper's generator does (section 5.2).

    Parameters
    ----------
    G:
        A networkx graph with non-negative ``weight`` attributes (directed or not).
    decimation:
        Share of ordered pairs ``(s, d)`` dropped; the ``1 - decimation`` share with
        the *longest* shortest paths is kept (rounding and ties: :func:`kept_pairs`).
    cardinalities:
        Sizes ``|M|`` to generate for every kept pair (the paper's Table 1 columns).
    per_pair:
        Mandatory sets drawn per kept pair and cardinality.
    seed:
        The only source of randomness: the same seed gives the same list.

    Returns
    -------
    list[InstanceRecord]
        Pair by pair (longest first), then by cardinality in the order given. No two
        records are the same instance.

    Notes
    -----
    *Sampling.* The instance space of a kept pair at cardinality ``c`` is every
    ``c``-subset of its candidates ``V_sd``: the nodes other than ``s`` and ``d``
    that lie on some ``s -> d`` walk (reachable from ``s`` and reaching ``d``; all of
    ``V \\ {s, d}`` on a connected graph, so every instance is solvable). To cover
    that space as evenly as possible the draw is stratified by pair and cardinality
    and balanced across pairs: for each cardinality the generator keeps how often
    each node has been made mandatory so far, and each draw takes the ``c``
    candidates used least so far, ties broken at random (seeded). Node frequencies
    at a cardinality therefore differ by at most about one draw, except for nodes
    that are rarely available (often ``s`` or ``d`` of a kept pair). Within a pair
    the sets are drawn without replacement: a subset already drawn for the pair is
    redrawn with a looser preference for rare nodes, and after 64 tries the unused
    subset of least total use is taken (enumerated), so there are no duplicates.

    *Exhaustion.* When ``per_pair`` reaches the number of distinct subsets
    ``C(|V_sd|, c)`` every subset is emitted once, so fewer than ``per_pair``
    records come out (``c = 0`` always gives exactly one, the empty set). A
    cardinality above ``|V_sd|`` (e.g. above ``n - 2``) gives no record for that
    pair; :func:`generate_directory` counts both cases in the manifest.
    """
    recs, _ = _generate(G, decimation, cardinalities, per_pair, seed)
    return recs


def _generate(G: nx.Graph, decimation: float, cardinalities: Sequence[int], per_pair: int,
              seed: int) -> tuple[list[InstanceRecord], dict[str, Any]]:
    cards = _check_params(decimation, cardinalities, per_pair)
    if G.number_of_nodes() < 2:
        raise DatasetError("the graph needs at least two nodes to have a pair (s, d)")
    nodes, D = _distances(G)
    n = len(nodes)
    index = {v: i for i, v in enumerate(nodes)}
    pairs = kept_pairs(G, decimation)
    candidates = _walk_candidates(D)
    digest = graph_hash(G)
    rng = np.random.default_rng(seed)
    counts = {c: np.zeros(n, dtype=np.int64) for c in cards}
    names = [str(v) for v in nodes]
    recs: list[InstanceRecord] = []
    short: Counter[int] = Counter()  # pairs that got fewer than per_pair sets
    skipped: Counter[int] = Counter()  # pairs with fewer candidates than c
    for s, d, _dist in pairs:
        i, j = index[s], index[d]
        cands = candidates(i, j)
        for c in cards:
            if c > cands.size:
                skipped[c] += 1
                continue
            total = math.comb(cands.size, c)
            sets: list[tuple[int, ...]] = []
            if per_pair >= total:  # the whole stratum, once each
                sets = [tuple(x) for x in itertools.combinations(cands.tolist(), c)]
                short[c] += per_pair > total
                for pick in sets:
                    counts[c][list(pick)] += 1
            else:
                used: set[frozenset[int]] = set()
                for _ in range(per_pair):
                    pick = _pick(rng, cands, c, counts[c], used)
                    used.add(frozenset(pick))
                    sets.append(pick)
                    counts[c][list(pick)] += 1
            for pick in sets:
                M = tuple(names[v] for v in pick)
                recs.append(InstanceRecord(instance_id(digest, names[i], names[j], M),
                                           names[i], names[j], M, c))
    per_card = Counter(r.cardinality for r in recs)
    stats = {
        "graph_hash": digest,
        "pairs": _pair_stats(D, [(index[a], index[b]) for a, b, _ in pairs], nodes),
        "counts": {str(c): per_card.get(c, 0) for c in cards},
        "pairs_short_of_per_pair": {str(c): short[c] for c in cards if short[c]},
        "pairs_without_cardinality": {str(c): skipped[c] for c in cards if skipped[c]},
    }
    return recs, stats


# --------------------------------------------------------------------------------------
# the directory
# --------------------------------------------------------------------------------------


def _string_graph(G: nx.Graph) -> nx.Graph:
    """A copy of ``G`` with string node ids (refusing ids that collide as strings)."""
    mapping = {v: str(v) for v in G.nodes}
    if len(set(mapping.values())) != len(mapping):
        seen: dict[str, Hashable] = {}
        for v, t in mapping.items():
            if t in seen:
                raise DatasetError(f"node ids {seen[t]!r} and {v!r} are both {t!r} as strings")
            seen[t] = v
    return nx.relabel_nodes(G, mapping, copy=True)


def generate_directory(
    G: nx.Graph,
    out: str | os.PathLike[str],
    *,
    graph_id: str | None = None,
    decimation: float = 0.9,
    cardinalities: Sequence[int] = DEFAULT_CARDINALITIES,
    per_pair: int = 1,
    seed: int = 0,
    count: int | None = None,
    all_pairs_share: float = 0.0,
) -> dict[str, Any]:
    """Generate instances of ``G`` into the dataset directory ``out``; returns the manifest.

    Without ``count``, the paper's generator (:func:`generate_instances`: every kept
    pair, every cardinality, ``per_pair`` sets, balanced). With ``count``, that many
    independent uniform draws (:func:`sample_instances`, with ``all_pairs_share``),
    the way to tens of thousands of roots.

    ``G`` is stored as ``out/graph.json`` (node ids as strings) and the instances are
    generated on the graph read back from that file, so ids and hashes are those any
    later stage recomputes. ``out`` may exist but must not already hold a dataset
    (``manifest.json`` or ``instances.jsonl``): labels are never silently orphaned.
    The manifest is written last, so a directory with a manifest is complete.

    Raises
    ------
    DatasetError
        ``out`` already holds a dataset, or a parameter is out of range.
    """
    from mustpass.io import read_graph, write_graph

    check_cardinalities(G, _check_params(decimation, cardinalities, per_pair), every=False)
    if count is not None and (isinstance(count, bool) or not isinstance(count, (int, np.integer)) or count < 1):
        raise DatasetError(f"count must be an integer >= 1, got {count!r}")
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise DatasetError(f"{out} exists and is not a directory")
    for name in ("manifest.json", "instances.jsonl", "labels"):
        if (out / name).exists():
            raise DatasetError(f"{out} already holds a dataset ({name}); choose a new directory")
    out.mkdir(parents=True, exist_ok=True)
    H = _string_graph(G)
    gid = graph_id or str(G.graph.get("name") or "graph")
    H.graph["name"] = gid
    for key in ("format", "dropped_self_loops", "merged_duplicates"):  # reader bookkeeping
        H.graph.pop(key, None)
    gpath = out / "graph.json"
    write_graph(H, gpath, "json")
    G2 = read_graph(gpath, "json")
    if count is None:
        recs, stats = _generate(G2, decimation, cardinalities, per_pair, seed)
        sampling = {"per_pair": int(per_pair), "sampler": _SAMPLER}
    else:
        recs, stats = _sample(G2, count, decimation, cardinalities, all_pairs_share, seed)
        sampling = {"count": int(count), "all_pairs_share": float(all_pairs_share), "sampler": _UNIFORM,
                    "instances_from_kept_pairs": stats["instances_from_kept_pairs"]}
    lines = "".join(json.dumps(r.to_dict(), separators=(",", ":")) + "\n" for r in recs)
    write_atomic(out / "instances.jsonl", lines)
    n = G2.number_of_nodes()
    manifest: dict[str, Any] = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "mustpass_version": package_version(),
        "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "graph_id": gid,
        "graph_hash": stats["graph_hash"],
        "graph_file": "graph.json",
        "graph": {"nodes": n, "edges": G2.number_of_edges(), "directed": G2.is_directed()},
        "instance_count_C_n": instance_count(n),
        "generator": {
            "decimation": float(decimation),
            "cardinalities": [int(c) for c in cardinalities],
            **sampling,
            "seed": int(seed),
            "distance": "weighted shortest-path cost",
        },
        "pairs": stats["pairs"],
        "instances": len(recs),
        "counts": stats["counts"],
        "pairs_short_of_per_pair": stats["pairs_short_of_per_pair"],
        "pairs_without_cardinality": stats["pairs_without_cardinality"],
        "instances_file": "instances.jsonl",
    }
    write_atomic(out / "manifest.json", json.dumps(manifest, indent=1) + "\n")
    return manifest


@dataclass(frozen=True, eq=False)
class DatasetDirectory:
    """A checked dataset directory (see :func:`load_directory`).

    Attributes
    ----------
    path:
        The directory.
    manifest:
        ``manifest.json`` as read.
    graph:
        The graph read from ``graph.json`` (string node ids).
    instances:
        The instances in file order.
    """

    path: Path
    manifest: dict[str, Any]
    graph: nx.Graph
    instances: tuple[InstanceRecord, ...]

    @property
    def graph_hash(self) -> str:
        """The manifest's (verified) graph hash."""
        return str(self.manifest["graph_hash"])

    @property
    def labels_dir(self) -> Path:
        """Where the label shards live."""
        return self.path / "labels"

    def by_id(self) -> dict[str, InstanceRecord]:
        """Instances keyed by id."""
        return {r.id: r for r in self.instances}


def _parse_instance(line: str, where: str, nodes: set[str], digest: str) -> InstanceRecord:
    try:
        obj = json.loads(line)
    except json.JSONDecodeError as exc:
        raise DatasetError(f"{where}: corrupt line, not JSON ({exc.msg})") from None
    if not isinstance(obj, dict):
        raise DatasetError(f"{where}: corrupt line, not a JSON object")
    missing = [k for k in ("id", "start", "end", "mandatory", "cardinality") if k not in obj]
    if missing:
        raise DatasetError(f"{where}: corrupt line, missing {', '.join(missing)}")
    s, d, M, c = obj["start"], obj["end"], obj["mandatory"], obj["cardinality"]
    if not (isinstance(s, str) and isinstance(d, str) and isinstance(M, list)
            and all(isinstance(m, str) for m in M) and isinstance(c, int) and c == len(M)):
        raise DatasetError(f"{where}: corrupt line, bad field types or cardinality")
    unknown = [v for v in (s, d, *M) if v not in nodes]
    if unknown:
        raise DatasetError(f"{where}: node {unknown[0]!r} is not in graph.json")
    if obj["id"] != instance_id(digest, s, d, M):
        raise DatasetError(f"{where}: id {obj['id']!r} does not match the instance it names")
    return InstanceRecord(obj["id"], s, d, tuple(M), c)


def load_directory(path: str | os.PathLike[str]) -> DatasetDirectory:
    """Read and check a dataset directory written by :func:`generate_directory`.

    Checks: the directory and ``manifest.json`` exist and parse; the manifest is of
    this format and version; ``graph.json`` reads and its hash equals the manifest's;
    every ``instances.jsonl`` line parses, names nodes of the graph and carries the id
    its content hashes to; ids are unique; the count matches the manifest.

    Raises
    ------
    DatasetError
        Naming the file (and line) and what is wrong.
    """
    from mustpass.io import read_graph

    p = Path(path)
    if not p.is_dir():
        raise DatasetError(f"{p} is not a directory")
    mpath = p / "manifest.json"
    if not mpath.is_file():
        raise DatasetError(f"{p} is not a mustpass dataset directory: no manifest.json")
    manifest = read_json(mpath, DatasetError)
    if not isinstance(manifest, dict) or manifest.get("format") != FORMAT:
        got = manifest.get("format") if isinstance(manifest, dict) else None
        raise DatasetError(f"{mpath}: format {got!r} is not {FORMAT!r}; not a directory of this pipeline")
    if manifest.get("format_version") != FORMAT_VERSION:
        raise DatasetError(f"{mpath}: format_version {manifest.get('format_version')!r} is not "
                           f"{FORMAT_VERSION} (written by mustpass {manifest.get('mustpass_version')!r})")
    for key in ("graph_hash", "graph_file", "instances_file", "instances"):
        if key not in manifest:
            raise DatasetError(f"{mpath}: no {key!r}")
    gpath = p / str(manifest["graph_file"])
    if not gpath.is_file():
        raise DatasetError(f"{p}: graph file {manifest['graph_file']!r} is missing")
    try:
        G = read_graph(gpath, "json")
    except GraphFormatError as exc:
        raise DatasetError(f"{gpath}: {exc}") from None
    digest = graph_hash(G)
    if digest != manifest["graph_hash"]:
        raise DatasetError(f"{gpath}: graph hash {digest[:12]}... does not match the manifest's "
                           f"{str(manifest['graph_hash'])[:12]}... (graph.json was changed or replaced)")
    ipath = p / str(manifest["instances_file"])
    if not ipath.is_file():
        raise DatasetError(f"{p}: instances file {manifest['instances_file']!r} is missing")
    nodes = set(G.nodes)
    recs: list[InstanceRecord] = []
    seen: set[str] = set()
    with open(ipath, encoding="utf-8") as f:
        for lineno, line in enumerate(f, 1):
            if not line.strip():
                continue
            rec = _parse_instance(line, f"{ipath}:{lineno}", nodes, digest)
            if rec.id in seen:
                raise DatasetError(f"{ipath}:{lineno}: duplicate instance id {rec.id}")
            seen.add(rec.id)
            recs.append(rec)
    if len(recs) != manifest["instances"]:
        raise DatasetError(f"{ipath}: {len(recs)} instances, the manifest says {manifest['instances']}")
    return DatasetDirectory(p, manifest, G, tuple(recs))
