"""The service with mission constraints: POST /solve and POST /missions take them as JSON
(windows as [earliest, latest]) and answer with the schedule; a mission's clock moves with
each advance; bad constraints are one-line 400s naming the field."""

from __future__ import annotations

import math

import pytest

import mustpass

fastapi = pytest.importorskip("fastapi", reason="mustpass serve needs FastAPI: pip install -e .")
from fastapi.testclient import TestClient  # noqa: E402

from mustpass.service import create_app  # noqa: E402

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")

M = ["3", "5", "9"]
WINDOWS = {"3": [0, 400], "9": [100, 2000]}


@pytest.fixture(scope="module")
def client():
    with TestClient(create_app({"exploration": mustpass.scenario("exploration")}, warm=False)) as c:
        yield c


def body(**kw):
    return {"graph": "exploration", "start": "0", "end": "21", "mandatory": M, **kw}


def test_solve_with_windows_round_trips_the_schedule(client):
    r = client.post("/solve", json=body(time_windows=WINDOWS, service_time={"5": 10}))
    assert r.status_code == 200, r.text
    d = r.json()
    G = mustpass.scenario("exploration")
    direct = mustpass.solve(G, "0", "21", M, time_windows={k: tuple(v) for k, v in WINDOWS.items()},
                            service_time={"5": 10})
    assert d["status"] == "optimal" and d["objective"] == direct.objective
    assert d["served"] == [str(v) for v in direct.served]
    assert [e["node"] for e in d["schedule"]] == [*d["served"], "21"]
    five = next(e for e in d["schedule"] if e["node"] == "5")
    assert five["departure"] - five["start"] == 10
    mustpass.verify(G, "0", "21", M, d["path"], schedule=d["schedule"], service_time={"5": 10},
                    time_windows={k: tuple(v) for k, v in WINDOWS.items()})


def test_open_end_and_rewards(client):
    r = client.post("/solve", json=body(end=None, open_end=True, mandatory=["3"], optional={"9": 100, "17": 5},
                                        objective="reward", budget=3000))
    assert r.status_code == 200, r.text
    d = r.json()
    assert d["objective_kind"] == "reward" and d["objective"] in (0, 5, 100, 105)
    assert d["path"][-1] == d["served"][-1]


@pytest.mark.parametrize("kw, words", [
    ({"time_windows": {"3": [10, 1]}}, ["time_windows", "3", "earliest"]),
    ({"time_windows": {"nowhere": [0, 1]}}, ["time_windows", "nowhere"]),
    ({"optional": {"3": 1}}, ["optional", "mandatory"]),
    ({"objective": "reward"}, ["budget"]),
    ({"open_end": True}, ["open_end"]),
])
def test_bad_constraints_are_one_line_errors(client, kw, words):
    r = client.post("/solve", json=body(**kw))
    assert r.status_code in (400, 404, 422), r.text
    detail = r.json()["detail"]
    assert "\n" not in detail
    for w in words:
        assert w in detail, (w, detail)


def test_mission_clock_moves_with_advance(client):
    r = client.post("/missions", json=body(time_windows=WINDOWS))
    assert r.status_code == 201, r.text
    m = r.json()
    assert m["clock"] == 0 and m["constraints"]["time_windows"] == {"3": [0.0, 400.0], "9": [100.0, 2000.0]}
    first = m["plan"]["schedule"][0]
    r = client.post(f"/missions/{m['id']}/events", json={"type": "advance", "at": first["index"]})
    assert r.status_code == 200, r.text
    m2 = r.json()
    assert m2["clock"] == first["departure"]
    assert m2["waypoints"] == [v for v in M if v != first["node"]]
    # the rest keeps the schedule the whole plan had
    assert math.isclose(m2["plan"]["schedule"][-1]["arrival"], m["plan"]["schedule"][-1]["arrival"])
    # a late vehicle: its own clock, the window of 9 closes before it gets there
    r = client.post(f"/missions/{m['id']}/events", json={"type": "advance", "at": 1, "time": 5000})
    assert r.status_code == 200 and r.json()["plan"]["status"] == "infeasible"
