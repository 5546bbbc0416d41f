"""Missions with time windows on walk instances (cheapest-path legs), and replanning with them.

For each graph (the two scenarios; the Rome road graph from ``$MUSTPASS_SHARED`` when present)
and each ``|M|``, ``--trials`` random instances ``(s, d, M)``. Windows are planted around one
random order of ``M``: its arrival times ``a_m`` along cheapest legs from ``s``, and a window
``[a_m - w / 2, a_m + w / 2]`` with ``w`` a share of the walk's length (``--widths``; ``none``
is the bare instance), so every mission is feasible and the narrow ones bind. Every instance is
solved by ``mustpass.solve`` (``auto``) and, at ``|M| <= --cpsat-max``, by ``solver="cpsat"``
(1 worker) as the peer, with ``--limit`` seconds each; the objective values of the proved
answers must agree. Then the vehicle drives to the first served waypoint and finds the next
edge of its walk blocked: ``Planner.block`` + ``Planner.replan`` is timed with the windows and
without them.

Medians over the instances; ratios of medians in the same run::

    .venv/bin/python benchmarks/missions_walks.py
    .venv/bin/python benchmarks/missions_walks.py --quick
"""

from __future__ import annotations

import argparse
import math
import random
import statistics
import sys
from pathlib import Path

import networkx as nx

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import ROOT, markdown_table, stamp, timed, walk_graphs  # noqa: E402

import mustpass  # noqa: E402


def _planted(G: nx.Graph, s, d, M: list, width: float, rng: random.Random) -> dict:
    """Windows of width ``width`` x the walk's length around one random order's arrivals."""
    order = rng.sample(M, len(M))
    t, here, arrival = 0.0, s, {}
    for m in order:
        t += nx.shortest_path_length(G, here, m, weight="weight")
        arrival[m] = t
        here = m
    t += nx.shortest_path_length(G, here, d, weight="weight")
    w = width * max(t, 1.0)
    return {m: (max(0.0, a - w / 2), a + w / 2) for m, a in arrival.items()}


def _instance(G: nx.Graph, k: int, rng: random.Random) -> tuple:
    nodes = list(G.nodes)
    while True:
        s, d, *M = rng.sample(nodes, k + 2)
        if all(nx.has_path(G, s, m) and nx.has_path(G, m, d) for m in M):
            return s, d, M


def run(args: argparse.Namespace) -> tuple[list[list], list[list]]:
    rows, replans = [], []
    widths = args.widths
    for name, G in walk_graphs(args.quick).items():
        cg = mustpass.compile_graph(G)
        ks = [k for k in args.ks if k + 2 <= G.number_of_nodes()]
        for k in ks:
            rng = random.Random(f"{name}-{k}")
            cases = [_instance(G, k, rng) for _ in range(args.trials)]
            for width in widths:
                times, peer, proved, peer_proved, agree = [], [], 0, 0, 0
                rep_w, rep_bare = [], []
                for s, d, M in cases:
                    tw = None if width == "none" else _planted(G, s, d, M, float(width), rng)
                    kw = {} if tw is None else {"time_windows": tw}
                    dt, sol = timed(lambda: mustpass.solve(cg, s, d, M, time_limit=args.limit, **kw))
                    times.append(dt)
                    proved += sol.status is mustpass.Status.OPTIMAL
                    if k <= args.cpsat_max and tw is not None:
                        dp_, ref = timed(lambda: mustpass.solve(cg, s, d, M, solver="cpsat", workers=1,
                                                                time_limit=args.limit, **kw))
                        peer.append(dp_)
                        peer_proved += ref.status is mustpass.Status.OPTIMAL
                        if ref.status is mustpass.Status.OPTIMAL and sol.status is mustpass.Status.OPTIMAL:
                            if not math.isclose(ref.objective, sol.objective, rel_tol=1e-9, abs_tol=1e-9):
                                raise SystemExit(f"disagreement on {name} {s} {d} {M}: {sol.objective} vs "
                                                 f"{ref.objective}")
                            agree += 1
                    if sol.status is mustpass.Status.OPTIMAL and sol.served and len(sol.path) > 2:
                        at = next((e["index"] for e in sol.schedule if e["node"] == sol.served[0]), 0)
                        at = min(at, len(sol.path) - 2)
                        u, v = sol.path[at], sol.path[at + 1]
                        planner = mustpass.Planner(cg)
                        plan = planner.solve(s, d, M, **kw)
                        bare_planner = mustpass.Planner(cg)
                        bare = bare_planner.solve(s, d, M)
                        if len(plan.path) > at + 1 and plan.path[at] == u and plan.path[at + 1] == v:
                            def replan(p=planner, pl=plan):
                                p.block(u, v)
                                return p.replan(pl, at=at, time_limit=args.limit)
                            rep_w.append(timed(replan)[0])
                        if len(bare.path) > 1:
                            b = min(at, len(bare.path) - 2)
                            bu, bv = bare.path[b], bare.path[b + 1]

                            def replan_bare(p=bare_planner, pl=bare, b=b, bu=bu, bv=bv):
                                p.block(bu, bv)
                                return p.replan(pl, at=b, time_limit=args.limit)
                            rep_bare.append(timed(replan_bare)[0])
                med = statistics.median(times)
                pmed = statistics.median(peer) if peer else math.nan
                rows.append([name, k, width, len(cases), proved, f"{1000 * med:.2f}",
                             f"{1000 * max(times):.1f}", peer_proved if peer else "-",
                             f"{1000 * pmed:.2f}" if peer else "-", f"{pmed / med:.1f}" if peer else "-",
                             agree if peer else "-"])
                if rep_w and rep_bare:
                    a, b = statistics.median(rep_w), statistics.median(rep_bare)
                    replans.append([name, k, width, len(rep_w), f"{1000 * a:.2f}", f"{1000 * b:.2f}", f"{a / b:.2f}"])
                print(" | ".join(map(str, rows[-1])), flush=True)
    return rows, replans


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--ks", type=int, nargs="+", default=[10, 20, 40])
    p.add_argument("--widths", nargs="+", default=["none", "1.0", "0.3", "0.1", "0.03"])
    p.add_argument("--trials", type=int, default=30)
    p.add_argument("--limit", type=float, default=10.0, help="seconds per solve")
    p.add_argument("--cpsat-max", type=int, default=20, help="largest |M| for the CP-SAT peer")
    p.add_argument("--quick", action="store_true", help="scenarios only, |M| = 10, 5 trials")
    p.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "missions_walks.md"))
    args = p.parse_args(argv)
    if args.quick:
        args.ks, args.trials = [10], 5
    header = stamp()
    mustpass.warm_up()  # imports and numba kernels, before any clock starts
    rows, replans = run(args)
    text = [
        header,
        "",
        "# Missions with time windows on walk instances",
        "",
        f"{args.trials} instances per graph and number of mandatory nodes; windows planted around one random order's arrivals, of "
        f"width a share of that walk's length (`none`: the bare instance); {args.limit:g} s per solve, "
        "after `mustpass.warm_up()` (imports and numba kernels). "
        "`auto` is `mustpass.solve`; the peer is `solver=\"cpsat\"` with 1 worker; `agree`: instances both proved, "
        "at the same objective (a disagreement stops the run).",
        "",
        markdown_table(["graph", "mandatory", "width", "instances", "auto proved", "auto median ms", "auto max ms",
                        "cpsat proved", "cpsat median ms", "cpsat / auto", "agree"], rows),
        "",
        "Replanning after a blocked edge at the first served waypoint (`Planner.block` + `replan`), with the "
        "windows and without them (the bare mission), medians:",
        "",
        markdown_table(["graph", "mandatory", "width", "replans", "with windows ms", "bare ms", "ratio"], replans),
        "",
    ]
    Path(args.out).write_text("\n".join(text))
    print("\n".join(text))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
