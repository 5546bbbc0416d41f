"""One probe for every graph: the ``mpnn`` network trained on many generated graphs.

A per-graph model (:func:`mustpass.learn.train`) is bound to the graph it was trained
on and refuses any other. The ``mpnn`` architecture itself is not: its inputs are
distances divided by a graph statistic, its layers pass messages on the real arcs,
and its head scores each arc out of the start (:mod:`mustpass.learn.nets`). Trained
on the samples of many graphs at once, the same weights rank the start's neighbours
on any graph. Such a *general* model is made and used as::

    mustpass dataset --general --out results/general          # graphs + exact samples
    mustpass train --general results/general --out DIR        # the network

    from mustpass.learn import load_model
    model = load_model("general", G)        # the shipped model, for any graph G
    model.probabilities(inst)               # as a per-graph model

The dataset (:func:`mustpass.families.general_dataset`) holds graphs of the training
families (:data:`mustpass.families.TRAIN_FAMILIES`) and the exact Lemma 1 samples of
each, split *by graph*: validation (the epoch kept, early stopping) and test are
graphs the network never saw. The shipped model lives in
``mustpass/learn/models/general`` (:data:`GENERAL_DIR`).

The names of the general model live beside those of the per-graph one:
:mod:`mustpass.learn.samples` (:func:`read_general`), :mod:`mustpass.learn.metrics`
(:func:`evaluate_general`), :mod:`mustpass.learn.fitting` (:func:`fit_general`),
:mod:`mustpass.learn.training` (:func:`train_general`, :func:`training_report`),
:mod:`mustpass.learn.store` (:func:`load_general`, :data:`GENERAL_DIR`); this module
re-exports them under their first import path, and keeps the first command line,
``python -m mustpass.learn.general dataset|train ...``, deprecated: it warns
(:class:`DeprecationWarning`, and one line on stderr) and runs as before.
"""

from __future__ import annotations

import argparse
import json
import sys
import warnings
from typing import Sequence

import torch

from mustpass.learn.config import GENERAL_CONFIG
from mustpass.learn.fitting import fit_general
from mustpass.learn.metrics import evaluate_general, evaluate_general_sides
from mustpass.learn.probe import GeneralProbeModel
from mustpass.learn.samples import GraphSamples, read_general
from mustpass.learn.store import GENERAL_DIR, GENERAL_NAME, SCOPE, general_model, load_general, model_path
from mustpass.learn.training import train_general, training_report

__all__ = ["GENERAL_DIR", "GENERAL_NAME", "SCOPE", "GENERAL_CONFIG", "model_path", "GraphSamples", "GeneralProbeModel",
           "read_general", "fit_general", "evaluate_general", "evaluate_general_sides", "train_general",
           "training_report", "general_model", "load_general", "DEPRECATION", "main"]

#: What ``python -m mustpass.learn.general`` says before it runs.
DEPRECATION = ("python -m mustpass.learn.general is deprecated; use `mustpass dataset --general` "
               "and `mustpass train --general` (same options)")


def _warn_deprecated() -> None:
    """One line on stderr, and a :class:`DeprecationWarning` attributed to this module
    (not to ``__main__``): Python's default filters keep the warning off the terminal,
    where the line already says it, while callers and test runners that show
    deprecations see it."""
    print(f"warning: {DEPRECATION}", file=sys.stderr)
    warnings.warn_explicit(DEPRECATION, DeprecationWarning, __file__, 0, module="mustpass.learn.general")


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m mustpass.learn.general dataset|train ...`` (deprecated: see the module docstring)."""
    from mustpass.families import TRAIN_FAMILIES, general_dataset

    _warn_deprecated()
    p = argparse.ArgumentParser(prog="python -m mustpass.learn.general",
                                description="Generate a general dataset or train the general model (deprecated: "
                                            "`mustpass dataset --general`, `mustpass train --general`).")
    sub = p.add_subparsers(dest="command", required=True)
    q = sub.add_parser("dataset", help="generate graphs and their exact Lemma 1 samples")
    q.add_argument("--out", required=True)
    q.add_argument("--families", default=",".join(TRAIN_FAMILIES))
    q.add_argument("--count", type=int, default=500, help="graphs per family")
    q.add_argument("--nodes", default="10-80", help="size range LOW-HIGH")
    q.add_argument("--roots", type=int, default=40, help="roots per graph")
    q.add_argument("--child-share", type=float, default=1.0, help="share of Lemma 1 children kept")
    q.add_argument("--seed", type=int, default=0)
    t = sub.add_parser("train", help="train the general model on a general dataset")
    t.add_argument("dataset", nargs="+", help="general dataset directories (several are pooled)")
    t.add_argument("--out", default=str(GENERAL_DIR))
    t.add_argument("--epochs", type=int, default=50)
    t.add_argument("--lr", type=float, default=1e-3)
    t.add_argument("--lr-decay", type=float, default=1.0)
    t.add_argument("--batch-size", type=int, default=128)
    t.add_argument("--graphs-per-step", type=int, default=4)
    t.add_argument("--patience", type=int, default=6)
    t.add_argument("--eval-every", type=int, default=None)
    t.add_argument("--time-limit", type=float, default=None, help="seconds of fitting")
    t.add_argument("--val-cap", type=int, default=64, help="validation samples per graph during training")
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--threads", type=int, default=None, help="torch threads (default: torch's)")
    t.add_argument("--device", default="cpu", choices=("cpu", "cuda", "auto"))
    t.add_argument("--no-progress", action="store_true")
    args = p.parse_args(argv)
    if args.command == "dataset":
        lo, _, hi = args.nodes.partition("-")
        card = general_dataset(args.out, families=args.families.split(","), count=args.count,
                               n_range=(int(lo), int(hi or lo)), roots=args.roots, child_share=args.child_share,
                               seed=args.seed, progress=True)
        print(json.dumps(card, indent=1))
        return 0
    if args.threads:
        torch.set_num_threads(args.threads)
    model = train_general(args.dataset, args.out, epochs=args.epochs, lr=args.lr, lr_decay=args.lr_decay,
                          batch_size=args.batch_size, graphs_per_step=args.graphs_per_step, patience=args.patience,
                          eval_every=args.eval_every, time_limit=args.time_limit, val_cap=args.val_cap, seed=args.seed,
                          device=args.device, progress=not args.no_progress)
    print("\n".join(training_report(model, args.out)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
