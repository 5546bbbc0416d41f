"""Held-out top-1 against the number of labelled roots: the paper's architecture and ours.

The paper closes (§6): "Higher performance could be obtained by training on more random
instances." This measures it. For each scenario, the exact dataset
``results/<scenario>-exact/data.parquet`` (oracle-labelled roots, optimal sets, split by
root) is cut to its first ``N`` training roots (a seeded order) for ``N`` in
``--sizes``; each architecture is fitted on that side with a fixed budget (at most
``--epochs`` epochs and ``--max-samples`` training samples seen, early stopping on a
fixed validation subset) and scored on the dataset's held-out fresh instances (the
card's holdouts, none of them a dataset sample; top-1 in the optimal set), on the
paper's pairs and on all pairs. The hand-made rules are scored on the same instances,
among them ``local_search``, the walk heuristic the ``mpnn`` network is fed and starts
from.

    .venv/bin/python studies/per-graph-probe/learning_curve.py                      # both scenarios, ~40 min on 2 cores
    .venv/bin/python studies/per-graph-probe/learning_curve.py --scenarios maneuver --sizes 100 1000

Writes ``studies/per-graph-probe/results/learning_curve.{csv,md,png}``. The budget is the same for
every size, so the largest sizes are under-trained compared with the committed models
(``results/models/``): the curve shows what data buys at equal compute.
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(ROOT / "benchmarks"))  # the shared _common helper

from mustpass.data import fresh_test_set  # noqa: E402
from mustpass.data.oracle import rule_nearest_mandatory, rule_towards_end, score_ordering  # noqa: E402
from mustpass.graph import compile_graph  # noqa: E402
from mustpass.learn.features import gcn_operator  # noqa: E402
from mustpass.learn.model import GraphInputs, ModelConfig, MPNNConfig, ProbeModel, build_net  # noqa: E402
from mustpass.learn.train import (  # noqa: E402
    ARCH_DEFAULTS,
    TrainConfig,
    fit,
    local_search_ranking,
    model_ranking,
    read_samples,
)
from mustpass.scenarios import graph_hash, scenario  # noqa: E402

from _common import command, csv_stamp, markdown_table, stamp  # noqa: E402

OUT = ROOT / "studies" / "per-graph-probe" / "results"
PAIRS = ("longest", "all")
#: Architectures: the paper's, ours, and ours without the walk-heuristic features and
#: prior (distances only: what the network learns by itself).
ARCHS = {"paper": lambda: ModelConfig(), "mpnn": lambda: MPNNConfig(),
         "mpnn-distances": lambda: MPNNConfig(tour=False)}


def _subset(s: Any, roots: np.ndarray) -> Any:
    keep = np.isin(s.root, roots)
    return s.take(np.flatnonzero(keep))


def run(args: argparse.Namespace) -> list[dict[str, Any]]:
    torch.set_num_threads(args.threads)
    rows: list[dict[str, Any]] = []
    for name in args.scenarios:
        data = ROOT / "results" / f"{name}-exact" / "data.parquet"
        G = scenario(name)
        cg = compile_graph(G)
        ids = tuple(str(v) for v in cg.nodes)
        sides, _ = read_samples(data, {v: i for i, v in enumerate(ids)})
        rng = np.random.default_rng(0)
        val = sides["val"].take(rng.permutation(len(sides["val"]))[:args.val_samples])
        order = rng.permutation(np.unique(sides["train"].root))
        fresh = {p: fresh_test_set(data, p, graph=G) for p in PAIRS}
        rules = {"nearest_mandatory": lambda xs: rule_nearest_mandatory(G),
                 "towards_end": lambda xs: rule_towards_end(G),
                 "local_search": lambda xs: local_search_ranking(G, xs)}
        for rule, make in rules.items():
            sc = {p: score_ordering(make(fresh[p]), fresh[p]) for p in PAIRS}
            rows.append({"scenario": name, "model": rule, "roots": "", "samples": "", "epochs": "", "seconds": "",
                         "val_top1": "", **{f"{p}_top1": sc[p]["top1"] for p in PAIRS},
                         **{f"{p}_top3": sc[p]["top3"] for p in PAIRS}})
        inputs = GraphInputs.of(cg)
        for n_roots in args.sizes:
            if n_roots > len(order):
                print(f"{name}: only {len(order)} training roots, skipping {n_roots}", file=sys.stderr)
                continue
            tr = _subset(sides["train"], order[:n_roots])
            for arch in args.archs:
                mc = ARCHS[arch]()
                lr, bs = ARCH_DEFAULTS[mc.arch]
                steps = max(1, math.ceil(min(args.epochs * len(tr), args.max_samples) / bs))
                tc = TrainConfig(epochs=args.epochs, lr=lr, batch_size=bs, patience=args.patience, seed=0,
                                 max_steps=steps, lr_decay=args.lr_decay if mc.arch == "mpnn" else 1.0)
                torch.manual_seed(0)
                net = build_net(mc, cg.n, gcn_operator(cg) if mc.arch == "paper" else None)
                t0 = time.perf_counter()
                res = fit(net, inputs, tr, val, tc, progress=False)
                secs = time.perf_counter() - t0
                model = ProbeModel(net, ids, graph_hash(G), name, mc)
                sc = {p: score_ordering(model_ranking(model, G, fresh[p]), fresh[p]) for p in PAIRS}
                row = {"scenario": name, "model": arch, "roots": n_roots, "samples": len(tr), "epochs": res.epochs_run,
                       "seconds": round(secs, 1), "val_top1": res.best_val.get("top1", math.nan),
                       **{f"{p}_top1": sc[p]["top1"] for p in PAIRS}, **{f"{p}_top3": sc[p]["top3"] for p in PAIRS}}
                rows.append(row)
                print(" ".join(f"{k}={v:.4f}" if isinstance(v, float) else f"{k}={v}" for k, v in row.items()), flush=True)
    return rows


def write(rows: list[dict[str, Any]], args: argparse.Namespace, out: Path, elapsed: float, head: str) -> None:
    out.parent.mkdir(parents=True, exist_ok=True)
    with open(out.with_suffix(".csv"), "w", newline="") as f:
        f.write(csv_stamp(head))
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    pct = (lambda v: f"{100 * v:.1f}" if isinstance(v, float) else str(v))
    lines = [head, "", "# Learning curve: fresh held-out top-1 against labelled roots", "",
             f"Budget per fit: at most {args.epochs} epochs and {args.max_samples:,} training samples seen, early "
             f"stopping after {args.patience} epochs without a better top-1 on {args.val_samples:,} validation "
             f"samples; {args.threads} torch thread(s); whole run {elapsed / 60:.1f} min. "
             "Scores: top-1 (%) in the optimal set on the dataset's 2 x 2,000 held-out fresh instances "
             "(|M| uniform 1-10), the paper's pairs (10 % longest) and all pairs.", ""]
    for name in args.scenarios:
        sub = [r for r in rows if r["scenario"] == name]
        rules = [r for r in sub if r["roots"] == ""]
        lines += [f"## {name}", ""]
        header = ["roots", "samples", *(f"{a} paper's pairs" for a in args.archs), *(f"{a} all pairs" for a in args.archs),
                  *(f"{a} s" for a in args.archs)]
        body = []
        for n_roots in args.sizes:
            by = {r["model"]: r for r in sub if r["roots"] == n_roots}
            if not by:
                continue
            body.append([f"{n_roots:,}", f"{next(iter(by.values()))['samples']:,}",
                         *(pct(by[a]["longest_top1"]) if a in by else "-" for a in args.archs),
                         *(pct(by[a]["all_top1"]) if a in by else "-" for a in args.archs),
                         *(str(by[a]["seconds"]) if a in by else "-" for a in args.archs)])
        lines += [markdown_table(header, body), ""]
        lines += ["Rules on the same instances: " + "; ".join(
            f"{r['model']} {pct(r['longest_top1'])} (paper's pairs) / {pct(r['all_top1'])} (all pairs)" for r in rules), ""]
    out.with_suffix(".md").write_text("\n".join(lines) + "\n")

    from matplotlib.figure import Figure

    fig = Figure(figsize=(5 * len(args.scenarios), 4))
    for i, name in enumerate(args.scenarios):
        ax = fig.add_subplot(1, len(args.scenarios), i + 1)
        sub = [r for r in rows if r["scenario"] == name]
        for arch, color in zip(args.archs, ("tab:blue", "tab:orange", "tab:green", "tab:red")):
            pts = sorted((r["roots"], r["longest_top1"], r["all_top1"]) for r in sub if r["model"] == arch)
            if pts:
                ax.plot([p[0] for p in pts], [100 * p[1] for p in pts], "o-", color=color, label=f"{arch}, paper's pairs")
                ax.plot([p[0] for p in pts], [100 * p[2] for p in pts], "s--", color=color, alpha=0.6,
                        label=f"{arch}, all pairs")
        for r, style in zip((r for r in sub if r["roots"] == ""), (":", "-.", "--")):
            ax.axhline(100 * r["longest_top1"], color="grey", ls=style, lw=1, label=f"{r['model']}, paper's pairs")
        ax.set_xscale("log")
        ax.set_xlabel("labelled roots")
        ax.set_ylabel("fresh top-1 in the optimal set (%)")
        ax.set_title(name)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out.with_suffix(".png"), dpi=100)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenarios", nargs="+", default=["maneuver", "exploration"])
    p.add_argument("--sizes", nargs="+", type=int, default=[100, 300, 1000, 3000, 10000, 30000])
    p.add_argument("--archs", nargs="+", default=list(ARCHS), choices=list(ARCHS))
    p.add_argument("--epochs", type=int, default=20)
    p.add_argument("--max-samples", type=int, default=40_000, help="training samples seen per fit, at most")
    p.add_argument("--patience", type=int, default=3)
    p.add_argument("--lr-decay", type=float, default=0.85, help="mpnn: learning-rate factor per epoch")
    p.add_argument("--val-samples", type=int, default=3000)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--out", type=Path, default=OUT / "learning_curve")
    args = p.parse_args(argv)
    for name in args.scenarios:
        if not (ROOT / "results" / f"{name}-exact" / "data.parquet").is_file():
            p.error(f"results/{name}-exact/data.parquet is missing (mustpass dataset --oracle; see results/README.md)")
    head = stamp(None if argv is None else command([__file__, *argv]))
    t0 = time.perf_counter()
    rows = run(args)
    write(rows, args, args.out, time.perf_counter() - t0, head)
    print(f"wrote {args.out.with_suffix('.md')}, .csv, .png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
