"""Every mission solver against the brute-force mission oracle on many random small missions.

Each instance (:func:`instance`, seeded by its number) is a small random graph with a mission
drawn over it:

* **graph**: 3 to ``--max-nodes`` nodes, undirected or directed, a random spanning tree (in a
  directed graph often a random cycle, so that it is strongly connected) plus random extra edges;
  integer weights 1..20 or float weights, and on some graphs a third of the weights 0;
* **terminals**: 0 to ``--max-mandatory`` mandatory nodes and 0 to ``--max-optional`` optional ones
  with rewards 0..15, an end that is another node, the start (a closed tour) or open (``end=None``);
* **time windows** on some nodes: loose, binding (around the shortest time to reach the node) or
  impossible (closing before the node can be reached); **service times**; a **start time**;
* **precedence** pairs among the start, the waypoints and the end, some of them cyclic;
* **objective** ``cost``, ``arrival`` (with an end) or ``reward`` (with a budget); a **budget** drawn
  around the cost of a random order of the waypoints (some binding, some too small);
* **legs** ``"shortest"`` or ``"direct"``.

The oracle is ``tests/_mission_oracle.py`` (imported by its path; it imports nothing from mustpass):
every order of every admissible set of waypoints, with the semantics of
``mustpass.solvers.missions.problem.evaluate_order``. Each instance is solved with
``mustpass.solve(G, start, end, mandatory, solver=NAME, **mission)`` by every exact solver whose
``SolverSpec.constraints`` cover the constraints the instance uses (read from
``mustpass.solvers.registry.solver_specs()`` when the run starts, so a solver that declares more
constraints joins by itself), and by ``auto``. An answer agrees when it is ``infeasible`` with no
walk where the oracle finds none, or else ``optimal`` at the oracle's objective (``rel_tol`` 1e-9)
with ``objective_bound`` equal to it, and its walk passes ``mustpass.verify`` with the mission's
constraints and its schedule, at the cost the solution claims, serving every mandatory node. An
exception or a solve that runs past ``HANG_SECONDS`` is an error. Every disagreement and error is
listed in the result file with the command that rebuilds its instance and the instance itself.

For the coverage table, the oracle also solves each instance with windows, precedence or a budget
once more without that constraint: the constraint *binds* when the answer changes (a worse value,
or no walk at all).

Run: ``nice -n 10 .venv/bin/python benchmarks/missions_crosscheck.py`` (5,000 instances; prints the
tables and writes ``benchmarks/results/missions_crosscheck.md``); ``--quick``: 100 instances.
Ctrl-C stops the run and reports the instances done so far.
"""

from __future__ import annotations

import argparse
import importlib.util
import math
import random
import re
import signal
import sys
import time
from collections import Counter, defaultdict
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from itertools import pairwise
from pathlib import Path
from typing import Any

import networkx as nx

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import ROOT, command, markdown_table, median, stamp

import mustpass
from mustpass.errors import SolverError
from mustpass.missions import ConstraintError, check_mission
from mustpass.solvers.registry import solver_specs

__all__ = ["Case", "instance", "main", "mission_solvers", "oracle", "used_constraints"]

OUT = ROOT / "benchmarks" / "results" / "missions_crosscheck.md"
#: Time limit of one solve (instances have at most a dozen nodes): an answer not proved by then is an
#: error; :data:`HANG_SECONDS` stops a solve that does not return.
LIMIT_SECONDS = 60.0
HANG_SECONDS = 300
#: Instances with a disagreement or an error listed in full in the result file.
LISTED = 100


def _load_oracle() -> Callable[..., tuple[float | None, list | None]]:
    """``mission_oracle`` of ``tests/_mission_oracle.py``, imported by its path."""
    path = ROOT / "tests" / "_mission_oracle.py"
    spec = importlib.util.spec_from_file_location("_mission_oracle", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.mission_oracle


mission_oracle = _load_oracle()


@dataclass
class Case:
    """One random mission: ``mustpass.solve(G, start, end, mandatory, **kw)``; ``tags`` name how it
    was drawn (graph kind, weights, window kinds, cyclic precedence, ...)."""

    seed: int
    G: nx.Graph
    start: int
    end: int | None
    mandatory: list[int]
    kw: dict[str, Any]
    tags: set[str] = field(default_factory=set)

    def literal(self) -> str:
        """The instance as Python text: the graph's class and edges, then the solve arguments."""
        kind = "DiGraph" if self.G.is_directed() else "Graph"
        edges = [(u, v, d["weight"]) for u, v, d in self.G.edges(data=True)]
        return (f"G = nx.{kind}(); G.add_nodes_from({sorted(self.G.nodes)}); "
                f"G.add_weighted_edges_from({edges}); "
                f"mustpass.solve(G, {self.start!r}, {self.end!r}, {self.mandatory!r}, **{self.kw!r})")


def _graph(rng: random.Random, n: int, direct: bool, tags: set[str]) -> nx.Graph:
    directed = rng.random() < 0.5
    G: nx.Graph = nx.DiGraph() if directed else nx.Graph()
    G.add_nodes_from(range(n))
    ints = rng.random() < 0.6
    zeros = rng.random() < 0.2
    tags.add("directed" if directed else "undirected")
    tags.add("integer weights" if ints else "float weights")
    if zeros:
        tags.add("zero weights")

    def w() -> float:
        if zeros and rng.random() < 1 / 3:
            return 0
        return rng.randint(1, 20) if ints else round(rng.uniform(0.5, 20.0), 3)

    order = list(range(n))
    rng.shuffle(order)
    if directed and rng.random() < 0.6:  # a cycle through every node: strongly connected
        for a, b in zip(order, order[1:] + order[:1]):
            G.add_edge(a, b, weight=w())
    else:  # a random tree, arcs in a random direction when directed (maybe not strongly connected)
        for i in range(1, n):
            a, b = order[i], order[rng.randrange(i)]
            if directed and rng.random() < 0.5:
                a, b = b, a
            G.add_edge(a, b, weight=w())
    p = rng.choice([0.3, 0.6, 1.0, 1.0] if direct else [0.1, 0.3, 0.6, 1.0])  # direct legs need arcs
    for u in range(n):
        for v in range(n):
            if u != v and (directed or u < v) and not G.has_edge(u, v) and rng.random() < p:
                G.add_edge(u, v, weight=w())
    return G


def instance(seed: int, max_nodes: int = 10, max_mandatory: int = 6, max_optional: int = 4) -> Case:
    """The random mission of ``seed`` (see the module docstring)."""
    rng = random.Random(seed)
    tags: set[str] = set()
    n = rng.randint(3, max_nodes)
    legs = rng.choice(["shortest", "direct"])
    G = _graph(rng, n, legs == "direct", tags)
    nodes = list(range(n))
    start = rng.randrange(n)
    end = rng.choice([None, start, rng.randrange(n), rng.randrange(n)])
    mandatory = rng.sample(nodes, rng.randint(0, min(max_mandatory, n)))
    rest = [v for v in nodes if v not in mandatory and v != start]
    optional = {v: rng.randint(0, 15) for v in rng.sample(rest, rng.randint(0, min(max_optional, len(rest))))}
    kw: dict[str, Any] = {"legs": legs}
    if optional:
        kw["optional"] = optional
    ways = list(dict.fromkeys([start, *mandatory, *optional] + ([] if end is None else [end])))

    dist = nx.single_source_dijkstra_path_length(G, start)  # a time scale for windows and budgets
    t0 = 0
    if rng.random() < 0.3:
        t0 = rng.randint(1, 10) if rng.random() < 0.5 else round(rng.uniform(0.5, 10.0), 3)
        kw["start_time"] = t0
    if rng.random() < 0.4:
        kw["service_time"] = {v: (rng.randint(0, 5) if rng.random() < 0.5 else round(rng.uniform(0, 5), 3))
                              for v in rng.sample(nodes, rng.randint(1, min(3, n)))}
    if rng.random() < 0.6:
        windows = {}
        pool = list(dict.fromkeys(ways + rng.sample(nodes, min(2, n))))
        for v in rng.sample(pool, rng.randint(1, min(4, len(pool)))):
            reach = t0 + dist.get(v, 0.0)
            kind = rng.choice(["loose", "loose", "binding", "binding", "binding", "binding", "impossible"])
            if kind == "impossible" and reach > 0.5:
                e = round(rng.uniform(0, reach / 2), 3)
                windows[v] = (e, round(rng.uniform(e, reach - 0.25), 3))
            elif kind == "binding":
                e = round(rng.uniform(0, 2 * reach + 20), 3) if rng.random() < 0.7 else 0
                windows[v] = (e, round(e + rng.choice([5, 15, 40, 100]) * rng.uniform(0.2, 1.0), 3))
            else:
                kind = "loose"
                windows[v] = (0, 1000)
            tags.add(f"{kind} window")
        kw["time_windows"] = windows
    if rng.random() < 0.4 and len(ways) >= 2:
        pairs = []
        for _ in range(rng.randint(1, 3)):
            a, b = rng.sample(ways, 2)
            if (b == start or a == end) and rng.random() < 0.8:  # mostly pairs that can hold
                a, b = b, a
            pairs.append((a, b))
        if rng.random() < 0.2:
            a, b = pairs[0]
            pairs.append((b, a))
        kw["precedence"] = list(dict.fromkeys(pairs))
        if not nx.is_directed_acyclic_graph(nx.DiGraph(kw["precedence"])):
            tags.add("cyclic precedence")
    objective = rng.choice(["cost", "cost", "arrival", "reward"])
    if objective == "arrival" and end is None:
        objective = "cost"
    kw["objective"] = objective
    if objective == "reward" or rng.random() < 0.3:
        seq = [start, *rng.sample(ways[1:], len(ways) - 1)] + ([] if end is None else [end])
        walk = 0.0
        for a, b in pairwise(seq):
            try:
                walk += nx.dijkstra_path_length(G, a, b)
            except nx.NetworkXNoPath:
                walk += 20.0
        factor = rng.choice([0.3, 0.7, 1.0, 1.0, 1.5, 3.0])
        kw["budget"] = round(factor * walk, 3)
    return Case(seed, G, start, end, mandatory, kw, tags)


def used_constraints(case: Case) -> set[str]:
    """The constraints the instance uses, by the names of ``SolverSpec.constraints``, as
    :func:`mustpass.missions.check_mission` reads them (an open end adds ``open_end``)."""
    index = {v: i for i, v in enumerate(case.G.nodes)}
    spec = check_mission(index, case.start, case.end, case.mandatory, **case.kw)
    return set(spec.constraints()) | ({"open_end"} if case.end is None else set())


def mission_solvers(needs: set[str], only: Sequence[str] | None = None) -> list[str]:
    """The exact solvers with a mission engine whose declared constraints cover ``needs``,
    then ``auto`` (``only``: keep just these names)."""
    names = [s.name for s in solver_specs() if s.exact and s.constraints and needs <= s.constraints]
    names.append("auto")
    return [x for x in names if only is None or x in only]


def oracle(case: Case, drop: str | None = None) -> float | None:
    """The oracle's optimal value (``None``: no walk), with the keyword ``drop`` left out."""
    kw = {k: v for k, v in case.kw.items() if k not in ("legs", drop)}
    if drop == "budget" and kw.get("objective") == "reward":
        kw["budget"] = math.inf
    value, _ = mission_oracle(case.G, case.start, case.end, case.mandatory, legs=case.kw["legs"], **kw)
    return value


class _Hang(BaseException):
    pass


def _ring(signum: int, frame: Any) -> None:
    raise _Hang()


def check(case: Case, solver: str, value: float | None) -> tuple[str, float, str]:
    """``(verdict, seconds, label)`` of one solver on one instance: verdict ``"optimal"`` or
    ``"infeasible"`` when it agrees with the oracle's ``value``, ``"error: ..."`` when the solve
    raised or hung, else what disagreed; ``label`` is ``Solution.solver`` (``auto:dp``, ...)."""
    kw = case.kw
    t = time.perf_counter()
    signal.alarm(HANG_SECONDS)
    try:
        sol = mustpass.solve(case.G, case.start, case.end, case.mandatory, solver=solver,
                             time_limit=LIMIT_SECONDS, **kw)
    except _Hang:
        return f"error: hang > {HANG_SECONDS} s", time.perf_counter() - t, solver
    except ConstraintError as exc:
        dt = time.perf_counter() - t
        if "legs='direct'" in str(exc):  # a forced direct leg with no arc: refused by design
            if value is None:
                return "refused", dt, solver
            return f"refused ({exc}), the oracle's optimum is {value:g}", dt, solver
        return f"error: ConstraintError: {str(exc)[:120]}", dt, solver
    except SolverError as exc:
        # a solver that declares each constraint but not this mix of them refuses it by name
        if "does not take" in str(exc):
            return "not taken", time.perf_counter() - t, solver
        return f"error: SolverError: {str(exc)[:120]}", time.perf_counter() - t, solver
    except Exception as exc:  # noqa: BLE001 - any exception is a finding
        return f"error: {type(exc).__name__}: {str(exc)[:120]}", time.perf_counter() - t, solver
    finally:
        signal.alarm(0)
    dt = time.perf_counter() - t
    if sol.status in (mustpass.Status.FEASIBLE, mustpass.Status.UNKNOWN) and dt >= LIMIT_SECONDS:
        return f"error: {sol.status.value}, not proved within {LIMIT_SECONDS:g} s", dt, sol.solver
    if value is None:
        if sol.status is not mustpass.Status.INFEASIBLE:
            return f"status {sol.status.value} (objective {sol.objective}), the oracle finds no walk", dt, sol.solver
        if sol.path:
            return "infeasible with a walk", dt, sol.solver
        return "infeasible", dt, sol.solver
    if sol.status is not mustpass.Status.OPTIMAL:
        return f"status {sol.status.value}, the oracle's optimum is {value:g}", dt, sol.solver
    if sol.objective is None or not math.isclose(sol.objective, value, rel_tol=1e-9, abs_tol=1e-9):
        return f"objective {sol.objective} != the oracle's {value:g}", dt, sol.solver
    if sol.objective_bound != sol.objective:
        return f"objective_bound {sol.objective_bound} != objective {sol.objective}", dt, sol.solver
    try:
        cost = mustpass.verify(case.G, case.start, case.end, case.mandatory, sol.path, schedule=sol.schedule,
                               time_windows=kw.get("time_windows"), service_time=kw.get("service_time"),
                               start_time=kw.get("start_time", 0.0), precedence=kw.get("precedence"),
                               optional=kw.get("optional"), budget=kw.get("budget"))
    except mustpass.MustpassError as exc:
        return f"walk fails verify: {str(exc)[:120]}", dt, sol.solver
    if sol.cost is None or not math.isclose(cost, sol.cost, rel_tol=1e-9, abs_tol=1e-9):
        return f"verify's cost {cost:g} != the solution's {sol.cost}", dt, sol.solver
    if sol.schedule and not set(case.mandatory) - {case.start} <= set(sol.served):
        return f"serves {sol.served}, not every mandatory node", dt, sol.solver
    return "optimal", dt, sol.solver


#: Rows of the coverage table: the constraints (``SolverSpec.constraints`` names), then how the
#: instances were drawn.
COVERAGE = ("time_windows", "service_time", "start_time", "precedence", "optional", "budget", "open_end",
            "objective=cost", "objective=arrival", "objective=reward", "legs=shortest", "legs=direct",
            "loose window", "binding window", "impossible window", "cyclic precedence", "undirected",
            "directed", "integer weights", "float weights", "zero weights", "no constraint")
#: Constraints the oracle solves once more without, to see whether they bind.
BINDING = {"time_windows": "time_windows", "precedence": "precedence", "budget": "budget"}


@dataclass
class Tally:
    """What a run has seen so far."""

    verdicts: dict[str, Counter[str]] = field(default_factory=lambda: defaultdict(Counter))
    times: dict[str, list[float]] = field(default_factory=lambda: defaultdict(list))
    used: Counter[str] = field(default_factory=Counter)
    infeasible: Counter[str] = field(default_factory=Counter)
    optimal: Counter[str] = field(default_factory=Counter)
    binds: Counter[str] = field(default_factory=Counter)
    auto: Counter[str] = field(default_factory=Counter)
    oracle_times: list[float] = field(default_factory=list)
    findings: list[tuple[Case, str, str]] = field(default_factory=list)
    done: int = 0


def run_one(case: Case, solvers: Sequence[str] | None, tally: Tally) -> None:
    """Solve ``case`` with the oracle and every solver that takes it; add to ``tally``."""
    t = time.perf_counter()
    value = oracle(case)
    tally.oracle_times.append(time.perf_counter() - t)
    needs = used_constraints(case)
    rows = set(needs) | case.tags | {f"objective={case.kw['objective']}", f"legs={case.kw['legs']}"}
    if not needs:
        rows.add("no constraint")
    outcome = tally.infeasible if value is None else tally.optimal
    for row in rows:
        tally.used[row] += 1
        outcome[row] += 1
    for name, keyword in BINDING.items():
        if name in needs and oracle(case, drop=keyword) != value:
            tally.binds[name] += 1
    for solver in mission_solvers(needs, solvers):
        verdict, dt, label = check(case, solver, value)
        if verdict == "not taken":
            tally.verdicts[solver]["not taken"] += 1
            continue
        tally.times[solver].append(dt)
        if solver == "auto":
            tally.auto[label] += 1
        if verdict in ("optimal", "infeasible", "refused"):
            tally.verdicts[solver]["agree"] += 1
            tally.verdicts[solver][verdict] += 1
        elif verdict.startswith("error"):
            tally.verdicts[solver]["error"] += 1
            tally.findings.append((case, solver, verdict))
        else:
            tally.verdicts[solver]["disagree"] += 1
            tally.findings.append((case, solver, verdict))
    tally.done += 1


def _kind(verdict: str) -> str:
    """A finding with its numbers (values, node ids) replaced by ``N``, to group alike ones."""
    return re.sub(r"-?\d+(?:\.\d+)?(?:e-?\d+)?", "N", verdict)


def findings(tally: Tally, args: argparse.Namespace) -> str:
    """The disagreements and errors: how many of each kind, then each instance (the first
    :data:`LISTED`) with every solver's verdict, the command that rebuilds it and its text."""
    by_seed: dict[int, tuple[Case, list[tuple[str, str]]]] = {}
    kinds: dict[str, tuple[int, set[int], int]] = {}
    for case, solver, verdict in tally.findings:
        by_seed.setdefault(case.seed, (case, []))[1].append((solver, verdict))
        n, seeds, first = kinds.get(_kind(verdict), (0, set(), case.seed))
        kinds[_kind(verdict)] = (n + 1, seeds | {case.seed}, first)
    table = markdown_table(["finding", "answers", "instances", "first seed"],
                           [[k.replace("|", "\\|"), f"{n:,}", f"{len(seeds):,}", str(first)]
                            for k, (n, seeds, first) in sorted(kinds.items(), key=lambda x: -x[1][0])])
    lines = []
    for seed, (case, verdicts) in list(by_seed.items())[:LISTED]:
        said = "; ".join(f"`{solver}`: {verdict}" for solver, verdict in verdicts)
        repro = (f"python benchmarks/missions_crosscheck.py --seed {seed} --n 1 --max-nodes {args.max_nodes} "
                 f"--max-mandatory {args.max_mandatory} --max-optional {args.max_optional} --out FILE")
        lines.append(f"* seed {seed}: {said}\n  * rebuild: `{repro}`\n  * instance: `{case.literal()}`")
    more = len(by_seed) - LISTED
    return ("## Disagreements and errors\n\n"
            f"{len(tally.findings):,} answers on {len(by_seed):,} instances; by kind (numbers as `N`):\n\n"
            + table + "\n\n" + "\n".join(lines) + "\n"
            + (f"\n({more:,} more instances not listed.)\n" if more > 0 else ""))


def report(tally: Tally, head: str, args: argparse.Namespace, elapsed: float, interrupted: bool) -> str:
    """The result file's text: the solver table, the coverage table, the findings."""

    def ms(x: float) -> str:
        return f"{1000 * x:.1f}"

    rows = []
    for solver in sorted(tally.times, key=lambda s: (s == "auto", s)):
        v, ts = tally.verdicts[solver], tally.times[solver]
        rows.append([solver, f"{len(ts):,}", f"{v['agree']:,}", f"{v['optimal']:,}", f"{v['infeasible']:,}",
                     f"{v['refused']:,}", f"{v['disagree']:,}", f"{v['error']:,}", f"{v['not taken']:,}",
                     ms(median(ts)), ms(max(ts))])
    rows.append(["(oracle)", f"{len(tally.oracle_times):,}", "", "", "", "", "", "", "", ms(median(tally.oracle_times)),
                 ms(max(tally.oracle_times, default=math.nan))])
    solvers = markdown_table(["solver", "instances", "agree", "of which optimal", "infeasible", "refused",
                              "disagreements", "errors", "not taken", "median ms", "max ms"], rows)
    cov = []
    for row in COVERAGE:
        binds = f"{tally.binds[row]:,}" if row in BINDING else ""
        cov.append([row, f"{tally.used[row]:,}", f"{tally.infeasible[row]:,}", f"{tally.optimal[row]:,}", binds])
    coverage = markdown_table(["constraint or kind", "instances", "infeasible", "optimal", "binds"], cov)
    disagreements = sum(v["disagree"] for v in tally.verdicts.values())
    errors = sum(v["error"] for v in tally.verdicts.values())
    auto = ", ".join(f"`{k}` {n:,}" for k, n in sorted(tally.auto.items()))
    done = f"{tally.done:,} instances" + (f" (interrupted: {tally.done:,} of {args.n:,})" if interrupted else "")
    text = (
        f"{head}\n\n"
        "# Mission solvers against the brute-force mission oracle\n\n"
        f"{done}, seeds {args.seed}..{args.seed + max(tally.done, 1) - 1}, 3-{args.max_nodes} nodes, "
        f"0-{args.max_mandatory} mandatory and 0-{args.max_optional} optional nodes, "
        f"{sum(tally.infeasible[r] for r in ('undirected', 'directed')):,} of them infeasible, "
        f"in {elapsed / 60:.1f} min: **{disagreements} disagreement(s), {errors} error(s)**. "
        "Each instance is solved by every exact solver whose declared constraints cover it, and by `auto`; "
        "an answer agrees when its status and objective are the oracle's and its walk passes `mustpass.verify` "
        "with the mission's constraints and schedule, or, where the oracle finds no walk, when it is "
        "`infeasible` or *refused*: the `ConstraintError` of `legs='direct'` when the only order the precedence "
        "pairs leave misses an arc (`docs/missions.md`). *Not taken*: a solver that declares each of the "
        "instance's constraints refused their mix by name (`bac` takes optional waypoints, or windows and "
        "precedence, not both); those are not counted as instances. Times are wall milliseconds per solve, "
        "the oracle's per instance.\n\n" + solvers + "\n\n"
        f"`auto` answered with: {auto or '-'}.\n\n"
        "## Coverage\n\n"
        "Instances per constraint (the names of `SolverSpec.constraints`, as `check_mission` reads them) "
        "and per kind of draw, with the oracle's outcome. *binds*: the oracle's answer changes when the "
        "constraint is left out.\n\n" + coverage + "\n"
    )
    if tally.findings:
        text += "\n" + findings(tally, args)
    return text


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=None, help="number of instances (default 5000; --quick: 100)")
    ap.add_argument("--quick", action="store_true", help="100 instances (a smoke run)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the first instance (instance i has seed + i)")
    ap.add_argument("--max-nodes", type=int, default=10, help="nodes per instance, 3..this (default 10)")
    ap.add_argument("--max-mandatory", type=int, default=6, help="mandatory nodes, 0..this (default 6)")
    ap.add_argument("--max-optional", type=int, default=4, help="optional nodes, 0..this (default 4)")
    ap.add_argument("--solvers", default=None,
                    help="comma-separated names to keep (default: every exact mission solver and auto)")
    ap.add_argument("--out", type=Path, default=OUT, help=f"Markdown output (default {OUT.relative_to(ROOT)})")
    args = ap.parse_args(argv)
    if args.n is None:
        args.n = 100 if args.quick else 5000
    only = None if args.solvers is None else [x.strip() for x in args.solvers.split(",") if x.strip()]
    head = stamp(None if argv is None else command([__file__, *argv]))  # before others commit more
    from tqdm import tqdm

    signal.signal(signal.SIGALRM, _ring)
    tally = Tally()
    interrupted = False
    t0 = time.perf_counter()
    bar = tqdm(total=args.n, unit="instance", mininterval=2.0, file=sys.stderr)
    try:
        for k in range(args.n):
            run_one(instance(args.seed + k, args.max_nodes, args.max_mandatory, args.max_optional), only, tally)
            bar.update()
            if tally.findings:
                bar.set_postfix_str(f"{len(tally.findings)} disagreement(s) or error(s)", refresh=False)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        bar.close()
    text = report(tally, head, args, time.perf_counter() - t0, interrupted)
    print(text)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text)
    if interrupted:
        return 130
    return 1 if tally.findings else 0


if __name__ == "__main__":
    sys.exit(main())
