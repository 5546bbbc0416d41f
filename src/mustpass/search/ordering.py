"""The value-ordering protocol: who orders a search node's children.

A solver that branches over "which node next" hands the candidates to an ordering
object and explores them in the order it returns. The solvers never import an ML
library: a learned ordering (issue 5) is just another object with this method.

``rank(inst, current, remaining, candidates)``:

* ``inst``: the :class:`~mustpass.problem.Instance` being solved;
* ``current``: graph index of the node the partial walk stands on;
* ``remaining``: graph indices of the mandatory nodes not yet visited;
* ``candidates``: graph indices of the children (graph neighbours of ``current`` for
  the ``paper`` solver's root; mandatory nodes for ``bnb``);

returns the candidates, reordered (a permutation of them).
"""

from __future__ import annotations

import random
from typing import Protocol, Sequence, runtime_checkable

import numpy as np
from scipy.sparse.csgraph import dijkstra

from mustpass.problem import Instance

__all__ = ["Ordering", "DijkstraProbe", "NearestFirst", "RandomOrder", "ReversedOrder", "FixedOrder", "make_ordering"]


@runtime_checkable
class Ordering(Protocol):
    """Orders the children of a search node (see the module docstring)."""

    def rank(
        self, inst: Instance, current: int, remaining: Sequence[int], candidates: Sequence[int]
    ) -> list[int]: ...


def _to_end(inst: Instance) -> np.ndarray:
    """Shortest distance from every node to the end (Dijkstra on the reverse graph)."""
    cache = inst.__dict__.setdefault("_dist_to_end", None)
    if cache is None:
        cache = dijkstra(inst.graph.reverse_csr, directed=True, indices=inst.end)
        inst.__dict__["_dist_to_end"] = cache
    return cache


class DijkstraProbe:
    """The paper's static probe: the child on the shortest path to the end first.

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
        base = self.base or DijkstraProbe()
        return list(reversed(base.rank(inst, current, remaining, candidates)))


class FixedOrder:
    """Children in the order of a fixed preference list of graph indices; others after."""

    def __init__(self, preference: Sequence[int]) -> None:
        self.preference = list(preference)

    def rank(self, inst: Instance, current: int, remaining: Sequence[int], candidates: Sequence[int]) -> list[int]:
        pos = {v: i for i, v in enumerate(self.preference)}
        return sorted(candidates, key=lambda v: pos.get(v, len(pos)))


_NAMED = {"dijkstra": DijkstraProbe, "nearest": NearestFirst, "random": RandomOrder, "reversed": ReversedOrder}


def make_ordering(spec: str | Ordering | None, default: str = "dijkstra") -> Ordering:
    """An ordering from a name (``dijkstra``, ``nearest``, ``random``, ``reversed``) or an object."""
    if spec is None:
        spec = default
    if isinstance(spec, str):
        from mustpass.errors import SolverError

        try:
            return _NAMED[spec]()
        except KeyError:
            raise SolverError(f"unknown ordering {spec!r}; known: {', '.join(_NAMED)}") from None
    if not isinstance(spec, Ordering):
        from mustpass.errors import SolverError

        raise SolverError(f"an ordering needs a rank(inst, current, remaining, candidates) method, got {spec!r}")
    return spec
