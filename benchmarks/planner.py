"""Replanning with mustpass.Planner against a fresh mustpass.solve, and the cold start.

For each graph, ``--trials`` random missions (start, end, |M| mandatory nodes). Each
is planned once; then the vehicle, at a random step ``i`` of its walk, finds the edge
``(path[i], path[i+1])`` blocked:

* **replan**: ``planner.block(u, v)`` and ``planner.replan(sol, at=i)`` (timed together);
* **fresh**: ``mustpass.solve(H, path[i], end, rest)`` on the networkx graph ``H``
  with that edge removed (what a caller without a planner runs; compiling included),
  and the same on ``compile_graph(H)`` compiled beforehand (the closure and the
  solve alone);
* **same start**: ``block`` and ``solve`` of the whole mission again (the rows of the
  mission's own terminals are all cached).

Every replan's cost is checked against the fresh solve. Medians over the trials;
ratios of medians in the same run. ``--cold`` also times ``mustpass solve exploration
--start 0 --end 21 --mandatory 3,5,9 --json`` in fresh processes (wall and
``stats.time_s``) and profiles where the first solve of a process spends its time.

    .venv/bin/python benchmarks/planner.py --cold
"""

from __future__ import annotations

import argparse
import json
import math
import random
import statistics
import subprocess
import sys
import time
from pathlib import Path

import networkx as nx

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import ROOT, command, markdown_table, shared_dir, stamp  # noqa: E402

import mustpass  # noqa: E402
from mustpass.graph import induced_subgraph  # noqa: E402


def graphs(k_scenarios: int, k_cal: int) -> list[tuple[str, nx.Graph, int]]:
    out = [(name, mustpass.scenario(name), k_scenarios) for name in ("maneuver", "exploration")]
    sh = shared_dir()
    path = sh / "data/roads/li_spatial/cal.cnode" if sh is not None else None
    if path is not None and path.exists():
        G = mustpass.read_graph(path)
        out.append(("cal", induced_subgraph(G, max(nx.connected_components(G), key=len)), k_cal))
    else:
        print("shared data not found (MUSTPASS_SHARED): skipping the cal road graph")
    return out


def run_graph(name: str, G: nx.Graph, k: int, trials: int, seed: int) -> dict:
    rng = random.Random(seed)
    nodes = list(G)
    cg = mustpass.compile_graph(G)
    t = {"replan": [], "same": [], "fresh": [], "fresh_cg": []}
    repaired, computed, agree, done, warm = [], [], 0, 0, 3
    while done < trials:
        s, d, *M = rng.sample(nodes, k + 2)
        planner = mustpass.Planner(cg)
        sol = planner.solve(s, d, M)
        if len(sol.path) < 2:
            continue
        i = rng.randrange(len(sol.path) - 1)
        u, v = sol.path[i], sol.path[i + 1]
        rest = [m for m in sol.mandatory_order if m not in set(sol.path[: i + 1])]
        same = mustpass.Planner(cg)
        same.solve(s, d, M)

        t0 = time.perf_counter()
        planner.block(u, v)
        new = planner.replan(sol, at=i)
        t_replan = time.perf_counter() - t0

        t0 = time.perf_counter()
        same.block(u, v)
        again = same.solve(s, d, M)
        t_same = time.perf_counter() - t0

        H = G.copy()
        H.remove_edge(u, v)
        t0 = time.perf_counter()
        fresh = mustpass.solve(H, u, d, rest)
        t_fresh = time.perf_counter() - t0
        cH = mustpass.compile_graph(H)
        t0 = time.perf_counter()
        mustpass.solve(cH, u, d, rest)
        t_fresh_cg = time.perf_counter() - t0
        whole = mustpass.solve(cH, s, d, M)

        if warm:  # the first rounds load numba's kernels and warm the caches
            warm -= 1
            continue
        done += 1
        t["replan"].append(t_replan)
        t["same"].append(t_same)
        t["fresh"].append(t_fresh)
        t["fresh_cg"].append(t_fresh_cg)
        repaired.append(new.stats.extra["rows_repaired"])
        computed.append(new.stats.extra["rows_computed"])
        same_cost = lambda a, b: (a is None and b is None) or (a is not None and b is not None  # noqa: E731
                                                                and math.isclose(a, b, rel_tol=1e-9))
        agree += same_cost(new.cost, fresh.cost) and same_cost(again.cost, whole.cost)
    med = {key: statistics.median(v) for key, v in t.items()}
    return {"graph": name, "n": G.number_of_nodes(), "k": k, "trials": trials, **med,
            "repaired": statistics.mean(repaired), "computed": statistics.mean(computed), "agree": agree}


def cold(runs: int) -> dict:
    cmd = [str(Path(sys.executable).with_name("mustpass")), "solve", "exploration", "--start", "0", "--end", "21",
           "--mandatory", "3,5,9", "--json"]
    walls, times = [], []
    for _ in range(runs):
        t0 = time.perf_counter()
        out = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout
        walls.append(time.perf_counter() - t0)
        times.append(json.loads(out)["stats"]["time_s"])
    probe = r"""
import json, sys, time
t0 = time.perf_counter()
import mustpass
t1 = time.perf_counter()
G = mustpass.scenario("exploration")
t2 = time.perf_counter()
s1 = mustpass.solve(G, "0", "21", ["3", "5", "9"])   # auto -> dp, every order costed with numpy
t3 = time.perf_counter()
numba_first = "numba" in sys.modules
s2 = mustpass.solve(G, "0", "21", ["3", "5", "9"])
import mustpass.cli
t4 = time.perf_counter()
mustpass.cli._parser()              # the CLI's parser, built for every command
t5 = time.perf_counter()
from mustpass.solvers.registry import solver_specs
solver_specs()                      # what a query of more than 6 mandatory nodes adds: every solver module
import mustpass.solvers.dp_kernel   # and dp's numba sweep (numba's start-up included)
t6 = time.perf_counter()
print(json.dumps({"import_mustpass": t1 - t0, "scenario": t2 - t1, "first_solve": t3 - t2,
                  "second_solve": s2.stats.time_s, "parser": t5 - t4, "large_query_extra": t6 - t5,
                  "numba_in_first_solve": numba_first, "parser_imports_torch": "torch" in sys.modules}))
"""
    parts = [json.loads(subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                                       check=True).stdout) for _ in range(3)]
    return {"wall": statistics.median(walls), "time_s": statistics.median(times), "runs": runs,
            "walls": walls, "times": times,
            "parts": {key: statistics.median(p[key] for p in parts) for key in parts[0]},
            "torch": any(p["parser_imports_torch"] for p in parts),
            "numba": any(p["numba_in_first_solve"] for p in parts)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=50, help="missions per graph (median over them)")
    ap.add_argument("--k", type=int, default=8, help="mandatory nodes on the scenarios")
    ap.add_argument("--k-cal", type=int, default=10, help="mandatory nodes on cal")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--cold", action="store_true", help="also time the CLI's cold start")
    ap.add_argument("--cold-runs", type=int, default=5)
    ap.add_argument("--graphs", nargs="*", default=None, help="only these graphs (default: all)")
    ap.add_argument("--quick", action="store_true", help="a short run: 5 missions on each scenario (no cal), 2 cold runs")
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "planner.md"))
    args = ap.parse_args(argv)
    if args.quick:
        args.trials, args.cold_runs = min(args.trials, 5), min(args.cold_runs, 2)
        args.graphs = args.graphs or ["maneuver", "exploration"]
    head = stamp(None if argv is None else command([__file__, *argv]))
    rows = [run_graph(name, G, k, args.trials, args.seed) for name, G, k in graphs(args.k, args.k_cal)
            if args.graphs is None or name in args.graphs]

    def ms(x: float) -> str:
        return f"{1000 * x:.3f}" if x < 0.01 else f"{1000 * x:.1f}"

    table = markdown_table(
        ["graph", "nodes", "|M|", "trials", "replan ms", "fresh solve(G) ms", "fresh / replan",
         "fresh solve(compiled) ms", "compiled / replan", "same-start replan ms", "rows repaired / computed",
         "costs agree"],
        [[r["graph"], r["n"], r["k"], r["trials"], ms(r["replan"]), ms(r["fresh"]), f"{r['fresh'] / r['replan']:.1f}x",
          ms(r["fresh_cg"]), f"{r['fresh_cg'] / r['replan']:.1f}x", ms(r["same"]),
          f"{r['repaired']:.1f} / {r['computed']:.1f}", f"{r['agree']}/{r['trials']}"] for r in rows])
    cmd = "python benchmarks/planner.py" + (" --cold" if args.cold else "")
    text = [head, "", f"# Replanning after a block: `{cmd}`", "",
            f"Medians over {args.trials} missions a graph; "
            "replan = `block` + `replan(sol, at=i)` from the vehicle's step; fresh = `mustpass.solve` from the same "
            "step on the changed graph.", "", table, ""]
    print("\n".join(text))
    if args.cold:
        c = cold(args.cold_runs)
        p = c["parts"]
        lines = ["## Cold start: `mustpass solve exploration --start 0 --end 21 --mandatory 3,5,9 --json`", "",
                 f"Fresh process, median of {c['runs']}: wall **{c['wall']:.2f} s**, first solve `stats.time_s` "
                 f"**{1000 * c['time_s']:.0f} ms** (runs: wall {', '.join(f'{w:.2f}' for w in c['walls'])} s; "
                 f"time_s {', '.join(f'{1000 * x:.0f}' for x in c['times'])} ms).", "",
                 "Where it goes (fresh processes, median of 3):", "",
                 markdown_table(["step", "s"], [
                     ["`import mustpass` (numpy, scipy.sparse.csgraph, networkx)", f"{p['import_mustpass']:.3f}"],
                     ["`mustpass.scenario('exploration')`", f"{p['scenario']:.3f}"],
                     ["first solve: `auto` takes `dp`, which costs every order with numpy (numba "
                      + ("imported" if c["numba"] else "not imported") + ")", f"{p['first_solve']:.3f}"],
                     ["a second solve", f"{p['second_solve']:.4f}"],
                     ["the CLI builds its parser" + (" (imports torch, for `train`'s choices)" if c["torch"] else ""),
                      f"{p['parser']:.3f}"],
                     ["not paid here: what a query of more than 6 mandatory nodes adds before its clock (every "
                      "solver module, numba and dp's sweep kernel)", f"{p['large_query_extra']:.3f}"],
                 ]), ""]
        print("\n".join(lines))
        text += lines
    Path(args.out).write_text("\n".join(text))
    print(f"written: {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
