"""A trained network bound to its graph (or to any graph), answering per instance.

:class:`ProbeModel` ties a trained network to its graph (node ids, hash) and answers
per instance: :meth:`ProbeModel.probabilities` of the next node of an optimal walk.
:class:`GeneralProbeModel` is the same for a network that serves any graph (the
general model, :mod:`mustpass.learn.general`). :mod:`mustpass.learn.store` reads them
from a model directory; :mod:`mustpass.learn.policy` hands them to a solver.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np
import torch
from torch import nn

from mustpass.errors import ModelError
from mustpass.graph import CompiledGraph
from mustpass.learn.config import ModelConfig, MPNNConfig
from mustpass.learn.features import instance_tensors
from mustpass.learn.inputs import GraphInputs, batch_logits
from mustpass.learn.nets import ProbeMPNN
from mustpass.problem import Instance

__all__ = ["ProbeModel", "GeneralProbeModel"]


@dataclass(eq=False)
class ProbeModel:
    """A trained network bound to its graph, answering per instance.

    Attributes
    ----------
    net:
        The network (kept in eval mode): :class:`~mustpass.learn.nets.ProbeGCN` or
        :class:`~mustpass.learn.nets.ProbeMPNN`.
    node_ids:
        The training graph's node ids (as strings) in the network's row order.
    graph_hash, graph_id:
        Identity of the training graph (:func:`mustpass.graph.graph_hash`).
    config:
        The model's hyper-parameters.
    meta:
        Everything else from the model's ``config.json`` (training, metrics).
    """

    net: nn.Module
    node_ids: tuple[str, ...]
    graph_hash: str
    graph_id: str = ""
    config: ModelConfig | MPNNConfig = field(default_factory=ModelConfig)
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.net.eval()
        self._rows: weakref.WeakKeyDictionary[CompiledGraph, np.ndarray] = weakref.WeakKeyDictionary()
        self._inputs: weakref.WeakKeyDictionary[CompiledGraph, GraphInputs] = weakref.WeakKeyDictionary()

    @property
    def device(self) -> torch.device:
        """Where the network's weights live."""
        return next(self.net.parameters()).device

    def warm_up(self) -> None:
        """Load now what a first inference would otherwise pay inside a solve's time
        limit: on a CPU, the numba kernels of the ``mpnn`` inference path (from numba's
        on-disk cache; compiled on a machine's first use). :func:`mustpass.learn.load_model`
        calls it."""
        if isinstance(self.net, ProbeMPNN) and self.device.type == "cpu":
            from mustpass.learn import features_kernel, mpnn_kernel  # noqa: F401 - importing loads them

    def rows_for(self, cg: CompiledGraph) -> np.ndarray:
        """``perm`` with ``perm[j]`` = index in ``cg`` of the network's row ``j`` (cached).

        Raises :class:`ModelError` when ``cg`` is not the training graph (node ids, or
        hash when ``cg`` keeps its networkx source).
        """
        perm = self._rows.get(cg)
        if perm is not None:
            return perm
        by_id = {str(v): i for i, v in enumerate(cg.nodes)}
        if len(by_id) != cg.n or set(by_id) != set(self.node_ids):
            raise ModelError(f"the model was trained on graph {self.graph_id!r} ({len(self.node_ids)} nodes); "
                             f"this graph has other node ids ({cg.n} nodes)")
        if cg.source is not None:
            from mustpass.graph import graph_hash

            h = graph_hash(cg.source)
            if h != self.graph_hash:
                raise ModelError(f"the model was trained on graph {self.graph_id!r} (hash {self.graph_hash[:12]}…); "
                                 f"this graph's hash is {h[:12]}… (other edges or weights)")
        perm = np.array([by_id[v] for v in self.node_ids], dtype=np.int64)
        self._rows[cg] = perm
        return perm

    @torch.no_grad()
    def probabilities(self, inst: Instance) -> np.ndarray:
        """``(inst.graph.n,)`` predicted probability that each node (by ``inst``'s graph
        index) is the next one of an optimal walk from the start.

        ``mpnn`` puts all the mass on the start's out-neighbours (0 elsewhere);
        ``paper`` spreads it over every node, as the paper's softmax does. Either
        way the arg-max over the start's neighbours is the model's choice."""
        return self.probabilities_batch([inst])[0]

    @torch.no_grad()
    def probabilities_batch(self, insts: Sequence[Instance]) -> np.ndarray:
        """``(len(insts), n)``: :meth:`probabilities` of instances on one graph, in one
        forward pass."""
        if not insts:
            return np.zeros((0, 0))
        cg = insts[0].graph
        if any(i.graph is not cg for i in insts):
            raise ModelError("probabilities_batch needs instances of one compiled graph")
        perm = self.rows_for(cg)  # refuses another graph
        dev = self.device
        start, end, mand = instance_tensors(insts)
        if isinstance(self.net, ProbeMPNN):  # equivariant: the graph's own order will do
            inputs = self._inputs.get(cg)
            if inputs is None or inputs.device != dev:
                inputs = self._inputs[cg] = GraphInputs.of(cg, dev)
            logits = batch_logits(self.net, inputs, *(torch.from_numpy(a).to(dev) for a in (start, end, mand)))
            return torch.softmax(logits, dim=1).cpu().numpy().astype(np.float64)
        inv = np.empty_like(perm)
        inv[perm] = np.arange(len(perm))
        logits = batch_logits(self.net, None, torch.from_numpy(inv[start]).to(dev), torch.from_numpy(inv[end]).to(dev),
                              torch.from_numpy(mand[:, perm]).to(dev))
        p = torch.softmax(logits, dim=1).cpu().numpy().astype(np.float64)
        out = np.empty_like(p)
        out[:, perm] = p
        return out


class GeneralProbeModel(ProbeModel):
    """A :class:`ProbeModel` that serves any graph.

    Its network is an ``mpnn`` (equivariant: node order does not matter), so the
    graph check of a per-graph model has nothing to check; every method is the
    per-graph model's (:meth:`probabilities`, :meth:`probabilities_batch`).
    """

    def rows_for(self, cg: CompiledGraph) -> np.ndarray:
        """The graph's own order (any graph is accepted)."""
        return np.arange(cg.n, dtype=np.int64)
