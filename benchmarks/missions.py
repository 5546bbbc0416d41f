"""Benchmark: the mission engines on the published constrained sets, against OR-Tools routing.

Sets (from ``$MUSTPASS_SHARED/data``, read by :mod:`mustpass.io`):

* ``dumas``, ``langevin``, ``spb``: TSPTW tours (López-Ibáñez & Blum collection), best-known costs;
* ``sop``: TSPLIB sequential ordering, listed optima or intervals (the published value is the
  upper end);
* ``orienteering``: Tsiligirides sets 1-3, best-known scores.

Engines (``--solvers``, default ``dp,bac,cpsat,routing``), each on the same index-based mission
built from the file (legs are the arcs as published, ``inf`` where an arc is missing):

* ``dp``: :func:`mustpass.solvers.missions.dp.solve_mission_dp`;
* ``bac``: :func:`mustpass.solvers.bac.solve_mission`, SCIP branch and cut (the orienteering engine
  for optional waypoints, the windows-and-precedence engine otherwise);
* ``cpsat``: :func:`mustpass.solvers.missions.cpsat.solve_mission_cpsat`, one worker;
* ``routing``: OR-Tools' vehicle-routing library (``pywrapcp``): a time dimension with the windows
  and the service in the transit callback, precedence as ``rank(a) < rank(b)`` on a counting
  dimension, disjunctions with penalties for optional nodes (the reward times a weight above any
  walk's cost), the budget as a distance dimension; guided local search for the whole time
  limit. It proves nothing: its value and gap to the published value are reported.

Each engine runs once, untimed, on the smallest instance of a set before the timed runs (imports,
compilation). Every walk returned is re-evaluated with the float data (``evaluate_order``). Per instance: status,
value, published value, match (``yes``: equal to the published value; ``better`` / ``worse``),
wall seconds and the process's CPU seconds (below the wall time when the run waited for a core). Summary per engine: proved, proved at the published value, median / max seconds, share
proved within 10 s, and the geometric mean of the time ratio to CP-SAT over the instances both
proved.

Run: ``.venv/bin/python benchmarks/missions.py --set sop --max-n 100 --limit 10``. Results go to
``benchmarks/results/missions_<set>.{md,csv}``; ``--quick``: the three smallest instances per set.
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import ROOT, csv_stamp, geometric_mean, markdown_table, median, shared_dir, stamp  # noqa: E402

from mustpass.io import MissionData, read_orienteering, read_sop, read_tsptw  # noqa: E402
from mustpass.solvers.missions.problem import (  # noqa: E402
    MissionProblem,
    MissionResult,
    evaluate_order,
    problem_from_matrix,
)

OUT = ROOT / "benchmarks" / "results"
SETS = ("dumas", "langevin", "spb", "sop", "orienteering")
SOLVERS = ("dp", "bac", "cpsat", "routing")


# --------------------------------------------------------------------------------------
# Instances


def instance_files(data: Path, name: str) -> tuple[list[Path], Callable[[Path], MissionData]]:
    """The files of set ``name`` and their reader."""
    if name in ("dumas", "langevin", "spb"):
        folder = {"dumas": "Dumas", "langevin": "Langevin", "spb": "SolomonPotvinBengio"}[name]
        return sorted((data / "tsptw" / "instances" / folder).glob("*")), read_tsptw
    if name == "sop":
        return sorted((data / "sop").glob("*.sop")), read_sop
    return sorted((data / "orienteering").glob("Tsiligirides_*/*.txt")), read_orienteering


def to_problem(d: MissionData) -> MissionProblem:
    """The index-based mission of ``d`` with direct legs: terminal 0 the start, then the mandatory
    nodes, then the optional ones, the end last (a copy of the start for a tour; virtual when the
    end is open)."""
    kw = d.kwargs
    optional = {v: r for v, r in kw.get("optional", {}).items() if v not in set(d.mandatory)}
    nodes = [d.start, *d.mandatory, *optional, d.end if d.end is not None else None]
    T = len(nodes)
    index = {v: i for i, v in enumerate(nodes[:-1])}
    end_node = d.end if d.end is not None else None
    if end_node is not None and end_node != d.start:
        index[end_node] = T - 1
    G = d.graph
    C = np.full((T, T), np.inf)
    for i, u in enumerate(nodes[:-1]):
        for j, v in enumerate(nodes):
            if v is None:
                C[i, j] = 0.0
            elif u != v and G.has_edge(u, v):
                C[i, j] = float(G[u][v]["weight"])
    np.fill_diagonal(C, 0.0)
    windows: dict[int, tuple[float, float]] = {}
    for v, w in kw.get("time_windows", {}).items():
        if v in index:
            windows[index[v]] = w
        if v == d.start and d.end == d.start:
            windows[T - 1] = w
    service = {index[v]: t for v, t in kw.get("service_time", {}).items() if v in index}
    precedence = [(index[a], index[b]) for a, b in kw.get("precedence", [])]
    return problem_from_matrix(
        C, mandatory=range(1, 1 + len(d.mandatory)), optional={index[v]: r for v, r in optional.items()},
        windows=windows, service=service, precedence=precedence, objective=kw.get("objective", "cost"),
        budget=kw.get("budget"), open_end=d.end is None,
    )


# --------------------------------------------------------------------------------------
# Engines


def run_dp(p: MissionProblem, limit: float) -> MissionResult:
    from mustpass.solvers.missions.dp import solve_mission_dp

    return solve_mission_dp(p, deadline=time.perf_counter() + limit)


def run_bac(p: MissionProblem, limit: float) -> MissionResult:
    from mustpass.solvers.bac import solve_mission

    return solve_mission(p, deadline=time.perf_counter() + limit)


def run_cpsat(p: MissionProblem, limit: float) -> MissionResult:
    from mustpass.solvers.missions.cpsat import solve_mission_cpsat

    return solve_mission_cpsat(p, deadline=time.perf_counter() + limit, workers=1)


def _scale(p: MissionProblem) -> int:
    vals = np.concatenate([p.cost[np.isfinite(p.cost)], p.time[np.isfinite(p.time)], p.reward, p.service,
                           p.earliest[np.isfinite(p.earliest)], p.latest[np.isfinite(p.latest)]])
    for k in range(5):
        if np.allclose(vals * 10**k, np.round(vals * 10**k), rtol=0, atol=1e-6):
            return 10**k
    return 1000


def run_routing(p: MissionProblem, limit: float) -> MissionResult:
    """OR-Tools routing with guided local search for ``limit`` seconds (see the module docstring);
    data scaled to integers conservatively (times and costs up, latest times and budget down)."""
    from ortools.constraint_solver import pywrapcp, routing_enums_pb2

    t0 = time.perf_counter()
    T, end = p.T, p.T - 1
    s = _scale(p)
    up = lambda x: int(math.ceil(x * s - 1e-6))  # noqa: E731
    down = lambda x: int(math.floor(x * s + 1e-6))  # noqa: E731
    served = [v for v in range(T) if v in (0, end) or p.mandatory[v] or p.optional[v]]
    pos = {v: i for i, v in enumerate(served)}
    n = len(served)
    big_arc = 10**12
    cost = np.full((n, n), big_arc, dtype=np.int64)
    tm = np.full((n, n), 0, dtype=np.int64)
    allowed = np.zeros((n, n), dtype=bool)
    for i, u in enumerate(served):
        for j, v in enumerate(served):
            if u == v:
                cost[i, j] = 0
                continue
            if math.isfinite(p.cost[u, v]) and math.isfinite(p.time[u, v]):
                cost[i, j] = up(p.cost[u, v])
                tm[i, j] = up(p.time[u, v]) + (up(p.service[u]) if u != end else 0)
                allowed[i, j] = True
    manager = pywrapcp.RoutingIndexManager(n, 1, [pos[0]], [pos[end]])
    routing = pywrapcp.RoutingModel(manager)
    node = manager.IndexToNode
    cost_cb = routing.RegisterTransitCallback(lambda a, b: int(cost[node(a), node(b)]))
    if p.objective != "arrival":
        routing.SetArcCostEvaluatorOfAllVehicles(cost_cb)
    solver = routing.solver()
    for i in range(n):
        idx = manager.NodeToIndex(i) if i != pos[end] else None
        if idx is None or routing.IsEnd(idx):
            continue
        for j in range(n):
            if i != j and not allowed[i, j] and j != pos[0]:
                jdx = routing.End(0) if j == pos[end] else manager.NodeToIndex(j)
                routing.NextVar(idx).RemoveValue(jdx)
    timed = p.objective == "arrival" or bool(np.isfinite(p.earliest).any() or np.isfinite(p.latest).any())
    if timed:
        finite = [x for x in np.concatenate([p.earliest, p.latest]) if math.isfinite(x)]
        horizon = int(max([0, *[up(x) for x in finite]]) + tm.max() * n + 1)
        time_cb = routing.RegisterTransitCallback(lambda a, b: int(tm[node(a), node(b)]))
        routing.AddDimension(time_cb, horizon, horizon, False, "time")
        dim = routing.GetDimensionOrDie("time")
        for v in served:
            idx = routing.Start(0) if v == 0 else routing.End(0) if v == end else manager.NodeToIndex(pos[v])
            lo = max(up(p.earliest[v]) if math.isfinite(p.earliest[v]) else 0,
                     up(p.start_time) if v == 0 else 0)
            hi = down(p.latest[v]) if math.isfinite(p.latest[v]) else horizon
            if lo > hi:
                return MissionResult("unknown", message=f"terminal {v} has an empty window",
                                     extra={"seconds": time.perf_counter() - t0})
            dim.CumulVar(idx).SetRange(lo, hi)
        if p.objective == "arrival":
            routing.AddVariableMinimizedByFinalizer(dim.CumulVar(routing.End(0)))
            dim.SetSpanCostCoefficientForAllVehicles(1)
    if p.precedence:
        one = routing.RegisterTransitCallback(lambda a, b: 1)
        routing.AddDimension(one, 0, n + 1, True, "rank")
        rank = routing.GetDimensionOrDie("rank")
        for a, b in p.precedence:
            if a == 0 or a == b:
                continue
            ia, ib = manager.NodeToIndex(pos[a]), manager.NodeToIndex(pos[b])
            solver.Add(rank.CumulVar(ia) < rank.CumulVar(ib))
    if p.budget is not None:
        routing.AddDimension(cost_cb, 0, max(down(p.budget), 0), True, "budget")
    total = int(cost[allowed].sum()) + 1 if allowed.any() else 1
    weight = total if p.objective == "reward" else 1
    for v in np.flatnonzero(p.optional):
        routing.AddDisjunction([manager.NodeToIndex(pos[int(v)])], int(round(p.reward[v] * s)) * weight)
    # a mandatory node may be dropped at a penalty above any walk, so that a first solution exists
    # under tight windows (the usual OR-Tools device); a walk that drops one is reported as such
    drop = total * (1 + int(round(float(p.reward.sum()) * s)) * weight)
    for v in np.flatnonzero(p.mandatory):
        routing.AddDisjunction([manager.NodeToIndex(pos[int(v)])], drop)
    params = pywrapcp.DefaultRoutingSearchParameters()
    params.local_search_metaheuristic = routing_enums_pb2.LocalSearchMetaheuristic.GUIDED_LOCAL_SEARCH
    params.time_limit.FromMilliseconds(max(int((limit - (time.perf_counter() - t0)) * 1000), 100))
    sol = routing.SolveWithParameters(params)
    extra = {"seconds": time.perf_counter() - t0, "scale": s}
    if sol is None:
        return MissionResult("unknown", message=f"routing status {routing.status()}", extra=extra)
    order = []
    idx = routing.Start(0)
    while True:
        order.append(served[node(idx)])
        if routing.IsEnd(idx):
            break
        idx = sol.Value(routing.NextVar(idx))
    check = evaluate_order(p, order)
    if not check.feasible:
        return MissionResult("unknown", message=f"routing's walk fails: {check.reason}", extra=extra)
    return MissionResult("feasible", order=order, value=check.value, extra=extra)


ENGINES = {"dp": run_dp, "bac": run_bac, "cpsat": run_cpsat, "routing": run_routing}


# --------------------------------------------------------------------------------------
# Reporting


def match(value: float | None, published: float | None, objective: str) -> str:
    if value is None or published is None:
        return "-"
    if abs(value - published) <= 0.006 + 1e-9 * abs(published):  # the lists give two decimals
        return "yes"
    better = value > published if objective == "reward" else value < published
    return "better" if better else "worse"


def gap(value: float | None, published: float | None, objective: str) -> str:
    if value is None or not published:
        return "-"
    g = (published - value) / published if objective == "reward" else (value - published) / published
    return f"{100 * g:.2f} %" if abs(g) >= 5e-5 else "0.00 %"


def fmt(x: float | None) -> str:
    if x is None:
        return "-"
    return f"{x:.0f}" if float(x).is_integer() else f"{x:.2f}"


def summary(rows: list[dict[str, Any]], solvers: list[str], fast: float = 10.0) -> list[list[object]]:
    by = {(r["instance"], r["solver"]): r for r in rows}
    names = sorted({r["instance"] for r in rows})
    out = []
    for sv in solvers:
        mine = [by[n, sv] for n in names if (n, sv) in by]
        if not mine:
            continue
        proved = [r for r in mine if r["status"] in ("optimal", "infeasible")]
        at_pub = [r for r in mine if r["status"] == "optimal" and r["match"] == "yes"]
        secs = [r["seconds"] for r in mine]
        within = sum(1 for r in proved if r["seconds"] <= fast)
        if sv == "cpsat":
            ratio = "1"
        else:
            pairs = [(by[n, sv]["seconds"], by[n, "cpsat"]["seconds"]) for n in names
                     if (n, sv) in by and (n, "cpsat") in by
                     and by[n, sv]["status"] in ("optimal", "infeasible")
                     and by[n, "cpsat"]["status"] in ("optimal", "infeasible")]
            gm = geometric_mean(max(a, 1e-4) / max(b, 1e-4) for a, b in pairs)
            ratio = "-" if not pairs else f"{gm:.3g} ({len(pairs)})"
        matched = sum(1 for r in mine if r["match"] == "yes")
        out.append([sv, len(mine), len(proved), len(at_pub), matched, f"{median(secs):.2f}", f"{max(secs):.2f}",
                    f"{100 * within / len(mine):.0f} %", ratio])
    return out


def write(name: str, rows: list[dict[str, Any]], solvers: list[str], args: argparse.Namespace, line: str) -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    cols = ["instance", "n", "solver", "status", "value", "published", "match", "gap", "seconds", "cpu_seconds",
            "message"]
    with open(OUT / f"missions_{name}.csv", "w", newline="") as f:
        f.write(csv_stamp(line))
        w = csv.DictWriter(f, fieldnames=cols, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            value = None if r["value"] is None else round(r["value"], 6)
            w.writerow({**r, "value": value, "seconds": f"{r['seconds']:.3f}", "cpu_seconds": f"{r['cpu']:.3f}"})
    head = ["engine", "instances", "proved", "proved at published", "equal to published", "median s", "max s",
            f"proved within 10 s", "time / CP-SAT at equal proofs (pairs)"]
    table = markdown_table(["instance", "n", "engine", "status", "value", "published", "match", "gap", "s", "cpu s"],
                           [[r["instance"], r["n"], r["solver"], r["status"], fmt(r["value"]), fmt(r["published"]),
                             r["match"], r["gap"], f"{r['seconds']:.2f}", f"{r['cpu']:.2f}"] for r in rows],
                           align=["l", "r", "l", "l", "r", "r", "l", "r", "r", "r"])
    wall, cpu = sum(r["seconds"] for r in rows), sum(r["cpu"] for r in rows)
    share = f"The process had {cpu:.0f} s of CPU time over {wall:.0f} s of wall time in the timed runs " \
            f"({100 * cpu / wall:.0f} %; every engine runs on one thread, so below 100 % the seconds are " \
            "inflated by time spent waiting for a core).\n\n" if wall > 0 else ""
    text = (f"{line}\n\n# Missions: {name}\n\nTime limit {args.limit:g} s per instance and engine"
            f"{f', instances up to {args.max_n} nodes' if args.max_n else ''}"
            f"{', quick selection' if args.quick else ''}. Routing proves nothing: its gap is to the published "
            "value.\n\n" + share
            + markdown_table(head, summary(rows, solvers), align=["l"] + ["r"] * 8)
            + "\n\n## Per instance\n\n" + table + "\n")
    (OUT / f"missions_{name}.md").write_text(text)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--set", dest="sets", action="append", choices=SETS,
                    help="a published set (repeatable; default: all)")
    ap.add_argument("--limit", type=float, default=60.0, help="seconds per instance and engine (default 60)")
    ap.add_argument("--max-n", type=int, default=None, help="skip instances of more nodes")
    ap.add_argument("--quick", action="store_true", help="the three smallest instances per set")
    ap.add_argument("--solvers", default=",".join(SOLVERS), help="comma-separated: dp, bac, cpsat, routing")
    args = ap.parse_args(argv)
    solvers = [s.strip() for s in args.solvers.split(",") if s.strip()]
    unknown = [s for s in solvers if s not in ENGINES]
    if unknown:
        ap.error(f"unknown solver(s) {', '.join(unknown)}; known: {', '.join(ENGINES)}")
    data = shared_dir()
    if data is None or not (data / "data").is_dir():
        print("shared data not found (set MUSTPASS_SHARED)", file=sys.stderr)
        return 1
    data = data / "data"
    line = stamp(None if argv is None else "python benchmarks/missions.py " + " ".join(argv))
    from tqdm import tqdm

    for name in args.sets or SETS:
        files, reader = instance_files(data, name)
        loaded = []
        for f in files:
            d = reader(f)
            n = d.graph.number_of_nodes()
            if args.max_n is None or n <= args.max_n:
                loaded.append((n, d))
        loaded.sort(key=lambda x: (x[0], x[1].name))
        if args.quick:
            loaded = loaded[:3]
        if loaded:  # compile and import outside the clock: each engine once on the smallest instance
            warm = to_problem(loaded[0][1])
            for sv in solvers:
                try:
                    ENGINES[sv](warm, min(args.limit, 2.0))
                except Exception:  # noqa: BLE001 - reported on the timed run
                    pass
        rows: list[dict[str, Any]] = []
        bar = tqdm(total=len(loaded) * len(solvers), desc=name, unit="run")
        for n, d in loaded:
            p = to_problem(d)
            obj = p.objective
            for sv in solvers:
                bar.set_postfix_str(f"{d.name} {sv}")
                t, c = time.perf_counter(), time.process_time()
                try:
                    r = ENGINES[sv](p, args.limit)
                except Exception as exc:  # noqa: BLE001 - a failing engine is a row, not the end of the run
                    r = MissionResult("error", message=f"{type(exc).__name__}: {exc}")
                secs, cpu = time.perf_counter() - t, time.process_time() - c
                rows.append({"instance": d.name, "n": n, "solver": sv, "status": r.status, "value": r.value,
                             "published": d.published, "match": match(r.value, d.published, obj),
                             "gap": gap(r.value, d.published, obj), "seconds": secs, "cpu": cpu,
                             "message": r.message.replace("\n", " ")[:200]})
                bar.update(1)
        bar.close()
        write(name, rows, solvers, args, line)
        print(markdown_table(["engine", "instances", "proved", "at published", "equal", "median s", "max s",
                              "within 10 s", "ratio to cpsat"], summary(rows, solvers)))
        print(f"-> {OUT / f'missions_{name}.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
