"""Instances of the mandatory-node shortest walk problem.

An instance is ``(G, s, d, M)``: find the cheapest walk from ``s`` to ``d`` in ``G``
that visits every node of ``M`` at least once, in any order, revisits allowed. ``s``
may equal ``d`` (a closed walk); ``M`` may be empty and may contain ``s`` or ``d``,
which the walk visits anyway; duplicates in ``M`` are ignored.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Hashable, Iterable

import networkx as nx

from mustpass.closure import Closure
from mustpass.errors import MustpassError
from mustpass.graph import CompiledGraph, compile_graph

__all__ = ["Instance", "make_instance", "node_list"]


@dataclass(frozen=True, eq=False)
class Instance:
    """A validated instance, nodes given by index into :attr:`graph`.

    Attributes
    ----------
    graph:
        The compiled graph.
    start, end:
        Indices of ``s`` and ``d``.
    mandatory:
        Indices of the mandatory nodes other than ``s`` and ``d``, deduplicated, in
        the order the caller gave them.
    """

    graph: CompiledGraph
    start: int
    end: int
    mandatory: tuple[int, ...]

    @property
    def k(self) -> int:
        """Number of mandatory nodes that constrain the walk (``s`` and ``d`` excluded)."""
        return len(self.mandatory)

    @cached_property
    def closure(self) -> Closure:
        """Metric closure over ``[s, *M, d]`` (computed on first use)."""
        return Closure.build(self.graph, [self.start, *self.mandatory, self.end])

    def node(self, i: int) -> Hashable:
        """Node id of index ``i``."""
        return self.graph.nodes[i]


def make_instance(
    G: nx.Graph | CompiledGraph,
    start: Hashable,
    end: Hashable,
    mandatory: Iterable[Hashable] = (),
    weight: str | None = "weight",
) -> Instance:
    """Validate ``(G, start, end, mandatory)`` and build an :class:`Instance`.

    Raises
    ------
    UnknownNodeError
        ``start``, ``end`` or a mandatory node is not in ``G``.
    WeightError, GraphError
        From :func:`~mustpass.compile_graph`.
    """
    cg = compile_graph(G, weight)
    s = cg.node_index(start, "start node")
    d = cg.node_index(end, "end node")
    seen: set[int] = {s, d}
    ms: list[int] = []
    for v in node_list(mandatory):
        i = cg.node_index(v, "mandatory node")
        if i not in seen:
            seen.add(i)
            ms.append(i)
    return Instance(cg, s, d, tuple(ms))


def node_list(mandatory: Iterable[Hashable]) -> list[Hashable]:
    """``mandatory`` as a list, read once (any iterable, a generator included).

    Raises
    ------
    MustpassError
        ``mandatory`` is a string or not iterable.
    """
    if isinstance(mandatory, (str, bytes)):
        raise MustpassError(f"mandatory must be a collection of nodes, not the string {mandatory!r}")
    try:
        return list(mandatory)
    except TypeError:
        raise MustpassError(f"mandatory must be a collection of nodes, got {mandatory!r}") from None
