"""Every exact solver against a brute-force oracle on many random tiny instances.

Each instance is a small random graph of one of four families, cycled so that each
gets a quarter of the instances:

* ``undirected``: a connected-ish ``Graph``, weights 1..20;
* ``directed``: a ``DiGraph`` with arcs one way or both, weights 1..20;
* ``zero weights``: either kind, about half the weights 0 (ties everywhere);
* ``unreachable``: either kind, with isolated nodes and a one-way sink, mandatory
  nodes drawn among them too (so many instances are infeasible).

The oracle is independent of mustpass: networkx's Floyd-Warshall and every order of
the mandatory nodes (``oracle`` of ``tests/test_fuzz.py``, shared with the fuzz suite). Each solver (``dp``, ``bnb``, ``ilp``, ``bac``, ``cpsat``, ``paper`` with
``time_limit=inf``, ``brute``) is called as ``mustpass.solve(G, s, d, M, solver=NAME,
time_limit=...)``; its answer must be ``optimal`` at the oracle's cost (or
``infeasible`` when the oracle finds no walk), and its walk must pass
``mustpass.verify`` at the cost it claims. An exception, a wrong status, a wrong cost
or a walk that fails ``verify`` is a disagreement, listed with the instance's seed.

Run: ``nice -n 10 .venv/bin/python benchmarks/crosscheck.py --n 12000 --seed 0 --max-nodes 10 --max-mandatory 7``
(about 12 min on 2 cores); prints the
summary table and writes ``benchmarks/results/crosscheck.md``.
"""

from __future__ import annotations

import argparse
import itertools
import math
import random
import signal
import sys
import time
from collections import Counter, defaultdict
from pathlib import Path
from typing import Any, Sequence

import networkx as nx

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import ROOT, command, markdown_table, stamp  # noqa: E402

sys.path.insert(0, str(ROOT / "tests"))
from test_fuzz import oracle  # noqa: E402 - the fuzz suite's oracle: Floyd-Warshall, every order

import mustpass  # noqa: E402

OUT = ROOT / "benchmarks" / "results" / "crosscheck.md"
SOLVERS = ("dp", "bnb", "ilp", "bac", "cpsat", "paper", "brute")
FAMILIES = ("undirected", "directed", "zero weights", "unreachable")
#: Seconds after which one solve counts as a hang (instances have at most 9 nodes).
HANG_SECONDS = 120


def instance(seed: int, max_nodes: int, max_mandatory: int) -> dict[str, Any]:
    """The random instance of ``seed`` (its family is ``FAMILIES[seed % 4]``)."""
    rng = random.Random(seed)
    family = FAMILIES[seed % len(FAMILIES)]
    directed = family == "directed" or (family != "undirected" and rng.random() < 0.5)
    n = rng.randint(3, max_nodes)
    G: nx.Graph = nx.DiGraph() if directed else nx.Graph()
    G.add_nodes_from(range(n))
    p = rng.uniform(0.3, 0.8)
    for u, v in itertools.permutations(range(n), 2) if directed else itertools.combinations(range(n), 2):
        if rng.random() < p:
            zero = family == "zero weights" and rng.random() < 0.5
            G.add_edge(u, v, weight=0 if zero else rng.randint(1, 20))
    if family == "unreachable":
        G.add_node(n)  # isolated
        G.add_edge(n + 1, rng.randrange(n), weight=rng.randint(1, 20))  # reaches in, never out
        if directed:
            G.add_edge(rng.randrange(n), n + 2, weight=rng.randint(1, 20))  # a sink
    nodes = list(G.nodes)
    start, end = rng.choice(nodes), rng.choice(nodes)
    mandatory = rng.sample(nodes, rng.randint(0, min(max_mandatory, len(nodes))))
    return {"seed": seed, "family": family, "G": G, "start": start, "end": end, "mandatory": mandatory}


class _Hang(BaseException):
    pass


def _ring(signum, frame):
    raise _Hang()


def check(case: dict[str, Any], solver: str, best: float) -> tuple[str, float]:
    """(verdict, seconds) of one solver on one instance; verdict ``"optimal"`` or
    ``"infeasible"`` when it agrees with the oracle, else what went wrong."""
    G, s, d, M = case["G"], case["start"], case["end"], case["mandatory"]
    limit = math.inf if solver == "paper" else None
    t = time.perf_counter()
    signal.alarm(HANG_SECONDS)
    try:
        sol = mustpass.solve(G, s, d, M, solver=solver, time_limit=limit)
    except _Hang:
        return f"hang > {HANG_SECONDS} s", time.perf_counter() - t
    except Exception as exc:  # noqa: BLE001 - any exception is a finding
        return f"error {type(exc).__name__}: {str(exc)[:80]}", time.perf_counter() - t
    finally:
        signal.alarm(0)
    dt = time.perf_counter() - t
    if best == math.inf:
        return ("infeasible", dt) if sol.status is mustpass.Status.INFEASIBLE else (f"status {sol.status.value}", dt)
    if sol.status is not mustpass.Status.OPTIMAL:
        return f"status {sol.status.value}", dt
    try:
        cost = mustpass.verify(G, s, d, M, sol.path, cost=sol.cost)
    except mustpass.MustpassError as exc:
        return f"walk fails verify: {str(exc)[:80]}", dt
    if not math.isclose(cost, best, rel_tol=1e-9, abs_tol=1e-9):
        return f"cost {cost:g} != {best:g}", dt
    return "optimal", dt


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1000, help="number of instances (default 1000)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the first instance (instance i has seed + i)")
    ap.add_argument("--max-nodes", type=int, default=8, help="nodes per instance, 3..this (default 8)")
    ap.add_argument("--max-mandatory", type=int, default=5, help="mandatory nodes, 0..this (default 5)")
    ap.add_argument("--solvers", default=",".join(SOLVERS), help="comma-separated (default: all exact)")
    ap.add_argument("--out", type=Path, default=OUT, help="Markdown summary (default benchmarks/results/crosscheck.md)")
    args = ap.parse_args(argv)
    solvers = [x.strip() for x in args.solvers.split(",") if x.strip()]
    head = stamp(None if argv is None else command([__file__, *argv]))  # before others commit more
    signal.signal(signal.SIGALRM, _ring)

    verdicts: dict[str, Counter[str]] = defaultdict(Counter)
    times: dict[str, list[float]] = defaultdict(list)
    families: Counter[str] = Counter()
    infeasible = 0
    disagreements: list[tuple[int, str, str, str]] = []
    t0 = time.perf_counter()
    for k in range(args.n):
        case = instance(args.seed + k, args.max_nodes, args.max_mandatory)
        best = oracle(case["G"], case["start"], case["end"], case["mandatory"])
        families[case["family"]] += 1
        infeasible += best == math.inf
        for solver in solvers:
            verdict, dt = check(case, solver, best)
            times[solver].append(dt)
            if verdict in ("optimal", "infeasible"):
                verdicts[solver][verdict] += 1
            else:
                verdicts[solver]["disagree"] += 1
                disagreements.append((case["seed"], case["family"], solver, verdict))
        if (k + 1) % max(1, args.n // 20) == 0:
            print(f"{k + 1:,} / {args.n:,} instances, {time.perf_counter() - t0:.0f} s, "
                  f"{len(disagreements)} disagreement(s)", flush=True)
    elapsed = time.perf_counter() - t0

    rows = []
    for solver in solvers:
        v, ts = verdicts[solver], sorted(times[solver])
        rows.append([
            solver, f"{len(ts):,}", f"{v['optimal']:,}", f"{v['infeasible']:,}", f"{v['disagree']:,}",
            f"{1000 * sum(ts) / len(ts):.1f}", f"{1000 * ts[len(ts) // 2]:.1f}", f"{1000 * ts[-1]:.0f}",
        ])
    table = markdown_table(
        ["solver", "instances", "optimal, same cost", "infeasible, agreed", "disagreements",
         "mean ms", "median ms", "max ms"],
        rows,
    )
    fam = ", ".join(f"{name} {families[name]:,}" for name in FAMILIES)
    text = (
        f"{head}\n\n"
        "# Exact solvers against a brute-force oracle\n\n"
        f"{args.n:,} instances ({fam}; 3-{args.max_nodes} nodes plus up to 3 unreachable ones, "
        f"0-{args.max_mandatory} mandatory), {infeasible:,} of them infeasible, in {elapsed / 60:.1f} min. "
        "`paper` runs with `time_limit=inf`, the others with no limit. An answer agrees when it is `optimal` "
        "at the oracle's cost and its walk passes `mustpass.verify`, or `infeasible` where the oracle "
        "finds no walk.\n\n" + table + "\n"
    )
    if disagreements:
        lines = [f"| {s} | {f} | {solver} | {v} |" for s, f, solver, v in disagreements[:50]]
        text += ("\n## Disagreements (seed, family, solver, verdict; first 50)\n\n| seed | family | solver | verdict |\n"
                 "|---|---|---|---|\n" + "\n".join(lines) + "\n")
    print()
    print(text)
    args.out.write_text(text)
    return 1 if disagreements else 0


if __name__ == "__main__":
    sys.exit(main())
