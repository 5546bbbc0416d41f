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
    info = _too_big_info(args)
    if info is None:
        G = read_graph(args)
        info = graph_info(G, args.weight or "weight")
    if args.json:
        print(json.dumps(info))
    else:
        width = max(map(len, info))
        for key, val in info.items():
            print(f"{key:<{width}}  {val}")
    return 0


def _too_big_info(args: argparse.Namespace) -> dict[str, Any] | None:
    """For a TSPLIB file whose complete graph is beyond the memory ceiling, what the
    file says (size, kind, the complete graph's cost) without building that graph;
    ``None`` for every other graph (described from the graph itself)."""
    from mustpass.io import detect_format, parse_tsplib
    from mustpass.io._limits import format_bytes, graph_bytes, max_memory
    from mustpass.scenarios import scenario_names

    if args.candidate != "complete" or str(args.graph).strip().lower() in scenario_names():
        return None
    path = Path(args.graph)
    if not path.is_file():
        return None
    fmt = args.format.lower() if args.format else detect_format(path)
    if fmt not in ("tsp", "atsp"):
        return None
    prob = parse_tsplib(path)  # O(n) for coordinate files: no distance matrix
    n = prob.dimension
    edges = n * (n - 1) // (1 if prob.type == "ATSP" else 2)
    need = graph_bytes(n, edges)
    if need <= max_memory():
        return None
    return {
        "name": prob.name,
        "nodes": n,
        "edges": edges,
        "directed": prob.type == "ATSP",
        "edge_weight_type": prob.edge_weight_type,
        "coordinates": prob.coords is not None,
        "complete_graph": f"about {format_bytes(need)}, beyond the memory ceiling of {format_bytes(max_memory())}: "
                          "not built" + ("" if prob.type == "ATSP" else "; --candidate knn reads a sparse graph"),
        "instance_count_C_n": _count(n),
    }


def _count(n: int) -> str:
    from mustpass.info import _readable_count

    return _readable_count(n)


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
