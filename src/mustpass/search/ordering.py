"""The ordering protocols: who orders a search node's children, or hints a solver.

A solver that branches over "which node next" hands the candidates to an ordering
object and explores them in the order it returns. The solvers never import an ML
library: a learned ordering is just another object with these methods. Three
protocols, each checked with ``isinstance`` by the solver that needs it:

* :class:`Ordering` — ``rank(...)``: every solver that takes ``ordering=``;
* :class:`PriorityOrdering` — ``priorities(inst)``: ``bnb`` with ``inner="ordering"``;
* :class:`HintOrdering` — ``hint(inst)``: ``cpsat``'s solution hint.

``rank(inst, current, remaining, candidates)``:

* ``inst``: the :class:`~mustpass.problem.Instance` being solved;
* ``current``: graph index of the node the partial walk stands on;
* ``remaining``: graph indices of the mandatory nodes not yet visited;
* ``candidates``: graph indices of the children (graph neighbours of ``current`` for
  the ``paper`` solver's root; mandatory nodes for ``bnb``);

returns the candidates, reordered (a permutation of them).

``priorities(inst)`` returns a ``(k+2, k+2)`` array over the closure terminals:
``P[i, j]`` ranks terminal ``j`` as the next mandatory node after terminal ``i``
(lower first). ``hint(inst)`` returns a full terminal order ``[0, ..., k+1]``.
"""

from __future__ import annotations

import random
from typing import Protocol, Sequence, runtime_checkable

import numpy as np
from scipy.sparse.csgraph import dijkstra

from mustpass.errors import SolverError
from mustpass.problem import Instance

__all__ = [
    "Ordering",
    "PriorityOrdering",
    "HintOrdering",
    "TowardsEnd",
    "DijkstraProbe",
    "NearestFirst",
    "RandomOrder",
    "ReversedOrder",
    "FixedOrder",
    "make_ordering",
    "ORDERING_NAMES",
]


@runtime_checkable
class Ordering(Protocol):
    """Orders the children of a search node (see the module docstring)."""

    def rank(
        self, inst: Instance, current: int, remaining: Sequence[int], candidates: Sequence[int]
    ) -> list[int]: ...


@runtime_checkable
class PriorityOrdering(Protocol):
    """Child priorities for every search node at once (see the module docstring)."""

    def priorities(self, inst: Instance) -> np.ndarray: ...


@runtime_checkable
class HintOrdering(Protocol):
    """A full order of the terminals, as a solver's starting solution."""

    def hint(self, inst: Instance) -> list[int]: ...


def _to_end(inst: Instance) -> np.ndarray:
    """Shortest distance from every node to the end (Dijkstra on the reverse graph)."""
    cache = inst.__dict__.setdefault("_dist_to_end", None)
    if cache is None:
        cache = dijkstra(inst.graph.reverse_csr, directed=True, indices=inst.end)
        inst.__dict__["_dist_to_end"] = cache
    return cache


class TowardsEnd:
    """The paper's Dijkstra probe as an ordering: the child on the shortest path to the end first.

    Candidates are ranked by ``w(current, v) + dist(v, d)``, so the first child is
    the next node of Dijkstra's shortest path ``current -> d``; ties keep input order.
    """

    def rank(self, inst: Instance, current: int, remaining: Sequence[int], candidates: Sequence[int]) -> list[int]:
        to_end = _to_end(inst)
        cg = inst.graph

        def key(v: int) -> float:
            return (cg.arc_weight(current, v) if v != current else 0.0) + float(to_end[v])

        return sorted(candidates, key=key)


class NearestFirst:
    """Nearest child first: ranked by shortest distance from ``current``."""

    def rank(self, inst: Instance, current: int, remaining: Sequence[int], candidates: Sequence[int]) -> list[int]:
        d = dijkstra(inst.graph.csr, directed=True, indices=current)
        return sorted(candidates, key=lambda v: float(d[v]))


class RandomOrder:
    """A seeded random permutation (tests: the optimum must not depend on it)."""

    def __init__(self, seed: int = 0) -> None:
        self.seed = seed
        self._rng = random.Random(seed)

    def rank(self, inst: Instance, current: int, remaining: Sequence[int], candidates: Sequence[int]) -> list[int]:
        out = list(candidates)
        self._rng.shuffle(out)
        return out


class ReversedOrder:
    """The reverse of another ordering (the worst guidance a good ordering suggests)."""

    def __init__(self, base: Ordering | None = None) -> None:
        self.base = base

    def rank(self, inst: Instance, current: int, remaining: Sequence[int], candidates: Sequence[int]) -> list[int]:
        base = self.base or TowardsEnd()
        return list(reversed(base.rank(inst, current, remaining, candidates)))


class FixedOrder:
    """Children in the order of a fixed preference list of graph indices; others after."""

    def __init__(self, preference: Sequence[int]) -> None:
        self.preference = list(preference)

    def rank(self, inst: Instance, current: int, remaining: Sequence[int], candidates: Sequence[int]) -> list[int]:
        pos = {v: i for i, v in enumerate(self.preference)}
        return sorted(candidates, key=lambda v: pos.get(v, len(pos)))


#: Deprecated name of :class:`TowardsEnd`.
DijkstraProbe = TowardsEnd

_NAMED = {"dijkstra": TowardsEnd, "nearest": NearestFirst, "random": RandomOrder, "reversed": ReversedOrder}
#: Names :func:`make_ordering` accepts.
ORDERING_NAMES = tuple(_NAMED)


def make_ordering(spec: str | Ordering | None, default: str = "dijkstra") -> Ordering:
    """An ordering from a name (``dijkstra``, ``nearest``, ``random``, ``reversed``) or an object."""
    if spec is None:
        spec = default
    if isinstance(spec, str):
        try:
            return _NAMED[spec]()
        except KeyError:
            raise SolverError(f"unknown ordering {spec!r}; known: {', '.join(_NAMED)}") from None
    if not isinstance(spec, Ordering):
        raise SolverError(f"an ordering needs a rank(inst, current, remaining, candidates) method, got {spec!r}")
    return spec
