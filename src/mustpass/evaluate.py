"""The paper's evaluation (section 6): reference planner vs network probing.

Fresh instances with 3, 5, 7 and 9 mandatory nodes (the paper's benchmark: 1,008 for
maneuver, 2,208 for exploration, i.e. 252 / 552 per cardinality), none of them among
the instances the model's dataset was built from, are solved three ways under the
same time-out:

* ``reference``: the ``paper`` solver with the Dijkstra probe;
* ``probing``: the ``paper`` solver with the network ordering the root's children
  (:class:`~mustpass.learn.GCNRootOrdering`; its inference time is part of the solve);
  after the root decision both label the probe's arcs first: by default
  (``probe_path="follow"``) the shortest path on from the chosen root child, so a learned
  first step is not contradicted by a probe that leaves the start elsewhere;
  ``probe_path="dijkstra"`` keeps the static ``s -> d`` path;
* ``auto``: the exact core, to show where it stands.

Per-instance rows are appended to ``instances.csv`` as they complete, so an
interrupted run resumes where it stopped. :func:`write_tables` then writes the
paper's Table 2 (proved per cardinality) and Table 3 (proved, mean time and mean
backtracks on proved instances), as Markdown and CSV, the per-instance geometric
mean of the reference / probing ratios on instances both proved, and a PNG of the
share proved within each time.
"""

from __future__ import annotations

import csv
import hashlib
import json
import math
import os
import time
from pathlib import Path
from typing import Any, Iterator, Sequence

import networkx as nx
import numpy as np

from mustpass._parallel import bounded_map
from mustpass._tables import markdown_table, ratio_geometric_mean
from mustpass.api import solve
from mustpass.errors import MustpassError
from mustpass.graph import compile_graph

__all__ = ["evaluate", "evaluation_instances", "write_tables", "CONFIGS", "PAPER_SIZES"]

CONFIGS = ("reference", "probing", "auto")
PAPER_SIZES = {"maneuver": 252, "exploration": 552}  # instances per cardinality in the paper
_FIELDS = ["id", "cardinality", "config", "status", "cost", "time_s", "backtracks", "nodes", "solver"]


def _training_ids(model_dir: Path) -> set[str]:
    """Ids of the instances behind the model's dataset (roots; never evaluated).

    None for a general model: it was trained on generated graphs, never on this one."""
    from mustpass.learn.general import SCOPE

    cfg = json.loads((model_dir / "config.json").read_text())
    if cfg.get("scope") == SCOPE:
        return set()
    data = Path(cfg.get("dataset", {}).get("path", ""))
    if not data.is_absolute():  # recorded relative to the model directory
        data = model_dir / data
    inst = data.parent / "instances.jsonl"
    if not inst.is_file():
        raise MustpassError(f"cannot find the training instances {inst} named by {model_dir}/config.json")
    return {json.loads(line)["id"] for line in inst.read_text().splitlines() if line.strip()}


def _done(path: Path) -> set[tuple[str, str]]:
    """(id, config) pairs already solved; a torn last line (a killed run) is cut off first."""
    if not path.is_file():
        return set()
    data = path.read_bytes()
    if data and not data.endswith(b"\n"):
        with open(path, "r+b") as f:
            f.truncate(data.rfind(b"\n") + 1)
    with open(path, newline="") as f:
        return {(r["id"], r["config"]) for r in csv.DictReader(f) if r.get("solver") and r.get("config") in CONFIGS}


def evaluate(
    graph: nx.Graph,
    model_dir: str | os.PathLike[str],
    out_dir: str | os.PathLike[str],
    *,
    per_cardinality: int,
    cardinalities: Sequence[int] = (3, 5, 7, 9),
    time_limit: float = 3.0,
    seed: int = 1,
    workers: int = 1,
    probe_path: str = "follow",
    backtrack_limit: int | None = None,
    progress: bool = True,
) -> Path:
    """Solve fresh instances with each configuration; returns the per-instance CSV path.

    Instances come from :func:`mustpass.data.generate_instances` (the paper's
    generator, a seed other than the training one) with enough mandatory sets per
    kept pair to reach ``per_cardinality``; instances of the model's training
    directory are left out. ``workers > 1`` solves in that many spawned processes
    (each loads the model once); rows are written by this process as they complete.
    ``probe_path`` is the ``paper`` solver's probe path for both paper configurations;
    ``backtrack_limit`` also stops each of their searches after that many backtracks
    (``paper``'s ``backtrack_limit``): proved counts that do not move with the
    machine's load, unlike those of the wall-clock limit.

    Raises
    ------
    MustpassError
        ``out_dir`` holds a run with other settings, the model included (resuming
        would mix them).
    """
    from mustpass.learn import load_model
    from mustpass.learn.general import model_path

    asked = str(model_dir)
    model_dir, out = model_path(model_dir), Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    load_model(model_dir, graph)  # refuse a foreign graph before any work
    todo = evaluation_instances(graph, model_dir, per_cardinality, cardinalities, seed)
    settings = {"graph": graph.graph.get("name", ""), "model": asked,
                "model_sha256": _model_digest(model_dir), "time_limit": time_limit,
                "seed": seed, "per_cardinality": per_cardinality, "cardinalities": list(cardinalities),
                "probe_path": probe_path, "backtrack_limit": backtrack_limit, "count": len(todo)}
    path = out / "instances.csv"
    meta = out / "instances.json"
    if path.is_file() and meta.is_file():
        try:
            old = json.loads(meta.read_text())
        except json.JSONDecodeError:
            old = {}
        old.setdefault("probe_path", old.pop("probe", "dijkstra"))  # its name / runs before the option
        old.setdefault("backtrack_limit", None)  # runs before the option had none
        # every setting the old run recorded; the model by content (by path for runs
        # recorded before digests were kept)
        keys = [k for k in settings if k in old and k != "model"]
        if "model_sha256" not in old:
            keys.append("model")
        diff = [k for k in keys if old.get(k) != settings[k]]
        if diff:
            raise MustpassError(f"{out} holds a run with other settings ("
                                + ", ".join(f"{k} {old.get(k)!r} here, {settings[k]!r} asked" for k in diff)
                                + "); use another --out or the same settings to resume")
    meta.write_text(json.dumps(settings, indent=1))
    done = _done(path)
    jobs = [(r.id, r.cardinality, r.start, r.end, tuple(r.mandatory), c)
            for r in todo for c in CONFIGS if (r.id, c) not in done]
    from tqdm import tqdm

    new = not path.is_file()
    with open(path, "a", newline="") as f, tqdm(total=len(todo) * len(CONFIGS), initial=len(done),
                                                  disable=not progress, unit="solve") as bar:
        w = csv.DictWriter(f, fieldnames=_FIELDS)
        if new:
            w.writeheader()
        for row in _solve_all(graph, model_dir, jobs, time_limit, workers, probe_path, backtrack_limit):
            w.writerow(row)
            f.flush()
            bar.update()
    return path


def evaluation_instances(graph: nx.Graph, model_dir: str | os.PathLike[str], per_cardinality: int,
                         cardinalities: Sequence[int] = (3, 5, 7, 9), seed: int = 1) -> list[Any]:
    """The instances :func:`evaluate` solves, in its order: ``per_cardinality`` of each
    cardinality from :func:`mustpass.data.generate_instances` (seed ``seed``), leaving
    out those of the model's training dataset. When the training dataset holds so much
    of the instance space that a cardinality falls short, further draws (seeds
    ``seed + 1000 t``) top it up, after the first draw's instances, until it is full or
    20 draws found nothing new. Rows with ``id``, ``cardinality``, ``start``, ``end``,
    ``mandatory``."""
    from mustpass.data.generate import generate_instances, kept_pairs
    from mustpass.learn.general import model_path

    seen = _training_ids(model_path(model_dir))
    pairs = max(1, len(kept_pairs(graph, 0.9)))
    per_pair = max(1, math.ceil(per_cardinality / pairs)) + 1
    picked: dict[int, list[Any]] = {c: [] for c in cardinalities}
    ids: set[str] = set()
    dry = 0
    for t in range(10_000):
        short = [c for c in cardinalities if len(picked[c]) < per_cardinality]
        if not short or dry >= 20:
            break
        added = 0
        for r in generate_instances(graph, cardinalities=short, per_pair=per_pair, seed=seed + 1000 * t):
            if r.id not in seen and r.id not in ids and len(picked[r.cardinality]) < per_cardinality:
                picked[r.cardinality].append(r)
                ids.add(r.id)
                added += 1
        dry = 0 if added else dry + 1
    return [r for c in cardinalities for r in picked[c]]


_WORKER: dict[str, Any] = {}


def _model_digest(model_dir: Path) -> str:
    """SHA-256 over the model directory's config and weights (what makes it this model)."""
    h = hashlib.sha256()
    for name in sorted(p.name for p in model_dir.iterdir() if p.suffix in (".json", ".safetensors")):
        if name == "metrics.json":
            continue
        h.update(name.encode() + b"\0" + (model_dir / name).read_bytes())
    return h.hexdigest()


def _init(graph: nx.Graph, model_dir: Path, probe_path: str, backtrack_limit: int | None = None) -> None:
    """Per process: the compiled graph and the model, loaded once."""
    from mustpass.learn import GCNRootOrdering, load_model

    _WORKER["cg"] = compile_graph(graph)
    gcn = GCNRootOrdering(load_model(model_dir, graph))
    paper = dict(solver="paper", probe_path=probe_path, backtrack_limit=backtrack_limit)
    _WORKER["setups"] = {"reference": dict(paper, ordering="dijkstra"), "probing": dict(paper, ordering=gcn),
                         "auto": dict(solver="auto")}


def _solve_one(job: tuple, time_limit: float) -> dict[str, Any]:
    iid, card, s, d, M, config = job
    t = time.perf_counter()
    sol = solve(_WORKER["cg"], s, d, list(M), time_limit=time_limit, **_WORKER["setups"][config])
    return {"id": iid, "cardinality": card, "config": config, "status": sol.status.value, "cost": sol.cost,
            "time_s": round(time.perf_counter() - t, 6), "backtracks": sol.stats.backtracks,
            "nodes": sol.stats.nodes, "solver": sol.solver}


def _solve_all(graph: nx.Graph, model_dir: Path, jobs: list[tuple], time_limit: float, workers: int,
               probe_path: str, backtrack_limit: int | None = None) -> Iterator[dict[str, Any]]:
    """Rows as they complete: in this process, or over ``workers`` spawned processes."""
    return bounded_map(_solve_one, jobs, workers, args=(time_limit,), initializer=_init,
                       initargs=(graph, model_dir, probe_path, backtrack_limit), window=4 * workers)


def _read(path: Path) -> list[dict[str, Any]]:
    with open(path, newline="") as f:
        return [dict(r, cardinality=int(r["cardinality"]), time_s=float(r["time_s"]),
                     backtracks=int(r["backtracks"])) for r in csv.DictReader(f)]


def write_tables(out_dir: str | os.PathLike[str], command: str = "") -> str:
    """Tables 2 and 3 (Markdown and CSV), ratios and the PNG from ``instances.csv``."""
    out = Path(out_dir)
    rows = _read(out / "instances.csv")
    cards = sorted({r["cardinality"] for r in rows})
    by = {c: [r for r in rows if r["config"] == c] for c in CONFIGS}
    proved = {c: [r for r in by[c] if r["status"] == "optimal"] for c in CONFIGS}
    t2 = [["configuration", *cards]] + [
        [c, *(sum(r["cardinality"] == k for r in proved[c]) for k in cards)] for c in CONFIGS]
    n_inst = {k: len({r["id"] for r in rows if r["cardinality"] == k}) for k in cards}
    t2.insert(1, ["instances", *(n_inst[k] for k in cards)])
    t3 = [["", *CONFIGS],
          ["instances resolved", *(len(proved[c]) for c in CONFIGS)],
          ["average solving time for optimality (ms)",
           *(f"{1000 * np.mean([r['time_s'] for r in proved[c]]):.0f}" if proved[c] else "-" for c in CONFIGS)],
          ["average number of backtracks for optimality",
           *(f"{np.mean([r['backtracks'] for r in proved[c]]):.0f}" if proved[c] else "-" for c in CONFIGS)]]
    ref = {r["id"]: r for r in proved["reference"]}
    both = [(ref[r["id"]], r) for r in proved["probing"] if r["id"] in ref]
    if both:
        gb = ratio_geometric_mean(((a["backtracks"], b["backtracks"]) for a, b in both), floor=1)
        gt = ratio_geometric_mean((a["time_s"], b["time_s"]) for a, b in both)
        ratios = (f"On the {len(both)} instances both proved, geometric mean of reference / probing: "
                  f"backtracks {gb:.3f}, time {gt:.3f} (above 1: probing is better).")
    else:
        ratios = "No instance was proved by both configurations."

    def md(t: list[list[Any]]) -> str:
        return markdown_table(t[0], t[1:])

    for name, t in (("table2", t2), ("table3", t3)):
        (out / f"{name}.md").write_text((f"Command: `{command}`\n\n" if command else "") + md(t) + "\n")
        with open(out / f"{name}.csv", "w", newline="") as f:
            csv.writer(f).writerows(t)
    _plot(by, out / "solved_vs_time.png")
    text = ("Table 2 - instances proved optimal per number of mandatory nodes:\n\n" + md(t2)
            + "\n\nTable 3 - search features for proof of optimality:\n\n" + md(t3) + "\n\n" + ratios + "\n")
    (out / "summary.md").write_text((f"Command: `{command}`\n\n" if command else "") + text)
    return text


def _plot(by: dict[str, list[dict[str, Any]]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    for c, rs in by.items():
        if not rs:
            continue
        ts = sorted(r["time_s"] for r in rs if r["status"] == "optimal")
        ax.step([0, *ts], np.arange(len(ts) + 1) / len(rs), where="post", label=f"{c} ({len(ts)}/{len(rs)})")
    ax.set_xscale("symlog", linthresh=1e-3)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("share proved optimal within the time")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
