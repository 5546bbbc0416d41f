"""The probe networks and their inference wrapper.

Two architectures, named by ``arch`` in a model's config:

* ``paper`` — :class:`ProbeGCN`, the paper's network (§4.4): graph convolutions with
  the Kipf & Welling rule, each followed by batch normalisation and ReLU, then
  flatten, dropout and one fully connected layer to one logit per node; the softmax
  runs over all ``|V|`` nodes. Bound to one graph by its ``|V|``-wide last layer.
* ``mpnn`` — :class:`ProbeMPNN`: message passing on the real arcs with the arc weight
  as an arc feature (PyTorch Geometric ``GINEConv`` by default), pre-LayerNorm
  residual blocks, :class:`TerminalAttention` blocks (each node attends to the
  remaining terminals, biased by distance), and a per-neighbour head:
  ``score(s -> v)`` from the embeddings of ``s``, ``v`` and the arc, softmax over the
  start's out-neighbours only. No layer's width depends on ``|V|``; inputs are
  :func:`mustpass.learn.features.node_features` (distances, and walk heuristics:
  the cost of a nearest-neighbour walk from every node and of a local-search walk from
  each of the start's neighbours).

Both answer through :func:`batch_logits`: ``(B, |V|)`` logits of a batch of instances
on one graph (``-inf`` where a node can never be chosen), so training, metrics and
:class:`ProbeModel` treat them alike. :class:`ProbeModel` ties a trained network to
its graph (node ids, hash) and answers per instance.

Inference (eval mode, no autograd) takes a faster path than training with the same
numbers: on a CPU, features and network compiled with numba
(:mod:`mustpass.learn.features_kernel`, :mod:`mustpass.learn.mpnn_kernel`), else
:meth:`ProbeMPNN.infer` (see :meth:`GraphInputs.logits`).
"""

from __future__ import annotations

import math
import weakref
from dataclasses import asdict, dataclass, field
from typing import Any, Sequence

import numpy as np
import torch
from torch import nn

from mustpass.errors import ModelError
from mustpass.graph import CompiledGraph
from mustpass.learn.features import (
    CLIP,
    DEFAULT_WALK,
    N_ARC_FEATURES,
    N_FEATURES,
    N_NODE_FEATURES,
    N_TOUR_FEATURES,
    REGRET_COLUMN,
    ProbeGraph,
    instance_tensors,
    node_features,
    probe_graph,
    walk_starts,
)
from mustpass.problem import Instance

__all__ = ["ModelError", "ModelConfig", "MPNNConfig", "ARCHS", "GraphConv", "ProbeGCN", "TerminalAttention", "ProbeMPNN",
           "GraphInputs", "paper_inputs", "batch_logits", "build_net", "model_config_from_dict", "ProbeModel"]

#: Architecture names (``--arch``).
ARCHS = ("mpnn", "paper")
#: Initial weight of the local-search regret in :class:`ProbeMPNN`'s score (per unit of
#: the graph's mean distance: a regret of 0.1 L costs 2 logits).
PRIOR_INIT = 20.0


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

    arch = "paper"

    def to_dict(self) -> dict[str, Any]:
        d = {"arch": self.arch, **asdict(self)}
        d["hidden"] = list(self.hidden)
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> ModelConfig:
        known = {k: d[k] for k in ("hidden", "dropout", "bn_momentum", "weight_scaling") if k in d}
        if "hidden" in known:
            known["hidden"] = tuple(int(h) for h in known["hidden"])
        return cls(**known)


@dataclass
class MPNNConfig:
    """Hyper-parameters of :class:`ProbeMPNN`.

    Attributes
    ----------
    hidden:
        Width of every node and arc embedding.
    layers:
        Message-passing rounds. Without attention blocks, at least the hop diameter
        of the graphs it is meant for (maneuver 5, exploration 7), so the start hears
        about every node; the attention blocks reach every terminal in one step.
    conv:
        ``"gine"`` (GINEConv, sum of ``ReLU(h_u + e_uv)``), ``"gatv2"`` or
        ``"transformer"`` (attention with the arc embedding, 4 heads).
    dropout:
        Drop probability inside the residual blocks and the head.
    attention:
        Blocks of :class:`TerminalAttention` (every node attends to the remaining
        terminals with a bias learnt from their distances), spread evenly between the
        rounds; 0: message passing only.
    tour:
        Add the walk-heuristic features of :func:`~mustpass.learn.features.node_features`
        (nearest-neighbour walks from every node, local-search walks from the start's
        neighbours).
    walk:
        The start heuristics of those local-search walks
        (:data:`~mustpass.learn.features.WALKS`). New models take
        :data:`~mustpass.learn.features.DEFAULT_WALK`; a model saved before the
        choice existed reads ``"nearest"``, the heuristic it was trained with.
    """

    hidden: int = 64
    layers: int = 6
    conv: str = "gine"
    dropout: float = 0.0
    attention: int = 2
    tour: bool = True
    walk: str = DEFAULT_WALK

    arch = "mpnn"

    def to_dict(self) -> dict[str, Any]:
        return {"arch": self.arch, **asdict(self)}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> MPNNConfig:
        known = {k: d[k] for k in ("hidden", "layers", "conv", "dropout", "attention", "tour", "walk") if k in d}
        known.setdefault("walk", "nearest")  # saved before the choice: the one heuristic there was
        walk_starts(known["walk"])
        return cls(**known)


def model_config_from_dict(d: dict[str, Any]) -> ModelConfig | MPNNConfig:
    """The config of a model's ``config.json["model"]``; no ``arch`` key: ``paper`` (old models)."""
    arch = d.get("arch", "paper")
    if arch == "paper":
        return ModelConfig.from_dict(d)
    if arch == "mpnn":
        return MPNNConfig.from_dict(d)
    raise ModelError(f"unknown architecture {arch!r}; known: {', '.join(ARCHS)}")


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


def _conv(kind: str, hidden: int) -> nn.Module:
    from torch_geometric import nn as gnn

    if kind == "gine":
        mlp = nn.Sequential(nn.Linear(hidden, hidden), nn.ReLU(), nn.Linear(hidden, hidden))
        return gnn.GINEConv(mlp, train_eps=True)  # arc embeddings come projected (ProbeMPNN)
    if kind in ("gatv2", "transformer"):
        if hidden % 4:
            raise ModelError(f"conv {kind!r} needs hidden divisible by 4 heads, got {hidden}")
        if kind == "gatv2":
            return gnn.GATv2Conv(hidden, hidden // 4, heads=4, edge_dim=hidden, add_self_loops=False)
        return gnn.TransformerConv(hidden, hidden // 4, heads=4, edge_dim=hidden)
    raise ModelError(f"unknown conv {kind!r}; known: gine, gatv2, transformer")


class TerminalAttention(nn.Module):
    """Every node attends to the terminals of its instance, biased by distance.

    ``softmax_t(q_u . k_t / sqrt(d) + b(D[u, t], D[t, u]))`` over the terminals ``t``
    (the remaining mandatory nodes and the end), per head, with ``b`` a small MLP of
    the two scaled distances: a node learns what the whole remaining tour looks like
    from where it stands, in one step instead of a diameter of rounds.

    Shapes: ``forward(h (B, n, hidden), dist (n, n), terminal (B, n) bool)`` returns
    ``(B, n, hidden)``; ``dist`` is shared by the batch (one graph). Only the columns of
    nodes that are a terminal of some instance of the batch are computed (the others
    get no weight), so the cost is ``O(n T)`` for ``T`` such nodes, not ``O(n^2)``.
    """

    def __init__(self, hidden: int, heads: int = 4) -> None:
        super().__init__()
        if hidden % heads:
            raise ModelError(f"TerminalAttention needs hidden divisible by {heads} heads, got {hidden}")
        self.hidden = hidden
        self.heads = heads
        self.qkv = nn.Linear(hidden, 3 * hidden)
        self.out = nn.Linear(hidden, hidden)
        self.bias = nn.Sequential(nn.Linear(2, 32), nn.ReLU(), nn.Linear(32, heads))

    def forward(self, h: torch.Tensor, dist: torch.Tensor, terminal: torch.Tensor) -> torch.Tensor:
        B, n, _ = h.shape
        H, dh = self.heads, self.hidden // self.heads
        q, k, v = self.qkv(h).view(B, n, 3, H, dh).permute(2, 0, 3, 1, 4)  # each (B, H, n, dh)
        cols = terminal.any(0).nonzero().squeeze(1)  # (T,): a terminal of some instance
        k, v, terminal = k[:, :, cols], v[:, :, cols], terminal[:, cols]
        bias = self.bias(torch.stack([dist[:, cols], dist[cols].T], -1)).permute(2, 0, 1)  # (H, n, T)
        att = q @ k.transpose(-1, -2) / math.sqrt(dh) + bias[None]
        att = att.masked_fill(~terminal[:, None, None, :], -torch.inf).softmax(-1)
        return self.out((att @ v).transpose(1, 2).reshape(B, n, self.hidden))

    def forward_rows(self, h: torch.Tensor, dist: torch.Tensor, terminal: torch.Tensor,
                     rows: torch.Tensor) -> torch.Tensor:
        """:meth:`forward` at the flat rows ``rows`` ``(R,)`` (ids ``b * n + u``) only:
        ``(R, hidden)``, equal to ``forward(h, dist, terminal).reshape(-1, hidden)[rows]``.

        Queries are computed for those rows and keys / values for the terminal
        columns, so the cost is ``O((R + B T) hidden^2)`` instead of ``O(B n hidden^2)``:
        what inference pays when only the rows its head reads matter.
        """
        B, n, hid = h.shape
        H, dh = self.heads, hid // self.heads
        W, b = self.qkv.weight, self.qkv.bias
        cols = terminal.any(0).nonzero().squeeze(1)  # (T,)
        T = cols.shape[0]
        copy, u = torch.div(rows, n, rounding_mode="floor"), rows % n
        q = nn.functional.linear(h.reshape(B * n, hid)[rows], W[:hid], b[:hid]).view(-1, H, dh)  # (R, H, dh)
        kv = nn.functional.linear(h[:, cols], W[hid:], b[hid:]).view(B, T, 2, H, dh)[copy]  # (R, T, 2, H, dh)
        bias = self.bias(torch.stack([dist[u][:, cols], dist[cols][:, u].T], -1))  # (R, T, H)
        k, v = kv[:, :, 0].permute(0, 2, 3, 1), kv[:, :, 1].transpose(1, 2)  # (R, H, dh, T), (R, H, T, dh)
        att = (q.unsqueeze(2) @ k).squeeze(2) / math.sqrt(dh) + bias.transpose(1, 2)  # (R, H, T)
        att = att.masked_fill(~terminal[copy][:, None, cols], -torch.inf).softmax(-1)
        return self.out((att.unsqueeze(2) @ v).reshape(-1, hid))


class ProbeMPNN(nn.Module):
    """Message passing on the real arcs and a per-neighbour head (module docstring).

    Parameters
    ----------
    hidden, layers, conv, dropout, attention, tour, walk:
        See :class:`MPNNConfig`. The input widths are those of
        :func:`mustpass.learn.features.node_features` (``tour`` adds its columns).

    Shapes (PyTorch Geometric's flat layout, any number of graphs of any size):
    ``forward(x (N, in), edge_index (2, E), edge_attr (E, edge), arc (A,))`` returns
    ``(A,)`` scores of the arcs ``arc`` (ids into ``edge_index``), each from the
    embeddings of its tail (the start), its head (the candidate) and the arc. A
    round is ``h <- h + Dropout(ReLU(conv(LayerNorm(h), P_l e)))`` with ``e`` the arc
    embedding and ``P_l`` a linear map per round. With ``tour``, the score of ``s -> v``
    also gets ``-prior * regret(v)`` (the local-search walk's regret, an input column;
    ``prior`` learnt, initially :data:`PRIOR_INIT`): the network starts as that rule and
    learns where to overrule it. When a batch is ``copies`` copies of
    one graph (a per-graph model), ``edge_attr`` may hold the ``E / copies`` arcs of one
    copy: their embeddings are computed once and repeated, which saves most of the
    arc-side work.

    Examples
    --------
    >>> net = ProbeMPNN(hidden=8, layers=2, attention=0, tour=False)
    >>> ei = torch.tensor([[0, 1, 1, 2], [1, 0, 2, 1]])
    >>> net(torch.zeros(3, N_NODE_FEATURES), ei, torch.ones(4, 1), torch.tensor([2, 3])).shape
    torch.Size([2])
    """

    def __init__(self, hidden: int = 64, layers: int = 6, conv: str = "gine", dropout: float = 0.0,
                 attention: int = 2, tour: bool = True, walk: str = DEFAULT_WALK) -> None:
        super().__init__()
        walk_starts(walk)
        self.tour = bool(tour)
        self.walk = walk
        self.in_channels = in_channels = N_NODE_FEATURES + (N_TOUR_FEATURES if tour else 0)
        self.edge_channels = edge_channels = N_ARC_FEATURES
        self.hidden = hidden
        self.layers = layers
        self.conv = conv
        self.dropout = dropout
        self.attention = attention
        if layers < 1 or hidden < 1:
            raise ModelError(f"ProbeMPNN needs layers >= 1 and hidden >= 1, got {layers} and {hidden}")
        self.embed = nn.Linear(in_channels, hidden)
        self.edge_embed = nn.Sequential(nn.Linear(edge_channels, hidden), nn.ReLU(), nn.Linear(hidden, hidden))
        self.convs = nn.ModuleList(_conv(conv, hidden) for _ in range(layers))
        self.edge_lins = nn.ModuleList(nn.Linear(hidden, hidden) for _ in range(layers))
        self.norms = nn.ModuleList(nn.LayerNorm(hidden) for _ in range(layers))
        self.attns = nn.ModuleList(TerminalAttention(hidden) for _ in range(attention))
        self.attn_norms = nn.ModuleList(nn.LayerNorm(hidden) for _ in range(attention))
        # attention block j runs after round attn_after[j] (evenly spread, the last after the last round)
        self.attn_after = [round((j + 1) * layers / attention) - 1 for j in range(attention)] if attention else []
        self.drop = nn.Dropout(dropout)
        self.head = nn.Sequential(nn.LayerNorm(4 * hidden), nn.Linear(4 * hidden, hidden), nn.ReLU(),
                                  nn.Dropout(dropout), nn.Linear(hidden, 1))
        # with walk features, the score starts as the local-search rule (minus its regret)
        # and the network learns corrections to it
        self.prior = nn.Parameter(torch.tensor(PRIOR_INIT)) if tour else None
        self._zero_correction()

    def _zero_correction(self) -> None:
        """With walk features, the head's last layer starts at zero: the untrained score
        is exactly the prior term, so the network starts *as* the local-search rule (not
        as the rule plus a random correction) and training only adds what pays."""
        if self.prior is not None:
            nn.init.zeros_(self.head[-1].weight)
            nn.init.zeros_(self.head[-1].bias)

    def reset_parameters(self) -> None:
        for m in self.modules():
            if m is not self and hasattr(m, "reset_parameters"):
                m.reset_parameters()
        self._zero_correction()

    def is_rule(self) -> bool:
        """Whether the score is the prior term alone: walk features on and the head's
        last layer all zero (an untrained network, or one whose validation kept step 0),
        so the network ranks exactly as the local-search rule and inference can skip it."""
        last = self.head[-1]
        return self.prior is not None and not bool(last.weight.any()) and not bool(last.bias.any())

    def forward(self, x: torch.Tensor, edge_index: torch.Tensor, edge_attr: torch.Tensor,
                arc: torch.Tensor, copies: int = 1, dist: torch.Tensor | None = None,
                terminal: torch.Tensor | None = None) -> torch.Tensor:
        """Scores ``(A,)``; ``dist`` ``(n, n)`` and ``terminal`` ``(copies, n)`` bool are
        needed when the network has attention blocks (a batch of copies of one graph)."""
        h = self.embed(x)
        e = self.edge_embed(edge_attr)  # (E / copies, hidden)
        if self.attention and (dist is None or terminal is None):
            raise ModelError("a ProbeMPNN with attention blocks needs dist and terminal")
        for i, (conv, lin, norm) in enumerate(zip(self.convs, self.edge_lins, self.norms)):
            pe = lin(e)
            h = h + self.drop(torch.relu(conv(norm(h), edge_index, pe.repeat(copies, 1) if copies > 1 else pe)))
            for j in (j for j, after in enumerate(self.attn_after) if after == i):
                hb = h.view(copies, -1, self.hidden)
                h = (hb + self.drop(self.attns[j](self.attn_norms[j](hb), dist, terminal))).view(-1, self.hidden)
        return self._score(h, x, e, edge_index, arc, copies)

    def _score(self, h: torch.Tensor, x: torch.Tensor, e: torch.Tensor, edge_index: torch.Tensor,
               arc: torch.Tensor, copies: int) -> torch.Tensor:
        """The head: scores ``(A,)`` of the arcs ``arc`` from the final embeddings ``h``."""
        hs, hv = h[edge_index[0, arc]], h[edge_index[1, arc]]
        ea = e[arc % e.shape[0]] if copies > 1 else e[arc]
        score = self.head(torch.cat([hs, hv, hs * hv, ea], -1)).squeeze(-1)
        if self.prior is not None:
            score = score - self.prior * x[edge_index[1, arc], REGRET_COLUMN]
        return score

    def arc_embeddings(self, edge_attr: torch.Tensor) -> tuple[torch.Tensor, list[torch.Tensor]]:
        """``(e, [P_l e])``: the arc embedding and its projection for every round. They
        depend on the graph and the weights only, so :meth:`infer` takes them
        precomputed (:class:`GraphInputs` caches them per network)."""
        e = self.edge_embed(edge_attr)
        return e, [lin(e) for lin in self.edge_lins]

    @torch.no_grad()
    def infer(self, x: torch.Tensor, edge_index: torch.Tensor, arc: torch.Tensor, copies: int = 1,
              dist: torch.Tensor | None = None, terminal: torch.Tensor | None = None,
              arcs: tuple[torch.Tensor, list[torch.Tensor]] | None = None,
              edge_attr: torch.Tensor | None = None, rows: torch.Tensor | None = None) -> torch.Tensor:
        """:meth:`forward`'s scores in eval mode, without autograd and with less work.

        ``arcs``: :meth:`arc_embeddings` of the ``E / copies`` arcs of one copy
        (computed from ``edge_attr`` when omitted). The ``gine`` rounds run as plain
        tensor operations (``nn((1 + eps) h + sum_u ReLU(h_u + e_uv))``, PyTorch
        Geometric's ``GINEConv`` without its per-call dispatch), other convolutions
        through their layer; an attention block after the last round is computed only
        at the rows the head reads, ``rows`` (flat ids of the starts and the heads of
        ``arc``, without repeats; found when omitted), by
        :meth:`TerminalAttention.forward_rows`. Dropout is the identity in eval mode,
        so it is left out; layers are called through their functional form (a module
        call costs more than a small matrix product). Equal to :meth:`forward` to float
        rounding (a test checks it).
        """
        F = nn.functional
        if self.training:
            raise ModelError("ProbeMPNN.infer is for eval mode; call forward to train")
        if self.attention and (dist is None or terminal is None):
            raise ModelError("a ProbeMPNN with attention blocks needs dist and terminal")
        if arcs is None:
            if edge_attr is None:
                raise ModelError("ProbeMPNN.infer needs arcs or edge_attr")
            arcs = self.arc_embeddings(edge_attr)
        e, projected = arcs
        src, dst = edge_index[0], edge_index[1]
        hid = (self.hidden,)
        h = F.linear(x, self.embed.weight, self.embed.bias)
        last = self.layers - 1
        for i, (conv, norm, pe) in enumerate(zip(self.convs, self.norms, projected)):
            pe = pe.repeat(copies, 1) if copies > 1 else pe
            hn = F.layer_norm(h, hid, norm.weight, norm.bias, norm.eps)
            if self.conv == "gine":
                agg = torch.zeros_like(hn).index_add_(0, dst, (hn.index_select(0, src) + pe).relu_())
                l1, l2 = conv.nn[0], conv.nn[2]
                out = F.linear(F.linear(agg.add_(hn, alpha=float(1 + conv.eps)), l1.weight, l1.bias).relu_(),
                               l2.weight, l2.bias)
            else:
                out = conv(hn, edge_index, pe)
            h = h + out.relu_()
            for j in (j for j, after in enumerate(self.attn_after) if after == i):
                attn, an = self.attns[j], self.attn_norms[j]
                hb = F.layer_norm(h, hid, an.weight, an.bias, an.eps).view(copies, -1, self.hidden)
                if i == last:  # only the rows the head reads matter
                    if rows is None:
                        rows = torch.unique(torch.cat([src[arc], dst[arc]]))
                    h = h.index_add(0, rows, attn.forward_rows(hb, dist, terminal, rows))
                else:
                    h = (h.view(copies, -1, self.hidden) + attn(hb, dist, terminal)).view(-1, self.hidden)
        return self._score(h, x, e, edge_index, arc, copies)


class GraphInputs:
    """A :class:`~mustpass.learn.features.ProbeGraph` as tensors on a device, and the
    batching of instances on it for :class:`ProbeMPNN`.

    ``logits(net, start, end, mandatory)`` builds the flat batch (``B`` copies of the
    graph, node features of each instance), scores the out-arcs of every start and
    returns ``(B, n)`` logits, ``-inf`` off the start's out-neighbours.
    """

    def __init__(self, pg: ProbeGraph, device: str | torch.device = "cpu") -> None:
        dev = torch.device(device)
        self.n = pg.n
        self.device = dev
        self.dist = torch.as_tensor(pg.dist / pg.scale, dtype=torch.float32, device=dev)
        self.clipped = self.dist.clamp(max=CLIP)  # what the attention's distance bias reads
        self.arcs = torch.as_tensor(pg.arcs, device=dev)
        self.arc_ptr = torch.as_tensor(pg.arc_ptr, device=dev)
        self.arc_attr = torch.as_tensor(pg.arc_attr, device=dev)
        self.adjacency = torch.zeros(pg.n, pg.n, dtype=torch.bool, device=dev)
        self.adjacency[self.arcs[0], self.arcs[1]] = True
        self.weight = torch.full((pg.n, pg.n), torch.inf, device=dev)  # scaled arc weights
        self.weight[self.arcs[0], self.arcs[1]] = self.arc_attr[:, 0]
        self._tiles: dict[int, torch.Tensor] = {}
        self._arc_emb: weakref.WeakKeyDictionary[ProbeMPNN, tuple[list[Any], tuple[int, ...], list[Any]]] = (
            weakref.WeakKeyDictionary())
        self._np: tuple[np.ndarray, ...] | None = None

    @classmethod
    def of(cls, G: Any, device: str | torch.device = "cpu") -> GraphInputs:
        """From a networkx or compiled graph."""
        return cls(probe_graph(G), device)

    def _tile(self, B: int) -> torch.Tensor:
        t = self._tiles.get(B)
        if t is None:
            E = self.arcs.shape[1]
            off = (torch.arange(B, device=self.device) * self.n).repeat_interleave(E)
            t = self.arcs.repeat(1, B) + off
            if len(self._tiles) > 8:
                self._tiles.clear()
            self._tiles[B] = t
        return t

    def arc_embeddings(self, net: ProbeMPNN) -> tuple[torch.Tensor, list[torch.Tensor]]:
        """``net.arc_embeddings`` of this graph's arcs, cached per network until a weight
        changes (tensor versions: an optimiser step or ``load_state_dict`` bumps them)."""
        return self._cached(net)[0]

    def _cached(self, net: ProbeMPNN) -> list[Any]:
        """``[arc embeddings, kernel arguments or None]`` of ``net``, recomputed when a
        weight's version changes."""
        hit = self._arc_emb.get(net)
        params = hit[0] if hit is not None else list(net.parameters())  # listing them costs more than reading
        key = tuple(p._version for p in params)
        if hit is not None and hit[1] == key:
            return hit[2]
        with torch.no_grad():
            entry = [net.arc_embeddings(self.arc_attr), None]
        self._arc_emb[net] = (params, key, entry)
        return entry

    def _kernel_logits(self, net: ProbeMPNN, x: torch.Tensor, start: torch.Tensor,
                       terminal: torch.Tensor | None) -> torch.Tensor:
        """:mod:`mustpass.learn.mpnn_kernel`'s logits (a CPU network it supports)."""
        from mustpass.learn import mpnn_kernel

        entry = self._cached(net)
        if entry[1] is None:
            e, projected = entry[0]
            entry[1] = mpnn_kernel.pack(net, e, projected)
        if self._np is None:
            self._np = (self.arc_ptr.numpy(), self.arcs.numpy(), self.clipped.numpy())
        arc_ptr, arcs, dist = self._np
        term = terminal.numpy() if terminal is not None else np.zeros((x.shape[0], self.n), dtype=bool)
        return torch.from_numpy(mpnn_kernel.logits(entry[1], x.numpy(), start.numpy(), term, arc_ptr, arcs, dist,
                                                   REGRET_COLUMN))

    def features(self, start: torch.Tensor, end: torch.Tensor, mandatory: torch.Tensor, tour: bool,
                 kernel: bool = False, walk: str = DEFAULT_WALK) -> torch.Tensor:
        """``(B, n, F)`` :func:`~mustpass.learn.features.node_features` of a batch
        (``tour``, ``walk`` as there); ``kernel``: computed by
        :mod:`mustpass.learn.features_kernel` (on a CPU device; the same numbers,
        without torch's per-operator cost)."""
        if kernel and self.device.type == "cpu":
            from mustpass.learn import features_kernel

            return torch.from_numpy(features_kernel.node_features(
                self.clipped.numpy(), self.adjacency.numpy(), self.weight.numpy(), start.numpy(), end.numpy(),
                mandatory.numpy(), tour, walk))
        return node_features(self.dist, start, end, mandatory, self.adjacency[start], tour=tour,
                             arc_weight=self.weight[start] if tour else None, walk=walk)

    def logits(self, net: ProbeMPNN, start: torch.Tensor, end: torch.Tensor, mandatory: torch.Tensor,
               reference: bool = False) -> torch.Tensor:
        """``(B, n)`` logits (class docstring).

        In eval mode without autograd (inference): on a CPU the features come from
        :mod:`~mustpass.learn.features_kernel` and the network runs compiled
        (:mod:`~mustpass.learn.mpnn_kernel`, for ``gine`` rounds), else
        :meth:`ProbeMPNN.infer` on cached arc embeddings; a network that is the rule
        (:meth:`ProbeMPNN.is_rule`) is not run at all: its score is ``-prior * regret``.
        Otherwise, or with ``reference``, the torch features and ``forward`` (the
        training path). The paths agree to float rounding (tests).
        """
        B, n = start.shape[0], self.n
        E = self.arcs.shape[1]
        fast = not (reference or net.training or torch.is_grad_enabled())
        x = self.features(start, end, mandatory, net.tour, kernel=fast, walk=net.walk)
        terminal = None
        if net.attention:
            terminal = mandatory.clone()
            rows = torch.arange(B, device=self.device)
            terminal[rows, start] = False
            terminal[rows, end] = True
        if fast and net.is_rule():  # the correction is zero: the score is -prior * regret on the arcs
            regret = x[..., REGRET_COLUMN]
            return torch.where(self.adjacency[start], -(net.prior.detach() * regret),
                               torch.full((), -torch.inf, device=self.device, dtype=regret.dtype))
        if fast and self.device.type == "cpu" and _kernel_supports(net):
            return self._kernel_logits(net, x, start, terminal)
        ei = self._tile(B)
        lo, hi = self.arc_ptr[start], self.arc_ptr[start + 1]
        deg = hi - lo
        batch = torch.repeat_interleave(torch.arange(B, device=self.device), deg)
        first = torch.repeat_interleave(lo - torch.cumsum(deg, 0) + deg, deg)
        arc = first + torch.arange(int(deg.sum()), device=self.device)  # ids in the one graph
        clipped = self.clipped
        if not fast:
            scores = net(x.reshape(B * n, -1), ei, self.arc_attr, arc + batch * E, copies=B, dist=clipped,
                         terminal=terminal)
        else:
            flat = arc + batch * E
            rows = torch.cat([start + n * torch.arange(B, device=self.device), ei[1, flat]])  # no repeats: no self-loops
            scores = net.infer(x.reshape(B * n, -1), ei, flat, copies=B, dist=clipped, terminal=terminal,
                               arcs=self.arc_embeddings(net), rows=rows)
        out = torch.full((B, n), -torch.inf, device=self.device, dtype=scores.dtype)
        out[batch, self.arcs[1, arc]] = scores
        return out


def _kernel_supports(net: ProbeMPNN) -> bool:
    """Whether :mod:`mustpass.learn.mpnn_kernel` computes ``net`` (checked without importing numba)."""
    return net.conv == "gine"


def paper_inputs(start: torch.Tensor, end: torch.Tensor, mandatory: torch.Tensor) -> torch.Tensor:
    """``(B, n, 3)`` flag matrices (:func:`~mustpass.learn.features.instance_features`) in torch."""
    B, n = mandatory.shape
    rows = torch.arange(B, device=mandatory.device)
    x = torch.zeros(B, n, N_FEATURES, device=mandatory.device)
    x[rows, start, 0] = 1.0
    x[rows, end, 1] = 1.0
    x[..., 2] = mandatory.float()
    x[rows, start, 2] = 0.0
    x[rows, end, 2] = 0.0
    return x


def batch_logits(net: nn.Module, inputs: GraphInputs | None, start: torch.Tensor, end: torch.Tensor,
                 mandatory: torch.Tensor) -> torch.Tensor:
    """``(B, n)`` logits of either architecture for a batch of instances on one graph.

    ``inputs`` is the graph's :class:`GraphInputs` (``mpnn``; unused by ``paper``,
    whose operator is a buffer of the network). Node indices are the network's rows.
    """
    if isinstance(net, ProbeMPNN):
        if inputs is None:
            raise ModelError("an mpnn network needs the graph's GraphInputs")
        return inputs.logits(net, start, end, mandatory)
    return net(paper_inputs(start, end, mandatory))


def build_net(config: ModelConfig | MPNNConfig, n_nodes: int, adjacency: torch.Tensor | np.ndarray | None = None) -> nn.Module:
    """A fresh network of ``config``'s architecture (``adjacency``: ``Â`` for ``paper``;
    zeros when omitted, as before loading weights)."""
    if isinstance(config, MPNNConfig):
        return ProbeMPNN(hidden=config.hidden, layers=config.layers, conv=config.conv, dropout=config.dropout,
                         attention=config.attention, tour=config.tour, walk=config.walk)
    adj = adjacency if adjacency is not None else torch.zeros(n_nodes, n_nodes)
    return ProbeGCN(n_nodes, adj, config.hidden, config.dropout, config.bn_momentum)


@dataclass(eq=False)
class ProbeModel:
    """A trained :class:`ProbeGCN` bound to its graph, answering per instance.

    Attributes
    ----------
    net:
        The network (kept in eval mode): :class:`ProbeGCN` or :class:`ProbeMPNN`.
    node_ids:
        The training graph's node ids (as strings) in the network's row order.
    graph_hash, graph_id:
        Identity of the training graph (:func:`mustpass.scenarios.graph_hash`).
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
