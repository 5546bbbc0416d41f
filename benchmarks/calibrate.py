"""Refit ``auto``'s time and gap models on this machine and write them where ``auto`` reads them.

1. **Time to prove.** Each exact solver (dp, bnb, ilp, cpsat) proves random
   instances on a random terrain-like graph (``random_geometric(1000, seed=1000)``,
   the graph of ``benchmarks/search.py geo``) over a range of ``k``, and bnb and ilp
   also on its directed version with 30 % of the arcs one-way (``time_directed``,
   which ``auto`` uses on directed graphs: bnb's symmetric bound is weaker there);
   the closure is
   built before the clock starts (it is common to every solver). Per ``k`` the
   median over seeds (an instance not proved within ``--cap`` counts as the cap; a
   ``k`` whose median is capped is left out of the fit) is fitted to
   ``t = a + c * b**k * k**p`` on log time (:func:`mustpass.solvers.calibration.fit_time_model`;
   ``dp`` fixes ``b = 2, p = 2``, ``ilp`` ``b = 1``, ``bnb`` and ``cpsat`` ``p = 0``).
2. **Anytime gaps.** ilp, bnb and cpsat run under 0.05, 0.3 and 1 s on larger
   random instances and, when ``../shared/data`` (``$MUSTPASS_SHARED``) is present,
   a few Steiner TSP / TSPLIB instances (closed walks through the required nodes /
   all cities); fresh instances, so the limit covers the closure as in
   ``mustpass.solve``. Median gap per (bucket of ``k``, limit); no walk counts as 1.
3. Prints the tables (measured vs fitted, the estimate in use before this run, the
   gaps and what ``auto`` now picks at each limit) and writes the calibration JSON
   with its provenance, and the tables as Markdown beside it.

Run: ``.venv/bin/python benchmarks/calibrate.py`` (about 4 min on a 2-core
machine; writes ``src/mustpass/solvers/calibration.json`` and
``benchmarks/results/calibration.md``). ``--quick``: a short run (under a minute,
no shared data). ``--out FILE``: write ``FILE`` and ``FILE`` with ``.md`` instead
(then ``export MUSTPASS_CALIBRATION=FILE`` to use it).
"""

from __future__ import annotations

import argparse
import datetime as dt
import importlib.metadata
import math
import os
import platform
import statistics
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import ROOT, command, machine, markdown_table, shared_dir, stamp  # noqa: E402

import mustpass  # noqa: E402
from mustpass.random_graphs import random_geometric, random_instance  # noqa: E402
from mustpass.solvers import calibration as calib  # noqa: E402
from mustpass.solvers.portfolio import choose_solver  # noqa: E402

EXACT = ("dp", "bnb", "ilp", "cpsat")
ANYTIME = ("ilp", "bnb", "cpsat")
#: Solvers also timed on the directed graph (``time_directed``): bnb's 1-tree bound
#: is symmetric, so one-way arcs weaken it; ilp is timed beside it for the choice
#: between them. dp and cpsat keep their one model (Held-Karp and CP-SAT's circuit
#: do not depend on the closure being symmetric).
DIRECTED = ("bnb", "ilp")
#: The directed graph: the same points and edges, a share of the arcs made one-way.
ONE_WAY = 0.3
#: Fixed parameters of each solver's time model (the rest are fitted).
FORMS: dict[str, dict[str, float | None]] = {
    "dp": {"b": 2.0, "p": 2.0},
    "bnb": {"b": None, "p": 0.0},
    "ilp": {"b": 1.0, "p": None},
    "cpsat": {"b": None, "p": 0.0},
}


@dataclass(frozen=True)
class Plan:
    time_ks: dict[str, tuple[int, ...]]
    gap_ks: tuple[int, ...]
    seeds: int
    gap_seeds: int
    cap: float


FULL = Plan(
    time_ks={
        "dp": (4, 6, 8, 10, 12, 14, 16, 18, 20),
        "bnb": (5, 10, 15, 20, 25, 30, 35, 40, 45),
        "ilp": (5, 10, 20, 30, 40, 60, 80, 100, 120),
        "cpsat": (4, 6, 8, 10, 12, 14, 16, 18, 20),
    },
    gap_ks=(25, 50, 100, 200, 400),
    seeds=5,
    gap_seeds=2,
    cap=5.0,
)
QUICK = Plan(
    time_ks={"dp": (4, 8, 12, 16), "bnb": (5, 15, 25, 35), "ilp": (5, 20, 40, 80), "cpsat": (4, 8, 12, 16)},
    gap_ks=(50, 200),
    seeds=2,
    gap_seeds=1,
    cap=2.0,
)
#: Shared instances whose gaps are measured by default (large k, where limits bite).
DEFAULT_SHARED = ("STSP_150-2over3", "euroroad_15percent", "tech-routers_15percent", "rome99_15percent", "kroA100")
LIMITS = (0.05, 0.3, 1.0)
OUT_JSON = calib.DEFAULT_PATH
OUT_MD = ROOT / "benchmarks" / "results" / "calibration.md"


def _sig(x: float, digits: int = 4) -> float:
    return float(f"{x:.{digits}g}")


def _s(x: float) -> str:
    return "-" if x != x else ("inf" if math.isinf(x) else f"{x:.3g}")


def _pct(g: float | None) -> str:
    return "no walk" if g is None else f"{100 * g:.1f} %"


# ---- measuring ----------------------------------------------------------------------


def _proof_seconds(inst: mustpass.Instance, name: str, cap: float) -> tuple[float, bool]:
    """Wall seconds of ``solve_instance`` (closure already built) and whether it proved."""
    best, spent = math.inf, 0.0
    for _ in range(3):  # the quietest of up to 3 runs, repeated only while cheap
        t = time.perf_counter()
        sol = mustpass.solve_instance(inst, name, cap)
        took = time.perf_counter() - t
        if sol.status is not mustpass.Status.OPTIMAL:
            return cap, False
        best, spent = min(best, took), spent + took
        if spent > 0.1:
            break
    return best, True


def measure_times(cg: mustpass.CompiledGraph, G, plan: Plan, solvers: Sequence[str]) -> list[dict]:
    rows = []
    for name in solvers:
        for k in plan.time_ks[name]:
            for seed in range(plan.seeds):
                s, d, M = random_instance(G, k, seed=10_000 + 100 * k + seed)
                inst = mustpass.make_instance(cg, s, d, M)
                inst.closure  # built before the clock starts
                secs, proved = _proof_seconds(inst, name, plan.cap)
                spec = mustpass.get_solver(name)
                rows.append({"solver": name, "k": k, "seed": seed, "seconds": secs, "proved": proved,
                             "before": spec.estimate(inst) if spec.estimate else math.nan})
            ts = [r["seconds"] for r in rows if r["solver"] == name and r["k"] == k]
            print(f"  time {name:5s} k={k:3d}: median {statistics.median(ts):.4f} s", flush=True)
    return rows


def _gap(sol: mustpass.Solution) -> float | None:
    return sol.gap if sol.status.has_path else None


def measure_gaps(cases: list[tuple[str, mustpass.CompiledGraph, tuple]], solvers: Sequence[str]) -> list[dict]:
    rows = []
    for label, cg, (s, d, M) in cases:
        for limit in LIMITS:
            for name in solvers:
                inst = mustpass.make_instance(cg, s, d, M)  # fresh: the limit covers the closure
                t = time.perf_counter()
                sol = mustpass.solve_instance(inst, name, limit)
                rows.append({"instance": label, "k": inst.k, "limit": limit, "solver": name,
                             "gap": _gap(sol), "status": sol.status.value, "seconds": time.perf_counter() - t})
            got = ", ".join(f"{r['solver']} {_pct(r['gap'])}" for r in rows[-len(solvers):])
            print(f"  gap {label} (k={rows[-1]['k']}) at {limit:g} s: {got}", flush=True)
    return rows


def _shared_cases(names: Sequence[str]) -> list[tuple[str, mustpass.CompiledGraph, tuple]]:
    root = shared_dir()
    if root is None or not names:
        return []
    cases = []
    for name in names:
        sttsp = root / "data/sttsp/INSTANCES" / f"{name}.sttsp"
        tsp = [root / f"data/tsplib/{sub}/{name}.{sub}" for sub in ("tsp", "atsp")]
        if sttsp.is_file():  # rome99 with its first-listed duplicate rule, as LKH-3 reads it
            G = mustpass.read_graph(sttsp, duplicates="first" if name.startswith("rome99") else "min")
            req = list(G.graph["required"])
        elif any(p.is_file() for p in tsp):
            G = mustpass.read_graph(next(p for p in tsp if p.is_file()))
            req = list(G.nodes)
        else:
            print(f"  shared instance {name!r} not found under {root}/data: skipped")
            continue
        cases.append((name, mustpass.compile_graph(G), (req[0], req[0], req)))
    return cases


# ---- fitting ------------------------------------------------------------------------


def fit_times(rows: list[dict], solvers: Sequence[str], cap: float) -> dict[str, calib.TimeModel]:
    models = {}
    for name in solvers:
        ks, ts = [], []
        for k in sorted({r["k"] for r in rows if r["solver"] == name}):
            med = statistics.median(r["seconds"] for r in rows if r["solver"] == name and r["k"] == k)
            if med < cap:
                ks.append(k)
                ts.append(med)
        m = calib.fit_time_model(ks, ts, **FORMS[name])
        models[name] = calib.TimeModel(a=_sig(m.a), c=_sig(m.c), b=_sig(m.b, 6), p=_sig(m.p, 6), fitted=m.fitted,
                                       k_range=m.k_range, points=m.points, rms_log_error=m.rms_log_error)
    return models


def _edges(ks: Sequence[int]) -> tuple[float, ...]:
    """Bucket edges halfway (geometrically) between the measured k's."""
    return tuple(float(round(math.sqrt(a * b))) for a, b in zip(ks, ks[1:]))


def gap_table(rows: list[dict], gap_ks: Sequence[int], solvers: Sequence[str]) -> calib.GapTable:
    edges = _edges(gap_ks)
    probe = calib.GapTable(LIMITS, edges, {})
    n_buckets = len(edges) + 1
    gaps = {}
    for name in solvers:
        table = []
        for i in range(n_buckets):
            row = []
            for limit in LIMITS:
                gs = [1.0 if r["gap"] is None else r["gap"] for r in rows
                      if r["solver"] == name and r["limit"] == limit and probe.bucket(r["k"]) == i]
                row.append(round(statistics.median(gs), 4) if gs else None)
            table.append(tuple(row))
        gaps[name] = tuple(table)
    counts = [len({r["instance"] for r in rows if probe.bucket(r["k"]) == i}) for i in range(n_buckets)]
    return calib.GapTable(LIMITS, edges, gaps, tuple(counts))


# ---- reporting ----------------------------------------------------------------------


def _provenance(argv: Sequence[str], plan: Plan, load0: tuple[float, ...], shared: Sequence[str],
                head: str) -> dict:
    try:
        version = importlib.metadata.version("mustpass")
    except importlib.metadata.PackageNotFoundError:
        version = "unknown"
    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True,
                                text=True, timeout=10).stdout.strip() or None
    except (OSError, subprocess.SubprocessError):
        commit = None
    return {
        "stamp": head,
        "command": " ".join([".venv/bin/python benchmarks/calibrate.py", *argv]),
        "date": dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds"),
        "platform": platform.platform(),
        "machine": machine(),
        "cpu_count": os.cpu_count(),
        "load_average": {"before": [round(x, 2) for x in load0], "after": [round(x, 2) for x in os.getloadavg()]},
        "mustpass_version": version,
        "git_commit": commit,
        "instances": (f"time: random_geometric(1000, seed=1000), random_instance seeds 10000+100k+i, "
                      f"{plan.seeds} per k, cap {plan.cap:g} s, closure excluded; time_directed: the same on "
                      f"random_geometric(1000, seed=1000, directed=True, one_way={ONE_WAY:g}); gaps: same graph, k in "
                      f"{list(plan.gap_ks)}, {plan.gap_seeds} per k, closure included"
                      + (f"; shared: {', '.join(shared)}" if shared else "")),
    }


def time_report(rows: list[dict], models: dict[str, calib.TimeModel], cap: float,
                title: str = "Time to prove") -> str:
    table = []
    for name, m in models.items():
        for k in sorted({r["k"] for r in rows if r["solver"] == name}):
            rs = [r for r in rows if r["solver"] == name and r["k"] == k]
            med = statistics.median(r["seconds"] for r in rs)
            fit = m.seconds(k)
            proved = sum(r["proved"] for r in rs)
            table.append([name, k, f"{proved}/{len(rs)}", f">{cap:g}" if med >= cap else _s(med), _s(fit),
                          "-" if med >= cap else f"{fit / med:.2f}", _s(statistics.median(r["before"] for r in rs))])
    hdr = ["solver", "k", "proved", "median s", "fitted s", "fitted / median", "estimate before this run s"]
    coef = [[n, f"{m.a:.4g}", f"{m.c:.4g}", f"{m.b:.6g}", f"{m.p:g}", ", ".join(m.fitted),
             f"{m.k_range[0]}-{m.k_range[1]}" if m.k_range else "-", m.points, m.rms_log_error]
            for n, m in models.items()]
    return (f"### {title}: `t = a + c * b**k * k**p`\n\n"
            + markdown_table(["solver", "a", "c", "b", "p", "fitted", "k range", "points", "rms log error"], coef)
            + "\n\n" + markdown_table(hdr, table) + "\n")


def gap_report(rows: list[dict], table: calib.GapTable, cal: calib.Calibration,
               insts: dict[str, mustpass.Instance]) -> str:
    names = list(table.gaps)
    lo = [0.0, *table.k_edges]
    buckets = [f"{int(lo[i]) + 1 if i else 0}-{int(e)}" for i, e in enumerate(table.k_edges)] + [f">{int(lo[-1])}"]
    summary = [[b, table.counts[i], f"{lim:g}", *(_pct(table.gaps[n][i][j]) for n in names)]
               for i, b in enumerate(buckets) for j, lim in enumerate(table.limits)]
    per = []
    for (inst, limit) in dict.fromkeys((r["instance"], r["limit"]) for r in rows):
        rs = {r["solver"]: r for r in rows if r["instance"] == inst and r["limit"] == limit}
        k = next(iter(rs.values()))["k"]
        spec, _ = choose_solver(insts[inst], limit, calibration=cal)
        measured = min(rs, key=lambda n: 1.0 if rs[n]["gap"] is None else rs[n]["gap"])
        per.append([inst, k, f"{limit:g}", *(f"{_pct(rs[n]['gap'])} ({rs[n]['seconds']:.2f} s)" for n in names),
                    spec.name, "yes" if _gap_of(rs, spec.name) <= _gap_of(rs, measured) else "no"])
    return ("### Anytime gap at a time limit (median by bucket of k; no walk counts as 100 %)\n\n"
            + markdown_table(["k", "instances", "limit s", *names], summary)
            + "\n\nPer instance (gap, and wall seconds of the solve, closure included; `auto picks` "
              "uses the new calibration):\n\n"
            + markdown_table(["instance", "k", "limit s", *names, "auto picks", "its gap is the best"], per) + "\n")


def _gap_of(rs: dict, name: str) -> float:
    if name not in rs:
        return math.inf
    return 1.0 if rs[name]["gap"] is None else rs[name]["gap"]


# ---- main ---------------------------------------------------------------------------


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="a short run: fewer k, seeds and no shared data")
    ap.add_argument("--out", type=Path, default=None,
                    help=f"calibration JSON to write (default {OUT_JSON.relative_to(ROOT)}); the tables go beside it")
    ap.add_argument("--seeds", type=int, default=None, help="instances per k for the time fit")
    ap.add_argument("--gap-seeds", type=int, default=None, help="random instances per k for the gaps")
    ap.add_argument("--cap", type=float, default=None, help="seconds after which a proof counts as not done")
    ap.add_argument("--solvers", nargs="+", default=list(EXACT), choices=EXACT)
    ap.add_argument("--shared", nargs="*", default=None,
                    help=f"shared instances for the gaps (default {' '.join(DEFAULT_SHARED)}; none with --quick)")
    args = ap.parse_args(argv)
    plan = QUICK if args.quick else FULL
    plan = Plan(plan.time_ks, plan.gap_ks, args.seeds or plan.seeds, args.gap_seeds or plan.gap_seeds,
                args.cap or plan.cap)
    if min(plan.seeds, plan.gap_seeds) < 1 or plan.cap <= 0:
        ap.error("--seeds, --gap-seeds and --cap must be positive")
    out_json = args.out or OUT_JSON
    out_md = OUT_MD if args.out is None else out_json.with_suffix(".md")
    shared_names = args.shared if args.shared is not None else ([] if args.quick else list(DEFAULT_SHARED))
    head = stamp(None if argv is None else command([__file__, *argv]))
    load0 = os.getloadavg()
    t_start = time.perf_counter()

    G = random_geometric(1000, seed=1000)
    cg = mustpass.compile_graph(G)
    for name in args.solvers:  # imports and JIT before any clock
        mustpass.solve(cg, *random_instance(G, 8, seed=0), solver=name)
        if name in ANYTIME:  # and their time-out paths
            mustpass.solve(cg, *random_instance(G, 60, seed=0), solver=name, time_limit=0.01)
    print("time to prove:", flush=True)
    t_rows = measure_times(cg, G, plan, args.solvers)
    models = fit_times(t_rows, args.solvers, plan.cap)
    directed = [n for n in DIRECTED if n in args.solvers]
    d_rows: list[dict] = []
    if directed:  # the directed graph only when a solver is timed on it
        Gd = random_geometric(1000, seed=1000, directed=True, one_way=ONE_WAY)
        cgd = mustpass.compile_graph(Gd)
        for name in directed:  # the directed paths' JIT before their clock
            mustpass.solve(cgd, *random_instance(Gd, 8, seed=0), solver=name)
        print(f"time to prove on the directed graph ({ONE_WAY:.0%} of the arcs one-way):", flush=True)
        d_rows = measure_times(cgd, Gd, plan, directed)
    models_d = fit_times(d_rows, directed, plan.cap)

    anytime = [n for n in ANYTIME if n in args.solvers]
    cases = [(f"geo1000 k={k} i={i}", cg, random_instance(G, k, seed=20_000 + 100 * k + i))
             for k in plan.gap_ks for i in range(plan.gap_seeds)]
    shared = _shared_cases(shared_names)
    print("anytime gaps:", flush=True)
    g_rows = measure_gaps(cases + shared, anytime)
    gaps = gap_table(g_rows, plan.gap_ks, anytime)

    cal = calib.Calibration(time=models, gap=gaps,
                            provenance=_provenance(argv, plan, load0, [c[0] for c in shared], head),
                            time_directed=models_d)
    cal.save(out_json)
    prov = cal.provenance
    text = (f"{head}\n\n# Calibration of `auto`\n\nPlatform: {prov['platform']}; mustpass "
            f"{prov['mustpass_version']}; {time.perf_counter() - t_start:.0f} s. "
            f"Writes `{_rel(out_json)}`.\n\nInstances: {prov['instances']}.\n\n"
            + time_report(t_rows, models, plan.cap) + "\n"
            + (time_report(d_rows, models_d, plan.cap, f"Time to prove on the directed graph ({ONE_WAY:.0%} of "
                           "the arcs one-way; `time_directed`, used by `auto` on directed graphs)") + "\n"
               if models_d else "")
            + gap_report(g_rows, gaps, cal, {lbl: mustpass.make_instance(g, *sdm) for lbl, g, sdm in cases + shared}))
    out_md.parent.mkdir(parents=True, exist_ok=True)
    out_md.write_text(text, encoding="utf-8")
    print("\n" + text, flush=True)
    print(f"wrote {_rel(out_json)} and {_rel(out_md)}")
    return 0


def _rel(p: Path) -> str:
    try:
        return str(p.resolve().relative_to(ROOT))
    except ValueError:
        return str(p)


if __name__ == "__main__":
    sys.exit(main())
