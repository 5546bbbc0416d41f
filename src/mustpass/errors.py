"""Exceptions for bad input.

Infeasible instances and time-outs are *statuses* of a :class:`~mustpass.Solution`,
never exceptions. Exceptions are reserved for input that cannot be planned on at all:
an unknown node, a negative weight, a malformed file, a solver asked for more than it
can do. Every message names the offending thing, so the CLI can print it on one line.
"""

from __future__ import annotations

__all__ = [
    "MustpassError",
    "GraphError",
    "UnknownNodeError",
    "WeightError",
    "GraphFormatError",
    "SolverError",
    "SolverLimitError",
    "InvalidPathError",
    "DatasetError",
    "ModelError",
]


class MustpassError(ValueError):
    """Base class of every error mustpass raises for bad input."""


class GraphError(MustpassError):
    """The graph itself cannot be planned on (empty, wrong type, ...)."""


class UnknownNodeError(MustpassError):
    """A start, end or mandatory node is not in the graph."""


class WeightError(GraphError):
    """An edge weight is missing, negative, NaN or infinite."""


class GraphFormatError(MustpassError):
    """A graph file is malformed, truncated, or of an unknown format.

    Parameters
    ----------
    message:
        What is wrong.
    path:
        The file, when known.
    line:
        The 1-based line number, when known.
    """

    def __init__(self, message: str, path: object = None, line: int | None = None) -> None:
        where = ""
        if path is not None:
            where = f"{path}"
            if line is not None:
                where += f":{line}"
            where += ": "
        super().__init__(where + message)
        self.path = path
        self.line = line


class SolverError(MustpassError):
    """A solver was misused: unknown name, bad option."""


class SolverLimitError(SolverError):
    """The instance is beyond what the requested solver can handle (memory guard)."""


class InvalidPathError(MustpassError):
    """A path given to :func:`mustpass.verify` is not a valid solution; the message says why."""


class DatasetError(MustpassError):
    """A dataset directory, instance file, label shard or dataset is malformed,
    foreign, or inconsistent; or a data-pipeline parameter is out of range."""


class ModelError(MustpassError):
    """A model directory is malformed, or a model is used on a graph it was not trained on."""
