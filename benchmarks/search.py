"""Benchmarks for the search engines. Sections, each printing a table:

* ``geo``: |M| = 20, 25, 30, 40 on random geometric graphs of 1,000 nodes; median
  time to a proved optimum for bnb, ilp and cpsat (one worker) on the same
  instances, with the ratio CP-SAT / best.
* ``sttsp``: the 30 Steiner TSP instances of ``../shared/data/sttsp`` (closed walk
  from the first required node through all required nodes); proved value and time
  against the best published walk length (LKH-3's tours; rome99 read with its
  first-listed duplicate rule, as LKH-3 does).
* ``tsplib``: every symmetric TSPLIB instance up to 100 cities and every ATSP
  instance up to 70 nodes (``--max-tsp``, ``--max-atsp``), proved against the
  published optimum.

``--solvers bac ilp cpsat`` runs those solvers side by side on ``sttsp`` and
``tsplib`` (CP-SAT with one worker), with a summary per solver.
* ``paper``: the paper's planner on random 15- and 22-node terrain-like graphs,
  |M| = 0..10, 3 s time-out: proved share and backtracks per cardinality (to set
  beside the paper's Table 1).

Run: ``.venv/bin/python benchmarks/search.py [geo] [sttsp] [tsplib] [paper] [--limit 60]``.
Results go to ``benchmarks/results/search_<section>.md`` (and ``.csv``; ``--out DIR``
elsewhere). ``--quick``: ``geo`` at |M| = 20 and ``paper``, 2 seeds each, 10 s limit.
"""

from __future__ import annotations

import argparse
import csv
import math
import re
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import ROOT, command, csv_stamp, markdown_table, median, read_csv, shared_dir, stamp  # noqa: E402

import mustpass  # noqa: E402
from mustpass.random_graphs import random_geometric, random_instance  # noqa: E402

OUT = ROOT / "benchmarks" / "results"


def _solve(cg, s, d, M, solver, limit, **opts):
    t = time.perf_counter()
    sol = mustpass.solve(cg, s, d, M, solver=solver, time_limit=limit, **opts)
    return time.perf_counter() - t, sol


def _warm(solvers):
    """The one-off costs (imports, numba kernels) paid before any timed solve."""
    named = [s for s in solvers if s != "auto"]
    mustpass.warm_up(*named) if len(named) == len(solvers) else mustpass.warm_up()


def _write(name, text, rows, args):
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / f"search_{name}.md").write_text(text)
    if rows:
        with open(out / f"search_{name}.csv", "w", newline="") as f:
            f.write(csv_stamp(args.head))
            w = csv.DictWriter(f, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
    print(text, flush=True)


def _header(args):
    return f"{args.head}\n\n"


def section_geo(args):
    solvers = [s for s in ("bnb", "ilp", "cpsat") if s in mustpass.solver_names()]
    if args.from_csv:  # re-make the table from a previous run's per-instance rows
        rows = [dict(r, k=int(r["k"]), seed=int(r["seed"]), time_s=float(r["time_s"]))
                for r in read_csv(Path(args.out) / "search_geo.csv")]
        args.ks = sorted({r["k"] for r in rows})
        args.seeds = len({r["seed"] for r in rows})
        return _geo_table(rows, solvers, args)
    G = random_geometric(1000, seed=1000)
    cg = mustpass.compile_graph(G)
    rows = []
    mustpass.solve(cg, *random_instance(G, 8, seed=0), solver="bnb")  # JIT warm-up
    for k in args.ks:
        for seed in range(args.seeds):
            s, d, M = random_instance(G, k, seed=10_000 + 100 * k + seed)
            costs = {}
            for name in solvers:
                opts = {"workers": 1} if name == "cpsat" else {}
                t, sol = _solve(cg, s, d, M, name, args.limit, **opts)
                if sol.status.value == "optimal":
                    costs[name] = sol.cost
                rows.append({"k": k, "seed": seed, "solver": name, "status": sol.status.value,
                             "cost": sol.cost, "time_s": round(t, 4), "nodes": sol.stats.nodes})
                print(f"  k={k} seed={seed} {name:5s} {sol.status.value:8s} {t:8.3f} s", flush=True)
            if len(set(costs.values())) > 1:
                raise SystemExit(f"solvers disagree at k={k} seed={seed}: {costs}")
    _geo_table(rows, solvers, args)


def _geo_table(rows, solvers, args):
    table = []
    for k in args.ks:
        rs = [r for r in rows if r["k"] == k]
        times = {s: [r["time_s"] if r["status"] == "optimal" else math.inf for r in rs if r["solver"] == s]
                 for s in solvers}
        proved = {s: sum(r["status"] == "optimal" for r in rs if r["solver"] == s) for s in solvers}
        med = {s: median(times[s]) for s in solvers}
        best, who = min((m, s) for s, m in med.items() if s != "cpsat")
        if "cpsat" not in med:
            ratio = "-"
        elif math.isfinite(med["cpsat"]):
            ratio = f"{med['cpsat'] / best:.0f}x ({who})"
        else:
            ratio = f">{args.limit / best:.0f}x ({who})"
        table.append([k, len(times[solvers[0]]),
                      *(f"{med[s]:.3f}" if math.isfinite(med[s]) else f">{args.limit:g}" for s in solvers),
                      *(f"{proved[s]}/{len(times[s])}" for s in solvers), ratio])
    hdr = ["|M|", "inst", *(f"{s} median s" for s in solvers), *(f"{s} proved" for s in solvers), "CP-SAT / best"]
    text = _header(args)
    text += ("Random geometric graph, 1,000 nodes (seed 1000); median wall time to a proved optimum "
             "(closure included; an unproved instance counts as the limit; CP-SAT with one worker).\n\n")
    _write("geo", text + markdown_table(hdr, table) + "\n", rows, args)


def _sttsp_best(shared: Path) -> dict[str, int]:
    best: dict[str, int] = {}
    for p in (shared / "data/sttsp/TOURS").glob("*.tour"):
        m = re.match(r"(.+?)\.\d+\.\d+\.(\d+)\.tour$", p.name)
        if m:
            best[m.group(1)] = min(best.get(m.group(1), 1 << 62), int(m.group(2)))
    return best


def _opts(name):
    return {"workers": 1} if name == "cpsat" else {}


def _peer_tables(rows, names, solvers, args, within):
    """Per instance: one status / cost / time group per solver; then per solver the
    share proved at the published value, the median and largest time."""
    by = {(r["instance"], r["solver_asked"]): r for r in rows}
    table = []
    for name in names:
        line = [name, by[(name, solvers[0])]["size"], by[(name, solvers[0])]["published"]]
        for sv in solvers:
            r = by[(name, sv)]
            line += [r["status"], "-" if r["cost"] is None else int(r["cost"]), f"{r['time_s']:.2f}"]
        table.append(line)
    hdr = ["instance", "size", "published", *(f"{sv} {h}" for sv in solvers for h in ("status", "cost", "s"))]
    summary = []
    for sv in solvers:
        rs = [by[(n, sv)] for n in names]
        ok = [r for r in rs if r["match"]]
        ts = [r["time_s"] if r["match"] else math.inf for r in rs]
        summary.append([sv, f"{len(ok)}/{len(rs)}", f"{median(ts):.2f}" if math.isfinite(median(ts)) else f">{args.limit:g}",
                        f"{max(ts):.2f}" if math.isfinite(max(ts)) else f">{args.limit:g}",
                        f"{sum(t <= within for t in ts)}/{len(rs)}"])
    shdr = ["solver", "proved at the published value", "median s", "max s", f"proved within {within:g} s"]
    return markdown_table(shdr, summary) + "\n\n" + markdown_table(hdr, table) + "\n"


def section_sttsp(args):
    shared = shared_dir()
    if shared is None:
        print("shared data not found: skipping sttsp")
        return
    best = _sttsp_best(shared)
    files = sorted((shared / "data/sttsp/INSTANCES").glob("*.sttsp"),
                   key=lambda p: (p.stat().st_size, p.name))
    solvers = args.solvers or [args.solver]
    _warm(solvers)
    rows = []
    for p in files:
        name = p.stem
        dup = "first" if name.startswith("rome99") else "min"
        G = mustpass.read_graph(p, duplicates=dup)
        req = G.graph["required"]
        s = req[0]
        pub = best.get(name)
        for sv in solvers:
            t, sol = _solve(G, s, s, req, sv, args.limit, **_opts(sv))
            rows.append({"instance": name, "nodes": G.number_of_nodes(), "size": len(req), "solver_asked": sv,
                         "status": sol.status.value, "cost": sol.cost, "bound": sol.lower_bound, "published": pub,
                         "match": sol.status.value == "optimal" and sol.cost == pub, "time_s": round(t, 3),
                         "solver": sol.solver})
            print(f"  {name} {sv} {sol.status.value} {sol.cost} vs {pub} in {t:.2f} s", flush=True)
    text = _header(args)
    text += ("Closed walk from the first required node through all required nodes (size: required nodes), "
             f"limit {args.limit:g} s each, solvers {', '.join(solvers)} in the same run (cpsat with one "
             "worker), each warmed up first (`mustpass.warm_up`: imports and numba kernels); a time counts when "
             "the status is optimal at the published value. rome99 read with duplicates='first'.\n\n")
    _write("sttsp", text + _peer_tables(rows, [p.stem for p in files], solvers, args, 20.0), rows, args)


def section_tsplib(args):
    shared = shared_dir()
    if shared is None:
        print("shared data not found: skipping tsplib")
        return
    with open(shared / "data/tsplib/optimal_values_saved_instances.csv") as f:
        meta = list(csv.DictReader(f))
    todo = [r for r in meta if (r["kind"] == "TSP" and int(r["dimension"]) <= args.max_tsp)
            or (r["kind"] == "ATSP" and int(r["dimension"]) <= args.max_atsp)]
    todo.sort(key=lambda r: (r["kind"], int(r["dimension"]), r["name"]))
    solvers = args.solvers or [args.solver]
    _warm(solvers)
    rows = []
    for r in todo:
        sub = "tsp" if r["kind"] == "TSP" else "atsp"
        G = mustpass.read_graph(shared / f"data/tsplib/{sub}/{r['name']}.{sub}")
        nodes = list(G.nodes)
        pub = int(r["published_optimum"])
        for sv in solvers:
            t, sol = _solve(G, nodes[0], nodes[0], nodes[1:], sv, args.limit, **_opts(sv))
            # a walk may beat the tour where the matrix breaks the triangle inequality
            match = sol.status.value == "optimal" and sol.cost is not None and sol.cost <= pub
            rows.append({"instance": r["name"], "kind": r["kind"], "size": len(nodes), "solver_asked": sv,
                         "status": sol.status.value, "cost": sol.cost, "bound": sol.lower_bound, "published": pub,
                         "match": match, "time_s": round(t, 3), "solver": sol.solver})
            print(f"  {r['name']} {sv} {sol.status.value} {sol.cost} vs {pub} in {t:.2f} s", flush=True)
    text = _header(args)
    text += (f"Tour = closed walk from node 1 through all nodes (size: nodes); symmetric files up to "
             f"{args.max_tsp} cities, ATSP up to {args.max_atsp}; limit {args.limit:g} s each, solvers "
             f"{', '.join(solvers)} in the same run (cpsat with one worker), each warmed up first "
             "(`mustpass.warm_up`); proved = optimal at the published "
             "value or below it (a walk may beat the tour where the matrix breaks the triangle inequality).\n\n")
    _write("tsplib", text + _peer_tables(rows, [r["name"] for r in todo], solvers, args, 10.0), rows, args)


def section_paper(args):
    rows, table = [], []
    ks = list(range(0, 11))
    for n in (15, 22):
        G = random_geometric(n, seed=n, mean_degree=3.5)
        cg = mustpass.compile_graph(G)
        for k in ks:
            proved, bts, ts = 0, [], []
            for seed in range(args.seeds):
                s, d, M = random_instance(G, k, seed=1000 * k + seed)
                t, sol = _solve(cg, s, d, M, "paper", 3.0)
                if sol.status.value == "optimal":
                    proved += 1
                    bts.append(sol.stats.backtracks)
                    ts.append(t)
                rows.append({"n": n, "k": k, "seed": seed, "status": sol.status.value,
                             "backtracks": sol.stats.backtracks, "time_s": round(t, 4)})
            table.append([n, k, args.seeds, proved, f"{proved / args.seeds:.0%}",
                          f"{np.mean(bts):.0f}" if bts else "-", f"{np.mean(ts) * 1000:.0f}" if ts else "-"])
            print(f"  n={n} k={k}: {proved}/{args.seeds}", flush=True)
    hdr = ["nodes", "|M|", "instances", "proved", "share", "mean backtracks (proved)", "mean ms (proved)"]
    text = _header(args)
    text += "The paper's CP planner (Dijkstra probe, 3 s time-out) on random terrain-like graphs.\n\n"
    _write("paper", text + markdown_table(hdr, table) + "\n", rows, args)


SECTIONS = {"geo": section_geo, "sttsp": section_sttsp, "tsplib": section_tsplib, "paper": section_paper}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sections", nargs="*", metavar="SECTION",
                    help="geo, sttsp, tsplib, paper (default: all four; geo and paper with --quick)")
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--limit", type=float, default=60.0)
    ap.add_argument("--solver", default="auto", help="solver for sttsp and tsplib")
    ap.add_argument("--solvers", nargs="+", default=None, metavar="NAME",
                    help="sttsp and tsplib: these solvers side by side in one run (e.g. bac ilp cpsat)")
    ap.add_argument("--max-tsp", type=int, default=100, help="tsplib: symmetric files up to this many cities")
    ap.add_argument("--max-atsp", type=int, default=70, help="tsplib: ATSP files up to this many nodes")
    ap.add_argument("--ks", type=int, nargs="*", default=[20, 25, 30, 40])
    ap.add_argument("--from-csv", action="store_true", help="geo: re-make the table from the last run's CSV")
    ap.add_argument("--quick", action="store_true", help="geo at |M| = 20 and paper, 2 seeds, 10 s limit")
    ap.add_argument("--out", default=str(OUT), help="folder of the result files (default benchmarks/results)")
    args = ap.parse_args(argv)
    if not args.sections:
        args.sections = ["geo", "paper"] if args.quick else list(SECTIONS)
    unknown = [s for s in args.sections if s not in SECTIONS]
    if unknown:
        ap.error(f"unknown section(s) {', '.join(unknown)}: choose among {', '.join(SECTIONS)}")
    if args.quick:
        args.seeds, args.ks, args.limit = min(args.seeds, 2), [20], min(args.limit, 10.0)
    args.head = stamp(None if argv is None else command([__file__, *argv]))
    for sec in args.sections:
        SECTIONS[sec](args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
