"""Durable missions: the store (SQLite, PostgreSQL), recovery by replay, exactly-once
events under Idempotency-Key, versions, the history, expiry, graphs that changed, and
the stores refused at start-up."""

from __future__ import annotations

import contextlib
import hashlib
import io
import sqlite3
import threading
import warnings

import networkx as nx
import pytest

import mustpass
import mustpass.cli

fastapi = pytest.importorskip("fastapi", reason="mustpass serve needs FastAPI: pip install -e .")
with warnings.catch_warnings():
    warnings.simplefilter("ignore", DeprecationWarning)
    from fastapi.testclient import TestClient  # noqa: E402

from _postgres import postgres_cluster  # noqa: E402

from mustpass.service import Limits, create_app  # noqa: E402
from mustpass.service import store as store_mod  # noqa: E402
from mustpass.service.store import StoreError, open_store  # noqa: E402

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")

M = ["3", "5", "9"]


def graphs() -> dict[str, nx.Graph]:
    return {"exploration": mustpass.scenario("exploration")}


def body(**kw):
    return {"graph": "exploration", "start": "0", "end": "21", "mandatory": M, **kw}


@pytest.fixture(scope="module")
def pg_url():
    with postgres_cluster() as url:
        yield url


@pytest.fixture(params=["sqlite", "postgresql"])
def store_spec(request, tmp_path):
    """A fresh store of each kind (PostgreSQL: a fresh schema in the module's cluster)."""
    if request.param == "sqlite":
        yield str(tmp_path / "missions.db")
        return
    url = request.getfixturevalue("pg_url")
    import psycopg

    schema = f"t{hashlib.sha1(request.node.nodeid.encode()).hexdigest()[:12]}"
    with psycopg.connect(url, autocommit=True) as c:
        c.execute(f"DROP SCHEMA IF EXISTS {schema} CASCADE")
        c.execute(f"CREATE SCHEMA {schema}")
    yield f"{url}&options=-csearch_path%3D{schema}"


@contextlib.contextmanager
def client(spec, gs=None, **kw):
    with TestClient(create_app(gs or graphs(), warm=False, store=spec, **kw)) as c:
        yield c


def script(events_url, c, m):
    """A mission's events of every kind, chosen from its plan as it goes; yields each answer."""
    path = m["plan"]["path"]
    steps = [
        {"type": "block", "u": path[1], "v": path[2]},
        None,  # set_weight on the new walk
        {"type": "add_waypoint", "node": "14"},
        {"type": "remove_waypoint", "node": "3"},
        {"type": "advance", "at": 2},
        {"type": "unblock", "u": path[1], "v": path[2]},
        {"type": "advance", "at": 1},
    ]
    for step in steps:
        if step is None:
            p = m["plan"]["path"]
            step = {"type": "set_weight", "u": p[2], "v": p[3], "weight": 4000.0}
        r = c.post(events_url, json=step)
        assert r.status_code == 200, r.text
        m = r.json()
        yield step, m


def strip(m):
    """A mission without the solve times (a replay takes its own)."""
    m = dict(m)
    m["plan"] = {k: v for k, v in m["plan"].items() if k not in ("stats",)}
    m["plan"]["incumbents"] = [c for _, c in m["plan"]["incumbents"]]
    m.pop("replans")
    return m


@pytest.mark.parametrize("constraints", [{}, {"time_windows": {"3": [0, 4000], "9": [100, 9000]},
                                              "service_time": {"5": 10}}], ids=["plain", "windows"])
def test_a_restarted_server_answers_as_the_lost_one_would(store_spec, constraints):
    """Every event is applied by a server that has just been restarted on the store, and
    by one that never was (in memory): same walk, cost and schedule every time."""
    with client("memory") as twin:
        m0 = twin.post("/missions", json=body(**constraints)).json()
        expected = [(step, strip(m)) for step, m in script(f"/missions/{m0['id']}/events", twin, m0)]
    with client(store_spec) as c:
        mid = c.post("/missions", json=body(**constraints)).json()["id"]
    for step, want in expected:
        with client(store_spec) as c:  # a fresh process: nothing in memory
            r = c.post(f"/missions/{mid}/events", json=step)
            assert r.status_code == 200, r.text
            got = strip(r.json())
            assert {**got, "id": None} == {**want, "id": None}
            assert c.get(f"/missions/{mid}").json() == r.json()
    with client(store_spec) as c:
        hist = c.get(f"/missions/{mid}/events").json()
        assert [e["version"] for e in hist] == list(range(len(expected) + 1))
        assert [e["event"]["type"] for e in hist] == ["start"] + [s["type"] for s, _ in expected]
        assert [e["plan"]["cost"] for e in hist[1:]] == [w["plan"]["cost"] for _, w in expected]
        assert hist[0]["request"]["mandatory"] == M and all(e["idempotency_key"] is None for e in hist)


def test_idempotency_key_applies_once_and_answers_the_first_answer(store_spec):
    with client(store_spec) as c:
        r1 = c.post("/missions", json=body(), headers={"Idempotency-Key": "create-1"})
        r2 = c.post("/missions", json=body(), headers={"Idempotency-Key": "create-1"})
        assert r1.status_code == r2.status_code == 201 and r1.json() == r2.json()
        assert [m["id"] for m in c.get("/missions").json()] == [r1.json()["id"]]
        assert c.post("/missions", json=body(mandatory=["3"]), headers={"Idempotency-Key": "create-1"}
                      ).json()["error"] == "idempotency_key_reused"
        ev = f"/missions/{r1.json()['id']}/events"
        u, v = r1.json()["plan"]["path"][1:3]
        first = c.post(ev, json={"type": "block", "u": u, "v": v}, headers={"Idempotency-Key": "e-1"})
        assert first.status_code == 200 and first.json()["version"] == 1
        c.post(ev, json={"type": "add_waypoint", "node": "14"}, headers={"Idempotency-Key": "e-2"})
    with client(store_spec) as c:  # a retry after a restart: still the first answer, nothing applied twice
        again = c.post(ev, json={"type": "block", "u": u, "v": v}, headers={"Idempotency-Key": "e-1"})
        assert again.status_code == 200 and again.json() == first.json()
        reused = c.post(ev, json={"type": "unblock", "u": u, "v": v}, headers={"Idempotency-Key": "e-1"})
        assert reused.status_code == 422 and reused.json()["error"] == "idempotency_key_reused"
        hist = c.get(ev).json()
        assert [e["idempotency_key"] for e in hist] == ["create-1", "e-1", "e-2"]
        assert c.get(ev.rsplit("/", 1)[0]).json()["version"] == 2


def test_if_version_refuses_an_event_another_came_before(store_spec):
    with client(store_spec) as a, client(store_spec) as b:  # two servers over one store
        m = a.post("/missions", json=body()).json()
        ev = f"/missions/{m['id']}/events"
        r = b.post(ev, json={"type": "add_waypoint", "node": "14", "if_version": 0})
        assert r.status_code == 200 and r.json()["version"] == 1, r.text
        r = a.post(ev, json={"type": "add_waypoint", "node": "12", "if_version": 0})
        assert r.status_code == 409 and r.json()["error"] == "version_conflict" and "version 1" in r.json()["detail"]
        # a, behind, catches up from the store before applying
        r = a.post(ev, json={"type": "remove_waypoint", "node": "14", "if_version": 1})
        assert r.status_code == 200 and r.json()["version"] == 2 and r.json()["waypoints"] == M
        assert b.get(ev.rsplit("/", 1)[0]).json() == r.json()


def test_concurrent_retries_of_one_key_apply_once(store_spec):
    with client(store_spec) as a, client(store_spec) as b:
        m = a.post("/missions", json=body()).json()
        ev = f"/missions/{m['id']}/events"
        answers = []

        def post(c):
            answers.append(c.post(ev, json={"type": "add_waypoint", "node": "14"}, headers={"Idempotency-Key": "k"}))

        threads = [threading.Thread(target=post, args=(c,)) for c in (a, b, a, b)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        assert {r.status_code for r in answers} == {200}
        assert len({r.json()["version"] for r in answers}) == 1
        assert [e["idempotency_key"] for e in a.get(ev).json()] == [None, "k"]


def test_graph_changed_or_missing_is_409_never_replanned(tmp_path):
    spec = str(tmp_path / "m.db")
    with client(spec) as c:
        mid = c.post("/missions", json=body()).json()["id"]
    G = mustpass.scenario("exploration")
    u, v = next(iter(G.edges))
    G[u][v]["weight"] += 1
    with client(spec, {"exploration": G}) as c:
        r = c.post(f"/missions/{mid}/events", json={"type": "advance", "at": 1})
        assert r.status_code == 409 and r.json()["error"] == "graph_changed" and "hash" in r.json()["detail"]
        assert c.get("/missions").json()[0]["problem"] == "graph_changed"
    with client(spec, {"maneuver": mustpass.scenario("maneuver")}) as c:
        r = c.post(f"/missions/{mid}/events", json={"type": "advance", "at": 1})
        assert r.status_code == 409 and r.json()["error"] == "graph_not_loaded"
        assert len(c.get(f"/missions/{mid}/events").json()) == 1  # the history is still there


def test_limits_count_the_stored_missions(tmp_path):
    spec = str(tmp_path / "m.db")
    with client(spec, limits=Limits(max_missions=1)) as c:
        assert c.post("/missions", json=body()).status_code == 201
    with client(spec, limits=Limits(max_missions=1)) as c:
        assert c.post("/missions", json=body()).status_code == 429
        assert c.get("/health").json() == {"status": "ok", "warm_s": None, "store": "sqlite", "missions": 1}


def test_finished_state(tmp_path):
    with client(str(tmp_path / "m.db")) as c:
        m = c.post("/missions", json=body(mandatory=["3"])).json()
        m = c.post(f"/missions/{m['id']}/events",
                   json={"type": "advance", "at": len(m["plan"]["path"]) - 1}).json()
        assert m["state"] == "finished" and m["position"] == "21"
        assert c.get("/missions").json()[0]["state"] == "finished"


# ---------------------------------------------------------------------------- stores refused


def cli_error(argv) -> str:
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        assert mustpass.cli.main(argv) == 2
    lines = err.getvalue().strip().splitlines()
    assert len(lines) == 1, lines
    return lines[0]


def sha(path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_bad_stores_are_one_line_errors_and_nothing_is_overwritten(tmp_path, monkeypatch):
    monkeypatch.setattr(mustpass.service, "serve", lambda *a, **k: pytest.fail("served"))
    assert "does not exist" in cli_error(["serve", "maneuver", "--store", str(tmp_path / "nowhere" / "m.db")])
    (tmp_path / "file").write_text("x")
    assert "not a directory" in cli_error(["serve", "maneuver", "--store", str(tmp_path / "file" / "m.db")])
    junk = tmp_path / "junk.db"
    junk.write_bytes(b"not a database at all" * 100)
    before = sha(junk)
    assert "not an SQLite database" in cli_error(["serve", "maneuver", "--store", str(junk)])
    assert sha(junk) == before
    other = tmp_path / "other.db"
    with sqlite3.connect(other) as c:
        c.execute("CREATE TABLE customers (name TEXT)")
    before = sha(other)
    assert "not a mustpass store" in cli_error(["serve", "maneuver", "--store", str(other)])
    assert sha(other) == before
    assert "does not answer" in cli_error(["serve", "maneuver", "--store", "postgresql://nobody@127.0.0.1:1/x"])
    assert "shared store" in cli_error(["serve", "maneuver", "--store", "memory", "--processes", "2"])


@pytest.mark.skipif(__import__("os").geteuid() == 0, reason="root writes into any directory")
def test_unwritable_directory(tmp_path):
    d = tmp_path / "ro"
    d.mkdir()
    d.chmod(0o500)
    with pytest.raises(StoreError, match="not writable"):
        open_store(str(d / "m.db"))


def test_a_newer_schema_is_refused_an_older_one_migrated(tmp_path, monkeypatch):
    path = tmp_path / "m.db"
    with client(str(path)) as c:
        c.post("/missions", json=body())
    open_store(str(path)).close()
    with sqlite3.connect(path) as c:
        c.execute("UPDATE mustpass_meta SET value = '99' WHERE key = 'schema_version'")
    before = sha(path)
    with pytest.raises(StoreError, match=r"newer mustpass \(schema version 99; this one reads up to 1\)"):
        open_store(str(path))
    assert sha(path) == before
    with sqlite3.connect(path) as c:
        c.execute("UPDATE mustpass_meta SET value = '1' WHERE key = 'schema_version'")
    monkeypatch.setattr(store_mod, "SCHEMA_VERSION", 2)
    monkeypatch.setattr(store_mod, "MIGRATIONS", {1: ["ALTER TABLE mustpass_missions ADD COLUMN note TEXT"]})
    open_store(str(path)).close()
    with sqlite3.connect(path) as c:
        assert c.execute("SELECT value FROM mustpass_meta").fetchone() == ("2",)
        assert "note" in [r[1] for r in c.execute("PRAGMA table_info(mustpass_missions)")]
        assert c.execute("SELECT COUNT(*) FROM mustpass_missions").fetchone() == (1,)


def test_a_corrupted_sqlite_file_is_refused(tmp_path):
    path = tmp_path / "m.db"
    with client(str(path)) as c:
        for _ in range(5):
            c.post("/missions", json=body())
    s = open_store(str(path))
    s.close()
    with sqlite3.connect(path) as c:
        c.execute("PRAGMA wal_checkpoint(TRUNCATE)")
    data = bytearray(path.read_bytes())
    assert len(data) >= 3 * 4096
    data[4096 + 8 : 4096 + 200] = b"\xa5" * 192  # the second page's header and cells
    path.write_bytes(bytes(data))
    before = sha(path)
    with pytest.raises(StoreError, match="corrupt"):
        open_store(str(path))
    assert sha(path) == before


def test_a_process_behind_catches_up_to_the_row_it_read_not_past_it(store_spec):
    """Process a reads the mission's row at version 1, then b appends version 2 before a replays:
    a rebuilds to version 1 (the row it read), its commit then loses the version check, and the
    event is applied after b's. Replaying past the row answered 409 ``replay_failed``."""
    from mustpass.service.errors import ServiceError

    with client(store_spec) as a, client(store_spec) as b:
        m = a.post("/missions", json=body()).json()
        ev = f"/missions/{m['id']}/events"
        assert b.post(ev, json={"type": "add_waypoint", "node": "14"}).status_code == 200
        book_a = a.app.state.mustpass.book
        row = book_a.store.mission(m["id"])  # version 1; a's own copy is at version 0
        assert row.version == 1 and book_a.cache[m["id"]].version == 0
        assert b.post(ev, json={"type": "add_waypoint", "node": "12"}).status_code == 200  # version 2
        try:
            rebuilt = book_a._current(row)
        except ServiceError as e:  # pragma: no cover - the bug this guards against
            pytest.fail(f"rebuilding to the row read answered {e}")
        assert rebuilt.version == 1 and "14" in [str(w) for w in rebuilt.waypoints]
        r = a.post(ev, json={"type": "remove_waypoint", "node": "14"})
        assert r.status_code == 200 and r.json()["version"] == 3, r.text
