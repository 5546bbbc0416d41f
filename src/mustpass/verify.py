"""An independent validator for walks.

:func:`verify` re-checks a walk against the *networkx* graph the caller gave,
sharing no code with the solvers (no compiled arrays, no closure): every step must
be a real edge (in its direction on directed graphs), the walk must start at ``s``,
end at ``d`` and visit every mandatory node. It returns the walk's cost, taking
the cheapest of parallel edges, and can compare it with a claimed cost.
"""

from __future__ import annotations

import math
from typing import Hashable, Iterable, Sequence

import networkx as nx

from mustpass.errors import InvalidPathError

__all__ = ["verify"]


def _step_cost(G: nx.Graph, u: Hashable, v: Hashable, weight: str | None) -> float:
    if not G.has_edge(u, v):
        arrow = "->" if G.is_directed() else "--"
        raise InvalidPathError(f"step {u!r} {arrow} {v!r} is not an edge of the graph")
    if weight is None:
        return 1.0
    if G.is_multigraph():
        ws = [d.get(weight) for d in G[u][v].values()]
    else:
        ws = [G[u][v].get(weight)]
    vals = []
    for w in ws:
        if w is None:
            raise InvalidPathError(f"edge ({u!r}, {v!r}) has no {weight!r} attribute")
        w = float(w)
        if math.isnan(w) or w < 0 or math.isinf(w):
            raise InvalidPathError(f"edge ({u!r}, {v!r}) has invalid weight {w!r}")
        vals.append(w)
    return min(vals)


def verify(
    G: nx.Graph,
    start: Hashable,
    end: Hashable,
    mandatory: Iterable[Hashable],
    path: Sequence[Hashable],
    *,
    weight: str | None = "weight",
    cost: float | None = None,
    rel_tol: float = 1e-9,
) -> float:
    """Check that ``path`` is a walk ``start ... end`` through every mandatory node.

    Parameters
    ----------
    G:
        The graph (networkx, any of the four kinds).
    start, end, mandatory:
        The instance.
    path:
        Node ids; consecutive ones must be joined by an edge. A closed walk with
        nothing to visit may be the single node ``[start]``.
    weight:
        Edge attribute of the weights (``None``: unit weights).
    cost:
        If given, the claimed cost, compared with the recomputed one.

    Returns
    -------
    float
        The cost of the walk.

    Raises
    ------
    InvalidPathError
        Naming the first fault found.

    Examples
    --------
    >>> import networkx as nx
    >>> G = nx.Graph([(1, 2, {"weight": 2}), (2, 3, {"weight": 1})])
    >>> verify(G, 1, 3, [2], [1, 2, 3])
    3.0
    """
    if isinstance(path, (str, bytes)):
        raise InvalidPathError(f"the path must be a sequence of nodes, not the string {path!r}")
    try:
        path = list(path)
    except TypeError:
        raise InvalidPathError(f"the path must be a sequence of nodes, got {path!r}") from None
    if not path:
        raise InvalidPathError("the path is empty")
    for v in path:
        if v not in G:
            raise InvalidPathError(f"path node {v!r} is not in the graph")
    if path[0] != start:
        raise InvalidPathError(f"the path starts at {path[0]!r}, not at the start node {start!r}")
    if path[-1] != end:
        raise InvalidPathError(f"the path ends at {path[-1]!r}, not at the end node {end!r}")
    seen = set(path)
    missing = [m for m in dict.fromkeys(mandatory) if m not in seen]
    if missing:
        raise InvalidPathError(f"the path misses mandatory node(s) {', '.join(map(repr, missing))}")
    total = 0.0
    for u, v in zip(path, path[1:]):
        total += _step_cost(G, u, v, weight)
    if cost is not None and not math.isclose(total, cost, rel_tol=rel_tol, abs_tol=1e-9):
        raise InvalidPathError(f"the path costs {total!r}, not the claimed {cost!r}")
    return total
