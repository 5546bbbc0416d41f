"""Benchmark: the branch-and-cut mission engine on the Solomon-Potvin-Bengio TSPTW set and the TSPLIB
SOP set, beside the label-setting engine's figures in the result files.

The instances and the index-based missions are those of ``benchmarks/missions.py`` (direct legs; SOP
instances of at most ``--max-n`` nodes). Each instance runs once with
:func:`mustpass.solvers.missions.bc.solve_mission_bc` under a deadline of ``--limit`` seconds; its walk
is re-evaluated with ``evaluate_order``. Per instance: status, value, published value, match, wall and
CPU seconds, the engine that gave the proof (``dp``: the first short label-setting run; ``bc``: SCIP),
and the dp row of ``benchmarks/results/missions_<set>.csv``.

Run: ``.venv/bin/python benchmarks/missions_bc.py --set spb --limit 60``. Results go to
``benchmarks/results/missions_bc_<set>.{md,csv}``.
"""

from __future__ import annotations

import argparse
import csv
import sys
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import ROOT, csv_stamp, markdown_table, median, shared_dir, stamp
from missions import fmt, gap, instance_files, match, to_problem

from mustpass.solvers.missions.problem import evaluate_order

OUT = ROOT / "benchmarks" / "results"


def dp_rows(name: str) -> dict[str, dict[str, str]]:
    """The dp rows of ``missions_<name>.csv`` by instance."""
    path = OUT / f"missions_{name}.csv"
    if not path.exists():
        return {}
    lines = [ln for ln in path.read_text().splitlines() if not ln.startswith("#")]
    return {r["instance"]: r for r in csv.DictReader(lines) if r["solver"] == "dp"}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--set", dest="sets", action="append", choices=("spb", "sop"), help="spb or sop (repeatable)")
    ap.add_argument("--limit", type=float, default=60.0, help="seconds per instance (default 60)")
    ap.add_argument("--max-n", type=int, default=100, help="skip SOP instances of more nodes (default 100)")
    ap.add_argument("--only", default="", help="comma-separated instance names")
    ap.add_argument("--warm", default="dp", choices=("dp", "none"), help="the engine's first walk")
    args = ap.parse_args(argv)
    data = shared_dir()
    if data is None or not (data / "data").is_dir():
        print("shared data not found (set MUSTPASS_SHARED)", file=sys.stderr)
        return 1
    from mustpass.solvers.missions.bc import solve_mission_bc

    line = stamp(None if argv is None else "python benchmarks/missions_bc.py " + " ".join(argv))
    only = {s for s in args.only.split(",") if s}
    for name in args.sets or ("spb", "sop"):
        files, reader = instance_files(data / "data", name)
        loaded = []
        for f in files:
            d = reader(f)
            n = d.graph.number_of_nodes()
            if (name != "sop" or n <= args.max_n) and (not only or d.name in only):
                loaded.append((n, d))
        loaded.sort(key=lambda x: (x[0], x[1].name))
        if loaded:
            solve_mission_bc(to_problem(loaded[0][1]), deadline=time.perf_counter() + 2.0, warm=args.warm)
        dp = dp_rows(name)
        rows: list[dict[str, Any]] = []
        for n, d in loaded:
            p = to_problem(d)
            t, c = time.perf_counter(), time.process_time()
            r = solve_mission_bc(p, deadline=time.perf_counter() + args.limit, warm=args.warm)
            secs, cpu = time.perf_counter() - t, time.process_time() - c
            if r.order is not None:
                assert evaluate_order(p, r.order).feasible
            single = d.graph.graph.get("published_status", "single_value_listed") == "single_value_listed"
            q = dp.get(d.name, {})
            row = {"instance": d.name, "n": n, "status": r.status, "value": r.value,
                   "bound": r.bound, "published": d.published, "single": single,
                   "match": match(r.value, d.published, "cost"), "gap": gap(r.value, d.published, "cost"),
                   "seconds": secs, "cpu": cpu, "proof": r.extra.get("proof", "-"),
                   "nodes": r.extra.get("tree_nodes", 0), "dp_status": q.get("status", "-"),
                   "dp_seconds": q.get("seconds", "-")}
            rows.append(row)
            print(f"{d.name:16s} n={n:3d} {r.status:9s} {fmt(r.value):>9s} pub {fmt(d.published):>9s} "
                  f"{row['match']:6s} {secs:6.2f}s cpu {cpu:6.2f} proof {row['proof']} nodes {row['nodes']} "
                  f"| dp {row['dp_status']} {row['dp_seconds']}", flush=True)
        write(name, rows, args, line)
    return 0


def write(name: str, rows: list[dict[str, Any]], args: argparse.Namespace, line: str) -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    cols = ["instance", "n", "status", "value", "bound", "published", "single", "match", "gap", "seconds",
            "cpu_seconds", "proof", "nodes", "dp_status", "dp_seconds"]
    with open(OUT / f"missions_bc_{name}.csv", "w", newline="") as f:
        f.write(csv_stamp(line))
        w = csv.DictWriter(f, fieldnames=cols, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({**r, "seconds": f"{r['seconds']:.3f}", "cpu_seconds": f"{r['cpu']:.3f}"})
    proved = [r for r in rows if r["status"] in ("optimal", "infeasible")]
    at_pub = [r for r in proved if r["match"] == "yes"]
    single = [r for r in rows if r["single"]]
    single_at = [r for r in single if r["status"] == "optimal" and r["match"] == "yes"]
    dp_proved = sum(1 for r in rows if r["dp_status"] in ("optimal", "infeasible"))
    head = ["engine", "instances", "proved", "proved at published", "single listed value: proved at it",
            "median s", "max s", "median cpu s", "max cpu s"]
    summary = [["bc", len(rows), len(proved), len(at_pub), f"{len(single_at)} / {len(single)}",
                f"{median([r['seconds'] for r in rows]):.2f}", f"{max(r['seconds'] for r in rows):.2f}",
                f"{median([r['cpu'] for r in rows]):.2f}", f"{max(r['cpu'] for r in rows):.2f}"]]
    table = markdown_table(
        ["instance", "n", "status", "value", "bound", "published", "match", "s", "cpu s", "proof", "nodes",
         "dp status", "dp s"],
        [[r["instance"], r["n"], r["status"], fmt(r["value"]), fmt(r["bound"]), fmt(r["published"]), r["match"],
          f"{r['seconds']:.2f}", f"{r['cpu']:.2f}", r["proof"], r["nodes"], r["dp_status"], r["dp_seconds"]]
         for r in rows],
        align=["l", "r", "l", "r", "r", "r", "l", "r", "r", "l", "r", "l", "r"])
    text = (f"{line}\n\n# Missions: branch and cut on {name}\n\nTime limit {args.limit:g} s per instance"
            f"{f', SOP instances up to {args.max_n} nodes' if name == 'sop' else ''}; first walk: {args.warm}. "
            f"The dp columns are the label-setting engine's rows of `missions_{name}.md` ({dp_proved} proved "
            "there, at its own time limit).\n\n"
            + markdown_table(head, summary, align=["l"] + ["r"] * 8) + "\n\n## Per instance\n\n" + table + "\n")
    (OUT / f"missions_bc_{name}.md").write_text(text)


if __name__ == "__main__":
    sys.exit(main())
