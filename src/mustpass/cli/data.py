"""``mustpass generate | label | dataset``: the data pipeline (paper section 5).

Each command parses its arguments, calls :mod:`mustpass.data` (or
:func:`mustpass.families.general_dataset` for ``dataset --general``) and returns an
exit code (0 on success). Bad input raises a :class:`~mustpass.errors.MustpassError`
subclass, which :func:`mustpass.cli.main` prints as one line before exiting with 2.

::

    mustpass generate maneuver --out runs/maneuver --per-pair 6
    mustpass label runs/maneuver --solver paper --time-limit 3
    mustpass label runs/maneuver --scheduler tcp://scheduler-host:8786
    mustpass dataset runs/maneuver --out runs/maneuver/data.parquet --split root

At scale, without a solver: uniform draws, walked and labelled by the exact oracle::

    mustpass generate maneuver --out runs/big --count 50000 --cardinalities 1-10
    mustpass dataset runs/big --out runs/big/data.parquet --oracle --holdout 2000

Many generated graphs with their exact samples, for the general model::

    mustpass dataset --general --out runs/general --count 500 --nodes 10-80
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from mustpass.cli._argtypes import (
    fraction,
    non_negative_float,
    non_negative_int,
    positive_int,
)
from mustpass.cli._common import UsageError, reject
from mustpass.data.generate import DEFAULT_CARDINALITIES, DatasetError

__all__ = ["register", "cmd_generate", "cmd_label", "cmd_dataset", "LARGE_GRAPH_NODES"]


def _cardinalities(text: str) -> tuple[int, ...]:
    """``"0,1,2"`` or ranges ``"1-10"`` (inclusive), or both: ``"0,2-4"``."""
    cards: list[int] = []
    try:
        for t in (t.strip() for t in text.split(",")):
            if not t:
                continue
            lo, sep, hi = t.partition("-")
            cards.extend(range(int(lo), int(hi) + 1) if sep else [int(t)])
    except ValueError:
        raise DatasetError(f"--cardinalities: expected integers or ranges like 1-10 separated by commas, "
                           f"got {text!r}") from None
    if not cards:
        raise DatasetError("--cardinalities: give at least one size")
    return tuple(cards)


def _size_range(text: str) -> tuple[int, int]:
    """``--nodes``: ``"LOW-HIGH"`` or one size ``"N"``."""
    lo, _, hi = text.strip().partition("-")
    try:
        low, high = int(lo), int(hi or lo)
    except ValueError:
        raise UsageError(f"--nodes: expected a size range LOW-HIGH like 10-80, got {text!r}") from None
    if not 0 < low <= high:
        raise UsageError(f"--nodes: expected 0 < LOW <= HIGH, got {text!r}")
    return low, high


_DEFAULT_CARDINALITIES = ",".join(map(str, DEFAULT_CARDINALITIES))
#: From this many nodes on, ``generate`` says up front what the pair selection costs.
LARGE_GRAPH_NODES = 2_000


def cmd_generate(args: argparse.Namespace) -> int:
    from mustpass.data.generate import check_cardinalities, generate_directory
    from mustpass.scenarios import resolve_graph, scenario_names

    G = resolve_graph(args.graph)
    spec = str(args.graph).strip().lower()
    graph_id = spec if spec in scenario_names() else (G.graph.get("name") or str(args.graph))
    cards = _cardinalities(args.cardinalities)
    if args.cardinalities != _DEFAULT_CARDINALITIES:  # sizes the user asked for must all fit
        check_cardinalities(G, cards)
    n = G.number_of_nodes()
    if n > LARGE_GRAPH_NODES:  # said before the work: all-pairs distances come first
        print(f"mustpass generate: {n:,} nodes, {n * (n - 1):,} ordered pairs: the all-pairs shortest paths "
              f"behind the pair selection take about {8 * n * n / 2**20:,.0f} MiB and a while", file=sys.stderr)
    m = generate_directory(G, args.out, graph_id=graph_id, decimation=args.decimation,
                           cardinalities=cards, per_pair=args.per_pair,
                           seed=args.seed, count=args.count, all_pairs_share=args.all_pairs_share)
    counts = ", ".join(f"|M|={c}: {k}" for c, k in m["counts"].items())
    print(f"{m['instances']} instances of {m['graph_id']} ({m['pairs']['kept']} of "
          f"{m['pairs']['reachable']} pairs kept) in {args.out}")
    print(f"  {counts}")
    return 0


def cmd_label(args: argparse.Namespace) -> int:
    from mustpass.data.label import label_directory

    options: dict[str, Any] = {}
    for item in args.option or []:
        key, sep, val = item.partition("=")
        if not sep or not key:
            raise DatasetError(f"--option: expected KEY=VALUE, got {item!r}")
        try:
            options[key] = json.loads(val)
        except json.JSONDecodeError:
            options[key] = val
    s = label_directory(args.dir, solver=args.solver, time_limit=args.time_limit, workers=args.workers,
                        scheduler=args.scheduler, progress=not args.no_progress, **options)
    print(f"labelled {s.labelled} now, {s.already} before, {s.total} in all "
          f"({s.elapsed_s:.1f} s; statuses: {json.dumps(s.statuses, sort_keys=True)})")
    if s.duplicates or s.torn:
        print(f"note: {s.duplicates} duplicate label(s) kept first, {s.torn} torn line(s) ignored")
    print()
    print(s.table.to_markdown(), end="")
    return 0


def _holdout(args: argparse.Namespace) -> tuple[Any, ...]:
    from mustpass.data.dataset import Holdout

    if not args.holdout:
        return ()
    k = _cardinalities(args.holdout_cardinalities)
    k_range = (min(k), max(k))
    return tuple(Holdout(pairs, args.holdout, k_range, args.holdout_seed + i)
                 for i, pairs in enumerate(("longest", "all")))


#: ``dataset``'s flags for one labelled directory and those for ``--general`` (attribute -> flag).
_PER_GRAPH = {"dir": "DIR", "val_share": "--val-share", "test_share": "--test-share"}
_GENERAL_ONLY = {"families": "--families", "count": "--count", "nodes": "--nodes", "roots": "--roots",
                 "child_share": "--child-share"}


def cmd_dataset(args: argparse.Namespace) -> int:
    prog = "mustpass dataset"
    if getattr(args, "general", False):
        return _general_dataset(args)
    reject(args, {k: v for k, v in _GENERAL_ONLY.items() if hasattr(args, k)}, "needs --general", prog)
    if args.dir is None:
        raise UsageError("the following arguments are required: dir", prog)
    from mustpass.data.dataset import build_dataset, card_path

    out = args.out if args.out is not None else "data.parquet"
    card = build_dataset(args.dir, out, split=args.split, val_share=args.val_share, test_share=args.test_share,
                         seed=args.seed, walks="oracle" if args.oracle else "labels", holdout=_holdout(args))
    c = card["counts"]
    print(f"{c['samples']} samples from {c['roots']} roots ({c['duplicates_removed']} duplicates removed, "
          f"{c['conflicts']} conflicts, {c['held_out']} held out): train {c['train']}, val {c['val']}, "
          f"test {c['test']}, split {args.split}")
    print(f"wrote {out} and {card_path(out)}")
    return 0


def _general_dataset(args: argparse.Namespace) -> int:
    """``mustpass dataset --general``: :func:`mustpass.families.general_dataset`; prints its card."""
    from mustpass.families import TRAIN_FAMILIES, general_dataset

    prog = "mustpass dataset"
    reject(args, _PER_GRAPH, "is for one labelled directory; --general generates its own graphs", prog)
    if args.split != "root" or args.oracle or args.holdout:
        flag = "--split" if args.split != "root" else "--oracle" if args.oracle else "--holdout"
        raise UsageError(f"{flag} is for one labelled directory; --general splits by graph, labelled by the "
                         "exact oracle", prog)
    if args.out is None:
        raise UsageError("--general needs --out DIR (the dataset directory to write)", prog)
    families = [f.strip() for f in (args.families or ",".join(TRAIN_FAMILIES)).split(",") if f.strip()]
    if not families:
        raise UsageError("--families: give at least one family", prog)
    card = general_dataset(args.out, families=families, count=500 if args.count is None else args.count,
                           n_range=_size_range(args.nodes or "10-80"), roots=40 if args.roots is None else args.roots,
                           child_share=1.0 if args.child_share is None else args.child_share, seed=args.seed,
                           progress=True)
    print(json.dumps(card, indent=1))
    return 0


def register(sub: Any) -> None:
    """Add ``generate``, ``label`` and ``dataset`` to an argparse sub-parsers object."""
    q = sub.add_parser("generate", help="sample instances of a graph into a dataset directory (paper 5.2)")
    q.add_argument("graph", help="graph file or scenario name (maneuver, exploration)")
    q.add_argument("--out", required=True, help="dataset directory to create")
    q.add_argument("--decimation", type=fraction, default=0.9,
                   help="share of (s, d) pairs dropped, shortest first (default 0.9)")
    q.add_argument("--cardinalities", default=_DEFAULT_CARDINALITIES,
                   help="mandatory-set sizes, comma separated (default 0,1,2,4,6,8,10)")
    q.add_argument("--per-pair", type=positive_int, default=1, help="mandatory sets per pair and size (default 1)")
    q.add_argument("--count", type=positive_int, default=None,
                   help="draw this many distinct instances uniformly (pair, size, set) instead of per pair")
    q.add_argument("--all-pairs-share", type=fraction, default=0.0,
                   help="with --count: share of draws from all reachable pairs, not only the kept ones (default 0)")
    q.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    q.set_defaults(func=cmd_generate)

    q = sub.add_parser("label", help="solve every instance of a dataset directory (resumable)")
    q.add_argument("dir", help="dataset directory made by `mustpass generate`")
    q.add_argument("--solver", default="paper", help="solver name (default paper)")
    q.add_argument("--time-limit", type=non_negative_float, default=3.0, help="seconds per instance (default 3)")
    q.add_argument("--workers", type=positive_int, default=None, help="local worker processes (default: all cores)")
    q.add_argument("--scheduler", default=None, help="tcp://HOST:PORT of a Dask scheduler to run on")
    q.add_argument("--option", action="append", metavar="KEY=VALUE",
                   help="solver option (value parsed as JSON when it can be); repeatable")
    q.add_argument("--no-progress", action="store_true", help="no progress bar")
    q.set_defaults(func=cmd_label)

    q = sub.add_parser("dataset", help="split solved instances by Lemma 1 into a Parquet dataset")
    q.add_argument("dir", nargs="?", default=None, help="labelled dataset directory (none with --general)")
    q.add_argument("--out", default=None,
                   help="Parquet file (default data.parquet); with --general, the dataset directory to write")
    q.add_argument("--split", choices=["root", "paper"], default="root",
                   help="root: a root's samples on one side, train/val/test (default); "
                        "paper: shuffle then cut, 80/20 train/test")
    q.add_argument("--val-share", type=fraction, default=None,
                   help="share of samples on the val side (default 0.15 by root, 0 for paper)")
    q.add_argument("--test-share", type=fraction, default=None,
                   help="share of samples on the test side (default 0.15 by root, 0.2 for paper)")
    q.add_argument("--seed", type=int, default=0, help="shuffle seed (default 0); with --general, the graphs' seed")
    q.add_argument("--oracle", action="store_true",
                   help="no labels needed: every instance is a root, walked by the exact oracle (solver oracle-dp)")
    q.add_argument("--holdout", type=non_negative_int, default=0, metavar="N",
                   help="drop the samples equal to the first N fresh instances on the paper's pairs and on all "
                        "pairs (recorded in the card; mustpass.data.fresh_test_set draws them back)")
    q.add_argument("--holdout-seed", type=int, default=1000,
                   help="seed of the paper's-pairs holdout, +1 for all pairs (default 1000)")
    q.add_argument("--holdout-cardinalities", default="1-10", help="|M| range of the holdout (default 1-10)")
    q.add_argument("--general", action="store_true",
                   help="no DIR: generate graphs of the training families and their exact Lemma 1 samples, split "
                        "by graph, for `mustpass train --general` (writes graphs.parquet, data.parquet, card.json "
                        "into --out; prints the card)")
    q.add_argument("--families", default=None,
                   help="--general: graph families, comma separated (default terrain,grid,geometric)")
    q.add_argument("--count", type=positive_int, default=None, help="--general: graphs per family (default 500)")
    q.add_argument("--nodes", default=None, metavar="LOW-HIGH", help="--general: graph size range (default 10-80)")
    q.add_argument("--roots", type=positive_int, default=None, help="--general: roots per graph (default 40)")
    q.add_argument("--child-share", type=fraction, default=None,
                   help="--general: share of Lemma 1 children kept (default 1)")
    q.set_defaults(func=cmd_dataset)
