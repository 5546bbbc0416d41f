"""mustpass: shortest walks through mandatory nodes, proved optimal.

>>> import networkx as nx, mustpass
>>> G = nx.Graph()
>>> G.add_weighted_edges_from([("s", "a", 1), ("a", "d", 1), ("s", "b", 2), ("b", "d", 2)])
>>> sol = mustpass.solve(G, "s", "d", ["b"])
>>> sol.status.value, sol.cost, sol.path
('optimal', 4.0, ['s', 'b', 'd'])
"""

from __future__ import annotations

from mustpass._version import __version__
from mustpass.api import solve, solve_instance
from mustpass.errors import (
    DatasetError,
    GraphError,
    GraphFormatError,
    InvalidPathError,
    ModelError,
    MustpassError,
    SolverError,
    SolverLimitError,
    UnknownNodeError,
    WeightError,
)
from mustpass.graph import CompiledGraph, compile_graph
from mustpass.planner import Planner
from mustpass.problem import Instance, make_instance
from mustpass.solvers.registry import SolverSpec, get_solver, register, solver_names
from mustpass.solvers.result import Solution, Stats, Status
from mustpass.verify import verify

__all__ = [
    "solve",
    "solve_instance",
    "Planner",
    "verify",
    "read_graph",
    "write_graph",
    "compile_graph",
    "CompiledGraph",
    "make_instance",
    "Instance",
    "Solution",
    "Stats",
    "Status",
    "SolverSpec",
    "register",
    "get_solver",
    "solver_names",
    "scenario",
    "scenario_names",
    "warm_up",
    "MustpassError",
    "GraphError",
    "GraphFormatError",
    "InvalidPathError",
    "DatasetError",
    "ModelError",
    "SolverError",
    "SolverLimitError",
    "UnknownNodeError",
    "WeightError",
]


def read_graph(path, format=None, **kwargs):  # noqa: A002 - mirrors the CLI's --format
    """Read a graph file; see :func:`mustpass.io.read_graph`."""
    from mustpass.io import read_graph as _read

    return _read(path, format, **kwargs)


def write_graph(G, path, format=None, **kwargs):  # noqa: A002
    """Write a graph file; see :func:`mustpass.io.write_graph`."""
    from mustpass.io import write_graph as _write

    return _write(G, path, format, **kwargs)


def scenario(name: str, **read_kwargs):  # noqa: ANN201 - a networkx graph
    """A bundled scenario graph by name (``"maneuver"``, ``"exploration"``); see
    :func:`mustpass.scenarios.scenario`."""
    from mustpass.scenarios import scenario as _scenario

    return _scenario(name, **read_kwargs)


def scenario_names() -> list[str]:
    """Names of the bundled scenario graphs."""
    from mustpass.scenarios import scenario_names as _names

    return list(_names())


def warm_up(*solvers: str) -> dict[str, float]:
    """Pay the one-off costs of ``solvers`` (default: every built-in one) now, before
    a first call under a short time limit; see :func:`mustpass.warmup.warm_up`."""
    from mustpass.warmup import warm_up as _warm_up

    return _warm_up(*solvers)
