"""The first incumbent of ``bac`` on TSPLIB: local search, iterated local search, and LKH-3.

Every symmetric TSPLIB instance in ``../shared/data/tsplib/tsp/`` up to ``--max-n`` cities
(1,002 by default) with its published optimum, as a closed walk from city 1 (the closure
of the instance's complete graph). Per instance, in one process, one core:

* ``local``: :func:`~mustpass.search.heuristics.heuristic_order` (2-opt and or-opt from
  three start orders), what ``bac`` started from before;
* ``iterated``: that walk improved by
  :func:`~mustpass.search.heuristics.iterated_order` until ``--seconds`` after the start
  of ``local`` (so the budget covers both), or until 5,000 kicks in a row gain nothing;
* ``lkh``: LKH-3 through ``elkai`` (``solve_tsp(runs=1)``, its smallest setting; it cannot
  be stopped at a time, so its own time is reported beside), when ``elkai`` is installed
  (``pip install -e '.[bench]'``).

Gaps are to the published optimum. Writes ``benchmarks/results/incumbent_tsplib.{md,csv,png}``.

    .venv/bin/python benchmarks/incumbent_tsplib.py            # all 75 instances up to 1,002 cities, 1 s
    .venv/bin/python benchmarks/incumbent_tsplib.py --quick    # up to 200 cities, no LKH-3
"""

from __future__ import annotations

import argparse
import csv
import sys
import time
from pathlib import Path
from typing import Any, Sequence

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import ROOT, command, csv_stamp, markdown_table, shared_dir, stamp  # noqa: E402

import mustpass  # noqa: E402
from mustpass.search.heuristics import heuristic_order, iterated_order, order_cost  # noqa: E402

OUT = ROOT / "benchmarks" / "results" / "incumbent_tsplib"


def closed_walk_matrix(G: Any) -> np.ndarray:
    """The closure of ``G`` (complete, symmetric) over its nodes with a copy of the first as the end."""
    import networkx as nx

    D = nx.to_numpy_array(G, nodelist=list(G.nodes), weight="weight", nonedge=np.inf)
    np.fill_diagonal(D, 0.0)
    T = np.vstack([D, D[:1]])
    T = np.hstack([T, T[:, :1]])
    T[-1, -1] = 0.0
    return T


def measure(name: str, G: Any, opt: float, seconds: float, lkh: bool) -> dict[str, Any]:
    D = closed_walk_matrix(G)
    t0 = time.perf_counter()
    first = heuristic_order(D, deadline=t0 + seconds)
    t_local = time.perf_counter() - t0
    better = iterated_order(D, first, t0 + seconds)
    t_iter = time.perf_counter() - t0
    assert sorted(better) == list(range(D.shape[0])) and better[0] == 0 and better[-1] == D.shape[0] - 1
    row = {"instance": name, "n": G.number_of_nodes(), "optimum": opt,
           "local": order_cost(D, first), "local_s": t_local,
           "iterated": order_cost(D, better), "iterated_s": t_iter, "lkh": float("nan"), "lkh_s": float("nan")}
    if lkh:
        import elkai

        M = D[:-1, :-1]
        t = time.perf_counter()
        tour = elkai.DistanceMatrix(np.rint(M).astype(int).tolist()).solve_tsp(runs=1)
        row["lkh_s"] = time.perf_counter() - t
        row["lkh"] = float(sum(M[a, b] for a, b in zip(tour, tour[1:])))
    for key in ("local", "iterated", "lkh"):
        row[f"{key}_gap"] = 100.0 * (row[key] / opt - 1.0)
    return row


def _plot(rows: list[dict[str, Any]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4))
    n = [r["n"] for r in rows]
    for key, label, marker in (("local", "local search (before)", "o"), ("iterated", "iterated local search", "s"),
                               ("lkh", "LKH-3, one run (own time)", "^")):
        gaps = [r[f"{key}_gap"] for r in rows]
        if not all(g != g for g in gaps):
            ax.scatter(n, gaps, s=14, marker=marker, label=label)
    ax.axhline(2.0, color="grey", lw=0.8, ls="--")
    ax.set_xscale("log")
    ax.set_xlabel("cities")
    ax.set_ylabel("gap to the optimum (%)")
    ax.set_title("bac's first incumbent on TSPLIB")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--max-n", type=int, default=1002, help="largest instance (cities)")
    p.add_argument("--seconds", type=float, default=1.0, help="budget of local + iterated search per instance")
    p.add_argument("--no-lkh", action="store_true", help="leave LKH-3 (elkai) out")
    p.add_argument("--quick", action="store_true", help="up to 200 cities, no LKH-3")
    p.add_argument("--out", default=str(OUT))
    args = p.parse_args(argv)
    if args.quick:
        args.max_n, args.no_lkh = min(args.max_n, 200), True
    shared = shared_dir()
    if shared is None:
        print("shared data not found (set MUSTPASS_SHARED)", file=sys.stderr)
        return 1
    lkh = not args.no_lkh
    if lkh:
        try:
            import elkai  # noqa: F401
        except ImportError:
            print("elkai is not installed (pip install -e '.[bench]'): LKH-3 left out", file=sys.stderr)
            lkh = False
    head = stamp(None if argv is None else command([__file__, *argv]))
    with open(shared / "data/tsplib/optimal_values_saved_instances.csv") as f:
        todo = [r for r in csv.DictReader(f) if r["kind"] == "TSP" and int(r["dimension"]) <= args.max_n]
    todo.sort(key=lambda r: (int(r["dimension"]), r["name"]))
    iterated_order(closed_walk_matrix(mustpass.read_graph(shared / "data/tsplib/tsp/ulysses16.tsp")),
                   list(range(17)), time.perf_counter())  # the kernels loaded before timing
    from tqdm import tqdm

    rows = []
    for r in tqdm(todo, desc="instances", unit="inst"):
        G = mustpass.read_graph(shared / f"data/tsplib/tsp/{r['name']}.tsp")
        rows.append(measure(r["name"], G, float(r["published_optimum"]), args.seconds, lkh))
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    keys = ["instance", "n", "optimum", "local", "local_gap", "local_s", "iterated", "iterated_gap", "iterated_s",
            "lkh", "lkh_gap", "lkh_s"]
    with open(out.with_suffix(".csv"), "w", newline="") as f:
        f.write(csv_stamp(head))
        w = csv.DictWriter(f, fieldnames=keys, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)

    def summary(key: str) -> list[str]:
        gaps = np.array([r[f"{key}_gap"] for r in rows])
        secs = np.array([r[f"{key}_s"] for r in rows])
        if np.isnan(gaps).all():
            return [key, "-", "-", "-", "-", "-", "-"]
        return [key, str(len(rows)), f"{gaps.mean():.2f}", f"{np.median(gaps):.2f}", f"{gaps.max():.2f}",
                f"{int((gaps <= 2.0).sum())}", f"{secs.max():.2f}"]

    table = markdown_table(["walk", "instances", "mean gap %", "median gap %", "max gap %", "within 2 %",
                            "max s"], [summary(k) for k in ("local", "iterated", "lkh")], ["l"] + ["r"] * 6)
    per = markdown_table(["instance", "n", "optimum", "local gap %", "iterated gap %", "iterated s", "lkh gap %",
                          "lkh s"],
                         [[r["instance"], r["n"], f"{r['optimum']:.0f}", f"{r['local_gap']:.2f}",
                           f"{r['iterated_gap']:.2f}", f"{r['iterated_s']:.2f}",
                           "-" if r["lkh"] != r["lkh"] else f"{r['lkh_gap']:.2f}",
                           "-" if r["lkh_s"] != r["lkh_s"] else f"{r['lkh_s']:.2f}"] for r in rows],
                         ["l"] + ["r"] * 7)
    lines = [head, "", "# bac's first incumbent on TSPLIB", "",
             f"Symmetric TSPLIB instances up to {args.max_n} cities, a closed walk from city 1; `local`: "
             "`heuristic_order`; `iterated`: `iterated_order` on it, the two within "
             f"{args.seconds:g} s; `lkh`: LKH-3 by elkai, one run, in its own time. Gaps to the published optimum.",
             "", table, "", "## Per instance", "", per, ""]
    out.with_suffix(".md").write_text("\n".join(lines) + "\n")
    _plot(rows, out.with_suffix(".png"))
    print("\n".join(lines[:6]))
    print(f"written {out}.md / .csv / .png")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
