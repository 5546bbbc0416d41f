"""``auto`` against the best exact solver per instance, on fresh graphs of 500-2,000 nodes.

Five families, six instances each (``--per-family``), drawn from seeds no calibration used:
``terrain`` and ``waxman`` (:func:`mustpass.family_graph`), ``one-way geometric`` (a random
geometric graph with 30 % of its arcs one way), ``asymmetric geometric`` (both arcs of each edge,
each weighted on its own: its length times a factor in [1, 2]) and, when the shared data is there,
``road ball`` (the nodes of the Rome road graph nearest a random node, by hops). Each instance has
12-60 mandatory nodes (``--ks``, cycled). Every solver of ``--solvers`` and ``auto`` solve it once
with ``--limit`` seconds, after ``mustpass.warm_up()``. Per instance, the best time is the fastest
proof among the solvers; ``auto / best`` is auto's time over it (an instance no solver proves is left
out; one auto does not prove counts at the limit).

Run: ``python benchmarks/auto_fresh.py`` (about 10 min on 2 cores); prints the table and writes
``benchmarks/results/auto_fresh.md``.
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
from collections import deque
from pathlib import Path

import networkx as nx
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import ROOT, markdown_table, shared_dir, stamp, timed  # noqa: E402

import mustpass  # noqa: E402
from mustpass.families import family_graph  # noqa: E402
from mustpass.random_graphs import random_geometric, random_instance  # noqa: E402

OUT = ROOT / "benchmarks" / "results" / "auto_fresh.md"
FAMILIES = ("terrain", "waxman", "one-way geometric", "asymmetric geometric", "road ball")
#: Seeds of the graphs: far from the calibration's (1000 and 10000 + ...).
SEED0 = 770_000


def _asymmetric(n: int, seed: int) -> nx.DiGraph:
    rng = np.random.default_rng(seed)
    H = random_geometric(n, seed=seed)
    G = nx.DiGraph()
    G.add_nodes_from(H.nodes(data=True))
    for u, v, w in H.edges(data="weight"):
        G.add_edge(u, v, weight=int(round(w * rng.uniform(1.0, 2.0))))
        G.add_edge(v, u, weight=int(round(w * rng.uniform(1.0, 2.0))))
    return G


def _ball(road: nx.Graph, n: int, seed: int) -> nx.Graph:
    rng = np.random.default_rng(seed)
    nodes = list(road.nodes)
    root = nodes[int(rng.integers(len(nodes)))]
    seen, queue = {root}, deque([root])
    while queue and len(seen) < n:
        u = queue.popleft()
        for v in road.neighbors(u):
            if v not in seen and len(seen) < n:
                seen.add(v)
                queue.append(v)
    G = road.subgraph(seen).copy()
    if G.is_directed():
        big = max(nx.strongly_connected_components(G), key=len)
    else:
        big = max(nx.connected_components(G), key=len)
    return G.subgraph(big).copy()


def graphs(per_family: int, families: list[str], seed0: int) -> list[tuple[str, nx.Graph]]:
    """``(family, graph)`` pairs, ``per_family`` of each of ``families`` (road balls only with the shared
    data), the graphs drawn from ``seed0`` on."""
    road = None
    shared = shared_dir()
    path = shared / "data" / "roads" / "dimacs9" / "rome99.gr" if shared else None
    if path is not None and path.is_file():
        from mustpass.io import read_graph

        road = read_graph(path)
    out = []
    for family in families:
        for i in range(per_family):
            seed = seed0 + 100 * FAMILIES.index(family) + i
            n = int(np.random.default_rng(seed).integers(500, 2001))
            if family in ("terrain", "waxman"):
                G = family_graph(family, n, seed=seed)
            elif family == "one-way geometric":
                G = random_geometric(n, seed=seed, directed=True, one_way=0.3)
            elif family == "asymmetric geometric":
                G = _asymmetric(n, seed)
            elif road is not None:
                G = _ball(road, n, seed)
            else:
                continue
            out.append((family, G))
    return out


def run(args: argparse.Namespace) -> list[dict]:
    from tqdm import tqdm

    mustpass.warm_up(*args.solvers)
    pairs = graphs(args.per_family, args.families, args.seed)
    rows = []
    for i, (family, G) in enumerate(tqdm(pairs, desc="instances", unit="instance")):
        k = args.ks[i % len(args.ks)]
        s, d, M = random_instance(G, k, seed=args.seed + i)
        cg = mustpass.compile_graph(G)
        row = {"family": family, "n": G.number_of_nodes(), "k": k, "times": {}, "costs": {}}
        for name in (*args.solvers, "auto"):
            try:
                dt, sol = timed(lambda name=name: mustpass.solve(cg, s, d, M, solver=name, time_limit=args.limit))
            except mustpass.SolverLimitError:  # beyond its memory guard (dp): not proved
                row["times"][name], row["costs"][name] = math.inf, None
                continue
            proved = sol.status is mustpass.Status.OPTIMAL
            row["times"][name] = dt if proved else math.inf
            row["costs"][name] = sol.cost if proved else None
            if name == "auto":
                row["auto_solver"] = sol.solver
        costs = {c for c in row["costs"].values() if c is not None}
        if len(costs) > 1 and max(costs) - min(costs) > 1e-6 * max(1.0, max(costs)):
            raise SystemExit(f"solvers disagree on instance {i} ({family}, k={k}): {row['costs']}")
        rows.append(row)
    return rows


def report(rows: list[dict], args: argparse.Namespace, header: str) -> str:
    table, ratios = [], []
    for r in rows:
        proofs = {n: t for n, t in r["times"].items() if n != "auto" and math.isfinite(t)}
        best = min(proofs, key=proofs.get) if proofs else None
        auto = r["times"]["auto"]
        ratio = (min(auto, args.limit) / proofs[best]) if best else math.nan
        if best:
            ratios.append(ratio)
        table.append([r["family"], r["n"], r["k"], *(("-" if math.isinf(r["times"][n]) else f"{r['times'][n]:.3f}")
                                                     for n in args.solvers),
                      r["auto_solver"], "-" if math.isinf(auto) else f"{auto:.3f}", best or "-",
                      "-" if math.isnan(ratio) else f"{ratio:.2f}"])
    geo = math.exp(statistics.fmean(math.log(x) for x in ratios)) if ratios else math.nan
    unproved = {n: sum(math.isinf(r["times"][n]) for r in rows) for n in (*args.solvers, "auto")}
    summary = [[len(rows), len(ratios), f"{geo:.2f}", f"{max(ratios):.2f}" if ratios else "-",
                ", ".join(f"{n} {c}" for n, c in unproved.items())]]
    return "\n".join([
        header, "", "# `auto` on fresh graphs of 500-2,000 nodes", "",
        f"{args.per_family} instances per family ({', '.join(args.families)}; seeds from {args.seed}), "
        f"{', '.join(map(str, args.ks))} mandatory nodes (cycled); each "
        f"solver and `auto` once, {args.limit:g} s each, after `mustpass.warm_up()`. Times in seconds "
        "(closure included; `-`: not proved). `auto / best`: auto's time over the fastest proof among the "
        "solvers (auto unproved counts at the limit).", "",
        markdown_table(["instances", "proved by some solver", "auto / best, geometric mean", "auto / best, worst",
                        "unproved"], summary), "",
        markdown_table(["family", "nodes", "mandatory", *args.solvers, "auto chose", "auto s", "best", "auto / best"],
                       table), "",
    ])


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--per-family", type=int, default=6)
    p.add_argument("--ks", type=int, nargs="+", default=[12, 20, 30, 40, 50, 60])
    p.add_argument("--limit", type=float, default=10.0, help="seconds per solve")
    p.add_argument("--solvers", default="dp,bnb,ilp,bac", help="comma-separated")
    p.add_argument("--families", default=",".join(FAMILIES), help="comma-separated, of: " + ", ".join(FAMILIES))
    p.add_argument("--seed", type=int, default=SEED0, help=f"first seed of the graphs and instances (default {SEED0})")
    p.add_argument("--out", type=Path, default=OUT)
    args = p.parse_args(argv)
    args.solvers = [s for s in args.solvers.split(",") if s]
    args.families = [f for f in args.families.split(",") if f]
    unknown = sorted(set(args.families) - set(FAMILIES))
    if unknown:
        p.error(f"unknown famil{'y' if len(unknown) == 1 else 'ies'} {', '.join(unknown)}; known: {', '.join(FAMILIES)}")
    header = stamp(None if argv is None else "python benchmarks/auto_fresh.py " + " ".join(argv))
    text = report(run(args), args, header)
    print(text)
    args.out.write_text(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
