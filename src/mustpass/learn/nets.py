"""The probe networks: their layers and the two architectures.

Two architectures, named by ``arch`` in a model's config (:mod:`mustpass.learn.config`):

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

:func:`build_net` makes a fresh network of a config. The networks only compute;
batching instances on a graph and the compiled inference path are
:mod:`mustpass.learn.inputs`.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np
import torch
from torch import nn

from mustpass.errors import ModelError
from mustpass.learn.config import ModelConfig, MPNNConfig
from mustpass.learn.features import (
    DEFAULT_WALK,
    N_ARC_FEATURES,
    N_FEATURES,
    N_NODE_FEATURES,
    N_TOUR_FEATURES,
    REGRET_COLUMN,
    walk_starts,
)

__all__ = ["PRIOR_INIT", "GraphConv", "ProbeGCN", "TerminalAttention", "ProbeMPNN", "build_net"]

#: Initial weight of the local-search regret in :class:`ProbeMPNN`'s score (per unit of
#: the graph's mean distance: a regret of 0.1 L costs 2 logits).
PRIOR_INIT = 20.0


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
        precomputed (:class:`~mustpass.learn.inputs.GraphInputs` caches them per network)."""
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



def build_net(config: ModelConfig | MPNNConfig, n_nodes: int, adjacency: torch.Tensor | np.ndarray | None = None) -> nn.Module:
    """A fresh network of ``config``'s architecture (``adjacency``: ``Â`` for ``paper``;
    zeros when omitted, as before loading weights)."""
    if isinstance(config, MPNNConfig):
        return ProbeMPNN(hidden=config.hidden, layers=config.layers, conv=config.conv, dropout=config.dropout,
                         attention=config.attention, tour=config.tour, walk=config.walk)
    adj = adjacency if adjacency is not None else torch.zeros(n_nodes, n_nodes)
    return ProbeGCN(n_nodes, adj, config.hidden, config.dropout, config.bn_momentum)

