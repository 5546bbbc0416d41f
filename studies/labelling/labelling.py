"""Labelling throughput (paper section 5.2): instances per second of ``label_directory``.

For each scenario (``maneuver``, ``exploration``) and each solver (``paper`` with the paper's 3 s time-out,
``dp``, ``bnb``), one generated directory is labelled three ways on fresh copies:

* ``serial``: ``workers=1``, in this process (the reference of the ratio column);
* ``local``: ``workers=2`` local processes (``spawn``; the wall time includes
  starting the pool and importing mustpass in each worker);
* ``dask``: a 2-worker Dask ``LocalCluster`` (one thread each, processes), reached
  through its ``tcp://`` address as a remote cluster would be; the cluster is started
  and warmed once, outside the timings.

Run: ``.venv/bin/python studies/labelling/labelling.py [--quick]``. ``--quick`` labels a
small sample (a few dozen instances, ``paper`` at 0.5 s) to check the script works.
Prints a Markdown table and writes ``studies/labelling/results/labelling.md`` (``--out``
elsewhere).
"""

from __future__ import annotations

import argparse
import logging
import shutil
import sys
import tempfile
import time
from pathlib import Path

import networkx as nx

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))  # the shared _common helper
from _common import ROOT, command, markdown_table, stamp  # noqa: E402

from mustpass.data import generate_directory, label_directory  # noqa: E402

OUT = ROOT / "studies" / "labelling" / "results"


def graphs() -> list[tuple[str, nx.Graph]]:
    from mustpass.scenarios import scenario

    return [("maneuver", scenario("maneuver")), ("exploration", scenario("exploration"))]


def plans(quick: bool) -> list[dict]:
    """Per solver: time limit and generator parameters (sample size)."""
    if quick:
        return [
            dict(solver="paper", time_limit=0.5, decimation=0.99, cardinalities=(1, 4), per_pair=1),
            dict(solver="dp", time_limit=3.0, decimation=0.97, cardinalities=(1, 4, 8), per_pair=2),
            dict(solver="bnb", time_limit=3.0, decimation=0.97, cardinalities=(1, 4, 8), per_pair=2),
        ]
    return [  # about 50-100 instances for paper, 150-330 for the exact solvers
        dict(solver="paper", time_limit=3.0, decimation=0.97, cardinalities=(0, 1, 2, 4, 6, 8, 10), per_pair=1),
        dict(solver="dp", time_limit=3.0, decimation=0.9, cardinalities=(0, 1, 2, 4, 6, 8, 10), per_pair=1),
        dict(solver="bnb", time_limit=3.0, decimation=0.9, cardinalities=(0, 1, 2, 4, 6, 8, 10), per_pair=1),
    ]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="a small sample, to check the script")
    ap.add_argument("--out", type=Path, default=OUT / "labelling.md", help="Markdown output")
    args = ap.parse_args(argv)
    head = stamp(None if argv is None else command([__file__, *argv]))
    from distributed import LocalCluster

    rows = []
    with tempfile.TemporaryDirectory(prefix="mustpass-labelling-") as tmp, \
            LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                         silence_logs=logging.ERROR) as cluster:
        root = Path(tmp)
        warm = root / "warm"
        generate_directory(graphs()[0][1], warm, decimation=0.99, cardinalities=(1,))
        label_directory(warm, solver="dp", scheduler=cluster.scheduler_address, progress=False)
        for gname, G in graphs():
            for plan in plans(args.quick):
                base = root / f"{gname}-{plan['solver']}"
                generate_directory(G, base, graph_id=gname, decimation=plan["decimation"],
                                   cardinalities=plan["cardinalities"], per_pair=plan["per_pair"])
                serial = None
                for mode in ("serial", "local", "dask"):
                    d = root / f"{base.name}-{mode}"
                    shutil.copytree(base, d)
                    kw = dict(workers=1) if mode == "serial" else (
                        dict(workers=2) if mode == "local" else dict(scheduler=cluster.scheduler_address))
                    t = time.perf_counter()
                    s = label_directory(d, solver=plan["solver"], time_limit=plan["time_limit"],
                                        progress=False, **kw)
                    wall = time.perf_counter() - t
                    rate = s.labelled / wall
                    serial = rate if mode == "serial" else serial
                    opt = s.statuses.get("optimal", 0)
                    rows.append([gname, plan["solver"], f"{plan['time_limit']:g}", s.labelled, mode,
                                 f"{wall:.2f}", f"{rate:.1f}", f"{rate / serial:.2f}",
                                 f"{opt}/{s.total} ({opt / s.total:.0%})"])
                    print(" | ".join(map(str, rows[-1])), file=sys.stderr, flush=True)
    header = ["graph", "solver", "time limit s", "instances", "mode", "wall s", "instances/s",
              "x serial", "optimal"]
    text = (
        f"{head}\n\n# Labelling throughput{' (quick sample)' if args.quick else ''}\n\n"
        "serial: workers=1 in-process; local: 2 spawned processes, start-up included; "
        "dask: 2-worker LocalCluster (processes), warm, via its tcp address.\n\n"
        + markdown_table(header, rows) + "\n"
    )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
