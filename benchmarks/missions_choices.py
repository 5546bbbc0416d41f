"""Missions with choices on walk instances: optional waypoints with rewards, open and fixed ends.

For each graph (the two scenarios; the Rome road graph from ``$MUSTPASS_SHARED`` when present),
each ``|M|`` (``--ks``) and each number of optional waypoints (``--optionals``), ``--trials``
random instances ``(s, d, M, O)`` with integer rewards. Two objectives:

* ``cost`` (prize-collecting): minimise the walk's cost plus the rewards left unserved. A reward
  is drawn in ``[0, 2 x r]`` with ``r`` the median distance from the start to the waypoints, so
  that some are worth the detour and some are not;
* ``reward`` (orienteering): maximise the reward served with the walk's cost at most a budget,
  half the cost of the cheapest walk through ``M`` and every optional waypoint (at least the
  cheapest walk through ``M`` alone, so that every instance is feasible).

Each instance is solved with the end fixed at ``d`` and open (``end=None``), by ``mustpass.solve``
(``auto``) and, at ``--cpsat-max`` optional waypoints or fewer, by ``solver="cpsat"`` (1 worker)
as the peer, ``--limit`` seconds each. Proved objectives must agree (a disagreement stops the
run). Medians over the instances, and the ratio open / fixed of the median times in the same run::

    .venv/bin/python benchmarks/missions_choices.py
    .venv/bin/python benchmarks/missions_choices.py --quick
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


def _instance(G: nx.Graph, cg, k: int, n_opt: int, rng: random.Random) -> tuple | None:
    """``(s, d, M, optional rewards, budget)``, or ``None`` when the graph is too small."""
    nodes = list(G.nodes)
    if k + n_opt + 2 > len(nodes):
        return None
    while True:
        s, d, *rest = rng.sample(nodes, k + n_opt + 2)
        M, O = rest[:k], rest[k:]
        dist = nx.single_source_dijkstra_path_length(G, s, weight="weight")
        if all(v in dist for v in (d, *rest)):
            break
    r = statistics.median(dist[v] for v in rest) if rest else 1.0
    rewards = {v: rng.randint(0, max(1, round(2 * r))) for v in O}
    through_m = mustpass.solve(cg, s, d, M).cost
    through_all = mustpass.solve(cg, s, d, rest).cost
    budget = max(through_m, 0.5 * through_all)
    return s, d, M, rewards, budget


def run(args: argparse.Namespace) -> list[list]:
    rows = []
    for name, G in walk_graphs(args.quick).items():
        cg = mustpass.compile_graph(G)
        for k in args.ks:
            for n_opt in args.optionals:
                rng = random.Random(f"{name}-{k}-{n_opt}")
                cases = [c for c in (_instance(G, cg, k, n_opt, rng) for _ in range(args.trials)) if c]
                if not cases:
                    continue
                for objective in ("cost", "reward"):
                    for end_kind in ("fixed", "open"):
                        times, peer, proved, peer_proved, agree, engines = [], [], 0, 0, 0, set()
                        for s, d, M, rewards, budget in cases:
                            end = d if end_kind == "fixed" else None
                            kw = {"optional": rewards, "objective": objective}
                            if objective == "reward":
                                kw["budget"] = budget
                            dt, sol = timed(lambda: mustpass.solve(cg, s, end, M, time_limit=args.limit, **kw))
                            times.append(dt)
                            engines.add(sol.solver)
                            proved += sol.status is mustpass.Status.OPTIMAL
                            if n_opt <= args.cpsat_max:
                                dp_, ref = timed(lambda: mustpass.solve(cg, s, end, M, solver="cpsat", workers=1,
                                                                        time_limit=args.limit, **kw))
                                peer.append(dp_)
                                peer_proved += ref.status is mustpass.Status.OPTIMAL
                                both = ref.status is sol.status is mustpass.Status.OPTIMAL
                                if both:
                                    if not math.isclose(ref.objective, sol.objective, rel_tol=1e-9, abs_tol=1e-6):
                                        raise SystemExit(f"disagreement on {name} {s} {end} {M} {kw}: "
                                                         f"{sol.objective} vs {ref.objective}")
                                    agree += 1
                        med = statistics.median(times)
                        pmed = statistics.median(peer) if peer else math.nan
                        rows.append([name, k, n_opt, objective, end_kind, len(cases), proved, f"{1000 * med:.2f}",
                                     f"{1000 * max(times):.1f}", ", ".join(sorted(engines)),
                                     peer_proved if peer else "-", f"{1000 * pmed:.2f}" if peer else "-",
                                     f"{pmed / med:.1f}" if peer else "-", agree if peer else "-"])
                        print(" | ".join(map(str, rows[-1])), flush=True)
    return rows


def open_vs_fixed(rows: list[list]) -> list[list]:
    """Per (graph, |M|, optional, objective): median ms fixed, open, and the ratio open / fixed."""
    out = []
    for fixed, opened in zip(rows[0::2], rows[1::2]):
        a, b = float(fixed[7]), float(opened[7])
        out.append([*fixed[:4], fixed[7], opened[7], f"{b / a:.2f}"])
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--ks", type=int, nargs="+", default=[0, 5, 10])
    p.add_argument("--optionals", type=int, nargs="+", default=[5, 10, 20, 40])
    p.add_argument("--trials", type=int, default=20)
    p.add_argument("--limit", type=float, default=10.0, help="seconds per solve")
    p.add_argument("--cpsat-max", type=int, default=20, help="most optional waypoints for the CP-SAT peer")
    p.add_argument("--quick", action="store_true", help="scenarios only, |M| = 5, 10 optional, 5 trials")
    p.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "missions_choices.md"))
    args = p.parse_args(argv)
    if args.quick:
        args.ks, args.optionals, args.trials = [5], [10], 5
    header = stamp()
    mustpass.warm_up()  # imports and numba kernels, before any clock starts
    rows = run(args)
    text = [
        header,
        "",
        "# Missions with choices on walk instances",
        "",
        f"{args.trials} instances per graph, number of mandatory nodes and number of optional waypoints "
        "(integer rewards); `cost`: prize-collecting (the walk's cost plus the rewards left unserved); "
        "`reward`: the reward served under a budget of half the cheapest walk through every waypoint (at least "
        f"the cheapest through the mandatory ones); the end fixed or open (`end=None`); {args.limit:g} s per solve, "
        "after `mustpass.warm_up()` (imports and numba kernels). "
        "`auto` is `mustpass.solve`, with the engines it chose; the peer is `solver=\"cpsat\"` with 1 worker; "
        "`agree`: instances both proved, at the same objective (a disagreement stops the run).",
        "",
        markdown_table(["graph", "mandatory", "optional", "objective", "end", "instances", "auto proved",
                        "auto median ms", "auto max ms", "engines", "cpsat proved", "cpsat median ms",
                        "cpsat / auto", "agree"], rows),
        "",
        "An open end against a fixed one, median ms of `auto` on the same instances:",
        "",
        markdown_table(["graph", "mandatory", "optional", "objective", "fixed ms", "open ms", "open / fixed"],
                       open_vs_fixed(rows)),
        "",
    ]
    Path(args.out).write_text("\n".join(text))
    print("\n".join(text))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
