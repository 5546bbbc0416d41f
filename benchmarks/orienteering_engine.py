"""Benchmark: the orienteering engine against CP-SAT's mission engine on the Tsiligirides sets.

Both engines see the same index-based mission (``to_problem`` of ``benchmarks/missions.py``: direct
legs, terminal 0 the start, the end last) for each of the 49 published instances (sets 1-3, 21-33
points), one after the other, with the same limit:

* ``orienteering``: :func:`mustpass.solvers.missions.orienteering.solve_orienteering`;
* ``cpsat``: :func:`mustpass.solvers.missions.cpsat.solve_mission_cpsat`, one worker.

Each engine runs once, untimed, on the smallest instance first (imports, numba kernels). Every walk
is re-evaluated with the float data (``evaluate_order``). Per instance: status, value, best-known
score, wall and CPU seconds of each engine. Summary per engine: proved, proved at the best-known
score, median and max wall seconds (``--repeat N``: the fastest of N runs); and, over the instances both proved, the median and the
geometric mean of CP-SAT's time over the engine's (wall, and CPU).

Run: ``nice -n 10 env NUMBA_NUM_THREADS=1 OMP_NUM_THREADS=1 .venv/bin/python
benchmarks/orienteering_engine.py --limit 10`` (``--only 1_budget_30,3_budget_060``: a few instances).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import geometric_mean, markdown_table, shared_dir
from missions import instance_files, to_problem

from mustpass.solvers.missions.problem import (
    MissionProblem,
    MissionResult,
    evaluate_order,
)


def run_orienteering(p: MissionProblem, limit: float) -> MissionResult:
    from mustpass.solvers.missions.orienteering import solve_orienteering

    return solve_orienteering(p, deadline=time.perf_counter() + limit)


def run_cpsat(p: MissionProblem, limit: float) -> MissionResult:
    from mustpass.solvers.missions.cpsat import solve_mission_cpsat

    return solve_mission_cpsat(p, deadline=time.perf_counter() + limit, workers=1)


ENGINES: dict[str, Callable[[MissionProblem, float], MissionResult]] = {
    "orienteering": run_orienteering, "cpsat": run_cpsat}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--limit", type=float, default=10.0, help="seconds per instance and engine (default 10)")
    ap.add_argument("--repeat", type=int, default=1, help="runs per instance and engine; the fastest is kept")
    ap.add_argument("--only", default="", help="comma-separated name fragments of the instances to run")
    args = ap.parse_args(argv)
    data = shared_dir()
    if data is None or not (data / "data" / "orienteering").is_dir():
        print("shared data not found (set MUSTPASS_SHARED)", file=sys.stderr)
        return 1
    files, reader = instance_files(data / "data", "orienteering")
    loaded = [reader(f) for f in files]
    if args.only:
        keys = [k for k in args.only.split(",") if k]
        loaded = [d for d in loaded if any(k in d.name for k in keys)]
    loaded.sort(key=lambda d: (d.graph.number_of_nodes(), d.name))
    if not loaded:
        print("no instance matches", file=sys.stderr)
        return 1
    warm = to_problem(loaded[0])
    for run in ENGINES.values():
        run(warm, 2.0)
    rows: list[dict[str, Any]] = []
    for d in loaded:
        p = to_problem(d)
        row: dict[str, Any] = {"instance": d.name, "n": d.graph.number_of_nodes(), "published": d.published}
        for name, run in ENGINES.items():
            for _ in range(max(1, args.repeat)):
                t, c = time.perf_counter(), time.process_time()
                r = run(p, args.limit)
                wall, cpu = time.perf_counter() - t, time.process_time() - c
                status = r.status
                if r.order is not None:
                    check = evaluate_order(p, r.order)
                    if not check.feasible or check.value != r.value:
                        status = "wrong"
                if name not in row or wall < row[name]["wall"] or status == "wrong":
                    row[name] = {"status": status, "value": r.value, "wall": wall, "cpu": cpu}
                if status == "wrong":
                    break
        rows.append(row)
        print(f"{d.name}: " + ", ".join(f"{k} {row[k]['status']} {row[k]['value']} {row[k]['wall']:.3f} s"
                                        for k in ENGINES), flush=True)

    def proved(row: dict[str, Any], k: str) -> bool:
        return row[k]["status"] == "optimal"

    table = [[r["instance"], r["n"], r["published"]]
             + [x for k in ENGINES for x in (r[k]["status"], r[k]["value"], f"{r[k]['wall']:.3f}", f"{r[k]['cpu']:.3f}")]
             for r in rows]
    heads = ["instance", "n", "best known"] + [f"{k} {w}" for k in ENGINES for w in ("status", "value", "s", "cpu s")]
    print()
    print(markdown_table(heads, table))
    both = [r for r in rows if all(proved(r, k) for k in ENGINES)]
    summary = []
    for k in ENGINES:
        walls = [r[k]["wall"] for r in rows]
        at = sum(proved(r, k) and r[k]["value"] == r["published"] for r in rows)
        if k == "cpsat" or not both:
            ratio = "-"
        else:
            rw = [r["cpsat"]["wall"] / r[k]["wall"] for r in both]
            rc = [r["cpsat"]["cpu"] / max(r[k]["cpu"], 1e-6) for r in both]
            ratio = (f"wall: median {statistics.median(rw):.1f}x, geo mean {geometric_mean(rw):.1f}x; "
                     f"cpu: median {statistics.median(rc):.1f}x, geo mean {geometric_mean(rc):.1f}x")
        summary.append([k, len(rows), sum(proved(r, k) for r in rows), at,
                        f"{statistics.median(walls):.3f}", f"{max(walls):.3f}",
                        f"{statistics.median([r[k]['cpu'] for r in rows]):.3f}",
                        sum(proved(r, k) and r[k]["wall"] <= 10.0 for r in rows), ratio])
    print()
    print(markdown_table(["engine", "instances", "proved", "at best known", "median s", "max s", "median cpu s",
                          "proved within 10 s", f"cpsat time / engine time ({len(both)} both proved)"], summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
