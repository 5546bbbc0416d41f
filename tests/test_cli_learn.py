"""`mustpass train` and `mustpass solve --probe gcn --model DIR` through main([...])."""

from __future__ import annotations

import json

import pytest

pytest.importorskip("torch")

from mustpass.cli import main  # noqa: E402
from mustpass.scenarios import scenario  # noqa: E402

from _pipeline import maneuver_dataset  # noqa: E402

pytestmark = pytest.mark.torch


@pytest.fixture(scope="module")
def model_dir(tmp_path_factory):
    root = tmp_path_factory.mktemp("cli-learn")
    data = maneuver_dataset(root, cardinalities=(0, 1, 2, 3), per_pair=2, seed=1)
    out = root / "model"
    assert main(["train", str(data), "--out", str(out), "--max-steps", "40", "--batch-size", "32",
                 "--lr", "3e-3", "--no-progress"]) == 0
    return out


def test_train_writes_a_model(model_dir):
    cfg = json.loads((model_dir / "config.json").read_text())
    assert (model_dir / "model.safetensors").is_file() and cfg["model"]["arch"] == "mpnn"
    assert {"top1", "top3", "label", "top1_by_cardinality"} <= set(cfg["metrics"]["test"])


def test_train_paper_arch_with_the_label_loss(model_dir, capsys):
    data = model_dir.parent / "d" / "data.parquet"
    out = model_dir.parent / "paper"
    assert main(["train", str(data), "--out", str(out), "--arch", "paper", "--loss", "label", "--max-steps", "5",
                 "--device", "cpu", "--no-progress"]) == 0
    text = capsys.readouterr().out
    assert "(paper, best epoch" in text and "test (" in text and "nearest_mandatory" in text
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["model"]["arch"] == "paper" and cfg["training"]["loss"] == "label"
    assert main(["train", str(data), "--out", str(out), "--arch", "nope"]) == 2
    assert main(["train", str(data), "--out", str(out), "--lr", "0"]) == 2


def test_solve_with_gcn_probe_keeps_the_optimum(model_dir, capsys):
    argv = ["solve", "maneuver", "--start", "0", "--end", "14", "--mandatory", "3,7,11", "--json"]
    assert main([*argv, "--solver", "dp"]) == 0
    ref = json.loads(capsys.readouterr().out)
    assert main([*argv, "--solver", "paper", "--probe", "gcn", "--model", str(model_dir), "--time-limit", "120"]) == 0
    got = json.loads(capsys.readouterr().out)
    assert got["status"] == "optimal" and got["cost"] == ref["cost"]


def test_probe_errors(model_dir, capsys):
    base = ["solve", "maneuver", "--start", "0", "--end", "14", "--mandatory", "3"]
    assert main([*base, "--solver", "paper", "--ordering", "gcn", "--json"]) == 0  # no --model: the shipped general model
    assert json.loads(capsys.readouterr().out)["status"] in ("optimal", "feasible")
    assert main([*base, "--solver", "dp", "--ordering", "nearest"]) == 2
    assert "--ordering is not an option of solver 'dp'" in capsys.readouterr().err
    assert main([*base, "--solver", "paper", "--probe", "nearest"]) == 0  # the deprecated spelling
    assert "--probe is deprecated, use --ordering" in capsys.readouterr().err
    # a model trained on maneuver refuses the exploration graph
    assert main(["solve", "exploration", "--start", "0", "--end", "21", "--solver", "paper",
                 "--probe", "gcn", "--model", str(model_dir)]) == 2
    err = capsys.readouterr().err
    assert "hash" in err and "Traceback" not in err


def test_gcn_guides_bnb_and_hints_cpsat(model_dir, capsys):
    argv = ["solve", "maneuver", "--start", "2", "--end", "9", "--mandatory", "0,5,8,12,13", "--json"]
    assert main([*argv, "--solver", "dp"]) == 0
    ref = json.loads(capsys.readouterr().out)["cost"]
    for solver in ("bnb", "cpsat"):
        assert main([*argv, "--solver", solver, "--ordering", "gcn", "--model", str(model_dir)]) == 0
        got = json.loads(capsys.readouterr().out)
        assert got["status"] == "optimal" and got["cost"] == ref, solver
    assert main([*argv, "--solver", "bnb", "--ordering", "gcn", "--model", str(model_dir), "--every-node"]) == 0
    got = json.loads(capsys.readouterr().out)
    assert got["status"] == "optimal" and got["cost"] == ref
    assert main([*argv, "--solver", "cpsat", "--ordering", "gcn", "--model", str(model_dir), "--every-node"]) == 2
    assert "--every-node is not an option of solver 'cpsat'" in capsys.readouterr().err


def test_rollout_and_hint_are_permutations(model_dir):
    import mustpass
    from mustpass.learn import GCNRolloutOrdering, load_model

    G = scenario("maneuver")
    order = GCNRolloutOrdering(load_model(model_dir, G))
    inst = mustpass.make_instance(G, "2", "9", ["0", "5", "8", "12", "13"])
    roll = order.rollout(inst)
    assert sorted(roll) == sorted(inst.mandatory)
    hint = order.hint(inst)
    assert hint[0] == 0 and hint[-1] == inst.k + 1 and sorted(hint) == list(range(inst.k + 2))
    assert order.rollout(inst, max_steps=0) == list(inst.mandatory)  # cut short: input order


def test_rollout_jumps_out_of_cycles():
    """A network that always points at node 0 makes the walk cycle; the rollout jumps
    to the nearest unvisited mandatory node instead of walking max_steps in circles."""
    import networkx as nx
    import numpy as np

    import mustpass
    from mustpass.learn import GCNRolloutOrdering

    class TowardZero:
        calls = 0

        def probabilities(self, inst):
            TowardZero.calls += 1
            p = np.zeros(inst.graph.n)
            p[inst.graph.index[0]] = 1.0
            return p

    G = nx.path_graph(5)
    nx.set_edge_attributes(G, 1, "weight")
    inst = mustpass.make_instance(G, 1, 0, [4, 3])
    order = GCNRolloutOrdering(TowardZero()).rollout(inst)
    assert [inst.graph.nodes[v] for v in order] == [3, 4]
    assert TowardZero.calls <= 2 * G.number_of_nodes()
