"""``brute``: the permutation oracle for tests.

Tries every order of the mandatory nodes. Distances come from networkx's own
Dijkstra on the source graph rather than from :mod:`mustpass.closure`, so that the
oracle shares no shortest-path code with the solvers it checks. Small ``k`` only.
"""

from __future__ import annotations

import itertools
import math
import time
from typing import Any

import networkx as nx

from mustpass.errors import SolverLimitError
from mustpass.problem import Instance
from mustpass.solvers.spec import SolverSpec
from mustpass.solvers.result import SolverResult, Status

__all__ = ["solve_brute", "MAX_K"]

MAX_K = 9


def _weight_function(attr: str | None, multigraph: bool) -> Any:
    """Edge weights as floats, the way compile_graph reads them (a weight ``"3"`` is 3;
    the cheapest of parallel edges)."""
    if attr is None:
        return lambda u, v, d: 1.0
    if multigraph:
        return lambda u, v, d: min(float(e[attr]) for e in d.values())
    return lambda u, v, d: float(d[attr])


def _distances(inst: Instance) -> tuple[dict, dict]:
    """Shortest distances and paths out of each terminal, by networkx."""
    cg = inst.graph
    G = cg.source
    w = cg.weight
    if G is None:  # compiled without a source graph: rebuild one from the arrays
        G = nx.DiGraph()
        G.add_nodes_from(range(cg.n))
        coo = cg.csr.tocoo()
        G.add_weighted_edges_from(zip(coo.row.tolist(), coo.col.tolist(), coo.data.tolist()))
        name = lambda i: i  # noqa: E731
        weight: Any = "weight"
    else:
        name = lambda i: cg.nodes[i]  # noqa: E731
        weight = _weight_function(w, G.is_multigraph())
    dist, paths = {}, {}
    for t in {inst.start, *inst.mandatory}:
        d, p = nx.single_source_dijkstra(G, name(t), weight=weight)
        dist[t] = {cg.index[v] if cg.source is not None else v: c for v, c in d.items()}
        paths[t] = {cg.index[v] if cg.source is not None else v: path for v, path in p.items()}
    return dist, paths


def solve_brute(inst: Instance, *, deadline: float | None = None, **_: Any) -> SolverResult:
    """Enumerate all ``k!`` orders; exact."""
    if inst.k > MAX_K:
        raise SolverLimitError(f"brute tries k! orders and accepts at most {MAX_K} mandatory nodes, got {inst.k}")
    dist, paths = _distances(inst)
    best, best_seq, tried = math.inf, None, 0
    for perm in itertools.permutations(inst.mandatory):
        tried += 1
        seq = (inst.start, *perm, inst.end)
        c = sum(dist[a].get(b, math.inf) for a, b in zip(seq, seq[1:]))
        if c < best:
            best, best_seq = c, seq
        if deadline is not None and tried % 4096 == 0 and time.perf_counter() > deadline:
            break
    else:
        deadline = None  # finished: the answer is proved
    if best_seq is None:
        if deadline is None:
            return SolverResult(Status.INFEASIBLE, lower_bound=math.inf, nodes=tried,
                                message="no order of the mandatory nodes can be walked")
        return SolverResult(Status.UNKNOWN, nodes=tried, message="time limit reached")
    cg = inst.graph
    walk: list[int] = [inst.start]
    for a, b in zip(best_seq, best_seq[1:]):
        leg = paths[a][b]
        walk.extend(cg.index[v] if cg.source is not None else v for v in leg[1:])
    status = Status.OPTIMAL if deadline is None else Status.FEASIBLE
    return SolverResult(status, path=walk, cost=float(best),
                        lower_bound=float(best) if status is Status.OPTIMAL else None, nodes=tried)


SPEC = SolverSpec(
    name="brute",
    run=solve_brute,
    exact=True,
    anytime=False,
    max_k=MAX_K,
    estimate=None,  # an oracle for tests: auto never picks it
    description=f"permutation oracle on networkx distances (tests; at most {MAX_K} mandatory nodes)",
)
