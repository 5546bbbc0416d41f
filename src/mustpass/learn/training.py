"""Training a probe network end to end: read the samples, fit, score, write the model directory.

:func:`train` reads a per-graph dataset written by :func:`mustpass.data.build_dataset`
(paper §5.4–5.5), fits a network (:mod:`mustpass.learn.nets`, ``arch="mpnn"`` by
default, ``"paper"`` for the paper's), keeps the weights of the epoch with the best
*validation* top-1, evaluates the *test* side once with those weights, and writes a
model directory (:mod:`mustpass.learn.store`). :func:`train_general` does the same
for the general model on the samples of many graphs
(:func:`mustpass.families.general_dataset`), split by graph; :func:`training_report`
is what training it prints.

The work is split by module: :mod:`~mustpass.learn.samples` (the dataset as arrays),
:mod:`~mustpass.learn.fitting` (the optimisation and the choice of the epoch, on
validation only), :mod:`~mustpass.learn.metrics` (the network and the rules on each
side) and :mod:`~mustpass.learn.store` (the model directory).

Notes
-----
*Protocol.* Three sides split by root, so no walk has samples on two sides: ``train``
fits the weights; ``val`` chooses everything else (the epoch kept, early stopping);
``test`` is scored once, at the end, and never read before. A dataset with only
``train`` / ``test`` (older ones) gets its validation side carved out of ``train``
by root (``val_share`` of the training roots, seeded). The general model's sides are
graphs: validation and test graphs are graphs the network never saw.
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import asdict
from pathlib import Path
from typing import Any, Hashable, Sequence

import networkx as nx
import numpy as np
import torch

from mustpass._files import package_version
from mustpass.errors import ModelError
from mustpass.graph import compile_graph, graph_hash
from mustpass.learn.config import ARCHS, GENERAL_CONFIG, ModelConfig, MPNNConfig
from mustpass.learn.features import gcn_operator
from mustpass.learn.fitting import TrainConfig, fit, fit_general
from mustpass.learn.inputs import GraphInputs, resolve_device
from mustpass.learn.metrics import evaluate_general_sides, fresh_metrics, root_rule_metrics, side_metrics
from mustpass.learn.nets import build_net
from mustpass.learn.probe import GeneralProbeModel, ProbeModel
from mustpass.learn.samples import GraphSamples, dataset_dirs, read_general, read_samples
from mustpass.learn.store import GENERAL_DIR, MODEL_FORMAT, MODEL_FORMAT_VERSION, SCOPE, save_model

__all__ = ["ARCH_DEFAULTS", "train", "train_general", "training_report"]

#: Per architecture: (learning rate, batch size) when the caller gives none. The
#: paper's are its §5.5; the mpnn's were chosen on validation.
ARCH_DEFAULTS = {"paper": (1e-4, 32), "mpnn": (1e-3, 128)}


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _load_graph(card: dict[str, Any], graph: nx.Graph | None, dataset_path: Path) -> nx.Graph:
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
    arch: str = "mpnn",
    loss: str = "set",
    epochs: int = 200,
    lr: float | None = None,
    batch_size: int | None = None,
    patience: int = 10,
    seed: int = 0,
    device: str | torch.device | None = "cpu",
    max_steps: int | None = None,
    eval_every: int | None = None,
    lr_decay: float = 1.0,
    val_share: float = 0.15,
    time_limit: float | None = None,
    model_config: ModelConfig | MPNNConfig | None = None,
    graph: nx.Graph | None = None,
    fresh: bool = True,
    progress: bool = True,
) -> ProbeModel:
    """Train a probe network on ``dataset_path``; write the model directory ``out_dir``.

    Parameters
    ----------
    dataset_path:
        A Parquet dataset of :func:`mustpass.data.build_dataset` (its card beside it).
    out_dir:
        The model directory (created; files in it are overwritten).
    arch:
        ``"mpnn"`` (default) or ``"paper"`` (:mod:`mustpass.learn.nets`); ignored
        when ``model_config`` is given (its class decides).
    loss:
        ``"set"`` (any optimal next node is right) or ``"label"`` (the paper's).
    epochs, patience, seed, max_steps, eval_every, lr_decay, val_share, time_limit:
        See :class:`TrainConfig`. ``seed`` drives initialisation, dropout, shuffling
        and a carved validation side.
    lr, batch_size:
        ``None``: the architecture's default (:data:`ARCH_DEFAULTS`).
    device:
        ``"cpu"`` (default), ``"cuda"`` or ``"auto"`` (CUDA when available).
    model_config:
        Network hyper-parameters (default: the architecture's defaults).
    graph:
        The dataset's graph; default: ``graph.json`` of the card's source directory.
        Its hash must equal the card's.
    fresh:
        Also score the model and the rules on the dataset's held-out fresh instances
        (:func:`fresh_metrics`; ``metrics["fresh"]``), when its card has holdouts.
    progress:
        Show a tqdm bar over epochs with the validation accuracy.

    Returns
    -------
    ProbeModel
        The network of the best validation epoch, on CPU, with ``meta`` = ``config.json``.

    Raises
    ------
    ModelError, DatasetError
        Unreadable dataset, a graph that is not the dataset's, an empty side, bad parameters.

    Examples
    --------
    >>> model = train("runs/maneuver/data.parquet", "models/maneuver")  # doctest: +SKIP
    >>> model.meta["metrics"]["test"]["top1"]  # doctest: +SKIP
    """
    from mustpass.data import read_card
    from mustpass.data.dataset import card_path

    if model_config is None:
        if arch not in ARCHS:
            raise ModelError(f"arch must be one of {', '.join(ARCHS)}, got {arch!r}")
        model_config = MPNNConfig() if arch == "mpnn" else ModelConfig()
    arch = model_config.arch
    d_lr, d_bs = ARCH_DEFAULTS[arch]
    tc = TrainConfig(epochs, d_lr if lr is None else lr, d_bs if batch_size is None else batch_size, patience, seed,
                     eval_every, max_steps, loss, lr_decay, val_share, time_limit)
    tc.check()
    dataset_path = Path(dataset_path)
    out = Path(out_dir)
    card = read_card(dataset_path)
    G = _load_graph(card, graph, dataset_path)
    cg = compile_graph(G)
    node_ids = tuple(str(v) for v in cg.nodes)
    index: dict[Hashable, int] = {v: i for i, v in enumerate(node_ids)}
    sides, info = read_samples(dataset_path, index, val_share=tc.val_share, seed=tc.seed)
    if len(sides["train"]) == 0 or len(sides["test"]) == 0:
        raise ModelError(f"{dataset_path}: needs train and test samples "
                         f"(has {len(sides['train'])} and {len(sides['test'])})")

    dev = resolve_device(device)
    torch.manual_seed(tc.seed)
    net = build_net(model_config, cg.n, gcn_operator(cg) if arch == "paper" else None).to(dev)
    inputs = GraphInputs.of(cg, dev)
    out.mkdir(parents=True, exist_ok=True)
    res = fit(net, inputs, sides["train"], sides["val"], tc, log_dir=out / "tb", progress=progress)
    metrics = side_metrics(net, inputs, sides, cg, node_ids, tc.loss)
    cfile = card_path(dataset_path)
    loss_text = {"set": "-log sum of softmax over the optimal next nodes (tie-aware)",
                 "label": "cross-entropy of softmax(logits) against the target (the paper's log loss)"}[tc.loss]
    config: dict[str, Any] = {
        "format": MODEL_FORMAT,
        "format_version": MODEL_FORMAT_VERSION,
        "mustpass_version": package_version(),
        "n_nodes": cg.n,
        "model": model_config.to_dict(),
        "training": {**asdict(tc), "device": str(dev), "steps": res.steps, "epochs_run": res.epochs_run,
                     "best_epoch": res.best_epoch, "stopped_early": res.stopped_early,
                     "seconds": round(res.seconds, 1), "torch_threads": torch.get_num_threads(),
                     "selection": "best validation top-1 (ties: lower validation loss), the untrained network included; "
                                  "test scored once at the end",
                     "loss_text": loss_text, "optimizer": "Adam",
                     "parameters": int(sum(p.numel() for p in net.parameters()))},
        "graph": {"id": card.get("graph_id") or str(G.graph.get("name") or ""), "hash": graph_hash(G),
                  "nodes": list(node_ids), "directed": cg.directed},
        "dataset": {"path": os.path.relpath(dataset_path.resolve(), out.resolve()),
                    "card_file": cfile.name if cfile.is_file() else None,
                    "card_sha256": _sha256(cfile) if cfile.is_file() else None,
                    **{side: int(len(s)) for side, s in sides.items()},
                    "roots": {side: int(len(np.unique(s.root))) for side, s in sides.items()}, **info},
        "metrics": metrics,
    }
    net.cpu().eval()
    model = ProbeModel(net, node_ids, config["graph"]["hash"], config["graph"]["id"], model_config, config)
    if fresh:
        metrics["fresh"] = fresh_metrics(model, G, dataset_path)
    save_model(out, net, config, res.curves)
    return model


def _capped(gs: GraphSamples, cap: int, seed: int) -> GraphSamples:
    """``gs`` with every root and at most ``cap`` of its other samples (seeded)."""
    roots = np.flatnonzero(gs.depth == 0)
    rest = np.flatnonzero(gs.depth != 0)
    if len(rest) <= cap:
        return gs
    keep = np.sort(np.concatenate([roots, rest[np.random.default_rng([seed, len(gs)]).permutation(len(rest))[:cap]]]))
    return GraphSamples(gs.graph_id, gs.family, gs.graph, gs.inputs, gs.samples.take(keep), gs.depth[keep])


def train_general(
    dataset_dir: str | os.PathLike[str] | Sequence[str | os.PathLike[str]],
    out_dir: str | os.PathLike[str] = GENERAL_DIR,
    *,
    model_config: MPNNConfig | None = None,
    epochs: int = 50,
    lr: float = 1e-3,
    batch_size: int = 128,
    graphs_per_step: int = 4,
    patience: int = 6,
    seed: int = 0,
    max_steps: int | None = None,
    eval_every: int | None = None,
    lr_decay: float = 1.0,
    time_limit: float | None = None,
    val_cap: int | None = 64,
    device: str | torch.device | None = "cpu",
    progress: bool = True,
) -> GeneralProbeModel:
    """Train the general model on a general dataset (or several); write the model directory ``out_dir``.

    Parameters are those of :func:`mustpass.learn.train` and :func:`fit_general`;
    ``model_config`` defaults to :data:`GENERAL_CONFIG`; ``val_cap``: the validation
    during training reads every root of each validation graph and at most that many
    of its other samples (seeded; ``None``: all), the final metrics read them all. The written ``config.json``
    has ``"scope": "any graph"`` (so :func:`mustpass.learn.load_model` accepts any
    graph), the dataset card (``"card"``: the first dataset's; ``"cards"``: every
    dataset's, when ``dataset_dir`` lists several, pooled as :func:`read_general`
    does), and metrics on the validation and test graphs (all samples, and roots only
    beside the hand-made rules).
    """
    from mustpass.families import CARD_FILE

    mc = model_config or GENERAL_CONFIG
    if not isinstance(mc, MPNNConfig):
        raise ModelError("a general model needs the mpnn architecture (the paper's is bound to one graph)")
    tc = TrainConfig(epochs, lr, batch_size, patience, seed, eval_every, max_steps, "set", lr_decay, 0.15, time_limit)
    tc.check()
    dev = resolve_device(device)
    sides = read_general(dataset_dir, dev)
    torch.manual_seed(seed)
    net = build_net(mc, 0).to(dev)
    val = sides["val"] if val_cap is None else [_capped(gs, val_cap, seed) for gs in sides["val"]]
    res = fit_general(net, sides["train"], val, tc, graphs_per_step=graphs_per_step,
                      eval_every=eval_every, progress=progress)
    net.eval()
    metrics: dict[str, Any] = {}
    for side in ("val", "test"):
        metrics[side], roots = evaluate_general_sides(net, sides[side])
        metrics[f"{side}_roots"] = {"model": roots,
                                    **root_rule_metrics(sides[side])}
    cards = [json.loads((d / CARD_FILE).read_text(encoding="utf-8")) for d in dataset_dirs(dataset_dir)]
    config = {
        "format": MODEL_FORMAT,
        "format_version": MODEL_FORMAT_VERSION,
        "mustpass_version": package_version(),
        "scope": SCOPE,
        "model": mc.to_dict(),
        "training": {**asdict(tc), "graphs_per_step": graphs_per_step, "val_cap": val_cap, "device": str(dev), "steps": res.steps,
                     "epochs_run": res.epochs_run, "best_epoch": res.best_epoch, "best_val": res.best_val,
                     "stopped_early": res.stopped_early, "seconds": round(res.seconds, 1),
                     "torch_threads": torch.get_num_threads(), "optimizer": "Adam",
                     "selection": "best validation top-1 on the roots of the validation graphs (ties: top-1 on all their "
                                  "samples, then loss), the untrained network included; test graphs scored once",
                     "parameters": int(sum(p.numel() for p in net.parameters()))},
        "dataset": {"card": cards[0], **({"cards": cards} if len(cards) > 1 else {}),
                    "samples": {s: int(sum(len(g) for g in v)) for s, v in sides.items()},
                    "graphs": {s: len(v) for s, v in sides.items()}},
        "metrics": metrics,
    }
    net.cpu()
    save_model(out_dir, net, config, res.curves)
    return GeneralProbeModel(net, (), "", SCOPE, mc, config)


def training_report(model: GeneralProbeModel, out_dir: str | os.PathLike[str]) -> list[str]:
    """What training the general model prints (``mustpass train --general``): where the
    model went, its steps and time, and top-1 on the validation and test graphs (all
    samples; roots beside the hand-made rules)."""
    m, t = model.meta["metrics"], model.meta["training"]
    lines = [f"general model written to {out_dir} ({t['steps']} steps, best epoch {t['best_epoch']} of "
             f"{t['epochs_run']}, {t['seconds']:.0f} s)"]
    for side in ("val", "test"):
        r = m[f"{side}_roots"]
        rules = ", ".join(f"{name} {r[name]['top1']:.4f}" for name in r if name != "model")
        lines.append(f"{side} graphs ({m[side].get('count', 0)} samples): top-1 {m[side]['top1']:.4f}; roots: model "
                     f"{r['model']['top1']:.4f}, {rules}")
    return lines
