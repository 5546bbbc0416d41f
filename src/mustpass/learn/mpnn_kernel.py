""":meth:`ProbeMPNN.infer <mustpass.learn.model.ProbeMPNN.infer>` compiled with numba, for a CPU.

A forward pass of the shipped network is about a hundred small tensor operations;
at a batch of one on a CPU each costs more in dispatch than in arithmetic, so the
pass costs about a millisecond whatever the graph's size. This kernel runs the same
arithmetic in one compiled call: the matrix products through BLAS, the message
passing, the layer norms, the terminal attention and the head as plain loops.

It serves every network with ``gine`` rounds (the shipped model and the per-graph
ones), attention blocks anywhere; one after the last round is computed only at the
rows the head reads. Other convolutions run
:meth:`~mustpass.learn.model.ProbeMPNN.infer`. A test checks it against
the training path (``tests/test_learn.py``). Importing this module loads the kernel
from numba's on-disk cache (:func:`mustpass.solvers.warmup.load_kernels`).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numba
import numpy as np

from mustpass.solvers.warmup import load_kernels

if TYPE_CHECKING:
    from mustpass.learn.model import ProbeMPNN

__all__ = ["pack", "logits"]


def _f32(t: Any) -> np.ndarray:
    return np.ascontiguousarray(t.detach().cpu().numpy(), dtype=np.float32)


def pack(net: ProbeMPNN, e: Any, projected: list[Any]) -> tuple:
    """The weights of ``net`` and the graph's arc embeddings ``e``, ``P_l e``
    (:meth:`~mustpass.learn.model.ProbeMPNN.arc_embeddings`) as the kernel's
    arguments; matrices transposed, so every product reads rows."""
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


@numba.njit(cache=True, nogil=True)
def _layer_norm(h: np.ndarray, w: np.ndarray, b: np.ndarray, eps: float, out: np.ndarray) -> None:
    n, H = h.shape
    for u in range(n):
        mean = np.float32(0.0)
        for c in range(H):
            mean += h[u, c]
        mean /= H
        var = np.float32(0.0)
        for c in range(H):
            d = h[u, c] - mean
            var += d * d
        inv = np.float32(1.0 / math.sqrt(var / H + eps))
        for c in range(H):
            out[u, c] = (h[u, c] - mean) * inv * w[c] + b[c]


@numba.njit(cache=True, nogil=True)
def _attend(h, rows, cols, dist, heads, an_w, an_b, an_eps, q_wt, q_b, k_wt, k_b, v_wt, v_b, bw1, bb1, bw2, bb2,
            out_wt, out_b):  # pragma: no cover - numba
    """``h[rows] +=`` one :class:`~mustpass.learn.model.TerminalAttention` block's
    output: the rows attend to the terminals ``cols`` (both read before the update)."""
    H = h.shape[1]
    dh = H // heads
    scale = np.float32(1.0 / math.sqrt(dh))
    R, T, M = len(rows), len(cols), bw1.shape[0]
    hr = np.empty((R, H), dtype=np.float32)
    hc = np.empty((T, H), dtype=np.float32)
    _layer_norm(h[rows], an_w, an_b, an_eps, hr)
    _layer_norm(h[cols], an_w, an_b, an_eps, hc)
    q = hr @ q_wt + q_b
    k = hc @ k_wt + k_b
    val = hc @ v_wt + v_b
    o = np.zeros((R, H), dtype=np.float32)
    hid = np.empty(M, dtype=np.float32)
    logit = np.empty((T, heads), dtype=np.float32)
    for i in range(R):
        u = rows[i]
        for j in range(T):
            t = cols[j]
            for m in range(M):
                y = bw1[m, 0] * dist[u, t] + bw1[m, 1] * dist[t, u] + bb1[m]
                hid[m] = y if y > 0 else 0.0
            for g in range(heads):
                y = bb2[g]
                for m in range(M):
                    y += bw2[g, m] * hid[m]
                qk = np.float32(0.0)
                for c in range(g * dh, (g + 1) * dh):
                    qk += q[i, c] * k[j, c]
                logit[j, g] = qk * scale + y
        for g in range(heads):
            top = logit[0, g]
            for j in range(1, T):
                top = max(top, logit[j, g])
            tot = np.float32(0.0)
            for j in range(T):
                logit[j, g] = math.exp(logit[j, g] - top)
                tot += logit[j, g]
            for j in range(T):
                wgt = logit[j, g] / tot
                for c in range(g * dh, (g + 1) * dh):
                    o[i, c] += wgt * val[j, c]
    o = o @ out_wt + out_b
    for i in range(R):
        h[rows[i]] += o[i]


@numba.njit(cache=True, nogil=True)
def _logits(x, start, terminal, arc_ptr, src, dst, dist, regret_col,
            e, emb_wt, emb_b,
            pe, ln_w, ln_b, ln_eps, one_eps, w1t, b1, w2t, b2,
            after, heads, an_w, an_b, an_eps, q_wt, q_b, k_wt, k_b, v_wt, v_b, bw1, bb1, bw2, bb2, out_wt, out_b,
            hn_w, hn_b, hn_eps, h1_wt, h1_b, h2_w, h2_b, prior):  # pragma: no cover - numba
    B, n, F = x.shape
    R, E, H = pe.shape
    has_regret = regret_col < F  # the walk features (and the prior) are there only with tour=True
    out = np.full((B, n), -np.inf, dtype=np.float32)
    hn = np.empty((n, H), dtype=np.float32)
    agg = np.empty((n, H), dtype=np.float32)
    for b in range(B):
        s = start[b]
        h = x[b] @ emb_wt + emb_b
        for r in range(R):
            _layer_norm(h, ln_w[r], ln_b[r], ln_eps[r], hn)
            agg[:] = one_eps[r] * hn
            for a in range(E):
                u, v = src[a], dst[a]
                for c in range(H):
                    agg[v, c] += max(hn[u, c] + pe[r, a, c], np.float32(0.0))
            z = agg @ w1t[r] + b1[r]
            np.maximum(z, 0, z)
            z = z @ w2t[r] + b2[r]
            np.maximum(z, 0, z)
            h += z
            # attention blocks after this round: at every node, or after the last round
            # only at the rows the head reads (the start and its out-neighbours)
            for j in range(len(after)):
                if after[j] != r:
                    continue
                if r == R - 1:
                    lo, hi = arc_ptr[s], arc_ptr[s + 1]
                    rows = np.empty(1 + hi - lo, dtype=np.int64)
                    rows[0] = s
                    rows[1:] = dst[lo:hi]
                else:
                    rows = np.arange(n)
                _attend(h, rows, np.flatnonzero(terminal[b]), dist, heads, an_w[j], an_b[j], an_eps[j], q_wt[j],
                        q_b[j], k_wt[j], k_b[j], v_wt[j], v_b[j], bw1[j], bb1[j], bw2[j], bb2[j], out_wt[j],
                        out_b[j])
        lo, hi = arc_ptr[s], arc_ptr[s + 1]
        # the head: score(s -> v) from h_s, h_v, h_s * h_v and the arc, minus prior * regret(v)
        z = np.empty((1, 4 * H), dtype=np.float32)
        for a in range(lo, hi):
            v = dst[a]
            for c in range(H):
                z[0, c] = h[s, c]
                z[0, H + c] = h[v, c]
                z[0, 2 * H + c] = h[s, c] * h[v, c]
                z[0, 3 * H + c] = e[a, c]
            _layer_norm(z, hn_w, hn_b, hn_eps, z)
            y = z @ h1_wt + h1_b
            sc = np.float32(h2_b)
            for c in range(H):
                if y[0, c] > 0:
                    sc += h2_w[c] * y[0, c]
            out[b, v] = sc - prior * x[b, v, regret_col] if has_regret else sc
    return out


def logits(packed: tuple, x: np.ndarray, start: np.ndarray, terminal: np.ndarray, arc_ptr: np.ndarray,
           arcs: np.ndarray, dist: np.ndarray, regret_col: int) -> np.ndarray:
    """``(B, n)`` float32 logits (``-inf`` off each start's out-neighbours) of ``B``
    instances: ``x`` ``(B, n, F)`` their features, ``start`` ``(B,)``, ``terminal``
    ``(B, n)`` bool (the remaining mandatory nodes and the end), the graph's ``arc_ptr``,
    ``arcs`` ``(2, E)`` and clipped ``dist`` (:class:`~mustpass.learn.model.GraphInputs`),
    ``packed`` from :func:`pack`; ``regret_col``: the regret's feature column (not read
    when ``x`` has no such column: a network without walk features has no prior)."""
    return _logits(np.ascontiguousarray(x, dtype=np.float32), np.asarray(start, dtype=np.int64),
                   np.ascontiguousarray(terminal), arc_ptr, arcs[0], arcs[1], dist, int(regret_col), *packed)


def _warm() -> None:
    """One tiny pass with and without attention (the argument types of real calls)."""
    import networkx as nx
    import torch

    from mustpass.learn.model import GraphInputs, ProbeMPNN

    G = nx.Graph()
    G.add_weighted_edges_from([(0, 1, 1.0), (1, 2, 2.0), (2, 3, 1.0)])
    gi = GraphInputs.of(G)
    mand = torch.tensor([[False, True, True, False]])
    for attention in (1, 0):
        net = ProbeMPNN(hidden=8, layers=2, attention=attention).eval()
        with torch.no_grad():
            gi.logits(net, torch.tensor([0]), torch.tensor([3]), mand)


load_kernels("learn.mpnn_kernel", _warm)
