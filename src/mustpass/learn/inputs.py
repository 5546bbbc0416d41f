"""What a network is given: a graph as tensors on a device, and batches of instances on it.

:class:`GraphInputs` holds a :class:`~mustpass.learn.features.ProbeGraph` as tensors
and batches instances on it for :class:`~mustpass.learn.nets.ProbeMPNN`;
:func:`paper_inputs` builds the flag matrices :class:`~mustpass.learn.nets.ProbeGCN`
reads. Both architectures answer through :func:`batch_logits`: ``(B, |V|)`` logits of
a batch of instances on one graph (``-inf`` where a node can never be chosen), so
training, metrics and :class:`~mustpass.learn.probe.ProbeModel` treat them alike.

Inference (eval mode, no autograd) takes a faster path than training with the same
numbers: on a CPU, features and network compiled with numba
(:mod:`mustpass.learn.features_kernel`, :mod:`mustpass.learn.mpnn_kernel`, whose
arguments :func:`pack_mpnn` reads off a network), else
:meth:`~mustpass.learn.nets.ProbeMPNN.infer` (see :meth:`GraphInputs.logits`).
"""

from __future__ import annotations

import weakref
from typing import Any

import numpy as np
import torch
from torch import nn

from mustpass.errors import ModelError
from mustpass.learn.features import (
    CLIP,
    DEFAULT_WALK,
    N_FEATURES,
    REGRET_COLUMN,
    ProbeGraph,
    node_features,
    probe_graph,
)
from mustpass.learn.nets import ProbeMPNN

__all__ = ["GraphInputs", "paper_inputs", "batch_logits", "pack_mpnn", "resolve_device"]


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
            entry[1] = pack_mpnn(net, e, projected)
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



def _f32(t: torch.Tensor) -> np.ndarray:
    return np.ascontiguousarray(t.detach().cpu().numpy(), dtype=np.float32)


def pack_mpnn(net: ProbeMPNN, e: torch.Tensor, projected: list[torch.Tensor]) -> tuple:
    """The weights of ``net`` and the graph's arc embeddings ``e``, ``P_l e``
    (:meth:`~mustpass.learn.nets.ProbeMPNN.arc_embeddings`) as the arguments of
    :func:`mustpass.learn.mpnn_kernel.logits`; matrices transposed, so every product
    reads rows."""
    H = net.hidden
    stack = (lambda ts: np.ascontiguousarray(np.stack([_f32(t) for t in ts]), dtype=np.float32))
    l1 = [c.nn[0] for c in net.convs]
    l2 = [c.nn[2] for c in net.convs]
    rounds = (stack(projected), stack(n.weight for n in net.norms), stack(n.bias for n in net.norms),
              np.array([float(n.eps) for n in net.norms], dtype=np.float32),
              np.array([1.0 + float(c.eps) for c in net.convs], dtype=np.float32),
              stack(m.weight.T for m in l1), stack(m.bias for m in l1), stack(m.weight.T for m in l2),
              stack(m.bias for m in l2))
    heads = net.attns[0].heads if net.attns else 1
    W = [a.qkv.weight for a in net.attns]
    qkv_b = [a.qkv.bias for a in net.attns]

    def blocks(ts: Any, *shape: int) -> np.ndarray:  # one array per attention block, stacked (A may be 0)
        ts = list(ts)
        return stack(ts) if ts else np.zeros((0, *shape), dtype=np.float32)

    att = (np.array(net.attn_after, dtype=np.int64), heads,
           blocks((n.weight for n in net.attn_norms), H), blocks((n.bias for n in net.attn_norms), H),
           np.array([float(n.eps) for n in net.attn_norms], dtype=np.float32),
           blocks((w[:H].T for w in W), H, H), blocks((b[:H] for b in qkv_b), H),
           blocks((w[H:2 * H].T for w in W), H, H), blocks((b[H:2 * H] for b in qkv_b), H),
           blocks((w[2 * H:].T for w in W), H, H), blocks((b[2 * H:] for b in qkv_b), H),
           blocks((a.bias[0].weight for a in net.attns), 32, 2), blocks((a.bias[0].bias for a in net.attns), 32),
           blocks((a.bias[2].weight for a in net.attns), heads, 32), blocks((a.bias[2].bias for a in net.attns), heads),
           blocks((a.out.weight.T for a in net.attns), H, H), blocks((a.out.bias for a in net.attns), H))
    ln, h1, h2 = net.head[0], net.head[1], net.head[4]
    head = (_f32(ln.weight), _f32(ln.bias), float(ln.eps), _f32(h1.weight.T), _f32(h1.bias), _f32(h2.weight[0]),
            float(h2.bias[0]), float(net.prior) if net.prior is not None else 0.0)
    return (_f32(e), _f32(net.embed.weight.T), _f32(net.embed.bias)) + rounds + att + head


