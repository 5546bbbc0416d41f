"""The dense maximum-flow kernel of the mission branch and cut engines, against networkx."""

from __future__ import annotations

import math

import networkx as nx
import numpy as np
import pytest

from mustpass.solvers.missions.flow_kernel import augment, find


def _graph(C: np.ndarray) -> nx.DiGraph:
    G = nx.DiGraph()
    G.add_nodes_from(range(C.shape[0]))
    G.add_weighted_edges_from(((u, v, float(C[u, v])) for u, v in zip(*np.nonzero(C))), weight="capacity")
    return G


@pytest.mark.parametrize("seed", range(40))
def test_augment_finds_the_maximum_flow_and_a_minimum_cut(seed: int) -> None:
    rnd = np.random.default_rng(seed)
    T = int(rnd.integers(3, 12))
    C = np.where(rnd.random((T, T)) < 0.4, rnd.random((T, T)), 0.0)
    np.fill_diagonal(C, 0.0)
    t = int(rnd.integers(1, T))
    best = nx.maximum_flow_value(_graph(C), 0, t)
    parent, queue = np.empty(T, dtype=np.int64), np.empty(T, dtype=np.int64)
    flow = augment(C.copy(), 0, t, math.inf, 1e-12, parent, queue)
    assert math.isclose(flow, best, rel_tol=1e-9, abs_tol=1e-12)
    side = parent >= 0  # the source side: its capacity out is the flow
    assert side[0] and not side[t]
    assert math.isclose(C[side][:, ~side].sum(), best, rel_tol=1e-9, abs_tol=1e-12)
    # stopped once it reaches need: at least need, never above the maximum
    need = best / 2
    part = augment(C.copy(), 0, t, need, 1e-12, parent, queue)
    assert need - 1e-12 <= part <= best + 1e-12


def test_find_returns_the_root_and_halves_paths() -> None:
    parent = np.array([0, 0, 1, 2, 4])
    assert find(parent, 3) == 0 and find(parent, 4) == 4
    assert parent[3] in (0, 1)
