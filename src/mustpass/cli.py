"""Command line: ``mustpass solve | info | plot | solvers | generate | label | dataset | train | evaluate``.

Each sub-command only parses arguments and calls the library. Exit codes: 0 when a
walk is returned, 1 when none exists or none was found in time (the status says
which), 2 for bad usage or bad input (one line on stderr, no traceback).
"""

from __future__ import annotations

import argparse
import importlib
import json
import sys
from pathlib import Path
from typing import Callable, Hashable, NoReturn, Sequence

import networkx as nx

import mustpass
from mustpass._argtypes import non_negative_float, positive_int
from mustpass.errors import MustpassError, UnknownNodeError
from mustpass.info import graph_info
from mustpass.scenarios import resolve_graph, scenario_names
from mustpass.search.ordering import ORDERING_NAMES
from mustpass.solvers.dp import SMALL_K
from mustpass.solvers.registry import get_solver, solver_specs

__all__ = ["main"]


class _UsageError(MustpassError):
    pass


def _read(args: argparse.Namespace) -> nx.Graph:
    kwargs = {"weight": args.weight or "weight"}
    if args.directed:
        kwargs["directed"] = True
    if getattr(args, "duplicates", None):
        kwargs["duplicates"] = args.duplicates
    return resolve_graph(args.graph, format=args.format, **kwargs)


def _lookup(G: nx.Graph) -> dict[str, Hashable]:
    return {str(v): v for v in G.nodes}


def _node(ids: dict[str, Hashable], text: str, role: str) -> Hashable:
    try:
        return ids[text]
    except KeyError:
        raise UnknownNodeError(f"{role} {text!r} is not in the graph") from None


def _mandatory(G: nx.Graph, ids: dict[str, Hashable], spec: str, s: Hashable, d: Hashable) -> list[Hashable]:
    spec = spec.strip()
    if spec == "":
        return []
    if spec == "all":
        return [v for v in G.nodes if v != s and v != d]
    if spec == "required":
        if "required" not in G.graph:
            raise _UsageError("--mandatory required: this graph file names no required nodes")
        return [_node(ids, str(v), "required node") for v in G.graph["required"]]
    if spec.startswith("@"):
        path = Path(spec[1:])
        try:
            lines = path.read_text().splitlines()
        except OSError as e:
            raise _UsageError(f"--mandatory {spec}: cannot read {path}: {e.strerror}") from None
        items = [ln.strip() for ln in lines if ln.strip() and not ln.lstrip().startswith("#")]
    else:
        items = [t.strip() for t in spec.split(",") if t.strip()]
    return [_node(ids, t, "mandatory node") for t in items]


def _fmt(x: float | None) -> str:
    if x is None:
        return "-"
    return str(int(x)) if float(x).is_integer() else f"{x:.6g}"


def _summary(sol) -> str:  # noqa: ANN001
    lines = [f"status: {sol.status.value}   solver: {sol.solver}"]
    if sol.solver_reason:
        lines.append(f"  ({sol.solver_reason})")
    if sol.message:
        lines.append(f"note: {sol.message}")
    if sol.path:
        lines.append(f"cost: {_fmt(sol.cost)}   lower bound: {_fmt(sol.lower_bound)}   gap: {sol.gap:.2%}"
                     if sol.gap is not None else f"cost: {_fmt(sol.cost)}   lower bound: {_fmt(sol.lower_bound)}")
        shown = sol.path if len(sol.path) <= 40 else [*sol.path[:20], "...", *sol.path[-19:]]
        lines.append(f"path ({len(sol.path)} nodes): " + " -> ".join(map(str, shown)))
        order = sol.mandatory_order
        if order:
            more = f" ... ({len(order)} in all)" if len(order) > 30 else ""
            lines.append("mandatory order: " + ", ".join(map(str, order[:30])) + more)
    st = sol.stats
    lines.append(f"search: {st.nodes} nodes, {st.backtracks} backtracks, {st.time_s * 1000:.1f} ms")
    return "\n".join(lines)


#: Solver options the ``solve`` flags set, and the flag that sets each (for messages).
_OPTION_FLAGS = {"workers": "--workers", "ordering": "--ordering", "hint": "--ordering gcn",
                 "probe_path": "--probe-path", "inner": "--every-node", "walk_bound": "--walk-bound",
                 "backtrack_limit": "--backtrack-limit"}


def _solve_options(args: argparse.Namespace, G: nx.Graph) -> dict[str, object]:
    """The solver options the flags ask for; a flag the solver does not take is refused."""
    if args.model and args.ordering != "gcn":
        raise _UsageError("--model is only used with --ordering gcn")
    if args.every_node and args.ordering != "gcn":
        raise _UsageError("--every-node needs --solver bnb --ordering gcn")
    # which options, checked against the solver before any is built (a gcn ordering loads torch)
    wanted: dict[str, Callable[[], object]] = {}
    if args.workers is not None:
        wanted["workers"] = lambda: args.workers
    if args.ordering is not None:
        if args.solver == "cpsat":
            if args.ordering != "gcn":
                raise _UsageError("cpsat takes only --ordering gcn (the network's rollout as its hint)")
            wanted["hint"] = lambda: _gcn_ordering(args, G, rollout=True)
        elif args.ordering == "gcn":
            wanted["ordering"] = lambda: _gcn_ordering(args, G, rollout=args.solver != "paper")
        else:
            wanted["ordering"] = lambda: args.ordering  # a built-in ordering by name
    if args.probe_path is not None:
        wanted["probe_path"] = lambda: args.probe_path
    if args.every_node:
        wanted["inner"] = lambda: "ordering"
    if args.walk_bound:
        wanted["walk_bound"] = lambda: True
    if args.backtrack_limit is not None:
        wanted["backtrack_limit"] = lambda: args.backtrack_limit
    if args.solver != "auto":
        spec = get_solver(args.solver)
        for name in wanted:
            if name not in spec.accepted_options:
                raise _UsageError(f"{_OPTION_FLAGS[name]} is not an option of solver {spec.name!r}")
    elif wanted:
        flags = ", ".join(_OPTION_FLAGS[name] for name in wanted)
        raise _UsageError(f"{flags} needs a named --solver (auto may choose a solver that does not take it)")
    return {name: make() for name, make in wanted.items()}


def cmd_solve(args: argparse.Namespace) -> int:
    G = _read(args)
    ids = _lookup(G)
    s = _node(ids, args.start, "start node")
    d = _node(ids, args.end if args.end is not None else args.start, "end node")
    M = _mandatory(G, ids, args.mandatory, s, d)
    if args.plot:
        _check_png(args.plot, "--plot")
    options = _solve_options(args, G)
    if len(M) > SMALL_K and args.solver in ("auto", "dp"):
        # numba's kernels will be needed (dp's sweep; auto may choose any solver): load them before the clock
        # starts. Fewer mandatory nodes: auto takes dp, which then costs every order with numpy, no numba.
        if args.solver == "auto":
            solver_specs()
        importlib.import_module("mustpass.solvers.dp_kernel")
    sol = mustpass.solve(G, s, d, M, solver=args.solver, time_limit=args.time_limit,
                         weight=args.weight or "weight", **options)
    if args.json:
        print(json.dumps(sol.to_dict()), flush=True)
    else:
        print(_summary(sol), flush=True)
    if args.plot:  # after the result is out: a failing plot never loses it
        _plot(G, args.plot, start=s, end=d, mandatory=M, path=sol.path,
              title=f"{G.graph.get('name', '')} {sol.status.value} cost {_fmt(sol.cost)}")
        if not args.json:
            print(f"plot: {args.plot}")
    return 0 if sol.status.has_path else 1


def _plot(G: nx.Graph, out: str | Path, **kwargs: object) -> None:
    from mustpass.plot import plot_walk

    try:
        plot_walk(G, out, **kwargs)
    except OSError as e:
        raise _UsageError(f"cannot write the plot {out}: {e.strerror or e}") from None


def _check_png(path: str, flag: str) -> None:
    if Path(path).suffix.lower() != ".png":
        raise _UsageError(f"{flag} {path}: the plot is a PNG file, name it *.png")


def _gcn_ordering(args: argparse.Namespace, G: nx.Graph, *, rollout: bool):  # noqa: ANN202
    try:
        from mustpass.learn import GCNRolloutOrdering, GCNRootOrdering, load_model
    except ImportError:
        raise _UsageError("--ordering gcn needs PyTorch: pip install -e '.[learn]'") from None
    model = load_model(args.model or "general", G)  # no --model: the shipped general model, any graph
    return GCNRolloutOrdering(model) if rollout else GCNRootOrdering(model)


def cmd_train(args: argparse.Namespace) -> int:
    if Path(args.out).exists() and not Path(args.out).is_dir():  # said before the training, not after
        raise _UsageError(f"--out {args.out}: exists and is not a directory")
    try:
        from mustpass.learn import train
    except ImportError:
        raise _UsageError("mustpass train needs PyTorch: pip install -e '.[learn]'") from None
    if args.threads:
        import torch

        torch.set_num_threads(args.threads)
    if args.general:
        return _train_general(args)
    if len(args.dataset) > 1:
        raise _UsageError(f"a per-graph model trains on one dataset, got {len(args.dataset)}; several dataset "
                          "directories are pooled only with --general")
    model = train(args.dataset[0], args.out, arch=args.arch, loss=args.loss, epochs=args.epochs or 200, lr=args.lr,
                  batch_size=args.batch_size, patience=args.patience or 10, seed=args.seed, max_steps=args.max_steps,
                  lr_decay=args.lr_decay, time_limit=args.time_limit, eval_every=args.eval_every, device=args.device,
                  progress=not args.no_progress)
    m, t = model.meta["metrics"], model.meta["training"]
    print(f"model written to {args.out} ({model.config.arch}, best epoch {t['best_epoch']} of {t['epochs_run']}, "
          f"{t['seconds']:.0f} s)")
    for side in ("val", "test"):
        if m[side].get("count"):
            rules = ", ".join(f"{name} {r[side]['top1']:.4f}" for name, r in m["rules"].items() if side in r)
            print(f"{side} ({m[side]['count']} samples): top-1 {m[side]['top1']:.4f}, label accuracy "
                  f"{m[side]['label']:.4f}, top-3 {m[side]['top3']:.4f}; top-1 of the rules: {rules}")
    for pairs, f in m.get("fresh", {}).items():
        print(f"fresh, {pairs} pairs ({f['model']['count']} instances): top-1 {f['model']['top1']:.4f}, top-3 "
              f"{f['model']['top3']:.4f}; nearest_mandatory {f['nearest_mandatory']['top1']:.4f}, "
              f"towards_end {f['towards_end']['top1']:.4f}")
    return 0


def _train_general(args: argparse.Namespace) -> int:
    """``mustpass train --general``: :func:`mustpass.learn.general.train_general` on a general dataset."""
    from mustpass.learn.general import train_general, training_report

    if args.arch != "mpnn" or args.loss != "set":
        raise _UsageError("--general trains the mpnn with the tie-aware loss: --arch paper and --loss label are "
                          "bound to one graph's node list")
    for d in args.dataset:
        if not Path(d).is_dir():
            raise _UsageError(f"{d}: --general needs a dataset directory from "
                              "`python -m mustpass.learn.general dataset` (graphs.parquet, data.parquet, card.json)")
    kwargs = {k: v for k, v in (("lr", args.lr), ("batch_size", args.batch_size)) if v is not None}
    model = train_general(args.dataset, args.out, epochs=args.epochs or 50, patience=args.patience or 6,
                          seed=args.seed, max_steps=args.max_steps, lr_decay=args.lr_decay, time_limit=args.time_limit,
                          eval_every=args.eval_every, device=args.device, progress=not args.no_progress, **kwargs)
    print("\n".join(training_report(model, args.out)))
    return 0


def cmd_evaluate(args: argparse.Namespace) -> int:
    from mustpass.evaluate import PAPER_SIZES, evaluate, write_tables

    try:
        import mustpass.learn  # noqa: F401
    except ImportError:
        raise _UsageError("mustpass evaluate needs PyTorch: pip install -e '.[learn]'") from None
    if Path(args.out).exists() and not Path(args.out).is_dir():
        raise _UsageError(f"--out {args.out}: exists and is not a directory")
    G = _read(args)
    per = args.per_cardinality or PAPER_SIZES.get(str(G.graph.get("name", "")).lower(), 100)
    evaluate(G, args.model, args.out, per_cardinality=per, time_limit=args.time_limit, seed=args.seed,
             workers=args.workers, probe_path=args.probe_path, backtrack_limit=args.backtrack_limit,
             progress=not args.no_progress)
    cmd = (f"mustpass evaluate {args.graph} --model {args.model} --out {args.out} --per-cardinality {per}"
           + (f" --probe-path {args.probe_path}" if args.probe_path != "follow" else "")
           + (f" --time-limit {args.time_limit:g}" if args.time_limit != 3.0 else "")
           + (f" --backtrack-limit {args.backtrack_limit}" if args.backtrack_limit else ""))
    print(write_tables(args.out, command=cmd))
    print(f"per-instance rows: {Path(args.out) / 'instances.csv'}; plot: {Path(args.out) / 'solved_vs_time.png'}")
    return 0


def cmd_info(args: argparse.Namespace) -> int:
    G = _read(args)
    info = graph_info(G, args.weight or "weight")
    if args.json:
        print(json.dumps(info))
    else:
        width = max(map(len, info))
        for key, val in info.items():
            print(f"{key:<{width}}  {val}")
    return 0


def cmd_plot(args: argparse.Namespace) -> int:
    import re

    G = _read(args)
    name = str(G.graph.get("name") or Path(args.graph).stem)
    out = Path(args.out) if args.out else Path(f"{re.sub(r'[^A-Za-z0-9._-]+', '_', name) or 'graph'}.png")
    _check_png(str(out), "--out")
    _plot(G, out, title=f"{name}: {G.number_of_nodes()} nodes, {G.number_of_edges()} edges")
    print(json.dumps({"plot": str(out)}) if args.json else str(out))
    return 0


def cmd_solvers(args: argparse.Namespace) -> int:
    print(f"{'auto':<8}  pick the fastest prover for the instance size (see docs)")
    for spec in solver_specs():
        print(f"{spec.name:<8}  {spec.description}")
    return 0


class _Parser(argparse.ArgumentParser):
    """Usage errors on one line (``mustpass solve: error: ...``), exit code 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message}\n")


class _OrderingAction(argparse.Action):
    """``--ordering``; warns when it is spelt ``--probe`` (deprecated)."""

    def __call__(self, parser, namespace, values, option_string=None):  # noqa: ANN001
        if option_string == "--probe":
            print("mustpass: warning: --probe is deprecated, use --ordering", file=sys.stderr)
        setattr(namespace, self.dest, values)


def cmd_serve(args: argparse.Namespace) -> int:
    import os

    try:
        from mustpass.service import Limits, serve
    except ImportError as e:
        raise _UsageError(f"mustpass serve needs FastAPI and uvicorn ({e.name} is missing): pip install -e .") from None
    graphs: dict[str, nx.Graph] = {}
    for spec in args.graphs or scenario_names():
        name, eq, path = spec.partition("=")
        if not eq:
            name, path = (spec.strip().lower() if spec.strip().lower() in scenario_names() else Path(spec).stem), spec
        if name in graphs:
            raise _UsageError(f"two graphs would be served as {name!r}: name them with NAME=FILE")
        graphs[name] = _read(argparse.Namespace(graph=path, format=args.format, directed=args.directed,
                                                weight=args.weight))
    token = args.token or os.environ.get("MUSTPASS_TOKEN") or None
    if token is None and args.host not in ("127.0.0.1", "localhost", "::1"):
        print(f"mustpass: warning: serving on {args.host} without a token: anyone who can reach it may use it",
              file=sys.stderr)
    limits = Limits(max_body_bytes=args.max_body_bytes, max_mandatory=args.max_mandatory,
                    max_time_limit=args.max_time_limit, max_missions=args.max_missions, workers=args.workers)
    serve(graphs, host=args.host, port=args.port, token=token, limits=limits, warm=not args.no_warm)
    return 0


#: ``train``'s choices and per-architecture (learning rate, batch size) defaults, as
#: :mod:`mustpass.learn` defines them (a test keeps them equal): spelt out here so
#: that building the parser never imports torch.
ARCHS = ("mpnn", "paper")
LOSSES = ("set", "label")
ARCH_DEFAULTS = {"paper": (1e-4, 32), "mpnn": (1e-3, 128)}


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog="mustpass", description="Shortest walks through mandatory nodes.")
    p.add_argument("--version", action="version", version=f"mustpass {mustpass.__version__}")
    sub = p.add_subparsers(dest="command", required=True)

    def graph_args(q: argparse.ArgumentParser, *, json_flag: bool = True) -> None:
        q.add_argument("graph", help="graph file (GraphML, JSON, CSV, DIMACS .gr, .cnode/.cedge, TSPLIB, .sttsp) "
                       f"or a bundled scenario name ({', '.join(scenario_names())})")
        q.add_argument("--format", help="file format (default: from the extension)")
        q.add_argument("--directed", action="store_true", help="read a CSV edge list as arcs")
        q.add_argument("--weight", default="weight", help="edge weight attribute (default: weight)")
        if json_flag:
            q.add_argument("--json", action="store_true", help="print one JSON object")

    q = sub.add_parser("solve", help="solve one instance")
    graph_args(q)
    q.add_argument("--start", required=True, help="start node id")
    q.add_argument("--end", help="end node id (default: the start, a closed walk)")
    q.add_argument("--mandatory", default="", help="A,B,C | all | required | @FILE (one id a line)")
    q.add_argument("--solver", default="auto", help="solver name (see `mustpass solvers`)")
    q.add_argument("--time-limit", type=non_negative_float, default=None,
                   help="seconds for the whole solve (default: none; the paper solver: 3)")
    q.add_argument("--workers", type=positive_int, default=None, help="search workers (cpsat)")
    q.add_argument("--duplicates", choices=["min", "first"], default=None,
                   help="rule for duplicate edges in edge lists: cheapest (default) or first listed")
    q.add_argument("--plot", help="draw the graph and the walk to this PNG")
    q.add_argument("--ordering", "--probe", dest="ordering", default=None, action=_OrderingAction,
                   choices=(*ORDERING_NAMES, "gcn"),
                   help="order of the search's children: paper (the start's neighbours), bnb (the first "
                        "mandatory node); gcn: the network (also cpsat's hint). --probe is a deprecated alias")
    q.add_argument("--model", help="model directory for --ordering gcn (from `mustpass train`)")
    q.add_argument("--probe-path", choices=("follow", "walk", "dijkstra", "none"), default=None,
                   help="paper: the probe labelled after the root decision: the shortest path on from the chosen "
                        "first node (follow, default), a heuristic walk on from it through the other mandatory "
                        "nodes (walk), the static start-to-end path (dijkstra), or none")
    q.add_argument("--walk-bound", action="store_true",
                   help="paper: bound the cost from the start by the heuristic walk's (branch and bound prunes "
                        "with it before the first walk is found)")
    q.add_argument("--backtrack-limit", type=positive_int, default=None, metavar="N",
                   help="paper: stop after N backtracks as after the time limit (a limit that does not depend on "
                        "the machine's speed)")
    q.add_argument("--every-node", action="store_true",
                   help="bnb with --ordering gcn: the network orders the children of every search node "
                        "(one batched pass before the search), not only the root's")
    q.set_defaults(func=cmd_solve)

    q = sub.add_parser("train", help="train the probe network on a dataset (paper section 5.4)")
    from mustpass._argtypes import positive_float

    q.add_argument("dataset", nargs="+", help="Parquet dataset from `mustpass dataset`; with --general, a directory "
                                              "from `python -m mustpass.learn.general dataset` (several are pooled)")
    q.add_argument("--out", required=True, help="model directory to write")
    q.add_argument("--general", action="store_true",
                   help="train the graph-size-free general model (any graph; mpnn, tie-aware loss) on a general "
                        "dataset of many graphs; --out src/mustpass/learn/models/general replaces the shipped one")
    q.add_argument("--arch", choices=ARCHS, default="mpnn",
                   help="mpnn: message passing with distance features and a per-neighbour head (default); "
                        "paper: the paper's GCN with a |V|-wide output")
    q.add_argument("--loss", choices=LOSSES, default="set",
                   help="set: -log of the probability of the optimal next nodes (default); "
                        "label: the paper's cross-entropy against the one target")
    q.add_argument("--epochs", type=positive_int, default=None, help="most epochs (default 200; --general 50)")
    q.add_argument("--lr", type=positive_float, default=None,
                   help="Adam learning rate (default: " + ", ".join(f"{a} {v[0]:g}" for a, v in ARCH_DEFAULTS.items())
                        + "; the paper's is 1e-4)")
    q.add_argument("--batch-size", type=positive_int, default=None,
                   help="mini-batch size (default: " + ", ".join(f"{a} {v[1]}" for a, v in ARCH_DEFAULTS.items())
                        + "; the paper's is 32)")
    q.add_argument("--lr-decay", type=positive_float, default=1.0, help="learning rate factor after each epoch")
    q.add_argument("--patience", type=positive_int, default=None,
                   help="early stopping: epochs without a better validation top-1 (default 10; --general 6)")
    q.add_argument("--seed", type=int, default=0, help="seed of the weights and the batch order (default 0)")
    q.add_argument("--max-steps", type=positive_int, default=None, help="stop after this many optimiser steps")
    q.add_argument("--eval-every", type=positive_int, default=None,
                   help="also validate every N optimiser steps (default: at the end of each epoch only); patience "
                        "then counts validations")
    q.add_argument("--threads", type=positive_int, default=None, help="torch threads (default: torch's)")
    q.add_argument("--time-limit", type=positive_float, default=None,
                   help="seconds of fitting; training stops after the step that passes it (best validated weights kept)")
    q.add_argument("--device", default="cpu", choices=("cpu", "cuda", "auto"),
                   help="where to train (default cpu; auto: CUDA when available)")
    q.add_argument("--no-progress", action="store_true", help="no progress bar")
    q.set_defaults(func=cmd_train)

    q = sub.add_parser("evaluate", help="reference vs network probing on fresh instances (paper section 6)")
    graph_args(q, json_flag=False)
    q.add_argument("--model", required=True,
                   help="model directory from `mustpass train`, or general: the general model shipped with the package")
    q.add_argument("--out", required=True, help="output directory (resumable)")
    q.add_argument("--per-cardinality", type=positive_int, default=None,
                   help="instances per |M| in 3,5,7,9 (default: the paper's 252 / 552)")
    q.add_argument("--time-limit", type=non_negative_float, default=3.0,
                   help="seconds per solve (paper: 3)")
    q.add_argument("--seed", type=int, default=1, help="seed of the instance draw")
    q.add_argument("--workers", type=positive_int, default=1, help="solver processes (each loads the model)")
    q.add_argument("--probe-path", choices=("follow", "walk", "dijkstra"), default="follow",
                   help="the paper solver's probe after the root decision: the shortest path on from the chosen "
                        "first node (follow, default), a heuristic walk on from it through the other mandatory "
                        "nodes (walk) or the static start-to-end path (dijkstra)")
    q.add_argument("--backtrack-limit", type=positive_int, default=None, metavar="N",
                   help="also stop each paper search after N backtracks: proved counts that do not move with the "
                        "machine's load (give a --time-limit long enough not to bind)")
    q.add_argument("--no-progress", action="store_true", help="no progress bar")
    q.set_defaults(func=cmd_evaluate)

    q = sub.add_parser("info", help="describe a graph file")
    graph_args(q)
    q.set_defaults(func=cmd_info)

    q = sub.add_parser("plot", help="draw a graph with its node ids to PNG")
    graph_args(q)
    q.add_argument("--out", help="output PNG (default: <graph name>.png)")
    q.set_defaults(func=cmd_plot)

    q = sub.add_parser("solvers", help="list the registered solvers")
    q.set_defaults(func=cmd_solvers)

    q = sub.add_parser("serve", help="HTTP JSON service and operator's console over loaded graphs")
    q.add_argument("graphs", nargs="*", metavar="GRAPH",
                   help="scenario names or graph files, served under their name or file stem; NAME=FILE to "
                        "choose the name (default: every bundled scenario)")
    q.add_argument("--format", help="file format of the graph files (default: from the extension)")
    q.add_argument("--directed", action="store_true", help="read CSV edge lists as arcs")
    q.add_argument("--weight", default="weight", help="edge weight attribute (default: weight)")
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
    q.add_argument("--no-warm", action="store_true",
                   help="skip the start-up warm-up (the first requests then pay the one-off costs)")
    q.set_defaults(func=cmd_serve)

    from mustpass.data.cli import add_subcommands  # generate, label, dataset

    add_subcommands(sub)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit code."""
    parser = _parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as e:  # argparse already printed usage and the error
        return int(e.code or 0)
    try:
        return int(args.func(args))
    except MustpassError as e:
        print(f"mustpass: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("mustpass: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
