"""Learned search guidance (paper §4–6): the only part of mustpass that imports torch.

Kept apart, as the solvers expect: what the network sees (:mod:`.features`), the
network (:mod:`.model`), its training (:mod:`.train`), and the policy handed to a
solver (:mod:`.policy`)::

    from mustpass.learn import train, load_model, GCNRootOrdering
    train("runs/maneuver/data.parquet", "models/maneuver")            # arch="mpnn"
    model = load_model("models/maneuver", G)
    mustpass.solve(G, s, d, M, solver="paper", ordering=GCNRootOrdering(model))
    model = load_model("general", H)      # the shipped general model: any graph H

Needs the ``learn`` extra: ``pip install -e '.[learn]'``.
"""

from __future__ import annotations

from mustpass.learn.features import (
    ProbeGraph,
    edge_affinity,
    edge_index_weight,
    encode,
    gcn_operator,
    instance_features,
    node_features,
    normalize_adjacency,
    probe_graph,
)
from mustpass.learn.model import (
    ARCHS,
    GraphConv,
    GraphInputs,
    ModelConfig,
    ModelError,
    MPNNConfig,
    ProbeGCN,
    ProbeModel,
    ProbeMPNN,
    batch_logits,
)
from mustpass.learn.policy import GCNOrdering, GCNRolloutOrdering, GCNRootOrdering
from mustpass.learn.train import (
    TrainConfig,
    baseline_predictions,
    evaluate_samples,
    fit,
    load_model,
    model_ranking,
    read_samples,
    save_model,
    set_loss,
    train,
)

__all__ = [
    "ModelError",
    "encode",
    "instance_features",
    "edge_affinity",
    "normalize_adjacency",
    "gcn_operator",
    "edge_index_weight",
    "ProbeGraph",
    "probe_graph",
    "node_features",
    "ARCHS",
    "GraphConv",
    "ModelConfig",
    "MPNNConfig",
    "ProbeGCN",
    "ProbeMPNN",
    "GraphInputs",
    "batch_logits",
    "ProbeModel",
    "GCNRootOrdering",
    "GCNRolloutOrdering",
    "GCNOrdering",
    "TrainConfig",
    "train",
    "fit",
    "save_model",
    "read_samples",
    "evaluate_samples",
    "set_loss",
    "model_ranking",
    "load_model",
    "baseline_predictions",
    "GENERAL_DIR",
    "GeneralProbeModel",
    "train_general",
    "load_general",
]

#: Names of :mod:`mustpass.learn.general`, imported on first use: importing that module
#: here would make ``python -m mustpass.learn.general`` run a second copy of it (and
#: warn about it on every call).
_GENERAL_NAMES = ("GENERAL_DIR", "GeneralProbeModel", "load_general", "train_general")


def __getattr__(name: str) -> object:
    if name in _GENERAL_NAMES:
        from mustpass.learn import general

        return getattr(general, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
