"""Paired comparison of proofs between probing configurations, from the committed runs.

``studies/general-probe/probing_general.py`` under a backtrack limit is deterministic, so its
CSVs say, instance by instance, which configurations proved it. Two configurations
run on the same instances are compared by their *discordant* instances: those one
proves and the other does not (the instances both or neither prove say nothing
about which is better). Per scenario and pooled over both:

* proved by each, and by one only;
* the two-sided exact sign test on the discordant instances (McNemar's exact
  test): how often chance alone would split them at least this unevenly;
* the difference in the share proved, B - A, with its 95 % interval for matched
  pairs (Wald).

Rows are read from the CSVs in the order given; a later file's row for the same
scenario, instance and configuration replaces an earlier one (so the re-run of the
shipped general model replaces the older model's rows). Only instances that both
configurations of a pair were run on are compared.

Run: ``.venv/bin/python studies/general-probe/probing_paired.py`` (a second; reads the
``studies/general-probe/results/probing_general_backtracks_*.csv`` of :data:`PLAIN`,
:data:`BOUND` and :data:`WALK`, writes
``studies/general-probe/results/probing_paired.md``).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any, Iterable

from scipy.stats import binomtest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))  # the shared _common helper
from _common import ROOT, command, markdown_table, read_csv, stamp  # noqa: E402

RESULTS = ROOT / "studies" / "general-probe" / "results"
#: The backtrack-limited runs without the walk bound, in override order: the first
#: sample (the older general model), its re-run with the shipped one, the second
#: sample, and the rest of maneuver's evaluation set.
PLAIN = ("probing_general_backtracks_100", "probing_general_backtracks_100_multistart",
         "probing_general_backtracks_second_100", "probing_general_backtracks_rest_52")
#: The backtrack-limited runs with the walk bound: both samples.
BOUND = ("probing_general_backtracks_bound_100", "probing_general_backtracks_bound_second_100")
#: The backtrack-limited run with the walk probe: the first sample.
WALK = ("probing_general_backtracks_walk_100",)
PAIRS = (("probing (per-graph)", "probing (general)"), ("reference", "probing (general)"),
         ("reference", "probing (per-graph)"),
         ("probing (per-graph) + bound", "probing (general) + bound"),
         ("reference + bound", "probing (general) + bound"),
         ("reference + bound", "probing (per-graph) + bound"),
         ("probing (per-graph) + walk probe", "probing (general) + walk probe"),
         ("reference", "probing (general) + walk probe"))


def paired(proved_a: set[str], proved_b: set[str], ids: Iterable[str]) -> dict[str, Any]:
    """Discordant counts, exact sign-test p and the matched-pairs difference B - A
    (share of ``ids``) with its 95 % Wald interval."""
    ids = set(ids)
    a, b = proved_a & ids, proved_b & ids
    n, only_a, only_b = len(ids), len(a - b), len(b - a)
    m = only_a + only_b
    p = binomtest(only_a, m, 0.5).pvalue if m else 1.0
    diff = (only_b - only_a) / n if n else 0.0
    se = math.sqrt(max(0.0, m - (only_b - only_a) ** 2 / n)) / n if n else 0.0
    return {"n": n, "a": len(a), "b": len(b), "only_a": only_a, "only_b": only_b, "p": p,
            "diff": diff, "low": diff - 1.96 * se, "high": diff + 1.96 * se}


def read_rows(paths: Iterable[Path]) -> dict[tuple[str, str, str], dict[str, str]]:
    """(scenario, id, config) -> row, later files replacing earlier ones."""
    rows: dict[tuple[str, str, str], dict[str, str]] = {}
    for path in paths:
        for r in read_csv(path):
            rows[(r["scenario"], r["id"], r["config"])] = r
    return rows


def compare(rows: dict[tuple[str, str, str], dict[str, str]], a: str, b: str) -> list[tuple[str, dict[str, Any]]]:
    """:func:`paired` per scenario and pooled, on the instances run under both ``a`` and ``b``."""
    out = []
    pooled: list[tuple[set[str], set[str], set[str]]] = []
    for sc in sorted({k[0] for k in rows}):
        ran = {cfg: {i for (s, i, c) in rows if s == sc and c == cfg} for cfg in (a, b)}
        ids = ran[a] & ran[b]
        if not ids:
            continue
        proved = [{i for i in ids if rows[(sc, i, cfg)]["status"] == "optimal"} for cfg in (a, b)]
        out.append((sc, paired(proved[0], proved[1], ids)))
        pooled.append(tuple({f"{sc}/{i}" for i in s} for s in (proved[0], proved[1], ids)))
    if len(out) > 1:
        out.append(("both", paired(set().union(*(x[0] for x in pooled)), set().union(*(x[1] for x in pooled)),
                                   set().union(*(x[2] for x in pooled)))))
    return out


def table(rows: dict[tuple[str, str, str], dict[str, str]], pairs: Iterable[tuple[str, str]]) -> str:
    body = []
    for a, b in pairs:
        for sc, r in compare(rows, a, b):
            body.append([f"{a} / {b}", sc, r["n"], r["a"], r["b"], r["only_a"], r["only_b"], f"{r['p']:.2f}",
                         f"{100 * r['diff']:+.2f}", f"[{100 * r['low']:+.2f}, {100 * r['high']:+.2f}]"])
    return markdown_table(["A / B", "scenario", "instances", "A proved", "B proved", "A only", "B only",
                           "sign test p", "B - A (points)", "95 % interval"], body)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--results", default=str(RESULTS), help="folder of the probing_general CSVs")
    p.add_argument("--out", default=str(RESULTS / "probing_paired.md"))
    args = p.parse_args(argv)
    folder = Path(args.results)
    lines = [stamp(None if argv is None else command([__file__, *argv])), "",
             "# Paired comparison of proofs, 40,000 backtracks", "",
             "From the committed runs of "
             "`studies/general-probe/probing_general.py` under a limit of 40,000 backtracks (their commands are in their "
             "own `.md` files). A only / B only: instances one configuration proves and the other does not; "
             "sign test: two-sided, exact, on those; B - A: difference in the share proved, in percentage "
             "points, with its 95 % interval for matched pairs (Wald).", ""]
    sections = (("Without the walk bound", PLAIN, PAIRS[:3]), ("With the walk bound", BOUND, PAIRS[3:6]),
                ("With the walk probe", WALK, PAIRS[6:]))
    for title, names, pairs in sections:
        paths = [folder / f"{n}.csv" for n in names]
        missing = [str(q) for q in paths if not q.is_file()]
        if missing:
            print(f"probing_paired: missing {', '.join(missing)}", file=sys.stderr)
            return 2
        lines += [f"## {title}", "", "Files, later ones replacing earlier rows: "
                  + ", ".join(f"`{n}.csv`" for n in names) + ".", "", table(read_rows(paths), pairs), ""]
    text = "\n".join(lines)
    Path(args.out).write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
