"""What every sub-command shares: the parser class, usage errors, graph arguments, the version."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any, NoReturn, Sequence

import networkx as nx

from mustpass.cli._argtypes import positive_int
from mustpass.errors import GraphFormatError, MustpassError
from mustpass.scenarios import resolve_graph, scenario_names

__all__ = ["Parser", "UsageError", "VersionAction", "graph_args", "candidate_args", "read_graph",
           "check_png", "plot", "reject"]


class UsageError(MustpassError):
    """Bad usage found after parsing (a flag that needs another, a path of the wrong kind).

    ``prog`` names the command in the one-line message (``mustpass train: error: ...``);
    without it the line starts ``mustpass: error:``.
    """

    def __init__(self, message: str, prog: str | None = None) -> None:
        super().__init__(message)
        self.prog = prog


class Parser(argparse.ArgumentParser):
    """Usage errors on one line (``mustpass solve: error: ...``), exit code 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message}\n")


class VersionAction(argparse.Action):
    """``--version``: prints ``mustpass <version>`` and exits 0; the version is read only then."""

    def __init__(self, option_strings: Sequence[str], dest: str = argparse.SUPPRESS,
                 default: str = argparse.SUPPRESS, help: str | None = None) -> None:  # noqa: A002
        super().__init__(option_strings, dest=dest, default=default, nargs=0, help=help)

    def __call__(self, parser, namespace, values, option_string=None):  # noqa: ANN001, ANN204
        from mustpass._files import package_version

        print(f"mustpass {package_version()}", file=sys.stdout)
        parser.exit(0)


def graph_args(q: argparse.ArgumentParser, *, json_flag: bool = True) -> None:
    """The positional ``graph`` and the flags that say how to read it."""
    q.add_argument("graph", help="graph file (GraphML, JSON, CSV, DIMACS .gr, .cnode/.cedge, TSPLIB, .sttsp) "
                   f"or a bundled scenario name ({', '.join(scenario_names())})")
    q.add_argument("--format", help="file format (default: from the extension)")
    q.add_argument("--directed", action="store_true", help="read a CSV edge list as arcs")
    q.add_argument("--weight", default="weight", help="edge weight attribute (default: weight)")
    candidate_args(q)
    if json_flag:
        q.add_argument("--json", action="store_true", help="print one JSON object")


def candidate_args(q: argparse.ArgumentParser) -> None:
    """``--candidate`` and ``--neighbours``: which graph a TSPLIB coordinate file gives."""
    q.add_argument("--candidate", choices=("complete", "knn"), default="complete",
                   help="TSPLIB .tsp files: complete (the instance's graph, within the memory ceiling) or knn (a "
                        "sparse graph of each node's nearest neighbours, for files above it: a different graph, "
                        "on which optimal walks may cost more) (default: complete)")
    q.add_argument("--neighbours", type=positive_int, default=10, metavar="K",
                   help="with --candidate knn: neighbours per node (default: 10)")


def read_graph(args: argparse.Namespace) -> nx.Graph:
    """The graph :func:`graph_args` names (a file or a bundled scenario)."""
    kwargs: dict[str, Any] = {"weight": args.weight or "weight"}
    if args.directed:
        kwargs["directed"] = True
    if getattr(args, "duplicates", None):
        kwargs["duplicates"] = args.duplicates
    candidate = getattr(args, "candidate", None) or "complete"
    if candidate != "complete":
        kwargs["candidate"] = candidate
        kwargs["neighbours"] = getattr(args, "neighbours", None) or 10
        from mustpass.scenarios import scenario_names as names

        if str(args.graph).strip().lower() in names():
            raise UsageError(f"--candidate {candidate} applies to TSPLIB .tsp files, not to the scenario "
                             f"{args.graph!r}")
    try:
        return resolve_graph(args.graph, format=args.format, **kwargs)
    except GraphFormatError as e:
        if "candidate='knn'" in str(e):  # the reader's hint, in the command line's words
            raise UsageError(str(e).replace("read it with candidate='knn'", "read it with --candidate knn")) from None
        raise
    except ValueError as e:
        if candidate != "complete":  # not a TSPLIB file, or an asymmetric one
            raise UsageError(f"--candidate {candidate}: {e}") from None
        raise


def check_png(path: str, flag: str) -> None:
    """Refuse a plot path that is not ``*.png``."""
    if Path(path).suffix.lower() != ".png":
        raise UsageError(f"{flag} {path}: the plot is a PNG file, name it *.png")


def plot(G: nx.Graph, out: str | Path, **kwargs: object) -> None:
    """:func:`mustpass.plot.plot_walk`, a file that cannot be written being a usage error."""
    from mustpass.plot import plot_walk

    try:
        plot_walk(G, out, **kwargs)
    except OSError as e:
        raise UsageError(f"cannot write the plot {out}: {e.strerror or e}") from None


def reject(args: argparse.Namespace, flags: dict[str, str], reason: str, prog: str) -> None:
    """Refuse the flags of ``flags`` (attribute -> flag) that were given (not None, not False): ``FLAG reason``."""
    values = {flag: getattr(args, attr) for attr, flag in flags.items()}
    given = [flag for flag, value in values.items() if value is not None and value is not False]
    if given:
        raise UsageError(f"{', '.join(given)} {reason}", prog)
