"""The learned root ordering (paper §6): the network probes the search once, at the root.

:class:`GCNOrdering` satisfies :class:`mustpass.search.ordering.Ordering`, so any
solver that takes ``ordering=`` uses it without importing torch: ``paper`` (candidates:
graph neighbours of the start) and ``bnb`` (candidates: mandatory nodes). Orderings
only reorder children, so the optimum and its proof never depend on the model.
"""

from __future__ import annotations

import time
from typing import Sequence

from mustpass.learn.model import ProbeModel
from mustpass.problem import Instance
from mustpass.search.ordering import DijkstraProbe, Ordering

__all__ = ["GCNOrdering"]


class GCNOrdering:
    """Rank the root's children by the network's probability, highest first.

    Parameters
    ----------
    model:
        A trained :class:`~mustpass.learn.model.ProbeModel` (:func:`mustpass.learn.load_model`).
    base:
        The ordering used everywhere but at the root (``current != inst.start``);
        default :class:`~mustpass.search.ordering.DijkstraProbe`. The paper runs the
        network at the root only: a forward pass per choice point would cost more
        than it saves.

    Attributes
    ----------
    last_inference_s:
        Wall time of the last forward pass (features, network, softmax), seconds;
        ``None`` before the first. It is spent inside the solver's call, so it is
        part of the solve time.

    Ties keep the candidates' input order (a stable sort). The ranking works for any
    candidate list: each candidate is ranked by the probability of its own node.

    Examples
    --------
    >>> import mustpass
    >>> sol = mustpass.solve(G, s, d, M, solver="paper", ordering=GCNOrdering(model))  # doctest: +SKIP
    """

    def __init__(self, model: ProbeModel, base: Ordering | None = None) -> None:
        self.model = model
        self.base = base
        self.last_inference_s: float | None = None

    def rank(self, inst: Instance, current: int, remaining: Sequence[int], candidates: Sequence[int]) -> list[int]:
        if current != inst.start:
            return (self.base or DijkstraProbe()).rank(inst, current, remaining, candidates)
        t0 = time.perf_counter()
        p = self.model.probabilities(inst)
        self.last_inference_s = time.perf_counter() - t0
        return sorted(candidates, key=lambda v: -float(p[v]))
