"""``mustpass info | plot | solvers``: describe a graph, draw it, list the solvers."""

from __future__ import annotations

import argparse
import json
import re
from pathlib import Path
from typing import Any

from mustpass.cli._common import check_png, graph_args, plot, read_graph
from mustpass.info import graph_info
from mustpass.solvers.registry import solver_specs

__all__ = ["register", "cmd_info", "cmd_plot", "cmd_solvers"]


def cmd_info(args: argparse.Namespace) -> int:
    G = read_graph(args)
    info = graph_info(G, args.weight or "weight")
    if args.json:
        print(json.dumps(info))
    else:
        width = max(map(len, info))
        for key, val in info.items():
            print(f"{key:<{width}}  {val}")
    return 0


def cmd_plot(args: argparse.Namespace) -> int:
    G = read_graph(args)
    name = str(G.graph.get("name") or Path(args.graph).stem)
    out = Path(args.out) if args.out else Path(f"{re.sub(r'[^A-Za-z0-9._-]+', '_', name) or 'graph'}.png")
    check_png(str(out), "--out")
    plot(G, out, title=f"{name}: {G.number_of_nodes()} nodes, {G.number_of_edges()} edges")
    print(json.dumps({"plot": str(out)}) if args.json else str(out))
    return 0


def cmd_solvers(args: argparse.Namespace) -> int:
    print(f"{'auto':<8}  pick the fastest prover for the instance size (see docs)")
    for spec in solver_specs():
        print(f"{spec.name:<8}  {spec.description}")
    return 0


def register(sub: Any) -> None:
    """Add ``info``, ``plot`` and ``solvers`` to an argparse sub-parsers object."""
    q = sub.add_parser("info", help="describe a graph file")
    graph_args(q)
    q.set_defaults(func=cmd_info)

    q = sub.add_parser("plot", help="draw a graph with its node ids to PNG")
    graph_args(q)
    q.add_argument("--out", help="output PNG (default: <graph name>.png)")
    q.set_defaults(func=cmd_plot)

    q = sub.add_parser("solvers", help="list the registered solvers")
    q.set_defaults(func=cmd_solvers)
