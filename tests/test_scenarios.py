"""The bundled scenario graphs (mustpass.scenarios): shape, cards, hash, rebuild, CLI."""

from __future__ import annotations

import itertools
import json
import math

import networkx as nx
import pytest

from mustpass.cli import main
from mustpass.errors import GraphFormatError
from mustpass.io import write_graph
from mustpass.scenarios import (
    graph_hash,
    resolve_graph,
    scenario,
    scenario_card,
    scenario_names,
    scenario_path,
)
from mustpass.scenarios import build as scenario_build

SIZES = {"maneuver": 15, "exploration": 22}
# (x range, y range) the coordinates must lie in
BOXES = {"maneuver": ((0.0, 300.0), (0.0, 300.0)), "exploration": ((4.00, 4.15), (48.25, 48.33))}


def test_names():
    assert scenario_names() == ["maneuver", "exploration"]


@pytest.fixture(scope="module", params=list(SIZES))
def loaded(request):
    name = request.param
    return name, scenario(name), scenario_card(name)


def test_shape(loaded):
    name, G, _ = loaded
    n = SIZES[name]
    assert type(G) is nx.Graph and not G.is_directed()
    assert G.number_of_nodes() == n
    assert sorted(G.nodes, key=int) == [str(i) for i in range(n)]
    assert all(isinstance(v, str) for v in G.nodes)
    assert nx.is_connected(G)
    assert all(2 <= d <= 5 for _, d in G.degree())
    assert nx.number_of_selfloops(G) == 0
    # not a tree: many independent cycles, so mandatory orders are non-obvious
    assert G.number_of_edges() - n + 1 >= n // 2


def test_weights_and_terrain(loaded):
    name, G, card = loaded
    factors = card["terrain_factors"]
    speed = card["base_speed_m_s"]
    for u, v, d in G.edges(data=True):
        w = d["weight"]
        assert type(w) is int and w > 0, (u, v, w)
        assert d["terrain"] in factors
        assert d["length_m"] > 0
        assert w == max(1, round(d["length_m"] / speed * factors[d["terrain"]]["factor"]))
    assert len({d["terrain"] for *_, d in G.edges(data=True)}) >= 4


def test_coordinates_and_labels(loaded):
    name, G, _ = loaded
    (x0, x1), (y0, y1) = BOXES[name]
    for v, d in G.nodes(data=True):
        assert isinstance(d["x"], float) and isinstance(d["y"], float)
        assert x0 <= d["x"] <= x1 and y0 <= d["y"] <= y1, (v, d)
        assert isinstance(d["label"], str) and d["label"]
    assert len({d["label"] for _, d in G.nodes(data=True)}) == G.number_of_nodes()


def test_straight_line_drawing_is_planar(loaded):
    name, G, _ = loaded
    scale = math.cos(math.radians(48.29)) if name == "exploration" else 1.0
    pos = {v: (d["x"] * scale, d["y"]) for v, d in G.nodes(data=True)}

    def orient(a, b, c):
        return (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])

    for (a, b), (c, d) in itertools.combinations(G.edges, 2):
        if {a, b} & {c, d}:
            continue
        p, q, r, s = pos[a], pos[b], pos[c], pos[d]
        crossing = orient(p, q, r) * orient(p, q, s) < 0 and orient(r, s, p) * orient(r, s, q) < 0
        assert not crossing, ((a, b), (c, d))


def test_card_matches_graph(loaded):
    name, G, card = loaded
    degrees = [d for _, d in G.degree()]
    weights = [d["weight"] for *_, d in G.edges(data=True)]
    assert card["id"] == name and card["data_file"] == f"{name}.json"
    assert card["nodes"] == G.number_of_nodes() and card["edges"] == G.number_of_edges()
    assert card["degree"] == {"min": min(degrees), "max": max(degrees)}
    assert card["weight"] == {"min": min(weights), "max": max(weights)}
    assert card["directed"] is False
    assert card["graph_hash"] == graph_hash(G)
    assert "synthetic" in card["provenance"].lower()
    assert card["coordinate_system"] and card["units"]["weight"].startswith("s")
    assert sum(t["edges"] for t in card["terrain_factors"].values()) == G.number_of_edges()
    assert G.graph["name"] == name and scenario_path(name).is_file()


def test_graph_hash_ignores_order_and_sees_weights():
    G = scenario("maneuver")
    h = graph_hash(G)
    assert len(h) == 64 and int(h, 16) >= 0
    H = nx.Graph()
    H.add_nodes_from(reversed(list(G.nodes)))
    H.add_edges_from((v, u, {"weight": float(d["weight"])}) for u, v, d in reversed(list(G.edges(data=True))))
    assert graph_hash(H) == h  # insertion order, edge orientation, 3 vs 3.0, other attributes
    u, v = next(iter(H.edges))
    H[u][v]["weight"] += 1
    assert graph_hash(H) != h
    assert graph_hash(G.to_directed()) != h
    assert graph_hash(G, weight=None) != h
    K = G.copy()
    K.add_node("extra")
    assert graph_hash(K) != h


def test_build_reproduces_shipped_files(tmp_path):
    paths = scenario_build.write_all(tmp_path)
    assert sorted(p.name for p in paths) == sorted(
        f"{n}{ext}" for n in SIZES for ext in (".json", ".card.json")
    )
    for p in paths:
        shipped = scenario_path("maneuver").parent / p.name
        assert p.read_text(encoding="utf-8") == shipped.read_text(encoding="utf-8"), p.name
    assert scenario_build.main(["--check"]) == 0


def test_resolve_graph(tmp_path):
    G = resolve_graph("exploration")
    assert graph_hash(G) == scenario_card("exploration")["graph_hash"]
    assert resolve_graph(" Maneuver ").number_of_nodes() == 15
    assert resolve_graph("maneuver", directed=True).is_directed()
    f = tmp_path / "m.graphml"
    write_graph(scenario("maneuver"), f)
    assert graph_hash(resolve_graph(str(f))) == graph_hash(scenario("maneuver"))
    assert graph_hash(resolve_graph(f, format="graphml")) == graph_hash(scenario("maneuver"))
    for bad in ("no-such-scenario", str(tmp_path / "missing.json"), "./maneuver"):
        with pytest.raises(GraphFormatError) as exc:
            resolve_graph(bad)
        msg = str(exc.value)
        assert "file" in msg and "scenario" in msg and "maneuver" in msg and "exploration" in msg
    with pytest.raises(GraphFormatError, match="unknown scenario"):
        scenario("nope")


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_cli_info(capsys):
    code, out, err = run(capsys, "info", "maneuver", "--json")
    assert code == 0, err
    info = json.loads(out)
    assert info["nodes"] == 15 and info["connected_components"] == 1 and info["coordinates"] is True
    code, out, _ = run(capsys, "info", "exploration", "--json")
    assert code == 0 and json.loads(out)["nodes"] == 22


def test_cli_solve(capsys):
    code, out, err = run(capsys, "solve", "exploration", "--start", "0", "--end", "21", "--mandatory", "3,7",
                         "--json")
    assert code == 0, err
    obj = json.loads(out)
    assert obj["status"] == "optimal"
    assert obj["path"][0] == "0" and obj["path"][-1] == "21" and {"3", "7"} <= set(obj["path"])


def test_cli_plot(capsys, tmp_path, monkeypatch):
    png = tmp_path / "m.png"
    code, out, err = run(capsys, "plot", "maneuver", "--out", png)
    assert code == 0, err
    assert out.strip() == str(png)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    monkeypatch.chdir(tmp_path)
    code, out, _ = run(capsys, "plot", "exploration")
    assert code == 0 and (tmp_path / "exploration.png").is_file()
    code, _, err = run(capsys, "plot", "nowhere")
    assert code == 2 and "scenario" in err and "Traceback" not in err


def test_geographic_scenarios_plot_with_a_latitude_aspect():
    import math

    import numpy as np

    from mustpass.plot import map_aspect, node_positions

    G = scenario("exploration")
    xy = np.array(list(node_positions(G).values()))
    assert map_aspect(G, xy) == pytest.approx(1 / math.cos(math.radians(xy[:, 1].mean())))
    assert 1.4 < map_aspect(G, xy) < 1.6  # about 48.3 degrees north
    M = scenario("maneuver")
    assert map_aspect(M, np.array(list(node_positions(M).values()))) == 1.0
