"""mustpass serve: endpoints, JSON shapes, every 4xx path, token on and off, the pool."""

from __future__ import annotations

import contextlib
import io
import json
import subprocess
import sys
import threading
import time
import warnings

import networkx as nx
import pytest

import mustpass
import mustpass.cli

fastapi = pytest.importorskip("fastapi", reason="mustpass serve needs FastAPI: pip install -e .")
httpx = pytest.importorskip("httpx", reason="the service tests need httpx: pip install -e .")

with warnings.catch_warnings():  # starlette's TestClient on httpx: a deprecation notice
    warnings.simplefilter("ignore", DeprecationWarning)
    from fastapi.testclient import TestClient  # noqa: E402

from mustpass.service import Limits, create_app, serve_in_thread  # noqa: E402

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")

M = ["3", "5", "9"]


def graphs() -> dict[str, nx.Graph]:
    D = nx.DiGraph()
    D.add_weighted_edges_from([("a", "b", 1), ("b", "c", 1), ("c", "a", 5), ("a", "c", 4)])
    return {"exploration": mustpass.scenario("exploration"), "maneuver": mustpass.scenario("maneuver"), "arcs": D}


@pytest.fixture(scope="module")
def client():
    with TestClient(create_app(graphs(), warm=False)) as c:
        yield c


def solve_body(**kw):
    return {"graph": "exploration", "start": "0", "end": "21", "mandatory": M, **kw}


def without_times(d: dict) -> dict:
    d = dict(d)
    d.pop("stats")
    d["incumbents"] = [c for _, c in d["incumbents"]]
    return d


def error(r, status: int, code: str) -> str:
    assert r.status_code == status, r.text
    body = r.json()
    assert set(body) == {"error", "detail"} and body["error"] == code, body
    return body["detail"]


# ---------------------------------------------------------------------------- graphs


def test_graphs_list_and_detail(client):
    r = client.get("/graphs")
    assert r.status_code == 200
    assert r.json() == [{"name": "exploration", "nodes": 22, "edges": 36, "directed": False},
                        {"name": "maneuver", "nodes": 15, "edges": 26, "directed": False},
                        {"name": "arcs", "nodes": 3, "edges": 4, "directed": True}]
    g = client.get("/graphs/exploration").json()
    G = mustpass.scenario("exploration")
    assert g["coordinates"] == "file" and g["aspect"] > 1  # WGS 84: latitude drawn longer
    assert {n["id"]: (n["x"], n["y"]) for n in g["node_list"]} == {v: (d["x"], d["y"]) for v, d in G.nodes(data=True)}
    assert g["node_list"][0]["label"] == G.nodes["0"]["label"]
    assert sorted(tuple(sorted(e[:2])) + (e[2],) for e in g["edge_list"]) == sorted(
        tuple(sorted((u, v))) + (d["weight"],) for u, v, d in G.edges(data=True))
    arcs = client.get("/graphs/arcs").json()
    assert arcs["coordinates"] == "layout" and ["c", "a", 5] in arcs["edge_list"]


def test_unknown_graph_and_route(client):
    assert "loaded: exploration, maneuver, arcs" in error(client.get("/graphs/nowhere"), 404, "unknown_graph")
    error(client.post("/solve", json=solve_body(graph="../etc/passwd")), 404, "unknown_graph")
    error(client.get("/no/such/route"), 404, "not_found")
    error(client.delete("/graphs"), 405, "method_not_allowed")


# ---------------------------------------------------------------------------- solve


def test_solve_is_the_cli_json_object(client):
    r = client.post("/solve", json=solve_body(time_limit=30))
    assert r.status_code == 200
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = mustpass.cli.main(["solve", "exploration", "--start", "0", "--end", "21", "--mandatory", ",".join(M),
                                  "--time-limit", "30", "--json"])
    assert code == 0
    cli = json.loads(out.getvalue())
    assert without_times(r.json()) == without_times(cli)
    assert set(r.json()["stats"]) == set(cli["stats"])


def test_solve_matches_the_library_for_each_solver_and_ids_as_numbers(client):
    G = mustpass.scenario("maneuver")
    for solver in ("auto", "dp", "bnb", "ilp", "brute"):
        r = client.post("/solve", json={"graph": "maneuver", "start": 0, "end": "14", "mandatory": [3, "7"],
                                        "solver": solver, "time_limit": 10})
        want = mustpass.solve(G, "0", "14", ["3", "7"], solver=solver, time_limit=10).to_dict()
        assert without_times(r.json()) == without_times(want)
    closed = client.post("/solve", json={"graph": "maneuver", "start": "4", "mandatory": ["9"]}).json()
    assert closed["path"][0] == closed["path"][-1] == "4"
    infeasible = client.post("/solve", json={"graph": "arcs", "start": "c", "end": "b", "mandatory": []}).json()
    assert infeasible["status"] == "optimal" and infeasible["path"] == ["c", "a", "b"]


def test_solve_refuses_bad_requests(client):
    assert "'zz'" in error(client.post("/solve", json=solve_body(start="zz")), 404, "unknown_node")
    error(client.post("/solve", json=solve_body(mandatory=["3", "nope"])), 404, "unknown_node")
    error(client.post("/solve", json=solve_body(end="nope")), 404, "unknown_node")
    assert "'nope'" in error(client.post("/solve", json=solve_body(solver="nope")), 400, "solver_error")
    error(client.post("/solve", json=solve_body(solver="brute", mandatory=[str(i) for i in range(1, 12)])),
          400, "solver_error")
    assert "at most 30 s" in error(client.post("/solve", json=solve_body(time_limit=31)), 422, "time_limit_too_long")
    for bad in ({"time_limit": -1}, {"mandatory": "3,5"}, {"start": None}, {"start": [1]}, {"colour": "red"},
                {"time_limit": "soon"}):
        error(client.post("/solve", json=solve_body(**bad)), 422, "invalid_request")
    error(client.post("/solve", json={"start": "0"}), 422, "invalid_request")
    error(client.post("/solve", content=b"{not json", headers={"content-type": "application/json"}),
          422, "invalid_request")


def test_limits_mandatory_and_body_size():
    app = create_app(graphs(), limits=Limits(max_mandatory=3, max_body_bytes=2000), warm=False)
    with TestClient(app) as c:
        assert c.post("/solve", json=solve_body()).status_code == 200
        assert "at most 3" in error(c.post("/solve", json=solve_body(mandatory=M + ["12"])), 422,
                                    "too_many_mandatory")
        error(c.post("/missions", json=solve_body(mandatory=M + ["12"])), 422, "too_many_mandatory")
        big = json.dumps(solve_body(mandatory=["3"] * 1000)).encode()
        assert "2000 bytes" in error(c.post("/solve", content=big, headers={"content-type": "application/json"}),
                                     413, "body_too_large")

        def chunks():  # no Content-Length: counted as it streams
            for i in range(0, len(big), 500):
                yield big[i : i + 500]

        error(c.post("/solve", content=chunks(), headers={"content-type": "application/json"}), 413, "body_too_large")
        error(c.post("/solve", content=b"{}", headers={"content-type": "application/json", "content-length": "x"}),
              400, "bad_request")


# ---------------------------------------------------------------------------- token


def test_token_on():
    with TestClient(create_app(graphs(), token="s3cret", warm=False)) as c:
        for r in (c.get("/graphs"), c.get("/graphs/exploration"), c.post("/solve", json=solve_body()),
                  c.post("/missions", json=solve_body()), c.get("/missions/x"), c.delete("/missions/x"),
                  c.post("/missions/x/events", json={"type": "advance", "at": 1})):
            error(r, 401, "unauthorized")
            assert r.headers["www-authenticate"] == "Bearer"
        wrong = {"Authorization": "Bearer guess"}
        error(c.get("/graphs", headers=wrong), 401, "unauthorized")
        error(c.get("/graphs", headers={"Authorization": "s3cret"}), 401, "unauthorized")
        ok = {"Authorization": "Bearer s3cret"}
        assert c.get("/graphs", headers=ok).status_code == 200
        assert c.post("/solve", json=solve_body(), headers=ok).json()["status"] == "optimal"
        # the page, its files, the docs and the health check hold no data
        for path in ("/", "/static/console.js", "/static/console.css", "/docs", "/openapi.json", "/health"):
            assert c.get(path).status_code == 200, path
        assert "HTTPBearer" in c.get("/openapi.json").json()["components"]["securitySchemes"]


def test_token_off_needs_no_header(client):
    assert client.get("/graphs").status_code == 200
    assert client.get("/graphs", headers={"Authorization": "Bearer anything"}).status_code == 200


# ---------------------------------------------------------------------------- missions


def test_mission_lifecycle_matches_fresh_solves(client):
    G = mustpass.scenario("exploration")
    r = client.post("/missions", json=solve_body())
    assert r.status_code == 201
    m = r.json()
    assert set(m) == {"id", "graph", "position", "end", "waypoints", "driven", "blocked", "solver", "time_limit",
                      "plan", "replans", "clock", "constraints", "version", "state"}
    assert m["version"] == 0 and m["state"] == "active"
    assert m["clock"] == 0 and m["constraints"] == {}
    assert m["position"] == "0" and m["waypoints"] == M and m["driven"] == ["0"] and m["blocked"] == []
    assert m["plan"]["cost"] == mustpass.solve(G, "0", "21", M).cost
    events = f"/missions/{m['id']}/events"
    path = m["plan"]["path"]
    u, v = path[1], path[2]
    m = client.post(events, json={"type": "block", "u": u, "v": v}).json()
    H = G.copy()
    H.remove_edge(u, v)
    assert m["plan"]["cost"] == mustpass.solve(H, "0", "21", M).cost
    assert m["blocked"] in ([[u, v]], [[v, u]])
    a, b = m["plan"]["path"][2], m["plan"]["path"][3]
    m = client.post(events, json={"type": "set_weight", "u": a, "v": b, "weight": 5000}).json()
    H[a][b]["weight"] = 5000
    assert m["plan"]["cost"] == mustpass.solve(H, "0", "21", M).cost
    m = client.post(events, json={"type": "add_waypoint", "node": "14"}).json()
    assert m["waypoints"] == M + ["14"] and "14" in m["plan"]["mandatory_order"]
    m = client.post(events, json={"type": "remove_waypoint", "node": "3"}).json()
    assert m["waypoints"] == ["5", "9", "14"]
    assert m["plan"]["cost"] == mustpass.solve(H, "0", "21", ["5", "9", "14"]).cost
    plan = m["plan"]["path"]
    m = client.post(events, json={"type": "advance", "at": 3}).json()
    assert m["position"] == plan[3] and m["driven"] == plan[:4]
    assert set(m["waypoints"]) == {"5", "9", "14"} - set(plan[:4])
    assert m["plan"]["path"][0] == plan[3]
    assert m["plan"]["cost"] == mustpass.solve(H, plan[3], "21", m["waypoints"]).cost
    target = m["plan"]["path"][2]
    m = client.post(events, json={"type": "advance", "node": target}).json()
    assert m["position"] == target
    m = client.post(events, json={"type": "unblock", "u": v, "v": u}).json()
    assert m["blocked"] == []
    H.add_edge(u, v, weight=G[u][v]["weight"])
    assert m["plan"]["cost"] == mustpass.solve(H, target, "21", m["waypoints"]).cost
    kinds = [r["event"]["type"] for r in m["replans"]]
    assert kinds == ["start", "block", "set_weight", "add_waypoint", "remove_waypoint", "advance", "advance",
                     "unblock"]
    assert all(set(r) == {"event", "from", "status", "cost", "solver", "time_s"} for r in m["replans"])
    assert client.get(f"/missions/{m['id']}").json() == m
    assert client.delete(f"/missions/{m['id']}").status_code == 204
    error(client.get(f"/missions/{m['id']}"), 404, "unknown_mission")


def test_mission_blocked_at_start_and_infeasible_plans(client):
    r = client.post("/missions", json={"graph": "arcs", "start": "a", "end": "c", "mandatory": ["b"],
                                       "blocked": [["b", "c"]]})
    m = r.json()
    assert r.status_code == 201 and m["plan"]["status"] == "infeasible" and m["plan"]["path"] == []
    events = f"/missions/{m['id']}/events"
    assert "no walk" in error(client.post(events, json={"type": "advance", "at": 0}), 400, "bad_request")
    m = client.post(events, json={"type": "unblock", "u": "b", "v": "c"}).json()
    assert m["plan"]["path"] == ["a", "b", "c"]
    # one-way arcs: c -> b does not exist
    error(client.post(events, json={"type": "block", "u": "c", "v": "b"}), 404, "unknown_edge")


def test_mission_events_refused(client):
    m = client.post("/missions", json=solve_body()).json()
    events = f"/missions/{m['id']}/events"
    error(client.post("/missions/nope/events", json={"type": "advance", "at": 1}), 404, "unknown_mission")
    error(client.delete("/missions/nope"), 404, "unknown_mission")
    error(client.post(events, json={"type": "block", "u": "0", "v": "nowhere"}), 404, "unknown_node")
    error(client.post(events, json={"type": "block", "u": "0", "v": "21"}), 404, "unknown_edge")
    u, v = m["plan"]["path"][:2]
    for bad in ({"type": "set_weight", "u": u, "v": v, "weight": -1}, {"type": "set_weight", "u": u, "v": v},
                {"type": "teleport"}, {"type": "advance", "at": -1}, {"type": "block", "u": u},
                {"type": "add_waypoint", "node": "3", "extra": 1}, {}):
        error(client.post(events, json=bad), 422, "invalid_request")
    error(client.post(events, json={"type": "set_weight", "u": u, "v": v, "weight": 1e13}), 422, "invalid_weight")
    error(client.post(events, json={"type": "advance", "at": 999}), 400, "bad_request")
    error(client.post(events, json={"type": "advance"}), 400, "bad_request")
    error(client.post(events, json={"type": "advance", "at": 1, "node": "3"}), 400, "bad_request")
    error(client.post(events, json={"type": "advance", "node": "0"}), 400, "bad_request")  # not on the rest
    error(client.post(events, json={"type": "add_waypoint", "node": "3"}), 400, "bad_request")
    error(client.post(events, json={"type": "remove_waypoint", "node": "14"}), 400, "bad_request")
    error(client.post(events, json={"type": "add_waypoint", "node": "nope"}), 404, "unknown_node")
    error(client.post("/missions", json=solve_body(blocked=[["0", "21"]])), 404, "unknown_edge")
    # nothing above changed the mission
    assert client.get(f"/missions/{m['id']}").json() == m


def test_an_event_whose_replan_fails_changes_nothing(client):
    nine = [str(i) for i in range(1, 10)]
    m = client.post("/missions", json=solve_body(mandatory=nine, solver="brute", time_limit=0.05)).json()
    events = f"/missions/{m['id']}/events"
    assert "at most 9" in error(client.post(events, json={"type": "add_waypoint", "node": "12"}), 400,
                                "solver_error")
    assert client.get(f"/missions/{m['id']}").json() == m


def test_missions_per_server_limit():
    with TestClient(create_app(graphs(), limits=Limits(max_missions=2), warm=False)) as c:
        ids = [c.post("/missions", json=solve_body()).json()["id"] for _ in range(2)]
        assert "at most 2" in error(c.post("/missions", json=solve_body()), 429, "too_many_missions")
        c.delete(f"/missions/{ids[0]}")
        assert c.post("/missions", json=solve_body()).status_code == 201


def test_missions_expire_when_idle():
    with TestClient(create_app(graphs(), limits=Limits(max_missions=1, mission_ttl_s=0.0), warm=False)) as c:
        first = c.post("/missions", json=solve_body()).json()["id"]
        assert c.post("/missions", json=solve_body()).status_code == 201  # the idle one made room
        # expired: out of the active set, its history kept until DELETE
        assert c.get(f"/missions/{first}").json()["state"] == "expired"
        assert [e["version"] for e in c.get(f"/missions/{first}/events").json()] == [0]
        assert "expired" in error(c.post(f"/missions/{first}/events", json={"type": "advance", "at": 1}), 409,
                                  "mission_expired")
        assert {m["id"]: m["state"] for m in c.get("/missions").json()}[first] == "expired"
        assert c.delete(f"/missions/{first}").status_code == 204
        error(c.get(f"/missions/{first}"), 404, "unknown_mission")


def test_busy_pool_answers_429():
    app = create_app(graphs(), limits=Limits(max_pending=0), warm=False)
    with TestClient(app) as c:
        assert "retry later" in error(c.post("/solve", json=solve_body()), 429, "busy")


# ---------------------------------------------------------------------------- the pool, warm-up, CLI


def test_a_long_solve_does_not_stall_other_requests():
    """A 3 s `paper` solve runs in the pool while other requests are answered: all ten
    short ones come back before it does. (Their latency is a figure for
    benchmarks/service_load.py, not a threshold here.)"""
    app = create_app(graphs(), limits=Limits(workers=2), warm=False)
    with serve_in_thread(app) as url, httpx.Client(base_url=url, timeout=30) as c:
        c.post("/solve", json=solve_body())  # first solve of the process: imports
        long = {}

        def run_long():
            body = solve_body(solver="paper", mandatory=[str(i) for i in range(1, 21)], time_limit=3)
            t = time.perf_counter()
            long["status"] = c.post("/solve", json=body).json()["status"]
            long["s"] = time.perf_counter() - t
            long["done"] = time.perf_counter()

        th = threading.Thread(target=run_long)
        th.start()
        time.sleep(0.5)
        for _ in range(10):
            assert c.get("/graphs").status_code == 200
            assert c.post("/solve", json=solve_body()).json()["status"] == "optimal"
        shorts_done = time.perf_counter()
        th.join()
    assert long["status"] in ("optimal", "feasible")
    assert shorts_done < long["done"]  # all ten answered while the long solve ran


_FIRST_SOLVE = """
import json, sys, warnings
warnings.simplefilter("ignore")
import mustpass
import mustpass.cli
from fastapi.testclient import TestClient
from numba.core.registry import CPUDispatcher
from mustpass.service import create_app

def kernels():
    return {f"{name}.{attr}": len(f.signatures) for name, mod in list(sys.modules.items())
            if name.split(".")[0] == "mustpass" for attr, f in list(vars(mod).items())
            if isinstance(f, CPUDispatcher)}

with TestClient(create_app({"exploration": mustpass.scenario("exploration")}, warm=WARM)) as c:
    warm = c.get("/health").json()["warm_s"]
    modules, loaded = set(sys.modules), kernels()
    for mandatory in (["3", "5", "9"], [str(i) for i in range(1, 9)]):
        status = c.post("/solve", json={"graph": "exploration", "start": "0", "end": "21",
                                        "mandatory": mandatory}).json()["status"]
        assert status == "optimal", status
    now = kernels()
print(json.dumps({"warm": warm, "new_modules": sorted(m for m in set(sys.modules) - modules
                                                    if m.split(".")[0] in ("mustpass", "numba", "ortools", "highspy")),
                  "new_kernels": sorted(k for k in now if now[k] != loaded.get(k, 0))}))
"""


@pytest.mark.parametrize("warm", [True, False])
def test_warm_up_leaves_the_first_solve_nothing_to_load(warm):
    """After the service's warm-up the first solves (k = 3 and k = 8: dp's enumeration
    and its numba sweep) import no solver module or backend and compile no kernel;
    without it they do (so the check can tell). Measured on the imports and kernels
    themselves, not on the clock."""
    code = _FIRST_SOLVE.replace("WARM", str(warm))
    out = json.loads(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                                    timeout=300).stdout)
    if warm:
        assert out["warm"] > 0
        assert out["new_modules"] == [] and out["new_kernels"] == [], out
    else:
        assert out["warm"] is None
        assert out["new_modules"] or out["new_kernels"], out


def test_cli_serve_loads_graphs_by_name(monkeypatch, tmp_path):
    import mustpass.service

    seen = {}
    monkeypatch.setattr(mustpass.service, "serve", lambda graphs, **kw: seen.update(graphs=graphs, **kw))
    monkeypatch.setenv("MUSTPASS_TOKEN", "from-env")
    monkeypatch.chdir(tmp_path)  # the default store is a file in the working directory
    path = tmp_path / "roads.json"
    mustpass.write_graph(mustpass.scenario("maneuver"), path)
    argv = ["serve", "exploration", str(path), f"other={path}", "--port", "8123", "--workers", "3",
            "--max-mandatory", "9", "--max-time-limit", "5", "--max-missions", "4", "--max-body-bytes", "4096",
            "--no-warm"]
    assert mustpass.cli.main(argv) == 0
    assert list(seen["graphs"]) == ["exploration", "roads", "other"]
    assert seen["host"] == "127.0.0.1" and seen["port"] == 8123 and seen["token"] == "from-env"
    assert seen["warm"] is False and seen["processes"] == 1
    assert seen["store"] == "mustpass-missions.db" and (tmp_path / "mustpass-missions.db").is_file()
    assert seen["limits"] == Limits(max_body_bytes=4096, max_mandatory=9, max_time_limit=5.0, max_missions=4, workers=3)
    assert mustpass.cli.main(["serve", "--token", "flag"]) == 0
    assert list(seen["graphs"]) == mustpass.scenario_names() and seen["token"] == "flag"
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        assert mustpass.cli.main(["serve", str(path), str(path)]) == 2
    assert "NAME=FILE" in err.getvalue()


# ---------------------------------------------------------------------------- fuzzing


@pytest.mark.slow
def test_schemathesis_fuzz_no_server_errors():
    """Schemathesis against the OpenAPI schema (40 cases an operation, token on): no 5xx,
    no request over 10 s, every response as the schema documents it."""
    schemathesis = pytest.importorskip("schemathesis", reason="API fuzzing needs schemathesis: pip install -e '.[dev]'")
    from hypothesis import HealthCheck, given, settings

    app = create_app(graphs(), token="fuzz", limits=Limits(max_time_limit=1.0), warm=False)
    schema = schemathesis.openapi.from_asgi("/openapi.json", app)
    failures = []
    for result in schema.get_all_operations():
        op = result.ok()

        @settings(max_examples=40, deadline=None, database=None,
                  suppress_health_check=list(HealthCheck))
        @given(case=op.as_strategy())
        def run(case):
            t = time.perf_counter()
            resp = case.call(headers={"Authorization": "Bearer fuzz"})
            took = time.perf_counter() - t
            if resp.status_code >= 500 or took > 10:  # no server error, no hang
                failures.append((case.method, case.path, case.body, resp.status_code, took, resp.text[:200]))
            case.validate_response(resp)

        run()
    assert failures == []


def test_json_answers_write_non_finite_floats_as_null_and_take_what_orjson_cannot():
    import numpy as np

    from mustpass.service.app import _json

    body = {"cost": float("inf"), "gap": float("nan"), "lb": -float("inf"), "path": ("a", "é"), 3: [1.5, 2],
            "n": np.int64(4), "x": np.float64(0.25)}
    r = _json(body, 201)
    assert r.status_code == 201 and r.media_type == "application/json"
    assert json.loads(r.body) == {"cost": None, "gap": None, "lb": None, "path": ["a", "é"], "3": [1.5, 2],
                                  "n": 4, "x": 0.25}
    huge = {"big": 2**70, "cost": float("inf")}  # beyond 64 bits: orjson refuses, json writes it
    assert json.loads(_json(huge).body) == {"big": 2**70, "cost": None}


def test_mission_answer_keeps_the_last_replans_and_the_history_keeps_all(client):
    m = client.post("/missions", json=solve_body()).json()
    events = f"/missions/{m['id']}/events"
    u, v = m["plan"]["path"][:2]
    for i in range(24):  # 25 replans with the start
        m = client.post(events, json={"type": "set_weight", "u": u, "v": v, "weight": 1000.0 + i}).json()
    assert m["version"] == 24 and len(m["replans"]) == 20
    assert [r["event"]["weight"] for r in m["replans"]] == [1000.0 + i for i in range(4, 24)]
    assert client.get(f"/missions/{m['id']}").json()["replans"] == m["replans"]
    history = client.get(events).json()
    assert [e["version"] for e in history] == list(range(25))
    assert client.delete(f"/missions/{m['id']}").status_code == 204
