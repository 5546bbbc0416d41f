""":meth:`ProbeMPNN.infer <mustpass.learn.model.ProbeMPNN.infer>` compiled with numba, for a CPU.

A forward pass of the shipped network is about a hundred small tensor operations;
at a batch of one on a CPU each costs more in dispatch than in arithmetic, so the
pass costs about a millisecond whatever the graph's size. This kernel runs the same
arithmetic in one compiled call: the matrix products through BLAS, the message
passing, the layer norms, the terminal attention and the head as plain loops.

It serves networks with ``gine`` rounds and at most one attention block, after the
last round (the shipped configuration; ``GraphInputs.logits`` checks); any other
runs :meth:`~mustpass.learn.model.ProbeMPNN.infer`. A test checks it against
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
    if net.attns:
        a, an = net.attns[0], net.attn_norms[0]
        W, b = a.qkv.weight, a.qkv.bias
        att = (True, a.heads, _f32(an.weight), _f32(an.bias), float(an.eps), _f32(W[:H].T), _f32(b[:H]),
               _f32(W[H:2 * H].T), _f32(b[H:2 * H]), _f32(W[2 * H:].T), _f32(b[2 * H:]),
               _f32(a.bias[0].weight), _f32(a.bias[0].bias), _f32(a.bias[2].weight), _f32(a.bias[2].bias),
               _f32(a.out.weight.T), _f32(a.out.bias))
    else:
        z1, z2 = np.zeros(H, dtype=np.float32), np.zeros((H, H), dtype=np.float32)
        zb = np.zeros((1, 2), dtype=np.float32)
        att = (False, 1, z1, z1, 1e-5, z2, z1, z2, z1, z2, z1,
               zb, np.zeros(1, dtype=np.float32), np.zeros((1, 1), dtype=np.float32), np.zeros(1, dtype=np.float32),
               z2, z1)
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
def _logits(x, start, terminal, arc_ptr, src, dst, dist, regret_col,
            e, emb_wt, emb_b,
            pe, ln_w, ln_b, ln_eps, one_eps, w1t, b1, w2t, b2,
            att, heads, an_w, an_b, an_eps, q_wt, q_b, k_wt, k_b, v_wt, v_b, bw1, bb1, bw2, bb2, out_wt, out_b,
            hn_w, hn_b, hn_eps, h1_wt, h1_b, h2_w, h2_b, prior):  # pragma: no cover - numba
    B, n, _ = x.shape
    R, E, H = pe.shape
    out = np.full((B, n), -np.inf, dtype=np.float32)
    hn = np.empty((n, H), dtype=np.float32)
    agg = np.empty((n, H), dtype=np.float32)
    dh = H // heads
    scale = np.float32(1.0 / math.sqrt(dh))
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
        lo, hi = arc_ptr[s], arc_ptr[s + 1]
        if att:
            # rows the head reads (the start and its out-neighbours) attend to the terminals
            rows = np.empty(1 + hi - lo, dtype=np.int64)
            rows[0] = s
            rows[1:] = dst[lo:hi]
            cols = np.flatnonzero(terminal[b])
            hr = np.empty((len(rows), H), dtype=np.float32)
            hc = np.empty((len(cols), H), dtype=np.float32)
            _layer_norm(h[rows], an_w, an_b, an_eps, hr)
            _layer_norm(h[cols], an_w, an_b, an_eps, hc)
            q = hr @ q_wt + q_b
            k = hc @ k_wt + k_b
            val = hc @ v_wt + v_b
            o = np.zeros((len(rows), H), dtype=np.float32)
            hid = np.empty(bw1.shape[0], dtype=np.float32)
            logit = np.empty((len(cols), heads), dtype=np.float32)
            for i in range(len(rows)):
                u = rows[i]
                for j in range(len(cols)):
                    t = cols[j]
                    for m in range(bw1.shape[0]):
                        y = bw1[m, 0] * dist[u, t] + bw1[m, 1] * dist[t, u] + bb1[m]
                        hid[m] = y if y > 0 else 0.0
                    for g in range(heads):
                        y = bb2[g]
                        for m in range(bw1.shape[0]):
                            y += bw2[g, m] * hid[m]
                        qk = np.float32(0.0)
                        for c in range(g * dh, (g + 1) * dh):
                            qk += q[i, c] * k[j, c]
                        logit[j, g] = qk * scale + y
                for g in range(heads):
                    top = logit[0, g]
                    for j in range(1, len(cols)):
                        top = max(top, logit[j, g])
                    tot = np.float32(0.0)
                    for j in range(len(cols)):
                        logit[j, g] = math.exp(logit[j, g] - top)
                        tot += logit[j, g]
                    for j in range(len(cols)):
                        wgt = logit[j, g] / tot
                        for c in range(g * dh, (g + 1) * dh):
                            o[i, c] += wgt * val[j, c]
            o = o @ out_wt + out_b
            for i in range(len(rows)):
                h[rows[i]] += o[i]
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
            out[b, v] = sc - prior * x[b, v, regret_col]
    return out


def logits(packed: tuple, x: np.ndarray, start: np.ndarray, terminal: np.ndarray, arc_ptr: np.ndarray,
           arcs: np.ndarray, dist: np.ndarray, regret_col: int) -> np.ndarray:
    """``(B, n)`` float32 logits (``-inf`` off each start's out-neighbours) of ``B``
    instances: ``x`` ``(B, n, F)`` their features, ``start`` ``(B,)``, ``terminal``
    ``(B, n)`` bool (the remaining mandatory nodes and the end), the graph's ``arc_ptr``,
    ``arcs`` ``(2, E)`` and clipped ``dist`` (:class:`~mustpass.learn.model.GraphInputs`),
    ``packed`` from :func:`pack`; ``regret_col``: the regret's feature column (unused
    without a prior)."""
    return _logits(np.ascontiguousarray(x, dtype=np.float32), np.asarray(start, dtype=np.int64),
                   np.ascontiguousarray(terminal), arc_ptr, arcs[0], arcs[1], dist, int(regret_col), *packed)


def _warm() -> None:
    H, F, n = 4, 3, 3
    r = np.random.default_rng(0)

    def a(*shape: int) -> np.ndarray:
        return r.random(shape).astype(np.float32)

    arcs = np.array([[0, 1, 1, 2], [1, 0, 2, 1]], dtype=np.int64)
    for att in (True, False):
        packed = (a(4, H), a(F, H), a(H), a(1, 4, H), a(1, H), a(1, H), np.ones(1, np.float32), np.ones(1, np.float32),
                  a(1, H, H), a(1, H), a(1, H, H), a(1, H), att, 2, a(H), a(H), 1e-5, a(H, H), a(H), a(H, H), a(H),
                  a(H, H), a(H), a(2, 2),
                  a(2), a(2, 2), a(2), a(H, H), a(H), a(4 * H), a(4 * H), 1e-5, a(4 * H, H), a(H), a(H), 0.1, 1.0)
        logits(packed, a(1, n, F), np.zeros(1, np.int64), np.ones((1, n), np.bool_),
               np.array([0, 1, 3, 4], dtype=np.int64), arcs, a(n, n), 1)


load_kernels("learn.mpnn_kernel", _warm)
