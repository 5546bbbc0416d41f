"""Network probing with the general model beside the per-graph model, and what bounds the gain.

On the first ``--per-cardinality`` instances of each cardinality of a full-size
evaluation (``mustpass evaluate``: the very instances of
``results/evaluation/<scenario>-mpnn``, none in the per-graph model's training set; the
general model never saw the graph at all), the ``paper`` planner runs three ways
under the same 3 s limit, in one run:

* ``reference``: the Dijkstra probe;
* ``probing (per-graph)``: the per-graph model ``results/models/<scenario>`` orders the root;
* ``probing (general)``: the shipped general model orders the root.

Reported per configuration: instances proved per cardinality; on instances both it and
the reference proved, the geometric mean of reference / configuration backtracks and
time (above 1: probing is better); and where the search goes. The ``paper`` solver
records the backtracks at which its returned walk was found
(``extra["backtracks_to_best"]``): what follows is proof. A perfect root ordering can
at best remove the backtracks spent *finding* the optimum, so
``reference backtracks / reference proof backtracks`` (geometric mean) estimates the
reference / probing ratio that guidance which finds the optimum at once could reach
(if the proof that follows stayed the same).

    .venv/bin/python benchmarks/probing_general.py maneuver exploration --per-cardinality 60 --workers 2
        # writes benchmarks/results/probing_general.{md,csv}
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import ROOT, machine, markdown_table  # noqa: E402

from mustpass._parallel import bounded_map  # noqa: E402
from mustpass._tables import geometric_mean, ratio_geometric_mean  # noqa: E402
from mustpass.evaluate import PAPER_SIZES, evaluation_instances  # noqa: E402
from mustpass.scenarios import scenario  # noqa: E402

CONFIGS = ("reference", "probing (per-graph)", "probing (general)")
CARDS = (3, 5, 7, 9)
OUT = ROOT / "benchmarks" / "results" / "probing_general"
_W: dict[str, Any] = {}


def _init(name: str) -> None:
    import torch

    import mustpass
    from mustpass.learn import GCNRootOrdering, load_model

    torch.set_num_threads(1)
    G = scenario(name)
    _W["cg"] = mustpass.compile_graph(G)
    _W["setups"] = {
        "reference": dict(ordering="dijkstra"),
        "probing (per-graph)": dict(ordering=GCNRootOrdering(load_model(ROOT / "results" / "models" / name, G))),
        "probing (general)": dict(ordering=GCNRootOrdering(load_model("general", G))),
    }


def _solve(job: tuple, time_limit: float) -> dict[str, Any]:
    import mustpass

    iid, card, s, d, M, config = job
    t = time.perf_counter()
    sol = mustpass.solve(_W["cg"], s, d, list(M), solver="paper", time_limit=time_limit, probe_path="follow",
                         **_W["setups"][config])
    return {"id": iid, "cardinality": card, "config": config, "status": sol.status.value, "cost": sol.cost,
            "time_s": round(time.perf_counter() - t, 6), "backtracks": sol.stats.backtracks,
            "backtracks_to_best": sol.stats.extra.get("backtracks_to_best", 0)}


def run(name: str, per_cardinality: int, workers: int, time_limit: float) -> list[dict[str, Any]]:
    G = scenario(name)
    todo = evaluation_instances(G, ROOT / "results" / "models" / name, PAPER_SIZES[name])
    run_dir = ROOT / "results" / "evaluation" / f"{name}-mpnn"
    meta = run_dir / "instances.json"
    if meta.is_file() and json.loads(meta.read_text()).get("count") != len(todo):
        raise SystemExit(f"{meta}: another instance list than evaluation_instances gives now")
    picked = [r for c in CARDS for r in [x for x in todo if x.cardinality == c][:per_cardinality]]
    jobs = [(r.id, r.cardinality, r.start, r.end, tuple(r.mandatory), c) for r in picked for c in CONFIGS]
    rows = []
    from tqdm import tqdm

    with tqdm(total=len(jobs), desc=name, unit="solve") as bar:
        for row in bounded_map(_solve, jobs, workers, args=(time_limit,), initializer=_init, initargs=(name,),
                               window=4 * max(1, workers)):
            rows.append({"scenario": name, **row})
            bar.update()
    return rows


def summarise(name: str, rows: list[dict[str, Any]]) -> list[str]:
    by = {(r["id"], r["config"]): r for r in rows if r["scenario"] == name}
    ids = sorted({r["id"] for r in rows if r["scenario"] == name})
    card = {r["id"]: int(r["cardinality"]) for r in rows if r["scenario"] == name}
    proved = {c: {i for i in ids if by[(i, c)]["status"] == "optimal"} for c in CONFIGS}
    lines = [f"## {name}: {len(ids)} instances ({len(ids) // len(CARDS)} per cardinality)", ""]
    body = [[c, *(sum(card[i] == k for i in proved[c]) for k in CARDS), len(proved[c])] for c in CONFIGS]
    lines += [markdown_table(["configuration", *map(str, CARDS), "proved"], [["instances", *(sum(card[i] == k for i in ids) for k in CARDS), len(ids)], *body]), ""]
    body = []
    ref = proved["reference"]
    for c in CONFIGS:
        both = sorted(ref & proved[c])
        bt = ratio_geometric_mean(((float(by[(i, "reference")]["backtracks"]), float(by[(i, c)]["backtracks"]))
                                   for i in both), floor=1) if both else float("nan")
        tm = ratio_geometric_mean(((float(by[(i, "reference")]["time_s"]), float(by[(i, c)]["time_s"]))
                                   for i in both)) if both else float("nan")
        mine = sorted(proved[c])
        proof = [1 - float(by[(i, c)]["backtracks_to_best"]) / max(1.0, float(by[(i, c)]["backtracks"])) for i in mine]
        share = sum(proof) / len(proof) if proof else float("nan")
        body.append([c, len(both), f"{bt:.3f}", f"{tm:.3f}", f"{100 * share:.1f}"])
    lines += [markdown_table(["configuration", "both proved", "reference / it, backtracks", "reference / it, time",
                              "share of its backtracks after its best walk (%)"], body), ""]
    both = sorted(ref)
    bound = geometric_mean(max(1.0, float(by[(i, "reference")]["backtracks"]))
                           / max(1.0, float(by[(i, "reference")]["backtracks"]) - float(by[(i, "reference")]["backtracks_to_best"]))
                           for i in both) if both else float("nan")
    lines += [f"On the {len(both)} instances the reference proved, removing every backtrack it spent before "
              f"finding its optimum would give reference / probing backtracks of about **{bound:.3f}** "
              "(geometric mean, if the proof that follows stayed as it is): an estimate of the most that a "
              "root ordering which finds the optimum at once could gain; the rest of the search is proof.", ""]
    return lines


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("scenarios", nargs="+", choices=sorted(PAPER_SIZES))
    p.add_argument("--per-cardinality", type=int, default=60)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--time-limit", type=float, default=3.0)
    p.add_argument("--out", default=str(OUT))
    args = p.parse_args()
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    rows: list[dict[str, Any]] = []
    t0 = time.perf_counter()
    for name in args.scenarios:
        rows += run(name, args.per_cardinality, args.workers, args.time_limit)
    with open(out.with_suffix(".csv"), "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    lines = ["# Probing with the general model beside the per-graph model", "",
             f"Command: `.venv/bin/python benchmarks/probing_general.py {' '.join(sys.argv[1:])}` "
             f"({(time.perf_counter() - t0) / 60:.1f} min; {machine()}; {args.workers} worker processes on the shared "
             "machine). The `paper` planner, probe path `follow`, "
             f"{args.time_limit:g} s wall-clock limit; the first instances of each cardinality of the full-size "
             "evaluation `results/evaluation/<scenario>-mpnn`.", ""]
    for name in args.scenarios:
        lines += summarise(name, rows)
    out.with_suffix(".md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
