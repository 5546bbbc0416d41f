"""One probe for every graph: the ``mpnn`` network trained on many generated graphs.

A per-graph model (:func:`mustpass.learn.train`) is bound to the graph it was trained
on and refuses any other. The ``mpnn`` architecture itself is not: its inputs are
distances divided by a graph statistic, its layers pass messages on the real arcs,
and its head scores each arc out of the start (:mod:`mustpass.learn.model`). Trained
on the samples of many graphs at once, the same weights rank the start's neighbours
on any graph. This module trains and loads such a *general* model::

    python -m mustpass.learn.general dataset --out results/general      # graphs + exact samples
    python -m mustpass.learn.general train results/general --out DIR    # the network

    from mustpass.learn import load_model
    model = load_model("general", G)        # the shipped model, for any graph G
    model.probabilities(inst)               # as a per-graph model

The dataset (:func:`mustpass.families.general_dataset`) holds graphs of the training
families (:data:`mustpass.families.TRAIN_FAMILIES`) and the exact Lemma 1 samples of
each, split *by graph*: validation (the epoch kept, early stopping) and test are
graphs the network never saw. The shipped model lives in
``mustpass/learn/models/general`` (:data:`GENERAL_DIR`).

Notes
-----
*Batches.* The network runs on copies of one graph at a time
(:class:`~mustpass.learn.model.GraphInputs`). An optimiser step takes
``graphs_per_step`` chunks of up to ``batch_size / graphs_per_step`` samples, each
chunk from one graph, and averages the tie-aware loss
(:func:`~mustpass.learn.train.set_loss`) over all their samples: every step sees
several graphs, so no step fits one graph alone.
"""

from __future__ import annotations

import argparse
import copy
import json
import math
import os
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Hashable, Sequence

import networkx as nx
import numpy as np
import torch

from mustpass.errors import ModelError
from mustpass.graph import CompiledGraph, compile_graph
from mustpass.learn.model import GraphInputs, MPNNConfig, ProbeModel, batch_logits, build_net, model_config_from_dict
from mustpass.learn.train import (
    MODEL_FORMAT,
    MODEL_FORMAT_VERSION,
    FitResult,
    Samples,
    TrainConfig,
    _mask,
    _node_indices,
    _scores,
    _summary,
    load_net,
    read_model_dir,
    resolve_device,
    save_model,
    set_loss,
)

__all__ = ["GENERAL_DIR", "GENERAL_NAME", "SCOPE", "GENERAL_CONFIG", "model_path", "GraphSamples", "GeneralProbeModel",
           "read_general", "fit_general", "evaluate_general", "evaluate_general_sides", "train_general",
           "training_report", "general_model",
           "load_general",
           "main"]

#: The shipped general model.
GENERAL_DIR = Path(__file__).resolve().with_name("models") / "general"
#: ``load_model(GENERAL_NAME, G)`` loads it.
GENERAL_NAME = "general"
#: ``config.json["scope"]`` of a model that serves any graph.
SCOPE = "any graph"


def model_path(model_dir: str | os.PathLike[str]) -> Path:
    """The directory a model argument names: :data:`GENERAL_DIR` for ``"general"``
    (write ``./general`` for a directory of that name), else ``model_dir`` itself."""
    return GENERAL_DIR if str(model_dir) == GENERAL_NAME else Path(model_dir)
#: The network of the shipped model.
GENERAL_CONFIG = MPNNConfig(hidden=48, layers=4, conv="gine", dropout=0.0, attention=1, tour=True)


class GeneralProbeModel(ProbeModel):
    """A :class:`~mustpass.learn.model.ProbeModel` that serves any graph.

    Its network is an ``mpnn`` (equivariant: node order does not matter), so the
    graph check of a per-graph model has nothing to check; every method is the
    per-graph model's (:meth:`probabilities`, :meth:`probabilities_batch`).
    """

    def rows_for(self, cg: CompiledGraph) -> np.ndarray:
        """The graph's own order (any graph is accepted)."""
        return np.arange(cg.n, dtype=np.int64)


# --------------------------------------------------------------------------------------
# data
# --------------------------------------------------------------------------------------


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


def _dataset_dirs(directory: str | os.PathLike[str] | Sequence[str | os.PathLike[str]]) -> list[Path]:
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
    dirs = _dataset_dirs(directory)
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
        start = _node_indices(t["start"], index, "start")
        end = _node_indices(t["end"], index, "end")
        target = _node_indices(t["target"], index, "target")
        mand = _mask(t["mandatory"], index, cg.n, "mandatory")
        r = np.arange(len(start))
        mand[r, start] = False
        mand[r, end] = False
        opt = _mask(t["optimal"], index, cg.n, "optimal")
        opt[r, target] = True
        root = np.asarray(t["root_id"].to_numpy(zero_copy_only=False)).astype(str)
        out[s].append(GraphSamples(g, fam.get(g, ""), G, GraphInputs.of(cg, device),
                                   Samples(start, end, mand, opt, target, root),
                                   np.asarray(t["depth"].to_numpy())))
    return out


# --------------------------------------------------------------------------------------
# metrics
# --------------------------------------------------------------------------------------


@torch.no_grad()
def _hits(net: torch.nn.Module, gs: GraphSamples, chunk: int = 1024) -> dict[str, np.ndarray]:
    s, inputs = gs.samples, gs.inputs
    t = s.tensors(inputs.device)
    parts = [batch_logits(net, inputs, t["start"][i:i + chunk], t["end"][i:i + chunk], t["mandatory"][i:i + chunk])
             for i in range(0, len(s), chunk)]
    logits = torch.cat(parts) if parts else torch.zeros(0, inputs.n)
    out = _scores(logits, s, inputs)
    out["loss"] = (torch.logsumexp(logits, 1) - torch.logsumexp(
        torch.where(t["optimal"], logits, torch.full((), -torch.inf)), 1)).cpu().numpy()
    return out


def evaluate_general(net: torch.nn.Module, sets: Sequence[GraphSamples], roots_only: bool = False) -> dict[str, Any]:
    """Top-1 / top-3 / label / loss of ``net`` over the samples of several graphs.

    The layout of :func:`mustpass.data.oracle.score_ordering` (``count, top1, top3,
    label, top1_by_cardinality``) plus ``loss`` and ``graphs``; ``roots_only``: the
    depth-0 samples only (the instances as drawn).
    """
    return evaluate_general_sides(net, sets)[1 if roots_only else 0]


def evaluate_general_sides(net: torch.nn.Module, sets: Sequence[GraphSamples]) -> tuple[dict[str, Any], dict[str, Any]]:
    """:func:`evaluate_general` on all samples and on the roots only, from one pass of
    ``net`` over the samples."""
    was = net.training
    net.eval()
    hits = [_hits(net, gs) for gs in sets]
    net.train(was)
    out = []
    for roots_only in (False, True):
        acc: dict[str, list[np.ndarray]] = {"top1": [], "top3": [], "label": [], "loss": []}
        card: list[np.ndarray] = []
        for gs, h in zip(sets, hits):
            keep = gs.depth == 0 if roots_only else np.ones(len(gs), dtype=bool)
            for k in acc:
                acc[k].append(h[k][keep])
            card.append(gs.samples.cardinality[keep])
        cat = {k: np.concatenate(v) if v else np.zeros(0) for k, v in acc.items()}
        loss = cat.pop("loss")
        side = _summary(cat, np.concatenate(card) if card else np.zeros(0, dtype=np.int64))
        side["loss"] = float(loss.mean()) if loss.size else math.nan
        side["graphs"] = len(sets)
        out.append(side)
    return out[0], out[1]


# --------------------------------------------------------------------------------------
# fitting
# --------------------------------------------------------------------------------------


def _chunks(sets: Sequence[GraphSamples], size: int, gen: torch.Generator) -> list[tuple[int, torch.Tensor]]:
    """Every training sample once, as ``(graph, indices)`` chunks of at most ``size``, shuffled."""
    out = []
    for g, gs in enumerate(sets):
        perm = torch.randperm(len(gs), generator=gen)
        out += [(g, perm[i:i + size]) for i in range(0, len(gs), size)]
    order = torch.randperm(len(out), generator=gen).tolist()
    return [out[i] for i in order]


def fit_general(net: torch.nn.Module, train: Sequence[GraphSamples], val: Sequence[GraphSamples], tc: TrainConfig,
                *, graphs_per_step: int = 4, eval_every: int | None = None, progress: bool = True) -> FitResult:
    """Optimise ``net`` on the samples of many graphs; choose the weights on ``val`` graphs only.

    Each step averages the loss over ``graphs_per_step`` one-graph chunks (module
    Notes). Validation (before the first step, every ``eval_every`` steps, and at the
    end of each epoch) scores the validation graphs; the weights with the best
    validation top-1 on the *roots* (the instances as drawn, which is what a probe is
    asked; ties: top-1 on all samples, then lower loss) are kept, so the fit is never
    worse on validation than the untrained network, which is the local-search rule
    (:class:`~mustpass.learn.model.ProbeMPNN`). Training stops after ``tc.patience``
    validations without a better one, at ``tc.max_steps`` or after ``tc.time_limit``
    seconds.
    """
    from tqdm.auto import tqdm

    tc.check()
    if not train or not val:
        raise ModelError(f"needs training and validation graphs (has {len(train)} and {len(val)})")
    if graphs_per_step < 1:
        raise ModelError(f"graphs_per_step must be >= 1, got {graphs_per_step}")
    torch.manual_seed(tc.seed)
    gen = torch.Generator().manual_seed(tc.seed)
    opt = torch.optim.Adam(net.parameters(), lr=tc.lr)
    sched = torch.optim.lr_scheduler.ExponentialLR(opt, gamma=tc.lr_decay)
    tensors = [gs.samples.tensors(gs.inputs.device) for gs in train]
    chunk = max(1, tc.batch_size // graphs_per_step)
    rows: list[dict[str, Any]] = []
    best = FitResult(copy.deepcopy(net.state_dict()), 0, {}, 0, 0, False, 0.0, rows)
    best_key = (-math.inf, -math.inf, -math.inf)
    bad = step = epoch = 0
    pending: list[tuple[float, float]] = []
    t0 = time.perf_counter()
    stop = False

    def validate() -> bool:
        """Score ``val``, keep the weights when they are the best so far; True when they are."""
        nonlocal best_key
        m, r = evaluate_general_sides(net, val)
        row: dict[str, Any] = {"step": step, "epoch": epoch}
        if pending:  # none before the first step
            row.update(train_loss=float(np.mean([x[0] for x in pending])),
                       train_accuracy=float(np.mean([x[1] for x in pending])))
        row.update(val_loss=m["loss"], val_accuracy=m["top1"], val_top3=m["top3"], val_roots_accuracy=r["top1"])
        pending.clear()
        rows.append(row)
        bar.set_postfix(loss=f"{row.get('train_loss', math.nan):.3f}", val_roots=f"{r['top1']:.4f}", epoch=epoch)
        key = (r["top1"], m["top1"], -m["loss"])
        if key <= best_key:
            return False
        best_key = key
        best.state, best.best_epoch = copy.deepcopy(net.state_dict()), epoch
        best.best_val = {"top1": m["top1"], "roots_top1": r["top1"], "loss": m["loss"], "top3": m["top3"], "step": step}
        return True

    bar = tqdm(total=None, desc="train", unit="step", disable=not progress, leave=False)
    try:
        validate()  # step 0: the untrained network
        for epoch in range(1, tc.epochs + 1):
            net.train()
            chunks = _chunks(train, chunk, gen)
            for b in range(0, len(chunks), graphs_per_step):
                group = chunks[b:b + graphs_per_step]
                total = sum(len(ix) for _, ix in group)
                opt.zero_grad()
                loss_sum = hit_sum = 0.0
                for g, ix in group:
                    gs, t = train[g], tensors[g]
                    logits = batch_logits(net, gs.inputs, t["start"][ix], t["end"][ix], t["mandatory"][ix])
                    loss = set_loss(logits, t["optimal"][ix]) if tc.loss == "set" else \
                        torch.nn.functional.cross_entropy(logits, t["target"][ix])
                    (loss * (len(ix) / total)).backward()
                    loss_sum += float(loss.detach()) * len(ix)
                    with torch.no_grad():
                        hit_sum += float(torch.gather(t["optimal"][ix], 1, logits.argmax(1, keepdim=True)).sum())
                opt.step()
                step += 1
                bar.update(1)
                pending.append((loss_sum / total, hit_sum / total))
                stop = ((tc.max_steps is not None and step >= tc.max_steps)
                        or (tc.time_limit is not None and time.perf_counter() - t0 >= tc.time_limit))
                last_of_epoch = b + graphs_per_step >= len(chunks)
                if not (stop or last_of_epoch or (eval_every is not None and step % eval_every == 0)):
                    continue
                if validate():
                    bad = 0
                else:
                    bad += 1
                    if bad >= tc.patience:
                        best.stopped_early = stop = True
                if stop:
                    break
            sched.step()
            if stop:
                break
    finally:
        bar.close()
    net.load_state_dict(best.state)
    best.epochs_run, best.steps, best.seconds = epoch, step, time.perf_counter() - t0
    return best


def _rule_metrics(sets: Sequence[GraphSamples]) -> dict[str, Any]:
    """The hand-made rules on the root samples of ``sets`` (score_ordering layout)."""
    from mustpass.data.oracle import Oracle, rule_nearest_mandatory, rule_towards_end, score_ordering
    from mustpass.learn.train import oracle_samples

    out: dict[str, Any] = {}
    for name, rule in (("nearest_mandatory", rule_nearest_mandatory), ("towards_end", rule_towards_end)):
        insts: list[Any] = []
        rank_of: dict[int, Any] = {}
        for gs in sets:
            o = Oracle(gs.graph)
            xs = oracle_samples(gs.samples.take(np.flatnonzero(gs.depth == 0)), o.names)
            insts += xs
            fn = rule(o)
            rank_of.update((id(x), fn) for x in xs)
        out[name] = score_ordering(lambda x: rank_of[id(x)](x), insts)
    return out


# --------------------------------------------------------------------------------------
# train = read + fit + evaluate + save
# --------------------------------------------------------------------------------------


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
    from mustpass.data.generate import _version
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
                                    **_rule_metrics(sides[side])}
    cards = [json.loads((d / CARD_FILE).read_text(encoding="utf-8")) for d in _dataset_dirs(dataset_dir)]
    config = {
        "format": MODEL_FORMAT,
        "format_version": MODEL_FORMAT_VERSION,
        "mustpass_version": _version(),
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


# --------------------------------------------------------------------------------------
# loading
# --------------------------------------------------------------------------------------


def general_model(config: dict[str, Any], wfile: Path, device: str | torch.device | None = None) -> GeneralProbeModel:
    """The :class:`GeneralProbeModel` of a general model's ``config.json`` and weights."""
    mc = model_config_from_dict(config.get("model") or {})
    if not isinstance(mc, MPNNConfig):
        raise ModelError(f"{wfile.parent}: a general model needs the mpnn architecture, not {mc.arch!r}")
    return GeneralProbeModel(load_net(mc, 0, wfile, device), (), "", SCOPE, mc, config)


def load_general(model_dir: str | os.PathLike[str] = GENERAL_DIR,
                 device: str | torch.device | None = None) -> GeneralProbeModel:
    """The general model of ``model_dir`` (default: the shipped one), for any graph.

    ``load_model(model_dir, G)`` gives the same; this one needs no graph and refuses
    a per-graph model. Raises :class:`ModelError` when ``model_dir`` is not a model
    directory or its model is bound to one graph (no ``"scope": "any graph"``).
    """
    config, wfile = read_model_dir(model_dir)
    if config.get("scope") != SCOPE:
        raise ModelError(f"{model_dir}: a per-graph model, not a general one; load it with load_model(DIR, G)")
    return general_model(config, wfile, device)


# --------------------------------------------------------------------------------------
# command line
# --------------------------------------------------------------------------------------


def training_report(model: GeneralProbeModel, out_dir: str | os.PathLike[str]) -> list[str]:
    """What training prints (``mustpass train --general`` and this module's ``train``):
    where the model went, its steps and time, and top-1 on the validation and test
    graphs (all samples; roots beside the hand-made rules)."""
    m, t = model.meta["metrics"], model.meta["training"]
    lines = [f"general model written to {out_dir} ({t['steps']} steps, best epoch {t['best_epoch']} of "
             f"{t['epochs_run']}, {t['seconds']:.0f} s)"]
    for side in ("val", "test"):
        r = m[f"{side}_roots"]
        rules = ", ".join(f"{name} {r[name]['top1']:.4f}" for name in r if name != "model")
        lines.append(f"{side} graphs ({m[side].get('count', 0)} samples): top-1 {m[side]['top1']:.4f}; roots: model "
                     f"{r['model']['top1']:.4f}, {rules}")
    return lines


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m mustpass.learn.general dataset|train ...`` (see the module docstring)."""
    from mustpass.families import TRAIN_FAMILIES, general_dataset

    p = argparse.ArgumentParser(prog="python -m mustpass.learn.general", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)
    q = sub.add_parser("dataset", help="generate graphs and their exact Lemma 1 samples")
    q.add_argument("--out", required=True)
    q.add_argument("--families", default=",".join(TRAIN_FAMILIES))
    q.add_argument("--count", type=int, default=500, help="graphs per family")
    q.add_argument("--nodes", default="10-80", help="size range LOW-HIGH")
    q.add_argument("--roots", type=int, default=40, help="roots per graph")
    q.add_argument("--child-share", type=float, default=1.0, help="share of Lemma 1 children kept")
    q.add_argument("--seed", type=int, default=0)
    t = sub.add_parser("train", help="train the general model on a general dataset")
    t.add_argument("dataset", nargs="+", help="general dataset directories (several are pooled)")
    t.add_argument("--out", default=str(GENERAL_DIR))
    t.add_argument("--epochs", type=int, default=50)
    t.add_argument("--lr", type=float, default=1e-3)
    t.add_argument("--lr-decay", type=float, default=1.0)
    t.add_argument("--batch-size", type=int, default=128)
    t.add_argument("--graphs-per-step", type=int, default=4)
    t.add_argument("--patience", type=int, default=6)
    t.add_argument("--eval-every", type=int, default=None)
    t.add_argument("--time-limit", type=float, default=None, help="seconds of fitting")
    t.add_argument("--val-cap", type=int, default=64, help="validation samples per graph during training")
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--threads", type=int, default=None, help="torch threads (default: torch's)")
    t.add_argument("--device", default="cpu", choices=("cpu", "cuda", "auto"))
    t.add_argument("--no-progress", action="store_true")
    args = p.parse_args(argv)
    if args.command == "dataset":
        lo, _, hi = args.nodes.partition("-")
        card = general_dataset(args.out, families=args.families.split(","), count=args.count,
                               n_range=(int(lo), int(hi or lo)), roots=args.roots, child_share=args.child_share,
                               seed=args.seed, progress=True)
        print(json.dumps(card, indent=1))
        return 0
    if args.threads:
        torch.set_num_threads(args.threads)
    model = train_general(args.dataset, args.out, epochs=args.epochs, lr=args.lr, lr_decay=args.lr_decay,
                          batch_size=args.batch_size, graphs_per_step=args.graphs_per_step, patience=args.patience,
                          eval_every=args.eval_every, time_limit=args.time_limit, val_cap=args.val_cap, seed=args.seed,
                          device=args.device, progress=not args.no_progress)
    print("\n".join(training_report(model, args.out)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
