"""Learned search guidance (paper §4–6): the only part of mustpass that imports torch.

Kept apart, as the solvers expect: what the network sees (:mod:`.features`), the
network (:mod:`.model`), its training (:mod:`.train`), and the policy handed to a
solver (:mod:`.policy`)::

    from mustpass.learn import train, load_model, GCNRootOrdering
    train("runs/maneuver/data.parquet", "models/maneuver")
    model = load_model("models/maneuver", G)
    mustpass.solve(G, s, d, M, solver="paper", ordering=GCNRootOrdering(model))

Needs the ``learn`` extra: ``pip install -e '.[learn]'``.
"""

from __future__ import annotations

from mustpass.learn.features import edge_affinity, edge_index_weight, encode, gcn_operator, instance_features, normalize_adjacency
from mustpass.learn.model import GraphConv, ModelConfig, ModelError, ProbeGCN, ProbeModel
from mustpass.learn.policy import GCNOrdering, GCNRolloutOrdering, GCNRootOrdering
from mustpass.learn.train import TrainConfig, baseline_predictions, load_model, train

__all__ = [
    "ModelError",
    "encode",
    "instance_features",
    "edge_affinity",
    "normalize_adjacency",
    "gcn_operator",
    "edge_index_weight",
    "GraphConv",
    "ModelConfig",
    "ProbeGCN",
    "ProbeModel",
    "GCNRootOrdering",
    "GCNRolloutOrdering",
    "GCNOrdering",
    "TrainConfig",
    "train",
    "load_model",
    "baseline_predictions",
]
