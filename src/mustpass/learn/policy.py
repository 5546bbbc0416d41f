"""Learned orderings (paper §6): the network's next-node probabilities guide a search.

One class per use, each satisfying the protocols of :mod:`mustpass.search.ordering`
that its solver checks, so no solver imports torch and no ordering guesses its caller:

* :class:`GCNRootOrdering` (an ``Ordering``) — the ``paper`` solver: the start's
  neighbours ranked by the network's probability (the paper's neural-net probing);
* :class:`GCNRolloutOrdering` (``Ordering``, ``PriorityOrdering``, ``HintOrdering``)
  — ``bnb`` and ``cpsat``: mandatory nodes ranked by a greedy walk of the network
  (:meth:`~GCNRolloutOrdering.rollout`); with ``inner="ordering"`` ``bnb`` also
  ranks every node below the root by :meth:`~GCNRolloutOrdering.priorities` (one
  batched forward pass); ``cpsat`` takes :meth:`~GCNRolloutOrdering.hint`.

Orderings only reorder children or hint, so the optimum and its proof never depend
on the model.
"""

from __future__ import annotations

import time
from typing import Sequence

import numpy as np

from mustpass.errors import SolverError
from mustpass.learn.probe import ProbeModel
from mustpass.problem import Instance
from mustpass.search.ordering import Ordering, TowardsEnd

__all__ = ["GCNRootOrdering", "GCNRolloutOrdering", "GCNOrdering"]


class GCNRootOrdering:
    """Rank the start's neighbours by the network's probability, highest first.

    Parameters
    ----------
    model:
        A trained :class:`~mustpass.learn.probe.ProbeModel` (:func:`mustpass.learn.load_model`).
    base:
        The ordering used everywhere but at the root (``current != inst.start``);
        default :class:`~mustpass.search.ordering.TowardsEnd`. The paper runs the
        network at the root only: a forward pass per choice point would cost more
        than it saves.

    Attributes
    ----------
    last_inference_s:
        Wall time of the last forward pass (features, network, softmax), seconds;
        ``None`` before the first. It is spent inside the solver's call, so it is
        part of the solve time.

    Ties keep the candidates' input order (a stable sort). At the root the
    candidates must be neighbours of the start (the ``paper`` solver's root
    children); for mandatory-node candidates use :class:`GCNRolloutOrdering`.

    Examples
    --------
    >>> import mustpass
    >>> sol = mustpass.solve(G, s, d, M, solver="paper", ordering=GCNRootOrdering(model))  # doctest: +SKIP
    """

    def __init__(self, model: ProbeModel, base: Ordering | None = None) -> None:
        self.model = model
        self.base = base
        self.last_inference_s: float | None = None

    def rank(self, inst: Instance, current: int, remaining: Sequence[int], candidates: Sequence[int]) -> list[int]:
        if current != inst.start:
            return (self.base or TowardsEnd()).rank(inst, current, remaining, candidates)
        cg = inst.graph
        neighbours = set(cg.csr.indices[cg.csr.indptr[current]:cg.csr.indptr[current + 1]].tolist())
        if not set(candidates) <= neighbours:
            raise SolverError("GCNRootOrdering ranks the start's neighbours (the paper solver's root); "
                              "to rank mandatory nodes (bnb, cpsat) use GCNRolloutOrdering")
        t0 = time.perf_counter()
        p = self.model.probabilities(inst)
        self.last_inference_s = time.perf_counter() - t0
        return sorted(candidates, key=lambda v: -float(p[v]))


class GCNRolloutOrdering:
    """Rank mandatory nodes in the order a greedy walk of the network visits them.

    For ``bnb`` (root children: mandatory nodes; with ``inner="ordering"`` every
    search node, :meth:`priorities`) and ``cpsat`` (:meth:`hint`).

    Parameters
    ----------
    model:
        A trained :class:`~mustpass.learn.probe.ProbeModel`.

    Attributes
    ----------
    last_inference_s:
        Wall time of the last rollout / batched pass, seconds (part of the solve time).
    """

    def __init__(self, model: ProbeModel) -> None:
        self.model = model
        self.last_inference_s: float | None = None

    def rank(self, inst: Instance, current: int, remaining: Sequence[int], candidates: Sequence[int]) -> list[int]:
        pos = {v: i for i, v in enumerate(self.rollout(inst))}
        return sorted(candidates, key=lambda v: pos.get(v, len(pos)))

    def rollout(self, inst: Instance, max_steps: int | None = None) -> list[int]:
        """Mandatory nodes (graph indices) in the order a greedy walk of the network
        first visits them: from the start, step to the most probable neighbour, with
        the visited mandatory nodes removed from the instance, until all are visited.
        When the walk comes back to a node without having visited a new mandatory node
        it is cycling: it then jumps to the nearest unvisited mandatory node (closure
        distance) and goes on from there, so it takes at most ``n`` steps per mandatory
        node. A walk that exceeds ``max_steps`` (default ``4 n (k + 1)``) is completed
        by the remaining nodes in input order."""
        t0 = time.perf_counter()
        cg, cl = inst.graph, inst.closure
        row_of = {int(t): i for i, t in enumerate(cl.terminals[:-1])}
        left = list(inst.mandatory)
        cur, order = inst.start, []
        since: set[int] = {cur}  # nodes walked since the last new mandatory node
        last = row_of[cur]  # closure row of the last terminal reached
        steps = max_steps if max_steps is not None else 4 * cg.n * (inst.k + 1)
        while left and steps > 0:
            steps -= 1
            p = self.model.probabilities(Instance(cg, cur, inst.end, tuple(left)))
            row = slice(cg.csr.indptr[cur], cg.csr.indptr[cur + 1])
            nbrs = cg.csr.indices[row]
            nxt = int(nbrs[int(p[nbrs].argmax())]) if nbrs.size else -1
            if nxt < 0 or (nxt in since and nxt not in left):  # dead end or a cycle: jump
                nxt = min(left, key=lambda v: (cl.dist[last, row_of[v]], left.index(v)))
            cur = nxt
            since.add(cur)
            if cur in left:
                left.remove(cur)
                order.append(cur)
                since, last = {cur}, row_of[cur]
        self.last_inference_s = time.perf_counter() - t0
        return order + left

    def priorities(self, inst: Instance) -> np.ndarray:
        """Child priorities for every search node of ``bnb`` (``inner="ordering"``),
        from one batched forward pass.

        ``P[i, j]`` (closure terminal indices, lower first) ranks terminal ``j`` as the
        next mandatory node after terminal ``i``: the network's probability, for the
        instance "from ``t_i`` to ``d`` through every other mandatory node", of the
        first step of the shortest leg ``t_i -> t_j``; legs sharing that step come
        nearest first. One pass over the ``k + 1`` rows (the remaining set of a deeper
        search node is smaller than the one the row was computed for: the price of
        not calling the network at every node).
        """
        t0 = time.perf_counter()
        cl, cg = inst.closure, inst.graph
        T = len(cl.terminals)
        rows = [Instance(cg, int(cl.terminals[i]), inst.end,
                          tuple(int(m) for m in inst.mandatory if m != int(cl.terminals[i]))) for i in range(T - 1)]
        p = self.model.probabilities_batch(rows)
        D = np.asarray(cl.dist, dtype=np.float64)
        fin = np.isfinite(D)
        span = float(D[fin].max()) + 1.0 if fin.any() else 1.0
        P = np.full((T, T), np.inf)
        for i in range(T - 1):
            for j in range(1, T):
                if i != j and np.isfinite(D[i, j]):
                    leg = cl.leg(i, j)
                    hop = leg[1] if len(leg) > 1 else leg[0]
                    P[i, j] = -float(p[i, hop]) + 1e-3 * D[i, j] / span
        self.last_inference_s = time.perf_counter() - t0
        return P

    def hint(self, inst: Instance) -> list[int]:
        """A full terminal order ``[0, ..., k+1]`` from :meth:`rollout`, for CP-SAT's hint."""
        pos = {int(t): i for i, t in enumerate(inst.closure.terminals[1:-1], start=1)}
        return [0, *(pos[v] for v in self.rollout(inst)), inst.k + 1]


#: Deprecated: the ``paper`` solver's root ordering, :class:`GCNRootOrdering`.
GCNOrdering = GCNRootOrdering
