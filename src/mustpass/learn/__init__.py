"""Learned search guidance (paper §4–6): the only part of mustpass that imports torch.

Kept apart, as the solvers expect: what the network sees (:mod:`.features`,
:mod:`.inputs`), the networks (:mod:`.config`, :mod:`.nets`), a network bound to its
graph (:mod:`.probe`), its training (:mod:`.samples`, :mod:`.metrics`,
:mod:`.fitting`, :mod:`.training`), model directories (:mod:`.store`), and the
policy handed to a solver (:mod:`.policy`)::

    from mustpass.learn import train, load_model, GCNRootOrdering
    train("runs/maneuver/data.parquet", "models/maneuver")            # arch="mpnn"
    model = load_model("models/maneuver", G)
    mustpass.solve(G, s, d, M, solver="paper", ordering=GCNRootOrdering(model))
    model = load_model("general", H)      # the shipped general model: any graph H

Each module imports only those listed before it (features, config, nets, inputs,
probe, samples, metrics, curves, fitting, store, training, policy; of the numba
kernels, :mod:`.features_kernel` reads :mod:`.features` and :mod:`.mpnn_kernel` no
module of mustpass.learn, nor torch); :mod:`.model`,
:mod:`.train` and :mod:`.general` re-export names under their first import paths.

Needs the ``learn`` extra: ``pip install -e '.[learn]'``.
"""

from __future__ import annotations

# ``mustpass.learn.train`` is both a module (the first home of the training names) and
# the function ``train``: the module is loaded before the function takes the name, so
# the name stays the function whoever imports the module later.
from mustpass.errors import ModelError
from mustpass.learn import train as _train_module  # noqa: F401
from mustpass.learn.config import ARCHS, ModelConfig, MPNNConfig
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
from mustpass.learn.fitting import TrainConfig, fit
from mustpass.learn.inputs import GraphInputs, batch_logits
from mustpass.learn.metrics import baseline_predictions, evaluate_samples, model_ranking, set_loss
from mustpass.learn.nets import GraphConv, ProbeGCN, ProbeMPNN
from mustpass.learn.policy import GCNOrdering, GCNRolloutOrdering, GCNRootOrdering
from mustpass.learn.probe import GeneralProbeModel, ProbeModel
from mustpass.learn.samples import read_samples
from mustpass.learn.store import GENERAL_DIR, load_general, load_model, save_model
from mustpass.learn.training import train, train_general, training_report

del _train_module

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
    "training_report",
]
