"""Seeded families of terrain-like graphs, and datasets drawn over many of them.

Two modules, one topic each:

* :mod:`mustpass.families.generators`: the graph families (``terrain``, ``grid``,
  ``geometric`` for training; ``waxman``, ``knn``, ``walls`` held out), one graph by
  :func:`family_graph`, a reproducible suite by :func:`graph_suite`;
* :mod:`mustpass.families.store`: a general dataset on disk, exact Lemma 1 samples
  over a suite (:func:`general_dataset`, :func:`graph_samples`, :func:`read_graphs`).

Every public name of both is importable from here.

Examples
--------
>>> from mustpass.families import family_graph, graph_suite
>>> family_graph("terrain", 30, seed=1).number_of_nodes() <= 30
True
>>> [g.graph_id for g in graph_suite(["grid", "knn"], 2, (10, 20), seed=0)]
['grid-0000', 'grid-0001', 'knn-0000', 'knn-0001']
"""

from __future__ import annotations

from mustpass.families.generators import (
    FAMILIES,
    HELD_OUT_FAMILIES,
    TERRAIN_FACTORS,
    TRAIN_FAMILIES,
    WEIGHT_SCALE,
    WEIGHTS,
    FamilyError,
    FamilyGraph,
    family_graph,
    geometric,
    graph_suite,
    grid,
    knn,
    terrain,
    walls,
    waxman,
)
from mustpass.families.store import (
    CARD_FILE,
    GENERAL_FORMAT,
    GRAPHS_FILE,
    SAMPLES_FILE,
    general_dataset,
    graph_samples,
    read_graphs,
)

__all__ = [
    "FAMILIES",
    "TRAIN_FAMILIES",
    "HELD_OUT_FAMILIES",
    "WEIGHTS",
    "WEIGHT_SCALE",
    "TERRAIN_FACTORS",
    "FamilyError",
    "FamilyGraph",
    "family_graph",
    "graph_suite",
    "terrain",
    "grid",
    "geometric",
    "waxman",
    "knn",
    "walls",
    "graph_samples",
    "general_dataset",
    "read_graphs",
    "GRAPHS_FILE",
    "SAMPLES_FILE",
    "CARD_FILE",
    "GENERAL_FORMAT",
]
