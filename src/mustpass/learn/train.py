"""Training a probe network on a Lemma 1 dataset (paper §5.4–5.5), and loading it back.

:func:`train` reads a dataset written by :func:`mustpass.data.build_dataset`, fits a
network (:mod:`mustpass.learn.model`, ``arch="mpnn"`` by default, ``"paper"`` for the
paper's), keeps the weights of the epoch with the best *validation* top-1, evaluates
the *test* side once with those weights, and writes a *model directory*::

    model.safetensors   weights (and, for ``paper``, batch-norm statistics and Â)
    config.json         architecture, hyper-parameters, graph id/hash/node order,
                        dataset card hash, metrics (val and test, the rules and the
                        baseline on the same samples, the fresh held-out instances)
    curves.csv          train loss/accuracy (means over the steps since the last row; at
                        most 50 rows an epoch), val loss/top-1/top-3 where evaluated
                        (general models: also val top-1 on the roots, and a row at step 0)
    tb/                 the same curves as TensorBoard events
    loss.png accuracy.png   train and val curves, exponential smoothing 0.8 (paper appendix)

The work is split in three: :func:`read_samples` (the dataset as arrays),
:func:`fit` (the optimisation and the choice of the epoch, on validation only) and
:func:`save_model`; :func:`evaluate_samples` scores a network on a side,
:func:`fresh_metrics` on the dataset's held-out fresh instances, and
:func:`model_ranking` turns a model into a ranking for
:func:`mustpass.data.oracle.score_ordering`.
:func:`load_model` reads a model directory back for a graph, refusing any other graph.

Notes
-----
*Protocol.* Three sides split by root, so no walk has samples on two sides: ``train``
fits the weights; ``val`` chooses everything else (the epoch kept, early stopping);
``test`` is scored once, at the end, and never read before. A dataset with only
``train`` / ``test`` (older ones) gets its validation side carved out of ``train``
by root (``val_share`` of the training roots, seeded).

*Targets that respect ties.* A sample's *optimal set* is the set of the start's
neighbours that begin some optimal walk (dataset column ``optimal``; older datasets
have only ``target``, and the set is ``{target}``). The default loss ``"set"`` is
``-log sum_{v in OPT} p(v)``: any optimal step is right. ``"label"`` is the paper's
cross-entropy against the single ``target``. Metrics, in the layout of
:func:`mustpass.data.oracle.score_ordering`: ``top1`` = the arg-max over the start's
neighbours is in the optimal set; ``label`` = it is the target (the paper's accuracy);
``top3`` = one of the three best neighbours is optimal; ``top1_by_cardinality`` = top-1
per number of remaining mandatory nodes. (The paper's softmax runs over all ``|V|``
nodes; its choice as a probe is still the best of the start's neighbours.)

*Baselines on the same samples.* ``nearest_mandatory`` and ``towards_end``: the
oracle's hand-made rules (:func:`mustpass.data.oracle.rule_nearest_mandatory`, first
step towards the remaining mandatory node nearest the start;
:func:`~mustpass.data.oracle.rule_towards_end`, the paper's Dijkstra probe);
``local_search``: the walk heuristic inside the ``mpnn`` features
(:func:`local_search_ranking`), the rule the ``mpnn`` network starts from;
``most_frequent_neighbour``: the neighbour of ``s`` that is most often the
target of training samples starting at ``s`` (over the whole training set when none
starts there; ties and an unseen neighbourhood fall to the first neighbour in graph
order). A network below the last has learnt nothing about ``(d, M)``.
"""

from __future__ import annotations

import copy
import csv
import hashlib
import json
import math
import os
import time
from collections import Counter
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Callable, Hashable, Sequence

import networkx as nx
import numpy as np
import torch

from mustpass._json import read_json
from mustpass.data.generate import _version
from mustpass.graph import CompiledGraph, compile_graph
from mustpass.learn.features import gcn_operator
from mustpass.learn.model import (
    ARCHS,
    GraphInputs,
    ModelConfig,
    ModelError,
    MPNNConfig,
    ProbeModel,
    batch_logits,
    build_net,
    model_config_from_dict,
)

__all__ = ["TrainConfig", "Samples", "FitResult", "LOSSES", "ARCH_DEFAULTS", "train", "fit", "save_model",
           "read_samples", "evaluate_samples", "fresh_metrics", "set_loss", "oracle_samples", "model_ranking",
           "local_search_ranking",
           "load_model",
           "read_model_dir", "load_net", "baseline_predictions", "smooth", "resolve_device", "MODEL_FORMAT", "WEIGHTS_FILE", "CONFIG_FILE"]

MODEL_FORMAT = "mustpass.learn/probe-gcn"
MODEL_FORMAT_VERSION = 2  # 2: "model.arch" (absent in 1: paper), metrics per side
WEIGHTS_FILE = "model.safetensors"
CONFIG_FILE = "config.json"
CURVES_FILE = "curves.csv"
CURVE_COLUMNS = ("step", "epoch", "train_loss", "train_accuracy", "val_loss", "val_accuracy", "val_top3",
                 "val_roots_accuracy")
#: Loss names (``--loss``).
LOSSES = ("set", "label")
#: Per architecture: (learning rate, batch size) when the caller gives none. The
#: paper's are its §5.5; the mpnn's were chosen on validation.
ARCH_DEFAULTS = {"paper": (1e-4, 32), "mpnn": (1e-3, 128)}
#: Curve rows per epoch, at most (train loss/accuracy averaged over the steps between rows).
CURVE_ROWS_PER_EPOCH = 50
#: Training metrics are measured on at most this many training samples (seeded).
TRAIN_METRIC_SAMPLES = 20_000


@dataclass
class TrainConfig:
    """Training hyper-parameters (paper §5.5: Adam, lr 1e-4, batches of 32, early stopping).

    ``patience`` counts epochs without a better validation top-1 (ties: lower
    validation loss); ``eval_every`` is the number of steps between two evaluations
    of the validation side logged in the curves (``None``: at the end of each epoch
    only, which is always evaluated); ``max_steps`` caps the optimiser steps
    (``None``: no cap); ``loss`` is ``"set"`` or ``"label"`` (module Notes);
    ``lr_decay`` multiplies the learning rate after every epoch; ``val_share`` is
    the share of training roots moved to validation when the dataset has no
    ``val`` side; ``time_limit`` (seconds of fitting, ``None``: none) stops training
    after the step that passes it, as ``max_steps`` does (validation is scored there,
    and the best validated weights are kept).
    """

    epochs: int = 200
    lr: float = 1e-4
    batch_size: int = 32
    patience: int = 10
    seed: int = 0
    eval_every: int | None = None
    max_steps: int | None = None
    loss: str = "set"
    lr_decay: float = 1.0
    val_share: float = 0.15
    time_limit: float | None = None

    def check(self) -> None:
        """Raise :class:`ModelError` for values out of range."""
        if self.epochs < 1 or self.batch_size < 1 or self.patience < 1 or not self.lr > 0:
            raise ModelError(f"epochs, batch_size, patience must be >= 1 and lr > 0: {self}")
        if self.eval_every is not None and self.eval_every < 1:
            raise ModelError(f"eval_every must be >= 1 or None, got {self.eval_every}")
        if self.max_steps is not None and self.max_steps < 1:
            raise ModelError(f"max_steps must be >= 1 or None, got {self.max_steps}")
        if self.loss not in LOSSES:
            raise ModelError(f"loss must be one of {', '.join(LOSSES)}, got {self.loss!r}")
        if not 0 < self.lr_decay <= 1:
            raise ModelError(f"lr_decay must be in (0, 1], got {self.lr_decay}")
        if not 0 < self.val_share < 1:
            raise ModelError(f"val_share must be in (0, 1), got {self.val_share}")
        if self.time_limit is not None and not self.time_limit > 0:
            raise ModelError(f"time_limit must be > 0 seconds or None, got {self.time_limit}")


# --------------------------------------------------------------------------------------
# data
# --------------------------------------------------------------------------------------


@dataclass
class Samples:
    """One side of a dataset as arrays, nodes by index of the training graph.

    ``mandatory`` marks the remaining mandatory nodes other than the start and the
    end; ``optimal`` the optimal next nodes (at least the target); ``root`` the root
    instance id of each sample.
    """

    start: np.ndarray
    end: np.ndarray
    mandatory: np.ndarray
    optimal: np.ndarray
    target: np.ndarray
    root: np.ndarray

    def __len__(self) -> int:
        return len(self.start)

    @property
    def cardinality(self) -> np.ndarray:
        """``(N,)`` number of remaining mandatory nodes."""
        return self.mandatory.sum(1)

    def take(self, idx: np.ndarray) -> Samples:
        """The samples at positions ``idx``."""
        return Samples(*(getattr(self, f)[idx] for f in ("start", "end", "mandatory", "optimal", "target", "root")))

    def tensors(self, device: torch.device) -> dict[str, torch.Tensor]:
        return {f: torch.as_tensor(getattr(self, f), device=device)
                for f in ("start", "end", "mandatory", "optimal", "target")}


def _node_indices(column: Any, index: dict[Hashable, int], what: str) -> np.ndarray:
    import pyarrow as pa
    import pyarrow.compute as pc

    values = pa.array(list(index), pa.string())
    col = column.combine_chunks() if hasattr(column, "combine_chunks") else column
    pos = pc.index_in(col.cast(pa.string()), value_set=values)
    if pos.null_count:
        bad = col.filter(pc.is_null(pos))[0].as_py()
        raise ModelError(f"dataset column {what!r} names node {bad!r}, which the graph does not have")
    out = np.empty(len(pos), dtype=np.int64)
    order = np.asarray(pos.to_numpy(zero_copy_only=False), dtype=np.int64)
    node_rows = np.array([index[v] for v in index], dtype=np.int64)
    out[:] = node_rows[order]
    return out


def _mask(lists: Any, index: dict[Hashable, int], n: int, what: str) -> np.ndarray:
    import pyarrow as pa

    col = lists.combine_chunks() if isinstance(lists, pa.ChunkedArray) else lists
    flat = _node_indices(col.flatten(), index, what)
    lens = np.asarray(col.value_lengths().fill_null(0).to_numpy(zero_copy_only=False), dtype=np.int64)
    rows = np.repeat(np.arange(len(col)), lens)
    m = np.zeros((len(col), n), dtype=bool)
    m[rows, flat] = True
    return m


def read_samples(dataset_path: str | os.PathLike[str], index: dict[Hashable, int], *, val_share: float = 0.15,
                 seed: int = 0) -> tuple[dict[str, Samples], dict[str, Any]]:
    """``({"train", "val", "test"}: Samples, info)`` of a dataset, by the ``split`` column.

    ``index`` maps the dataset's (string) node ids to rows. A dataset without ``val``
    samples gets ``val_share`` of its training roots (seeded) as validation; one
    without an ``optimal`` column gets ``{target}`` as every optimal set. ``info``
    says which of these happened. Raises :class:`ModelError` for a node the graph
    does not have.
    """
    import pyarrow.compute as pc

    from mustpass.data import read_card, read_dataset

    table = read_dataset(dataset_path)  # format-1 files come with optimal = [target]
    n = len(index)
    start = _node_indices(table["start"], index, "start")
    end = _node_indices(table["end"], index, "end")
    target = _node_indices(table["target"], index, "target")
    mand = _mask(table["mandatory"], index, n, "mandatory")
    rows = np.arange(len(start))
    mand[rows, start] = False
    mand[rows, end] = False
    opt = _mask(table["optimal"], index, n, "optimal")
    opt[rows, target] = True
    has_opt = "optimal" in (read_card(dataset_path).get("columns") or [])
    root = np.asarray(table["root_id"].to_numpy(zero_copy_only=False)).astype(str)
    split = np.asarray(pc.cast(table["split"], "string").to_numpy(zero_copy_only=False)).astype(str)
    allv = Samples(start, end, mand, opt, target, root)
    info: dict[str, Any] = {"optimal_sets": "dataset column 'optimal'" if has_opt
                            else "{target} (the dataset has no 'optimal' column)"}
    sides = {s: allv.take(np.nonzero(split == s)[0]) for s in ("train", "val", "test")}
    if len(sides["val"]) == 0 and len(sides["train"]):
        tr = sides["train"]
        roots = np.unique(tr.root)
        rng = np.random.default_rng(seed)
        chosen = set(rng.choice(roots, size=max(1, int(round(val_share * len(roots)))), replace=False).tolist())
        is_val = np.array([r in chosen for r in tr.root], dtype=bool)
        sides["val"], sides["train"] = tr.take(np.nonzero(is_val)[0]), tr.take(np.nonzero(~is_val)[0])
        info["validation"] = f"carved out of train: {len(chosen)} of {len(roots)} roots (val_share {val_share}, seed {seed})"
    else:
        info["validation"] = "the dataset's 'val' side"
    return sides, info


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
# losses, rules, metrics
# --------------------------------------------------------------------------------------


def set_loss(logits: torch.Tensor, optimal: torch.Tensor) -> torch.Tensor:
    """Mean over the batch of ``-log sum_{v in OPT} softmax(logits)_v``.

    ``logits``: ``(B, n)`` (``-inf`` for nodes that cannot be chosen); ``optimal``:
    ``(B, n)`` bool, at least one finite entry per row. With one optimal node per row
    it is the cross-entropy.

    >>> z = torch.log(torch.tensor([[0.5, 0.3, 0.2]]))
    >>> round(float(set_loss(z, torch.tensor([[False, True, True]]))), 4)  # -log(0.3 + 0.2)
    0.6931
    """
    neg = torch.full((), -torch.inf, dtype=logits.dtype, device=logits.device)
    return (torch.logsumexp(logits, 1) - torch.logsumexp(torch.where(optimal, logits, neg), 1)).mean()


def _loss(kind: str, logits: torch.Tensor, optimal: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    if kind == "set":
        return set_loss(logits, optimal)
    return torch.nn.functional.cross_entropy(logits, target)


def _batches(n: int, size: int) -> list[slice]:
    return [slice(i, min(n, i + size)) for i in range(0, n, size)]


@torch.no_grad()
def _logits_of(score: Callable[..., torch.Tensor], s: Samples, device: torch.device, chunk: int = 4096) -> torch.Tensor:
    t = s.tensors(device)
    out = [score(t["start"][b], t["end"][b], t["mandatory"][b]) for b in _batches(len(s), chunk)]
    return torch.cat(out) if out else torch.zeros(0, s.mandatory.shape[1], device=device)


def _scores(logits: torch.Tensor, s: Samples, inputs: GraphInputs) -> dict[str, np.ndarray]:
    """Per sample: top-1 in the optimal set, label hit, top-3 hit (neighbours only)."""
    start = torch.as_tensor(s.start, device=logits.device)
    z = torch.where(inputs.adjacency[start], logits, torch.full((), -torch.inf, device=logits.device))
    k = min(3, z.shape[1])
    top = z.topk(k, dim=1)
    opt = torch.as_tensor(s.optimal, device=logits.device)
    hit = torch.gather(opt, 1, top.indices) & torch.isfinite(top.values)
    pick = top.indices[:, 0]
    return {"top1": hit[:, 0].cpu().numpy(), "top3": hit.any(1).cpu().numpy(),
            "label": (pick == torch.as_tensor(s.target, device=logits.device)).cpu().numpy()}


def _summary(hits: dict[str, np.ndarray], card: np.ndarray) -> dict[str, Any]:
    """The layout of :func:`mustpass.data.oracle.score_ordering`: count, top1, top3,
    label, top1_by_cardinality."""
    out: dict[str, Any] = {"count": int(len(card))}
    out.update({k: float(v.mean()) if len(v) else math.nan for k, v in hits.items()})
    out["top1_by_cardinality"] = {str(k): {"count": int((card == k).sum()), "top1": float(hits["top1"][card == k].mean())}
                                  for k in sorted(set(card.tolist()))}
    return out


def _prediction_summary(pred: np.ndarray, s: Samples) -> dict[str, Any]:
    """Metrics of one prediction per sample (no ranking, so no top-3)."""
    return _summary({"top1": s.optimal[np.arange(len(s)), pred], "label": pred == s.target}, s.cardinality)


def evaluate_samples(score: Callable[..., torch.Tensor], s: Samples, inputs: GraphInputs,
                     loss: str | None = "set") -> dict[str, Any]:
    """Metrics of a network on one side, in the layout of
    :func:`mustpass.data.oracle.score_ordering` (``count, top1, top3, label,
    top1_by_cardinality``) plus ``loss`` when ``loss`` names one (module Notes).

    ``score(start, end, mandatory)`` returns ``(B, n)`` logits (a network through
    :func:`~mustpass.learn.model.batch_logits`).
    """
    logits = _logits_of(score, s, inputs.device)
    out = _summary(_scores(logits, s, inputs), s.cardinality)
    if loss is not None and len(s):
        t = s.tensors(inputs.device)
        out["loss"] = float(_loss(loss, logits, t["optimal"], t["target"]))
    return out


def oracle_samples(s: Samples, node_ids: Sequence[str]) -> list[Any]:
    """``s`` as :class:`mustpass.data.oracle.OracleSample` objects (for the oracle's
    rules and :func:`~mustpass.data.oracle.score_ordering`)."""
    from mustpass.data.oracle import OracleSample

    ids = np.asarray(node_ids, dtype=object)
    return [OracleSample(ids[a], ids[b], tuple(ids[np.flatnonzero(m)]), ids[t], tuple(ids[np.flatnonzero(o)]))
            for a, b, m, t, o in zip(s.start, s.end, s.mandatory, s.target, s.optimal)]


def _ranking(G: nx.Graph | CompiledGraph, instances: Sequence[Any], batch: int,
             scores: Callable[[list[Any]], np.ndarray]) -> Callable[[Any], list[str]]:
    """A RankFn from ``scores(instances) -> (B, n)`` (higher first; ties: graph order)."""
    from mustpass.problem import make_instance

    cg = compile_graph(G)
    nbrs = _neighbours(cg)
    cache: dict[tuple[str, str, frozenset[str]], np.ndarray] = {}

    def key(x: Any) -> tuple[str, str, frozenset[str]]:
        return str(x.start), str(x.end), frozenset(str(m) for m in x.mandatory)

    def run(xs: Sequence[Any]) -> None:
        insts = [make_instance(cg, x.start, x.end, list(x.mandatory)) for x in xs]
        for x, p in zip(xs, scores(insts)):
            cache[key(x)] = p

    for i in range(0, len(instances), batch):
        run(instances[i:i + batch])

    def rank(x: Any) -> list[str]:
        if key(x) not in cache:
            run([x])
        p = cache[key(x)]
        nb = nbrs[cg.index[x.start]]
        return [str(cg.nodes[v]) for v in sorted(nb, key=lambda v: -p[v])]

    return rank


def model_ranking(model: ProbeModel, G: nx.Graph | CompiledGraph, instances: Sequence[Any] = (),
                  batch: int = 1024) -> Callable[[Any], list[str]]:
    """A :data:`mustpass.data.oracle.RankFn` of a model: the start's neighbours by
    decreasing probability (ties: graph order).

    ``instances`` (objects with ``start``, ``end``, ``mandatory`` node ids, such as
    :class:`~mustpass.data.oracle.OracleSample`) are scored up front in batches; others
    one at a time when asked.

    >>> from mustpass.data.oracle import fresh_instances, score_ordering  # doctest: +SKIP
    >>> insts = fresh_instances(G, 2000, "longest", (1, 10), seed=1, exclude=dataset_keys(data))  # doctest: +SKIP
    >>> score_ordering(model_ranking(model, G, insts), insts)["top1"]  # doctest: +SKIP
    """
    return _ranking(G, instances, batch, model.probabilities_batch)


def local_search_ranking(G: nx.Graph | CompiledGraph, instances: Sequence[Any] = (),
                         batch: int = 1024, walk: str | None = None) -> Callable[[Any], list[str]]:
    """The walk heuristic inside the ``mpnn`` features as a hand-made rule (a RankFn):
    the start's neighbours ``v`` by ``w(s, v)`` plus the cost of the local-search walk
    from ``v`` (:func:`mustpass.learn.features.local_search_tours`; ``walk``: its
    start heuristics, default :data:`~mustpass.learn.features.DEFAULT_WALK`), cheapest
    first.

    The untrained ``mpnn`` network starts as this rule (its score's prior term), so it
    is the baseline the learning has to beat.
    """
    from mustpass.learn.features import DEFAULT_WALK, REGRET_COLUMN, instance_tensors, node_features

    gi = GraphInputs.of(G)
    walk = DEFAULT_WALK if walk is None else walk

    def scores(insts: list[Any]) -> np.ndarray:
        s, e, m = (torch.from_numpy(a) for a in instance_tensors(insts))
        with torch.no_grad():
            x = node_features(gi.dist, s, e, m, gi.adjacency[s], tour=True, arc_weight=gi.weight[s], walk=walk)
        return (-x[..., REGRET_COLUMN]).numpy()

    return _ranking(G, instances, batch, scores)


# --------------------------------------------------------------------------------------
# fitting
# --------------------------------------------------------------------------------------


@dataclass
class FitResult:
    """What :func:`fit` returns: the chosen weights and how they were chosen."""

    state: dict[str, torch.Tensor]
    best_epoch: int
    best_val: dict[str, float]
    epochs_run: int
    steps: int
    stopped_early: bool
    seconds: float
    curves: list[dict[str, Any]] = field(default_factory=list)


def resolve_device(device: str | torch.device | None) -> torch.device:
    """``"auto"``: CUDA when available, else CPU; ``None``: CPU."""
    if device is None:
        return torch.device("cpu")
    if str(device) == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    dev = torch.device(device)
    if dev.type == "cuda" and not torch.cuda.is_available():
        raise ModelError("device 'cuda' asked for, but PyTorch sees no CUDA device")
    return dev


def fit(net: torch.nn.Module, inputs: GraphInputs, train: Samples, val: Samples, tc: TrainConfig, *,
        log_dir: str | os.PathLike[str] | None = None, progress: bool = True) -> FitResult:
    """Optimise ``net`` on ``train``; choose the epoch on ``val`` only.

    The validation side is scored before the first step and after each epoch; the
    weights with the best validation top-1 (ties: lower validation loss) are kept,
    the untrained network included (epoch 0: an untrained ``mpnn`` is the
    local-search rule, so training never ships a network below it), and training
    stops after ``tc.patience`` epochs without a better one. No other side is read.
    ``log_dir``: TensorBoard events. ``net`` ends with the chosen weights loaded.
    """
    from tqdm.auto import tqdm

    tc.check()
    if len(train) == 0 or len(val) == 0:
        raise ModelError(f"needs train and validation samples (has {len(train)} and {len(val)})")
    dev = inputs.device
    torch.manual_seed(tc.seed)
    gen = torch.Generator().manual_seed(tc.seed)
    opt = torch.optim.Adam(net.parameters(), lr=tc.lr)
    sched = torch.optim.lr_scheduler.ExponentialLR(opt, gamma=tc.lr_decay)
    tr = train.tensors(dev)
    batch_norm = any(isinstance(m, torch.nn.modules.batchnorm._BatchNorm) for m in net.modules())

    def score(start: torch.Tensor, end: torch.Tensor, mand: torch.Tensor) -> torch.Tensor:
        return batch_logits(net, inputs, start, end, mand)

    def validate() -> dict[str, Any]:
        was = net.training
        net.eval()
        m = evaluate_samples(score, val, inputs, tc.loss)
        net.train(was)
        return m

    writer = None
    if log_dir is not None:
        from torch.utils.tensorboard import SummaryWriter

        writer = SummaryWriter(log_dir=str(log_dir))
    rows: list[dict[str, Any]] = []
    best_key: tuple[float, float] = (-math.inf, -math.inf)
    best = FitResult(copy.deepcopy(net.state_dict()), 0, {}, 0, 0, False, 0.0, rows)
    bad = step = epoch = 0
    # a curve row per log_every steps (means over them): about CURVE_ROWS_PER_EPOCH rows an epoch
    log_every = max(1, math.ceil(math.ceil(len(train) / tc.batch_size) / CURVE_ROWS_PER_EPOCH))
    pending: list[tuple[float, float]] = []
    t0 = time.perf_counter()
    m = validate()  # epoch 0: the untrained network
    rows.append({"step": 0, "epoch": 0, "val_loss": m["loss"], "val_accuracy": m["top1"], "val_top3": m["top3"]})
    best_key = (m["top1"], -m["loss"])
    best.best_val = {"top1": m["top1"], "loss": m["loss"], "top3": m["top3"]}
    bar = tqdm(range(1, tc.epochs + 1), desc="train", unit="epoch", disable=not progress, leave=False)
    try:
        for epoch in bar:
            net.train()
            perm = torch.randperm(len(train), generator=gen).to(dev)
            batches = _batches(len(train), tc.batch_size)
            capped = False
            for b, sl in enumerate(batches):
                idx = perm[sl]
                if batch_norm and len(idx) < 2:  # batch norm needs two samples to train
                    continue
                logits = batch_logits(net, inputs, tr["start"][idx], tr["end"][idx], tr["mandatory"][idx])
                loss = _loss(tc.loss, logits, tr["optimal"][idx], tr["target"][idx])
                opt.zero_grad()
                loss.backward()
                opt.step()
                step += 1
                with torch.no_grad():
                    pick = logits.argmax(1, keepdim=True)
                    acc = float(torch.gather(tr["optimal"][idx], 1, pick).float().mean())
                pending.append((loss.item(), acc))
                capped = ((tc.max_steps is not None and step >= tc.max_steps)
                          or (tc.time_limit is not None and time.perf_counter() - t0 >= tc.time_limit))
                evaluate = b == len(batches) - 1 or capped or (tc.eval_every is not None and step % tc.eval_every == 0)
                if not evaluate and step % log_every:
                    continue
                row: dict[str, Any] = {"step": step, "epoch": epoch, "train_loss": float(np.mean([x[0] for x in pending])),
                                       "train_accuracy": float(np.mean([x[1] for x in pending]))}
                pending.clear()
                if evaluate:
                    m = validate()
                    row.update(val_loss=m["loss"], val_accuracy=m["top1"], val_top3=m["top3"])
                rows.append(row)
                if writer is not None:
                    for key, v in row.items():
                        if key not in ("step", "epoch"):
                            writer.add_scalar(key.replace("_", "/", 1), v, step)
                if capped:
                    break
            sched.step()
            last = next((r for r in reversed(rows) if "val_loss" in r and r["epoch"] == epoch), None)
            if last is None:  # an epoch with no step (a batch of one under batch norm)
                m = validate()
                last = {"val_loss": m["loss"], "val_accuracy": m["top1"], "val_top3": m["top3"]}
            bar.set_postfix(loss=f"{rows[-1]['train_loss']:.3f}" if rows else "-",
                            val_loss=f"{last['val_loss']:.3f}", val_acc=f"{last['val_accuracy']:.4f}")
            key = (last["val_accuracy"], -last["val_loss"])
            if key > best_key:
                best_key, bad = key, 0
                best.state, best.best_epoch = copy.deepcopy(net.state_dict()), epoch
                best.best_val = {"top1": last["val_accuracy"], "loss": last["val_loss"], "top3": last["val_top3"]}
            else:
                bad += 1
                if bad >= tc.patience:
                    best.stopped_early = True
                    break
            if capped:
                break
    finally:
        bar.close()
        if writer is not None:
            writer.flush()
            writer.close()
    net.load_state_dict(best.state)
    best.epochs_run, best.steps, best.seconds = epoch, step, time.perf_counter() - t0
    return best


# --------------------------------------------------------------------------------------
# train = read + fit + evaluate + save
# --------------------------------------------------------------------------------------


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


def _side_metrics(net: torch.nn.Module, inputs: GraphInputs, sides: dict[str, Samples], cg: CompiledGraph,
                  node_ids: Sequence[str], loss: str) -> dict[str, Any]:
    """Network, rules and baseline on val and test (test: here, once)."""
    from mustpass.data.oracle import Oracle, rule_nearest_mandatory, rule_towards_end, score_ordering

    net.eval()

    def score(start: torch.Tensor, end: torch.Tensor, mand: torch.Tensor) -> torch.Tensor:
        return batch_logits(net, inputs, start, end, mand)

    tr = sides["train"]
    nbrs = _neighbours(cg)
    few = tr.take(np.random.default_rng(0).permutation(len(tr))[:TRAIN_METRIC_SAMPLES])
    out: dict[str, Any] = {"train": {k: v for k, v in evaluate_samples(score, few, inputs, loss).items()
                                     if k != "top1_by_cardinality"}}
    oracle = Oracle(cg)
    rules: dict[str, Any] = {"nearest_mandatory": {}, "towards_end": {}, "local_search": {},
                             "most_frequent_neighbour": {}}
    for side in ("val", "test"):
        s = sides[side]
        out[side] = evaluate_samples(score, s, inputs, loss)
        xs = oracle_samples(s, node_ids)
        rules["nearest_mandatory"][side] = score_ordering(rule_nearest_mandatory(oracle), xs)
        rules["towards_end"][side] = score_ordering(rule_towards_end(oracle), xs)
        rules["local_search"][side] = score_ordering(local_search_ranking(cg, xs), xs)
        pred = baseline_predictions(tr.start, tr.target, s.start, nbrs)
        rules["most_frequent_neighbour"][side] = _prediction_summary(pred, s)
    out["rules"] = rules
    return out


def fresh_metrics(model: ProbeModel, G: nx.Graph, dataset_path: str | os.PathLike[str]) -> dict[str, Any]:
    """The model and the rules on the dataset's held-out fresh instances, per holdout.

    ``{pairs: {"model": ..., "nearest_mandatory": ..., "towards_end": ...,
    "local_search": ...}}`` in the
    layout of :func:`mustpass.data.oracle.score_ordering`, for each holdout of the
    card (:func:`mustpass.data.fresh_test_set`: drawn independently of the dataset,
    none of them one of its samples); ``{}`` for a dataset without holdouts.
    """
    from mustpass.data import fresh_test_set, read_card
    from mustpass.data.oracle import Oracle, rule_nearest_mandatory, rule_towards_end, score_ordering

    out: dict[str, Any] = {}
    oracle = Oracle(G)
    for spec in read_card(dataset_path).get("holdout", []):
        pairs = spec.get("pairs")
        xs = fresh_test_set(dataset_path, pairs, graph=oracle)
        out[pairs] = {"instances": {k: spec.get(k) for k in ("n", "k_range", "seed")},
                      "model": score_ordering(model_ranking(model, G, xs), xs),
                      "nearest_mandatory": score_ordering(rule_nearest_mandatory(oracle), xs),
                      "towards_end": score_ordering(rule_towards_end(oracle), xs),
                      "local_search": score_ordering(local_search_ranking(G, xs), xs)}
    return out


def save_model(out_dir: str | os.PathLike[str], net: torch.nn.Module, config: dict[str, Any],
               curves: Sequence[dict[str, Any]] = ()) -> None:
    """Write a model directory: ``model.safetensors``, ``config.json``, ``curves.csv``,
    ``loss.png`` and ``accuracy.png`` (the last three when ``curves`` is not empty)."""
    from safetensors.torch import save_file

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    state = {k: v.detach().cpu().contiguous() for k, v in net.state_dict().items()}
    save_file(state, str(out / WEIGHTS_FILE))
    (out / CONFIG_FILE).write_text(json.dumps(config, indent=1) + "\n", encoding="utf-8")
    if curves:
        _write_curves(out / CURVES_FILE, curves)
        plot_curves(curves, out)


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
        ``"mpnn"`` (default) or ``"paper"`` (:mod:`mustpass.learn.model`); ignored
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
    from mustpass.scenarios import graph_hash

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
    metrics = _side_metrics(net, inputs, sides, cg, node_ids, tc.loss)
    cfile = card_path(dataset_path)
    loss_text = {"set": "-log sum of softmax over the optimal next nodes (tie-aware)",
                 "label": "cross-entropy of softmax(logits) against the target (the paper's log loss)"}[tc.loss]
    config: dict[str, Any] = {
        "format": MODEL_FORMAT,
        "format_version": MODEL_FORMAT_VERSION,
        "mustpass_version": _version(),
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


def _write_curves(path: Path, rows: Sequence[dict[str, Any]]) -> None:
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


def plot_curves(rows: Sequence[dict[str, Any]], out_dir: Path, smoothing: float = 0.8) -> None:
    """``loss.png`` and ``accuracy.png``: train and validation curves per step, smoothed."""
    from matplotlib.figure import Figure

    for metric, ylabel, name in (("loss", "average loss", "loss.png"), ("accuracy", "top-1 in the optimal set", "accuracy.png")):
        fig = Figure(figsize=(6, 4))
        ax = fig.add_subplot()
        for side, color in (("train", "tab:blue"), ("val", "tab:orange"), ("val_roots", "tab:green")):
            pts = [(r["step"], r[f"{side}_{metric}"]) for r in rows if f"{side}_{metric}" in r]
            if pts:
                ax.plot([p[0] for p in pts], smooth([p[1] for p in pts], smoothing), color=color,
                        label=side.replace("_", " "))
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


def read_model_dir(model_dir: str | os.PathLike[str]) -> tuple[dict[str, Any], Path]:
    """``(config, weights file)`` of a model directory; :class:`ModelError` when it is not one."""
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
    return config, wfile


def load_net(config: ModelConfig | MPNNConfig, n_nodes: int, wfile: Path,
             device: str | torch.device | None = None) -> torch.nn.Module:
    """A network of ``config`` with the weights of ``wfile`` (strictly matched), on ``device``."""
    from safetensors import SafetensorError
    from safetensors.torch import load_file

    try:
        state = load_file(str(wfile))
    except (SafetensorError, OSError, ValueError) as exc:
        raise ModelError(f"{wfile}: unreadable weights ({exc})") from None
    net = build_net(config, n_nodes)
    try:
        net.load_state_dict(state, strict=True)
    except RuntimeError as exc:
        raise ModelError(f"{wfile}: weights do not match config.json ({str(exc).splitlines()[0]})") from None
    if device is not None:
        net.to(resolve_device(device))
    return net


def load_model(model_dir: str | os.PathLike[str], graph: nx.Graph | CompiledGraph,
               device: str | torch.device | None = None) -> ProbeModel:
    """The :class:`ProbeModel` of a model directory written by :func:`train`, for ``graph``.

    Reads both architectures, and model directories of format 1 (before ``arch``
    was recorded: ``paper``). ``model_dir="general"`` is the general model shipped
    with the package (:mod:`mustpass.learn.general`; write ``./general`` for a
    directory of that name): it, and any model directory whose config says
    ``"scope": "any graph"``, serves every graph. The model comes back ready to answer
    (:meth:`ProbeModel.warm_up`: its inference kernels loaded).

    Raises
    ------
    ModelError
        ``model_dir`` is not a model directory (missing or malformed ``config.json``
        or ``model.safetensors``), or ``graph`` is not the graph a per-graph model was
        trained on (its :func:`mustpass.scenarios.graph_hash` differs).
    """
    from mustpass.learn.general import SCOPE, general_model, model_path
    from mustpass.scenarios import graph_hash

    d = model_path(model_dir)
    config, wfile = read_model_dir(d)
    if config.get("scope") == SCOPE:
        model = general_model(config, wfile, device)
        model.warm_up()
        return model
    cfile = d / CONFIG_FILE
    try:
        g = config["graph"]
        want, gid, node_ids, n = str(g["hash"]), str(g.get("id", "")), tuple(str(v) for v in g["nodes"]), int(config["n_nodes"])
        mc = model_config_from_dict(config["model"])
    except (KeyError, TypeError, ValueError) as exc:
        raise ModelError(f"{cfile}: malformed config ({type(exc).__name__}: {exc})") from None
    nxg = graph.source if isinstance(graph, CompiledGraph) else graph
    if nxg is None:
        raise ModelError("load_model needs the networkx graph (a CompiledGraph without its source cannot be hashed)")
    got = graph_hash(nxg)
    if got != want:
        raise ModelError(f"{d}: the model was trained on graph {gid!r} (hash {want[:12]}…); "
                         f"the given graph's hash is {got[:12]}…; train a model for this graph")
    model = ProbeModel(load_net(mc, n, wfile, device), node_ids, want, gid, mc, config)
    model.warm_up()
    return model
