"""mustpass.learn: features, the probe network, training, loading, the learned ordering."""

from __future__ import annotations

import csv
import json
import shutil
from pathlib import Path
from types import SimpleNamespace

import networkx as nx
import numpy as np
import pytest

torch = pytest.importorskip("torch")

import mustpass  # noqa: E402
from mustpass.data import read_dataset  # noqa: E402
from mustpass.errors import MustpassError  # noqa: E402
from mustpass.learn import (  # noqa: E402
    GCNRolloutOrdering,
    GCNRootOrdering,
    GraphInputs,
    ModelConfig,
    ModelError,
    MPNNConfig,
    ProbeGCN,
    ProbeMPNN,
    batch_logits,
    edge_affinity,
    edge_index_weight,
    gcn_operator,
    instance_features,
    load_model,
    normalize_adjacency,
    node_features,
    probe_graph,
    set_loss,
    train,
)
from mustpass.learn.features import instance_tensors  # noqa: E402
from mustpass.problem import make_instance  # noqa: E402
from mustpass.scenarios import scenario  # noqa: E402

from _pipeline import maneuver_dataset  # noqa: E402

pytestmark = pytest.mark.torch

torch.set_num_threads(1)  # the machine is shared; the nets are tiny


def _tiny() -> nx.Graph:
    G = nx.Graph()
    G.add_weighted_edges_from([("a", "b", 2.0), ("b", "c", 4.0), ("a", "c", 8.0), ("c", "d", 2.0)])
    return G


# --------------------------------------------------------------------------------------
# features
# --------------------------------------------------------------------------------------


def test_instance_features_rows_follow_graph_order() -> None:
    G = _tiny()
    inst = make_instance(G, "b", "d", ["a", "d", "b"])
    x = instance_features(inst)
    assert x.shape == (4, 3) and x.dtype == np.float32
    # rows a, b, c, d; the mandatory d and b are the end and start, not marked mandatory
    assert x.tolist() == [[0, 0, 1], [1, 0, 0], [0, 0, 0], [0, 1, 0]]


def test_normalisation_matches_hand_computed_rule() -> None:
    G = _tiny()
    A = edge_affinity(G)
    # w_min / w: a-b 2 -> 1, b-c 4 -> 0.5, a-c 8 -> 0.25, c-d 2 -> 1
    expect_A = np.array([[0, 1, 0.25, 0], [1, 0, 0.5, 0], [0.25, 0.5, 0, 1], [0, 0, 1, 0]])
    np.testing.assert_allclose(A, expect_A)
    At = expect_A + np.eye(4)
    deg = At.sum(axis=1)
    hand = np.array([[At[i, j] / np.sqrt(deg[i] * deg[j]) for j in range(4)] for i in range(4)])
    np.testing.assert_allclose(normalize_adjacency(A), hand, rtol=1e-12)
    np.testing.assert_allclose(gcn_operator(G), hand, rtol=1e-12)


def test_weight_scaling_ignores_units_and_handles_zero_weights() -> None:
    G = _tiny()
    H = nx.Graph()
    H.add_weighted_edges_from([(u, v, 60 * w) for u, v, w in G.edges(data="weight")])
    np.testing.assert_allclose(gcn_operator(G), gcn_operator(H))
    Z = nx.Graph([(0, 1, {"weight": 0}), (1, 2, {"weight": 3})])
    assert edge_affinity(Z).tolist() == [[0, 1, 0], [1, 0, 1], [0, 1, 0]]


def test_pyg_gcnconv_propagates_with_the_same_operator() -> None:
    pyg = pytest.importorskip("torch_geometric.nn")
    G = _tiny()
    ei, ew = edge_index_weight(G)
    conv = pyg.GCNConv(3, 3, normalize=True, add_self_loops=True, bias=False)
    with torch.no_grad():
        conv.lin.weight.copy_(torch.eye(3))
    x = torch.randn(4, 3)
    got = conv(x, torch.from_numpy(ei), torch.from_numpy(ew)).detach().numpy()
    np.testing.assert_allclose(got, gcn_operator(G) @ x.numpy(), rtol=1e-5, atol=1e-6)


# --------------------------------------------------------------------------------------
# model
# --------------------------------------------------------------------------------------


def test_probe_gcn_shapes_and_batchnorm_momentum() -> None:
    G = _tiny()
    net = ProbeGCN(4, gcn_operator(G), hidden=(8, 5))
    out = net(torch.randn(7, 4, 3))
    assert out.shape == (7, 4)
    assert [bn.momentum for bn in net.norms] == [0.1, 0.1]
    assert net.out.in_features == 4 * 5
    net.eval()
    p = torch.softmax(net(torch.randn(1, 4, 3)), dim=1)
    assert torch.allclose(p.sum(), torch.tensor(1.0))
    with pytest.raises(ModelError):
        ProbeGCN(5, gcn_operator(G))


def test_node_features_on_a_path() -> None:
    """Path a - b - c - d (weights 1, 2, 3), start b, end d, mandatory a: hand-computed."""
    G = nx.Graph()
    G.add_weighted_edges_from([("a", "b", 1), ("b", "c", 2), ("c", "d", 3)])
    pg = probe_graph(G)
    L = pg.scale  # mean distance over the 12 ordered pairs: (1+3+6+2+5+3) * 2 / 12
    assert L == pytest.approx(20 / 6)
    x = node_features(torch.tensor(pg.dist / L, dtype=torch.float32), torch.tensor([1]), torch.tensor([3]),
                      torch.tensor([[True, False, False, False]]), torch.tensor([[True, False, True, False]]))[0]
    assert x.shape == (4, 16)
    assert x[:, :4].tolist() == [[0, 0, 1, 1], [1, 0, 0, 0], [0, 0, 0, 1], [0, 1, 0, 0]]
    np.testing.assert_allclose(x[:, 4] * L, [1, 0, 2, 5], rtol=1e-6)  # from the start
    np.testing.assert_allclose(x[:, 5] * L, [6, 5, 3, 0], rtol=1e-6)  # to the end
    np.testing.assert_allclose(x[:, 6] * L, [6, 1, 3, 6], rtol=1e-6)  # to the nearest other mandatory (a)
    # slack towards d (col 10) and towards a, the mandatory node nearest the start (col 11)
    np.testing.assert_allclose(x[:, 10] * L, [2, 0, 0, 0], atol=1e-5)
    np.testing.assert_allclose(x[:, 11] * L, [0, 0, 4, 10], atol=1e-5)


def _trained_like(net: ProbeMPNN, seed: int = 0) -> ProbeMPNN:
    """``net`` with a random last head layer: a fresh network's correction is zero (it
    starts as the local-search rule), which would hide every part of the network but
    the prior term from a test that compares two ways of computing its scores."""
    g = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for q in net.head[-1].parameters():
            q.copy_(torch.randn(q.shape, generator=g) * 0.5)
    return net


def test_mpnn_is_graph_size_free_and_equivariant() -> None:
    """The same weights score a 4-node and a 15-node graph; renumbering the nodes
    renumbers the scores."""
    net = _trained_like(ProbeMPNN(hidden=16, layers=3, attention=1, tour=True).eval())
    G = scenario("maneuver")
    inst = make_instance(G, "0", "7", ["3", "11"])
    H = nx.relabel_nodes(G, {v: f"n{(int(v) * 7) % 15:02d}" for v in G.nodes})
    inst_h = make_instance(H, "n00", "n04", ["n06", "n02"])  # 7*7 % 15 = 4, 21 % 15 = 6, 77 % 15 = 2
    for g, i in ((G, inst), (H, inst_h)):
        gi = GraphInputs.of(i.graph)
        with torch.no_grad():
            z = batch_logits(net, gi, torch.tensor([i.start]), torch.tensor([i.end]),
                             torch.from_numpy(np.isin(np.arange(i.graph.n), i.mandatory))[None])[0]
        by_id = {str(i.graph.nodes[v]): float(z[v]) for v in range(i.graph.n) if torch.isfinite(z[v])}
        if g is G:
            ref = {f"n{(int(v) * 7) % 15:02d}": x for v, x in by_id.items()}
        else:
            assert by_id.keys() == ref.keys()
            for k in ref:
                assert by_id[k] == pytest.approx(ref[k], abs=1e-5)
    small = nx.path_graph(4)
    nx.set_edge_attributes(small, 1, "weight")
    gi = GraphInputs.of(small)
    with torch.no_grad():
        z = batch_logits(net, gi, torch.tensor([1]), torch.tensor([3]), torch.zeros(1, 4, dtype=torch.bool))
    assert torch.isfinite(z[0]).tolist() == [True, False, True, False]


@pytest.mark.parametrize("name", ["exploration", "maneuver"])
def test_walk_heuristics_cost_real_walks(name: str) -> None:
    """Nearest-neighbour and local-search walk costs are costs of real walks: never below
    the optimum (the oracle's DP), local search never above nearest neighbour, the
    multi-start walk never above the nearest-neighbour start alone, and optimal on
    most small random instances (the multi-start walk on more of them)."""
    from mustpass.data.oracle import Oracle
    from mustpass.learn.features import local_search_tours, nearest_neighbour_tours

    cg = mustpass.compile_graph(scenario(name))
    pg = probe_graph(cg)
    D = torch.tensor(pg.dist, dtype=torch.float64)
    oracle = Oracle(cg)
    rng = np.random.default_rng(0)
    n, exact, exact1 = cg.n, 0, 0
    for _ in range(60):
        s, d, *M = rng.choice(n, size=int(rng.integers(3, 12)), replace=False).tolist()
        mand = torch.zeros(1, n, dtype=torch.bool)
        mand[0, M] = True
        ctg = oracle.cost_to_go(d, M)
        opt = ctg.value(s, ctg.mask(M))
        one = float(local_search_tours(D, torch.tensor([s]), torch.tensor([d]), mand, walk="nearest")[0])
        ls = float(local_search_tours(D, torch.tensor([s]), torch.tensor([d]), mand)[0])
        nn_ = float(nearest_neighbour_tours(D, torch.tensor([d]), mand)[0, s])
        assert opt - 1e-9 <= ls <= one + 1e-9 and one <= nn_ + 1e-9
        exact += abs(ls - opt) < 1e-9
        exact1 += abs(one - opt) < 1e-9
    assert exact >= 50 and exact >= exact1


def test_each_start_walk_visits_every_mandatory_node_once() -> None:
    """The start walks of the multi-start local search (nearest neighbour, backwards
    nearest neighbour, farthest-first insertion) are ``first``, each remaining mandatory
    node exactly once, then the end as padding, on rows with different counts; the
    insertion walk of a line of points is the line in order."""
    from mustpass.learn.features import _insertion_walk, _nearest_walk, _reverse_walk

    rng = np.random.default_rng(3)
    n = 12
    pts = rng.random((n, 2))
    D = torch.tensor(np.linalg.norm(pts[:, None] - pts[None], axis=-1), dtype=torch.float32)
    left = torch.tensor(rng.random((6, n)) < 0.5)
    first, end = torch.tensor([0, 1, 2, 3, 4, 5]), torch.tensor([11, 10, 9, 8, 7, 6])
    left[torch.arange(6), first] = False
    left[torch.arange(6), end] = False
    left[5] = False  # a row with nothing to visit
    for f in (_nearest_walk, _reverse_walk, _insertion_walk):
        walk = f(D, first, end, left)
        assert walk.shape == (6, 2 + int(left.sum(1).max()))
        for r in range(6):
            k = int(left[r].sum())
            row = walk[r].tolist()
            assert row[0] == int(first[r]) and set(row[1:1 + k]) == set(torch.nonzero(left[r]).flatten().tolist())
            assert all(v == int(end[r]) for v in row[1 + k:]), (f.__name__, r, row)
    line = torch.tensor([[abs(i - j) for j in range(6)] for i in range(6)], dtype=torch.float32)
    mid = torch.tensor([[False, True, True, True, True, False]])
    assert _insertion_walk(line, torch.tensor([0]), torch.tensor([5]), mid).tolist() == [[0, 1, 2, 3, 4, 5]]
    assert _reverse_walk(line, torch.tensor([0]), torch.tensor([5]), mid).tolist() == [[0, 1, 2, 3, 4, 5]]


def test_models_saved_before_the_walk_choice_keep_their_walk() -> None:
    """A config without ``walk`` (every model saved before the multi-start walk) reads
    the nearest-neighbour walk it was trained with; new configs take the default and
    round-trip; an unknown walk is refused."""
    from mustpass.learn.features import DEFAULT_WALK

    old = MPNNConfig(hidden=8, layers=1).to_dict()
    del old["walk"]
    assert MPNNConfig.from_dict(old).walk == "nearest"
    assert MPNNConfig.from_dict(MPNNConfig(hidden=8).to_dict()).walk == DEFAULT_WALK == "multistart"
    with pytest.raises(ModelError, match="unknown walk heuristic"):
        MPNNConfig.from_dict({**old, "walk": "greedy"})
    with pytest.raises(ModelError, match="unknown walk heuristic"):
        ProbeMPNN(hidden=8, layers=1, walk="greedy")


def test_the_head_ranks_only_the_start_neighbours() -> None:
    G = scenario("exploration")
    inst = make_instance(G, "0", "21", ["5", "9", "13"])
    from mustpass.learn import ProbeModel
    from mustpass.scenarios import graph_hash

    cg = inst.graph
    model = ProbeModel(_trained_like(ProbeMPNN(hidden=16, layers=2)), tuple(str(v) for v in cg.nodes), graph_hash(G), "exploration",
                       MPNNConfig(hidden=16, layers=2))
    p = model.probabilities(inst)
    nbrs = set(cg.csr.indices[cg.csr.indptr[inst.start]:cg.csr.indptr[inst.start + 1]].tolist())
    assert p.shape == (cg.n,)
    assert {v for v in range(cg.n) if p[v] > 0} == nbrs
    assert p.sum() == pytest.approx(1.0)


def test_set_loss_on_a_hand_made_example() -> None:
    """p = (0.5, 0.3, 0.2, 0): with OPT = {1, 2} the loss is -log 0.5; with one optimal
    node it is the cross-entropy; -inf logits (non-neighbours) take no mass."""
    z = torch.log(torch.tensor([[0.5, 0.3, 0.2, 0.0]]))
    both = torch.tensor([[False, True, True, False]])
    assert float(set_loss(z, both)) == pytest.approx(-np.log(0.5), rel=1e-6)
    one = torch.tensor([[False, True, False, False]])
    ce = torch.nn.functional.cross_entropy(z, torch.tensor([1]))
    assert float(set_loss(z, one)) == pytest.approx(float(ce), rel=1e-6)
    # the gradient pushes mass towards the optimal set as a whole, not to one member
    z = torch.zeros(1, 4, requires_grad=True)
    set_loss(z, both).backward()
    g = z.grad[0].tolist()
    assert g[1] == pytest.approx(g[2]) and g[1] < 0 < g[0]


# --------------------------------------------------------------------------------------
# training on a small maneuver dataset (exact labels and optimal sets)
# --------------------------------------------------------------------------------------

_SMALL = MPNNConfig(hidden=32, layers=4)


@pytest.fixture(scope="module")
def trained(tmp_path_factory: pytest.TempPathFactory):
    """A dataset and an mpnn model trained on it for 150 steps (a small config)."""
    tmp = tmp_path_factory.mktemp("learn")
    data = maneuver_dataset(tmp, cardinalities=(0, 1, 2, 3, 4), per_pair=3, seed=0)
    model = train(data, tmp / "m", epochs=50, lr=3e-3, batch_size=64, max_steps=150, patience=50,
                  eval_every=10, seed=0, model_config=_SMALL, progress=False)
    return tmp, model


def test_per_graph_training_keeps_the_untrained_network_when_no_epoch_beats_it(tmp_path) -> None:
    """A per-graph fit validates the untrained ``mpnn`` (the local-search rule) before its
    first step too: trained on wrong labels (each training sample's optimal set replaced
    by the start's other neighbours), every epoch is worse on the true validation labels,
    and the fit returns the untrained network, epoch 0."""
    from mustpass.learn.train import Samples, TrainConfig, fit, read_samples

    data = maneuver_dataset(tmp_path, cardinalities=(2, 3, 4), per_pair=2, seed=1)
    cg = mustpass.compile_graph(scenario("maneuver"))
    gi = GraphInputs.of(cg)
    sides, _ = read_samples(data, {str(v): i for i, v in enumerate(cg.nodes)})
    tr = sides["train"]
    wrong = gi.adjacency.numpy()[tr.start] & ~tr.optimal
    keep = wrong.any(1)
    bad = Samples(tr.start[keep], tr.end[keep], tr.mandatory[keep], wrong[keep], wrong[keep].argmax(1), tr.root[keep])
    torch.manual_seed(0)
    net = ProbeMPNN(hidden=16, layers=2, attention=1)
    res = fit(net, gi, bad, sides["val"], TrainConfig(epochs=3, lr=3e-3, batch_size=32, patience=5), progress=False)
    evals = [r for r in res.curves if "val_accuracy" in r]
    assert evals[0]["step"] == 0 and all(r["val_accuracy"] < evals[0]["val_accuracy"] for r in evals[1:])
    assert res.best_epoch == 0 and res.epochs_run == 3 and net.is_rule()


def test_training_learns_and_beats_the_baseline(trained) -> None:
    tmp, model = trained
    out = tmp / "m"
    for name in ("model.safetensors", "config.json", "curves.csv", "loss.png", "accuracy.png"):
        assert (out / name).is_file(), name
    assert any((out / "tb").iterdir())
    rows = list(csv.DictReader(open(out / "curves.csv", encoding="utf-8")))
    assert len(rows) == 151  # the untrained network's validation (step 0), then one row a step
    assert rows[0]["step"] == "0" and rows[0]["train_loss"] == "" and rows[0]["val_accuracy"] != ""
    assert not any(k.startswith("test") for k in rows[0])  # the test side is never in the curves
    losses = [float(r["train_loss"]) for r in rows[1:]]
    assert np.mean(losses[-20:]) < 0.5 * np.mean(losses[:20])
    cfg = json.loads((out / "config.json").read_text())
    m = cfg["metrics"]
    base = m["rules"]["most_frequent_neighbour"]
    assert m["val"]["top1"] > base["val"]["top1"] + 0.1, (m["val"], base["val"])
    for side in ("val", "test"):
        assert m[side]["top3"] >= m[side]["top1"] >= m[side]["label"] - 1e-9
        assert sum(v["count"] for v in m[side]["top1_by_cardinality"].values()) == m[side]["count"]
        for rule in ("nearest_mandatory", "towards_end", "local_search", "most_frequent_neighbour"):
            assert m["rules"][rule][side]["count"] == m[side]["count"]
    assert cfg["dataset"]["val"] > 0 and cfg["dataset"]["test"] > 0
    assert cfg["graph"]["hash"] == mustpass.scenarios.graph_hash(scenario("maneuver"))
    assert len(cfg["dataset"]["card_sha256"]) == 64
    assert cfg["model"]["arch"] == "mpnn" and cfg["training"]["lr"] == 3e-3 and cfg["training"]["loss"] == "set"


def _corrupt_test_side(src: Path, dst: Path) -> None:
    """A copy of a dataset whose test side is garbage: targets and optimal sets moved to
    the end node (the split column and every other side untouched)."""
    import pyarrow as pa
    import pyarrow.compute as pc
    import pyarrow.parquet as pq

    shutil.copytree(src.parent, dst)
    t = pq.read_table(src)
    test = pc.equal(t["split"], "test")
    target = pc.if_else(test, t["end"], t["target"])
    opt = pa.array([[e] if is_test else o for e, o, is_test in
                    zip(t["end"].to_pylist(), t["optimal"].to_pylist(), test.to_pylist())], pa.list_(pa.string()))
    t = t.set_column(t.column_names.index("target"), "target", target)
    t = t.set_column(t.column_names.index("optimal"), "optimal", opt)
    pq.write_table(t, dst / src.name)


def test_validation_alone_chooses_the_epoch(trained, tmp_path) -> None:
    """Corrupting the test side changes the test metrics, not the chosen epoch nor the weights."""
    tmp, _ = trained
    _corrupt_test_side(tmp / "d" / "data.parquet", tmp_path / "bad")
    runs = []
    for name, data in (("a", tmp / "d" / "data.parquet"), ("b", tmp_path / "bad" / "data.parquet")):
        m = train(data, tmp_path / name, arch="paper", epochs=6, lr=3e-3, patience=2, seed=3, progress=False)
        runs.append(m)
    a, b = runs
    assert a.meta["training"]["best_epoch"] == b.meta["training"]["best_epoch"]
    assert a.meta["metrics"]["val"] == b.meta["metrics"]["val"]
    assert a.meta["metrics"]["test"]["top1"] != b.meta["metrics"]["test"]["top1"]
    for k, v in a.net.state_dict().items():
        assert torch.equal(v, b.net.state_dict()[k]), k


def test_old_train_test_datasets_get_a_validation_side_by_root(tmp_path) -> None:
    """A format-1 dataset (no optimal column, train/test only): validation is carved out
    of train by root, and every optimal set is {target}."""
    from mustpass.learn.train import read_samples

    data = Path(__file__).resolve().parents[1] / "results" / "maneuver" / "data.parquet"
    if not data.is_file():
        pytest.skip("results/maneuver/data.parquet is not in this checkout")
    ids = [str(v) for v in mustpass.compile_graph(scenario("maneuver")).nodes]
    sides, info = read_samples(data, {v: i for i, v in enumerate(ids)}, val_share=0.2, seed=0)
    assert "carved out of train" in info["validation"] and "{target}" in info["optimal_sets"]
    assert len(sides["val"]) and len(sides["train"]) and len(sides["test"])
    assert not set(sides["val"].root) & set(sides["train"].root)
    assert (sides["val"].optimal.sum(1) == 1).all()


def test_a_moved_dataset_still_finds_its_graph(trained, tmp_path) -> None:
    """The card records its source directory relative to itself: a dataset copied to
    another checkout trains without graph= (one step suffices to show it)."""
    tmp, _ = trained
    card = json.loads((tmp / "d" / "data.card.json").read_text())
    assert card["source_directory"] == "."
    moved = tmp_path / "elsewhere"
    shutil.copytree(tmp / "d", moved)
    train(moved / "data.parquet", tmp_path / "m2", max_steps=1, progress=False)
    assert (tmp_path / "m2" / "config.json").is_file()
    old = dict(card, source_directory="/nonexistent/old/checkout")  # an absolute path of an older card
    (moved / "data.card.json").write_text(json.dumps(old))
    train(moved / "data.parquet", tmp_path / "m3", max_steps=1, progress=False)
    assert (tmp_path / "m3" / "config.json").is_file()


def test_save_load_round_trip_gives_identical_predictions(trained) -> None:
    tmp, model = trained
    G = scenario("maneuver")
    loaded = load_model(tmp / "m", G)
    test = read_dataset(tmp / "d" / "data.parquet", "test").slice(0, 20).to_pylist()
    for r in test:
        inst = make_instance(G, r["start"], r["end"], r["mandatory"])
        np.testing.assert_array_equal(model.probabilities(inst), loaded.probabilities(inst))


def _format1_dir(out: Path) -> None:
    """A paper-arch model directory as the first trainer wrote it (format 1, no arch)."""
    from safetensors.torch import save_file

    G = scenario("maneuver")
    cg = mustpass.compile_graph(G)
    torch.manual_seed(0)
    net = ProbeGCN(cg.n, gcn_operator(cg))
    out.mkdir(parents=True)
    save_file({k: v.contiguous() for k, v in net.state_dict().items()}, str(out / "model.safetensors"))
    cfg = {"format": "mustpass.learn/probe-gcn", "format_version": 1, "n_nodes": cg.n,
           "model": {"hidden": [64, 64, 64], "dropout": 0.1, "bn_momentum": 0.1, "weight_scaling": "w_min/w"},
           "graph": {"id": "maneuver", "hash": mustpass.scenarios.graph_hash(G), "nodes": [str(v) for v in cg.nodes],
                     "directed": False},
           "metrics": {"test_accuracy": 0.5}}
    (out / "config.json").write_text(json.dumps(cfg))


def test_old_and_paper_model_dirs_still_load(trained, tmp_path) -> None:
    """A format-1 directory (and the committed models, whatever their arch) load and rank."""
    G = scenario("maneuver")
    _format1_dir(tmp_path / "old")
    dirs = [tmp_path / "old"] + [d for d in (Path(__file__).resolve().parents[1] / "results" / "models").glob("maneuver*")
                                 if (d / "config.json").is_file()]
    inst = make_instance(G, "0", "7", ["3", "11"])
    nbrs = inst.graph.csr.indices[inst.graph.csr.indptr[inst.start]:inst.graph.csr.indptr[inst.start + 1]]
    for d in dirs:
        m = load_model(d, G)
        p = m.probabilities(inst)
        assert p.shape == (15,) and p.sum() == pytest.approx(1.0) and p[nbrs].max() > 0, d
        assert m.probabilities_batch([inst, inst]).shape == (2, 15)
    assert isinstance(load_model(tmp_path / "old", G).config, ModelConfig)
    with pytest.raises(ModelError, match="hash"):
        load_model(tmp_path / "old", scenario("exploration"))


def test_paper_arch_round_trip_and_label_loss(trained, tmp_path) -> None:
    tmp, _ = trained
    m = train(tmp / "d" / "data.parquet", tmp_path / "p", arch="paper", loss="label", max_steps=20, progress=False)
    cfg = json.loads((tmp_path / "p" / "config.json").read_text())
    assert cfg["model"]["arch"] == "paper" and cfg["model"]["bn_momentum"] == 0.1
    assert cfg["training"]["loss"] == "label" and cfg["training"]["lr"] == 1e-4 and cfg["training"]["batch_size"] == 32
    G = scenario("maneuver")
    loaded = load_model(tmp_path / "p", G)
    inst = make_instance(G, "0", "7", ["3", "11"])
    np.testing.assert_allclose(m.probabilities(inst), loaded.probabilities(inst), rtol=1e-6)


def test_load_model_refuses_another_graph_and_broken_dirs(trained, tmp_path) -> None:
    tmp, _ = trained
    G = scenario("maneuver").copy()
    u, v = next(iter(G.edges))
    G[u][v]["weight"] += 1
    with pytest.raises(ModelError, match="hash"):
        load_model(tmp / "m", G)
    assert issubclass(ModelError, MustpassError)
    with pytest.raises(ModelError, match="hash"):
        load_model(tmp / "m", scenario("exploration"))
    with pytest.raises(ModelError, match="no such model directory"):
        load_model(tmp_path / "nothing", scenario("maneuver"))
    broken = tmp_path / "broken"
    shutil.copytree(tmp / "m", broken)
    (broken / "model.safetensors").unlink()
    with pytest.raises(ModelError, match="model.safetensors"):
        load_model(broken, scenario("maneuver"))
    (broken / "model.safetensors").write_bytes(b"not weights")
    with pytest.raises(ModelError, match="unreadable weights"):
        load_model(broken, scenario("maneuver"))
    (broken / "config.json").write_text("{")
    with pytest.raises(ModelError, match="not valid JSON"):
        load_model(broken, scenario("maneuver"))


# --------------------------------------------------------------------------------------
# the ordering
# --------------------------------------------------------------------------------------


def test_gcn_ordering_ranks_root_by_probability_and_falls_back(trained) -> None:
    _, model = trained
    G = scenario("maneuver")
    inst = make_instance(G, "0", "7", ["3", "11"])
    order = GCNRootOrdering(model)
    cands = sorted(int(j) for j in inst.graph.csr[[inst.start]].indices)
    ranked = order.rank(inst, inst.start, list(inst.mandatory), cands)
    p = model.probabilities(inst)
    assert sorted(ranked) == cands
    assert [p[v] for v in ranked] == sorted((p[v] for v in cands), reverse=True)
    assert order.last_inference_s is not None and order.last_inference_s >= 0
    # mandatory-node candidates (bnb) are refused: that is GCNRolloutOrdering's job
    with pytest.raises(mustpass.SolverError, match="GCNRolloutOrdering"):
        order.rank(inst, inst.start, [], list(inst.mandatory))
    rolled = GCNRolloutOrdering(model).rank(inst, inst.start, [], list(inst.mandatory))
    assert sorted(rolled) == sorted(inst.mandatory)
    # other nodes: the base ordering, no inference
    order.last_inference_s = None
    other = cands[0]
    base = mustpass.search.ordering.TowardsEnd().rank(inst, other, [], list(range(5)))
    assert order.rank(inst, other, [], list(range(5))) == base
    assert order.last_inference_s is None


def test_probing_never_changes_the_optimum(trained) -> None:
    _, model = trained
    G = scenario("maneuver")
    rng = np.random.default_rng(1)
    nodes = list(G.nodes)
    for _ in range(4):
        s, d, *M = (str(v) for v in rng.choice(nodes, size=5, replace=False))
        ref = mustpass.solve(G, s, d, M, solver="dp")
        root, rollout = GCNRootOrdering(model), GCNRolloutOrdering(model)
        for solver, opts in (("paper", {"ordering": root}), ("bnb", {"ordering": rollout}),
                             ("bnb", {"ordering": rollout, "inner": "ordering"}), ("cpsat", {"hint": rollout})):
            sol = mustpass.solve(G, s, d, M, solver=solver, time_limit=30, **opts)
            assert sol.status == "optimal", (solver, opts, s, d, M)
            assert sol.cost == pytest.approx(ref.cost), (solver, opts, s, d, M)


def test_batched_probabilities_and_every_node_priorities(trained) -> None:
    """One batched pass gives each row's own probabilities; P ranks the next terminal
    by the network's probability of the first step of its leg."""
    _, model = trained
    G = scenario("maneuver")
    inst = make_instance(G, "0", "7", ["3", "11", "5"])
    others = [make_instance(inst.graph, v, "7", ["3"]) for v in ("1", "2")]
    batch = model.probabilities_batch([inst, *others])
    for row, i in zip(batch, [inst, *others]):
        np.testing.assert_allclose(row, model.probabilities(i), rtol=1e-5, atol=1e-7)
    order = GCNRolloutOrdering(model)
    P = order.priorities(inst)
    T = len(inst.closure.terminals)
    assert P.shape == (T, T)
    p0 = model.probabilities(inst)
    hops = {j: inst.closure.leg(0, j)[1] for j in range(1, T - 1)}
    best = min(hops, key=lambda j: P[0, j])
    assert p0[hops[best]] == pytest.approx(max(p0[h] for h in hops.values()))
    with pytest.raises(mustpass.SolverError, match="needs an ordering with priorities"):
        mustpass.solve(G, "0", "7", ["3"], solver="bnb", ordering="nearest", inner="ordering")


def test_mandatory_column_features_equal_a_plain_loop() -> None:
    """The features read only the mandatory columns of the distance matrix: on random
    directed distances with ties and infinities, the near / mean / far columns and the
    nearest-neighbour walk costs equal a per-node Python loop over all nodes."""
    from mustpass.learn.features import CLIP, nearest_neighbour_tours, node_features

    rng = np.random.default_rng(3)
    for trial in range(30):
        n = int(rng.integers(2, 12))
        D = torch.tensor(rng.integers(0, 4, size=(n, n)).astype(float))
        D[torch.tensor(rng.random((n, n)) < 0.15)] = torch.inf
        D.fill_diagonal_(0.0)
        B = 3
        start = torch.tensor(rng.integers(0, n, B))
        end = torch.tensor(rng.integers(0, n, B))
        mand = torch.tensor(rng.random((B, n)) < rng.random())
        mand[torch.arange(B), start] = False
        mand[torch.arange(B), end] = False
        x = node_features(D, start, end, mand, torch.zeros(B, n, dtype=torch.bool))
        T = nearest_neighbour_tours(D.clamp(max=CLIP), end, mand)
        Dc = D.clamp(max=CLIP)
        for b in range(B):
            M = [m for m in range(n) if mand[b, m]]
            e = int(end[b])
            for u in range(n):
                rest = sorted(float(Dc[u, m]) for m in M if m != u)
                dd = float(Dc[u, e])
                near = [v if np.isfinite(v) else dd for v in (rest + [np.inf, np.inf])[:2]]
                mean, far = (sum(rest) / len(rest), max(rest)) if rest else (dd, dd)
                want = [*near, mean, far]
                got = x[b, u, 6:10].tolist()
                assert np.allclose(np.clip(want, -CLIP, CLIP), got, atol=1e-5), (trial, b, u, want, got)
                # nearest-neighbour walk from u: ties to the lowest index
                cur, left, cost = u, [m for m in M if m != u], 0.0
                while left:
                    m = min(left, key=lambda v: (float(Dc[cur, v]), v))
                    cost += float(Dc[cur, m])
                    cur = m
                    left.remove(m)
                cost += float(Dc[cur, e])
                assert float(T[b, u]) == pytest.approx(cost, abs=1e-9), (trial, b, u)


def _random_graph(rng: np.random.Generator, directed: bool) -> nx.Graph:
    """A random graph with small integer weights (many ties), possibly not strongly connected."""
    n = int(rng.integers(4, 30))
    G = nx.gnp_random_graph(n, float(rng.uniform(0.1, 0.5)), seed=int(rng.integers(1 << 30)), directed=directed)
    G.add_nodes_from(range(n))
    for u, v in G.edges:
        G.edges[u, v]["weight"] = int(rng.integers(1, 4))
    return G


def _random_batch(rng: np.random.Generator, n: int, B: int) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    start = torch.tensor(rng.integers(0, n, B))
    end = torch.tensor(np.where(rng.random(B) < 0.15, start.numpy(), rng.integers(0, n, B)))
    mand = torch.tensor(rng.random((B, n)) < rng.uniform(0.05, 0.6, (B, 1)))
    return start, end, mand


def test_kernel_features_equal_the_torch_features() -> None:
    """The numba kernel (inference) computes the torch features (training): on random
    directed and undirected graphs with tied integer weights and unreachable pairs,
    batches and single instances, every column but the mean distance and log(1 + k)
    (summed / rounded in another order) is bit for bit equal, and those agree to 1e-6."""
    rng = np.random.default_rng(11)
    for trial in range(60):
        G = _random_graph(rng, directed=trial % 2 == 1)
        gi = GraphInputs.of(G)
        for B in (1, int(rng.integers(2, 9))):
            start, end, mand = _random_batch(rng, gi.n, B)
            for tour, walk in ((True, "nearest"), (True, "multistart"), (False, "multistart")):
                want = gi.features(start, end, mand, tour, walk=walk)
                got = gi.features(start, end, mand, tour, kernel=True, walk=walk)
                assert got.shape == want.shape and got.dtype == want.dtype
                exact = [c for c in range(want.shape[-1]) if c not in (8, 15)]
                assert torch.equal(got[..., exact], want[..., exact]), (trial, B, tour, walk)
                assert torch.allclose(got, want, atol=1e-6, rtol=0), (trial, B, tour, walk)


def test_a_network_that_is_the_rule_is_not_run_at_inference() -> None:
    """An untrained network (zero correction) is the local-search rule: inference skips
    the network and gives the training path's logits, and the ranking of
    ``local_search_ranking``; a network with a correction is run."""
    from mustpass.learn.train import local_search_ranking

    torch.manual_seed(0)
    net = ProbeMPNN(hidden=16, layers=2, attention=1).eval()
    assert net.is_rule() and not _trained_like(ProbeMPNN(hidden=16, layers=2)).is_rule()
    assert not ProbeMPNN(hidden=16, layers=2, tour=False).is_rule()
    rng = np.random.default_rng(8)
    for trial in range(8):
        G = _random_graph(rng, directed=trial % 2 == 1)
        gi = GraphInputs.of(G)
        start, end, mand = _random_batch(rng, gi.n, 6)
        with torch.no_grad():
            want = gi.logits(net, start, end, mand, reference=True)
            got = gi.logits(net, start, end, mand)
        assert torch.equal(torch.isfinite(got), torch.isfinite(want))
        fin = torch.isfinite(want)
        assert torch.allclose(got[fin], want[fin], atol=1e-5, rtol=1e-5), trial
    cg = mustpass.compile_graph(scenario("maneuver"))
    gi = GraphInputs.of(cg)
    rank = local_search_ranking(cg)
    for _ in range(20):
        s, d, *M = (cg.nodes[i] for i in rng.choice(cg.n, size=7, replace=False).tolist())
        start, end, mand = (torch.from_numpy(a) for a in instance_tensors([make_instance(cg, s, d, M)]))
        with torch.no_grad():
            p = gi.logits(net, start, end, mand)[0]
        best = {str(cg.nodes[v]) for v in torch.nonzero(p == p.max()).flatten().tolist()}
        assert rank(SimpleNamespace(start=s, end=d, mandatory=M))[0] in best


@pytest.mark.parametrize("conv,layers,attention,tour", [("gine", 3, 1, True), ("gine", 2, 0, False), ("gine", 4, 2, True),
                                                          ("gatv2", 2, 1, True), ("transformer", 2, 0, False)])
def test_fast_inference_equals_the_training_forward(conv: str, layers: int, attention: int, tour: bool) -> None:
    """``GraphInputs.logits`` without autograd (kernel features; the numba network for
    ``gine`` with at most one attention block after the last round, else
    ``ProbeMPNN.infer``: plain GINE rounds, cached arc embeddings, the last attention
    block at the head's rows only) gives the logits of the training path, for every
    convolution and placement of the attention blocks, on batches and single
    instances of random graphs."""
    torch.manual_seed(0)
    net = _trained_like(ProbeMPNN(hidden=16, layers=layers, conv=conv, attention=attention, tour=tour).eval())
    rng = np.random.default_rng(5)
    for trial in range(12):
        gi = GraphInputs.of(_random_graph(rng, directed=trial % 3 == 0))
        for B in (1, 5):
            start, end, mand = _random_batch(rng, gi.n, B)
            with torch.no_grad():
                want = gi.logits(net, start, end, mand, reference=True)
                got = gi.logits(net, start, end, mand)
            assert torch.equal(torch.isfinite(got), torch.isfinite(want))
            fin = torch.isfinite(want)
            assert torch.allclose(got[fin], want[fin], atol=1e-4, rtol=1e-4), (trial, B)
    with pytest.raises(ModelError, match="eval mode"):
        net.train().infer(torch.zeros(2, net.in_channels), torch.tensor([[0], [1]]), torch.tensor([0]),
                          edge_attr=torch.ones(1, 1))


def test_cached_arc_embeddings_follow_weight_changes() -> None:
    """The arc embeddings cached by ``GraphInputs`` are recomputed when a weight changes
    (an optimiser step, ``load_state_dict``), so inference never reads stale ones."""
    torch.manual_seed(1)
    net = _trained_like(ProbeMPNN(hidden=8, layers=2, attention=1).eval())
    gi = GraphInputs.of(scenario("exploration"))
    start, end, mand = torch.tensor([0]), torch.tensor([21]), torch.zeros(1, 22, dtype=torch.bool)
    mand[0, [5, 9, 13]] = True
    with torch.no_grad():
        before = gi.logits(net, start, end, mand)
        net.edge_embed[0].weight.add_(0.5)
        after = gi.logits(net, start, end, mand)
        want = gi.logits(net, start, end, mand, reference=True)
        fin = torch.isfinite(want)
        assert not torch.allclose(after[fin], before[fin])
        assert torch.allclose(after[fin], want[fin], atol=1e-5)
        other = _trained_like(ProbeMPNN(hidden=8, layers=2, attention=1).eval(), seed=1)
        net.load_state_dict(other.state_dict())
        assert torch.allclose(gi.logits(net, start, end, mand)[fin],
                              gi.logits(other, start, end, mand, reference=True)[fin], atol=1e-5)
