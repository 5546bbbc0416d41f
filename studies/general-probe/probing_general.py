"""Network probing with the general model beside the per-graph model, and what bounds the gain.

On the first ``--per-cardinality`` instances (after ``--skip``) of each cardinality of a full-size
evaluation (``mustpass evaluate``: the very instances of
``results/evaluation/<scenario>-mpnn``, none in the per-graph model's training set; the
general model never saw the graph at all), the ``paper`` planner runs three ways
under the same 3 s limit, in one run, six ways:

* ``reference``: the Dijkstra probe;
* ``probing (per-graph)``: the per-graph model ``results/models/<scenario>`` orders the root;
* ``probing (general)``: the shipped general model orders the root;

and each of them ``+ bound``: with ``walk_bound=True``, the cost of the heuristic walk
(local search on the closure from three start orders) posted as the objective's bound
before the search (the walk the network's own features are built on), the labeling
unchanged. Asked for with ``--configs``, each also ``+ walk probe``
(``probe_path="walk"``: under each root child the heuristic walk on from it is
labelled first, so the first walk found is near-optimal; it is the solvers' heuristic
walk, a sibling of the walk inside the general model's features, not that walk).

Reported per configuration: instances proved per cardinality; on instances both it and
the reference proved, the geometric mean of reference / configuration backtracks and
time (above 1: probing is better); and where the search goes. The ``paper`` solver
records the backtracks at which its returned walk was found
(``extra["backtracks_to_best"]``): what follows is proof. A perfect root ordering can
at best remove the backtracks spent *finding* the optimum, so
``reference backtracks / reference proof backtracks`` (geometric mean) estimates the
reference / probing ratio that guidance which finds the optimum at once could reach
(if the proof that follows stayed the same).

    .venv/bin/python studies/general-probe/probing_general.py maneuver exploration --per-cardinality 60 --terrain 6
        # writes studies/general-probe/results/probing_general.{md,csv}
    .venv/bin/python studies/general-probe/probing_general.py maneuver exploration --per-cardinality 40 \
        --configs "reference,probing (per-graph),probing (general)" --time-limit 60 --backtrack-limit 40000 \
        --out studies/general-probe/results/probing_general_backtracks
        # the same comparison under a backtrack limit (about 3 s of this search on a 2-core machine):
        # proved counts that do not depend on the machine's load

``--terrain G`` adds G ``terrain`` graphs of 40-100 nodes (``mustpass.families``, a suite
no model saw) with |M| = 5, 10, 15 on the paper's pairs (``--terrain-per`` a
graph and cardinality): reference and general probing, with and without the bound,
and general probing with the walk probe (``probe_path="walk"``: the heuristic walk on
from the chosen first node labelled first), and for the walks not proved their gap to
the optimum of the exact core.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))  # the shared _common helper
from _common import ROOT, csv_stamp, markdown_table, read_csv, stamp  # noqa: E402

from mustpass._parallel import bounded_map  # noqa: E402
from mustpass._tables import geometric_mean, ratio_geometric_mean  # noqa: E402
from mustpass.evaluate import PAPER_SIZES, evaluation_instances  # noqa: E402
from mustpass.scenarios import scenario  # noqa: E402

BASES = ("reference", "probing (per-graph)", "probing (general)")
BOUND, WALK = " + bound", " + walk probe"
#: on the scenarios: each base as the paper has it, and with the heuristic walk's bound
CONFIGS = (*BASES, *(b + BOUND for b in BASES))
#: on the scenarios when asked for (``--configs``): each base with the walk probe
WALK_CONFIGS = tuple(b + WALK for b in BASES)
#: on the terrain graphs (no per-graph model): also the walk probe, for the walk it returns
TERRAIN_CONFIGS = ("reference", "probing (general)", "reference" + BOUND, "probing (general)" + BOUND,
                   "probing (general)" + WALK)
CARDS = (3, 5, 7, 9)
TERRAIN_CARDS = (5, 10, 15)
OUT = ROOT / "studies" / "general-probe" / "results" / "probing_general"
_W: dict[str, Any] = {}


def _graph(key: str) -> Any:
    """A scenario name, or ``terrain:N:SEED`` (:func:`mustpass.families.family_graph`)."""
    if key.startswith("terrain:"):
        from mustpass.families import family_graph

        _, n, seed = key.split(":")
        return family_graph("terrain", int(n), int(seed))
    return scenario(key)


def _setups(key: str) -> dict[str, Any]:
    """Per process and graph: the compiled graph and the configurations (models loaded once)."""
    if key not in _W:
        import torch

        import mustpass
        from mustpass.learn import GCNRootOrdering, load_model

        torch.set_num_threads(1)
        G = _graph(key)
        setups: dict[str, Any] = {"reference": dict(ordering="dijkstra"),
                                  "probing (general)": dict(ordering=GCNRootOrdering(load_model("general", G)))}
        if not key.startswith("terrain:"):
            setups["probing (per-graph)"] = dict(ordering=GCNRootOrdering(load_model(ROOT / "results" / "models" / key, G)))
        _W[key] = (mustpass.compile_graph(G), setups)
    return _W[key]


def _solve(job: tuple, time_limit: float, backtrack_limit: int | None = None) -> dict[str, Any]:
    import mustpass

    key, iid, card, s, d, M, config = job
    cg, setups = _setups(key)
    t = time.perf_counter()
    if config == "optimum":
        sol = mustpass.solve(cg, s, d, list(M), solver="auto")
    else:
        base = config.removesuffix(BOUND).removesuffix(WALK)
        sol = mustpass.solve(cg, s, d, list(M), solver="paper", time_limit=time_limit,
                             probe_path="walk" if config.endswith(WALK) else "follow",
                             walk_bound=config.endswith(BOUND), backtrack_limit=backtrack_limit, **setups[base])
    return {"graph": key, "id": iid, "cardinality": card, "config": config, "status": sol.status.value,
            "cost": sol.cost, "time_s": round(time.perf_counter() - t, 6), "backtracks": sol.stats.backtracks,
            "backtracks_to_best": sol.stats.extra.get("backtracks_to_best", 0)}


def _solve_all(jobs: list[tuple], workers: int, time_limit: float, desc: str,
               backtrack_limit: int | None = None) -> list[dict[str, Any]]:
    from tqdm import tqdm

    rows = []
    with tqdm(total=len(jobs), desc=desc, unit="solve") as bar:
        for row in bounded_map(_solve, jobs, workers, args=(time_limit, backtrack_limit),
                               window=4 * max(1, workers)):
            rows.append(row)
            bar.update()
    return rows


def run(name: str, per_cardinality: int, workers: int, time_limit: float, configs: tuple[str, ...] = CONFIGS,
        backtrack_limit: int | None = None, skip: int = 0) -> list[dict[str, Any]]:
    G = scenario(name)
    todo = evaluation_instances(G, ROOT / "results" / "models" / name, PAPER_SIZES[name])
    run_dir = ROOT / "results" / "evaluation" / f"{name}-mpnn"
    meta = run_dir / "instances.json"
    if meta.is_file() and json.loads(meta.read_text()).get("count") != len(todo):
        raise SystemExit(f"{meta}: another instance list than evaluation_instances gives now")
    picked = [r for c in CARDS for r in [x for x in todo if x.cardinality == c][skip:skip + per_cardinality]]
    jobs = [(name, r.id, r.cardinality, r.start, r.end, tuple(r.mandatory), c) for r in picked
            for c in (*configs, "optimum")]
    return [{"scenario": name, **row} for row in _solve_all(jobs, workers, time_limit, name, backtrack_limit)]


def run_terrain(graphs: int, per_cardinality: int, workers: int, time_limit: float) -> list[dict[str, Any]]:
    """Harder graphs no model saw: ``terrain`` graphs of 40-100 nodes (suite seed 202),
    |M| = 5, 10, 15 on the paper's pairs; reference and general probing, and the
    optimum from the exact core (for the gap of the walks not proved)."""
    from mustpass.data.oracle import fresh_instances
    from mustpass.families import family_graph

    jobs = []
    for g in range(graphs):
        n = 40 + (60 * g) // max(1, graphs - 1)
        key = f"terrain:{n}:{202 + g}"
        G = family_graph("terrain", n, 202 + g)
        for k in TERRAIN_CARDS:
            for x in fresh_instances(G, per_cardinality, "longest", (k, k), seed=g):
                iid = f"{key}/{x.start}-{x.end}-{','.join(map(str, x.mandatory))}"
                jobs += [(key, iid, k, x.start, x.end, tuple(x.mandatory), c)
                         for c in (*TERRAIN_CONFIGS, "optimum")]
    return [{"scenario": "terrain", **row} for row in _solve_all(jobs, workers, time_limit, "terrain")]


def _configs_of(rows: list[dict[str, Any]]) -> list[str]:
    """The configurations of ``rows`` (not the exact optimum), in the order of
    :data:`CONFIGS` and :data:`TERRAIN_CONFIGS` (rows arrive as workers finish)."""
    known = list(dict.fromkeys((*CONFIGS, *WALK_CONFIGS, *TERRAIN_CONFIGS)))
    have = {r["config"] for r in rows} - {"optimum"}
    return sorted(have, key=lambda c: known.index(c) if c in known else len(known))


def summarise(title: str, rows: list[dict[str, Any]], cards: tuple[int, ...]) -> list[str]:
    """Proved per cardinality; against the reference on instances both proved, the
    geometric means of backtracks and time; the share of each search after its best
    walk; the gap of the walks not proved to the exact optimum; the estimate of what
    finding the optimum at once could gain."""
    by = {(r["id"], r["config"]): r for r in rows}
    ids = sorted({r["id"] for r in rows})
    card = {r["id"]: int(r["cardinality"]) for r in rows}
    configs = _configs_of(rows)
    proved = {c: {i for i in ids if by[(i, c)]["status"] == "optimal"} for c in configs}
    lines = [f"## {title}: {len(ids)} instances", ""]
    body = [["instances", *(sum(card[i] == k for i in ids) for k in cards), len(ids)]]
    body += [[c, *(sum(card[i] == k for i in proved[c]) for k in cards), len(proved[c])] for c in configs]
    lines += [markdown_table(["configuration", *map(str, cards), "proved"], body), ""]
    body = []
    ref = proved["reference"]
    for c in configs:
        both = sorted(ref & proved[c])
        bt = ratio_geometric_mean(((float(by[(i, "reference")]["backtracks"]), float(by[(i, c)]["backtracks"]))
                                   for i in both), floor=1) if both else float("nan")
        tm = ratio_geometric_mean(((float(by[(i, "reference")]["time_s"]), float(by[(i, c)]["time_s"]))
                                   for i in both)) if both else float("nan")
        proof = [1 - float(by[(i, c)]["backtracks_to_best"]) / max(1.0, float(by[(i, c)]["backtracks"]))
                 for i in proved[c]]
        share = f"{100 * sum(proof) / len(proof):.1f}" if proof else "-"
        rest = [i for i in ids if i not in proved[c]]
        gaps = [(float(by[(i, c)]["cost"]) - float(by[(i, "optimum")]["cost"])) / float(by[(i, "optimum")]["cost"])
                for i in rest if by[(i, c)]["status"] == "feasible" and float(by[(i, "optimum")]["cost"]) > 0]
        gap = f"{100 * sum(gaps) / len(gaps):.1f} ({len(gaps)})" if gaps else "-"
        body.append([c, len(both), f"{bt:.3f}", f"{tm:.3f}", share, gap])
    lines += [markdown_table(["configuration", "both proved", "reference / it, backtracks", "reference / it, time",
                              "its backtracks after its best walk (%)", "mean gap of unproved walks (%) (walks)"],
                             body), ""]
    if ref:
        bound = geometric_mean(max(1.0, float(by[(i, "reference")]["backtracks"]))
                               / max(1.0, float(by[(i, "reference")]["backtracks"])
                                     - float(by[(i, "reference")]["backtracks_to_best"])) for i in sorted(ref))
        lines += [f"On the {len(ref)} instances the reference proved, removing every backtrack it spent before "
                  f"finding its optimum would give reference / probing backtracks of about **{bound:.3f}** "
                  "(geometric mean, if the proof that follows stayed as it is): an estimate of the most that "
                  "guidance which finds the optimum at once could gain; the rest of the search is proof.", ""]
    return lines


def within_limits(title: str, rows: list[dict[str, Any]], limit: int, steps: int = 8) -> list[str]:
    """Instances proved within ``L`` backtracks, for ``L`` up to the run's limit.

    Under a backtrack limit the search is deterministic: an instance proved with ``b``
    backtracks is proved under every limit of at least ``b``, and one not proved under
    ``limit`` under none below it, so one run gives the whole curve."""
    configs = _configs_of(rows)
    limits = [round(limit * (j + 1) / steps) for j in range(steps)]
    body = [[c, *(sum(1 for r in rows if r["config"] == c and r["status"] == "optimal" and int(r["backtracks"]) <= L)
                  for L in limits)] for c in configs]
    return [f"### {title}: instances proved within L backtracks", "",
            markdown_table(["configuration", *(f"{L:,}" for L in limits)], body), ""]


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("scenarios", nargs="*", choices=sorted(PAPER_SIZES))
    p.add_argument("--terrain", type=int, default=0, metavar="GRAPHS",
                   help="also this many terrain graphs of 40-100 nodes (|M| = 5, 10, 15), general model only")
    p.add_argument("--terrain-per", type=int, default=5, help="instances per terrain graph and cardinality")
    p.add_argument("--per-cardinality", type=int, default=60)
    p.add_argument("--skip", type=int, default=0, metavar="N",
                   help="leave out the first N instances of each cardinality (a second, disjoint sample)")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--time-limit", type=float, default=3.0)
    p.add_argument("--backtrack-limit", type=int, default=None, metavar="N",
                   help="also stop each search after N backtracks (the paper solver's backtrack_limit): proved "
                        "counts that do not move with the machine's load; give a --time-limit long enough not to bind")
    p.add_argument("--configs", default=",".join(CONFIGS),
                   help=f"comma-separated configurations on the scenarios (default: {', '.join(CONFIGS)}; "
                        f"also {', '.join(WALK_CONFIGS)})")
    p.add_argument("--out", default=str(OUT))
    p.add_argument("--summarise", metavar="CSV",
                   help="write the tables of an earlier run's CSV (with the same other arguments) instead of running")
    args = p.parse_args()
    head = stamp()
    configs = tuple(c.strip() for c in args.configs.split(",") if c.strip())
    if "reference" not in configs or not set(configs) <= {*CONFIGS, *WALK_CONFIGS}:
        p.error(f"--configs: a subset of {', '.join((*CONFIGS, *WALK_CONFIGS))} that includes reference")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    rows: list[dict[str, Any]] = []
    t0 = time.perf_counter()
    minutes = None
    argv = sys.argv[1:]
    if args.summarise:
        rows = list(read_csv(args.summarise))
        old_md = Path(args.summarise).with_suffix(".md")
        text = old_md.read_text() if old_md.is_file() else ""
        if " min;" in text:  # keep the run's own duration
            minutes = text.split(" min;")[0].rsplit("(", 1)[-1]
        at = next(i for i, a in enumerate(argv) if a.startswith("--summarise"))  # the command that made the CSV
        argv = argv[:at] + argv[at + (1 if "=" in argv[at] else 2):]
    else:
        for name in args.scenarios:
            rows += run(name, args.per_cardinality, args.workers, args.time_limit, configs, args.backtrack_limit,
                        args.skip)
        if args.terrain:
            rows += run_terrain(args.terrain, args.terrain_per, args.workers, args.time_limit)  # wall-clock only
        with open(out.with_suffix(".csv"), "w", newline="") as f:
            f.write(csv_stamp(head))
            w = csv.DictWriter(f, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
    command = " ".join(a if " " not in a else f'"{a}"' for a in argv)
    lines = [head, "", "# Probing with the general model beside the per-graph model", "",
             f"Command of the run: `.venv/bin/python studies/general-probe/probing_general.py {command}` "
             f"({minutes or f'{(time.perf_counter() - t0) / 60:.1f}'} min; {args.workers} worker processes). "
             "The `paper` planner, probe path `follow`, "
             f"{args.time_limit:g} s wall-clock limit"
             + (f" and a limit of {args.backtrack_limit:,} backtracks" if args.backtrack_limit else "")
             + (f"; instances {args.skip + 1}-{args.skip + args.per_cardinality}" if args.skip else "; the first instances")
             + " of each cardinality of the full-size evaluation `results/evaluation/<scenario>-mpnn`.", ""]
    for name in args.scenarios:
        mine = [r for r in rows if r["scenario"] == name]
        lines += summarise(f"{name} ({len(mine) // (len(configs) + 1) // len(CARDS)} instances per cardinality)", mine,
                           CARDS)
        if args.backtrack_limit:
            lines += within_limits(name, mine, args.backtrack_limit)
    if args.terrain:
        mine = [r for r in rows if r["scenario"] == "terrain"]
        lines += summarise(f"terrain graphs of 40-100 nodes no model saw ({len({r['graph'] for r in mine})} graphs)",
                           mine, TERRAIN_CARDS)
    out.with_suffix(".md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
