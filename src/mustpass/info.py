"""Facts about a graph, for ``mustpass info``."""

from __future__ import annotations

import math
from typing import Any

import networkx as nx

__all__ = ["graph_info", "instance_count"]


def instance_count(n: int) -> int:
    """Number of instances on ``n`` nodes, ``C_n = 2^(n-2) n (n-1)`` (paper, §5.1).

    Ordered pairs ``s != d`` times every subset of the other ``n - 2`` nodes.
    """
    if n < 2:
        return 0
    return (1 << (n - 2)) * n * (n - 1)


def graph_info(G: nx.Graph, weight: str | None = "weight") -> dict[str, Any]:
    """Size, directedness, connectivity, weight range and coordinates of ``G``."""
    n = G.number_of_nodes()
    info: dict[str, Any] = {
        "name": G.graph.get("name", ""),
        "nodes": n,
        "edges": G.number_of_edges(),
        "directed": G.is_directed(),
        "multigraph": G.is_multigraph(),
    }
    if n:
        if G.is_directed():
            info["strongly_connected_components"] = nx.number_strongly_connected_components(G)
            info["weakly_connected_components"] = nx.number_weakly_connected_components(G)
        else:
            info["connected_components"] = nx.number_connected_components(G)
    ws = [d.get(weight) for _, _, d in G.edges(data=True)] if weight else []
    nums = [float(w) for w in ws if isinstance(w, (int, float)) and not isinstance(w, bool)]
    if nums:
        info["weight_min"] = min(nums)
        info["weight_max"] = max(nums)
        info["weight_integral"] = all(math.isfinite(w) and w == int(w) for w in nums)
    info["weight_missing"] = sum(w is None for w in ws)
    info["coordinates"] = n > 0 and all(
        ("x" in d and "y" in d) or "pos" in d for _, d in G.nodes(data=True)
    )
    if "required" in G.graph:
        info["required_nodes"] = len(G.graph["required"])
    info["instance_count_C_n"] = _readable_count(n)
    return info


def _readable_count(n: int) -> int | str:
    """``C_n`` exactly while it stays below 10^18, else its order of magnitude."""
    c = instance_count(n)
    if c < 10**18:
        return c
    exp10 = (n - 2) * math.log10(2) + math.log10(n) + math.log10(n - 1)
    whole = math.floor(exp10)
    return f"{10 ** (exp10 - whole):.2f}e+{whole} (2^{n - 2} * {n} * {n - 1})"
