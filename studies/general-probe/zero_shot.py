"""Zero-shot evaluation of the general probe: graphs it never saw, scored against the optimal set.

For every bucket below, fresh instances (a pair among the paper's pairs, the 10 %
longest, or among all pairs; ``|M|`` uniform in 1-10; :func:`mustpass.data.oracle.fresh_instances`)
are drawn on each graph and scored by :func:`mustpass.data.oracle.score_ordering`:
top-1 = the first-ranked neighbour of the start begins an optimal walk.

Buckets:

(a) ``maneuver`` and ``exploration``: the per-graph models' own held-out fresh
    instances (``results/<scenario>-exact``, never in their training), scored by the
    general model (which never saw either graph) and by the per-graph model
    (``results/models/<scenario>``);
(b) families of 10-80 nodes: the training families on fresh graphs (another seed:
    in distribution, new graphs) and the held-out families (``waxman``, ``knn``,
    ``walls``: a kind of graph the generator never produced for training);
(c) 100-200-node graphs of every family (twice the largest training graph and more);
(d) connected subgraphs of 50-200 nodes cut from the road graphs of
    ``$MUSTPASS_SHARED/data/roads`` (BFS balls; the largest strongly connected part
    of the directed ``rome99``); skipped, saying so, when the data is absent.

Beside the model, always: ``nearest_mandatory`` (first step towards the nearest
remaining mandatory node), ``towards_end`` (the paper's Dijkstra probe) and
``local_search`` (:func:`mustpass.learn.train.local_search_ranking`: the neighbour
whose local-search walk, one of the network's own input features, is cheapest; the
rule the network's score starts from, so what the learning adds is the difference;
the multi-start walk of new models) and ``local_search_nearest`` (the same rule with
the nearest-neighbour start only, the walk of the per-graph models).

    .venv/bin/python studies/general-probe/zero_shot.py            # full run, writes studies/general-probe/results/zero_shot.{md,json,png}
    .venv/bin/python studies/general-probe/zero_shot.py --quick    # a few graphs per bucket

Probing with the general model (Tables 2 and 3 beside the per-graph model) is
``studies/general-probe/probing_general.py``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path
from typing import Any, Sequence

import networkx as nx
import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))  # the shared _common helper
from _common import ROOT, command, markdown_table, shared_dir, stamp  # noqa: E402

from mustpass.data.oracle import (  # noqa: E402
    Oracle,
    OracleSample,
    fresh_instances,
    rule_nearest_mandatory,
    rule_towards_end,
    score_ordering,
)
from mustpass.families import HELD_OUT_FAMILIES, TRAIN_FAMILIES, graph_suite  # noqa: E402
from mustpass.graph import induced_subgraph  # noqa: E402
from mustpass.learn.general import GENERAL_DIR, load_general  # noqa: E402
from mustpass.learn.train import local_search_ranking, model_ranking  # noqa: E402

OUT = ROOT / "studies" / "general-probe" / "results" / "zero_shot"
RULES = ("nearest_mandatory", "towards_end", "local_search", "local_search_nearest")
#: Graph suites of buckets (b) and (c) use this seed: the training suite used 0.
EVAL_SEED = 101


def score_graph(G: nx.Graph, xs: Sequence[OracleSample], models: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """Every model and rule on the instances ``xs`` of ``G``."""
    o = Oracle(G)
    out = {name: score_ordering(model_ranking(m, G, xs), xs) for name, m in models.items()}
    out["nearest_mandatory"] = score_ordering(rule_nearest_mandatory(o), xs)
    out["towards_end"] = score_ordering(rule_towards_end(o), xs)
    out["local_search"] = score_ordering(local_search_ranking(o.graph, xs), xs)
    out["local_search_nearest"] = score_ordering(local_search_ranking(o.graph, xs, walk="nearest"), xs)
    return out


def merge(parts: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Pool score_ordering results (count-weighted)."""
    n = sum(p["count"] for p in parts)
    out: dict[str, Any] = {"count": n}
    for k in ("top1", "top3", "label", "chance"):
        out[k] = sum(p[k] * p["count"] for p in parts if p["count"]) / n if n else math.nan
    by: dict[str, list[float]] = {}
    for p in parts:
        for c, v in p["top1_by_cardinality"].items():
            acc = by.setdefault(c, [0, 0.0])
            acc[0] += v["count"]
            acc[1] += v["top1"] * v["count"]
    out["top1_by_cardinality"] = {c: {"count": a, "top1": h / a} for c, (a, h) in sorted(by.items(), key=lambda kv: int(kv[0]))}
    return out


def bucket(graphs: Sequence[tuple[str, nx.Graph]], per_graph: int, pairs: str, models: dict[str, Any],
           seed: int) -> dict[str, Any]:
    """Score ``per_graph`` fresh instances on each graph; pool by model and rule."""
    parts: dict[str, list[dict[str, Any]]] = {}
    sizes = []
    for i, (_, G) in enumerate(graphs):
        xs = fresh_instances(G, per_graph, pairs, (1, 10), seed=seed + i)
        if not xs:
            continue
        sizes.append(G.number_of_nodes())
        for name, sc in score_graph(G, xs, models).items():
            parts.setdefault(name, []).append(sc)
    res = {name: merge(p) for name, p in parts.items()}
    res["graphs"] = len(sizes)
    res["nodes"] = [min(sizes), max(sizes)] if sizes else []
    return res


def road_subgraphs(count: int, n_range: tuple[int, int], seed: int) -> dict[str, list[tuple[str, nx.Graph]]]:
    """``count`` connected BFS-ball subgraphs of each road graph, sizes uniform in ``n_range``."""
    from mustpass.io import read_graph

    base = shared_dir()
    if base is None:
        return {}
    files = {"OL": "li_spatial/OL.cnode", "TG": "li_spatial/TG.cnode", "cal": "li_spatial/cal.cnode",
             "rome99": "dimacs9/rome99.gr"}
    out: dict[str, list[tuple[str, nx.Graph]]] = {}
    for name, rel in files.items():
        path = base / "data" / "roads" / rel
        if not path.is_file():
            continue
        R = read_graph(path)
        U = R.to_undirected() if R.is_directed() else R  # a copy: the view lists neighbours in set (hash) order
        nodes = list(R.nodes)
        rng = np.random.default_rng([seed, len(nodes)])
        subs: list[tuple[str, nx.Graph]] = []
        tries = 0
        while len(subs) < count and tries < 20 * count:
            tries += 1
            want = int(rng.integers(n_range[0], n_range[1] + 1))
            root = nodes[int(rng.integers(len(nodes)))]
            ball = [root]
            for _, v in nx.bfs_edges(U, root):
                ball.append(v)
                if len(ball) >= want:
                    break
            H = induced_subgraph(R, ball)  # R's order, whatever PYTHONHASHSEED (G.subgraph(set) is not)
            if H.is_directed():
                H = induced_subgraph(H, max(nx.strongly_connected_components(H), key=len))
            if H.number_of_nodes() < n_range[0]:
                continue
            H = nx.relabel_nodes(H, {v: str(v) for v in H.nodes})
            H.graph["name"] = f"{name}-ball-{root}"
            subs.append((H.graph["name"], H))
        out[name] = subs
    return out


def scenario_bucket(name: str, models: dict[str, Any], quick: bool) -> dict[str, Any] | None:
    """Bucket (a): the per-graph model's held-out fresh instances on a scenario."""
    from mustpass.data import fresh_test_set
    from mustpass.learn import load_model
    from mustpass.scenarios import scenario

    G = scenario(name)
    data = ROOT / "results" / f"{name}-exact" / "data.parquet"
    ms = dict(models)
    per_graph_dir = ROOT / "results" / "models" / name
    try:
        ms["per_graph"] = load_model(per_graph_dir, G)
    except Exception as exc:  # noqa: BLE001 - report and go on without it
        print(f"{name}: no per-graph model ({exc})", file=sys.stderr)
    out: dict[str, Any] = {}
    for pairs in ("longest", "all"):
        if data.is_file():
            xs = fresh_test_set(data, pairs, graph=G)
            src = f"{data.relative_to(ROOT)} holdout"
        else:
            xs = fresh_instances(G, 2000, pairs, (1, 10), seed=1000)
            src = "fresh_instances seed 1000"
        if quick:
            xs = xs[:300]
        out[pairs] = {**score_graph(G, xs, ms), "graphs": 1, "nodes": [G.number_of_nodes()] * 2, "source": src}
    return out


def run(args: argparse.Namespace) -> dict[str, Any]:
    torch.set_num_threads(1)
    model = load_general(args.model)
    models = {"general": model}
    t0 = time.perf_counter()
    res: dict[str, Any] = {"model": str(Path(args.model).resolve().relative_to(ROOT)) if Path(args.model).resolve().is_relative_to(ROOT) else str(args.model),
                           "buckets": {}}
    B = res["buckets"]
    for name in ("maneuver", "exploration"):
        B[f"(a) {name}"] = scenario_bucket(name, models, args.quick)
        print(f"(a) {name}: " + ", ".join(f"{k} {v['top1']:.4f}" for k, v in B[f"(a) {name}"]["longest"].items()
                                       if isinstance(v, dict) and "top1" in v), flush=True)
    count, per = (3, 20) if args.quick else (args.graphs, args.per_graph)
    for label, fams, n_range in (("(b) 10-80", TRAIN_FAMILIES + HELD_OUT_FAMILIES, (10, 80)),
                                 ("(c) 100-200", TRAIN_FAMILIES + HELD_OUT_FAMILIES, (100, 200))):
        for fam in fams:
            suite = graph_suite([fam], count if label.startswith("(b)") else max(2, count // 2), n_range, EVAL_SEED)
            key = f"{label} {fam}" + (" (held out)" if fam in HELD_OUT_FAMILIES else "")
            B[key] = {p: bucket([(g.graph_id, g.graph) for g in suite], per, p, models, seed=EVAL_SEED)
                      for p in ("longest", "all")}
            print(f"{key}: " + ", ".join(f"{k} {B[key]['longest'][k]['top1']:.4f}" for k in ("general", *RULES)),
                  flush=True)
    roads = road_subgraphs(max(2, count // 2), (50, 200), EVAL_SEED)
    if not roads:
        print("road graphs: $MUSTPASS_SHARED/data/roads is absent; bucket (d) skipped", file=sys.stderr)
        res["roads"] = "skipped: no $MUSTPASS_SHARED/data/roads"
    for name, subs in roads.items():
        key = f"(d) roads {name}"
        B[key] = {p: bucket(subs, per, p, models, seed=EVAL_SEED) for p in ("longest", "all")}
        print(f"{key}: " + ", ".join(f"{k} {B[key]['longest'][k]['top1']:.4f}" for k in ("general", *RULES)), flush=True)
    res["seconds"] = round(time.perf_counter() - t0, 1)
    res["settings"] = {"graphs": count, "per_graph": per, "quick": args.quick, "eval_seed": EVAL_SEED}
    return res


def pct(v: float) -> str:
    return "-" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{100 * v:.1f}"


def write(res: dict[str, Any], out: Path, argv: Sequence[str]) -> None:
    out.parent.mkdir(parents=True, exist_ok=True)
    out.with_suffix(".json").write_text(json.dumps(res, indent=1) + "\n")
    B = res["buckets"]
    meta = json.loads((Path(ROOT / res["model"]) / "config.json").read_text()) if (ROOT / res["model"]).is_dir() else {}
    lines = [res["stamp"], "", "# Zero-shot: the general probe on graphs it never saw", "",
             f"{res['seconds'] / 60:.1f} min, one torch thread.", "",
             f"Model: `{res['model']}`"
             + (f" ({meta['training']['parameters']:,} parameters, trained {meta['training']['seconds'] / 60:.1f} min on "
                f"{meta['dataset']['graphs']['train']} graphs of {', '.join(meta['dataset']['card']['settings']['families'])})"
                if meta else "") + ".", "",
             "Top-1 (%) = the first-ranked neighbour of the start is in the exact set of optimal next nodes; "
             "top-3 = one of the first three is. Fresh instances, |M| uniform in 1-10. Buckets (b)-(d): "
             f"{res['settings']['per_graph']} instances per graph, graph suites of seed {res['settings']['eval_seed']} "
             "(the training suite used seed 0). `local_search`: the neighbour whose local-search walk (one of the "
             "network's input features; multi-start) is cheapest; `local_search_nearest`: the same with the "
             "nearest-neighbour start only (the per-graph models' walk).", ""]
    for pairs, title in (("longest", "the paper's pairs (10 % longest)"), ("all", "all pairs")):
        lines += [f"## Top-1 and top-3, {title}", ""]
        body = []
        for key, b in B.items():
            r = b[pairs]
            body.append([key, r["graphs"], "-".join(str(x) for x in sorted(set(r["nodes"]))), f"{r['general']['count']:,}",
                         pct(r["general"]["top1"]), pct(r["general"]["top3"]),
                         pct(r["per_graph"]["top1"]) if "per_graph" in r else "",
                         *(pct(r[k]["top1"]) for k in RULES)])
        lines += [markdown_table(["bucket", "graphs", "nodes", "instances", "general top-1", "general top-3",
                                  "per-graph top-1", *(f"{k} top-1" for k in RULES)], body,
                                 ["l"] + ["r"] * 10), ""]
    lines += ["## Top-1 by |M| (general / nearest_mandatory), the paper's pairs", ""]
    ks = [str(k) for k in range(1, 11)]
    body = []
    for key, b in B.items():
        r = b["longest"]
        g, nm = r["general"]["top1_by_cardinality"], r["nearest_mandatory"]["top1_by_cardinality"]
        body.append([key, *(f"{pct(g[k]['top1'])} / {pct(nm[k]['top1'])}" if k in g else "" for k in ks)])
    lines += [markdown_table(["bucket", *ks], body), ""]
    if isinstance(res.get("roads"), str):
        lines += [f"Bucket (d): {res['roads']}.", ""]
    out.with_suffix(".md").write_text("\n".join(lines) + "\n")
    plot(res, out.with_suffix(".png"))


def plot(res: dict[str, Any], path: Path) -> None:
    from matplotlib.figure import Figure

    B = res["buckets"]
    keys = list(B)
    names = ["general", "per_graph", *RULES]
    colors = {"general": "tab:blue", "per_graph": "tab:cyan", "nearest_mandatory": "tab:orange",
              "towards_end": "tab:gray", "local_search": "tab:green", "local_search_nearest": "tab:olive"}
    fig = Figure(figsize=(max(8, 0.75 * len(keys) + 3), 4.5))
    ax = fig.add_subplot()
    width = 0.8 / len(names)
    for j, name in enumerate(names):
        ys = [100 * B[k]["longest"][name]["top1"] if name in B[k]["longest"] else np.nan for k in keys]
        ax.bar(np.arange(len(keys)) + (j - len(names) / 2 + 0.5) * width, ys, width, label=name, color=colors[name])
    ax.set_xticks(np.arange(len(keys)), [k.replace(" (held out)", "*") for k in keys], rotation=40, ha="right",
                  fontsize=8)
    ax.set_ylabel("top-1 in the optimal set (%)")
    ax.set_ylim(0, 100)
    ax.axhline(95, color="k", lw=0.5, ls=":")
    ax.set_title("Zero-shot top-1, paper's pairs (* = held-out family)")
    ax.legend(fontsize=7, ncol=3, loc="lower left")
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--model", default=str(GENERAL_DIR), help="a general model directory (default: the shipped one)")
    p.add_argument("--graphs", type=int, default=20, help="graphs per family in bucket (b); half in (c) and (d)")
    p.add_argument("--per-graph", type=int, default=50, help="fresh instances per graph")
    p.add_argument("--quick", action="store_true")
    p.add_argument("--out", default=str(OUT), help="output path without suffix (.md, .json, .png)")
    args = p.parse_args(argv)
    head = stamp(None if argv is None else command([__file__, *argv]))
    argv = list(sys.argv[1:] if argv is None else argv)
    res = {"stamp": head, **run(args)}
    write(res, Path(args.out), argv)
    print(f"written {args.out}.md / .json / .png")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
