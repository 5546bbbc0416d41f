"""Inference cost of the general probe: one forward pass on one CPU core, by graph size.

For graphs of 15, 50, 200 and 1,000 nodes (``geometric`` family, fixed seeds) and
instances with ``|M|`` uniform in 1-10 (the paper's pairs), measure with one torch
thread:

* ``graph``: the once-per-graph preparation (all-pairs Dijkstra and the tensors,
  :class:`mustpass.learn.model.GraphInputs`; cached per compiled graph, so a
  replanning vehicle pays it once per map);
* ``batch of one``: :meth:`ProbeModel.probabilities` of one instance (features,
  network, softmax): the inference path (numba features and network,
  :mod:`mustpass.learn.features_kernel`, :mod:`mustpass.learn.mpnn_kernel`); a model
  whose correction is zero (:meth:`ProbeMPNN.is_rule`) skips the network;
* ``with the network``: the same with a correction that is not zero (the model's
  copy with the head's last bias at ``1e-3``, which moves no ranking): what a model
  with a trained correction costs;
* ``of which features``: the kernel's features alone;
* ``torch path``: the same logits through the training path in the same run (torch
  features and ``ProbeMPNN.forward``; ``GraphInputs.logits(..., reference=True)``),
  the peer the inference path is measured against;
* ``batched``: :meth:`ProbeModel.probabilities_batch` of 64 instances, per instance.

Timing: every instance is timed ``--repeats`` times, interleaved with the other
measurements; a row reports the median over instances of each instance's fastest
time (a machine's speed can move by tens of per cent within minutes;
the fastest of a few runs is the stable figure) and, beside it, the median of all
runs.

    .venv/bin/python studies/per-graph-probe/inference.py           # writes studies/per-graph-probe/results/inference.md
"""

from __future__ import annotations

import argparse
import copy
import json
import statistics
import sys
import time
from pathlib import Path
from typing import Any, Sequence

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))  # the shared _common helper
from _common import ROOT, command, markdown_table, stamp  # noqa: E402

from mustpass.data.oracle import draw_instances  # noqa: E402
from mustpass.families import family_graph  # noqa: E402
from mustpass.graph import compile_graph  # noqa: E402
from mustpass.learn.features import instance_tensors  # noqa: E402
from mustpass.learn.general import GENERAL_DIR, load_general  # noqa: E402
from mustpass.learn.model import GraphInputs  # noqa: E402
from mustpass.problem import make_instance  # noqa: E402

OUT = ROOT / "studies" / "per-graph-probe" / "results" / "inference"
SIZES = (15, 50, 200, 1000)


def _timed(fns: dict[str, Any], count: int, repeats: int) -> dict[str, tuple[float, float]]:
    """``{name: (median over items of the fastest run, median of all runs)}`` of
    ``fns[name](i)`` for ``i < count``, the functions interleaved."""
    runs: dict[str, list[list[float]]] = {k: [[] for _ in range(count)] for k in fns}
    for _ in range(repeats):
        for i in range(count):
            for k, fn in fns.items():
                t = time.perf_counter()
                fn(i)
                runs[k][i].append(time.perf_counter() - t)
    return {k: (statistics.median(min(r) for r in v), statistics.median(x for r in v for x in r))
            for k, v in runs.items()}


def measure(model: Any, n: int, count: int, batch: int, repeats: int) -> dict[str, Any]:
    import itertools

    G = family_graph("geometric", n, seed=3)
    cg = compile_graph(G)
    draws = list(itertools.islice(draw_instances(cg, pairs="longest", k_range=(1, 10), seed=0), count + batch))
    insts = [make_instance(cg, cg.nodes[s], cg.nodes[d], [cg.nodes[m] for m in M]) for s, d, M in draws]
    t = time.perf_counter()
    inputs = GraphInputs.of(cg)
    prep = time.perf_counter() - t
    model.probabilities_batch(insts[:2])  # warm-up (and caches the graph's inputs)
    net = model.net
    corrected = copy.deepcopy(model)
    with torch.no_grad():
        corrected.net.head[-1].bias.fill_(1e-3)
    corrected.probabilities_batch(insts[:2])
    tensors = [[torch.from_numpy(a) for a in instance_tensors([x])] for x in insts[:count]]
    group = insts[count:count + batch]

    def reference(i: int) -> None:
        with torch.no_grad():
            torch.softmax(inputs.logits(net, *tensors[i], reference=True), 1).numpy()

    def features(i: int) -> None:
        with torch.no_grad():
            inputs.features(*tensors[i], net.tour, kernel=True, walk=net.walk)

    t1 = _timed({"one": lambda i: model.probabilities(insts[i]), "features": features,
                 "network": lambda i: corrected.probabilities(insts[i]), "reference": reference}, count, repeats)
    tb = _timed({"batched": lambda i: model.probabilities_batch(group)}, 1, repeats)
    return {"nodes": cg.n, "arcs": int(cg.csr.nnz), "graph_s": prep, "instances": count, "batch": batch,
            "repeats": repeats, "one_s": t1["one"][0], "one_all_s": t1["one"][1], "features_s": t1["features"][0],
            "network_s": t1["network"][0], "network_all_s": t1["network"][1], "rule": bool(net.is_rule()),
            "reference_s": t1["reference"][0], "reference_all_s": t1["reference"][1],
            "batched_s": tb["batched"][0] / batch}


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--model", default=str(GENERAL_DIR))
    p.add_argument("--count", type=int, default=30, help="instances timed one by one per size")
    p.add_argument("--batch", type=int, default=64)
    p.add_argument("--repeats", type=int, default=7, help="timed runs of each instance")
    p.add_argument("--out", default=str(OUT))
    args = p.parse_args(argv)
    head = stamp(None if argv is None else command([__file__, *argv]))
    torch.set_num_threads(1)
    model = load_general(args.model)
    rows = []
    for n in SIZES:
        r = measure(model, n, args.count, args.batch, args.repeats)
        rows.append(r)
        print(json.dumps({k: round(v, 6) if isinstance(v, float) else v for k, v in r.items()}), flush=True)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.with_suffix(".json").write_text(json.dumps({"stamp": head, "rows": rows}, indent=1) + "\n")
    msf = (lambda x: f"{1000 * x:.2f}")
    mc = model.config
    lines = [head, "", "# Inference cost of the general probe, one CPU core", "",
             f"`torch.set_num_threads(1)`. Each of {args.count} instances timed "
             f"{args.repeats} times, interleaved; medians over instances of each one's fastest run (in brackets: "
             "the median of all runs).", "",
             f"Model: hidden {mc.hidden}, {mc.layers} message-passing rounds, {mc.attention} attention blocks, walk "
             f"features {'on' if mc.tour else 'off'} (walk `{mc.walk}`); graphs of the `geometric` family; "
             "|M| uniform 1-10. Inference path: numba features and network"
             + (" (this model's correction is zero, so the network is skipped; 'with the network' times a copy "
                "whose correction is not: what a trained correction costs)" if rows[0]["rule"] else "")
             + "; torch path: torch features and `ProbeMPNN.forward` (training), same weights, same run.", "",
             markdown_table(["nodes", "arcs", "graph preparation (ms, once)", "batch of one (ms)",
                             "of which features (ms)", "with the network (ms)", "torch path, batch of one (ms)",
                             "torch / inference",
                             f"batched, per instance (ms, batch {args.batch})"],
                            [[r["nodes"], r["arcs"], msf(r["graph_s"]), f"{msf(r['one_s'])} ({msf(r['one_all_s'])})",
                              msf(r["features_s"]), f"{msf(r['network_s'])} ({msf(r['network_all_s'])})",
                              f"{msf(r['reference_s'])} ({msf(r['reference_all_s'])})",
                              f"{r['reference_s'] / r['one_s']:.1f}", msf(r["batched_s"])] for r in rows], ["r"] * 9), ""]
    out.with_suffix(".md").write_text("\n".join(lines) + "\n")
    print(f"written {out}.md / .json")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
