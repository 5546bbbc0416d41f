"""Exact labels at scale: roots per second and dataset build time for 50,000 roots.

For each scenario (``maneuver``, ``exploration``) one directory of ``--roots`` roots is
generated (``mustpass generate SCENARIO --count N --cardinalities 1-10``: the paper's
pairs, the 10 % longest, ``|M|`` uniform in 1..10, distinct instances), then turned
into a dataset two ways:

* ``oracle``: ``build_dataset(walks="oracle")`` (``mustpass dataset DIR --oracle``): the
  exact oracle walks every root and gives every sample's optimal next set from one
  backward Held–Karp DP per root; no solver runs. One process.
* ``label dp`` + ``dataset``: ``label_directory(solver="dp", workers=2)`` (``mustpass
  label DIR --solver dp --workers 2``, spawned processes, start-up included), then
  ``build_dataset`` on the labelled walks (the oracle still gives the optimal sets and
  checks every labelled step).

A second table scores the hand-made orderings against the exact optimal sets on
2,000 fresh instances per scenario and kind of pair (top-1: the first-ranked
neighbour is an optimal next node).

Run: ``.venv/bin/python studies/labelling/labelling_scale.py [--roots N] [--quick]``
(``--quick``: 2,000 roots and 300 fresh instances, to check the script; prints
only). Prints Markdown and writes ``studies/labelling/results/labelling_scale.md``.
"""

from __future__ import annotations

import argparse
import resource
import shutil
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))  # the shared _common helper
from _common import ROOT, command, markdown_table, stamp  # noqa: E402

from mustpass.data import (  # noqa: E402
    DEFAULT_HOLDOUT,
    Oracle,
    build_dataset,
    fresh_instances,
    generate_directory,
    label_directory,
    rule_nearest_mandatory,
    rule_towards_end,
    score_ordering,
)
from mustpass.scenarios import scenario  # noqa: E402

OUT = ROOT / "studies" / "labelling" / "results"
SCENARIOS = ("maneuver", "exploration")


def _cpu() -> float:
    """CPU seconds of this process and its reaped children (the labelling workers)."""
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return time.process_time() + kids.ru_utime + kids.ru_stime


def _timed(fn):  # type: ignore[no-untyped-def]
    """``(wall s, CPU s, result)``: CPU time is what other load on the machine inflates least."""
    t, c = time.perf_counter(), _cpu()
    out = fn()
    return time.perf_counter() - t, _cpu() - c, out


def scale_rows(root: Path, roots: int) -> list[list[object]]:
    rows: list[list[object]] = []
    for name in SCENARIOS:
        base = root / name
        t_gen, c_gen, m = _timed(lambda: generate_directory(scenario(name), base, graph_id=name, count=roots,
                                                     cardinalities=range(1, 11), seed=0))
        t_or, c_or, card = _timed(lambda: build_dataset(base, base / "oracle.parquet", walks="oracle",
                                                  holdout=DEFAULT_HOLDOUT))
        c = card["counts"]
        size = (base / "oracle.parquet").stat().st_size / 2**20
        rows.append([name, m["instances"], "generate", f"{t_gen:.1f}", f"{c_gen:.1f}",
                     f"{m['instances'] / t_gen:,.0f}", "", ""])
        rows.append([name, c["roots"], "oracle (walks + optimal sets)", f"{t_or:.1f}", f"{c_or:.1f}",
                     f"{c['roots'] / t_or:,.0f}",
                     f"{c['samples']:,} ({c['samples_before_dedup']:,} before dedup, {c['held_out']:,} held out)",
                     f"{size:.1f}"])
        print(" | ".join(map(str, rows[-1])), file=sys.stderr, flush=True)
        lab = root / f"{name}-dp"
        shutil.copytree(base, lab, ignore=shutil.ignore_patterns("*.parquet", "*.card.json"))
        t_lab, c_lab, s = _timed(lambda: label_directory(lab, solver="dp", workers=2, progress=False))
        rows.append([name, s.labelled, "label --solver dp --workers 2", f"{t_lab:.1f}", f"{c_lab:.1f}",
                     f"{s.labelled / t_lab:,.0f}", f"optimal {s.statuses.get('optimal', 0):,}", ""])
        print(" | ".join(map(str, rows[-1])), file=sys.stderr, flush=True)
        t_ds, c_ds, card = _timed(lambda: build_dataset(lab, lab / "data.parquet", holdout=DEFAULT_HOLDOUT))
        c = card["counts"]
        rows.append([name, c["roots"], "dataset from dp labels", f"{t_ds:.1f}", f"{c_ds:.1f}",
                     f"{c['roots'] / t_ds:,.0f}",
                     f"{c['samples']:,}", f"{(lab / 'data.parquet').stat().st_size / 2**20:.1f}"])
        print(" | ".join(map(str, rows[-1])), file=sys.stderr, flush=True)
    return rows


def rule_rows(n: int) -> list[list[object]]:
    rows: list[list[object]] = []
    for name in SCENARIOS:
        o = Oracle(scenario(name))
        for pairs in ("longest", "all"):
            seed = 1000 if pairs == "longest" else 1001
            t, _, inst = _timed(lambda: fresh_instances(o, n, pairs, (1, 10), seed=seed))
            for rule_name, rule in (("nearest mandatory node", rule_nearest_mandatory(o)),
                                    ("shortest path to the end (paper's probe)", rule_towards_end(o))):
                r = score_ordering(rule, inst)
                rows.append([name, pairs, rule_name, r["count"], f"{r['top1']:.1%}", f"{r['top3']:.1%}",
                             f"{r['label']:.1%}", f"{r['chance']:.1%}", f"{len(inst) / t:,.0f}"])
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--roots", type=int, default=50_000, help="roots per scenario (default 50000)")
    ap.add_argument("--quick", action="store_true", help="2,000 roots, 300 fresh instances")
    args = ap.parse_args(argv)
    roots, fresh = (2000, 300) if args.quick else (args.roots, 2000)
    head = stamp(None if argv is None else command([__file__, *argv]))
    with tempfile.TemporaryDirectory(prefix="mustpass-scale-") as tmp:
        rows = scale_rows(Path(tmp), roots)
    rules = rule_rows(fresh)
    text = (
        f"{head}\n\n# Exact labels at scale{' (quick sample)' if args.quick else ''}\n\n"
        f"{roots:,} roots per scenario: the paper's pairs (10 % longest), |M| uniform in 1..10, distinct; "
        "datasets hold out the 2 x 2,000 fresh instances of `DEFAULT_HOLDOUT`. roots/s = roots / wall; "
        "CPU s: this process and its workers (what the machine's load inflates least).\n\n"
        + markdown_table(["graph", "roots", "step", "wall s", "CPU s", "roots/s", "samples", "Parquet MiB"], rows,
                         ["l", "r", "l", "r", "r", "r", "l", "r"])
        + f"\n\n## Hand-made orderings against the exact optimal sets ({fresh:,} fresh instances each)\n\n"
        "Fresh instances: `fresh_instances(G, n, pairs, (1, 10), seed)` (seeds 1000 / 1001, the holdout's); "
        "top-1: the first-ranked neighbour is optimal; top-3: one of the first three is; label: the first is "
        "the oracle's own next node; chance: top-1 of a random order of the neighbours; instances/s: fresh "
        "instances with their optimal sets drawn per second.\n\n"
        + markdown_table(["graph", "pairs", "ordering", "instances", "top-1", "top-3", "label", "chance",
                          "instances/s"], rules, ["l", "l", "l", "r", "r", "r", "r", "r", "r"])
        + "\n"
    )
    if not args.quick:
        OUT.mkdir(parents=True, exist_ok=True)
        (OUT / "labelling_scale.md").write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
