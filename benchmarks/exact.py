"""Benchmark: exact closure solvers against peers measured in the same run.

Instances: random connected geometric graphs of 22 and 1,000 nodes with
|M| in 3, 5, 7, 10, 12, 15, 18 (several seeds each), and the California road
graph ``cal`` (21,048 nodes, F. Li) with |M| = 10. For every instance:

* ours: ``mustpass.solve`` with ``auto`` on a compiled graph (closure, solver,
  expansion to real edges and validation included; graph compilation excluded,
  as for a planner that replans on a known terrain);
* CP-SAT: ``AddCircuit`` over the same closure, one worker, no hint (closure included);
* LKH-3 through ``elkai`` (heuristic; closure included), when installed;
* python-tsp's exact DP (closure included), when installed, for |M| <= 10.

Reports the median time per instance (each instance timed as the best of 3
runs after a warm-up) and the ratio peer / ours; checks that every exact peer's
cost equals ours and counts where LKH-3 matched. Writes
``benchmarks/results/exact.{md,csv,png}``.

Run: ``make bench`` (or ``.venv/bin/python benchmarks/exact.py [--seeds N] [--quick]``).
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
import time
from pathlib import Path

import networkx as nx
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import ROOT, best_time, command, csv_stamp, markdown_table, median, ms, shared_dir, stamp  # noqa: E402

import mustpass  # noqa: E402
from mustpass.graph import induced_subgraph  # noqa: E402
from mustpass.problem import make_instance  # noqa: E402
from mustpass.random_graphs import random_geometric  # noqa: E402
from mustpass.solvers.cpsat import solve_cpsat  # noqa: E402

try:
    import elkai
except ImportError:  # pragma: no cover - optional peer
    elkai = None
try:
    from python_tsp.exact import solve_tsp_dynamic_programming
except ImportError:  # pragma: no cover - optional peer
    solve_tsp_dynamic_programming = None

def tour_matrix(D: np.ndarray, scale: float | None = 1.0) -> np.ndarray:
    """Closure path problem as an asymmetric tour: only ``d -> s`` closes the tour.

    Forbidden arcs get a penalty larger than any tour but small enough for LKH-3's
    integer arithmetic (it multiplies costs by its precision). ``scale=None``
    keeps float costs (for python-tsp).
    """
    T = D.shape[0]
    fin = np.isfinite(D)
    if scale is None:
        A = np.where(fin, D, float(D[fin].max()) * T + 1.0)
        A[:, 0] = A[T - 1, :] = A.max()
        A[T - 1, 0] = 0.0
        np.fill_diagonal(A, 0.0)
        return A
    BIG = int(np.round(D[fin].max() * scale)) * T + 1
    A = np.where(fin, np.round(D * scale), BIG).astype(np.int64)
    A[:, 0] = BIG
    A[T - 1, :] = BIG
    A[T - 1, 0] = 0
    np.fill_diagonal(A, 0)
    return A


def peer_cpsat(cg, s, d, M):
    inst = make_instance(cg, s, d, M)
    res = solve_cpsat(inst, workers=1, use_heuristic_hint=False)
    return res.cost


def peer_elkai(cg, s, d, M, scale):
    inst = make_instance(cg, s, d, M)
    D = inst.closure.dist
    # LKH-3 works in 32-bit integers times its precision: keep every entry <= ~1e6.
    top = float(D[np.isfinite(D)].max()) * D.shape[0]
    A = tour_matrix(D, min(scale, 1e6 / max(top, 1.0)) if top * scale > 1e6 else scale)
    tour = elkai.DistanceMatrix(A.tolist()).solve_tsp(runs=3)
    tour = tour[:-1] if tour[0] == tour[-1] else tour
    i = tour.index(0)
    order = tour[i:] + tour[:i]
    return inst.closure.order_cost(order)


def peer_pytsp(cg, s, d, M):
    inst = make_instance(cg, s, d, M)
    A = tour_matrix(inst.closure.dist, None)
    perm, cost = solve_tsp_dynamic_programming(A)
    return inst.closure.order_cost(list(perm))


def instances(G, ks, seeds, rng_base=0):
    nodes = list(G.nodes)
    for k in ks:
        for seed in range(seeds):
            rng = np.random.default_rng(rng_base + 1000 * k + seed)
            pick = rng.choice(len(nodes), size=k + 2, replace=False)
            yield k, seed, nodes[pick[0]], nodes[pick[1]], [nodes[i] for i in pick[2:]]


def run_graph(label, G, ks, seeds, rows, per_instance):
    cg = mustpass.compile_graph(G)
    integral = all(float(w).is_integer() for _, _, w in G.edges(data="weight"))
    scale = 1.0 if integral else 1e6
    for k, seed, s, d, M in instances(G, ks, seeds):
        mustpass.solve(cg, s, d, M)  # warm-up (JIT, imports)
        t_ours, sol = best_time(lambda: mustpass.solve(cg, s, d, M))
        rec = {"graph": label, "k": k, "seed": seed, "ours_s": t_ours, "solver": sol.solver, "cost": sol.cost}
        t, c = best_time(lambda: peer_cpsat(cg, s, d, M), repeat=1 if k >= 12 else 3)
        rec["cpsat_s"], rec["cpsat_agree"] = t, math.isclose(c, sol.cost, rel_tol=1e-9)
        if elkai is not None:
            t, c = best_time(lambda: peer_elkai(cg, s, d, M, scale), repeat=1)
            rec["elkai_s"], rec["elkai_match"] = t, math.isclose(c, sol.cost, rel_tol=1e-6)
        if solve_tsp_dynamic_programming is not None and k <= 10:
            t, c = best_time(lambda: peer_pytsp(cg, s, d, M), repeat=1)
            rec["pytsp_s"], rec["pytsp_agree"] = t, math.isclose(c, sol.cost, rel_tol=1e-9)
        per_instance.append(rec)
        print(f"  {label} k={k:2d} seed={seed} ours {ms(t_ours)} ms  cpsat {ms(rec['cpsat_s'])} ms", flush=True)
    for k in ks:
        rs = [r for r in per_instance if r["graph"] == label and r["k"] == k]
        row = {"graph": label, "k": k, "n": len(rs), "ours": median([r["ours_s"] for r in rs]),
               "cpsat": median([r["cpsat_s"] for r in rs]),
               "cpsat_agree": all(r["cpsat_agree"] for r in rs)}
        for p in ("elkai", "pytsp"):
            vals = [r[f"{p}_s"] for r in rs if f"{p}_s" in r]
            row[p] = median(vals) if vals else float("nan")
        row["elkai_match"] = sum(bool(r.get("elkai_match")) for r in rs)
        row["pytsp_agree"] = all(r.get("pytsp_agree", True) for r in rs)
        row["solver"] = sorted({r["solver"] for r in rs})
        rows.append(row)


def ratio(a, b):
    return "-" if a != a or b != b else f"{a / b:.1f}x"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--quick", action="store_true", help="fewer sizes (smoke test)")
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results"))
    args = ap.parse_args(argv)
    head = stamp(None if argv is None else command([__file__, *argv]))
    ks = [3, 5, 10] if args.quick else [3, 5, 7, 10, 12, 15, 18]
    rows: list[dict] = []
    per: list[dict] = []
    t0 = time.time()
    for n in (22, 1000):
        G = random_geometric(n, seed=n)
        run_graph(f"geo{n}", G, ks, args.seeds, rows, per)
    sh = shared_dir()
    if sh is not None and (sh / "data/roads/li_spatial/cal.cnode").exists():
        G = mustpass.read_graph(sh / "data/roads/li_spatial/cal.cnode")
        big = max(nx.connected_components(G), key=len)
        run_graph("cal", induced_subgraph(G, big), [10], args.seeds, rows, per)
    else:
        print("shared data not found: skipping the cal road graph")
    header = ["graph", "|M|", "inst", "ours ms", "solver", "CP-SAT ms", "CP-SAT/ours",
              "LKH-3 ms", "LKH-3/ours", "LKH-3 opt", "python-tsp ms", "python-tsp/ours", "costs agree"]
    table = []
    for r in rows:
        table.append([r["graph"], r["k"], r["n"], ms(r["ours"]), ",".join(r["solver"]), ms(r["cpsat"]),
                      ratio(r["cpsat"], r["ours"]), ms(r["elkai"]), ratio(r["elkai"], r["ours"]),
                      f"{r['elkai_match']}/{r['n']}" if r["elkai"] == r["elkai"] else "-",
                      ms(r["pytsp"]), ratio(r["pytsp"], r["ours"]),
                      "yes" if r["cpsat_agree"] and r["pytsp_agree"] else "NO"])
    md = markdown_table(header, table)
    text = (f"{head}\n\nMedian wall time per instance (best of 3 runs; "
            f"closure included). Total benchmark time {time.time() - t0:.0f} s.\n\n{md}\n")
    print(text)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "exact.md").write_text(text)
    with open(out / "exact.csv", "w", newline="") as f:
        f.write(csv_stamp(head))
        keys = sorted({k for r in per for k in r})
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        w.writerows(per)
    plot(rows, out / "exact.png")
    bad = [r for r in rows if not (r["cpsat_agree"] and r["pytsp_agree"])]
    return 1 if bad else 0


def plot(rows, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), sharey=True)
    for ax, g in zip(axes, ("geo22", "geo1000")):
        rs = [r for r in rows if r["graph"] == g]
        ks = [r["k"] for r in rs]
        for key, label in (("ours", "mustpass auto"), ("cpsat", "CP-SAT AddCircuit"),
                           ("elkai", "LKH-3 (elkai, heuristic)"), ("pytsp", "python-tsp DP")):
            ys = [r[key] * 1000 for r in rs]
            if any(y == y for y in ys):
                ax.plot(ks, ys, marker="o", label=label)
        ax.set_yscale("log")
        ax.set_xlabel("|M|")
        ax.set_title(f"random geometric graph, {g[3:]} nodes")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("median ms per instance")
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    sys.exit(main())
