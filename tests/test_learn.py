"""mustpass.learn: features, the probe network, training, loading, the learned ordering."""

from __future__ import annotations

import csv
import json
import shutil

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
    ModelError,
    ProbeGCN,
    edge_affinity,
    edge_index_weight,
    gcn_operator,
    instance_features,
    load_model,
    normalize_adjacency,
    train,
)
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


# --------------------------------------------------------------------------------------
# training on a small maneuver dataset (dp labels)
# --------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def trained(tmp_path_factory: pytest.TempPathFactory):
    """A dataset and a model trained on it for 300 steps.

    lr 3e-3 instead of the paper's 1e-4 so that a few hundred steps suffice here.
    """
    tmp = tmp_path_factory.mktemp("learn")
    data = maneuver_dataset(tmp, cardinalities=(0, 1, 2, 3, 4), per_pair=3, seed=0)
    model = train(data, tmp / "m", epochs=50, lr=3e-3, max_steps=300, patience=50,
                  eval_every=10, seed=0, device="cpu", progress=False)
    return tmp, model


def test_training_learns_and_beats_the_baseline(trained) -> None:
    tmp, model = trained
    out = tmp / "m"
    for name in ("model.safetensors", "config.json", "curves.csv", "loss.png", "accuracy.png"):
        assert (out / name).is_file(), name
    assert any((out / "tb").iterdir())
    rows = list(csv.DictReader(open(out / "curves.csv", encoding="utf-8")))
    assert len(rows) == 300
    losses = [float(r["train_loss"]) for r in rows]
    assert np.mean(losses[-30:]) < 0.5 * np.mean(losses[:30])
    cfg = json.loads((out / "config.json").read_text())
    m = cfg["metrics"]
    assert 0 <= m["baseline_accuracy"] <= 1
    assert m["test_accuracy"] > m["baseline_accuracy"] + 0.1, m
    assert m["test_top3_accuracy"] >= m["test_accuracy"]
    assert cfg["graph"]["hash"] == mustpass.scenarios.graph_hash(scenario("maneuver"))
    assert len(cfg["dataset"]["card_sha256"]) == 64
    assert cfg["model"]["bn_momentum"] == 0.1 and cfg["training"]["lr"] == 3e-3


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
