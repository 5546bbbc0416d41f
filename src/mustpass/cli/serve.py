"""``mustpass serve``: the HTTP JSON service and operator's console over loaded graphs."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import Any

import networkx as nx

from mustpass.cli._argtypes import non_negative_float, positive_int
from mustpass.cli._common import UsageError, candidate_args, read_graph
from mustpass.scenarios import scenario_names

__all__ = ["register", "cmd_serve"]


def cmd_serve(args: argparse.Namespace) -> int:
    try:
        from mustpass.service import Limits, serve
    except ImportError as e:
        raise UsageError(f"mustpass serve needs FastAPI and uvicorn ({e.name} is missing): pip install -e .") from None
    graphs: dict[str, nx.Graph] = {}
    for spec in args.graphs or scenario_names():
        name, eq, path = spec.partition("=")
        if not eq:
            name, path = (spec.strip().lower() if spec.strip().lower() in scenario_names() else Path(spec).stem), spec
        if name in graphs:
            raise UsageError(f"two graphs would be served as {name!r}: name them with NAME=FILE")
        graphs[name] = read_graph(argparse.Namespace(graph=path, format=args.format, directed=args.directed,
                                                     weight=args.weight, candidate=args.candidate,
                                                     neighbours=args.neighbours))
    token = args.token or os.environ.get("MUSTPASS_TOKEN") or None
    if token is None and args.host not in ("127.0.0.1", "localhost", "::1"):
        print(f"mustpass: warning: serving on {args.host} without a token: anyone who can reach it may use it",
              file=sys.stderr)
    limits = Limits(max_body_bytes=args.max_body_bytes, max_mandatory=args.max_mandatory,
                    max_time_limit=args.max_time_limit, max_missions=args.max_missions, workers=args.workers)
    store = check_store(args.store, args.processes)
    serve(graphs, host=args.host, port=args.port, token=token, limits=limits, warm=not args.no_warm, store=store,
          processes=args.processes)
    return 0


def check_store(spec: str | None, processes: int) -> str:
    """Open the store ``spec`` names once (creating or migrating its tables) and close
    it; its spec. A store that cannot be used is a one-line error (exit 2)."""
    from mustpass.service.store import DEFAULT_STORE, StoreError, open_store

    spec = DEFAULT_STORE if spec is None else spec
    if processes > 1 and spec == "memory":
        raise UsageError("--processes above 1 needs a shared store (--store FILE or postgresql://...), not memory")
    try:
        open_store(spec).close()
    except StoreError as e:
        raise UsageError(str(e)) from None
    return spec


def register(sub: Any) -> None:
    """Add ``serve`` to an argparse sub-parsers object."""
    q = sub.add_parser("serve", help="HTTP JSON service and operator's console over loaded graphs")
    q.add_argument("graphs", nargs="*", metavar="GRAPH",
                   help="scenario names or graph files, served under their name or file stem; NAME=FILE to "
                        "choose the name (default: every bundled scenario)")
    q.add_argument("--format", help="file format of the graph files (default: from the extension)")
    q.add_argument("--directed", action="store_true", help="read CSV edge lists as arcs")
    q.add_argument("--weight", default="weight", help="edge weight attribute (default: weight)")
    candidate_args(q)
    q.add_argument("--host", default="127.0.0.1", help="address to bind (default: 127.0.0.1, this machine only)")
    q.add_argument("--port", type=positive_int, default=8000, help="TCP port (default: 8000)")
    q.add_argument("--token", default=None,
                   help="require 'Authorization: Bearer TOKEN' on every API request (default: $MUSTPASS_TOKEN)")
    q.add_argument("--workers", type=positive_int, default=2, help="solver threads (default: 2)")
    q.add_argument("--max-mandatory", type=positive_int, default=64,
                   help="most mandatory nodes in one request or mission (default: 64)")
    q.add_argument("--max-time-limit", type=non_negative_float, default=30.0,
                   help="largest time_limit a request may ask for, and the one it gets by default (default: 30 s)")
    q.add_argument("--max-missions", type=positive_int, default=100, help="missions held at once (default: 100)")
    q.add_argument("--max-body-bytes", type=positive_int, default=1 << 20,
                   help="largest request body in bytes (default: 1048576)")
    q.add_argument("--store", default=None, metavar="STORE",
                   help="where missions and their events are committed before each answer: an SQLite file "
                        "(WAL mode), postgresql://... (several processes or machines), or memory (nothing kept) "
                        "(default: mustpass-missions.db in the working directory)")
    q.add_argument("--processes", type=positive_int, default=1,
                   help="server processes on one port over one store (uvicorn workers; default: 1)")
    q.add_argument("--no-warm", action="store_true",
                   help="skip the start-up warm-up (the first requests then pay the one-off costs)")
    q.set_defaults(func=cmd_serve)
