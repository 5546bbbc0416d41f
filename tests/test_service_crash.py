"""kill -9 under load: 8 clients post events to `mustpass serve --store FILE`, the server
is killed 5 times at random moments and restarted; every acknowledged event is stored
exactly once, none that was refused or never acknowledged, and a replay of each
mission's events on a fresh planner gives the stored walks. Then two processes over one
store (`--processes 2`). The 20-round version and the load figures are
``benchmarks/service_crash.py``."""

from __future__ import annotations

import importlib.util
import sys
import warnings
from pathlib import Path

import pytest

httpx = pytest.importorskip("httpx", reason="the service tests need httpx: pip install -e .")
pytest.importorskip("fastapi", reason="mustpass serve needs FastAPI: pip install -e .")

ROOT = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")


def harness():
    spec = importlib.util.spec_from_file_location("_service_crash", ROOT / "benchmarks" / "service_crash.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        spec.loader.exec_module(module)
    return module


def _crash(sc, store: str, log: Path, clients: int, kills: int, seed: int) -> tuple[list, list, dict]:
    """``clients`` clients against a server on ``store`` killed ``kills`` times: the clients, the
    restart times and the benchmark's tally of the store against what the clients were told."""
    server = sc.Server(store, log=log)
    server.start()
    try:
        answered, _, restarts = sc.run_clients(server.url, clients, 0, kills=kills, server=server, seed=seed)
        return answered, restarts, sc.verify(store, answered, server.url)
    finally:
        server.stop()


def test_kill_9_under_load_loses_and_duplicates_nothing(tmp_path):
    sc = harness()
    clients, restarts, counts = _crash(sc, str(tmp_path / "missions.db"), tmp_path / "server.log", 8, 5, 3)
    assert len(restarts) == 5
    assert counts["problems"] == [], counts["problems"][:5]
    assert counts["acknowledged"] >= 8 * 5  # every client was answered between every two kills
    assert counts["lost"] == counts["duplicated"] == counts["unacknowledged"] == counts["refused_stored"] == 0
    assert counts["stored"] == counts["acknowledged"] == counts["replayed"]
    assert counts["replay_mismatch"] == 0
    assert sum(c.retries for c in clients) > 0  # the kills did cut requests off


def test_two_processes_share_one_store(tmp_path):
    sc = harness()
    store = str(tmp_path / "missions.db")
    server = sc.Server(store, processes=2, log=tmp_path / "server.log")
    server.start()
    try:
        clients, _, _ = sc.run_clients(server.url, 4, 3.0, seed=5)
        counts = sc.verify(store, clients, server.url)
        with httpx.Client(base_url=server.url, timeout=30) as c:
            listed = c.get("/missions").json()
            assert sorted(m["id"] for m in listed) == sorted(cl.mission["id"] for cl in clients)
            # every process answers for every mission (the one that did not apply the last event catches up)
            m = clients[0].mission
            versions = {c.get(f"/missions/{m['id']}").json()["version"] for _ in range(8)}
            assert versions == {m["version"]}
            node = next(str(v) for v in range(22) if str(v) not in (*m["waypoints"], m["position"], m["end"]))
            r = c.post(f"/missions/{m['id']}/events", json={"type": "add_waypoint", "node": node,
                                                           "if_version": m["version"]})
            assert r.status_code == 200 and r.json()["version"] == m["version"] + 1, r.text
            stale = c.post(f"/missions/{m['id']}/events", json={"type": "remove_waypoint", "node": node,
                                                               "if_version": m["version"]})
            assert stale.status_code == 409 and stale.json()["error"] == "version_conflict"
    finally:
        server.stop()
    assert counts["problems"] == [], counts["problems"][:5]
    assert counts["acknowledged"] > 4 and counts["lost"] == counts["duplicated"] == 0


def test_kill_9_with_the_postgresql_store(tmp_path):
    sys.path.insert(0, str(ROOT / "tests"))
    from _postgres import postgres_cluster

    sc = harness()
    with postgres_cluster() as url:
        _, restarts, counts = _crash(sc, url, tmp_path / "server.log", 4, 2, 11)
    assert len(restarts) == 2 and counts["problems"] == [], counts["problems"][:5]
    assert counts["acknowledged"] >= 4 * 2
    assert counts["lost"] == counts["duplicated"] == counts["unacknowledged"] == counts["refused_stored"] == 0
    assert counts["stored"] == counts["acknowledged"] and counts["replay_mismatch"] == 0
