"""Drawings: the graph, its mandatory nodes and a walk, to PNG (matplotlib, Agg)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Hashable, Iterable, Sequence

import networkx as nx
import numpy as np

__all__ = ["map_aspect", "node_positions", "plot_walk"]


def node_positions(G: nx.Graph, seed: int = 0) -> dict[Hashable, tuple[float, float]]:
    """File coordinates (``x``/``y`` or ``pos`` attributes) when every node has them,
    else a layout: spring for small graphs, spectral-free random for large ones."""
    pos: dict[Hashable, tuple[float, float]] = {}
    for v, data in G.nodes(data=True):
        if "x" in data and "y" in data:
            pos[v] = (float(data["x"]), float(data["y"]))
        elif "pos" in data:
            p = data["pos"]
            pos[v] = (float(p[0]), float(p[1]))
        else:
            break
    else:
        return pos
    if G.number_of_nodes() <= 2000:
        return nx.spring_layout(G, seed=seed)
    return nx.random_layout(G, seed=seed)


def map_aspect(G: nx.Graph, xy: np.ndarray) -> float:
    """Plot aspect (y unit / x unit): 1 for planar coordinates; ``1 / cos(latitude)``
    when the graph says its coordinates are geographic (longitude, latitude), so a
    degree of longitude is drawn as short as it is on the ground."""
    crs = str(G.graph.get("coordinates", "")).lower()
    if xy.size and ("wgs 84" in crs or "epsg:4326" in crs or "longitude" in crs):
        lat = float(np.clip(np.mean(xy[:, 1]), -85.0, 85.0))
        return 1.0 / math.cos(math.radians(lat))
    return 1.0


def plot_walk(
    G: nx.Graph,
    out: str | Path,
    *,
    start: Hashable | None = None,
    end: Hashable | None = None,
    mandatory: Iterable[Hashable] = (),
    path: Sequence[Hashable] = (),
    title: str = "",
    dpi: int = 120,
) -> Path:
    """Draw ``G`` with the walk ``path`` highlighted and save it as PNG at ``out``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection

    pos = node_positions(G)
    fig, ax = plt.subplots(figsize=(8, 8))
    segs = np.array([(pos[u], pos[v]) for u, v in G.edges() if u != v])
    big = G.number_of_nodes() > 500
    if segs.size:
        ax.add_collection(LineCollection(segs, colors="#bbbbbb", linewidths=0.4 if big else 1.0, zorder=1))
    xy = np.array(list(pos.values()))
    ax.scatter(xy[:, 0], xy[:, 1], s=2 if big else 30, c="#888888", zorder=2)
    if len(path) > 1:
        walk = np.array([(pos[u], pos[v]) for u, v in zip(path, path[1:])])
        ax.add_collection(LineCollection(walk, colors="#1f77b4", linewidths=2.5, zorder=3))
    m = [v for v in dict.fromkeys(mandatory) if v in pos]
    if m:
        mxy = np.array([pos[v] for v in m])
        ax.scatter(mxy[:, 0], mxy[:, 1], s=60 if big else 120, c="#d62728", zorder=4, label="mandatory")
    for node, colour, label in ((start, "#2ca02c", "start"), (end, "#9467bd", "end")):
        if node is not None and node in pos:
            ax.scatter([pos[node][0]], [pos[node][1]], s=180, c=colour, marker="*", zorder=5, label=label)
    if not big:
        for v, (x, y) in pos.items():
            ax.annotate(str(v), (x, y), fontsize=7, xytext=(3, 3), textcoords="offset points")
    ax.autoscale()
    ax.set_aspect(map_aspect(G, xy), adjustable="datalim")
    ax.set_title(title)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="best", fontsize=8)
    ax.set_xticks([])
    ax.set_yticks([])
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=dpi, bbox_inches="tight")
    plt.close(fig)
    return out
