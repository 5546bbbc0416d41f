"""Samples of a Lemma 1 dataset as arrays: one graph's (:func:`read_samples`) or many graphs' (:func:`read_general`).

A per-graph dataset (:func:`mustpass.data.build_dataset`) becomes one
:class:`Samples` per side (``train`` / ``val`` / ``test``), nodes by index of the
training graph; a general dataset (:func:`mustpass.families.general_dataset`) becomes
one :class:`GraphSamples` per graph and side, each with its graph as the network sees
it (:class:`~mustpass.learn.inputs.GraphInputs`). :func:`node_indices` and
:func:`node_mask` turn the dataset's node-id columns into rows.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Hashable, Sequence

import networkx as nx
import numpy as np
import torch

from mustpass.errors import ModelError
from mustpass.graph import compile_graph
from mustpass.learn.inputs import GraphInputs

__all__ = ["Samples", "node_indices", "node_mask", "table_samples", "read_samples", "GraphSamples", "dataset_dirs",
           "read_general"]


@dataclass
class Samples:
    """One side of a dataset as arrays, nodes by index of the training graph.

    ``mandatory`` marks the remaining mandatory nodes other than the start and the
    end; ``optimal`` the optimal next nodes (at least the target); ``root`` the root
    instance id of each sample.
    """

    start: np.ndarray
    end: np.ndarray
    mandatory: np.ndarray
    optimal: np.ndarray
    target: np.ndarray
    root: np.ndarray

    def __len__(self) -> int:
        return len(self.start)

    @property
    def cardinality(self) -> np.ndarray:
        """``(N,)`` number of remaining mandatory nodes."""
        return self.mandatory.sum(1)

    def take(self, idx: np.ndarray) -> Samples:
        """The samples at positions ``idx``."""
        return Samples(*(getattr(self, f)[idx] for f in ("start", "end", "mandatory", "optimal", "target", "root")))

    def tensors(self, device: torch.device) -> dict[str, torch.Tensor]:
        return {f: torch.as_tensor(getattr(self, f), device=device)
                for f in ("start", "end", "mandatory", "optimal", "target")}


def node_indices(column: Any, index: dict[Hashable, int], what: str) -> np.ndarray:
    """``(N,)`` rows (by ``index``: string node id -> row) of a string column of node ids.

    Raises :class:`ModelError` naming the column ``what`` for a node the graph does not have.
    """
    import pyarrow as pa
    import pyarrow.compute as pc

    values = pa.array(list(index), pa.string())
    col = column.combine_chunks() if hasattr(column, "combine_chunks") else column
    pos = pc.index_in(col.cast(pa.string()), value_set=values)
    if pos.null_count:
        bad = col.filter(pc.is_null(pos))[0].as_py()
        raise ModelError(f"dataset column {what!r} names node {bad!r}, which the graph does not have")
    out = np.empty(len(pos), dtype=np.int64)
    order = np.asarray(pos.to_numpy(zero_copy_only=False), dtype=np.int64)
    node_rows = np.array([index[v] for v in index], dtype=np.int64)
    out[:] = node_rows[order]
    return out


def node_mask(lists: Any, index: dict[Hashable, int], n: int, what: str) -> np.ndarray:
    """``(N, n)`` bool: row ``i`` marks the nodes of list ``i`` of a column of node-id lists
    (``index`` and ``what`` as in :func:`node_indices`)."""
    import pyarrow as pa

    col = lists.combine_chunks() if isinstance(lists, pa.ChunkedArray) else lists
    flat = node_indices(col.flatten(), index, what)
    lens = np.asarray(col.value_lengths().fill_null(0).to_numpy(zero_copy_only=False), dtype=np.int64)
    rows = np.repeat(np.arange(len(col)), lens)
    m = np.zeros((len(col), n), dtype=bool)
    m[rows, flat] = True
    return m


def table_samples(table: Any, index: dict[Hashable, int], n: int) -> Samples:
    """The :class:`Samples` of the rows of a dataset table (columns ``start``, ``end``,
    ``target``, ``mandatory``, ``optimal``, ``root_id``) on a graph of ``n`` nodes, nodes
    by ``index``: the start and the end are no mandatory nodes of theirs, the target is
    always optimal."""
    start = node_indices(table["start"], index, "start")
    end = node_indices(table["end"], index, "end")
    target = node_indices(table["target"], index, "target")
    mand = node_mask(table["mandatory"], index, n, "mandatory")
    rows = np.arange(len(start))
    mand[rows, start] = False
    mand[rows, end] = False
    opt = node_mask(table["optimal"], index, n, "optimal")
    opt[rows, target] = True
    root = np.asarray(table["root_id"].to_numpy(zero_copy_only=False)).astype(str)
    return Samples(start, end, mand, opt, target, root)


def read_samples(dataset_path: str | os.PathLike[str], index: dict[Hashable, int], *, val_share: float = 0.15,
                 seed: int = 0) -> tuple[dict[str, Samples], dict[str, Any]]:
    """``({"train", "val", "test"}: Samples, info)`` of a dataset, by the ``split`` column.

    ``index`` maps the dataset's (string) node ids to rows. A dataset without ``val``
    samples gets ``val_share`` of its training roots (seeded) as validation; one
    without an ``optimal`` column gets ``{target}`` as every optimal set. ``info``
    says which of these happened. Raises :class:`ModelError` for a node the graph
    does not have.
    """
    import pyarrow.compute as pc

    from mustpass.data import read_card, read_dataset

    table = read_dataset(dataset_path)  # format-1 files come with optimal = [target]
    allv = table_samples(table, index, len(index))
    has_opt = "optimal" in (read_card(dataset_path).get("columns") or [])
    split = np.asarray(pc.cast(table["split"], "string").to_numpy(zero_copy_only=False)).astype(str)
    info: dict[str, Any] = {"optimal_sets": "dataset column 'optimal'" if has_opt
                            else "{target} (the dataset has no 'optimal' column)"}
    sides = {s: allv.take(np.nonzero(split == s)[0]) for s in ("train", "val", "test")}
    if len(sides["val"]) == 0 and len(sides["train"]):
        tr = sides["train"]
        roots = np.unique(tr.root)
        rng = np.random.default_rng(seed)
        chosen = set(rng.choice(roots, size=max(1, int(round(val_share * len(roots)))), replace=False).tolist())
        is_val = np.array([r in chosen for r in tr.root], dtype=bool)
        sides["val"], sides["train"] = tr.take(np.nonzero(is_val)[0]), tr.take(np.nonzero(~is_val)[0])
        info["validation"] = f"carved out of train: {len(chosen)} of {len(roots)} roots (val_share {val_share}, seed {seed})"
    else:
        info["validation"] = "the dataset's 'val' side"
    return sides, info


@dataclass(eq=False)
class GraphSamples:
    """The samples of one graph, with the graph as the network sees it."""

    graph_id: str
    family: str
    graph: nx.Graph
    inputs: GraphInputs
    samples: Samples
    depth: np.ndarray

    def __len__(self) -> int:
        return len(self.samples)


def dataset_dirs(directory: str | os.PathLike[str] | Sequence[str | os.PathLike[str]]) -> list[Path]:
    """One dataset directory or several, as a list."""
    if isinstance(directory, (str, os.PathLike)):
        return [Path(directory)]
    dirs = [Path(d) for d in directory]
    if not dirs:
        raise ModelError("no general dataset directory given")
    return dirs


def read_general(directory: str | os.PathLike[str] | Sequence[str | os.PathLike[str]], device: str | torch.device = "cpu",
                 sides: Sequence[str] = ("train", "val", "test")) -> dict[str, list[GraphSamples]]:
    """The samples of a general dataset (:func:`mustpass.families.general_dataset`) by side and graph.

    ``directory`` may list several datasets (for example one of 10-80-node graphs and
    one of small graphs, drawn with different seeds): their graphs are pooled side by
    side, each graph keeping the side its own dataset gave it; graph ids get the
    prefix ``"j:"`` (the directory's position) when there is more than one.
    """
    dirs = dataset_dirs(directory)
    if len(dirs) > 1:
        out: dict[str, list[GraphSamples]] = {s: [] for s in sides}
        for j, d in enumerate(dirs):
            for s, part in _read_one(d, device, sides).items():
                for gs in part:
                    gs.graph_id = f"{j}:{gs.graph_id}"
                out[s] += part
        return out
    return _read_one(dirs[0], device, sides)


def _read_one(d: Path, device: str | torch.device, sides: Sequence[str]) -> dict[str, list[GraphSamples]]:
    import pyarrow.compute as pc
    import pyarrow.parquet as pq

    from mustpass.families import GRAPHS_FILE, SAMPLES_FILE, read_graphs

    if not (d / SAMPLES_FILE).is_file() or not (d / GRAPHS_FILE).is_file():
        raise ModelError(f"{d}: not a general dataset directory (needs {GRAPHS_FILE} and {SAMPLES_FILE})")
    graphs = read_graphs(d)
    fam = {r["graph_id"]: r["family"] for r in pq.read_table(d / GRAPHS_FILE, columns=["graph_id", "family"]).to_pylist()}
    table = pq.read_table(d / SAMPLES_FILE)
    gid = np.asarray(table["graph_id"].to_numpy(zero_copy_only=False)).astype(str)
    side = np.asarray(pc.cast(table["split"], "string").to_numpy(zero_copy_only=False)).astype(str)
    order = np.argsort(gid, kind="stable")
    ids, first = np.unique(gid[order], return_index=True)
    bounds = list(first) + [len(order)]
    out: dict[str, list[GraphSamples]] = {s: [] for s in sides}
    for j, g in enumerate(ids.tolist()):
        rows = order[bounds[j]:bounds[j + 1]]
        s = str(side[rows[0]])
        if s not in out:
            continue
        G = graphs[g]
        cg = compile_graph(G)
        index: dict[Hashable, int] = {str(v): i for i, v in enumerate(cg.nodes)}
        t = table.take(rows)
        out[s].append(GraphSamples(g, fam.get(g, ""), G, GraphInputs.of(cg, device), table_samples(t, index, cg.n),
                                   np.asarray(t["depth"].to_numpy())))
    return out
