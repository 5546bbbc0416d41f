"""The data pipeline: generator, labelling (resume, processes, Dask), Lemma 1 dataset, CLI, bad input."""

from __future__ import annotations

import argparse
import contextlib
import itertools
import json
import math
import os
import shutil
import signal
import subprocess
import sys
from collections import Counter
from pathlib import Path

import distributed
import networkx as nx
import pyarrow as pa
import pytest

import mustpass
from mustpass.data import (
    DatasetError,
    build_dataset,
    generate_directory,
    generate_instances,
    instance_count,
    kept_pairs,
    label_directory,
    lemma_split,
    load_directory,
    read_card,
    read_dataset,
    read_labels,
)
from mustpass.data.cli import add_subcommands
from mustpass.errors import MustpassError
from mustpass.random_graphs import random_geometric
from mustpass.scenarios import scenario

SRC = Path(mustpass.__file__).resolve().parents[1]


def geo(n: int = 15, seed: int = 1) -> nx.Graph:
    G = random_geometric(n, seed=seed, mean_degree=3.5)
    return nx.relabel_nodes(G, {v: str(v) for v in G})


def small_graph() -> nx.Graph:
    """a-b-d and a-c-d tie (cost 2), e hangs off a: ties give conflicting targets."""
    G = nx.Graph()
    G.add_weighted_edges_from([("a", "b", 1), ("b", "d", 1), ("a", "c", 1), ("c", "d", 1), ("e", "a", 1)])
    return G


def walk_cost(G: nx.Graph, path: list[str]) -> float:
    return float(sum(G[u][v]["weight"] for u, v in zip(path, path[1:])))


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser()
    sub = p.add_subparsers(dest="command", required=True)
    add_subcommands(sub)
    return p


def cli(*argv: object) -> int:
    args = parser().parse_args([str(a) for a in argv])
    return args.func(args)


@pytest.fixture(scope="module")
def labelled(tmp_path_factory) -> Path:
    """A maneuver directory labelled with dp (exact), shared by the dataset tests."""
    d = tmp_path_factory.mktemp("data") / "maneuver"
    generate_directory(scenario("maneuver"), d, decimation=0.9, cardinalities=(0, 1, 2, 4, 6), per_pair=3)
    label_directory(d, solver="dp", workers=1, progress=False)
    return d


# --------------------------------------------------------------------------------------
# generator
# --------------------------------------------------------------------------------------


def test_instance_count_matches_enumeration():
    assert instance_count(20) == 99_614_720  # the paper's figure
    assert instance_count(15) == 2**13 * 15 * 14
    assert instance_count(1) == 0
    for n in range(2, 7):
        V = range(n)
        brute = sum(1 for s, d in itertools.permutations(V, 2)
                    for k in range(n - 1) for _ in itertools.combinations([v for v in V if v not in (s, d)], k))
        assert instance_count(n) == brute


def test_generating_everything_gives_C_n(tmp_path):
    # decimation 0, every cardinality, per_pair above every C(n-2, c): the whole space
    G = small_graph()
    m = generate_directory(G, tmp_path / "all", decimation=0.0, cardinalities=range(5), per_pair=100)
    assert m["instances"] == instance_count(5) == m["instance_count_C_n"]
    dd = load_directory(tmp_path / "all")
    assert len({(r.start, r.end, frozenset(r.mandatory)) for r in dd.instances}) == instance_count(5)
    assert m["pairs_short_of_per_pair"]["3"] == 20  # C(3, 3) = 1 < 100 for each of 20 pairs


def test_generator_is_deterministic_and_seeded():
    G = geo()
    a = generate_instances(G, seed=3, per_pair=2)
    b = generate_instances(G, seed=3, per_pair=2)
    c = generate_instances(G, seed=4, per_pair=2)
    assert a == b
    assert [r.id for r in a] != [r.id for r in c]
    assert {(r.start, r.end) for r in a} == {(r.start, r.end) for r in c}  # pairs do not depend on the seed


def test_generator_coverage_and_balance():
    G = scenario("exploration")
    cards = (0, 1, 2, 4, 6, 8, 10)
    recs = generate_instances(G, cardinalities=cards, per_pair=4, seed=0)
    keys = [(r.start, r.end, frozenset(r.mandatory)) for r in recs]
    assert len(set(keys)) == len(keys) and len({r.id for r in recs}) == len(recs)
    pairs = {(s, d) for s, d, _ in kept_pairs(G, 0.9)}
    assert {(r.start, r.end) for r in recs} == pairs
    per = Counter((r.start, r.end, r.cardinality) for r in recs)
    for s, d in pairs:
        for c in cards:
            assert per[(s, d, c)] == (1 if c == 0 else 4)
    for r in recs:
        assert r.cardinality == len(r.mandatory) == len(set(r.mandatory))
        assert r.start not in r.mandatory and r.end not in r.mandatory
    for c in (1, 2, 4, 6, 8, 10):
        freq = Counter(m for r in recs if r.cardinality == c for m in r.mandatory)
        counts = [freq.get(v, 0) for v in G.nodes]
        assert min(counts) > 0
        assert max(counts) - min(counts) <= max(2, 0.1 * max(counts)), (c, sorted(counts))


def test_exhausted_and_oversized_cardinalities():
    G = nx.path_graph([str(i) for i in range(5)])
    nx.set_edge_attributes(G, 1, "weight")
    recs = generate_instances(G, decimation=0.0, cardinalities=(1, 3, 4), per_pair=5)
    per = Counter((r.start, r.end, r.cardinality) for r in recs)
    assert all(per[(s, d, 1)] == 3 for s, d in itertools.permutations(G, 2))  # C(3, 1) < 5: all of them
    assert all(per[(s, d, 3)] == 1 for s, d in itertools.permutations(G, 2))
    assert not any(r.cardinality == 4 for r in recs)  # 4 > n - 2: no instance


def test_decimation_keeps_the_longest_pairs():
    G = geo(8, seed=5)
    D = dict(nx.all_pairs_dijkstra_path_length(G))
    P = 8 * 7
    for dec, want in [(0.9, 6), (0.5, 28), (0.0, 56), (0.99, 1), (0.75, 14)]:
        kept = kept_pairs(G, dec)
        assert len(kept) == want == math.ceil(round((1 - dec) * P, 9))
        ks = {(s, d) for s, d, _ in kept}
        dropped = [D[s][d] for s, d in itertools.permutations(G, 2) if (s, d) not in ks]
        if dropped:
            assert min(D[s][d] for s, d in ks) >= max(dropped)
        assert all(math.isclose(dist, D[s][d]) for s, d, dist in kept)


def test_decimation_ties_follow_node_order():
    G = nx.cycle_graph([str(i) for i in range(6)])  # every node has one antipode at distance 3
    nx.set_edge_attributes(G, 1, "weight")
    kept = kept_pairs(G, 0.9)  # ceil(0.1 * 30) = 3 of the 6 antipodal pairs
    assert [(s, d) for s, d, _ in kept] == [("0", "3"), ("1", "4"), ("2", "5")]


def test_generator_rejects_bad_parameters(tmp_path):
    G = geo(6)
    for kw in [dict(decimation=1.0), dict(decimation=-0.1), dict(cardinalities=(1, -1)),
               dict(cardinalities=()), dict(per_pair=0), dict(cardinalities=(1, 1))]:
        with pytest.raises(DatasetError):
            generate_instances(G, **kw)
    generate_directory(G, tmp_path / "d", cardinalities=(1,))
    with pytest.raises(DatasetError, match="already holds a dataset"):
        generate_directory(G, tmp_path / "d")


# --------------------------------------------------------------------------------------
# labelling
# --------------------------------------------------------------------------------------


def test_labels_table1_and_noop_rerun(labelled):
    dd = load_directory(labelled)
    labs = read_labels(dd)
    assert set(labs.by_id) == {r.id for r in dd.instances} and not labs.duplicates
    rec = next(iter(labs.by_id.values()))
    assert {"id", "status", "cost", "path", "backtracks", "nodes", "time_s", "solver",
            "solver_options", "time_limit"} <= set(rec)
    assert rec["solver"] == "dp" and rec["time_limit"] == 3.0 and rec["solver_options"] == {}
    csv_lines = (labelled / "table1.csv").read_text().splitlines()
    assert csv_lines[0].startswith("cardinality,generated,labelled,optimal")
    rows = {line.split(",")[0]: line.split(",") for line in csv_lines[1:]}
    for c, n in dd.manifest["counts"].items():
        assert int(rows[c][1]) == n == int(rows[c][3])  # dp solves every one optimally
    md = (labelled / "table1.md").read_text()
    assert "| generated |" in md and "| optimally solved |" in md
    again = label_directory(labelled, solver="dp", workers=1, progress=False)
    assert again.labelled == 0 and again.shard is None and again.already == len(dd.instances)


def test_resume_after_kill(tmp_path):
    d = tmp_path / "run"
    generate_directory(scenario("maneuver"), d, decimation=0.9, cardinalities=(4, 6, 8), per_pair=1)
    n = len(load_directory(d).instances)
    assert n == 63
    script = tmp_path / "run_label.py"
    # The run kills itself (its whole process group) from a worker, before the next
    # solve once 8 labels are on disk: mid-flight after the same amount of work on
    # any machine, with no clock to race.
    script.write_text(
        "import dataclasses, os, signal, sys\n"
        "from pathlib import Path\n"
        "from mustpass.data import label_directory\n"
        "from mustpass.solvers.registry import get_solver, register\n"
        "paper = get_solver('paper')\n"
        "labels = Path(sys.argv[1]) / 'labels'\n"
        "def run(inst, *, deadline=None):\n"
        "    if sum(p.read_bytes().count(b'\\n') for p in labels.glob('shard-*.jsonl')) >= 8:\n"
        "        os.killpg(os.getpgrp(), signal.SIGKILL)\n"
        "    return paper.run(inst, deadline=deadline)\n"
        "register(dataclasses.replace(paper, run=run))\n"
        "if __name__ == '__main__':\n"
        "    label_directory(sys.argv[1], solver='paper', time_limit=0.3, workers=2, chunksize=1,"
        " progress=False)\n"
    )
    env = {**os.environ, "PYTHONPATH": str(SRC)}
    proc = subprocess.Popen([sys.executable, str(script), str(d)], env=env, start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)

    def lines_written() -> int:
        return sum(p.read_bytes().count(b"\n") for p in (d / "labels").glob("shard-*.jsonl"))

    try:
        proc.wait(timeout=600)
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    assert proc.returncode == -signal.SIGKILL, proc.stderr.read().decode()[-2000:] if proc.stderr else ""
    first = lines_written()
    assert 8 <= first < n, first
    # a torn write, as a kill in the middle of a line leaves it
    shard = sorted((d / "labels").glob("shard-*.jsonl"))[0]
    with open(shard, "ab") as f:
        f.write(b'{"id": "0123456789abcdef", "stat')
    s = label_directory(d, solver="paper", time_limit=0.3, workers=2, progress=False)
    assert s.already == first and s.already + s.labelled == n and s.torn >= 1 and s.duplicates == 0
    labs = read_labels(d)
    assert set(labs.by_id) == {r.id for r in load_directory(d).instances}
    ids = [json.loads(line)["id"] for p in sorted((d / "labels").glob("shard-*.jsonl"))
           for line in p.read_text().splitlines() if line.endswith("}")]
    assert len(ids) == len(set(ids)) == n  # every instance labelled exactly once
    assert all(r["requested_solver"] == "paper" and r["solver"] == "paper" for r in labs.by_id.values())


def test_duplicate_labels_keep_the_first(labelled, tmp_path):
    d = tmp_path / "dup"
    shutil.copytree(labelled, d)
    shard = sorted((d / "labels").glob("shard-*.jsonl"))[0]
    first = json.loads(shard.read_text().splitlines()[0])
    changed = {**first, "cost": -1}
    (d / "labels" / "shard-99999999999999999999-1-x.jsonl").write_text(json.dumps(changed) + "\n")
    labs = read_labels(d)
    assert labs.duplicates == [first["id"]] and labs.by_id[first["id"]]["cost"] == first["cost"]
    assert label_directory(d, solver="dp", workers=1, progress=False).duplicates == 1


def test_dask_cluster_labels_equal_local_labels(tmp_path):
    G = scenario("exploration")
    a, b = tmp_path / "dask", tmp_path / "local"
    for d in (a, b):
        generate_directory(G, d, decimation=0.95, cardinalities=(1, 4, 8), per_pair=2)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        s = label_directory(a, solver="dp", scheduler=cluster.scheduler_address, chunksize=8, progress=False)
    assert s.labelled == s.total == 24 * 3 * 2  # ceil(0.05 * 462) pairs
    label_directory(b, solver="dp", workers=1, progress=False)
    la, lb = read_labels(a).by_id, read_labels(b).by_id

    def strip(r):
        return {k: v for k, v in r.items() if k != "time_s"}

    assert set(la) == set(lb) and all(strip(la[i]) == strip(lb[i]) for i in la)
    assert (a / "table1.md").read_text() == (b / "table1.md").read_text()


def test_label_rejects_bad_settings(labelled, tmp_path):
    with pytest.raises(MustpassError, match="unknown solver"):
        label_directory(labelled, solver="nope", progress=False)
    with pytest.raises(MustpassError, match="no option|does not take option"):
        label_directory(labelled, solver="dp", workers=1, progress=False, bogus=1)
    with pytest.raises(DatasetError, match="already has labels"):
        label_directory(labelled, solver="bnb", workers=1, progress=False)
    with pytest.raises(DatasetError, match="workers"):
        label_directory(labelled, solver="dp", workers=0, progress=False)
    with pytest.raises(DatasetError, match="scheduler"):
        label_directory(labelled, solver="dp", scheduler="localhost", progress=False)


# --------------------------------------------------------------------------------------
# Lemma 1 and the dataset
# --------------------------------------------------------------------------------------


def test_lemma_split_definition():
    # a walk that comes back through its start and passes d before the end
    out = lemma_split(["s", "a", "s", "d", "b", "d"], ["a", "b", "d"], root_id="r", solver="dp")
    assert [(x.start, x.end, x.mandatory, x.target, x.depth) for x in out] == [
        ("s", "d", ("a", "b", "d"), "a", 0),
        ("a", "d", ("b", "d"), "s", 1),
        ("s", "d", ("b", "d"), "d", 2),
        ("d", "d", ("b",), "b", 3),
        ("b", "d", (), "d", 4),
    ]
    assert all(x.root_id == "r" and x.solver == "dp" for x in out)
    assert lemma_split(["d"], []) == []


def test_lemma1_children_are_optimal(labelled):
    dd = load_directory(labelled)
    G = dd.graph
    cg = mustpass.compile_graph(G)
    labs = read_labels(dd).by_id
    checked = 0
    for rec in dd.instances[::7]:
        lab = labs[rec.id]
        assert lab["status"] == "optimal"
        path = lab["path"]
        for smp in lemma_split(path, rec.mandatory):
            child = mustpass.solve(cg, smp.start, smp.end, smp.mandatory, solver="dp")
            assert child.status.value == "optimal"
            assert math.isclose(walk_cost(G, path[smp.depth:]), child.cost), (rec, smp)
            # the target starts an optimal walk: one step plus the optimum from there
            rest = [m for m in smp.mandatory if m != smp.target]
            after = mustpass.solve(cg, smp.target, smp.end, rest, solver="dp")
            assert math.isclose(G[smp.start][smp.target]["weight"] + after.cost, child.cost)
            checked += 1
    assert checked > 50


@pytest.mark.parametrize("split", ["root", "paper"])
def test_build_dataset(labelled, tmp_path, split):
    out = tmp_path / f"{split}.parquet"
    card = build_dataset(labelled, out, split=split, seed=1)
    t = read_dataset(out)
    assert t.column_names == ["start", "end", "mandatory", "target", "optimal", "root_id", "depth", "solver",
                              "split"]
    for col in ("mandatory", "optimal"):
        mtype = t.schema.field(col).type
        assert pa.types.is_list(mtype) and pa.types.is_string(mtype.value_type)
    rows = t.to_pylist()
    N = len(rows)
    c = card["counts"]
    dd = load_directory(labelled)
    labs = read_labels(dd).by_id
    assert c["roots"] == len(dd.instances)
    assert c["samples_before_dedup"] == sum(len(labs[r.id]["path"]) - 1 for r in dd.instances)
    assert c["samples"] == N == c["samples_before_dedup"] - c["duplicates_removed"] - c["conflicts"]
    assert c["duplicates_removed"] > 0 and c["held_out"] == 0
    keys = [(r["start"], r["end"], frozenset(r["mandatory"])) for r in rows]
    assert len(set(keys)) == N  # no instance twice, so none on two sides
    assert all(r["target"] in r["optimal"] for r in rows)
    assert any(len(r["optimal"]) > 1 for r in rows)  # ties exist
    n = {side: sum(r["split"] == side for r in rows) for side in ("train", "val", "test")}
    assert sum(n.values()) == N and {side: c[side] for side in n} == n
    val_share, test_share = (0.15, 0.15) if split == "root" else (0.0, 0.2)
    assert abs(n["test"] - test_share * N) <= 1 and abs(n["val"] - val_share * N) <= 1
    sides = {}
    for r in rows:
        sides.setdefault(r["root_id"], set()).add(r["split"])
    several = sum(len(s) >= 2 for s in sides.values())
    if split == "root":
        assert several == 0
    else:
        assert several > 0  # the leak the root split avoids
    assert card["split"] == {**card["split"], "kind": split, "seed": 1, "test_share": test_share,
                             "val_share": val_share}
    assert card["graph_hash"] == dd.manifest["graph_hash"] and card["graph_id"] == "maneuver"
    assert card["generator"]["per_pair"] == 3
    assert card["labelling"]["requested_solver"] == "dp" and card["labelling"]["time_limit"] == 3.0
    assert read_card(out) == card == json.loads(out.with_suffix(".card.json").read_text())
    assert {r["depth"] for r in rows} >= {0, 1} and all(r["solver"] == "dp" for r in rows)
    for side in ("train", "val", "test"):
        assert len(read_dataset(out, side)) == n[side]
    # same seed, same bytes of content; another seed, another order
    again = build_dataset(labelled, tmp_path / "again.parquet", split=split, seed=1)
    assert read_dataset(tmp_path / "again.parquet").to_pylist() == rows and again["counts"] == c
    build_dataset(labelled, tmp_path / "other.parquet", split=split, seed=2)
    assert read_dataset(tmp_path / "other.parquet").to_pylist() != rows


def test_optimal_column_is_exact(labelled, tmp_path):
    """Every stored optimal set against exact solves of each neighbour (dp)."""
    out = tmp_path / "d.parquet"
    build_dataset(labelled, out)
    G = load_directory(labelled).graph
    cg = mustpass.compile_graph(G)
    for r in read_dataset(out).to_pylist()[::23]:
        here = mustpass.solve(cg, r["start"], r["end"], r["mandatory"], solver="dp").cost
        want = [v for v in G.neighbors(r["start"])
                if math.isclose(G[r["start"]][v]["weight"] + mustpass.solve(
                    cg, v, r["end"], [m for m in r["mandatory"] if m != v], solver="dp").cost, here, rel_tol=1e-9)]
        assert sorted(r["optimal"], key=int) == sorted(want, key=int)


def test_three_way_split_never_shares_a_root(tmp_path):
    d = tmp_path / "big"
    generate_directory(scenario("exploration"), d, count=400, cardinalities=range(1, 8), seed=4)
    for val, test in [(0.15, 0.15), (0.3, 0.1), (0.0, 0.5)]:
        card = build_dataset(d, d / "x.parquet", walks="oracle", val_share=val, test_share=test, seed=int(val * 10))
        rows = read_dataset(d / "x.parquet").to_pylist()
        sides = {}
        for r in rows:
            sides.setdefault(r["root_id"], set()).add(r["split"])
        assert all(len(s) == 1 for s in sides.values())
        N = len(rows)
        c = card["counts"]
        assert abs(c["val"] - val * N) <= 1 and abs(c["test"] - test * N) <= 1
    with pytest.raises(DatasetError, match="at most 1"):
        build_dataset(d, d / "y.parquet", walks="oracle", val_share=0.6, test_share=0.5)


def test_oracle_walks_and_holdout(tmp_path):
    from mustpass.data import Holdout, dataset_keys, exact_dataset, fresh_test_set
    from mustpass.data.oracle import fresh_instances

    G = scenario("maneuver")
    d = tmp_path / "exact"
    hold = (Holdout("longest", 60, (1, 3), 7), Holdout("all", 40, (1, 10), 8))
    card = exact_dataset(G, d, 600, graph_id="maneuver", cardinalities=range(1, 4), holdout=hold, seed=3)
    assert card["labelling"]["requested_solver"] == "oracle-dp" and card["walks"] == "oracle"
    assert card["counts"]["roots"] == 600 and card["counts"]["held_out"] > 0
    assert card["holdout"][0] == {"pairs": "longest", "n": 60, "k_range": [1, 3], "seed": 7}
    rows = read_dataset(d / "data.parquet").to_pylist()
    assert all(r["solver"] == "oracle-dp" and r["target"] in r["optimal"] for r in rows)
    keys = dataset_keys(d / "data.parquet")
    fresh = fresh_test_set(d / "data.parquet", "longest")
    # the held-out instances come back, and none is a sample of the dataset
    assert [x.key for x in fresh] == [x.key for x in fresh_instances(G, 60, "longest", (1, 3), 7)]
    assert not keys & {x.key for x in fresh}
    assert len(fresh_test_set(d / "data.parquet", "all")) == 40
    # |M| = 1 on the paper's pairs has only 13 * 21 instances: without the holdout the
    # 600 roots and their children would leave few of them fresh
    m = json.loads((d / "manifest.json").read_text())
    assert m["generator"]["count"] == 600 and m["generator"]["sampler"] == "uniform-distinct/v1"


def test_reads_format_1_datasets(labelled, tmp_path):
    import pyarrow.parquet as pq

    out = tmp_path / "new.parquet"
    build_dataset(labelled, out, split="paper")
    old = pq.read_table(out).drop_columns(["optimal"])
    pq.write_table(old, tmp_path / "old.parquet")
    t = read_dataset(tmp_path / "old.parquet")
    assert t.column_names[4] == "optimal"
    assert all(r["optimal"] == [r["target"]] for r in t.to_pylist())
    assert len(read_dataset(tmp_path / "old.parquet", "val")) == 0
    with pytest.raises(DatasetError, match="split must be"):
        read_dataset(out, "validation")


def test_dataset_conflicts_keep_one_target(tmp_path):
    d = tmp_path / "ties"
    G = small_graph()
    generate_directory(G, d, decimation=0.0, cardinalities=(0, 1), per_pair=10)
    dd = load_directory(d)
    by_key = {(r.start, r.end, r.mandatory): r for r in dd.instances}
    root, other = by_key[("a", "d", ())], by_key[("e", "d", ("a",))]
    # two optimal walks of the tie: the root says b, the other root's child at a says c
    lines = []
    for rec, path in [(root, ["a", "b", "d"]), (other, ["e", "a", "c", "d"])]:
        lines.append({"id": rec.id, "status": "optimal", "cost": walk_cost(G, path), "lower_bound": None,
                      "path": path, "nodes": 0, "backtracks": 0, "time_s": 0.0, "solver": "dp",
                      "requested_solver": "dp", "solver_options": {}, "time_limit": 3.0, "message": ""})
    (d / "labels").mkdir()
    (d / "labels" / "shard-00000000000000000001-1-hand.jsonl").write_text(
        "".join(json.dumps(x) + "\n" for x in lines))
    label_directory(d, solver="dp", workers=1, progress=False)
    card = build_dataset(d, d / "data.parquet")
    assert card["counts"]["conflicts"] >= 1 and card["counts"]["conflicting_instances"] >= 1
    rows = read_dataset(d / "data.parquet").to_pylist()
    hits = [r for r in rows if (r["start"], r["end"], r["mandatory"]) == ("a", "d", [])]
    assert len(hits) == 1
    # the kept one is the first occurrence: roots in file order, then by depth
    labs = read_labels(d).by_id
    firsts = [(rec.id, smp.target) for rec in dd.instances for smp in lemma_split(labs[rec.id]["path"], rec.mandatory)
              if (smp.start, smp.end, smp.mandatory) == ("a", "d", ())]
    assert (hits[0]["root_id"], hits[0]["target"]) == firsts[0]
    assert {t for _, t in firsts} == {"b", "c"}


# --------------------------------------------------------------------------------------
# malformed and foreign directories
# --------------------------------------------------------------------------------------


def _fresh(labelled: Path, tmp_path: Path, name: str) -> Path:
    d = tmp_path / name
    shutil.copytree(labelled, d)
    return d


def test_rejects_malformed_directories(labelled, tmp_path):
    with pytest.raises(DatasetError, match="not a directory"):
        load_directory(tmp_path / "missing")
    (tmp_path / "empty").mkdir()
    with pytest.raises(DatasetError, match="no manifest.json"):
        load_directory(tmp_path / "empty")

    d = _fresh(labelled, tmp_path, "foreign")
    m = json.loads((d / "manifest.json").read_text())
    (d / "manifest.json").write_text(json.dumps({**m, "format": "someone-else"}))
    with pytest.raises(DatasetError, match="format"):
        load_directory(d)
    (d / "manifest.json").write_text(json.dumps({**m, "format_version": 99}))
    with pytest.raises(DatasetError, match="format_version 99"):
        label_directory(d, solver="dp", workers=1, progress=False)
    (d / "manifest.json").write_text("{not json")
    with pytest.raises(DatasetError, match="not valid JSON"):
        load_directory(d)

    d = _fresh(labelled, tmp_path, "graph")
    g = json.loads((d / "graph.json").read_text())
    g["links"][0]["weight"] += 1
    (d / "graph.json").write_text(json.dumps(g))
    with pytest.raises(DatasetError, match="graph hash"):
        build_dataset(d, tmp_path / "x.parquet")

    d = _fresh(labelled, tmp_path, "instances")
    lines = (d / "instances.jsonl").read_text().splitlines()
    (d / "instances.jsonl").write_text("\n".join([lines[0], lines[1][:20], *lines[2:]]) + "\n")
    with pytest.raises(DatasetError, match=r"instances.jsonl:2: corrupt line"):
        load_directory(d)
    bad = json.loads(lines[1])
    bad["start"] = "nowhere"
    (d / "instances.jsonl").write_text("\n".join([lines[0], json.dumps(bad), *lines[2:]]) + "\n")
    with pytest.raises(DatasetError, match="not in graph.json"):
        load_directory(d)
    bad = json.loads(lines[1])
    bad["mandatory"] = bad["mandatory"][:-1]
    bad["cardinality"] -= 1
    (d / "instances.jsonl").write_text("\n".join([lines[0], json.dumps(bad), *lines[2:]]) + "\n")
    with pytest.raises(DatasetError, match="does not match"):
        load_directory(d)

    d = _fresh(labelled, tmp_path, "labels")
    shard = sorted((d / "labels").glob("shard-*.jsonl"))[0]
    rec = json.loads(shard.read_text().splitlines()[0])
    extra = d / "labels" / "shard-99999999999999999999-1-y.jsonl"
    extra.write_text(json.dumps({**rec, "id": "ffffffffffffffff"}) + "\n")
    with pytest.raises(DatasetError, match="not an instance"):
        read_labels(d)
    extra.write_text("garbage\n" + json.dumps(rec) + "\n")
    with pytest.raises(DatasetError, match="corrupt label line"):
        build_dataset(d, tmp_path / "y.parquet")
    extra.write_text(json.dumps({"id": rec["id"]}) + "\n")
    with pytest.raises(DatasetError, match="not a label object"):
        read_labels(d)

    with pytest.raises(DatasetError, match="no optimally solved"):
        d = tmp_path / "unlabelled"
        generate_directory(geo(6), d, cardinalities=(1,))
        build_dataset(d, tmp_path / "z.parquet")
    with pytest.raises(DatasetError, match="split"):
        build_dataset(labelled, tmp_path / "w.parquet", split="random")
    with pytest.raises(DatasetError, match="not a mustpass dataset|no such"):
        read_dataset(tmp_path / "nothing.parquet")


# --------------------------------------------------------------------------------------
# CLI
# --------------------------------------------------------------------------------------


def test_cli_pipeline(tmp_path, capsys):
    d = tmp_path / "cli"
    assert cli("generate", "maneuver", "--out", d, "--decimation", "0.95", "--cardinalities", "0,2,4",
               "--per-pair", "2", "--seed", "5") == 0
    out = capsys.readouterr().out
    assert "instances of maneuver" in out
    m = json.loads((d / "manifest.json").read_text())
    assert m["generator"] == {**m["generator"], "decimation": 0.95, "cardinalities": [0, 2, 4],
                              "per_pair": 2, "seed": 5}
    assert cli("label", d, "--solver", "dp", "--workers", "1") == 0
    out, err = capsys.readouterr()
    assert "| optimally solved |" in out and (d / "table1.csv").is_file()
    assert "labelling" in err and "optimal" in err  # the progress bar
    assert cli("dataset", d, "--out", d / "data.parquet", "--split", "paper", "--seed", "3") == 0
    assert "samples from" in capsys.readouterr().out
    assert read_card(d / "data.parquet")["split"]["kind"] == "paper"
    big = tmp_path / "big"
    assert cli("generate", "exploration", "--out", big, "--count", "300", "--cardinalities", "1-4,6",
               "--all-pairs-share", "0.5") == 0
    m = json.loads((big / "manifest.json").read_text())
    assert m["instances"] == 300 and m["generator"]["cardinalities"] == [1, 2, 3, 4, 6]
    assert 0 < m["generator"]["instances_from_kept_pairs"] < 300
    assert cli("dataset", big, "--out", big / "data.parquet", "--oracle", "--holdout", "50") == 0
    assert "val" in capsys.readouterr().out
    card = read_card(big / "data.parquet")
    assert card["split"]["val_share"] == 0.15 and [h["n"] for h in card["holdout"]] == [50, 50]
    g = tmp_path / "g.json"
    mustpass.write_graph(geo(7), g)
    assert cli("generate", g, "--out", tmp_path / "file", "--cardinalities", "1") == 0


def test_cli_bad_input_raises_mustpass_errors(tmp_path):
    with pytest.raises(MustpassError):
        cli("generate", "maneuver", "--out", tmp_path / "a", "--cardinalities", "1,x")
    with pytest.raises(MustpassError):
        cli("generate", "no-such-graph-or-file", "--out", tmp_path / "b")
    with pytest.raises(MustpassError):
        cli("label", tmp_path / "nothing-here", "--no-progress")
    with pytest.raises(MustpassError):
        cli("dataset", tmp_path / "nothing-here")


def test_sample_instances_uniform_and_exhaustive():
    from mustpass.data import sample_instances

    G = small_graph()  # 5 nodes: every pair reachable, |V_sd| = 3
    recs = sample_instances(G, 10_000, decimation=0.0, cardinalities=(1, 2), seed=2)
    assert len(recs) == 20 * (3 + 3)  # the whole space, each instance once
    assert len({r.id for r in recs}) == len(recs)
    assert all(r.start not in r.mandatory and r.end not in r.mandatory for r in recs)
    again = sample_instances(G, 50, decimation=0.0, cardinalities=(1, 2), seed=2)
    assert again == recs[:50]  # a prefix of the same stream
    with pytest.raises(DatasetError, match="count"):
        sample_instances(G, 0)
    with pytest.raises(DatasetError, match="all_pairs_share"):
        sample_instances(G, 5, all_pairs_share=2.0)
