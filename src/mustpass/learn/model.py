"""The paper's probe network (§4.4) and its inference wrapper.

``ProbeGCN``: graph convolutions with the Kipf & Welling rule, each followed by batch
normalisation and ReLU, then flatten, dropout and one fully connected layer to one
logit per node. ``softmax`` of the logits is the predicted distribution of the next
node of an optimal walk from the start. :class:`ProbeModel` ties a trained network to
its graph (node ids, hash) and answers per instance.
"""

from __future__ import annotations

import weakref
from dataclasses import asdict, dataclass, field
from typing import Any, Sequence

import numpy as np
import torch
from torch import nn

from mustpass.errors import ModelError
from mustpass.graph import CompiledGraph
from mustpass.learn.features import N_FEATURES, instance_features
from mustpass.problem import Instance

__all__ = ["ModelError", "ModelConfig", "GraphConv", "ProbeGCN", "ProbeModel"]


@dataclass
class ModelConfig:
    """Hyper-parameters of :class:`ProbeGCN` (paper §5.5 where it says).

    Attributes
    ----------
    hidden:
        Output width of each graph convolution (the paper does not give widths;
        three layers of 64).
    dropout:
        Drop probability between the flattened convolutions and the output layer
        (paper: 0.1).
    bn_momentum:
        PyTorch ``BatchNorm1d`` momentum. The paper's TensorFlow decay 0.9 means
        ``running = 0.9 running + 0.1 batch``; PyTorch writes the same update as
        ``running = (1 - momentum) running + momentum batch``, so momentum 0.1.
    weight_scaling:
        How edge costs enter the adjacency (:mod:`mustpass.learn.features`):
        ``"w_min/w"``, the only rule implemented, recorded for the model's config.
    """

    hidden: tuple[int, ...] = (64, 64, 64)
    dropout: float = 0.1
    bn_momentum: float = 0.1
    weight_scaling: str = "w_min/w"

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["hidden"] = list(self.hidden)
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> ModelConfig:
        known = {k: d[k] for k in ("hidden", "dropout", "bn_momentum", "weight_scaling") if k in d}
        if "hidden" in known:
            known["hidden"] = tuple(int(h) for h in known["hidden"])
        return cls(**known)


class GraphConv(nn.Module):
    """Dense graph convolution ``Â X Θ`` with a fixed operator ``Â`` (Kipf & Welling).

    No bias: the batch normalisation that follows every convolution in
    :class:`ProbeGCN` has its own shift.

    Parameters
    ----------
    in_channels, out_channels:
        Feature widths.
    """

    def __init__(self, in_channels: int, out_channels: int) -> None:
        super().__init__()
        self.in_channels = in_channels
        self.out_channels = out_channels
        self.lin = nn.Linear(in_channels, out_channels, bias=False)
        self.reset_parameters()

    def reset_parameters(self) -> None:
        nn.init.xavier_uniform_(self.lin.weight)

    def forward(self, x: torch.Tensor, adjacency: torch.Tensor) -> torch.Tensor:
        """``x``: ``(B, V, in)``; ``adjacency``: ``(V, V)`` normalised; returns ``(B, V, out)``."""
        return torch.matmul(adjacency, self.lin(x))


class ProbeGCN(nn.Module):
    """Graph convolutions -> flatten -> dropout -> linear: one logit per node (paper §4.4).

    Parameters
    ----------
    n_nodes:
        ``|V|``.
    adjacency:
        The ``(|V|, |V|)`` normalised operator ``D̃^-1/2 (A + I) D̃^-1/2``
        (:func:`mustpass.learn.features.gcn_operator`); stored as a buffer, so it is
        saved with the weights.
    hidden, dropout, bn_momentum:
        See :class:`ModelConfig`.

    Shapes: ``forward(x)`` takes ``(B, |V|, 3)`` instance matrices and returns
    ``(B, |V|)`` logits; each layer ``l`` maps ``(B, |V|, c_l) -> (B, |V|, c_{l+1})``
    by ``ReLU(BN(Â H Θ))``, the batch normalisation per channel over batch and nodes.

    Examples
    --------
    >>> net = ProbeGCN(4, torch.eye(4), hidden=(8, 8))
    >>> net(torch.zeros(2, 4, 3)).shape
    torch.Size([2, 4])
    """

    def __init__(self, n_nodes: int, adjacency: torch.Tensor | np.ndarray, hidden: Sequence[int] = (64, 64, 64),
                 dropout: float = 0.1, bn_momentum: float = 0.1) -> None:
        super().__init__()
        self.n_nodes = n_nodes
        self.hidden = tuple(int(h) for h in hidden)
        self.dropout = dropout
        self.bn_momentum = bn_momentum
        adj = torch.as_tensor(np.asarray(adjacency), dtype=torch.float32)
        if adj.shape != (n_nodes, n_nodes):
            raise ModelError(f"adjacency has shape {tuple(adj.shape)}, expected ({n_nodes}, {n_nodes})")
        if not self.hidden:
            raise ModelError("hidden needs at least one graph convolution")
        self.register_buffer("adjacency", adj)
        widths = (N_FEATURES, *self.hidden)
        self.convs = nn.ModuleList(GraphConv(a, b) for a, b in zip(widths[:-1], widths[1:]))
        self.norms = nn.ModuleList(nn.BatchNorm1d(b, momentum=bn_momentum) for b in widths[1:])
        self.drop = nn.Dropout(dropout)
        self.out = nn.Linear(n_nodes * widths[-1], n_nodes)

    def reset_parameters(self) -> None:
        for conv in self.convs:
            conv.reset_parameters()
        for bn in self.norms:
            bn.reset_parameters()
        self.out.reset_parameters()

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """``x``: ``(B, |V|, 3)`` -> logits ``(B, |V|)`` (softmax them for probabilities)."""
        h = x
        for conv, bn in zip(self.convs, self.norms):
            h = conv(h, self.adjacency)
            h = bn(h.transpose(1, 2)).transpose(1, 2)  # BatchNorm1d wants (B, C, V)
            h = torch.relu(h)
        return self.out(self.drop(h.flatten(1)))


@dataclass(eq=False)
class ProbeModel:
    """A trained :class:`ProbeGCN` bound to its graph, answering per instance.

    Attributes
    ----------
    net:
        The network (kept in eval mode).
    node_ids:
        The training graph's node ids (as strings) in the network's row order.
    graph_hash, graph_id:
        Identity of the training graph (:func:`mustpass.scenarios.graph_hash`).
    config:
        The model's hyper-parameters.
    meta:
        Everything else from the model's ``config.json`` (training, metrics).
    """

    net: ProbeGCN
    node_ids: tuple[str, ...]
    graph_hash: str
    graph_id: str = ""
    config: ModelConfig = field(default_factory=ModelConfig)
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.net.eval()
        self._rows: weakref.WeakKeyDictionary[CompiledGraph, np.ndarray] = weakref.WeakKeyDictionary()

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
            from mustpass.scenarios import graph_hash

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
        index) is the next one of an optimal walk from the start."""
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
        perm = self.rows_for(cg)
        x = np.stack([instance_features(i)[perm] for i in insts])
        dev = self.net.adjacency.device
        logits = self.net(torch.from_numpy(x).to(dev))
        p = torch.softmax(logits, dim=1).cpu().numpy().astype(np.float64)
        out = np.empty_like(p)
        out[:, perm] = p
        return out
