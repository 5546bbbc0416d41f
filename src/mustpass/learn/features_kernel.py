""":func:`mustpass.learn.features.node_features` compiled with numba, for inference on a CPU.

The torch version of the features runs a few hundred small tensor operations per
batch (the walk heuristics loop over the mandatory nodes and the local-search
passes), which is what a batch of one pays at inference: about a millisecond in
operator overhead, whatever the graph's size. This kernel computes the same numbers
with plain loops, instance by instance, in tens of microseconds
(``studies/per-graph-probe/inference.py``).

It makes the same discrete choices as the torch version (ties of the
nearest-neighbour walks, forwards and backwards, to the lowest index, the insertion
order sorted stably and each node into the first cheapest gap, the same move list of
the local search in the same order, the first best move, terminals sorted stably by
distance from the start, the local-search walks padded to the batch's longest), and
both sum walk
costs position by position in float32, so the walks, and hence the features, agree;
the mean distance to the mandatory nodes and ``log1p`` may differ in the last bit.
A test compares the two on random, directed and tied graphs
(``tests/test_general.py``).

The kernel is compiled on first use and cached on disk by numba; importing this
module loads it (:func:`mustpass._kernels.load_kernels`).
"""

from __future__ import annotations

import numba
import numpy as np

from mustpass._kernels import load_kernels

__all__ = ["features", "node_features"]


@numba.njit(cache=True, nogil=True)
def _walk_cost(D: np.ndarray, w: np.ndarray, L: int) -> np.float32:
    c = np.float32(0.0)
    for q in range(L - 1):
        c = np.float32(c + D[w[q], w[q + 1]])
    return c


@numba.njit(cache=True, nogil=True)
def _nearest(dist: np.ndarray, left: np.ndarray) -> int:
    """The node ``u`` of ``left`` with the smallest ``dist[u]`` (a row ``D[cur]``: nearest
    from ``cur``; a column ``D[:, cur]``: nearest to it), ties to the lowest index;
    ``-1`` when none is left."""
    best = np.float32(np.inf)
    nxt = -1
    for u in range(left.shape[0]):
        if left[u] and dist[u] < best:
            best = dist[u]
            nxt = u
    return nxt


@numba.njit(cache=True, nogil=True)
def _nearest_walk(D: np.ndarray, v: int, d: int, left: np.ndarray, walk: np.ndarray, L: int) -> None:
    """``walk[:L]``: ``v``, the nodes of ``left`` in nearest-neighbour order (ties to the
    lowest index), then ``d``; consumes ``left``."""
    walk[0] = v
    cur = v
    for q in range(1, L - 1):
        nxt = _nearest(D[cur], left)
        cur = d if nxt < 0 else nxt
        if nxt >= 0:
            left[nxt] = False
        walk[q] = cur
    walk[L - 1] = d


@numba.njit(cache=True, nogil=True)
def _reverse_walk(D: np.ndarray, v: int, d: int, left: np.ndarray, walk: np.ndarray, tmp: np.ndarray,
                  L: int) -> None:
    """``walk[:L]``: the nearest-neighbour order built backwards from ``d`` (the node of
    ``left`` nearest *to* the last placed; ties to the lowest index), read forwards
    from ``v``, padded with ``d``; consumes ``left``."""
    k = 0
    cur = d
    while True:
        nxt = _nearest(D[:, cur], left)
        if nxt < 0:
            break
        left[nxt] = False
        tmp[k] = nxt
        k += 1
        cur = nxt
    walk[0] = v
    for j in range(k):
        walk[1 + j] = tmp[k - 1 - j]
    for q in range(1 + k, L):
        walk[q] = d


@numba.njit(cache=True, nogil=True)
def _insertion_walk(D: np.ndarray, v: int, d: int, left: np.ndarray, walk: np.ndarray, tmp: np.ndarray,
                    L: int) -> None:
    """``walk[:L]``: farthest-first cheapest insertion into ``v -> d`` (the nodes of
    ``left`` by decreasing ``D[v, u]``, ties lowest index first, each into its
    cheapest gap, ties the earliest), padded with ``d``."""
    n = left.shape[0]
    k = 0
    for u in range(n):
        if left[u]:
            tmp[k] = u
            k += 1
    key = np.empty(k, dtype=np.float32)
    for j in range(k):
        key[j] = -D[v, tmp[j]]
    order = np.argsort(key, kind="mergesort")
    walk[0] = v
    walk[1] = d
    size = 2
    for t in range(k):
        u = tmp[order[t]]
        best = np.float32(np.inf)
        at = 0
        for q in range(size - 1):
            a, b = walk[q], walk[q + 1]
            grow = np.float32(np.float32(D[a, u] + D[u, b]) - D[a, b])
            if grow < best:
                best = grow
                at = q
        for q in range(size, at + 1, -1):
            walk[q] = walk[q - 1]
        walk[at + 1] = u
        size += 1
    for q in range(size, L):
        walk[q] = d


@numba.njit(cache=True, nogil=True)
def _improve(D: np.ndarray, walk: np.ndarray, cand: np.ndarray, L: int, moves: np.ndarray, passes: int) -> np.float32:
    """Up to ``passes`` rounds of best-improvement local search on ``walk[:L]`` over
    ``moves`` (the first best move), in place; returns the walk's cost."""
    eps = np.float32(1e-6)
    cost = _walk_cost(D, walk, L)
    if L < 4:
        return cost
    for _ in range(passes):
        bc = np.float32(np.inf)
        bp = -1
        for p in range(moves.shape[0]):
            for q in range(L):
                cand[q] = walk[moves[p, q]]
            c = _walk_cost(D, cand, L)
            if c < bc:
                bc = c
                bp = p
        if not bc < np.float32(cost - eps):
            break
        for q in range(L):
            cand[q] = walk[moves[bp, q]]
        walk[:L] = cand[:L]
        cost = bc
    return cost


@numba.njit(cache=True, nogil=True)
def features(D: np.ndarray, A: np.ndarray, W: np.ndarray, start: np.ndarray, end: np.ndarray, mand_in: np.ndarray,
             tour: bool, L: int, moves: np.ndarray, passes: int, starts: int, J: int, clip: float) -> np.ndarray:
    """``(B, n, F)`` float32 features of ``B`` instances (the torch version's layout).

    ``D``: ``(n, n)`` float32 distances, already divided by the scale and clipped
    at ``clip``; ``A``: ``(n, n)`` bool arcs; ``W``: ``(n, n)`` float32 scaled arc
    weights (``inf`` off the arcs); ``start``, ``end``: ``(B,)`` int64;
    ``mand_in``: ``(B, n)`` bool; ``L``: length of the local-search walks (``2 +`` the
    most mandatory nodes a start's neighbour has left in the batch) and ``moves`` the
    move list of that length (``(P, L)``; unused when ``L < 4``); ``starts``: how many
    of the start walks (nearest neighbour, backwards nearest neighbour, farthest-first
    insertion) each local search runs from, the cheapest result kept
    (:data:`mustpass.learn.features.WALKS`).
    """
    B, n = mand_in.shape
    G = 12 + J  # the columns without the walk features (N_NODE_FEATURES); those follow
    F = G + (4 if tour else 0)
    out = np.zeros((B, n, F), dtype=np.float32)
    inf = np.float32(np.inf)
    C = np.float32(clip)
    mand = np.zeros(n, dtype=np.bool_)
    idx = np.zeros(n, dtype=np.int64)
    left = np.zeros(n, dtype=np.bool_)
    T = np.zeros(n, dtype=np.float32)
    walk = np.zeros(max(L, 2), dtype=np.int64)
    cand = np.zeros(max(L, 2), dtype=np.int64)
    for b in range(B):
        s, d = start[b], end[b]
        K = 0
        for u in range(n):
            mand[u] = mand_in[b, u] and u != s and u != d
            if mand[u]:
                idx[K] = u
                K += 1
        # terminals: the end, then the J mandatory nodes nearest to s (stable), then the end again
        order = np.argsort(D[s, idx[:K]], kind="mergesort")
        term = np.full(1 + J, d, dtype=np.int64)
        for j in range(min(J, K)):
            term[1 + j] = idx[order[j]]
        logk = np.float32(np.log1p(np.float32(K)))
        for u in range(n):
            f = out[b, u]
            f[0] = 1.0 if u == s else 0.0
            f[1] = 1.0 if u == d else 0.0
            f[2] = 1.0 if mand[u] else 0.0
            f[3] = 1.0 if A[s, u] else 0.0
            dsu, dud = D[s, u], D[u, d]
            f[4], f[5] = dsu, dud
            # nearest two, mean and farthest of u -> m over the mandatory m other than u
            a1 = inf
            a2 = inf
            tot = np.float32(0.0)
            far = np.float32(0.0)
            cnt = 0
            for j in range(K):
                m = idx[j]
                if m == u:
                    continue
                x = D[u, m]
                cnt += 1
                tot = np.float32(tot + x)
                if x > far:
                    far = x
                if x < a1:
                    a2 = a1
                    a1 = x
                elif x < a2:
                    a2 = x
            f[6] = a1 if a1 < inf else dud
            f[7] = a2 if a2 < inf else dud
            f[8] = np.float32(tot / np.float32(cnt)) if cnt > 0 else dud
            f[9] = far if cnt > 0 else dud
            for j in range(1 + J):
                t = term[j]
                x = np.float32(np.float32(dsu + D[u, t]) - D[s, t])
                f[10 + j] = min(max(x, np.float32(0.0)), C)
            f[11 + J] = logk
        if not tour:
            continue
        # nearest-neighbour walk from every node u (u counts as visited); ties to the lowest index
        for u in range(n):
            for j in range(K):
                left[j] = idx[j] != u
            cur = u
            cost = np.float32(0.0)
            while True:
                best = inf
                bj = -1
                for j in range(K):
                    if left[j] and D[cur, idx[j]] < best:
                        best = D[cur, idx[j]]
                        bj = j
                if bj < 0:
                    break
                cost = np.float32(cost + best)
                cur = idx[bj]
                left[bj] = False
            T[u] = np.float32(cost + D[cur, d])
        for u in range(n):
            out[b, u, G] = T[u]
            out[b, u, G + 1] = np.float32(np.float32(D[s, u] + T[u]) - T[s])
        # local-search walk from each out-neighbour v of s, and its regret
        lowest = inf
        for v in range(n):
            out[b, v, G + 2] = C
            out[b, v, G + 3] = C
            if not A[s, v]:
                continue
            cost = inf
            for start_kind in range(starts):
                for u in range(n):
                    left[u] = mand[u] and u != v
                if start_kind == 0:
                    _nearest_walk(D, v, d, left, walk, L)
                elif start_kind == 1:
                    _reverse_walk(D, v, d, left, walk, cand, L)
                else:
                    _insertion_walk(D, v, d, left, walk, cand, L)
                c = _improve(D, walk, cand, L, moves, passes)
                if c < cost:
                    cost = c
            out[b, v, G + 2] = cost
            total = np.float32(W[s, v] + cost)
            out[b, v, G + 3] = total
            if total < lowest:
                lowest = total
        for v in range(n):
            if A[s, v]:
                out[b, v, G + 3] = np.float32(out[b, v, G + 3] - lowest)
        for u in range(n):
            for c in range(F):
                x = out[b, u, c]
                out[b, u, c] = min(max(x, -C), C)
    return out


def node_features(D: np.ndarray, A: np.ndarray, W: np.ndarray, start: np.ndarray, end: np.ndarray,
                  mandatory: np.ndarray, tour: bool = False, walk: str | None = None) -> np.ndarray:
    """:func:`mustpass.learn.features.node_features` on numpy arrays: ``(B, n, F)`` float32.

    ``D`` the clipped scaled distances, ``A`` the arcs and ``W`` their scaled weights,
    all ``(n, n)`` (:class:`mustpass.learn.inputs.GraphInputs` holds them); ``start``,
    ``end`` ``(B,)``, ``mandatory`` ``(B, n)`` and ``walk`` (default
    :data:`~mustpass.learn.features.DEFAULT_WALK`) as in the torch version.
    """
    from mustpass.learn.features import CLIP, DEFAULT_WALK, J_SLACK, LOCAL_SEARCH_PASSES, walk_moves, walk_starts

    starts = len(walk_starts(DEFAULT_WALK if walk is None else walk))

    B = len(start)
    rows = np.arange(B)
    left = mandatory.copy()
    left[rows, start] = False
    left[rows, end] = False
    nb = A[start]
    # the local-search walks of the whole batch have one length (the torch version's padding)
    most = int(np.where(nb, left.sum(1)[:, None] - left, -1).max()) if nb.any() else -1
    L = 2 + most if most >= 0 else 2
    moves = walk_moves(L).numpy() if L >= 4 else np.zeros((1, max(L, 1)), dtype=np.int64)
    return features(np.ascontiguousarray(D, dtype=np.float32), np.ascontiguousarray(A),
                    np.ascontiguousarray(W, dtype=np.float32), np.asarray(start, dtype=np.int64),
                    np.asarray(end, dtype=np.int64), np.ascontiguousarray(mandatory), bool(tour), L, moves,
                    LOCAL_SEARCH_PASSES, starts, J_SLACK, float(CLIP))


def _warm() -> None:
    D = np.zeros((4, 4), dtype=np.float32)
    A = np.ones((4, 4), dtype=np.bool_)
    mand = np.array([[False, True, True, False]])
    one = np.zeros(1, dtype=np.int64)
    features(D, A, D, one, one + 3, mand, True, 4, np.array([[0, 2, 1, 3]], dtype=np.int64), 4, 3, 4, 8.0)


load_kernels("learn.features_kernel", _warm)
