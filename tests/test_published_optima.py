"""Published optima of the public TSPLIB / ATSP instances, reached by our solvers.

A TSP tour is the case start = end = node 1, mandatory = all. With revisits allowed
a walk can only be cheaper than a tour; on matrices that satisfy the triangle
inequality it is never cheaper, so the published optimum must come out exactly.
"""

from __future__ import annotations

import csv

import pytest

import mustpass
from mustpass import Status

pytestmark = pytest.mark.shared_data

# (instance, solver) pairs each proved within a second or so on 2 cores.
CASES = [
    ("burma14", "dp"), ("ulysses16", "dp"), ("gr17", "dp"), ("br17", "dp"), ("gr21", "dp"),
    ("gr24", "cpsat"), ("fri26", "cpsat"), ("bayg29", "cpsat"), ("bays29", "cpsat"),
    ("ftv33", "cpsat"), ("ftv35", "cpsat"), ("ftv38", "cpsat"),
]


@pytest.fixture(scope="module")
def optima(shared_data):
    with open(shared_data / "tsplib" / "optimal_values_saved_instances.csv") as f:
        return {r["name"]: r for r in csv.DictReader(f)}


def _tour_instance(shared_data, row):
    sub = "tsp" if row["kind"] == "TSP" else "atsp"
    G = mustpass.read_graph(shared_data / "tsplib" / sub / f"{row['name']}.{sub}")
    return G, "1", [v for v in G.nodes if v != "1"]


@pytest.mark.parametrize("name, solver", CASES)
def test_published_optimum(shared_data, optima, name, solver):
    G, s, M = _tour_instance(shared_data, optima[name])
    options = {"workers": 2} if solver == "cpsat" else {}
    sol = mustpass.solve(G, s, s, M, solver=solver, **options)
    assert sol.status is Status.OPTIMAL
    assert sol.cost == int(optima[name]["published_optimum"])
    mustpass.verify(G, s, s, M, sol.path, cost=sol.cost)


@pytest.mark.parametrize("name", ["ftv33", "ftv35", "ftv38"])
def test_auto_proves_the_asymmetric_tours(shared_data, optima, name):
    # auto once sent these (33-38 cities, directed) to bnb, whose symmetric bound
    # left them unproved after 60 s; ilp proves each in well under a second
    G, s, M = _tour_instance(shared_data, optima[name])
    sol = mustpass.solve(G, s, s, M, solver="auto", time_limit=60)
    assert sol.status is Status.OPTIMAL, sol.solver_reason
    assert sol.cost == int(optima[name]["published_optimum"])
    mustpass.verify(G, s, s, M, sol.path, cost=sol.cost)


def test_brazil58_walk_beats_the_tour(shared_data, optima):
    """brazil58's matrix breaks the triangle inequality: the optimal *walk* (revisits
    allowed) costs 25386, below the optimal tour 25395 -- a real difference between
    the two problems, not a solver error (the walk repeats a node)."""
    G, s, M = _tour_instance(shared_data, optima["brazil58"])
    sol = mustpass.solve(G, s, s, M, solver="cpsat", workers=2)
    assert sol.status is Status.OPTIMAL
    assert sol.cost == 25386 < int(optima["brazil58"]["published_optimum"])
    assert len(sol.path) > G.number_of_nodes() + 1  # some node is passed twice
