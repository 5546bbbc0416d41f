"""How well a network ranks the start's neighbours: losses, hit rates, the hand-made rules beside it.

:func:`set_loss` and :func:`batch_loss` are the training losses; :func:`evaluate_samples`
scores a network on one side of a per-graph dataset, :func:`side_metrics` on its
validation and test sides with the rules and the baseline beside it,
:func:`fresh_metrics` on the dataset's held-out fresh instances;
:func:`evaluate_general` and :func:`evaluate_general_sides` score a network over the
samples of many graphs, :func:`root_rule_metrics` the rules on their roots.
:func:`model_ranking` and :func:`local_search_ranking` turn a model or the walk
heuristic into a ranking for :func:`mustpass.data.oracle.score_ordering`.

Notes
-----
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

import math
import os
from collections import Counter
from typing import TYPE_CHECKING, Any, Callable, Sequence

import networkx as nx
import numpy as np
import torch

from mustpass.graph import CompiledGraph, compile_graph
from mustpass.learn.inputs import GraphInputs, batch_logits
from mustpass.learn.samples import GraphSamples, Samples

if TYPE_CHECKING:
    from mustpass.learn.probe import ProbeModel

__all__ = ["LOSSES", "TRAIN_METRIC_SAMPLES", "set_loss", "batch_loss", "batch_slices", "baseline_predictions",
           "evaluate_samples", "side_metrics", "fresh_metrics", "oracle_samples", "model_ranking",
           "local_search_ranking", "evaluate_general", "evaluate_general_sides", "root_rule_metrics"]

#: Loss names (``--loss``).
LOSSES = ("set", "label")
#: Training metrics are measured on at most this many training samples (seeded).
TRAIN_METRIC_SAMPLES = 20_000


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


def batch_loss(kind: str, logits: torch.Tensor, optimal: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """The loss ``kind`` (:data:`LOSSES`): :func:`set_loss` against the optimal sets, or
    ``"label"``, the cross-entropy against the targets (module Notes)."""
    if kind == "set":
        return set_loss(logits, optimal)
    return torch.nn.functional.cross_entropy(logits, target)


def batch_slices(n: int, size: int) -> list[slice]:
    """``n`` positions as consecutive slices of at most ``size``."""
    return [slice(i, min(n, i + size)) for i in range(0, n, size)]


@torch.no_grad()
def _logits_of(score: Callable[..., torch.Tensor], s: Samples, device: torch.device, chunk: int = 4096) -> torch.Tensor:
    t = s.tensors(device)
    out = [score(t["start"][b], t["end"][b], t["mandatory"][b]) for b in batch_slices(len(s), chunk)]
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
    :func:`~mustpass.learn.inputs.batch_logits`).
    """
    logits = _logits_of(score, s, inputs.device)
    out = _summary(_scores(logits, s, inputs), s.cardinality)
    if loss is not None and len(s):
        t = s.tensors(inputs.device)
        out["loss"] = float(batch_loss(loss, logits, t["optimal"], t["target"]))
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



def side_metrics(net: torch.nn.Module, inputs: GraphInputs, sides: dict[str, Samples], cg: CompiledGraph,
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


def root_rule_metrics(sets: Sequence[GraphSamples]) -> dict[str, Any]:
    """The hand-made rules on the root samples of ``sets`` (score_ordering layout)."""
    from mustpass.data.oracle import Oracle, rule_nearest_mandatory, rule_towards_end, score_ordering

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
