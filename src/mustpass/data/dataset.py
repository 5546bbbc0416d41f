"""Training samples from solved instances (paper, Lemma 1 and section 5.3).

Lemma 1: if ``p = [s, v1, ..., vq, d]`` is an optimal walk for ``(s, d, M)``, every
suffix ``p[i:]`` is an optimal walk for ``(p[i], d, M \\ {p[0], ..., p[i]})`` (a
cheaper walk for the suffix instance, spliced after ``p[:i+1]``, would beat ``p``).
So one optimally solved *root* gives one sample ``(instance, target = p[i+1])`` per
position ``i = 0 .. len(p) - 2`` of its walk: the root itself at depth 0, then one
child per step, until the remaining walk is just ``[d]``.

Every sample also carries ``optimal``, the set of *all* optimal next nodes, computed
exactly by :mod:`mustpass.data.oracle` (ties between optimal walks are common, and a
single label would punish a correct prediction).

Storage: Parquet through pyarrow. The samples are a flat table with one list
column, which Parquet stores natively (``list<string>``) and typed, compressed
and column-wise, so a trainer reads ``start, end, mandatory, target`` without
parsing text and filters ``split`` cheaply; the file carries its schema and the
dataset card (schema metadata ``mustpass.card``), and every data-frame and
deep-learning stack reads it. The card is also written beside it as JSON for people.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Iterable, Sequence

import networkx as nx
import numpy as np

from mustpass._files import package_version, write_atomic
from mustpass._json import read_json
from mustpass.data.generate import (
    DatasetDirectory,
    DatasetError,
    InstanceRecord,
    load_directory,
)
from mustpass.data.label import read_labels

if TYPE_CHECKING:
    from mustpass.data.oracle import Oracle, OracleSample

__all__ = [
    "Sample",
    "Holdout",
    "DEFAULT_HOLDOUT",
    "lemma_split",
    "build_dataset",
    "exact_dataset",
    "read_dataset",
    "read_card",
    "card_path",
    "dataset_keys",
    "fresh_test_set",
    "COLUMNS",
    "SPLITS",
    "ORACLE_SOLVER",
]

#: Parquet columns, in order. ``optimal`` (every optimal next node) is new in card
#: format 2; :func:`read_dataset` gives older files ``optimal = [target]``.
COLUMNS = ("start", "end", "mandatory", "target", "optimal", "root_id", "depth", "solver", "split")
#: Values of ``split``; older files have only ``train`` and ``test``.
SPLITS = ("train", "val", "test")
#: The solver recorded for walks of the oracle (``walks="oracle"``).
ORACLE_SOLVER = "oracle-dp"
CARD_FORMAT = "mustpass.data/dataset-card"
CARD_VERSION = 2


@dataclass(frozen=True)
class Sample:
    """One training sample: the instance ``(start, end, mandatory)`` and the next node.

    ``root_id``, ``depth`` and ``solver`` say where it came from: the generated
    instance, the position in its optimal walk (0: the root itself), and the solver
    that proved the walk optimal.
    """

    start: str
    end: str
    mandatory: tuple[str, ...]
    target: str
    root_id: str = ""
    depth: int = 0
    solver: str = ""

    @property
    def key(self) -> tuple[str, str, frozenset[str]]:
        """The instance, ignoring the order of ``mandatory``."""
        return self.start, self.end, frozenset(self.mandatory)


def lemma_split(path: Sequence[str], mandatory: Sequence[str], *, root_id: str = "",
                solver: str = "") -> list[Sample]:
    """Samples of one optimal walk ``path`` for ``(path[0], path[-1], mandatory)`` by Lemma 1.

    Sample ``i`` (``0 <= i <= len(path) - 2``) has start ``path[i]``, end
    ``path[-1]``, mandatory the nodes of ``mandatory`` not among ``path[0..i]``
    (the start and everything visited before it) in their given order, and target
    ``path[i + 1]``. A walk of one node gives no sample.

    >>> [(x.start, x.mandatory, x.target) for x in lemma_split(["s", "a", "b", "d"], ["b"])]
    [('s', ('b',), 'a'), ('a', ('b',), 'b'), ('b', (), 'd')]
    """
    p = [str(v) for v in path]
    M = [str(m) for m in mandatory]
    end = p[-1] if p else ""
    seen: set[str] = set()
    out = []
    for i in range(len(p) - 1):
        seen.add(p[i])
        out.append(Sample(p[i], end, tuple(m for m in M if m not in seen), p[i + 1], root_id, i, solver))
    return out


def card_path(out: str | os.PathLike[str]) -> Path:
    """The card beside a dataset file: ``data.parquet`` -> ``data.card.json``."""
    return Path(out).with_suffix(".card.json")


def _split_roots(sizes: list[int], target: int) -> set[int]:
    """Indices of groups whose sizes add up as close to ``target`` as possible.

    Subset sum over the (already shuffled) group sizes with Python ints as bitsets;
    the backward pass prefers leaving a group out when the sum is reachable without it.
    Past 2^28 table bits (hundreds of thousands of samples) a greedy pass in the
    shuffled order is used instead: take a group when it still fits.
    """
    if len(sizes) * (sum(sizes) + 1) > 1 << 28:
        chosen, total = set(), 0
        for j, s in enumerate(sizes):
            if total + s <= target:
                chosen.add(j)
                total += s
        return chosen
    prefix = [1]
    for s in sizes:
        prefix.append(prefix[-1] | (prefix[-1] << s))
    reach = prefix[-1]
    best = min((t for t in range(reach.bit_length()) if reach >> t & 1), key=lambda t: (abs(t - target), t))
    chosen: set[int] = set()
    rest = best
    for j in range(len(sizes), 0, -1):
        if prefix[j - 1] >> rest & 1:
            continue
        chosen.add(j - 1)
        rest -= sizes[j - 1]
    assert rest == 0
    return chosen


@dataclass(frozen=True)
class Holdout:
    """Fresh instances kept out of a dataset, to be drawn again for testing.

    The first ``n`` instances of :func:`mustpass.data.oracle.fresh_instances` with
    these settings: :func:`build_dataset` drops every sample (root or Lemma 1 child)
    equal to one of them, so ``fresh_instances(G, n, pairs, k_range, seed,
    exclude=dataset_keys(dataset))`` gives back exactly these instances, none of them
    in the dataset, in every size of instance space (on a small graph the few
    instances with ``|M| = 1`` would otherwise all be training samples).
    """

    pairs: str = "longest"
    n: int = 2000
    k_range: tuple[int, int] = (1, 10)
    seed: int = 1000

    def to_dict(self) -> dict[str, Any]:
        """As recorded in the card."""
        return {"pairs": self.pairs, "n": int(self.n), "k_range": [int(k) for k in self.k_range],
                "seed": int(self.seed)}


#: The holdouts of the exact datasets: 2,000 fresh instances on the paper's pairs, 2,000 on all pairs.
DEFAULT_HOLDOUT = (Holdout("longest", 2000, (1, 10), 1000), Holdout("all", 2000, (1, 10), 1001))


def _shares(split: str, val_share: float | None, test_share: float | None) -> tuple[float, float]:
    """``(val, test)`` shares of samples; defaults 0.15 / 0.15 by root, 0 / 0.2 for the paper's split."""
    if split not in ("root", "paper"):
        raise DatasetError(f"split must be 'root' or 'paper', got {split!r}")
    default = (0.15, 0.15) if split == "root" else (0.0, 0.2)
    out = []
    for name, value, dflt in (("val_share", val_share, default[0]), ("test_share", test_share, default[1])):
        try:
            x = dflt if value is None else float(value)
        except (TypeError, ValueError):
            raise DatasetError(f"{name} must be a number in [0, 1], got {value!r}") from None
        if not 0.0 <= x <= 1.0:
            raise DatasetError(f"{name} must be in [0, 1], got {value!r}")
        out.append(x)
    if out[0] + out[1] > 1.0:
        raise DatasetError(f"val_share + test_share must be at most 1, got {out[0]} + {out[1]}")
    return out[0], out[1]


def _roots(dd: DatasetDirectory, walks: str) -> tuple[list[tuple[InstanceRecord, list[str] | None, str]], dict]:
    """The roots with their walks (``None``: the oracle walks) and solvers, and the labelling card entry."""
    if walks == "oracle":
        roots = [(r, None, ORACLE_SOLVER) for r in dd.instances]
        return roots, {"requested_solver": ORACLE_SOLVER, "solvers_reported": [ORACLE_SOLVER], "time_limit": None,
                       "solver_options": {}, "instances": len(dd.instances), "labelled": len(roots),
                       "optimal": len(roots), "duplicate_labels_ignored": 0}
    if walks != "labels":
        raise DatasetError(f"walks must be 'labels' or 'oracle', got {walks!r}")
    labels = read_labels(dd)
    roots = []
    for r in dd.instances:
        lab = labels.by_id.get(r.id)
        if lab is None or lab["status"] != "optimal":
            continue
        path = lab["path"]
        if not path or path[0] != r.start or path[-1] != r.end:
            raise DatasetError(f"label of {r.id}: path does not run from {r.start!r} to {r.end!r}")
        roots.append((r, path, str(lab["solver"])))
    if not roots:
        raise DatasetError(f"{dd.path} has no optimally solved instance "
                           f"({len(labels.by_id)} of {len(dd.instances)} labelled); run `mustpass label` first "
                           "or build with walks='oracle'")
    recs = list(labels.by_id.values())
    first = recs[0] if recs else {}
    return roots, {"requested_solver": first.get("requested_solver"),
                   "solvers_reported": sorted({str(x["solver"]) for x in recs}),
                   "time_limit": first.get("time_limit"), "solver_options": first.get("solver_options"),
                   "instances": len(dd.instances), "labelled": len(recs), "optimal": len(roots),
                   "duplicate_labels_ignored": len(labels.duplicates)}


def _bits(nodes: Iterable[int]) -> int:
    m = 0
    for v in nodes:
        m |= 1 << v
    return m


class _Columns:
    """Samples by graph index, column-wise, with the dedup and holdout rules applied."""

    def __init__(self, held: set[tuple[int, int, int]]) -> None:
        self.held = held
        self.first: dict[tuple[int, int, int], int] = {}  # key -> target of the kept sample
        self.start: list[int] = []
        self.end: list[int] = []
        self.target: list[int] = []
        self.depth: list[int] = []
        self.root: list[int] = []
        self.mandatory: list[list[int]] = []
        self.optimal: list[np.ndarray] = []
        self.raw = self.duplicates = self.conflicts = self.held_out = 0
        self.conflict_keys: set[tuple[int, int, int]] = set()
        self._key: tuple[int, int, int] = (-1, -1, 0)
        self._remaining: list[int] = []

    def wants(self, u: int, d: int, remaining: list[int]) -> bool:
        """Whether the sample at ``u`` would be kept (not held out, not seen); remembers its key."""
        self._key = key = (u, d, _bits(remaining))
        self._remaining = remaining
        return key not in self.first and key not in self.held

    def add(self, root: int, depth: int, target: int, optimal: np.ndarray | None) -> None:
        """Count the sample :meth:`wants` was last asked about; keep it when it is new."""
        self.raw += 1
        key = self._key
        if key in self.held:
            self.held_out += 1
            return
        first = self.first.get(key)
        if first is not None:
            if first == target:
                self.duplicates += 1
            else:
                self.conflicts += 1
                self.conflict_keys.add(key)
            return
        assert optimal is not None
        u, d, _ = key
        self.first[key] = target
        self.start.append(u)
        self.end.append(d)
        self.target.append(target)
        self.depth.append(depth)
        self.root.append(root)
        self.mandatory.append(self._remaining)
        self.optimal.append(optimal)

    def __len__(self) -> int:
        return len(self.start)


def _collect(oracle: Oracle, roots: Sequence[tuple[InstanceRecord, list[str] | None, str]],
             held: set[tuple[int, int, int]]) -> _Columns:
    """Every Lemma 1 sample of every root with its optimal set, one DP per root."""
    cols = _Columns(held)
    ix = oracle.name_index
    for r, (rec, path, _) in enumerate(roots):
        s, d = ix[rec.start], ix[rec.end]
        M = [ix[m] for m in rec.mandatory]
        walk = None if path is None else [ix[v] for v in path]
        try:
            for depth, (_, _, t, opt, _) in enumerate(oracle.walk(s, d, M, walk,
                                                                   need=lambda u, rem: cols.wants(u, d, rem))):
                cols.add(r, depth, t, opt)
        except DatasetError as exc:
            raise DatasetError(f"root {rec.id}: {exc}") from None
    return cols


def _holdout_keys(oracle: Oracle, holdout: Sequence[Holdout]) -> set[tuple[int, int, int]]:
    import itertools

    from mustpass.data.oracle import draw_instances

    keys: set[tuple[int, int, int]] = set()
    for h in holdout:
        for s, d, M in itertools.islice(draw_instances(oracle, pairs=h.pairs, k_range=h.k_range, seed=h.seed), h.n):
            keys.add((s, d, _bits(M)))
    return keys


def _sides(cols: _Columns, n_roots: int, split: str, val: float, test: float,
           rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Side of every sample (0 train, 1 val, 2 test) and the row order of the file."""
    N = len(cols)
    n_test = int(math.floor(test * N + 0.5))
    n_val = min(int(math.floor(val * N + 0.5)), N - n_test)
    side = np.zeros(N, dtype=np.int8)
    if split == "paper":
        order = rng.permutation(N)
        side[order[N - n_test:]] = 2
        side[order[N - n_test - n_val:N - n_test]] = 1
        return side, order
    root = np.asarray(cols.root, dtype=np.int64)
    sizes = np.bincount(root, minlength=n_roots)
    ids = rng.permutation(n_roots)
    ids = ids[sizes[ids] > 0]
    test_pos = _split_roots(sizes[ids].tolist(), n_test)
    rest = [j for j in range(ids.size) if j not in test_pos]
    val_pos = _split_roots([int(sizes[ids[j]]) for j in rest], n_val)
    code = np.zeros(n_roots, dtype=np.int8)
    code[ids[sorted(test_pos)]] = 2
    code[ids[[rest[j] for j in sorted(val_pos)]]] = 1
    side = code[root]
    return side, rng.permutation(N)


def _list_column(values: Sequence[Sequence[int]] | Sequence[np.ndarray], names: Any) -> Any:
    import pyarrow as pa

    lengths = np.fromiter((len(v) for v in values), dtype=np.int32, count=len(values))
    offsets = np.zeros(len(values) + 1, dtype=np.int32)
    np.cumsum(lengths, out=offsets[1:])
    flat = np.concatenate([np.asarray(v, dtype=np.int32) for v in values]) if len(values) else np.zeros(0, np.int32)
    return pa.ListArray.from_arrays(pa.array(offsets), names.take(pa.array(flat)))


def _table(cols: _Columns, side: np.ndarray, rows: np.ndarray, names: Sequence[str],
           roots: Sequence[tuple[InstanceRecord, Any, str]]) -> Any:
    """The samples as a ``pyarrow.Table`` in file order (string ids from graph indices)."""
    import pyarrow as pa

    nm = pa.array(list(names), pa.string())
    root = np.asarray(cols.root, dtype=np.int64)
    rid = pa.array([rec.id for rec, _, _ in roots], pa.string())
    solver = pa.array([sv for _, _, sv in roots], pa.string())
    table = pa.table({
        "start": nm.take(pa.array(cols.start, pa.int32())),
        "end": nm.take(pa.array(cols.end, pa.int32())),
        "mandatory": _list_column(cols.mandatory, nm),
        "target": nm.take(pa.array(cols.target, pa.int32())),
        "optimal": _list_column(cols.optimal, nm),
        "root_id": rid.take(pa.array(root)),
        "depth": pa.array(cols.depth, pa.int32()),
        "solver": solver.take(pa.array(root)),
        "split": pa.array(np.asarray(SPLITS, dtype=object)[side].tolist(), pa.string()),
    })
    return table.take(pa.array(rows))


def _write(table: Any, out: Path, card: dict[str, Any], batch_rows: int) -> None:
    """Parquet in row groups of ``batch_rows`` (zstd), the card in its metadata and beside it."""
    import pyarrow.parquet as pq

    meta = dict(table.schema.metadata or {})
    meta[b"mustpass.card"] = json.dumps(card).encode()
    schema = table.schema.with_metadata(meta)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + f".tmp{os.getpid()}")
    with pq.ParquetWriter(tmp, schema, compression="zstd") as w:
        for batch in table.to_batches(max_chunksize=batch_rows):
            w.write_batch(batch)
    os.replace(tmp, out)
    write_atomic(card_path(out), json.dumps(card, indent=1) + "\n")


def build_dataset(
    directory: str | os.PathLike[str],
    out: str | os.PathLike[str] = "data.parquet",
    *,
    split: str = "root",
    val_share: float | None = None,
    test_share: float | None = None,
    seed: int = 0,
    walks: str = "labels",
    holdout: Sequence[Holdout] = (),
    batch_rows: int = 65536,
) -> dict[str, Any]:
    """Build the Lemma 1 dataset of a directory as Parquet, with exact optimal sets; returns the card.

    Parameters
    ----------
    directory:
        A generated dataset directory; with ``walks="labels"`` (default) it must be
        (at least partly) labelled, and only instances labelled ``optimal`` become roots.
    out:
        The Parquet file (a relative path is taken from the current directory);
        the card goes to :func:`card_path` of it.
    split:
        ``"root"`` (default): every sample of a root lands on one side; the roots are
        chosen so the validation and test sides hold ``val_share`` and ``test_share``
        of the samples (to within one whenever root sizes allow). ``"paper"``: the
        paper's procedure, shuffle all samples then cut (80 / 20 train / test by
        default), which puts children of one root on several sides.
    val_share, test_share:
        Shares of samples on the ``val`` and ``test`` sides; default 0.15 and 0.15
        by root, 0 and 0.2 for the paper's split.
    seed:
        The only source of randomness of the split and the row order.
    walks:
        ``"labels"``: the labelled walks (``target`` is the label's next node).
        ``"oracle"``: every generated instance is a root and the oracle walks it
        (:meth:`mustpass.data.oracle.Oracle.walk`), no labelling needed; the solver
        is recorded as ``"oracle-dp"``.
    holdout:
        :class:`Holdout` instance sets whose samples are dropped (see there).
    batch_rows:
        Rows per Parquet row group.

    Notes
    -----
    *Targets.* ``optimal`` lists every optimal next node of the sample, in graph
    order, computed exactly from one backward Held–Karp DP per root
    (:mod:`mustpass.data.oracle`); ``target`` is always among them. A labelled walk
    whose step is not optimal is refused.

    *Why split by root.* Children of one root share most of their mandatory set
    and their targets follow one walk, so a child in the test set is largely
    predicted by its siblings in the training set; the paper's split thus measures
    memorisation of walks as much as generalisation to new instances. Splitting by
    root keeps every walk on one side; model choice belongs on ``val``, ``test`` is
    for the final report.

    *Duplicates.* Two roots can yield the same sample. Exact duplicates (same start,
    end, mandatory set and target) are removed, keeping the first (roots in
    ``instances.jsonl`` order, then by depth). A *conflict* is the same instance
    with a different target (a tie between optimal walks): the first is kept, the
    others dropped and counted. So no instance appears twice, on one side or across.

    *Scale.* Samples are gathered column-wise by graph index (no object per sample)
    and written in row groups: 50,000 roots build in about a minute
    (``studies/labelling/labelling_scale.py``).

    Raises
    ------
    DatasetError
        Bad parameters, a malformed directory, no optimally solved instance, a
        labelled walk that is not optimal.
    """
    from mustpass.data.oracle import Oracle

    val, test = _shares(split, val_share, test_share)
    if Path(out).is_dir():
        raise DatasetError(f"--out {out}: is a directory; name the Parquet file to write (e.g. {Path(out) / 'data.parquet'})")
    dd = load_directory(directory)
    roots, labelling = _roots(dd, walks)
    oracle = Oracle(dd.graph)
    cols = _collect(oracle, roots, _holdout_keys(oracle, holdout))
    side, rows = _sides(cols, len(roots), split, val, test, np.random.default_rng(seed))
    table = _table(cols, side, rows, oracle.names, roots)
    out = Path(out)
    card = _card(dd, out, labelling, roots, cols, side, split, val, test, seed, walks, holdout)
    _write(table, out, card, batch_rows)
    return card


def _card(dd: DatasetDirectory, out: Path, labelling: dict[str, Any], roots: Sequence[tuple[InstanceRecord, Any, str]],
          cols: _Columns, side: np.ndarray, split: str, val: float, test: float, seed: int, walks: str,
          holdout: Sequence[Holdout]) -> dict[str, Any]:
    m = dd.manifest
    per_side = np.bincount(side, minlength=3)
    return {
        "format": CARD_FORMAT,
        "format_version": CARD_VERSION,
        "mustpass_version": package_version(),
        "dataset_file": out.name,
        "columns": list(COLUMNS),
        # relative to the card's own folder, so a committed dataset works in any checkout
        "source_directory": Path(os.path.relpath(dd.path.resolve(), out.resolve().parent)).as_posix(),
        "graph_id": m.get("graph_id"),
        "graph_hash": m.get("graph_hash"),
        "graph": m.get("graph"),
        "generator": m.get("generator"),
        "labelling": labelling,
        "walks": walks,
        "targets": {"optimal": "every optimal next node, graph order, exact (oracle-dp, relative tolerance 1e-9)",
                    "target": "the walk's next node (labels) or the oracle's (walks='oracle'); in optimal"},
        "counts": {
            "roots": len(roots),
            "samples_before_dedup": cols.raw,
            "held_out": cols.held_out,
            "duplicates_removed": cols.duplicates,
            "conflicts": cols.conflicts,
            "conflicting_instances": len(cols.conflict_keys),
            "samples": len(cols),
            **{name: int(per_side[i]) for i, name in enumerate(SPLITS)},
            "roots_by_cardinality": _count(str(r.cardinality) for r, _, _ in roots),
            "samples_by_depth": _count(str(x) for x in cols.depth),
            "mean_optimal_set_size": float(np.mean([o.size for o in cols.optimal])) if len(cols) else None,
        },
        "split": {
            "kind": split,
            "val_share": val,
            "test_share": test,
            "seed": int(seed),
            "note": ("all samples of a root on one side" if split == "root"
                     else "paper's split: samples shuffled then cut; children of one root on several sides"),
        },
        "holdout": [h.to_dict() for h in holdout],
        "conflict_rule": "same (start, end, mandatory set): first target kept (roots in file order, then depth)",
    }


def exact_dataset(
    G: nx.Graph,
    directory: str | os.PathLike[str],
    count: int,
    *,
    graph_id: str | None = None,
    decimation: float = 0.9,
    cardinalities: Sequence[int] = tuple(range(1, 11)),
    all_pairs_share: float = 0.0,
    seed: int = 0,
    holdout: Sequence[Holdout] = DEFAULT_HOLDOUT,
    out: str | os.PathLike[str] | None = None,
    **split: Any,
) -> dict[str, Any]:
    """``count`` uniformly drawn roots, walked and labelled by the oracle, as a dataset; returns the card.

    :func:`~mustpass.data.generate_directory` with ``count`` (instances in
    ``directory``) then :func:`build_dataset` with ``walks="oracle"`` into ``out``
    (default ``directory/data.parquet``); ``split`` passes ``split``, ``val_share``,
    ``test_share`` on. No solver runs: the DP gives walks and optimal sets at once.
    """
    from mustpass.data.generate import generate_directory

    generate_directory(G, directory, graph_id=graph_id, decimation=decimation, cardinalities=cardinalities,
                       count=count, all_pairs_share=all_pairs_share, seed=seed)
    target = Path(directory) / "data.parquet" if out is None else Path(out)
    return build_dataset(directory, target, walks="oracle", holdout=holdout, seed=seed, **split)


def _count(items: Any) -> dict[str, int]:
    out: dict[str, int] = {}
    for k in items:
        out[k] = out.get(k, 0) + 1
    return dict(sorted(out.items(), key=lambda kv: int(kv[0])))


def read_dataset(path: str | os.PathLike[str], split: str | None = None) -> Any:
    """Read a dataset written by :func:`build_dataset` as a ``pyarrow.Table`` of :data:`COLUMNS`.

    ``split="train"``, ``"val"`` or ``"test"`` keeps that side only. A file of card
    format 1 (no ``optimal`` column; only ``train`` / ``test``) reads with
    ``optimal = [target]``. Raises :class:`DatasetError` when the file is missing,
    not Parquet, or lacks the dataset columns.
    """
    import pyarrow as pa
    import pyarrow.compute as pc
    import pyarrow.parquet as pq

    p = Path(path)
    if not p.is_file():
        raise DatasetError(f"{p}: no such dataset file")
    try:
        table = pq.read_table(p)
    except (pa.ArrowException, OSError) as exc:
        raise DatasetError(f"{p}: not a Parquet dataset ({exc})") from None
    missing = [c for c in COLUMNS if c not in table.column_names and c != "optimal"]
    if missing:
        raise DatasetError(f"{p}: not a mustpass dataset (no column {missing[0]!r})")
    if "optimal" not in table.column_names:
        target = table["target"].combine_chunks()
        offsets = pa.array(np.arange(len(target) + 1, dtype=np.int32))
        table = table.append_column("optimal", pa.ListArray.from_arrays(offsets, target))
    table = table.select(list(COLUMNS))
    if split is not None:
        if split not in SPLITS:
            raise DatasetError(f"split must be one of {', '.join(SPLITS)}, got {split!r}")
        table = table.filter(pc.equal(table["split"], split))
    return table


def dataset_keys(dataset: str | os.PathLike[str] | Any) -> set[tuple[str, str, frozenset[str]]]:
    """The instance keys (:attr:`Sample.key`) of every sample of a dataset file or table.

    The ``exclude`` of :func:`mustpass.data.oracle.fresh_instances`.
    """
    table = dataset if hasattr(dataset, "column_names") else read_dataset(dataset)
    cols = table.select(["start", "end", "mandatory"]).to_pydict()
    return {(s, d, frozenset(M)) for s, d, M in zip(cols["start"], cols["end"], cols["mandatory"])}


def _dataset_graph(path: Path, card: dict[str, Any]) -> nx.Graph:
    from mustpass.data.generate import graph_hash
    from mustpass.io import read_graph

    src = card.get("source_directory")
    here = path.resolve().parent
    tries = ([here / src / "graph.json"] if src else []) + [here / "graph.json"]
    gfile = next((f for f in tries if f.is_file()), None)
    if gfile is None:
        raise DatasetError(f"{path}: no graph.json in the card's source directory {src!r} nor beside the dataset")
    G = read_graph(gfile, "json")
    if card.get("graph_hash") and graph_hash(G) != card["graph_hash"]:
        raise DatasetError(f"{gfile}: not the graph the dataset {path} was built on (hash differs)")
    return G


def fresh_test_set(dataset: str | os.PathLike[str], pairs: str = "longest", *,
                   graph: nx.Graph | Oracle | None = None, n: int | None = None,
                   k_range: tuple[int, int] | None = None, seed: int | None = None) -> list[OracleSample]:
    """Fresh test instances for a dataset: none of them is one of its samples.

    :func:`mustpass.data.oracle.fresh_instances` with ``exclude`` = the dataset's
    keys and, by default, the settings of the card's :class:`Holdout` for ``pairs``
    (so the held-out instances themselves; a dataset without one needs ``n``;
    defaults ``k_range=(1, 10)``, ``seed=1000``). ``graph`` defaults to the
    dataset's ``graph.json`` (its hash checked).
    """
    from mustpass.data.oracle import fresh_instances

    p = Path(dataset)
    card = read_card(p)
    spec = next((h for h in card.get("holdout", []) if h.get("pairs") == pairs), {})
    n = int(n if n is not None else spec.get("n", 0))
    if n < 1:
        raise DatasetError(f"{p}: no holdout for pairs={pairs!r} in its card; pass n")
    k = tuple(k_range if k_range is not None else spec.get("k_range", (1, 10)))
    sd = int(seed if seed is not None else spec.get("seed", 1000))
    G = graph if graph is not None else _dataset_graph(p, card)
    return fresh_instances(G, n, pairs, (int(k[0]), int(k[1])), sd, exclude=dataset_keys(p))


def read_card(path: str | os.PathLike[str]) -> dict[str, Any]:
    """The card of a dataset: the JSON beside it, else the copy in the Parquet metadata."""
    p = Path(path)
    c = card_path(p) if p.suffix != ".json" else p
    if c.is_file():
        return read_json(c, DatasetError)
    import pyarrow.parquet as pq

    try:
        meta = pq.read_schema(p).metadata or {}
    except (OSError, ValueError) as exc:  # pyarrow's ArrowInvalid is a ValueError
        raise DatasetError(f"{p}: no card and not a Parquet file ({exc})") from None
    if b"mustpass.card" not in meta:
        raise DatasetError(f"{p}: no dataset card")
    return json.loads(meta[b"mustpass.card"])
