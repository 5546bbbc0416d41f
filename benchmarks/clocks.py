"""Do time limits hold in a cold process? ``mustpass solve --json`` once per run, every solver.

Each run is a fresh process (``python -m mustpass solve ... --time-limit L --json``):
imports, numba's cache, OR-Tools and HiGHS are paid again every time, as a user of
the command line pays them. Before the runs, each solver solves a 6-node graph once
(in its own process) so that numba's on-disk cache exists: the runs measure a cold
process, not a first compilation.

Instances (the hard cases for the clocks: large closures, slow first bounds):

* ``rgg-K``: a 1,000-node random geometric graph (``random_geometric(1000, seed=S)``)
  with ``K`` = 60, 100, 150 random mandatory nodes: ``bnb``, ``ilp``, ``cpsat``
  (and ``auto`` on ``rgg-150``);
* ``rgg-22``: 22 mandatory nodes, at the edge of ``dp``'s reach (seconds to prove): ``dp``;
* ``rome99``: ``rome99_15percent`` (3,353 nodes, closed walk through its 502 required
  nodes; from ``$MUSTPASS_SHARED``, default ``../shared``; skipped when absent):
  ``bnb``, ``ilp``, ``cpsat``;
* ``paper`` on ``exploration`` with 10 mandatory nodes and on ``rome99`` with 5.

Limits 0.05, 0.3, 1 and 3 s. Per run: ``stats.time_s`` (the whole solve, from the
call's start: validation, closure, solver), its ratio to the limit, the wall time of
the process, the status, whether a walk came back, the gap and the closure's share.
Target: ``stats.time_s <= 1.1 * limit + 50 ms``, and a walk from every solver that
has one in hand (all but ``paper``, whose search may end a limit without one).

Run: ``.venv/bin/python benchmarks/clocks.py`` (about 10 min on a 2-core machine;
``--quick``: two instances, two limits); ``--out FILE`` writes the Markdown there
(default ``benchmarks/results/clocks.md``). To measure another checkout, point
``PYTHONPATH`` at its ``src``: the runs import ``mustpass`` from there.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import ROOT, command, markdown_table, shared_dir, stamp  # noqa: E402

import mustpass  # noqa: E402
from mustpass.random_graphs import random_geometric, random_instance  # noqa: E402

LIMITS = (0.05, 0.3, 1.0, 3.0)
CLOSURE_SOLVERS = ("bnb", "ilp", "cpsat")
OUT = ROOT / "benchmarks" / "results" / "clocks.md"


def target(limit: float) -> float:
    """The most ``stats.time_s`` may be under ``limit``."""
    return 1.1 * limit + 0.05


@dataclass(frozen=True)
class Case:
    """One instance as ``mustpass solve`` arguments, and the solvers run on it."""

    name: str
    graph: str
    start: str
    end: str
    mandatory: str
    solvers: tuple[str, ...]


def _write_instance(tmp: Path, name: str, G, s, d, M) -> tuple[str, str, str, str]:  # noqa: ANN001
    path = tmp / f"{name}.json"
    if not path.exists():
        mustpass.write_graph(G, path)
    mfile = tmp / f"{name}.mandatory"
    mfile.write_text("\n".join(str(v) for v in M) + "\n")
    return str(path), str(s), str(d), f"@{mfile}"


def cases(tmp: Path, quick: bool) -> list[Case]:
    """The instances (written under ``tmp``) and their solvers."""
    out = []
    for k, seed in ((60, 1), (100, 2), (150, 3)):
        if quick and k != 150:
            continue
        G = random_geometric(1000, seed=seed)
        s, d, M = random_instance(G, k, seed=k)
        solvers = (*CLOSURE_SOLVERS, "auto") if k == 150 else CLOSURE_SOLVERS
        out.append(Case(f"rgg-{k}", *_write_instance(tmp, f"rgg{seed}-{k}", G, s, d, M), solvers))
    if not quick:
        G = random_geometric(1000, seed=4)
        s, d, M = random_instance(G, 22, seed=22)
        out.append(Case("rgg-22", *_write_instance(tmp, "rgg4-22", G, s, d, M), ("dp",)))
    X = mustpass.scenario("exploration")
    s, d, M = random_instance(X, 10, seed=1)
    out.append(Case("exploration-10", *_write_instance(tmp, "exploration-10", X, s, d, M), ("paper",)))
    shared = shared_dir()
    rome = shared / "data" / "sttsp" / "INSTANCES" / "rome99_15percent.sttsp" if shared else None
    if rome is not None and rome.exists() and not quick:
        R = [str(v) for v in mustpass.read_graph(rome).graph["required"]]
        out.append(Case("rome99", str(rome), R[0], R[0], "required", CLOSURE_SOLVERS))
        mfile = tmp / "rome99-5.mandatory"
        mfile.write_text("\n".join(R[5:10]) + "\n")
        out.append(Case("rome99-5", str(rome), R[0], R[3], f"@{mfile}", ("paper",)))
    elif not quick:
        print("rome99_15percent not found under $MUSTPASS_SHARED or ../shared: its cases are skipped", flush=True)
    return out


def run(case: Case, solver: str, limit: float) -> dict:
    """One cold ``mustpass solve --json`` process."""
    cmd = [sys.executable, "-m", "mustpass", "solve", case.graph, "--start", case.start, "--end", case.end,
           "--mandatory", case.mandatory, "--solver", solver, "--time-limit", str(limit), "--json"]
    t = time.perf_counter()
    try:
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=limit + 300, cwd=ROOT)
    except subprocess.TimeoutExpired:
        return {"case": case.name, "solver": solver, "limit": limit, "wall": time.perf_counter() - t,
                "error": "process timed out"}
    wall = time.perf_counter() - t
    line = next((ln for ln in p.stdout.splitlines() if ln.startswith("{")), None)
    if line is None:
        err = (p.stderr.strip().splitlines() or [f"exit {p.returncode}"])[-1]
        return {"case": case.name, "solver": solver, "limit": limit, "wall": wall, "error": err[:120]}
    sol = json.loads(line)
    st = sol["stats"]
    return {"case": case.name, "solver": solver, "limit": limit, "wall": wall, "time_s": st["time_s"],
            "closure_s": st["extra"].get("closure_time_s"), "status": sol["status"], "walk": bool(sol["path"]),
            "gap": sol["gap"], "chosen": sol["solver"], "message": sol["message"]}


def prime(tmp: Path, solvers: Sequence[str]) -> None:
    """Each solver once on a 6-node graph, in its own process: numba's cache exists after."""
    import networkx as nx

    G = nx.cycle_graph(6)
    nx.set_edge_attributes(G, 1, "weight")
    path = tmp / "tiny.json"
    mustpass.write_graph(G, path)
    for solver in solvers:
        subprocess.run([sys.executable, "-m", "mustpass", "solve", str(path), "--start", "0", "--end", "5",
                        "--mandatory", "1,2,4", "--solver", solver, "--json"], capture_output=True, timeout=600,
                       cwd=ROOT)


def holds(r: dict) -> bool:
    return "time_s" in r and r["time_s"] <= target(r["limit"])


def walk_ok(r: dict) -> bool | None:
    """A walk came back (``None``: not required, ``paper`` with no incumbent)."""
    if "walk" not in r:
        return False
    if r["walk"]:
        return True
    return None if r["solver"] == "paper" else False


def table(rows: list[dict]) -> str:
    body = []
    for r in rows:
        lim = r["limit"]
        if "error" in r:
            body.append([r["case"], r["solver"], f"{lim:g}", "-", "-", f"{r['wall']:.1f}", "error", "-", "-", "-",
                         r["error"]])
            continue
        ok = walk_ok(r)
        closure = f"{r['closure_s']:.2f}" if r.get("closure_s") is not None else "-"
        gap = "-" if r["gap"] is None else f"{100 * r['gap']:.1f} %"
        body.append([r["case"], r["solver"] if r["solver"] != "auto" else r["chosen"], f"{lim:g}",
                     f"{r['time_s']:.3f}", f"{r['time_s'] / lim:.2f}", f"{r['wall']:.1f}", r["status"],
                     {True: "yes", False: "**no**", None: "none found"}[ok], gap, closure,
                     "yes" if holds(r) else "**no**"])
    return markdown_table(["instance", "solver", "limit s", "time_s", "/ limit", "wall s", "status", "walk", "gap",
                           "closure s", "holds"], body, ["l", "l", "r", "r", "r", "r", "l", "l", "r", "r", "l"])


def summary(rows: list[dict]) -> str:
    """Runs that hold the target, and runs that returned a walk, by solver and limit."""
    solvers = list(dict.fromkeys(r["solver"] for r in rows))
    limits = sorted({r["limit"] for r in rows})
    body = []
    for s in solvers:
        cells = []
        for lim in limits:
            rs = [r for r in rows if r["solver"] == s and r["limit"] == lim]
            walks = sum(1 for r in rs if r.get("walk"))
            cells.append(f"{sum(map(holds, rs))}/{len(rs)} on time, {walks}/{len(rs)} walk")
        body.append([s, *cells])
    return markdown_table(["solver", *[f"{lim:g} s" for lim in limits]], body)


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="two instances, limits 0.05 and 1 s")
    ap.add_argument("--out", type=Path, default=OUT, help=f"Markdown output (default {OUT.relative_to(ROOT)})")
    args = ap.parse_args(argv)
    limits = (0.05, 1.0) if args.quick else LIMITS
    head = stamp(None if argv is None else command([__file__, *argv]))
    t_all = time.perf_counter()
    rows: list[dict] = []
    with tempfile.TemporaryDirectory(prefix="mustpass-clocks-") as d:
        tmp = Path(d)
        todo = cases(tmp, args.quick)
        prime(tmp, sorted({s for c in todo for s in c.solvers}))
        for case in todo:
            for solver in case.solvers:
                for lim in limits:
                    r = run(case, solver, lim)
                    rows.append(r)
                    shown = f"{r['time_s']:.3f} s, {r['status']}" if "time_s" in r else r["error"]
                    print(f"{case.name:15s} {solver:6s} {lim:5g} s: {shown}", flush=True)
    text = "\n\n".join([
        head,
        "# Time limits in a cold process",
        f"{time.perf_counter() - t_all:.0f} s in all.",
        "One `mustpass solve ... --json` process per run. `time_s` is `stats.time_s` (the whole solve from the "
        "call's start, closure included); target `time_s <= 1.1 x limit + 50 ms`; `closure s` is the share of the "
        "metric closure (built before any solver starts); `wall s` is the whole process (imports, reading the "
        "graph). A walk is expected from every solver but `paper` (the baseline has no heuristic walk; "
        "`none found`: its search had no incumbent yet).",
        "## Summary", summary(rows), "## Runs", table(rows),
    ]) + "\n"
    print("\n" + text)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
