"""``mustpass train | evaluate``: the probe network (paper sections 5.4 and 6).

Everything that needs torch is imported inside the commands, so building the parser
(and ``mustpass solve``) never loads it.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from mustpass.cli._argtypes import (
    non_negative_float,
    non_negative_int,
    positive_float,
    positive_int,
)
from mustpass.cli._common import UsageError, graph_args, read_graph, reject

__all__ = ["register", "cmd_train", "cmd_evaluate", "ARCHS", "LOSSES", "ARCH_DEFAULTS"]

#: ``train``'s choices and per-architecture (learning rate, batch size) defaults, as
#: :mod:`mustpass.learn` defines them (a test keeps them equal): spelt out here so
#: that building the parser never imports torch.
ARCHS = ("mpnn", "paper")
LOSSES = ("set", "label")
ARCH_DEFAULTS = {"paper": (1e-4, 32), "mpnn": (1e-3, 128)}

#: The flags only ``train --general`` takes (attribute -> flag).
_GENERAL_ONLY = {"graphs_per_step": "--graphs-per-step", "val_cap": "--val-cap"}
_TORCH = "pip install -e '.[learn]'"


def cmd_train(args: argparse.Namespace) -> int:
    prog = "mustpass train"
    if not args.general:
        reject(args, _GENERAL_ONLY, "needs --general (a per-graph model validates every sample)", prog)
        if args.out is None:
            raise UsageError("the following arguments are required: --out", prog)
        if Path(args.out).exists() and not Path(args.out).is_dir():  # said before the training, not after
            raise UsageError(f"--out {args.out}: exists and is not a directory")
    try:
        from mustpass.learn import train
    except ImportError:
        raise UsageError(f"mustpass train needs PyTorch: {_TORCH}") from None
    if args.general:
        return _train_general(args)
    if args.threads:
        import torch

        torch.set_num_threads(args.threads)
    if len(args.dataset) > 1:
        raise UsageError(f"a per-graph model trains on one dataset, got {len(args.dataset)}; several dataset "
                         "directories are pooled only with --general")
    model = train(args.dataset[0], args.out, arch=args.arch, loss=args.loss, epochs=args.epochs or 200, lr=args.lr,
                  batch_size=args.batch_size, patience=args.patience or 10, seed=args.seed, max_steps=args.max_steps,
                  lr_decay=args.lr_decay, time_limit=args.time_limit, eval_every=args.eval_every, device=args.device,
                  progress=not args.no_progress)
    m, t = model.meta["metrics"], model.meta["training"]
    print(f"model written to {args.out} ({model.config.arch}, best epoch {t['best_epoch']} of {t['epochs_run']}, "
          f"{t['seconds']:.0f} s)")
    for side in ("val", "test"):
        if m[side].get("count"):
            rules = ", ".join(f"{name} {r[side]['top1']:.4f}" for name, r in m["rules"].items() if side in r)
            print(f"{side} ({m[side]['count']} samples): top-1 {m[side]['top1']:.4f}, label accuracy "
                  f"{m[side]['label']:.4f}, top-3 {m[side]['top3']:.4f}; top-1 of the rules: {rules}")
    for pairs, f in m.get("fresh", {}).items():
        print(f"fresh, {pairs} pairs ({f['model']['count']} instances): top-1 {f['model']['top1']:.4f}, top-3 "
              f"{f['model']['top3']:.4f}; nearest_mandatory {f['nearest_mandatory']['top1']:.4f}, "
              f"towards_end {f['towards_end']['top1']:.4f}")
    return 0


def _train_general(args: argparse.Namespace) -> int:
    """``mustpass train --general``: :func:`mustpass.learn.train_general` on general datasets."""
    from mustpass.learn import GENERAL_DIR, train_general, training_report

    if args.arch != "mpnn" or args.loss != "set":
        raise UsageError("--general trains the mpnn with the tie-aware loss: --arch paper and --loss label are "
                         "bound to one graph's node list")
    out = Path(args.out if args.out is not None else GENERAL_DIR)
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {out}: exists and is not a directory")
    for d in args.dataset:
        if not Path(d).is_dir():
            raise UsageError(f"{d}: --general needs a dataset directory from `mustpass dataset --general` "
                             "(graphs.parquet, data.parquet, card.json)")
    if args.threads:
        import torch

        torch.set_num_threads(args.threads)
    kwargs = {k: v for k, v in (("lr", args.lr), ("batch_size", args.batch_size),
                                ("graphs_per_step", args.graphs_per_step), ("val_cap", args.val_cap)) if v is not None}
    model = train_general(args.dataset, out, epochs=args.epochs or 50, patience=args.patience or 6,
                          seed=args.seed, max_steps=args.max_steps, lr_decay=args.lr_decay, time_limit=args.time_limit,
                          eval_every=args.eval_every, device=args.device, progress=not args.no_progress, **kwargs)
    print("\n".join(training_report(model, out)))
    return 0


def cmd_evaluate(args: argparse.Namespace) -> int:
    from mustpass.evaluate import PAPER_SIZES, evaluate, write_tables

    try:
        import mustpass.learn  # noqa: F401
    except ImportError:
        raise UsageError(f"mustpass evaluate needs PyTorch: {_TORCH}") from None
    if Path(args.out).exists() and not Path(args.out).is_dir():
        raise UsageError(f"--out {args.out}: exists and is not a directory")
    G = read_graph(args)
    per = args.per_cardinality or PAPER_SIZES.get(str(G.graph.get("name", "")).lower(), 100)
    evaluate(G, args.model, args.out, per_cardinality=per, time_limit=args.time_limit, seed=args.seed,
             workers=args.workers, probe_path=args.probe_path, backtrack_limit=args.backtrack_limit,
             progress=not args.no_progress)
    cmd = (f"mustpass evaluate {args.graph} --model {args.model} --out {args.out} --per-cardinality {per}"
           + (f" --probe-path {args.probe_path}" if args.probe_path != "follow" else "")
           + (f" --time-limit {args.time_limit:g}" if args.time_limit != 3.0 else "")
           + (f" --backtrack-limit {args.backtrack_limit}" if args.backtrack_limit else ""))
    print(write_tables(args.out, command=cmd))
    print(f"per-instance rows: {Path(args.out) / 'instances.csv'}; plot: {Path(args.out) / 'solved_vs_time.png'}")
    return 0


def register(sub: Any) -> None:
    """Add ``train`` and ``evaluate`` to an argparse sub-parsers object."""
    q = sub.add_parser("train", help="train the probe network on a dataset (paper section 5.4)")
    q.add_argument("dataset", nargs="+", help="Parquet dataset from `mustpass dataset`; with --general, a directory "
                                              "from `mustpass dataset --general` (several are pooled)")
    q.add_argument("--out", default=None,
                   help="model directory to write (required; with --general the default is the shipped model's "
                        "directory, mustpass/learn/models/general in the package, which it replaces)")
    q.add_argument("--general", action="store_true",
                   help="train the graph-size-free general model (any graph; mpnn, tie-aware loss) on a general "
                        "dataset of many graphs")
    q.add_argument("--arch", choices=ARCHS, default="mpnn",
                   help="mpnn: message passing with distance features and a per-neighbour head (default); "
                        "paper: the paper's GCN with a |V|-wide output")
    q.add_argument("--loss", choices=LOSSES, default="set",
                   help="set: -log of the probability of the optimal next nodes (default); "
                        "label: the paper's cross-entropy against the one target")
    q.add_argument("--epochs", type=positive_int, default=None, help="most epochs (default 200; --general 50)")
    q.add_argument("--lr", type=positive_float, default=None,
                   help="Adam learning rate (default: " + ", ".join(f"{a} {v[0]:g}" for a, v in ARCH_DEFAULTS.items())
                        + "; the paper's is 1e-4)")
    q.add_argument("--batch-size", type=positive_int, default=None,
                   help="mini-batch size (default: " + ", ".join(f"{a} {v[1]}" for a, v in ARCH_DEFAULTS.items())
                        + "; the paper's is 32)")
    q.add_argument("--graphs-per-step", type=positive_int, default=None,
                   help="--general: graphs in each optimiser step, one chunk of the batch from each (default 4)")
    q.add_argument("--val-cap", type=non_negative_int, default=None,
                   help="--general: validation samples per graph during training besides its roots (default 64; "
                        "the final metrics read all)")
    q.add_argument("--lr-decay", type=positive_float, default=1.0, help="learning rate factor after each epoch")
    q.add_argument("--patience", type=positive_int, default=None,
                   help="early stopping: epochs without a better validation top-1 (default 10; --general 6)")
    q.add_argument("--seed", type=int, default=0, help="seed of the weights and the batch order (default 0)")
    q.add_argument("--max-steps", type=positive_int, default=None, help="stop after this many optimiser steps")
    q.add_argument("--eval-every", type=positive_int, default=None,
                   help="also validate every N optimiser steps (default: at the end of each epoch only); patience "
                        "then counts validations")
    q.add_argument("--threads", type=positive_int, default=None, help="torch threads (default: torch's)")
    q.add_argument("--time-limit", type=positive_float, default=None,
                   help="seconds of fitting; training stops after the step that passes it (best validated weights "
                        "kept)")
    q.add_argument("--device", default="cpu", choices=("cpu", "cuda", "auto"),
                   help="where to train (default cpu; auto: CUDA when available)")
    q.add_argument("--no-progress", action="store_true", help="no progress bar")
    q.set_defaults(func=cmd_train)

    q = sub.add_parser("evaluate", help="reference vs network probing on fresh instances (paper section 6)")
    graph_args(q, json_flag=False)
    q.add_argument("--model", required=True,
                   help="model directory from `mustpass train`, or general: the general model shipped with the package")
    q.add_argument("--out", required=True, help="output directory (resumable)")
    q.add_argument("--per-cardinality", type=positive_int, default=None,
                   help="instances per |M| in 3,5,7,9 (default: the paper's 252 / 552)")
    q.add_argument("--time-limit", type=non_negative_float, default=3.0,
                   help="seconds per solve (paper: 3)")
    q.add_argument("--seed", type=int, default=1, help="seed of the instance draw")
    q.add_argument("--workers", type=positive_int, default=1, help="solver processes (each loads the model)")
    q.add_argument("--probe-path", choices=("follow", "walk", "dijkstra"), default="follow",
                   help="the paper solver's probe after the root decision: the shortest path on from the chosen "
                        "first node (follow, default), a heuristic walk on from it through the other mandatory "
                        "nodes (walk) or the static start-to-end path (dijkstra)")
    q.add_argument("--backtrack-limit", type=positive_int, default=None, metavar="N",
                   help="also stop each paper search after N backtracks: proved counts that do not move with the "
                        "machine's load (give a --time-limit long enough not to bind)")
    q.add_argument("--no-progress", action="store_true", help="no progress bar")
    q.set_defaults(func=cmd_evaluate)
