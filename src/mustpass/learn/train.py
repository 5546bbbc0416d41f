"""Training the probe network on a Lemma 1 dataset (paper §5.4–5.5), and loading it back.

:func:`train` reads a dataset written by :func:`mustpass.data.build_dataset`, fits a
:class:`~mustpass.learn.model.ProbeGCN` with the paper's log loss and Adam, stops
early on the test loss (restoring the best weights), and writes a *model directory*::

    model.safetensors   weights, batch-norm statistics and the operator Â
    config.json         hyper-parameters, graph id/hash/node order, dataset card hash, metrics
    curves.csv          per step: train loss/accuracy (the batch), test loss/accuracy/top-3
    tb/                 the same curves as TensorBoard events
    loss.png accuracy.png   train and test curves, exponential smoothing 0.8 (paper appendix)

:func:`load_model` reads it back for a graph, refusing any other graph.

Notes
-----
As in the paper, the test set drives early stopping, so the reported test accuracy is
slightly optimistic; the dataset's split is by root (:func:`mustpass.data.build_dataset`),
so no walk has samples on both sides.

*Most-frequent-neighbour baseline.* For a test sample with start ``s``, predict the
neighbour of ``s`` that is most often the target of training samples starting at
``s``; when no training sample starts at ``s``, the neighbour of ``s`` most often a
target over the whole training set; ties and an unseen neighbourhood fall to the
first neighbour in graph order. A network below it has learnt nothing about
``(d, M)``.
"""

from __future__ import annotations

import copy
import csv
import hashlib
import json
import math
import os
from collections import Counter
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Hashable, Sequence

import networkx as nx
import numpy as np
import torch
from torch import nn

from mustpass._json import read_json
from mustpass.data.generate import _version
from mustpass.graph import CompiledGraph, compile_graph
from mustpass.learn.features import encode, gcn_operator
from mustpass.learn.model import ModelConfig, ModelError, ProbeGCN, ProbeModel

__all__ = ["TrainConfig", "train", "load_model", "encode_table", "baseline_predictions", "smooth",
           "MODEL_FORMAT", "WEIGHTS_FILE", "CONFIG_FILE"]

MODEL_FORMAT = "mustpass.learn/probe-gcn"
MODEL_FORMAT_VERSION = 1
WEIGHTS_FILE = "model.safetensors"
CONFIG_FILE = "config.json"
CURVES_FILE = "curves.csv"
CURVE_COLUMNS = ("step", "epoch", "train_loss", "train_accuracy", "test_loss", "test_accuracy", "test_top3")


@dataclass
class TrainConfig:
    """Training hyper-parameters (paper §5.5: Adam, lr 1e-4, batches of 32, early stopping).

    ``patience`` counts epochs without a new best test loss; ``eval_every`` is the
    number of steps between two evaluations of the whole test set (logged in the
    curves; the epoch's last step is always evaluated); ``max_steps`` caps the
    optimiser steps (``None``: no cap).
    """

    epochs: int = 200
    lr: float = 1e-4
    batch_size: int = 32
    patience: int = 10
    seed: int = 0
    eval_every: int = 1
    max_steps: int | None = None


# --------------------------------------------------------------------------------------
# data
# --------------------------------------------------------------------------------------


def encode_table(table: Any, index: dict[Hashable, int]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(X (N, |V|, 3) float32, target (N,) int64, start (N,) int64)`` of a dataset table.

    ``index`` maps the dataset's (string) node ids to rows. Raises :class:`ModelError`
    for a node the graph does not have.
    """
    cols = {c: table.column(c).to_pylist() for c in ("start", "end", "mandatory", "target")}
    n = len(cols["start"])
    X = np.zeros((n, len(index), 3), dtype=np.float32)
    y = np.zeros(n, dtype=np.int64)
    s = np.zeros(n, dtype=np.int64)
    try:
        for i in range(n):
            X[i] = encode(index, cols["start"][i], cols["end"][i], cols["mandatory"][i])
            y[i] = index[cols["target"][i]]
            s[i] = index[cols["start"][i]]
    except KeyError as exc:
        raise ModelError(f"dataset row {i} names node {exc.args[0]!r}, which the graph does not have") from None
    return X, y, s


def _neighbours(cg: CompiledGraph) -> list[list[int]]:
    return [sorted(int(j) for j in cg.csr.indices[cg.csr.indptr[i]:cg.csr.indptr[i + 1]]) for i in range(cg.n)]


def baseline_predictions(train_start: np.ndarray, train_target: np.ndarray, test_start: np.ndarray,
                         neighbours: Sequence[Sequence[int]]) -> np.ndarray:
    """The most-frequent-neighbour baseline's prediction for each test start (module Notes)."""
    per_start: dict[int, Counter[int]] = {}
    for s, t in zip(train_start.tolist(), train_target.tolist()):
        per_start.setdefault(s, Counter())[t] += 1
    overall = Counter(train_target.tolist())
    out = np.zeros(len(test_start), dtype=np.int64)
    for i, s in enumerate(test_start.tolist()):
        nb = list(neighbours[s])
        counts = per_start.get(s) or overall
        if not nb:
            out[i] = s
            continue
        out[i] = max(nb, key=lambda v: (counts.get(v, 0), -nb.index(v)))
    return out


# --------------------------------------------------------------------------------------
# training
# --------------------------------------------------------------------------------------


def _metrics(net: ProbeGCN, X: torch.Tensor, y: torch.Tensor, loss_fn: nn.Module) -> tuple[float, float, float]:
    """(mean loss, accuracy, top-3 accuracy) of ``net`` in eval mode on ``(X, y)``."""
    was = net.training
    net.eval()
    with torch.no_grad():
        logits = net(X)
        loss = float(loss_fn(logits, y))
        top = logits.topk(min(3, logits.shape[1]), dim=1).indices
        acc = float((top[:, 0] == y).float().mean())
        top3 = float((top == y[:, None]).any(dim=1).float().mean())
    net.train(was)
    return loss, acc, top3


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _load_graph(card: dict[str, Any], graph: nx.Graph | None, dataset_path: Path) -> nx.Graph:
    from mustpass.scenarios import graph_hash

    if graph is None:
        # the card's source directory, relative to the dataset's folder (or absolute,
        # as older cards wrote it); then the dataset's own folder
        src = card.get("source_directory")
        here = dataset_path.resolve().parent
        tries = ([here / src / "graph.json"] if src else []) + [here / "graph.json"]
        gfile = next((f for f in tries if f.is_file()), None)
        if gfile is None:
            raise ModelError(f"{dataset_path}: no graph.json in the card's source directory {src!r} nor beside "
                             "the dataset; pass graph= explicitly")
        from mustpass.io import read_graph

        graph = read_graph(gfile, "json")
    want = card.get("graph_hash")
    got = graph_hash(graph)
    if want and got != want:
        raise ModelError(f"{dataset_path}: the dataset was built on graph hash {want[:12]}…, "
                         f"the given graph's is {got[:12]}…")
    return graph


def train(
    dataset_path: str | os.PathLike[str],
    out_dir: str | os.PathLike[str],
    *,
    epochs: int = 200,
    lr: float = 1e-4,
    batch_size: int = 32,
    patience: int = 10,
    seed: int = 0,
    device: str | torch.device | None = None,
    max_steps: int | None = None,
    eval_every: int = 1,
    model_config: ModelConfig | None = None,
    graph: nx.Graph | None = None,
    progress: bool = True,
) -> ProbeModel:
    """Train the probe network on ``dataset_path``; write the model directory ``out_dir``.

    Parameters
    ----------
    dataset_path:
        A Parquet dataset of :func:`mustpass.data.build_dataset` (its card beside it).
    out_dir:
        The model directory (created; files in it are overwritten).
    epochs, lr, batch_size, patience, seed, max_steps, eval_every:
        See :class:`TrainConfig`. ``seed`` drives initialisation, dropout and shuffling.
    device:
        ``None``: CUDA when available, else CPU.
    model_config:
        Network hyper-parameters (default :class:`ModelConfig`).
    graph:
        The dataset's graph; default: ``graph.json`` of the card's source directory.
        Its hash must equal the card's.
    progress:
        Show a tqdm bar over epochs.

    Returns
    -------
    ProbeModel
        The best network (lowest test loss), on CPU, with ``meta`` = ``config.json``.

    Raises
    ------
    ModelError, DatasetError
        Unreadable dataset, a graph that is not the dataset's, an empty side, bad parameters.
    """
    from mustpass.data import read_card, read_dataset
    from mustpass.data.dataset import card_path
    from mustpass.scenarios import graph_hash

    tc = TrainConfig(epochs, lr, batch_size, patience, seed, eval_every, max_steps)
    if tc.epochs < 1 or tc.batch_size < 1 or tc.patience < 1 or tc.eval_every < 1 or not tc.lr > 0:
        raise ModelError(f"epochs, batch_size, patience, eval_every must be >= 1 and lr > 0: {tc}")
    if tc.max_steps is not None and tc.max_steps < 1:
        raise ModelError(f"max_steps must be >= 1 or None, got {tc.max_steps}")
    mc = model_config or ModelConfig()
    dataset_path = Path(dataset_path)
    out = Path(out_dir)
    card = read_card(dataset_path)
    G = _load_graph(card, graph, dataset_path)
    cg = compile_graph(G)
    node_ids = tuple(str(v) for v in cg.nodes)
    index: dict[Hashable, int] = {v: i for i, v in enumerate(node_ids)}
    Xtr, ytr, str_ = encode_table(read_dataset(dataset_path, "train"), index)
    Xte, yte, ste = encode_table(read_dataset(dataset_path, "test"), index)
    if len(ytr) == 0 or len(yte) == 0:
        raise ModelError(f"{dataset_path}: needs train and test samples (has {len(ytr)} and {len(yte)})")

    dev = torch.device(device) if device is not None else torch.device("cuda" if torch.cuda.is_available() else "cpu")
    torch.manual_seed(tc.seed)
    gen = torch.Generator().manual_seed(tc.seed)
    net = ProbeGCN(cg.n, gcn_operator(cg), mc.hidden, mc.dropout, mc.bn_momentum).to(dev)
    opt = torch.optim.Adam(net.parameters(), lr=tc.lr)
    loss_fn = nn.CrossEntropyLoss()  # log loss of softmax(logits), the paper's L(θ)
    Xtr_t, ytr_t = torch.from_numpy(Xtr).to(dev), torch.from_numpy(ytr).to(dev)
    Xte_t, yte_t = torch.from_numpy(Xte).to(dev), torch.from_numpy(yte).to(dev)

    out.mkdir(parents=True, exist_ok=True)
    from torch.utils.tensorboard import SummaryWriter
    from tqdm.auto import tqdm

    writer = SummaryWriter(log_dir=str(out / "tb"))
    rows: list[dict[str, Any]] = []
    best_loss, best_state, best_epoch, bad, step = math.inf, copy.deepcopy(net.state_dict()), 0, 0, 0
    stopped_early = False
    bar = tqdm(range(1, tc.epochs + 1), desc="train", unit="epoch", disable=not progress, leave=False)
    epoch = 0
    try:
        for epoch in bar:
            net.train()
            perm = torch.randperm(len(ytr), generator=gen).to(dev)
            n_batches = math.ceil(len(ytr) / tc.batch_size)
            last_test: tuple[float, float, float] | None = None
            for b in range(n_batches):
                idx = perm[b * tc.batch_size:(b + 1) * tc.batch_size]
                if len(idx) < 2:  # batch norm needs two samples to train
                    continue
                logits = net(Xtr_t[idx])
                loss = loss_fn(logits, ytr_t[idx])
                opt.zero_grad()
                loss.backward()
                opt.step()
                step += 1
                row: dict[str, Any] = {"step": step, "epoch": epoch, "train_loss": loss.item(),
                                       "train_accuracy": float((logits.argmax(1) == ytr_t[idx]).float().mean())}
                last_step = b == n_batches - 1 or (tc.max_steps is not None and step >= tc.max_steps)
                if step % tc.eval_every == 0 or last_step:
                    last_test = _metrics(net, Xte_t, yte_t, loss_fn)
                    row.update(test_loss=last_test[0], test_accuracy=last_test[1], test_top3=last_test[2])
                rows.append(row)
                for k, v in row.items():
                    if k not in ("step", "epoch"):
                        writer.add_scalar(k.replace("_", "/", 1), v, step)
                if tc.max_steps is not None and step >= tc.max_steps:
                    break
            if last_test is None:
                last_test = _metrics(net, Xte_t, yte_t, loss_fn)
            bar.set_postfix(train_loss=f"{rows[-1]['train_loss']:.3f}" if rows else "-",
                            test_loss=f"{last_test[0]:.3f}", test_acc=f"{last_test[1]:.3f}")
            if last_test[0] < best_loss - 1e-6:
                best_loss, best_state, best_epoch, bad = last_test[0], copy.deepcopy(net.state_dict()), epoch, 0
            else:
                bad += 1
                if bad >= tc.patience:
                    stopped_early = True
                    break
            if tc.max_steps is not None and step >= tc.max_steps:
                break
    finally:
        bar.close()
        writer.flush()
        writer.close()

    net.load_state_dict(best_state)
    test_loss, test_acc, test_top3 = _metrics(net, Xte_t, yte_t, loss_fn)
    train_loss, train_acc, _ = _metrics(net, Xtr_t, ytr_t, loss_fn)
    base_pred = baseline_predictions(str_, ytr, ste, _neighbours(cg))
    base_acc = float((base_pred == yte).mean())

    cfile = card_path(dataset_path)
    config: dict[str, Any] = {
        "format": MODEL_FORMAT,
        "format_version": MODEL_FORMAT_VERSION,
        "mustpass_version": _version(),
        "n_nodes": cg.n,
        "model": mc.to_dict(),
        "training": {**asdict(tc), "device": str(dev), "steps": step, "epochs_run": epoch,
                     "best_epoch": best_epoch, "stopped_early": stopped_early,
                     "loss": "cross-entropy of softmax(logits) (the paper's log loss)", "optimizer": "Adam"},
        "graph": {"id": card.get("graph_id") or str(G.graph.get("name") or ""), "hash": graph_hash(G),
                  "nodes": list(node_ids), "directed": cg.directed},
        "dataset": {"path": os.path.relpath(dataset_path.resolve(), out.resolve()), "card_file": cfile.name if cfile.is_file() else None,
                    "card_sha256": _sha256(cfile) if cfile.is_file() else None,
                    "train": int(len(ytr)), "test": int(len(yte))},
        "metrics": {"test_loss": test_loss, "test_accuracy": test_acc, "test_top3_accuracy": test_top3,
                    "train_loss": train_loss, "train_accuracy": train_acc,
                    "baseline_accuracy": base_acc,
                    "baseline": "most frequent target among the start's neighbours in the training set"},
    }
    from safetensors.torch import save_file

    state = {k: v.detach().cpu().contiguous() for k, v in net.state_dict().items()}
    save_file(state, str(out / WEIGHTS_FILE))
    (out / CONFIG_FILE).write_text(json.dumps(config, indent=1) + "\n", encoding="utf-8")
    _write_curves(out / CURVES_FILE, rows)
    plot_curves(rows, out)
    net.cpu().eval()
    return ProbeModel(net, node_ids, config["graph"]["hash"], config["graph"]["id"], mc, config)


def _write_curves(path: Path, rows: list[dict[str, Any]]) -> None:
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, fieldnames=CURVE_COLUMNS, restval="")
        w.writeheader()
        w.writerows(rows)


def smooth(values: Sequence[float], weight: float = 0.8) -> list[float]:
    """Exponential moving average ``s_t = weight s_{t-1} + (1 - weight) x_t``, ``s_0 = x_0``
    (TensorBoard's smoothing, as in the paper's appendix curves).

    >>> smooth([0.0, 1.0, 1.0], 0.5)
    [0.0, 0.5, 0.75]
    """
    out: list[float] = []
    for x in values:
        out.append(x if not out else weight * out[-1] + (1 - weight) * x)
    return out


def plot_curves(rows: list[dict[str, Any]], out_dir: Path, smoothing: float = 0.8) -> None:
    """``loss.png`` and ``accuracy.png``: train and test curves per step, smoothed."""
    from matplotlib.figure import Figure

    for metric, ylabel, name in (("loss", "average log loss", "loss.png"), ("accuracy", "accuracy", "accuracy.png")):
        fig = Figure(figsize=(6, 4))
        ax = fig.add_subplot()
        for side, color in (("train", "tab:blue"), ("test", "tab:orange")):
            pts = [(r["step"], r[f"{side}_{metric}"]) for r in rows if f"{side}_{metric}" in r]
            if pts:
                ax.plot([p[0] for p in pts], smooth([p[1] for p in pts], smoothing), color=color, label=side)
        ax.set_xlabel("step")
        ax.set_ylabel(ylabel)
        ax.set_title(f"{metric} (smoothing {smoothing})")
        ax.grid(alpha=0.3)
        ax.legend()
        fig.tight_layout()
        fig.savefig(out_dir / name, dpi=100)


# --------------------------------------------------------------------------------------
# loading
# --------------------------------------------------------------------------------------


def load_model(model_dir: str | os.PathLike[str], graph: nx.Graph | CompiledGraph,
               device: str | torch.device | None = None) -> ProbeModel:
    """The :class:`ProbeModel` of a model directory written by :func:`train`, for ``graph``.

    Raises
    ------
    ModelError
        ``model_dir`` is not a model directory (missing or malformed ``config.json``
        or ``model.safetensors``), or ``graph`` is not the graph the model was
        trained on (its :func:`mustpass.scenarios.graph_hash` differs).
    """
    from mustpass.scenarios import graph_hash

    d = Path(model_dir)
    if not d.is_dir():
        raise ModelError(f"{d}: no such model directory")
    cfile, wfile = d / CONFIG_FILE, d / WEIGHTS_FILE
    for f in (cfile, wfile):
        if not f.is_file():
            raise ModelError(f"{d}: not a model directory (no {f.name}); train one with mustpass.learn.train")
    config = read_json(cfile, ModelError)
    if not isinstance(config, dict) or config.get("format") != MODEL_FORMAT:
        raise ModelError(f"{cfile}: not a {MODEL_FORMAT} config")
    try:
        g = config["graph"]
        want, gid, node_ids, n = str(g["hash"]), str(g.get("id", "")), tuple(str(v) for v in g["nodes"]), int(config["n_nodes"])
        mc = ModelConfig.from_dict(config["model"])
    except (KeyError, TypeError, ValueError) as exc:
        raise ModelError(f"{cfile}: malformed config ({type(exc).__name__}: {exc})") from None
    nxg = graph.source if isinstance(graph, CompiledGraph) else graph
    if nxg is None:
        raise ModelError("load_model needs the networkx graph (a CompiledGraph without its source cannot be hashed)")
    got = graph_hash(nxg)
    if got != want:
        raise ModelError(f"{d}: the model was trained on graph {gid!r} (hash {want[:12]}…); "
                         f"the given graph's hash is {got[:12]}…; train a model for this graph")
    from safetensors import SafetensorError
    from safetensors.torch import load_file

    try:
        state = load_file(str(wfile))
    except (SafetensorError, OSError, ValueError) as exc:
        raise ModelError(f"{wfile}: unreadable weights ({exc})") from None
    net = ProbeGCN(n, torch.zeros(n, n), mc.hidden, mc.dropout, mc.bn_momentum)
    try:
        net.load_state_dict(state, strict=True)
    except RuntimeError as exc:
        raise ModelError(f"{wfile}: weights do not match config.json ({str(exc).splitlines()[0]})") from None
    if device is not None:
        net.to(torch.device(device))
    return ProbeModel(net, node_ids, want, gid, mc, config)
