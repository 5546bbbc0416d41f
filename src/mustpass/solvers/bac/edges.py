"""Edge sets and subtour separation for :mod:`mustpass.solvers.bac`.

:class:`Edges` is a set of columns over the ``T`` circuit nodes of the closure
(pairs on the symmetric model, arcs on the directed one); :func:`violated_sets`
returns the node sets of violated subtour cuts of a point ``x`` over those
columns, exactly:

* support components first (the cut of a component has value 0);
* symmetric: Padberg–Rinaldi shrinking of the columns at 1 (with every degree at
  2, a violated cut that splits ``u`` and ``v`` joined by ``x_uv = 1`` stays
  violated with ``v`` moved to ``u``'s shore, so no violated cut is lost), then
  Stoer–Wagner on the shrunk support, every phase cut below 2 kept;
* directed: one maximum flow ``s -> t`` per mandatory terminal (the ``ilp``
  separation).

:func:`blossoms` finds violated 2-matching (blossom) inequalities of a symmetric
point by the odd-component heuristic: each component ``H`` of the fractional
columns is a handle, the columns at 1 with one end in ``H`` its teeth; with an
odd number ``t >= 3`` of disjoint teeth,
``x(E(H)) + x(teeth) <= |H| + (t - 1) / 2`` holds for every tour.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

from mustpass.solvers.ilp.separation import separate_fractional, stoer_wagner_cuts

__all__ = ["VIOLATION", "Edges", "cut_matrix", "usable", "violated_sets"]

VIOLATION = 1e-3  # a fractional cut is added when violated by this much
_SUPPORT = 1e-6  # values below this are 0 for separation
_ONE = 1.0 - 1e-6  # values above this are 1 for shrinking


@dataclass
class Edges:
    """Columns ``tails[c] -> heads[c]`` over ``T`` circuit nodes, of cost ``cost[c]``.

    On the symmetric model ``tails < heads`` and the pair ``{0, T-1}`` (the fixed
    link from the end back to the start) is column ``fixed`` at cost 0; on the
    directed model that link is implicit (``fixed = -1``).
    """

    T: int
    tails: np.ndarray
    heads: np.ndarray
    cost: np.ndarray
    symmetric: bool
    fixed: int = -1

    @property
    def n(self) -> int:
        """Number of columns."""
        return int(self.tails.size)


def usable(D: np.ndarray, symmetric: bool) -> np.ndarray:
    """``(T, T)`` mask of the columns a tour may use: finite pairs ``i < j`` and the
    link ``{0, T-1}`` (symmetric); finite arcs not into the start, not out of the
    end and not start -> end (directed)."""
    T = D.shape[0]
    fin = np.isfinite(D)
    if symmetric:
        use = np.triu(fin, 1)
        use[0, T - 1] = True
    else:
        use = fin & ~np.eye(T, dtype=bool)
        use[:, 0] = False
        use[T - 1, :] = False
        use[0, T - 1] = False
    return use


def make_edges(D: np.ndarray, symmetric: bool, mask: np.ndarray) -> Edges:
    """The columns of ``mask`` (a subset of :func:`usable`) as :class:`Edges`."""
    T = D.shape[0]
    tails, heads = np.nonzero(mask)
    cost = D[tails, heads].astype(np.float64)
    fixed = -1
    if symmetric:
        hit = np.flatnonzero((tails == 0) & (heads == T - 1))
        fixed = int(hit[0])
        cost[fixed] = 0.0
    return Edges(T, tails.astype(np.int64), heads.astype(np.int64), cost, symmetric, fixed)


def _components(T: int, tails: np.ndarray, heads: np.ndarray) -> np.ndarray:
    g = csr_matrix((np.ones(tails.size), (tails, heads)), shape=(T, T))
    return connected_components(g, directed=False)[1]


def violated_sets(e: Edges, x: np.ndarray) -> list[np.ndarray]:
    """Node sets (boolean masks over ``T``) of subtour cuts violated by ``x``."""
    T = e.T
    on = x > _SUPPORT
    lab = _components(T, e.tails[on], e.heads[on])
    if lab.max() > 0:
        return [lab == c for c in range(int(lab.max()) + 1)]
    if not e.symmetric:
        return separate_fractional(e, x)  # type: ignore[arg-type]
    one = x > _ONE
    group = _components(T, e.tails[one], e.heads[one])
    g = int(group.max()) + 1
    if g <= 2:
        return []
    W = np.zeros((g, g))
    a, b = group[e.tails[on]], group[e.heads[on]]
    np.add.at(W, (a, b), x[on])
    np.add.at(W, (b, a), x[on])
    np.fill_diagonal(W, 0.0)
    return [shore[group] for shore in stoer_wagner_cuts(W, 2.0 - VIOLATION)]


def blossoms(e: Edges, x: np.ndarray) -> list[tuple[np.ndarray, float]]:
    """Violated blossom inequalities of a symmetric point: ``(columns, rhs)`` of
    ``sum x[columns] <= rhs``."""
    if not e.symmetric:
        return []
    T = e.T
    frac = (x > _SUPPORT) & (x <= _ONE)
    if not frac.any():
        return []
    lab = _components(T, e.tails[frac], e.heads[frac])
    touched = np.zeros(T, dtype=bool)
    touched[e.tails[frac]] = touched[e.heads[frac]] = True
    one = np.flatnonzero(x > _ONE)
    out = []
    for c in np.unique(lab[touched]):
        H = lab == c
        if H.sum() < 3:
            continue
        th, hh = H[e.tails], H[e.heads]
        teeth = one[th[one] != hh[one]]
        t = teeth.size
        if t < 3 or t % 2 == 0:
            continue
        ends = np.concatenate([e.tails[teeth], e.heads[teeth]])
        if np.unique(ends).size != 2 * t:  # teeth must be disjoint
            continue
        cols = np.concatenate([np.flatnonzero(th & hh), teeth])
        rhs = float(H.sum()) + (t - 1) / 2.0
        if float(x[cols].sum()) > rhs + VIOLATION:
            out.append((cols, rhs))
    return out


def cut_matrix(sets: list[np.ndarray], T: int) -> np.ndarray:
    """The shores as a ``(len(sets), T)`` float matrix, each normalised to the
    side without the start."""
    if not sets:
        return np.zeros((0, T))
    S = np.array(sets, dtype=bool)
    S[S[:, 0]] = ~S[S[:, 0]]
    return S.astype(np.float64)
