"""Training samples from solved instances (paper, Lemma 1 and section 5.3).

Lemma 1: if ``p = [s, v1, ..., vq, d]`` is an optimal walk for ``(s, d, M)``, every
suffix ``p[i:]`` is an optimal walk for ``(p[i], d, M \\ {p[0], ..., p[i]})`` (a
cheaper walk for the suffix instance, spliced after ``p[:i+1]``, would beat ``p``).
So one optimally solved *root* gives one sample ``(instance, target = p[i+1])`` per
position ``i = 0 .. len(p) - 2`` of its walk: the root itself at depth 0, then one
child per step, until the remaining walk is just ``[d]``.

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
from typing import Any, Sequence

import numpy as np

from mustpass._json import read_json
from mustpass.data.generate import DatasetError, _version, _write_atomic, load_directory
from mustpass.data.label import read_labels

__all__ = ["Sample", "lemma_split", "build_dataset", "read_dataset", "read_card", "card_path", "COLUMNS"]

#: Parquet columns, in order.
COLUMNS = ("start", "end", "mandatory", "target", "root_id", "depth", "solver", "split")
CARD_FORMAT = "mustpass.data/dataset-card"
CARD_VERSION = 1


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


def build_dataset(
    directory: str | os.PathLike[str],
    out: str | os.PathLike[str] = "data.parquet",
    *,
    split: str = "root",
    test_share: float = 0.2,
    seed: int = 0,
) -> dict[str, Any]:
    """Build the Lemma 1 dataset of a labelled directory as Parquet; returns the card.

    Parameters
    ----------
    directory:
        A generated and (at least partly) labelled dataset directory. Only
        instances labelled ``optimal`` become roots.
    out:
        The Parquet file (a relative path is taken from the current directory);
        the card goes to :func:`card_path` of it.
    split:
        ``"root"`` (default): every sample of a root lands on the same side, and
        the roots are chosen so the test side holds ``test_share`` of the samples
        (to within one whenever root sizes allow). ``"paper"``: the paper's
        procedure, shuffle all samples then cut, which puts children of one root
        on both sides.
    test_share:
        Share of samples in the test set (the paper: 20 %).
    seed:
        The only source of randomness (shuffles).

    Notes
    -----
    *Why split by root.* Children of one root share most of their mandatory set
    and their targets follow one walk, so a child in the test set is largely
    predicted by its siblings in the training set; the paper's split thus measures
    memorisation of walks as much as generalisation to new instances. Splitting by
    root keeps every walk on one side.

    *Duplicates.* Two roots can yield the same sample. Exact duplicates (same start,
    end, mandatory set and target) are removed, keeping the first (roots in
    ``instances.jsonl`` order, then by depth). A *conflict* is the same instance
    with a different target (several optimal walks): the first target is kept, the
    others dropped and counted. So no instance appears twice, on one side or across.

    Raises
    ------
    DatasetError
        Bad parameters, a malformed directory, or no optimally solved instance.
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    if split not in ("root", "paper"):
        raise DatasetError(f"split must be 'root' or 'paper', got {split!r}")
    try:
        share = float(test_share)
    except (TypeError, ValueError):
        raise DatasetError(f"test_share must be a number in [0, 1], got {test_share!r}") from None
    if not 0.0 <= share <= 1.0:
        raise DatasetError(f"test_share must be in [0, 1], got {test_share!r}")
    dd = load_directory(directory)
    labels = read_labels(dd)
    roots = [(r, labels.by_id[r.id]) for r in dd.instances
             if r.id in labels.by_id and labels.by_id[r.id]["status"] == "optimal"]
    if not roots:
        raise DatasetError(f"{dd.path} has no optimally solved instance "
                           f"({len(labels.by_id)} of {len(dd.instances)} labelled); run `mustpass label` first")
    samples: list[Sample] = []
    seen: dict[tuple[str, str, frozenset[str]], str] = {}
    raw = duplicates = conflicts = 0
    conflict_keys: set[tuple[str, str, frozenset[str]]] = set()
    for rec, lab in roots:
        path = lab["path"]
        if not path or path[0] != rec.start or path[-1] != rec.end:
            raise DatasetError(f"label of {rec.id}: path does not run from {rec.start!r} to {rec.end!r}")
        for smp in lemma_split(path, rec.mandatory, root_id=rec.id, solver=str(lab["solver"])):
            raw += 1
            first = seen.get(smp.key)
            if first is None:
                seen[smp.key] = smp.target
                samples.append(smp)
            elif first == smp.target:
                duplicates += 1
            else:
                conflicts += 1
                conflict_keys.add(smp.key)
    N = len(samples)
    n_test = int(math.floor(share * N + 0.5))
    rng = np.random.default_rng(seed)
    side = ["train"] * N
    if split == "paper":
        order = rng.permutation(N)
        for pos in order[N - n_test:]:
            side[int(pos)] = "test"
        rows = [int(i) for i in order]
    else:
        groups: dict[str, list[int]] = {}
        for i, smp in enumerate(samples):
            groups.setdefault(smp.root_id, []).append(i)
        ids = list(groups)
        ids = [ids[int(i)] for i in rng.permutation(len(ids))]
        test_roots = _split_roots([len(groups[g]) for g in ids], n_test)
        for j in test_roots:
            for i in groups[ids[j]]:
                side[i] = "test"
        rows = [int(i) for i in rng.permutation(N)]
    n_test_real = side.count("test")
    table = pa.table(
        {
            "start": pa.array([samples[i].start for i in rows], pa.string()),
            "end": pa.array([samples[i].end for i in rows], pa.string()),
            "mandatory": pa.array([list(samples[i].mandatory) for i in rows], pa.list_(pa.string())),
            "target": pa.array([samples[i].target for i in rows], pa.string()),
            "root_id": pa.array([samples[i].root_id for i in rows], pa.string()),
            "depth": pa.array([samples[i].depth for i in rows], pa.int32()),
            "solver": pa.array([samples[i].solver for i in rows], pa.string()),
            "split": pa.array([side[i] for i in rows], pa.string()),
        }
    )
    m = dd.manifest
    lab_recs = list(labels.by_id.values())
    first_lab = lab_recs[0] if lab_recs else {}
    out = Path(out)
    card: dict[str, Any] = {
        "format": CARD_FORMAT,
        "format_version": CARD_VERSION,
        "mustpass_version": _version(),
        "dataset_file": out.name,
        "columns": list(COLUMNS),
        # relative to the card's own folder, so a committed dataset works in any checkout
        "source_directory": Path(os.path.relpath(dd.path.resolve(), out.resolve().parent)).as_posix(),
        "graph_id": m.get("graph_id"),
        "graph_hash": m.get("graph_hash"),
        "graph": m.get("graph"),
        "generator": m.get("generator"),
        "labelling": {
            "requested_solver": first_lab.get("requested_solver"),
            "solvers_reported": sorted({str(r["solver"]) for r in lab_recs}),
            "time_limit": first_lab.get("time_limit"),
            "solver_options": first_lab.get("solver_options"),
            "instances": len(dd.instances),
            "labelled": len(lab_recs),
            "optimal": len(roots),
            "duplicate_labels_ignored": len(labels.duplicates),
        },
        "counts": {
            "roots": len(roots),
            "samples_before_dedup": raw,
            "duplicates_removed": duplicates,
            "conflicts": conflicts,
            "conflicting_instances": len(conflict_keys),
            "samples": N,
            "train": N - n_test_real,
            "test": n_test_real,
            "roots_by_cardinality": _count(str(r.cardinality) for r, _ in roots),
            "samples_by_depth": _count(str(s.depth) for s in samples),
        },
        "split": {
            "kind": split,
            "test_share": share,
            "seed": int(seed),
            "note": ("all samples of a root on one side" if split == "root"
                     else "paper's split: samples shuffled then cut; children of one root on both sides"),
        },
        "conflict_rule": "same (start, end, mandatory set): first target kept (roots in file order, then depth)",
    }
    meta = dict(table.schema.metadata or {})
    meta[b"mustpass.card"] = json.dumps(card).encode()
    table = table.replace_schema_metadata(meta)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + f".tmp{os.getpid()}")
    pq.write_table(table, tmp, compression="zstd")
    os.replace(tmp, out)
    _write_atomic(card_path(out), json.dumps(card, indent=1) + "\n")
    return card


def _count(items: Any) -> dict[str, int]:
    out: dict[str, int] = {}
    for k in items:
        out[k] = out.get(k, 0) + 1
    return dict(sorted(out.items(), key=lambda kv: int(kv[0])))


def read_dataset(path: str | os.PathLike[str], split: str | None = None) -> Any:
    """Read a dataset written by :func:`build_dataset` as a ``pyarrow.Table``.

    ``split="train"`` or ``"test"`` keeps that side only. Raises :class:`DatasetError`
    when the file is missing, not Parquet, or lacks the dataset columns.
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
    missing = [c for c in COLUMNS if c not in table.column_names]
    if missing:
        raise DatasetError(f"{p}: not a mustpass dataset (no column {missing[0]!r})")
    if split is not None:
        if split not in ("train", "test"):
            raise DatasetError(f"split must be 'train' or 'test', got {split!r}")
        table = table.filter(pc.equal(table["split"], split))
    return table


def read_card(path: str | os.PathLike[str]) -> dict[str, Any]:
    """The card of a dataset: the JSON beside it, else the copy in the Parquet metadata."""
    p = Path(path)
    c = card_path(p) if p.suffix != ".json" else p
    if c.is_file():
        return read_json(c, DatasetError)
    import pyarrow.parquet as pq

    try:
        meta = pq.read_schema(p).metadata or {}
    except OSError as exc:
        raise DatasetError(f"{p}: no card and not a Parquet file ({exc})") from None
    if b"mustpass.card" not in meta:
        raise DatasetError(f"{p}: no dataset card")
    return json.loads(meta[b"mustpass.card"])
