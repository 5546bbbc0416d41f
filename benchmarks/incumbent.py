"""The incumbent heuristic: three start orders against one, and what it gives branch and bound.

``mustpass.search.heuristics.heuristic_order`` (the first incumbent of ``bnb`` and
``ilp``, CP-SAT's hint, the ``paper`` planner's walk bound, the walk returned on a
time-out) keeps the cheapest local optimum from three start orders: nearest
neighbour forwards, nearest neighbour backwards from the end, farthest-first
cheapest insertion. Its peer in the same run is the heuristic it replaced: local
search from the nearest-neighbour order alone (``improve_order(D,
nearest_neighbour_order(D))``).

Per suite: how often each walk is optimal, its mean and largest gap to the optimum,
its time; and ``bnb`` seeded with each (the rest of the solver unchanged): the
geometric mean of search nodes single / multi on instances both proved, and median
times. The optimum comes from ``dp`` (up to 16 mandatory nodes) or from ``bnb``
itself (both runs must agree).

    .venv/bin/python benchmarks/incumbent.py        # writes benchmarks/results/incumbent.{md,json,png}

Suites: fresh instances of both scenarios (|M| = 5 and 9, the paper's pairs),
``terrain`` (100 nodes) and ``geometric`` (200 nodes) graphs of ``mustpass.families``
(|M| = 12), and the 1,000-node random geometric graph of ``benchmarks/search.py geo``
(|M| = 20, 30, 40).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path
from typing import Any, Sequence

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import ROOT, command, markdown_table, median, stamp  # noqa: E402

import mustpass  # noqa: E402
from mustpass._tables import ratio_geometric_mean  # noqa: E402
from mustpass.problem import make_instance  # noqa: E402
from mustpass.search.heuristics import heuristic_order, improve_order, nearest_neighbour_order, order_cost  # noqa: E402
from mustpass.solvers import bnb  # noqa: E402

OUT = ROOT / "benchmarks" / "results" / "incumbent"


def single_start(D: np.ndarray, *, deadline: float | None = None) -> list[int]:
    """The heuristic before the multi-start one: local search from nearest neighbour."""
    if D.shape[0] <= 3:
        return list(range(D.shape[0]))
    return improve_order(D, nearest_neighbour_order(D), deadline=deadline)


def suites(count: int) -> list[tuple[str, Any, list[tuple[int, int, list[int]]]]]:
    """``(name, graph, [(s, d, M), ...])`` per suite."""
    from mustpass.data.oracle import fresh_instances
    from mustpass.families import family_graph
    from mustpass.random_graphs import random_geometric, random_instance
    from mustpass.scenarios import scenario

    out = []
    for name in ("maneuver", "exploration"):
        G = scenario(name)
        for k in (5, 9):
            xs = fresh_instances(G, count, "longest", (k, k), seed=17)
            out.append((f"{name}, k = {k}", G, [(x.start, x.end, list(x.mandatory)) for x in xs]))
    for fam, n in (("terrain", 100), ("geometric", 200)):
        G = family_graph(fam, n, 23)
        xs = fresh_instances(G, max(10, count // 3), "longest", (12, 12), seed=19)
        out.append((f"{fam} {n} nodes, k = 12", G, [(x.start, x.end, list(x.mandatory)) for x in xs]))
    G = random_geometric(1000, seed=1000)
    for k in (20, 30, 40):
        out.append((f"geometric 1000 nodes, k = {k}", G,
                    [random_instance(G, k, seed=100 * k + i) for i in range(max(5, count // 20))]))
    return out


def _bnb(G: Any, s: int, d: int, M: list[int], heuristic: Any, limit: float) -> mustpass.SolverResult:
    saved = bnb.heuristic_order
    bnb.heuristic_order = heuristic  # the solver's first incumbent, nothing else
    try:
        return mustpass.solve(G, s, d, M, solver="bnb", time_limit=limit)
    finally:
        bnb.heuristic_order = saved


def measure(name: str, G: Any, insts: list, limit: float) -> dict[str, Any]:
    from tqdm import tqdm

    cg = mustpass.compile_graph(G)
    rec: dict[str, list] = {key: [] for key in ("opt", "single", "multi", "single_s", "multi_s", "nodes",
                                                "bnb_single_s", "bnb_multi_s")}
    for s, d, M in tqdm(insts, desc=name, unit="inst"):
        D = make_instance(cg, s, d, M).closure.dist
        t = time.perf_counter()
        one = order_cost(D, single_start(D))
        rec["single_s"].append(time.perf_counter() - t)
        t = time.perf_counter()
        three = order_cost(D, heuristic_order(D))
        rec["multi_s"].append(time.perf_counter() - t)
        a = _bnb(cg, s, d, M, single_start, limit)
        b = _bnb(cg, s, d, M, heuristic_order, limit)
        if len(M) <= 16:
            opt = mustpass.solve(cg, s, d, M, solver="dp").cost
        else:
            opt = a.cost if a.status.value == "optimal" else (b.cost if b.status.value == "optimal" else math.nan)
        for r in (a, b):
            if r.status.value == "optimal" and not math.isclose(r.cost, opt, rel_tol=1e-9):
                raise SystemExit(f"{name}: bnb proved {r.cost}, the optimum is {opt}")
        rec["opt"].append(opt)
        rec["single"].append(one)
        rec["multi"].append(three)
        if a.status.value == "optimal" and b.status.value == "optimal":
            rec["nodes"].append((float(a.stats.nodes), float(b.stats.nodes)))
            rec["bnb_single_s"].append(a.stats.time_s)
            rec["bnb_multi_s"].append(b.stats.time_s)
    return {"suite": name, **rec}


def _row(r: dict[str, Any]) -> list[Any]:
    opt, one, three = (np.array(r[k], dtype=float) for k in ("opt", "single", "multi"))
    ok = np.isfinite(opt)
    g1, g3 = 100 * (one[ok] / opt[ok] - 1), 100 * (three[ok] / opt[ok] - 1)
    n = len(opt)
    nodes = ratio_geometric_mean(r["nodes"], floor=1) if r["nodes"] else math.nan
    return [r["suite"], n, f"{int((g1 < 1e-7).sum())}", f"{int((g3 < 1e-7).sum())}",
            f"{g1.mean():.2f}", f"{g3.mean():.2f}", f"{g1.max():.1f}", f"{g3.max():.1f}",
            int((three > one + 1e-9).sum()),
            f"{1000 * median(r['single_s']):.3f}", f"{1000 * median(r['multi_s']):.3f}",
            len(r["nodes"]), f"{nodes:.2f}",
            f"{1000 * median(r['bnb_single_s']):.2f}", f"{1000 * median(r['bnb_multi_s']):.2f}"]


def _plot(rows: list[dict[str, Any]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9, 4))
    x = np.arange(len(rows))
    for j, (key, label) in enumerate((("single", "nearest-neighbour start"), ("multi", "three starts"))):
        share = [100 * np.mean(np.isclose(r[key], r["opt"], rtol=1e-9)) for r in rows]
        ax.bar(x + 0.4 * j, share, 0.4, label=label)
    labels = []
    for r in rows:
        graph, k = r["suite"].split(", ")
        labels.append(graph.replace(" ", "\n", 1) + "\n" + k)
    ax.set_xticks(x + 0.2, labels, fontsize=7)
    ax.set_ylabel("walks that are optimal (%)")
    ax.set_title("The incumbent heuristic: one start order against three")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--count", type=int, default=200, help="instances per scenario suite (fewer on the larger graphs)")
    p.add_argument("--time-limit", type=float, default=30.0, help="seconds per bnb solve")
    p.add_argument("--quick", action="store_true", help="a short run: --count 20 and a 5 s limit per solve")
    p.add_argument("--out", default=str(OUT))
    args = p.parse_args(argv)
    if args.quick:
        args.count, args.time_limit = min(args.count, 20), min(args.time_limit, 5.0)
    head = stamp(None if argv is None else command([__file__, *argv]))
    heuristic_order(np.arange(25.0).reshape(5, 5))  # compile the kernels before timing
    rows = [measure(name, G, insts, args.time_limit) for name, G, insts in suites(args.count)]
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.with_suffix(".json").write_text(json.dumps({"stamp": head, "rows": rows}) + "\n")
    lines = [head, "", "# The incumbent heuristic: three start orders against one", "",
             "*single*: local search from the nearest-neighbour order (the heuristic before); *multi*: "
             "`heuristic_order`, the cheapest of local search from three start orders. Gaps to the optimum (`dp`, "
             "or `bnb` proved, beyond 16 mandatory nodes); `bnb` seeded with each walk, nodes and times on the "
             "instances both runs proved; k: the number of mandatory nodes.", "",
             markdown_table(["suite", "inst", "optimal: single", "optimal: multi", "mean gap %: single",
                             "mean gap %: multi", "max gap %: single", "max gap %: multi", "multi dearer",
                             "ms: single", "ms: multi", "bnb both proved", "bnb nodes single / multi",
                             "bnb ms: single", "bnb ms: multi"],
                            [_row(r) for r in rows], ["l"] + ["r"] * 14), ""]
    out.with_suffix(".md").write_text("\n".join(lines) + "\n")
    _plot(rows, out.with_suffix(".png"))
    print("\n".join(lines))
    print(f"written {out}.md / .json / .png")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
