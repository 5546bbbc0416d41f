"""The committed probes and the hand-made rules on a fresh draw that chose nothing.

The models' ``metrics["fresh"]`` come from the datasets' held-out instances (seed
1000), which stayed visible while the architectures were developed. This script draws
new instances with another seed, none of them a dataset sample nor one of those
held-out instances, and scores on them, top-1 in the exact set of optimal next nodes:
the per-graph ``mpnn`` and ``paper`` models, the shipped general model, and the
hand-made rules (nearest mandatory node, the paper's shortest path to the end, and the
local-search walk the ``mpnn`` takes as an input).

    .venv/bin/python studies/per-graph-probe/probe_fresh.py --n 1000 --seed 7001
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))  # the shared _common helper
from _common import ROOT, command, markdown_table, stamp  # noqa: E402

import torch  # noqa: E402

import mustpass  # noqa: E402
from mustpass.data import dataset_keys, fresh_test_set, read_card  # noqa: E402
from mustpass.data.oracle import (  # noqa: E402
    Oracle,
    fresh_instances,
    rule_nearest_mandatory,
    rule_towards_end,
    score_ordering,
)
from mustpass.learn import load_model  # noqa: E402
from mustpass.learn.train import local_search_ranking, model_ranking  # noqa: E402

PAIRS = ("longest", "all")


def _key(x) -> tuple[str, str, frozenset[str]]:  # noqa: ANN001 - an OracleSample
    return (x.start, x.end, frozenset(x.mandatory))


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=1000, help="instances per scenario and pair set")
    ap.add_argument("--seed", type=int, default=7001, help="seed of the new draw (the holdouts used 1000)")
    ap.add_argument("--out", default=str(ROOT / "studies" / "per-graph-probe" / "results" / "probe_fresh.md"))
    args = ap.parse_args(argv)
    head = stamp(None if argv is None else command([__file__, *argv]))
    torch.set_num_threads(1)
    t0 = time.perf_counter()
    rows = []
    for sc in ("maneuver", "exploration"):
        G = mustpass.scenario(sc)
        oracle = Oracle(G)
        data = ROOT / "results" / f"{sc}-exact" / "data.parquet"
        exclude = set(dataset_keys(data))
        for spec in read_card(data).get("holdout", []):
            exclude |= {_key(x) for x in fresh_test_set(data, spec["pairs"], graph=oracle)}
        models = {name: load_model(path, G) for name, path in (
            ("mpnn (per graph)", ROOT / "results" / "models" / sc),
            ("paper arch (per graph)", ROOT / "results" / "models" / f"{sc}-paper"),
            ("general (zero-shot)", "general"))}
        for pairs in PAIRS:
            xs = fresh_instances(oracle, args.n, pairs, (1, 10), seed=args.seed, exclude=exclude)
            assert not {_key(x) for x in xs} & exclude
            scores = {name: score_ordering(model_ranking(m, G, xs), xs) for name, m in models.items()}
            scores["rule: local-search walk"] = score_ordering(local_search_ranking(G, xs), xs)
            scores["rule: local-search walk, nearest-neighbour start only"] = score_ordering(
                local_search_ranking(G, xs, walk="nearest"), xs)
            scores["rule: nearest mandatory"] = score_ordering(rule_nearest_mandatory(oracle), xs)
            scores["rule: towards the end"] = score_ordering(rule_towards_end(oracle), xs)
            for name, r in scores.items():
                rows.append([sc, pairs, name, r["count"], f"{100 * r['top1']:.2f}", f"{100 * r['top3']:.2f}",
                             f"{100 * r['label']:.2f}"])
                print(" | ".join(map(str, rows[-1])), flush=True)
    table = markdown_table(["scenario", "pairs", "ordering", "instances", "top-1 %", "top-3 %", "label %"], rows)
    text = (f"{head}\n\n# Probes and rules on a fresh draw (seed {args.seed})\n\n"
            f"{time.perf_counter() - t0:.0f} s. |M| uniform in 1-10; `longest`: the paper's pairs (10 % longest), "
            "`all`: any reachable pair. No instance is a dataset sample or one of the held-out instances "
            "(seed 1000) that were visible while the models were developed; top-1 and top-3 count a hit when "
            "the ranked neighbour is in the exact set of optimal next nodes, `label` against the one walk's "
            "next node.\n\n" + table + "\n")
    Path(args.out).write_text(text)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
