"""The probe networks and their inference wrapper, under their first import path.

The names live in :mod:`mustpass.learn.config` (hyper-parameters),
:mod:`mustpass.learn.nets` (the networks), :mod:`mustpass.learn.inputs` (batches of
instances on a graph, the compiled inference path) and :mod:`mustpass.learn.probe`
(a network bound to its graph); this module re-exports them, so
``from mustpass.learn.model import ProbeMPNN`` keeps working.
"""

from __future__ import annotations

from mustpass.errors import ModelError
from mustpass.learn.config import ARCHS, ModelConfig, MPNNConfig, model_config_from_dict
from mustpass.learn.inputs import GraphInputs, batch_logits, paper_inputs
from mustpass.learn.nets import PRIOR_INIT, GraphConv, ProbeGCN, ProbeMPNN, TerminalAttention, build_net
from mustpass.learn.probe import ProbeModel

__all__ = ["ModelError", "ModelConfig", "MPNNConfig", "ARCHS", "GraphConv", "ProbeGCN", "TerminalAttention",
           "ProbeMPNN", "GraphInputs", "paper_inputs", "batch_logits", "build_net", "model_config_from_dict",
           "ProbeModel", "PRIOR_INIT"]
