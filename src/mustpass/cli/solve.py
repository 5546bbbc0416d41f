"""``mustpass solve``: one instance, a summary or one JSON object, an optional plot."""

from __future__ import annotations

import argparse
import importlib
import json
import sys
from pathlib import Path
from typing import Any, Callable, Hashable

import networkx as nx

import mustpass
from mustpass.cli._argtypes import non_negative_float, positive_int
from mustpass.cli._common import UsageError, check_png, graph_args, plot, read_graph
from mustpass.errors import UnknownNodeError
from mustpass.search.ordering import ORDERING_NAMES
from mustpass.solvers.dp import SMALL_K
from mustpass.solvers.registry import get_solver, solver_specs

__all__ = ["register", "cmd_solve"]


def _lookup(G: nx.Graph) -> dict[str, Hashable]:
    return {str(v): v for v in G.nodes}


def _node(ids: dict[str, Hashable], text: str, role: str) -> Hashable:
    try:
        return ids[text]
    except KeyError:
        raise UnknownNodeError(f"{role} {text!r} is not in the graph") from None


def _mandatory(G: nx.Graph, ids: dict[str, Hashable], spec: str, s: Hashable, d: Hashable) -> list[Hashable]:
    """The nodes ``--mandatory`` names: ``A,B,C``, ``all``, ``required`` or ``@FILE``."""
    spec = (spec or "").strip()
    if spec == "":
        return []
    if spec == "all":
        return [v for v in G.nodes if v != s and v != d]
    if spec == "required":
        if "required" not in G.graph:
            raise UsageError("--mandatory required: this graph file names no required nodes")
        return [_node(ids, str(v), "required node") for v in G.graph["required"]]
    if spec.startswith("@"):
        path = Path(spec[1:])
        try:
            lines = path.read_text().splitlines()
        except OSError as e:
            raise UsageError(f"--mandatory {spec}: cannot read {path}: {e.strerror}") from None
        items = [ln.strip() for ln in lines if ln.strip() and not ln.lstrip().startswith("#")]
    else:
        items = [t.strip() for t in spec.split(",") if t.strip()]
    return [_node(ids, t, "mandatory node") for t in items]


def _fmt(x: float | None) -> str:
    if x is None:
        return "-"
    return str(int(x)) if float(x).is_integer() else f"{x:.6g}"


def _summary(sol: mustpass.Solution) -> str:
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
        raise UsageError("--model is only used with --ordering gcn")
    if args.every_node and args.ordering != "gcn":
        raise UsageError("--every-node needs --solver bnb --ordering gcn")
    # which options, checked against the solver before any is built (a gcn ordering loads torch)
    wanted: dict[str, Callable[[], object]] = {}
    if args.workers is not None:
        wanted["workers"] = lambda: args.workers
    if args.ordering is not None:
        if args.solver == "cpsat":
            if args.ordering != "gcn":
                raise UsageError("cpsat takes only --ordering gcn (the network's rollout as its hint)")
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
                raise UsageError(f"{_OPTION_FLAGS[name]} is not an option of solver {spec.name!r}")
    elif wanted:
        flags = ", ".join(_OPTION_FLAGS[name] for name in wanted)
        raise UsageError(f"{flags} needs a named --solver (auto may choose a solver that does not take it)")
    return {name: make() for name, make in wanted.items()}


def _gcn_ordering(args: argparse.Namespace, G: nx.Graph, *, rollout: bool) -> Any:
    try:
        from mustpass.learn import GCNRolloutOrdering, GCNRootOrdering, load_model
    except ImportError:
        raise UsageError("--ordering gcn needs PyTorch: pip install -e '.[learn]'") from None
    model = load_model(args.model or "general", G)  # no --model: the shipped general model, any graph
    return GCNRolloutOrdering(model) if rollout else GCNRootOrdering(model)


def _mission(args: argparse.Namespace, ids: dict[str, Hashable]) -> dict[str, Any]:
    """The mission keywords of :func:`mustpass.solve` that the flags give (node ids mapped)."""
    from mustpass.io import read_optional, read_precedence, read_service_times, read_time_windows

    def node(text: str, flag: str) -> Hashable:
        return _node(ids, text, f"{flag}: node")

    kw: dict[str, Any] = {}
    if args.time_windows:
        kw["time_windows"] = {node(v, "--time-windows"): w for v, w in read_time_windows(args.time_windows).items()}
    if args.service_time:
        kw["service_time"] = {node(v, "--service-time"): t
                              for v, t in read_service_times(args.service_time).items()}
    if args.precedence:
        kw["precedence"] = [(node(a, "--precedence"), node(b, "--precedence"))
                            for a, b in read_precedence(args.precedence)]
    if args.optional:
        kw["optional"] = {node(v, "--optional"): r for v, r in read_optional(args.optional).items()}
    if args.start_time is not None:
        kw["start_time"] = args.start_time
    if args.objective is not None:
        kw["objective"] = args.objective
    if args.budget is not None:
        kw["budget"] = args.budget
    if args.legs is not None:
        kw["legs"] = args.legs
    return kw


def _schedule(sol: mustpass.Solution) -> list[str]:
    """The summary's lines for a mission: the objective and the schedule."""
    lines = [f"objective ({sol.objective_kind}): {_fmt(sol.objective)}   bound: {_fmt(sol.objective_bound)}"]
    if sol.schedule:
        lines.append("schedule: node  position  arrival  start  departure")
        last = len(sol.schedule) - 1
        for i, e in enumerate(sol.schedule[:40]):
            role = "  (end)" if i == last else ""
            lines.append(f"  {e['node']}  {e['index']}  {_fmt(e['arrival'])}  {_fmt(e['start'])}  "
                         f"{_fmt(e['departure'])}{role}")
        if len(sol.schedule) > 40:
            lines.append(f"  ... ({len(sol.schedule)} entries in all)")
    return lines


#: The published constrained formats ``--format`` reads as a whole mission (graph, ends, constraints).
MISSION_FORMATS = ("tsptw", "sop", "orienteering")


def _mission_file(args: argparse.Namespace) -> Any:
    """The :class:`~mustpass.io.MissionData` of a ``--format tsptw|sop|orienteering`` file."""
    from mustpass import io

    reader = {"tsptw": io.read_tsptw, "sop": io.read_sop, "orienteering": io.read_orienteering}[args.format]
    for flag, given in (("--start", args.start), ("--end", args.end), ("--mandatory", args.mandatory or None)):
        if given is not None:
            raise UsageError(f"{flag}: a --format {args.format} file names its own start, end and waypoints")
    return reader(args.graph)


def cmd_solve(args: argparse.Namespace) -> int:
    data = None
    if args.format in MISSION_FORMATS:
        data = _mission_file(args)
        G, s, d, M = data.graph, data.start, data.end, list(data.mandatory)
        ids = _lookup(G)
    else:
        if args.start is None:
            raise UsageError("--start is required (the start node id)")
        G = read_graph(args)
        ids = _lookup(G)
        s = _node(ids, args.start, "start node")
        if args.end == "any" and "any" not in ids:
            d = None  # an open end
        else:
            d = _node(ids, args.end if args.end is not None else args.start, "end node")
        M = _mandatory(G, ids, args.mandatory, s, d)
    mission = {**(data.kwargs if data is not None else {}), **_mission(args, ids)}
    if args.plot:
        check_png(args.plot, "--plot")
    options = _solve_options(args, G)
    if mission or d is None:
        # the mission engine's numba kernels load at its import: before the clock starts
        importlib.import_module("mustpass.solvers.missions.dp")
    if len(M) > SMALL_K and args.solver in ("auto", "dp"):
        # numba's kernels will be needed (dp's sweep; auto may choose any solver): load them before the clock
        # starts. Fewer mandatory nodes: auto takes dp, which then costs every order with numpy, no numba.
        if args.solver == "auto":
            solver_specs()
        importlib.import_module("mustpass.solvers.dp_kernel")
    sol = mustpass.solve(G, s, d, M, solver=args.solver, time_limit=args.time_limit,
                         weight=args.weight or "weight", **mission, **options)
    if args.json:
        print(json.dumps(sol.to_dict()), flush=True)
    else:
        print(_summary(sol), flush=True)
        if sol.mission is not None and sol.status.has_path:
            print("\n".join(_schedule(sol)), flush=True)
        if data is not None and data.published is not None:
            print(f"published value: {_fmt(data.published)}", flush=True)
    if args.plot:  # after the result is out: a failing plot never loses it
        plot(G, args.plot, start=s, end=d, mandatory=M, path=sol.path,
             title=f"{G.graph.get('name', '')} {sol.status.value} cost {_fmt(sol.cost)}")
        if not args.json:
            print(f"plot: {args.plot}")
    return 0 if sol.status.has_path else 1


class _OrderingAction(argparse.Action):
    """``--ordering``; warns when it is spelt ``--probe`` (deprecated)."""

    def __call__(self, parser, namespace, values, option_string=None):  # noqa: ANN001, ANN204
        if option_string == "--probe":
            print("mustpass: warning: --probe is deprecated, use --ordering", file=sys.stderr)
        setattr(namespace, self.dest, values)


def register(sub: Any) -> None:
    """Add ``solve`` to an argparse sub-parsers object."""
    q = sub.add_parser("solve", help="solve one instance")
    graph_args(q)
    q.add_argument("--start", help="start node id (required, except for --format tsptw|sop|orienteering files, "
                                   "which name their own start, end and waypoints)")
    q.add_argument("--end", help="end node id (default: the start, a closed walk); any: an open end, the walk "
                                 "ends at its last served waypoint")
    q.add_argument("--mandatory", default=None, help="A,B,C | all | required | @FILE (one id a line)")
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
    m = q.add_argument_group("mission constraints (see the docs' CLI page)")
    m.add_argument("--time-windows", metavar="FILE", help="CSV node,earliest,latest: service starts in the window")
    m.add_argument("--service-time", metavar="FILE", help="CSV node,time: time served before leaving")
    m.add_argument("--precedence", metavar="FILE", help="CSV a,b lines: if b is served, a is served before it")
    m.add_argument("--optional", metavar="FILE", help="CSV node,reward lines: waypoints the walk may serve")
    m.add_argument("--start-time", type=non_negative_float, default=None, metavar="T",
                   help="departure time from the start (default 0)")
    m.add_argument("--objective", choices=("cost", "arrival", "reward"), default=None,
                   help="cost (default; plus unserved rewards), arrival (time at the end), reward (maximised "
                        "within --budget)")
    m.add_argument("--budget", type=non_negative_float, default=None, metavar="B",
                   help="the walk's cost may not exceed B")
    m.add_argument("--legs", choices=("shortest", "direct"), default=None,
                   help="shortest (default): legs are cheapest paths; direct: a leg is the single arc (tours)")
    q.set_defaults(func=cmd_solve)
