"""Two runs of ``mustpass evaluate`` on the same instances, per configuration.

For each configuration: instances proved in each run, and on the instances both runs
proved, the geometric mean of backtracks run A / run B (above 1: B searched less).
Backtracks do not depend on machine load, so this separates a change of the search
from a change of the machine's speed under the wall-clock limit.

    .venv/bin/python studies/paper-tables/compare_evaluations.py \\
        results/evaluation/maneuver-static-probe results/evaluation/maneuver \\
        --out studies/paper-tables/results/compare_static_follow.md
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))  # the shared _common helper
from _common import markdown_table, stamp  # noqa: E402

from mustpass._tables import ratio_geometric_mean  # noqa: E402

from mustpass.evaluate import CONFIGS  # noqa: E402


def _rows(run: Path) -> dict[tuple[str, str], dict[str, str]]:
    with open(run / "instances.csv", newline="") as f:
        return {(r["id"], r["config"]): r for r in csv.DictReader(f)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("a", type=Path, help="evaluation directory A")
    ap.add_argument("b", type=Path, help="evaluation directory B")
    ap.add_argument("--out", type=Path, default=None, help="also write the table to this Markdown file")
    args = ap.parse_args()
    a, b = _rows(args.a), _rows(args.b)
    table = []
    for cfg in CONFIGS:
        proved_a = {k for k, r in a.items() if k[1] == cfg and r["status"] == "optimal"}
        proved_b = {k for k, r in b.items() if k[1] == cfg and r["status"] == "optimal"}
        both = sorted(proved_a & proved_b)
        pairs = [(int(a[k]["backtracks"]), int(b[k]["backtracks"])) for k in both]
        geo = f"{ratio_geometric_mean(pairs, floor=1):.3f}" if pairs else "-"
        table.append([cfg, len(proved_a), len(proved_b), len(both), geo])
    text = (f"{stamp()}\n\n# Backtracks of two evaluations on the instances both proved\n\n"
            f"A = `{args.a.as_posix()}`, B = `{args.b.as_posix()}`\n\n"
            + markdown_table(["configuration", "proved in A", "proved in B", "proved in both",
                              "backtracks A / B (geometric mean)"], table) + "\n")
    print(text)
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text)


if __name__ == "__main__":
    main()
