"""The HiGHS model of :mod:`mustpass.solvers.ilp`: columns, degree rows, subtour cuts.

:class:`Model` builds one binary column per usable arc (directed model) or per
unordered pair (symmetric model) of the closure over the terminals, the degree
rows, and adds subtour cuts in whichever equivalent form has the fewest non-zeros
(see the package notes).
"""

from __future__ import annotations

import os
import sys
from typing import Any

import numpy as np

__all__ = ["Model", "new_highs"]

_banner_done = False


def new_highs() -> Any:
    """A ``highspy.Highs``; the first one in the process is created with file
    descriptor 1 pointed at ``/dev/null`` so that HiGHS's start-up banner (printed
    by the C++ library, whatever ``output_flag`` says) cannot corrupt the CLI's
    ``--json`` output."""
    global _banner_done
    import highspy

    if _banner_done:
        return highspy.Highs()
    sys.stdout.flush()
    try:
        saved = os.dup(1)
    except OSError:
        _banner_done = True
        return highspy.Highs()
    try:
        null = os.open(os.devnull, os.O_WRONLY)
        os.dup2(null, 1)
        os.close(null)
        h = highspy.Highs()
    finally:
        os.dup2(saved, 1)
        os.close(saved)
        _banner_done = True
    return h


class Model:
    """The HiGHS model over the closure distances ``D``, its columns and the cuts added so far.

    Attributes
    ----------
    T:
        Circuit nodes (terminals): ``0 = s``, ``1..k``, ``T - 1 = d``.
    tails, heads, cost:
        Column ``c`` is the arc (or, symmetric, the pair) ``tails[c] -> heads[c]``
        of that cost; ``index[i, j]`` is its column (``-1``: none).
    n:
        Number of columns.
    h:
        The ``highspy.Highs`` holding the degree rows and the cuts.
    empty_degree:
        A terminal has no usable column: no circuit exists.
    cuts:
        Subtour cuts added so far; ``seen`` their node sets (as bytes).
    pairs:
        Precedences ``(a, b)``: ``a`` is served before ``b`` (both waypoints, the set
        closed under transitivity for the strongest model). No column is made for a leg
        that breaks one: ``b -> a`` (directed), ``s`` to ``b`` (``b`` first) and ``a`` to
        ``d`` (``a`` last).
    precedence_cuts:
        Precedence cuts added so far; ``precedence_seen`` their sets (as bytes).
    positions:
        The directed model also has position columns (:meth:`_position_rows`), after the
        ``n`` arc columns: a solution's first ``n`` values are the arcs.
    """

    def __init__(self, D: np.ndarray, symmetric: bool, log: bool, pairs: tuple[tuple[int, int], ...] = (),
                 positions: bool = False) -> None:
        import highspy

        T = D.shape[0]
        self.T = T
        self.pairs = tuple(pairs)
        self.D = D
        self.symmetric = symmetric
        ii, jj = np.meshgrid(np.arange(T), np.arange(T), indexing="ij")
        fin = np.isfinite(D)
        if symmetric:
            use = (ii < jj) & fin
            use[0, T - 1] = True
        else:
            use = (ii != jj) & fin
            use[:, 0] = False
            use[T - 1, :] = False
            use[0, T - 1] = False
        for a, b in self.pairs:  # legs no walk that meets the precedences takes
            if not symmetric:
                use[b, a] = False  # b right before a
            use[0, b] = use[b, 0] = False  # b first: a is not before it
            use[a, T - 1] = use[T - 1, a] = False  # a last: b is not after it
        if symmetric:
            use[0, T - 1] = True
        self.tails = ii[use].astype(np.int64)
        self.heads = jj[use].astype(np.int64)
        n = self.tails.size
        self.n = n
        cost = D[self.tails, self.heads].astype(np.float64)
        lo = np.zeros(n)
        hi = np.ones(n)
        self.index = np.full((T, T), -1, dtype=np.int64)
        self.index[self.tails, self.heads] = np.arange(n)
        if symmetric:
            self.index[self.heads, self.tails] = np.arange(n)
            f = self.index[0, T - 1]
            cost[f] = 0.0
            lo[f] = 1.0
        self.cost = cost
        h = new_highs()
        h.setOptionValue("output_flag", bool(log))
        h.setOptionValue("mip_rel_gap", 0.0)
        h.addCols(n, cost, lo, hi, 0, np.zeros(0, np.int32), np.zeros(0, np.int32), np.zeros(0))
        rows = self._degree_rows()
        self.empty_degree = any(cols.size == 0 for cols, _, _ in rows)
        self._add(rows, h)
        self.inf = highspy.kHighsInf
        self.positions = bool(positions) and not symmetric
        if self.positions:
            self._position_rows(h)
        self.h = h
        self.cuts = 0
        self.seen: set[bytes] = set()
        self.precedence_cuts = 0
        self.precedence_seen: set[bytes] = set()
        self.inf = highspy.kHighsInf

    def _position_rows(self, h: Any) -> None:
        """Position columns ``u_v`` (``v = 1 .. T-1``, columns ``n .. n + T - 2``, ``u_s = 0``,
        ``u_d = T - 1``) with ``u_j >= u_i + 1`` on every arc taken (Miller–Tucker–Zemlin:
        ``u_j - u_i - (T - 1) x_ij >= 2 - T``) and ``u_b >= u_a + 1`` for every pair: every
        integer solution is then a path that meets the precedences."""
        T, n = self.T, self.n
        lo = np.ones(T - 1)
        hi = np.full(T - 1, T - 1.0)
        lo[-1] = T - 1.0
        h.addCols(T - 1, np.zeros(T - 1), lo, hi, 0, np.zeros(0, np.int32), np.zeros(0, np.int32), np.zeros(0))
        starts, idx, val, rlo = [], [], [], []
        for c in range(n):
            i, j = int(self.tails[c]), int(self.heads[c])
            if i == 0:
                continue  # u_j >= 1 is a bound
            starts.append(len(idx))
            idx += [n + j - 1, n + i - 1, c]
            val += [1.0, -1.0, -(T - 1.0)]
            rlo.append(2.0 - T)
        for a, b in self.pairs:
            starts.append(len(idx))
            idx += [n + b - 1, n + a - 1]
            val += [1.0, -1.0]
            rlo.append(1.0)
        if starts:
            h.addRows(len(starts), np.array(rlo), np.full(len(starts), self.inf), len(idx),
                      np.array(starts, dtype=np.int32), np.array(idx, dtype=np.int32), np.array(val))

    def _degree_rows(self) -> list[tuple[np.ndarray, float, float]]:
        """Degree 2 at every node (symmetric); out-degree 1 but at ``d``, in-degree 1 but at ``s`` (directed)."""
        T = self.T
        cols = np.arange(self.n)
        if self.symmetric:
            at = _columns_at(np.concatenate([self.tails, self.heads]), np.concatenate([cols, cols]), T)
            return [(at[v], 2.0, 2.0) for v in range(T)]
        out_of, into = _columns_at(self.tails, cols, T), _columns_at(self.heads, cols, T)
        return [(out_of[v], 1.0, 1.0) for v in range(T - 1)] + [(into[v], 1.0, 1.0) for v in range(1, T)]

    @staticmethod
    def _add(rows: list[tuple[np.ndarray, float, float]], h: Any) -> None:
        if not rows:
            return
        starts = np.zeros(len(rows), dtype=np.int32)
        pos = 0
        for r, (cols, _, _) in enumerate(rows):
            starts[r] = pos
            pos += cols.size
        idx = np.concatenate([c for c, _, _ in rows]).astype(np.int32)
        lo = np.array([a for _, a, _ in rows], dtype=np.float64)
        hi = np.array([b for _, _, b in rows], dtype=np.float64)
        h.addRows(len(rows), lo, hi, idx.size, starts, idx, np.ones(idx.size))

    def add_cuts(self, sets: list[np.ndarray]) -> int:
        """Subtour cuts for the node sets ``sets`` (boolean masks); returns how many."""
        rows = []
        seen = self.seen
        for S in sets:
            S = np.asarray(S, dtype=bool)
            if S[0]:  # normalise to the shore without s
                S = ~S
            key = S.tobytes()
            if key in seen or S.sum() < 2 or S.all():
                continue
            seen.add(key)
            rows.append(self._cut_row(S))
        self._add(rows, self.h)
        self.cuts += len(rows)
        return len(rows)

    def _cut_row(self, S: np.ndarray) -> tuple[np.ndarray, float, float]:
        """The sparsest of the equivalent forms of the subtour cut for ``S``.

        An empty form is never chosen: it would drop a cut that proves infeasibility.
        """
        ins_t, ins_h = S[self.tails], S[self.heads]
        size = int(S.sum())
        forms: list[tuple[np.ndarray, float, float]] = [(np.flatnonzero(ins_t & ins_h), -self.inf, size - 1.0)]
        if self.symmetric:
            forms.append((np.flatnonzero(~ins_t & ~ins_h), -self.inf, self.T - size - 1.0))
            forms.append((np.flatnonzero(ins_t != ins_h), 2.0, self.inf))
        else:
            forms.append((np.flatnonzero(~ins_t & ins_h), 1.0, self.inf))
        nonempty = [f for f in forms if f[0].size] or forms[-1:]
        return min(nonempty, key=lambda f: f[0].size)


    def add_precedence_cuts(self, sets: list[np.ndarray]) -> int:
        """Precedence cuts for the sets ``sets`` (boolean masks holding ``s`` and some ``b``,
        neither ``d`` nor that ``b``'s ``a``); returns how many were new.

        The path starts in ``S`` at ``s``, leaves it for ``a``, comes back for ``b`` and
        leaves it again for ``d``: it crosses ``S``'s boundary at least 3 times, leaving it
        at least twice. Directed: ``x(delta+(S)) >= 2``, or equivalently (out-degree 1 in
        ``S``) ``x(E(S)) <= |S| - 2``, or (in-degree 1 in ``S`` but at ``s``)
        ``x(delta-(S)) >= 1``. Symmetric: the path's crossings, that is ``x(delta(S))``
        without the fixed edge ``{s, d}`` (which crosses too, closing the circuit), are at
        least 3; with it every node of ``S`` has degree 2, so ``x(E(S)) <= |S| - 2``, and
        the same for the complement.
        """
        rows = []
        for S in sets:
            S = np.asarray(S, dtype=bool)
            key = S.tobytes()
            if key in self.precedence_seen or not S[0] or S[self.T - 1]:
                continue
            self.precedence_seen.add(key)
            rows.append(self._precedence_row(S))
        self._add(rows, self.h)
        self.precedence_cuts += len(rows)
        return len(rows)

    def _precedence_row(self, S: np.ndarray) -> tuple[np.ndarray, float, float]:
        """The sparsest of the equivalent forms of the precedence cut for ``S`` (see
        :meth:`add_precedence_cuts`); an empty form is never chosen."""
        ins_t, ins_h = S[self.tails], S[self.heads]
        size = int(S.sum())
        forms: list[tuple[np.ndarray, float, float]] = [(np.flatnonzero(ins_t & ins_h), -self.inf, size - 2.0)]
        if self.symmetric:
            forms.append((np.flatnonzero(~ins_t & ~ins_h), -self.inf, self.T - size - 2.0))
            cross = ins_t != ins_h
            cross[self.index[0, self.T - 1]] = False
            forms.append((np.flatnonzero(cross), 3.0, self.inf))
        else:
            forms.append((np.flatnonzero(~ins_t & ins_h), 1.0, self.inf))
            forms.append((np.flatnonzero(ins_t & ~ins_h), 2.0, self.inf))
        nonempty = [f for f in forms if f[0].size] or forms[-1:]
        return min(nonempty, key=lambda f: f[0].size)


def _columns_at(node: np.ndarray, col: np.ndarray, T: int) -> list[np.ndarray]:
    """For each of the ``T`` nodes, the columns ``col[i]`` with ``node[i]`` that node,
    ascending (one sort instead of a scan of every column per node)."""
    order = np.lexsort((col, node))
    bounds = np.searchsorted(node[order], np.arange(T + 1))
    c = col[order]
    return [c[bounds[v] : bounds[v + 1]] for v in range(T)]
