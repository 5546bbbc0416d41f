"""mustpass.learn's layout: its modules import one way, former import paths keep working,
the network kernel is numeric only, and the former command line warns."""

from __future__ import annotations

import ast
import importlib
import subprocess
import sys
from pathlib import Path

import pytest

LEARN = Path(__file__).resolve().parents[1] / "src" / "mustpass" / "learn"
#: The modules of mustpass.learn in import order: each may import only those before it.
LAYERS = ("features", "config", "nets", "inputs", "probe", "samples", "metrics", "curves", "fitting", "store",
          "training", "policy")
#: Modules that only re-export names under their former import paths (nothing imports them
#: but the package, which loads ``train`` for its name).
FORMER = ("model", "train", "general")
#: Former public names, by former module.
FORMER_NAMES = {
    "model": ("ModelError", "ModelConfig", "MPNNConfig", "ARCHS", "GraphConv", "ProbeGCN", "TerminalAttention",
              "ProbeMPNN", "GraphInputs", "paper_inputs", "batch_logits", "build_net", "model_config_from_dict",
              "ProbeModel", "PRIOR_INIT"),
    "train": ("TrainConfig", "Samples", "FitResult", "LOSSES", "ARCH_DEFAULTS", "train", "fit", "save_model",
              "read_samples", "evaluate_samples", "fresh_metrics", "set_loss", "oracle_samples", "model_ranking",
              "local_search_ranking", "load_model", "read_model_dir", "load_net", "baseline_predictions", "smooth",
              "resolve_device", "MODEL_FORMAT", "WEIGHTS_FILE", "CONFIG_FILE", "MODEL_FORMAT_VERSION",
              "CURVES_FILE", "CURVE_COLUMNS", "CURVE_ROWS_PER_EPOCH", "TRAIN_METRIC_SAMPLES", "plot_curves"),
    "general": ("GENERAL_DIR", "GENERAL_NAME", "SCOPE", "GENERAL_CONFIG", "model_path", "GraphSamples",
                "GeneralProbeModel", "read_general", "fit_general", "evaluate_general", "evaluate_general_sides",
                "train_general", "training_report", "general_model", "load_general", "main"),
}


def _imports(path: Path) -> list[tuple[str, list[str]]]:
    """``(module, imported names)`` of every import of ``path``, function-local ones
    included, ``if TYPE_CHECKING:`` blocks left out; ``from a import b`` of a module
    ``a.b`` of mustpass.learn reads as an import of ``a.b``."""
    found: list[tuple[str, list[str]]] = []

    def visit(node: ast.AST) -> None:
        if isinstance(node, ast.If) and getattr(node.test, "id", None) == "TYPE_CHECKING":
            for child in node.orelse:
                visit(child)
            return
        if isinstance(node, ast.Import):
            found.extend((a.name, []) for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            mod = node.module or ""
            for a in node.names:
                sub = f"{mod}.{a.name}"
                if mod == "mustpass.learn" and (LEARN / f"{a.name}.py").is_file():
                    found.append((sub, []))
                else:
                    found.append((mod, [a.name]))
        for child in ast.iter_child_nodes(node):
            visit(child)

    visit(ast.parse(path.read_text(encoding="utf-8")))
    return found


def _learn_imports(name: str) -> set[str]:
    """The mustpass.learn modules that module ``name`` imports (short names)."""
    return {m.split(".")[2] for m, _ in _imports(LEARN / f"{name}.py")
            if m.startswith("mustpass.learn.") and m.count(".") == 2} - {name}


def test_learn_modules_import_only_earlier_ones() -> None:
    kernels = {"features_kernel", "mpnn_kernel"}
    for i, name in enumerate(LAYERS):
        later = _learn_imports(name) - set(LAYERS[:i]) - kernels
        assert not later, f"mustpass.learn.{name} imports {sorted(later)}, which come after it"
    assert _learn_imports("features_kernel") <= {"features"}
    assert _learn_imports("mpnn_kernel") == set()
    listed = set(LAYERS) | kernels | set(FORMER) | {"__init__"}
    assert {p.stem for p in LEARN.glob("*.py")} == listed, "a module of mustpass.learn is missing from LAYERS"


def test_no_learn_module_takes_a_private_name_of_another() -> None:
    for path in sorted(LEARN.glob("*.py")):
        for mod, names in _imports(path):
            if mod.startswith("mustpass"):
                private = [n for n in names if n.startswith("_") and n != "__version__"]
                assert not private, f"{path.name} imports {private} from {mod}"


def test_the_network_kernel_is_numeric_only() -> None:
    mods = {m for m, _ in _imports(LEARN / "mpnn_kernel.py")}
    assert not {m for m in mods if m.split(".")[0] == "torch" or m.startswith("mustpass.learn")}, mods


@pytest.mark.torch
@pytest.mark.parametrize("former", FORMER)
def test_former_import_paths_give_the_same_objects(former: str) -> None:
    pytest.importorskip("torch")
    import mustpass.learn as learn

    mod = importlib.import_module(f"mustpass.learn.{former}")
    missing = [n for n in FORMER_NAMES[former] if not hasattr(mod, n)]
    assert not missing
    assert all(hasattr(learn, n) for n in learn.__all__)
    for n in set(FORMER_NAMES[former]) & set(learn.__all__):
        assert getattr(mod, n) is getattr(learn, n), n
    # the module mustpass.learn.train does not take the name of the function
    assert learn.train is importlib.import_module("mustpass.learn.training").train


@pytest.mark.torch
def test_the_kernel_warm_up_compiles_what_inference_calls() -> None:
    """The kernel warms up on arrays made without torch; a real inference (with and
    without attention) must find that signature compiled, not compile another."""
    torch = pytest.importorskip("torch")
    import networkx as nx

    from mustpass.learn import GraphInputs, ProbeMPNN, mpnn_kernel

    known = len(mpnn_kernel._logits.signatures)
    assert known >= 1
    G = nx.DiGraph()
    G.add_weighted_edges_from([(0, 1, 1.0), (1, 2, 2.0), (2, 3, 1.0), (3, 0, 3.0), (1, 3, 2.5)])
    gi = GraphInputs.of(G)
    mand = torch.tensor([[False, True, True, False], [False, False, True, False]])
    for attention in (1, 0):
        torch.manual_seed(attention)
        net = ProbeMPNN(hidden=8, layers=2, attention=attention).eval()
        torch.nn.init.normal_(net.head[-1].weight)  # not the rule: the network runs
        with torch.no_grad():
            fast = gi.logits(net, torch.tensor([0, 1]), torch.tensor([3, 0]), mand)
            slow = gi.logits(net, torch.tensor([0, 1]), torch.tensor([3, 0]), mand, reference=True)
        assert torch.equal(torch.isfinite(fast), torch.isfinite(slow))
        fin = torch.isfinite(slow)
        assert torch.allclose(fast[fin], slow[fin], atol=1e-4, rtol=1e-4)
    assert len(mpnn_kernel._logits.signatures) == known


@pytest.mark.torch
def test_the_former_command_line_warns_and_runs(capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("torch")
    from mustpass.learn.general import main

    with pytest.warns(DeprecationWarning, match="mustpass train --general"):
        with pytest.raises(SystemExit) as exc:
            main(["--help"])
    assert exc.value.code == 0
    out = capsys.readouterr()
    assert "dataset" in out.out and "train" in out.out
    assert out.err.strip().splitlines() == [out.err.strip()] and "mustpass dataset --general" in out.err


@pytest.mark.torch
def test_the_former_command_line_says_so_once_on_stderr() -> None:
    pytest.importorskip("torch")
    out = subprocess.run([sys.executable, "-m", "mustpass.learn.general", "--help"], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "deprecated" in lines[0] and "mustpass train --general" in lines[0], out.stderr
