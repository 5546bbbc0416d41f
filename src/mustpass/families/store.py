"""A dataset over many graphs: exact Lemma 1 samples of a suite of family graphs, on disk.

:func:`general_dataset` draws a suite of graphs (:func:`mustpass.families.graph_suite`),
walks ``roots`` oracle-labelled roots on each (:func:`graph_samples`), splits the
graphs (not the roots) into train / val / test, and writes a directory:
``graphs.parquet`` (:data:`GRAPHS_FILE`), ``data.parquet`` (:data:`SAMPLES_FILE`) and
``card.json`` (:data:`CARD_FILE`). :func:`read_graphs` reads the graphs back, each
checked against its stored hash. The sample columns are those of
:mod:`mustpass.data.dataset`; pyarrow and the oracle are imported on first use.
"""

from __future__ import annotations

import json
import os
import zlib
from pathlib import Path
from typing import Sequence

import networkx as nx
import numpy as np

from mustpass.families.generators import TRAIN_FAMILIES, FamilyGraph, graph_suite

__all__ = ["general_dataset", "graph_samples", "read_graphs", "GRAPHS_FILE", "SAMPLES_FILE", "CARD_FILE",
           "GENERAL_FORMAT"]

#: Files of a general dataset directory (:func:`general_dataset`).
GRAPHS_FILE = "graphs.parquet"
SAMPLES_FILE = "data.parquet"
CARD_FILE = "card.json"
GENERAL_FORMAT = "mustpass.families/general-dataset"


def _graph_rows(suite: Sequence[FamilyGraph], split: Sequence[str]) -> object:
    """The graphs as a ``pyarrow.Table``, one row each (edges as three list columns)."""
    import pyarrow as pa

    from mustpass.graph import graph_hash

    rows: dict[str, list[object]] = {k: [] for k in ("graph_id", "family", "n", "seed", "split", "directed", "hash",
                                                      "nodes", "x", "y", "tail", "head", "weight")}
    for g, side in zip(suite, split):
        G = g.graph
        nodes = list(G.nodes)
        rows["graph_id"].append(g.graph_id)
        rows["family"].append(g.family)
        rows["n"].append(g.n)
        rows["seed"].append(g.seed)
        rows["split"].append(side)
        rows["directed"].append(G.is_directed())
        rows["hash"].append(graph_hash(G))
        rows["nodes"].append([str(v) for v in nodes])
        rows["x"].append([float(G.nodes[v].get("x", 0.0)) for v in nodes])
        rows["y"].append([float(G.nodes[v].get("y", 0.0)) for v in nodes])
        edges = list(G.edges(data="weight"))
        rows["tail"].append([str(u) for u, _, _ in edges])
        rows["head"].append([str(v) for _, v, _ in edges])
        rows["weight"].append([int(w) for _, _, w in edges])
    return pa.table(rows)


def read_graphs(directory: str | os.PathLike[str], split: str | None = None) -> dict[str, nx.Graph]:
    """The graphs of a general dataset directory by graph id (``split``: that side only).

    Each graph is rebuilt from the stored rows and checked against its stored
    :func:`mustpass.graph.graph_hash`.
    """
    import pyarrow.parquet as pq

    from mustpass.errors import DatasetError
    from mustpass.graph import graph_hash

    path = Path(directory) / GRAPHS_FILE
    if not path.is_file():
        raise DatasetError(f"{directory}: not a general dataset directory (no {GRAPHS_FILE})")
    out: dict[str, nx.Graph] = {}
    for r in pq.read_table(path).to_pylist():
        if split is not None and r["split"] != split:
            continue
        G = nx.DiGraph() if r["directed"] else nx.Graph()
        G.graph["name"] = r["graph_id"]
        for v, x, y in zip(r["nodes"], r["x"], r["y"]):
            G.add_node(v, x=x, y=y)
        G.add_weighted_edges_from(zip(r["tail"], r["head"], r["weight"]))
        if graph_hash(G) != r["hash"]:
            raise DatasetError(f"{path}: graph {r['graph_id']} does not match its stored hash")
        out[r["graph_id"]] = G
    return out


def graph_samples(G: nx.Graph, roots: int, *, k_range: tuple[int, int] = (1, 10), all_pairs_share: float = 0.3,
                  child_share: float = 1.0, seed: int = 0, graph_id: str | None = None) -> object:
    """The Lemma 1 samples of ``roots`` oracle-walked roots of ``G`` as a ``pyarrow.Table``.

    A share ``all_pairs_share`` of the roots is drawn among all reachable pairs, the
    rest among the paper's pairs (the 10 % longest), ``|M|`` uniform in ``k_range``
    (:func:`mustpass.data.oracle.draw_instances`); each root is walked by the exact
    oracle, every state of its walk gives one sample with its optimal next set, and a
    state already seen (children shared by several roots) is kept once; of the
    children (depth > 0) a seeded share ``child_share`` is kept (a walk of ``|M|``
    terminals over many hops has many children). Columns: the dataset columns of
    :data:`mustpass.data.dataset.COLUMNS` but ``split``; ``root_id`` is
    ``"GRAPH_ID/i"`` (``graph_id``, default ``G.graph["name"]``).
    """
    import itertools

    import pyarrow as pa

    from mustpass.data.dataset import ORACLE_SOLVER, _Columns, _list_column
    from mustpass.data.oracle import Oracle, draw_instances

    o = Oracle(G)
    n_all = int(round(all_pairs_share * roots))
    draws = list(itertools.islice(draw_instances(o, pairs="longest", k_range=k_range, seed=seed), roots - n_all))
    seen = set(draws)
    more = draw_instances(o, pairs="all", k_range=k_range, seed=seed + 1)
    draws += list(itertools.islice((x for x in more if x not in seen), n_all))
    cols = _Columns(set())
    for r, (s, d, M) in enumerate(draws):
        for depth, (_, _, t, opt, _) in enumerate(o.walk(s, d, list(M), need=lambda u, rem: cols.wants(u, d, rem))):
            cols.add(r, depth, t, opt)
    nm = pa.array(list(o.names), pa.string())
    root = np.asarray(cols.root, dtype=np.int64)
    gid = str(G.graph.get("name", "")) if graph_id is None else graph_id
    keep = (np.asarray(cols.depth) == 0) | (np.random.default_rng([int(seed), 11]).random(len(root)) < child_share)
    return pa.table({
        "start": nm.take(pa.array(cols.start, pa.int32())),
        "end": nm.take(pa.array(cols.end, pa.int32())),
        "mandatory": _list_column(cols.mandatory, nm),
        "target": nm.take(pa.array(cols.target, pa.int32())),
        "optimal": _list_column(cols.optimal, nm),
        "root_id": pa.array([f"{gid}/{r}" for r in root.tolist()], pa.string()),
        "depth": pa.array(cols.depth, pa.int32()),
        "solver": pa.array([ORACLE_SOLVER] * len(root), pa.string()),
    }).filter(pa.array(keep))


def general_dataset(out: str | os.PathLike[str], *, families: Sequence[str] = TRAIN_FAMILIES, count: int = 500,
                    n_range: tuple[int, int] = (10, 80), roots: int = 40, k_range: tuple[int, int] = (1, 10),
                    all_pairs_share: float = 0.3, child_share: float = 1.0, val_share: float = 0.1, test_share: float = 0.1,
                    seed: int = 0, progress: bool = False) -> dict[str, object]:
    """A dataset of exact Lemma 1 samples over ``count`` graphs of each family; returns its card.

    Writes the directory ``out``: ``graphs.parquet`` (one row per graph: id, family,
    size, seed, split, hash, nodes, coordinates, edges), ``data.parquet`` (the
    samples, :func:`graph_samples` of each graph with ``roots`` roots, plus a
    ``graph_id`` column and the graph's ``split``) and ``card.json`` (the settings
    and counts). Graphs, not roots, are split: ``val_share`` and ``test_share`` of
    each family's graphs (seeded) give all their samples to ``val`` and ``test``, so
    validation measures transfer to graphs the network never saw.
    """
    import time

    import pyarrow as pa
    import pyarrow.parquet as pq
    from tqdm.auto import tqdm

    from mustpass._files import package_version, write_atomic

    t0 = time.perf_counter()
    suite = graph_suite(families, count, n_range, seed)
    rng = np.random.default_rng([int(seed), 7])
    split: list[str] = []
    for fam in families:
        m = sum(g.family == fam for g in suite)
        n_val, n_test = int(round(val_share * m)), int(round(test_share * m))
        side = np.array(["train"] * m, dtype=object)
        order = rng.permutation(m)
        side[order[:n_val]] = "val"
        side[order[n_val:n_val + n_test]] = "test"
        split += side.tolist()
    tables = []
    for g, side in tqdm(list(zip(suite, split)), desc="graphs", disable=not progress, leave=False):
        t = graph_samples(g.graph, roots, k_range=k_range, all_pairs_share=all_pairs_share, child_share=child_share,
                          seed=int(zlib.crc32(g.graph_id.encode())) + int(seed), graph_id=g.graph_id)
        t = t.append_column("split", pa.array([side] * len(t), pa.string()))
        tables.append(t.add_column(0, "graph_id", pa.array([g.graph_id] * len(t), pa.string())))
    d = Path(out)
    d.mkdir(parents=True, exist_ok=True)
    samples = pa.concat_tables(tables)
    pq.write_table(_graph_rows(suite, split), d / GRAPHS_FILE, compression="zstd")
    pq.write_table(samples, d / SAMPLES_FILE, compression="zstd")
    sides = np.asarray(samples["split"].to_numpy(zero_copy_only=False)).astype(str)
    depth = np.asarray(samples["depth"].to_numpy())
    card: dict[str, object] = {
        "format": GENERAL_FORMAT,
        "mustpass_version": package_version(),
        "settings": {"families": list(families), "count": count, "n_range": list(n_range), "roots": roots,
                     "k_range": list(k_range), "all_pairs_share": all_pairs_share, "child_share": child_share, "val_share": val_share,
                     "test_share": test_share, "seed": seed},
        "graphs": {side: split.count(side) for side in ("train", "val", "test")},
        "nodes": {"min": min(g.graph.number_of_nodes() for g in suite),
                  "max": max(g.graph.number_of_nodes() for g in suite),
                  "mean": round(float(np.mean([g.graph.number_of_nodes() for g in suite])), 1)},
        "directed_graphs": sum(g.graph.is_directed() for g in suite),
        "samples": {side: int((sides == side).sum()) for side in ("train", "val", "test")},
        "roots": int((depth == 0).sum()),
        "split": "by graph: all samples of a graph on its side",
        "labels": "exact oracle (mustpass.data.oracle): every optimal next node",
        "seconds": round(time.perf_counter() - t0, 1),
    }
    write_atomic(d / CARD_FILE, json.dumps(card, indent=1) + "\n")
    return card
