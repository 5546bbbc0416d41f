"""Learned guidance on the strong solvers: does the GCN help ``bnb`` and ``cpsat``?

On fresh instances of a scenario (none among the model's training instances), each
solver runs with its own default guidance and with the network's:

* ``bnb``: ``nearest`` (default: children nearest first) vs the network ranking the
  root's children (``ordering=gcn``: a greedy rollout of the network) vs the network
  ordering every search node (``inner="ordering"``: one batched pass before the
  search, :meth:`mustpass.learn.GCNRolloutOrdering.priorities`);
* ``cpsat``: its heuristic hint (default) vs the rollout as hint.

Inference is part of each solve's time. Per (|M|, configuration): instances proved,
median time and search nodes, and the geometric mean over instances of
default / guided (above 1: the network helps). Writes
``studies/solver-guidance/results/guidance_<scenario>.md/.csv/.png``.

    .venv/bin/python studies/solver-guidance/guidance.py maneuver --ks 5 9 13
    .venv/bin/python studies/solver-guidance/guidance.py exploration --ks 5 10 15 20
"""

from __future__ import annotations

import argparse
import csv
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))  # the shared _common helper
from _common import ROOT, csv_stamp, geometric_mean, markdown_table, stamp  # noqa: E402

import mustpass  # noqa: E402
from mustpass.data.generate import generate_instances  # noqa: E402
from mustpass.evaluate import _training_ids  # noqa: E402
from mustpass.learn import GCNRolloutOrdering, load_model  # noqa: E402
from mustpass.scenarios import scenario  # noqa: E402

# (solver, configuration, default configuration of that solver, options maker)
CONFIGS = [
    ("bnb", "nearest", "nearest", lambda g: {}),
    ("bnb", "gcn root", "nearest", lambda g: {"ordering": g}),
    ("bnb", "gcn every node", "nearest", lambda g: {"ordering": g, "inner": "ordering"}),
    ("cpsat", "heuristic hint", "heuristic hint", lambda g: {"workers": 1}),
    ("cpsat", "gcn hint", "heuristic hint", lambda g: {"hint": g, "workers": 1}),
]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scenario", choices=["maneuver", "exploration"])
    ap.add_argument("--model", default=None,
                    help="model directory (default results/models/SCENARIO), or general: the shipped general model "
                         "(writes guidance_SCENARIO_general.*)")
    ap.add_argument("--ks", type=int, nargs="+", default=[5, 9, 13])
    ap.add_argument("--per-k", type=int, default=30)
    ap.add_argument("--time-limit", type=float, default=60.0)
    ap.add_argument("--seed", type=int, default=2)
    ap.add_argument("--out", default=str(ROOT / "studies" / "solver-guidance" / "results"))
    ap.add_argument("--threads", type=int, default=1,
                    help="torch threads (default 1: the network's passes are small, and several threads per "
                         "process oversubscribe the cores under other load)")
    args = ap.parse_args()
    head = stamp()
    import torch

    torch.set_num_threads(args.threads)

    G = scenario(args.scenario)
    from mustpass.learn.general import GENERAL_NAME, model_path

    general = args.model == GENERAL_NAME
    model_dir = model_path(args.model or ROOT / "results" / "models" / args.scenario)
    gcn = GCNRolloutOrdering(load_model(model_dir, G))
    cg = mustpass.compile_graph(G)
    seen = _training_ids(model_dir)
    pool = [r for r in generate_instances(G, cardinalities=args.ks, per_pair=1, seed=args.seed) if r.id not in seen]
    todo = [r for k in args.ks for r in [q for q in pool if q.cardinality == k][: args.per_k]]
    for solver in ("bnb", "cpsat"):  # compile / warm up outside the timings
        mustpass.solve(cg, todo[0].start, todo[0].end, list(todo[0].mandatory), solver=solver)
    gcn.priorities(mustpass.make_instance(cg, todo[0].start, todo[0].end, list(todo[0].mandatory)))

    rows = []
    for n, r in enumerate(todo, 1):
        costs = set()
        for solver, name, _, opts in CONFIGS:
            t = time.perf_counter()
            sol = mustpass.solve(cg, r.start, r.end, list(r.mandatory), solver=solver,
                                 time_limit=args.time_limit, **opts(gcn))
            dt = time.perf_counter() - t
            nodes = sol.stats.extra.get("branches", sol.stats.nodes) if solver == "cpsat" else sol.stats.nodes
            rows.append({"id": r.id, "k": r.cardinality, "solver": solver, "config": name,
                         "status": sol.status.value, "cost": sol.cost, "time_s": dt, "nodes": int(nodes)})
            if sol.status.value == "optimal":
                costs.add(round(sol.cost, 6))
        if len(costs) > 1:
            raise SystemExit(f"instance {r.id}: configurations disagree on the optimum {costs}")
        print(f"\r{n}/{len(todo)} instances", end="", file=sys.stderr, flush=True)
    print(file=sys.stderr)

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    stem = out / f"guidance_{args.scenario}{'_general' if general else ''}"
    with open(stem.with_suffix(".csv"), "w", newline="") as f:
        f.write(csv_stamp(head))
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    key = {(x["id"], x["config"]): x for x in rows}
    table, ratios = [], {}
    for k in args.ks:
        ids = sorted({x["id"] for x in rows if x["k"] == k})
        for solver, name, base, _ in CONFIGS:
            mine = [key[(i, name)] for i in ids]
            both = [i for i in ids if key[(i, name)]["status"] == key[(i, base)]["status"] == "optimal"]
            rt = geometric_mean([key[(i, base)]["time_s"] / key[(i, name)]["time_s"] for i in both])
            rn = geometric_mean([max(1, key[(i, base)]["nodes"]) / max(1, key[(i, name)]["nodes"]) for i in both])
            ratios[(k, name)] = rt
            table.append([k, solver, name, f"{sum(x['status'] == 'optimal' for x in mine)}/{len(mine)}",
                          f"{1000 * np.median([x['time_s'] for x in mine]):.2f}",
                          f"{np.median([x['nodes'] for x in mine]):.0f}",
                          "-" if name == base else f"{rt:.2f}", "-" if name == base else f"{rn:.2f}"])
    text = (f"{head}\n\n"
            f"Model: {model_dir.relative_to(ROOT) if model_dir.is_relative_to(ROOT) else model_dir}; "
            f"{len(todo)} fresh instances, time limit {args.time_limit:g} s; ratios = default / guided, "
            "geometric mean over instances both proved (above 1: the network helps)\n\n"
            + markdown_table(["|M|", "solver", "guidance", "proved", "median ms", "median nodes",
                              "time ratio", "nodes ratio"], table) + "\n")
    stem.with_suffix(".md").write_text(text)
    print(text)

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    guided = [c for c in CONFIGS if c[1] != c[2]]
    fig, ax = plt.subplots(figsize=(6.5, 3.8))
    width = 0.8 / len(guided)
    for j, (solver, name, _, _) in enumerate(guided):
        ax.bar(np.arange(len(args.ks)) + j * width, [ratios[(k, name)] for k in args.ks], width,
               label=f"{solver}: {name}")
    ax.axhline(1.0, color="k", lw=0.8)
    ax.set_xticks(np.arange(len(args.ks)) + width * (len(guided) - 1) / 2, [f"|M|={k}" for k in args.ks])
    ax.set_ylabel("time ratio default / guided")
    ax.set_title(f"{args.scenario}: learned guidance on the exact solvers")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(stem.with_suffix(".png"), dpi=110)
    print(f"wrote {stem}.md/.csv/.png")


if __name__ == "__main__":
    main()
