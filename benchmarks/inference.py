"""Inference cost of the general probe: one forward pass on one CPU core, by graph size.

For graphs of 15, 50, 200 and 1,000 nodes (``geometric`` family, fixed seeds) and
instances with ``|M|`` uniform in 1-10 (the paper's pairs), measure with one torch
thread:

* ``graph``: the once-per-graph preparation (all-pairs Dijkstra and the tensors,
  :class:`mustpass.learn.model.GraphInputs`; cached per compiled graph, so a
  replanning vehicle pays it once per map);
* ``batch of one``: :meth:`ProbeModel.probabilities` of one instance (features,
  network, softmax), median over instances after a warm-up;
* ``batched``: :meth:`ProbeModel.probabilities_batch` of 64 instances, per instance;
* the same split into ``features`` (:func:`mustpass.learn.features.node_features`,
  walk heuristics included) and ``network`` (everything else), batch of one.

    .venv/bin/python benchmarks/inference.py           # writes benchmarks/results/inference.md
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path
from typing import Any, Sequence

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import ROOT, machine, markdown_table  # noqa: E402

from mustpass.data.oracle import draw_instances  # noqa: E402
from mustpass.families import family_graph  # noqa: E402
from mustpass.graph import compile_graph  # noqa: E402
from mustpass.learn.features import instance_tensors, node_features  # noqa: E402
from mustpass.learn.general import GENERAL_DIR, load_general  # noqa: E402
from mustpass.learn.model import GraphInputs  # noqa: E402
from mustpass.problem import make_instance  # noqa: E402

OUT = ROOT / "benchmarks" / "results" / "inference"
SIZES = (15, 50, 200, 1000)


def _median_time(fn: Any, items: Sequence[Any]) -> float:
    ts = []
    for x in items:
        t = time.perf_counter()
        fn(x)
        ts.append(time.perf_counter() - t)
    return statistics.median(ts)


def measure(model: Any, n: int, count: int, batch: int) -> dict[str, Any]:
    import itertools

    G = family_graph("geometric", n, seed=3)
    cg = compile_graph(G)
    draws = list(itertools.islice(draw_instances(cg, pairs="longest", k_range=(1, 10), seed=0), count + batch))
    insts = [make_instance(cg, cg.nodes[s], cg.nodes[d], [cg.nodes[m] for m in M]) for s, d, M in draws]
    t = time.perf_counter()
    inputs = GraphInputs.of(cg)
    prep = time.perf_counter() - t
    model.probabilities_batch(insts[:2])  # warm-up (and caches the graph's inputs)
    one = _median_time(model.probabilities, insts[:count])
    t_batch = min(_median_time(lambda xs: model.probabilities_batch(xs), [insts[count:count + batch]] * 3), 1e9)

    def feats(inst: Any) -> None:
        s, d, m = (torch.from_numpy(a) for a in instance_tensors([inst]))
        with torch.no_grad():
            node_features(inputs.dist, s, d, m, inputs.adjacency[s], tour=model.net.tour,
                          arc_weight=inputs.weight[s] if model.net.tour else None)

    f = _median_time(feats, insts[:count])
    return {"nodes": cg.n, "arcs": int(cg.csr.nnz), "graph_s": prep, "one_s": one, "batched_s": t_batch / batch,
            "batch": batch, "features_s": f, "network_s": max(0.0, one - f), "instances": count}


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--model", default=str(GENERAL_DIR))
    p.add_argument("--count", type=int, default=30, help="instances timed one by one per size")
    p.add_argument("--batch", type=int, default=64)
    p.add_argument("--out", default=str(OUT))
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    model = load_general(args.model)
    rows = []
    for n in SIZES:
        r = measure(model, n, args.count, args.batch)
        rows.append(r)
        print(json.dumps({k: round(v, 6) if isinstance(v, float) else v for k, v in r.items()}), flush=True)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.with_suffix(".json").write_text(json.dumps({"machine": machine(), "rows": rows}, indent=1) + "\n")
    msf = (lambda x: f"{1000 * x:.2f}")
    mc = model.config
    lines = ["# Inference cost of the general probe, one CPU core", "",
             f"Command: `.venv/bin/python benchmarks/inference.py{' ' + ' '.join(argv or sys.argv[1:]) if (argv or sys.argv[1:]) else ''}`; "
             f"{machine()}; `torch.set_num_threads(1)`; shared machine (load varies), medians.", "",
             f"Model: hidden {mc.hidden}, {mc.layers} message-passing rounds, {mc.attention} attention blocks, walk "
             f"features {'on' if mc.tour else 'off'}; graphs of the `geometric` family; |M| uniform 1-10.", "",
             markdown_table(["nodes", "arcs", "graph preparation (ms, once)", "batch of one (ms)",
                             "of which features (ms)", "of which network (ms)", f"batched, per instance (ms, batch {args.batch})"],
                            [[r["nodes"], r["arcs"], msf(r["graph_s"]), msf(r["one_s"]), msf(r["features_s"]),
                              msf(r["network_s"]), msf(r["batched_s"])] for r in rows], ["r"] * 7), ""]
    out.with_suffix(".md").write_text("\n".join(lines) + "\n")
    print(f"written {out}.md / .json")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
