"""The general probe: graph families, the multi-graph dataset, one model for every graph."""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import networkx as nx
import numpy as np
import pytest

import mustpass
from mustpass.data.oracle import fresh_instances, rule_towards_end, score_ordering
from mustpass.errors import MustpassError
from mustpass.families import (
    FAMILIES,
    HELD_OUT_FAMILIES,
    TRAIN_FAMILIES,
    family_graph,
    general_dataset,
    graph_suite,
    read_graphs,
)
from mustpass.scenarios import graph_hash, scenario

import _oracle

# --------------------------------------------------------------------------------------
# families (no torch)
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("family", sorted(FAMILIES))
def test_family_graphs_are_connected_seeded_and_integral(family: str) -> None:
    for n, seed in ((10, 0), (45, 1)):
        G = family_graph(family, n, seed)
        assert 4 <= G.number_of_nodes() <= n
        assert (nx.is_strongly_connected(G) if G.is_directed() else nx.is_connected(G))
        assert sorted(G.nodes, key=int) == [str(i) for i in range(G.number_of_nodes())]
        assert all(isinstance(w, int) and w >= 1 for *_, w in G.edges(data="weight"))
        assert all("x" in G.nodes[v] and "y" in G.nodes[v] for v in G)
        assert graph_hash(family_graph(family, n, seed)) == graph_hash(G)  # reproducible
    assert graph_hash(family_graph(family, 45, 1)) != graph_hash(family_graph(family, 45, 2))


def test_unknown_family_and_tiny_size_are_refused() -> None:
    with pytest.raises(MustpassError, match="unknown graph family"):
        family_graph("lattice", 20)
    with pytest.raises(MustpassError, match="n >= 4"):
        family_graph("grid", 3)
    assert not set(TRAIN_FAMILIES) & set(HELD_OUT_FAMILIES)


def test_graph_suite_ids_sizes_and_seeds() -> None:
    a = graph_suite(["terrain", "knn"], 3, (12, 20), seed=4)
    assert [g.graph_id for g in a] == ["terrain-0000", "terrain-0001", "terrain-0002", "knn-0000", "knn-0001", "knn-0002"]
    assert all(12 <= g.n <= 20 and g.graph.number_of_nodes() <= g.n for g in a)
    b = graph_suite(["terrain", "knn"], 3, (12, 20), seed=5)
    assert {graph_hash(g.graph) for g in a}.isdisjoint(graph_hash(g.graph) for g in b)


def test_general_dataset_splits_by_graph_with_exact_labels(tmp_path) -> None:
    import pyarrow.parquet as pq

    card = general_dataset(tmp_path, families=("grid", "geometric"), count=10, n_range=(8, 14), roots=5,
                           child_share=0.5, seed=3)
    assert card["graphs"] == {"train": 16, "val": 2, "test": 2}
    t = pq.read_table(tmp_path / "data.parquet").to_pylist()
    graphs = read_graphs(tmp_path)
    side_of = {}
    for r in t:
        assert side_of.setdefault(r["graph_id"], r["split"]) == r["split"]  # one side per graph
    assert set(side_of) == set(graphs)
    for r in t[:40]:
        G = graphs[r["graph_id"]]
        assert r["target"] in r["optimal"]
        assert sorted(r["optimal"]) == sorted(str(v) for v in _oracle.optimal_next(G, r["start"], r["end"],
                                                                                   r["mandatory"]))
    assert sum(r["depth"] == 0 for r in t) == card["roots"] == 20 * 5


# --------------------------------------------------------------------------------------
# the general model (torch)
# --------------------------------------------------------------------------------------

torch_only = pytest.mark.torch


@pytest.fixture(scope="module")
def general():
    pytest.importorskip("torch")
    import torch

    torch.set_num_threads(1)
    from mustpass.learn import load_model

    return load_model("general", scenario("maneuver"))  # shipped with the package: must load


def _instances(G: nx.Graph, count: int, seed: int = 0):
    from mustpass.problem import make_instance

    cg = mustpass.compile_graph(G)
    return cg, [make_instance(cg, x.start, x.end, list(x.mandatory))
                for x in fresh_instances(cg, count, "all", (1, 6), seed=seed)]


@torch_only
def test_head_ranks_only_the_out_neighbours_of_the_start(general) -> None:
    G = family_graph("geometric", 30, seed=11)
    D = nx.DiGraph(G) if not G.is_directed() else G
    # one-way arcs: keep strong connectivity, so out- and in-neighbours differ
    for u, v in list(D.edges)[::5]:
        D.remove_edge(u, v)
        if not nx.is_strongly_connected(D):
            D.add_edge(u, v, weight=G[u][v]["weight"] if not G.is_directed() else 1)
    cg, insts = _instances(D, 20)
    P = general.probabilities_batch(insts)
    for inst, p in zip(insts, P):
        out = set(cg.csr.indices[cg.csr.indptr[inst.start]:cg.csr.indptr[inst.start + 1]].tolist())
        assert set(np.flatnonzero(p > 0).tolist()) <= out
        assert p[sorted(out)].sum() == pytest.approx(1.0)
        assert np.all(np.delete(p, sorted(out)) == 0)


@torch_only
def test_permuting_node_ids_does_not_change_the_ranking(general) -> None:
    G = family_graph("terrain", 35, seed=2)
    rng = np.random.default_rng(0)
    perm = dict(zip(G.nodes, (f"n{i}" for i in rng.permutation(G.number_of_nodes()))))
    H = nx.Graph()
    H.add_nodes_from(sorted(perm.values(), key=lambda _: rng.random()))  # another insertion order too
    H.add_weighted_edges_from((perm[u], perm[v], w) for u, v, w in G.edges(data="weight"))
    cg, insts = _instances(G, 25, seed=1)
    ch = mustpass.compile_graph(H)
    from mustpass.problem import make_instance

    for inst in insts:
        x = [cg.nodes[inst.start], cg.nodes[inst.end], [cg.nodes[m] for m in inst.mandatory]]
        p = general.probabilities(inst)
        q = general.probabilities(make_instance(ch, perm[x[0]], perm[x[1]], [perm[m] for m in x[2]]))
        by_id_p = {cg.nodes[i]: p[i] for i in range(cg.n)}
        by_id_q = {ch.nodes[i]: q[i] for i in range(ch.n)}
        assert all(abs(by_id_p[v] - by_id_q[perm[v]]) < 1e-5 for v in G)


@torch_only
def test_shipped_model_ranks_a_graph_it_never_saw_and_per_graph_models_still_refuse(general) -> None:
    from mustpass.learn import GCNRootOrdering, load_model

    G = family_graph("waxman", 60, seed=123)  # a held-out family
    model = load_model("general", G)
    assert model.meta["scope"] == "any graph"
    cg, insts = _instances(G, 10)
    for inst in insts:
        p = model.probabilities(inst)
        assert p.shape == (cg.n,) and p.sum() == pytest.approx(1.0)
    inst = insts[0]
    out = cg.csr.indices[cg.csr.indptr[inst.start]:cg.csr.indptr[inst.start + 1]].tolist()
    ranked = GCNRootOrdering(model).rank(inst, inst.start, list(inst.mandatory), out)
    p = model.probabilities(inst)
    assert sorted(ranked) == sorted(out) and len(out) >= 2  # every candidate, once
    assert [float(p[v]) for v in ranked] == sorted((float(p[v]) for v in out), reverse=True)  # most probable first
    # a per-graph model keeps refusing another graph
    from mustpass.learn import ModelError

    per_graph = Path(__file__).resolve().parents[1] / "results" / "models" / "maneuver"
    assert load_model(per_graph, scenario("maneuver")).meta.get("scope") is None
    with pytest.raises(ModelError, match="hash"):
        load_model(per_graph, scenario("exploration"))
    with pytest.raises(ModelError, match="per-graph"):
        from mustpass.learn import load_general

        load_general(per_graph)


@torch_only
def test_short_training_on_two_tiny_families_beats_towards_end_on_held_out_graphs(tmp_path) -> None:
    pytest.importorskip("torch")
    import torch

    torch.set_num_threads(1)
    from mustpass.learn.general import train_general
    from mustpass.learn.model import MPNNConfig
    from mustpass.learn.train import model_ranking

    general_dataset(tmp_path / "data", families=("grid", "geometric"), count=12, n_range=(10, 16), roots=8,
                    child_share=0.3, seed=0)
    model = train_general(tmp_path / "data", tmp_path / "model", model_config=MPNNConfig(hidden=16, layers=2, attention=1),
                          epochs=3, max_steps=60, eval_every=30, patience=5, progress=False)
    model_hits = rule_hits = n = 0
    for g in graph_suite(["knn"], 6, (10, 16), seed=9):  # a family neither seen nor trained on
        xs = fresh_instances(g.graph, 20, "longest", (2, 6), seed=1)
        n += len(xs)
        model_hits += score_ordering(model_ranking(model, g.graph, xs), xs)["top1"] * len(xs)
        rule_hits += score_ordering(rule_towards_end(g.graph), xs)["top1"] * len(xs)
    assert n >= 60
    assert model_hits / n > rule_hits / n + 0.1, (model_hits / n, rule_hits / n)


@torch_only
def test_training_keeps_the_untrained_network_when_no_step_beats_it_on_validation(tmp_path) -> None:
    """The untrained ``mpnn`` *is* the local-search rule (its correction starts at zero),
    and the fit validates it before the first step: a training run that only makes it
    worse on the validation roots (here: a learning rate far too large) returns it."""
    pytest.importorskip("torch")
    import torch

    torch.set_num_threads(1)
    from mustpass.learn.general import train_general
    from mustpass.learn.model import MPNNConfig, build_net
    from mustpass.learn.train import local_search_ranking, model_ranking

    general_dataset(tmp_path / "data", families=("terrain",), count=10, n_range=(10, 14), roots=8,
                    child_share=0.3, seed=0)
    G = family_graph("walls", 16, 4)
    xs = fresh_instances(G, 30, "longest", (2, 6), seed=2)
    rule = local_search_ranking(G, xs)
    torch.manual_seed(0)
    fresh = build_net(MPNNConfig(hidden=16, layers=2, attention=1), 0)
    assert all(float(p.detach().abs().sum()) == 0.0 for p in fresh.head[-1].parameters())
    model = train_general(tmp_path / "data", tmp_path / "model", model_config=MPNNConfig(hidden=16, layers=2, attention=1),
                          epochs=2, lr=5.0, max_steps=12, eval_every=3, patience=10, progress=False)
    best = model.meta["training"]["best_val"]
    assert best["step"] == 0 and model.meta["training"]["steps"] >= 6
    ranked = model_ranking(model, G, xs)
    assert [ranked(x)[0] for x in xs] == [rule(x)[0] for x in xs]
    rows = (tmp_path / "model" / "curves.csv").read_text().splitlines()
    assert rows[0].endswith("val_roots_accuracy") and rows[1].startswith("0,")


@torch_only
def test_probing_with_the_general_model_never_changes_the_optimum(general) -> None:
    from mustpass.learn import GCNRolloutOrdering, GCNRootOrdering

    for family, seed in (("terrain", 5), ("knn", 6)):
        G = family_graph(family, 18, seed)
        for x in itertools.islice(fresh_instances(G, 4, "longest", (3, 5), seed=seed), 4):
            want = mustpass.solve(G, x.start, x.end, list(x.mandatory), solver="dp").cost
            got = mustpass.solve(G, x.start, x.end, list(x.mandatory), solver="paper", time_limit=30,
                                 ordering=GCNRootOrdering(general))
            assert got.status.value == "optimal" and got.cost == pytest.approx(want)
            bnb = mustpass.solve(G, x.start, x.end, list(x.mandatory), solver="bnb",
                                 ordering=GCNRolloutOrdering(general))
            assert bnb.cost == pytest.approx(want)


@torch_only
def test_cli_gcn_ordering_without_model_uses_the_shipped_general_model(general, capsys) -> None:
    from mustpass.cli import main

    argv = ["solve", "exploration", "--start", "0", "--end", "21", "--mandatory", "3,7,11,15", "--json"]
    assert main([*argv, "--solver", "dp"]) == 0
    want = json.loads(capsys.readouterr().out)["cost"]
    for solver in ("paper", "bnb"):
        assert main([*argv, "--solver", solver, "--ordering", "gcn", "--time-limit", "60"]) == 0
        got = json.loads(capsys.readouterr().out)
        assert got["status"] == "optimal" and got["cost"] == pytest.approx(want)


@torch_only
def test_cli_train_general_writes_a_model_for_any_graph(tmp_path, capsys) -> None:
    from mustpass.cli import main
    from mustpass.learn import load_model
    from mustpass.problem import make_instance

    general_dataset(tmp_path / "data", families=("grid",), count=6, n_range=(8, 12), roots=4,
                    child_share=0.3, seed=0)
    small = general_dataset(tmp_path / "small", families=("terrain",), count=10, n_range=(6, 9), roots=4,
                            child_share=0.3, seed=1)
    out = tmp_path / "model"
    assert main(["train", str(tmp_path / "data"), "--general", "--out", str(out), "--max-steps", "3",
                 "--epochs", "1", "--no-progress"]) == 0
    text = capsys.readouterr().out
    assert "general model written to" in text and "nearest_mandatory" in text
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["scope"] == "any graph" and cfg["training"]["max_steps"] == 3
    assert "cards" not in cfg["dataset"]
    # two datasets are pooled: every graph of both, on the side its own dataset gave it
    pooled = tmp_path / "pooled"
    assert main(["train", str(tmp_path / "data"), str(tmp_path / "small"), "--general", "--out", str(pooled),
                 "--max-steps", "4", "--eval-every", "2", "--epochs", "1", "--no-progress"]) == 0
    capsys.readouterr()
    both = json.loads((pooled / "config.json").read_text())
    first = json.loads((tmp_path / "data" / "card.json").read_text())
    assert [c["settings"]["seed"] for c in both["dataset"]["cards"]] == [0, 1]
    assert both["training"]["eval_every"] == 2
    for side in ("train", "val", "test"):
        assert both["dataset"]["graphs"][side] == first["graphs"][side] + small["graphs"][side]
    # several datasets train only the general model
    assert main(["train", str(tmp_path / "data"), str(tmp_path / "small"), "--out", str(tmp_path / "x")]) == 2
    assert "pooled only with --general" in capsys.readouterr().err
    G = family_graph("knn", 14, 3)  # a graph of a family it never saw
    x = next(iter(fresh_instances(G, 1, "longest", (2, 3), seed=0)))
    inst = make_instance(G, x.start, x.end, list(x.mandatory))
    p = load_model(out, G).probabilities(inst)
    ids = inst.graph.nodes
    support = {ids[i] for i in np.flatnonzero(p > 0)}
    assert support <= set(G.neighbors(x.start)) and p.sum() == pytest.approx(1.0, abs=1e-5)
    # the paper's |V|-wide architecture and a Parquet file are refused, in one line, before training
    assert main(["train", str(tmp_path / "data"), "--general", "--out", str(out), "--arch", "paper"]) == 2
    assert main(["train", str(tmp_path / "data" / "data.parquet"), "--general", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "--arch paper" in err and "dataset directory" in err


@torch_only
def test_a_loaded_model_has_its_inference_kernels_loaded() -> None:
    """``load_model`` warms the model up: in a fresh process, the numba kernels of the
    inference path are loaded with the model, not inside the first solve's limit."""
    import subprocess
    import sys

    code = ("import sys; from mustpass.learn import load_model; from mustpass.scenarios import scenario; "
            "load_model('general', scenario('maneuver')); "
            "from mustpass._kernels import KERNEL_LOAD_S; "
            "print(sorted(k for k in KERNEL_LOAD_S if k.startswith('learn.')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "['learn.features_kernel', 'learn.mpnn_kernel']"


def test_the_module_command_runs_without_a_second_copy_of_itself() -> None:
    """``python -m mustpass.learn.general`` (the former dataset and train command) runs
    with no runpy warning: ``mustpass.learn`` takes the general model's names from the
    modules that define them, never importing this one."""
    import subprocess
    import sys

    pytest.importorskip("torch")
    out = subprocess.run([sys.executable, "-W", "error::RuntimeWarning", "-m", "mustpass.learn.general", "--help"],
                         capture_output=True, text=True)
    assert out.returncode == 0 and "dataset" in out.stdout, out.stderr
    assert "RuntimeWarning" not in out.stderr
    import mustpass.learn as learn

    assert learn.GENERAL_DIR.name == "general" and callable(learn.load_general)
