""":meth:`ProbeMPNN.infer <mustpass.learn.nets.ProbeMPNN.infer>` compiled with numba, for a CPU.

A forward pass of the shipped network is about a hundred small tensor operations;
at a batch of one on a CPU each costs more in dispatch than in arithmetic, so the
pass costs about a millisecond whatever the graph's size. This kernel runs the same
arithmetic in one compiled call: the matrix products through BLAS, the message
passing, the layer norms, the terminal attention and the head as plain loops.

It serves every network with ``gine`` rounds (the shipped model and the per-graph
ones), attention blocks anywhere; one after the last round is computed only at the
rows the head reads. Other convolutions run
:meth:`~mustpass.learn.nets.ProbeMPNN.infer`. A test checks it against
the training path (``tests/test_learn.py``).

This module is numeric only (numpy and numba, no torch): it takes a network's
weights as arrays, which :func:`mustpass.learn.inputs.pack_mpnn` reads off the
network. Importing it loads the kernel from numba's on-disk cache
(:func:`mustpass._kernels.load_kernels`).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from mustpass._kernels import load_kernels

__all__ = ["logits"]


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
    """``h[rows] +=`` one :class:`~mustpass.learn.nets.TerminalAttention` block's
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
    ``arcs`` ``(2, E)`` and clipped ``dist`` (:class:`~mustpass.learn.inputs.GraphInputs`),
    ``packed`` from :func:`mustpass.learn.inputs.pack_mpnn`; ``regret_col``: the regret's feature column (not read
    when ``x`` has no such column: a network without walk features has no prior)."""
    return _logits(np.ascontiguousarray(x, dtype=np.float32), np.asarray(start, dtype=np.int64),
                   np.ascontiguousarray(terminal), arc_ptr, arcs[0], arcs[1], dist, int(regret_col), *packed)


def _tiny_packed(hidden: int, layers: int, attention: int, in_channels: int, arcs: int, heads: int = 4) -> tuple:
    """Arguments of :func:`logits` for a small random network: the shapes, dtypes and
    layouts :func:`mustpass.learn.inputs.pack_mpnn` gives (all float32 C-contiguous
    arrays, ``int64`` indices, Python scalars), so the kernel is compiled for the
    types of real calls."""
    rng = np.random.default_rng(0)
    H, R, A, M = hidden, layers, attention, 32
    heads = heads if A else 1

    def f(*shape: int) -> np.ndarray:
        return np.ascontiguousarray(rng.standard_normal(shape) * 0.1, dtype=np.float32)

    rounds = (f(R, arcs, H), f(R, H), f(R, H), np.full(R, 1e-5, dtype=np.float32), np.ones(R, dtype=np.float32),
              f(R, H, H), f(R, H), f(R, H, H), f(R, H))
    after = np.array([round((j + 1) * R / A) - 1 for j in range(A)], dtype=np.int64)
    att = (after, heads, f(A, H), f(A, H), np.full(A, 1e-5, dtype=np.float32), f(A, H, H), f(A, H), f(A, H, H),
           f(A, H), f(A, H, H), f(A, H), f(A, M, 2), f(A, M), f(A, heads, M), f(A, heads), f(A, H, H), f(A, H))
    head = (f(4 * H), f(4 * H), 1e-5, f(4 * H, H), f(H), f(H), 0.0, 20.0)
    return (f(arcs, H), f(in_channels, H), f(H)) + rounds + att + head


def _warm() -> None:
    """One tiny pass with and without attention, with the argument types of real calls
    (:meth:`mustpass.learn.inputs.GraphInputs.logits`): a path of four nodes."""
    arcs = np.array([[0, 1, 1, 2, 2, 3], [1, 0, 2, 1, 3, 2]], dtype=np.int64)
    arc_ptr = np.array([0, 1, 3, 5, 6], dtype=np.int64)
    dist = np.abs(np.subtract.outer(np.arange(4), np.arange(4))).astype(np.float32)
    x = np.zeros((1, 4, 6), dtype=np.float32)
    start = np.zeros(1, dtype=np.int64)
    terminal = np.array([[False, True, True, True]])
    for attention in (1, 0):
        logits(_tiny_packed(8, 2, attention, x.shape[2], arcs.shape[1]), x, start, terminal, arc_ptr, arcs, dist, 5)


load_kernels("learn.mpnn_kernel", _warm)
