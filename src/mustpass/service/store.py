"""Mission stores: where missions and their events are committed before they are acknowledged.

A store holds two tables. ``mustpass_missions`` has one row per mission: its id, the
name and hash of its graph, its version (the number of events applied), its state
(``active``, ``finished`` or ``expired``), when it was created and last changed, and
the ``Idempotency-Key`` of the request that created it. ``mustpass_events`` has one
row per event, version 0 being the creation: the request as received, the replan's
record, the mission's state after it and the plan it produced, and the event's
``Idempotency-Key``. A mission is rebuilt by replaying its events on a fresh
:class:`~mustpass.Planner` (:mod:`mustpass.service.missions`); the stored plans are
what the history shows and what a retried request is answered with.

Three kinds, one interface (:func:`open_store`):

* ``memory``: dictionaries in the process, lost when it ends;
* a file path: an SQLite database (the standard library's :mod:`sqlite3`) in WAL
  mode with ``synchronous=FULL``, so a commit is on disk before it returns; several
  processes on one machine may share it;
* ``postgresql://...``: a PostgreSQL database through psycopg 3, for several
  processes on one or several machines.

The schema's version is kept in ``mustpass_meta``; a store written by a newer
version is refused, an older one migrated (:data:`MIGRATIONS`).
"""

from __future__ import annotations

import json
import os
import queue
import sqlite3
import threading
import time
from concurrent.futures import Future
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mustpass.errors import MustpassError

__all__ = ["StoreError", "Store", "MemoryStore", "SQLiteStore", "PostgresStore", "open_store", "GroupCommit",
           "SCHEMA_VERSION", "MIGRATIONS", "MissionRow", "EventRow", "DEFAULT_STORE"]

#: The schema this version writes; stores with a higher one are refused.
SCHEMA_VERSION = 1

#: The file ``mustpass serve`` uses when no ``--store`` is given (in the working directory).
DEFAULT_STORE = "mustpass-missions.db"

_TABLES = [
    "CREATE TABLE mustpass_meta (key TEXT PRIMARY KEY, value TEXT NOT NULL)",
    "CREATE TABLE mustpass_missions (id TEXT PRIMARY KEY, graph TEXT NOT NULL, graph_hash TEXT NOT NULL, "
    "version INTEGER NOT NULL, state TEXT NOT NULL, created DOUBLE PRECISION NOT NULL, "
    "touched DOUBLE PRECISION NOT NULL, idempotency_key TEXT UNIQUE)",
    "CREATE TABLE mustpass_events (mission TEXT NOT NULL, version INTEGER NOT NULL, "
    "created DOUBLE PRECISION NOT NULL, idempotency_key TEXT, body TEXT NOT NULL, record TEXT NOT NULL, "
    "state TEXT NOT NULL, plan TEXT, PRIMARY KEY (mission, version), UNIQUE (mission, idempotency_key))",
    "CREATE INDEX mustpass_missions_state ON mustpass_missions (state, touched)",
]

#: ``MIGRATIONS[v]``: the statements that turn a schema of version ``v`` into ``v + 1``.
MIGRATIONS: dict[int, list[str]] = {}


class StoreError(MustpassError):
    """A store that cannot be opened or used: a missing directory, a database that
    does not answer, a file that is not a mustpass store, a newer schema."""


@dataclass(frozen=True)
class MissionRow:
    """One mission as the store holds it."""

    id: str
    graph: str
    graph_hash: str
    version: int
    state: str
    created: float
    touched: float
    idempotency_key: str | None = None


@dataclass(frozen=True)
class EventRow:
    """One event (version 0: the creation) as the store holds it; JSON columns decoded."""

    mission: str
    version: int
    created: float
    idempotency_key: str | None
    body: dict[str, Any]
    record: dict[str, Any]
    state: dict[str, Any]
    plan: dict[str, Any] | None


def _dumps(x: Any) -> str:
    return json.dumps(x, separators=(",", ":"), allow_nan=False)


class Store:
    """What every store does. Methods are safe to call from several threads."""

    url: str = "memory"
    kind: str = "memory"
    shared: bool = False  # several processes may use it

    def create(self, mission: MissionRow, first: EventRow) -> bool:
        """Insert a mission and its version-0 event; ``False`` when a mission with the
        same ``idempotency_key`` exists (nothing written)."""
        raise NotImplementedError

    def append(self, mission_id: str, version: int, event: EventRow, state: str, touched: float) -> bool:
        """Record ``event`` (of version ``version``) if the mission is still at
        ``version - 1``; ``False`` (nothing written) if another event came first or
        the event's key is already there."""
        raise NotImplementedError

    def append_many(self, items: list[tuple[str, int, EventRow, str, float]]) -> list[bool]:
        """:meth:`append` for each item (its arguments), in one commit where the store
        can: what :class:`GroupCommit` calls."""
        return [self.append(*item) for item in items]

    def mission(self, mission_id: str) -> MissionRow | None:
        raise NotImplementedError

    def mission_by_key(self, key: str) -> MissionRow | None:
        raise NotImplementedError

    def event_by_key(self, mission_id: str, key: str) -> EventRow | None:
        raise NotImplementedError

    def events(self, mission_id: str, after: int = -1, last: int | None = None) -> list[EventRow]:
        """Events of versions above ``after`` in order (only the ``last`` ones when given)."""
        raise NotImplementedError

    def missions(self) -> list[MissionRow]:
        raise NotImplementedError

    def held(self) -> int:
        """Missions not expired."""
        raise NotImplementedError

    def expire(self, before: float) -> list[str]:
        """Mark expired the missions untouched since ``before``; their ids."""
        raise NotImplementedError

    def delete(self, mission_id: str) -> bool:
        raise NotImplementedError

    def close(self) -> None:
        pass


class MemoryStore(Store):
    """The store of ``--store memory``: nothing survives the process."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._missions: dict[str, MissionRow] = {}
        self._events: dict[str, list[EventRow]] = {}
        self._keys: dict[str, str] = {}

    def create(self, mission: MissionRow, first: EventRow) -> bool:
        with self._lock:
            if mission.idempotency_key is not None and mission.idempotency_key in self._keys:
                return False
            self._missions[mission.id] = mission
            self._events[mission.id] = [first]
            if mission.idempotency_key is not None:
                self._keys[mission.idempotency_key] = mission.id
            return True

    def append(self, mission_id: str, version: int, event: EventRow, state: str, touched: float) -> bool:
        with self._lock:
            m = self._missions.get(mission_id)
            if m is None or m.version != version - 1 or m.state == "expired":
                return False
            if event.idempotency_key is not None and any(e.idempotency_key == event.idempotency_key
                                                         for e in self._events[mission_id]):
                return False
            self._events[mission_id].append(event)
            self._missions[mission_id] = MissionRow(m.id, m.graph, m.graph_hash, version, state, m.created, touched,
                                                    m.idempotency_key)
            return True

    def mission(self, mission_id: str) -> MissionRow | None:
        return self._missions.get(mission_id)

    def mission_by_key(self, key: str) -> MissionRow | None:
        mid = self._keys.get(key)
        return None if mid is None else self._missions.get(mid)

    def event_by_key(self, mission_id: str, key: str) -> EventRow | None:
        return next((e for e in self._events.get(mission_id, []) if e.idempotency_key == key), None)

    def events(self, mission_id: str, after: int = -1, last: int | None = None) -> list[EventRow]:
        rows = [e for e in self._events.get(mission_id, []) if e.version > after]
        return rows[-last:] if last else rows

    def missions(self) -> list[MissionRow]:
        return sorted(self._missions.values(), key=lambda m: (m.created, m.id))

    def held(self) -> int:
        return sum(m.state != "expired" for m in self._missions.values())

    def expire(self, before: float) -> list[str]:
        with self._lock:
            out = [m.id for m in self._missions.values() if m.state != "expired" and m.touched < before]
            for mid in out:
                m = self._missions[mid]
                self._missions[mid] = MissionRow(m.id, m.graph, m.graph_hash, m.version, "expired", m.created,
                                                 m.touched, m.idempotency_key)
            return out

    def delete(self, mission_id: str) -> bool:
        with self._lock:
            m = self._missions.pop(mission_id, None)
            self._events.pop(mission_id, None)
            if m is not None and m.idempotency_key is not None:
                self._keys.pop(m.idempotency_key, None)
            return m is not None


_MISSION_COLS = "id, graph, graph_hash, version, state, created, touched, idempotency_key"
_EVENT_COLS = "mission, version, created, idempotency_key, body, record, state, plan"


class _SQLStore(Store):
    """The SQL both databases share; subclasses connect (one connection per thread)."""

    shared = True
    _integrity: tuple[type[BaseException], ...] = ()

    def __init__(self) -> None:
        self._local = threading.local()
        self._all: list[Any] = []
        self._all_lock = threading.Lock()

    # -- connections
    def _connect(self) -> Any:
        raise NotImplementedError

    def _sql(self, q: str) -> str:
        return q

    @property
    def _conn(self) -> Any:
        c = getattr(self._local, "conn", None)
        if c is None:
            c = self._local.conn = self._connect()
            with self._all_lock:
                self._all.append(c)
        return c

    _lost: tuple[type[BaseException], ...] = ()  # errors after which a connection is dropped

    def _drop(self) -> None:
        """Forget this thread's connection (the database went away): the next call reconnects."""
        c = getattr(self._local, "conn", None)
        self._local.conn = None
        if c is not None:
            with self._all_lock:
                if c in self._all:
                    self._all.remove(c)
            try:
                c.close()
            except Exception:  # noqa: BLE001 - it is gone already
                pass

    def _query(self, q: str, args: tuple = ()) -> list[tuple]:
        c = self._conn
        try:
            cur = c.execute(self._sql(q), args)
            rows = cur.fetchall()
            c.rollback()  # a read ends its transaction (PostgreSQL opens one per statement)
        except self._lost as e:
            self._drop()
            raise StoreError(f"store {_redact(self.url)}: lost the connection ({_first_line(e)}); retry") from None
        except BaseException:
            c.rollback()
            raise
        return rows

    def _write(self, statements: list[tuple[str, tuple]]) -> bool:
        """Run ``statements`` in one transaction; ``False`` when a uniqueness or a
        version check (an UPDATE that matched no row) refused it."""
        c = self._conn
        try:
            self._begin(c)
            for q, args in statements:
                cur = c.execute(self._sql(q), args)
                if q.startswith("UPDATE") and cur.rowcount != 1:
                    c.rollback()
                    return False
            c.commit()
            return True
        except self._integrity:
            c.rollback()
            return False
        except self._lost as e:
            self._drop()
            raise StoreError(f"store {_redact(self.url)}: lost the connection ({_first_line(e)}); the change "
                             "may or may not have committed: retry with the same Idempotency-Key") from None
        except BaseException:
            c.rollback()
            raise

    def _begin(self, c: Any) -> None:
        pass

    def close(self) -> None:
        with self._all_lock:
            for c in self._all:
                try:
                    c.close()
                except Exception:  # noqa: BLE001 - closing is best effort
                    pass
            self._all.clear()
        self._local = threading.local()

    # -- schema
    def _init_schema(self, what: str) -> None:
        tables = self._tables()
        if "mustpass_meta" not in tables:
            if tables and self.kind == "sqlite":
                raise StoreError(f"{what}: an SQLite database of something else (tables: "
                                 f"{', '.join(sorted(tables)[:5])}), not a mustpass store; refusing to touch it")
            if any(t.startswith("mustpass_") for t in tables):
                raise StoreError(f"{what}: has mustpass tables but no schema version; refusing to touch it")
            self._write([(q, ()) for q in _TABLES]
                        + [("INSERT INTO mustpass_meta (key, value) VALUES (?, ?)", ("schema_version",
                                                                                    str(SCHEMA_VERSION)))])
            if "mustpass_meta" not in self._tables():  # another process created it first
                raise StoreError(f"{what}: could not create the tables")
            return
        rows = self._query("SELECT value FROM mustpass_meta WHERE key = ?", ("schema_version",))
        try:
            found = int(rows[0][0])
        except (IndexError, ValueError, TypeError):
            raise StoreError(f"{what}: its schema version is missing or unreadable; refusing to touch it") from None
        if found > SCHEMA_VERSION:
            raise StoreError(f"{what}: written by a newer mustpass (schema version {found}; this one reads up to "
                             f"{SCHEMA_VERSION}); nothing was changed")
        while found < SCHEMA_VERSION:
            steps = MIGRATIONS.get(found)
            if steps is None:
                raise StoreError(f"{what}: schema version {found} has no migration to {found + 1}")
            self._write([(q, ()) for q in steps]
                        + [("UPDATE mustpass_meta SET value = ? WHERE key = ?", (str(found + 1), "schema_version"))])
            found += 1

    def _tables(self) -> set[str]:
        raise NotImplementedError

    # -- rows
    @staticmethod
    def _mission_row(r: tuple) -> MissionRow:
        return MissionRow(r[0], r[1], r[2], int(r[3]), r[4], float(r[5]), float(r[6]), r[7])

    @staticmethod
    def _event_row(r: tuple) -> EventRow:
        return EventRow(r[0], int(r[1]), float(r[2]), r[3], json.loads(r[4]), json.loads(r[5]), json.loads(r[6]),
                        None if r[7] is None else json.loads(r[7]))

    @staticmethod
    def _event_args(e: EventRow) -> tuple:
        return (e.mission, e.version, e.created, e.idempotency_key, _dumps(e.body), _dumps(e.record),
                _dumps(e.state), None if e.plan is None else _dumps(e.plan))

    def create(self, mission: MissionRow, first: EventRow) -> bool:
        m = mission
        return self._write([
            (f"INSERT INTO mustpass_missions ({_MISSION_COLS}) VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
             (m.id, m.graph, m.graph_hash, m.version, m.state, m.created, m.touched, m.idempotency_key)),
            (f"INSERT INTO mustpass_events ({_EVENT_COLS}) VALUES (?, ?, ?, ?, ?, ?, ?, ?)", self._event_args(first)),
        ])

    def append(self, mission_id: str, version: int, event: EventRow, state: str, touched: float) -> bool:
        return self._write([
            ("UPDATE mustpass_missions SET version = ?, state = ?, touched = ? WHERE id = ? AND version = ? "
             "AND state <> 'expired'",
             (version, state, touched, mission_id, version - 1)),
            (f"INSERT INTO mustpass_events ({_EVENT_COLS}) VALUES (?, ?, ?, ?, ?, ?, ?, ?)", self._event_args(event)),
        ])

    def append_many(self, items: list[tuple[str, int, EventRow, str, float]]) -> list[bool]:
        """One transaction, one savepoint per item: an item refused (version moved on,
        key known) is undone alone, the others commit together (one disk sync)."""
        if len(items) == 1:
            return [self.append(*items[0])]
        c = self._conn
        out = []
        try:
            self._begin(c)
            for mission_id, version, event, state, touched in items:
                c.execute("SAVEPOINT mustpass_item")
                try:
                    cur = c.execute(self._sql("UPDATE mustpass_missions SET version = ?, state = ?, touched = ? "
                                              "WHERE id = ? AND version = ? AND state <> 'expired'"),
                                    (version, state, touched, mission_id, version - 1))
                    ok = cur.rowcount == 1
                    if ok:
                        c.execute(self._sql(f"INSERT INTO mustpass_events ({_EVENT_COLS}) VALUES "
                                            "(?, ?, ?, ?, ?, ?, ?, ?)"), self._event_args(event))
                except self._integrity:
                    ok = False
                c.execute("ROLLBACK TO SAVEPOINT mustpass_item" if not ok else "RELEASE SAVEPOINT mustpass_item")
                if not ok:
                    c.execute("RELEASE SAVEPOINT mustpass_item")
                out.append(ok)
            c.commit()
            return out
        except BaseException:
            c.rollback()
            raise

    def mission(self, mission_id: str) -> MissionRow | None:
        rows = self._query(f"SELECT {_MISSION_COLS} FROM mustpass_missions WHERE id = ?", (mission_id,))
        return self._mission_row(rows[0]) if rows else None

    def mission_by_key(self, key: str) -> MissionRow | None:
        rows = self._query(f"SELECT {_MISSION_COLS} FROM mustpass_missions WHERE idempotency_key = ?", (key,))
        return self._mission_row(rows[0]) if rows else None

    def event_by_key(self, mission_id: str, key: str) -> EventRow | None:
        rows = self._query(f"SELECT {_EVENT_COLS} FROM mustpass_events WHERE mission = ? AND idempotency_key = ?",
                           (mission_id, key))
        return self._event_row(rows[0]) if rows else None

    def events(self, mission_id: str, after: int = -1, last: int | None = None) -> list[EventRow]:
        if last:
            rows = self._query(f"SELECT {_EVENT_COLS} FROM mustpass_events WHERE mission = ? AND version > ? "
                               "ORDER BY version DESC LIMIT ?", (mission_id, after, last))
            rows.reverse()
        else:
            rows = self._query(f"SELECT {_EVENT_COLS} FROM mustpass_events WHERE mission = ? AND version > ? "
                               "ORDER BY version", (mission_id, after))
        return [self._event_row(r) for r in rows]

    def missions(self) -> list[MissionRow]:
        rows = self._query(f"SELECT {_MISSION_COLS} FROM mustpass_missions ORDER BY created, id")
        return [self._mission_row(r) for r in rows]

    def held(self) -> int:
        return int(self._query("SELECT COUNT(*) FROM mustpass_missions WHERE state <> 'expired'")[0][0])

    def expire(self, before: float) -> list[str]:
        ids = [r[0] for r in self._query("SELECT id FROM mustpass_missions WHERE state <> 'expired' AND touched < ?",
                                         (before,))]
        if ids:
            c = self._conn
            try:
                self._begin(c)
                c.execute(self._sql("UPDATE mustpass_missions SET state = 'expired' "
                                    "WHERE state <> 'expired' AND touched < ?"), (before,))
                c.commit()
            except BaseException:
                c.rollback()
                raise
        return ids

    def delete(self, mission_id: str) -> bool:
        c = self._conn
        try:
            self._begin(c)
            cur = c.execute(self._sql("DELETE FROM mustpass_missions WHERE id = ?"), (mission_id,))
            found = cur.rowcount > 0
            c.execute(self._sql("DELETE FROM mustpass_events WHERE mission = ?"), (mission_id,))
            c.commit()
            return found
        except BaseException:
            c.rollback()
            raise


class SQLiteStore(_SQLStore):
    """An SQLite file in WAL mode; refuses a file that is not a mustpass store or is corrupt."""

    kind = "sqlite"
    _integrity = (sqlite3.IntegrityError,)

    def __init__(self, path: str | os.PathLike, *, check: bool = True) -> None:
        super().__init__()
        self.path = Path(path)
        self.url = str(self.path)
        where = f"store {self.path}"
        parent = self.path.parent if str(self.path.parent) else Path(".")
        if not parent.exists():
            raise StoreError(f"{where}: the directory {parent} does not exist")
        if not parent.is_dir():
            raise StoreError(f"{where}: {parent} is not a directory")
        if self.path.is_dir():
            raise StoreError(f"{where}: is a directory, not a file")
        if self.path.exists():
            if not os.access(self.path, os.R_OK | os.W_OK):
                raise StoreError(f"{where}: cannot read and write it (permission denied)")
            with open(self.path, "rb") as f:
                head = f.read(16)
            if head and head != b"SQLite format 3\x00":
                raise StoreError(f"{where}: is not an SQLite database (corrupt, or another kind of file); "
                                 "refusing to replace it")
        elif not os.access(parent, os.W_OK | os.X_OK):
            raise StoreError(f"{where}: cannot create it, the directory {parent} is not writable")
        try:
            if self.path.exists() and self.path.stat().st_size > 0:
                self._precheck(where, check)
            self._init_schema(where)
        except sqlite3.DatabaseError as e:
            self.close()
            raise StoreError(f"{where}: {e} (corrupt, or not a mustpass store); refusing to use it") from None
        except StoreError:
            self.close()
            raise

    def _precheck(self, where: str, check: bool) -> None:
        """Read an existing file without writing to it (not even to switch it to WAL):
        refuse a corrupt database, another program's, or a newer schema."""
        ro = sqlite3.connect(f"{self.path.resolve().as_uri()}?mode=ro", uri=True, timeout=30.0)
        try:
            if check:
                result = [r[0] for r in ro.execute("PRAGMA quick_check").fetchall()]
                if result != ["ok"]:
                    raise StoreError(f"{where}: the database is corrupt ({result[0]}); refusing to use it")
            tables = {r[0] for r in ro.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
            if tables and "mustpass_meta" not in tables:
                raise StoreError(f"{where}: an SQLite database of something else (tables: "
                                 f"{', '.join(sorted(tables)[:5])}), not a mustpass store; refusing to touch it")
            if "mustpass_meta" in tables:
                row = ro.execute("SELECT value FROM mustpass_meta WHERE key = 'schema_version'").fetchone()
                if row is not None and str(row[0]).isdigit() and int(row[0]) > SCHEMA_VERSION:
                    raise StoreError(f"{where}: written by a newer mustpass (schema version {row[0]}; this one "
                                     f"reads up to {SCHEMA_VERSION}); nothing was changed")
        finally:
            ro.close()

    def _connect(self) -> sqlite3.Connection:
        try:
            c = sqlite3.connect(self.path, timeout=30.0, isolation_level=None, check_same_thread=False)
        except sqlite3.OperationalError as e:
            raise StoreError(f"store {self.path}: cannot open it ({e})") from None
        mode = c.execute("PRAGMA journal_mode=WAL").fetchone()[0]
        if str(mode).lower() != "wal":
            c.close()
            raise StoreError(f"store {self.path}: cannot switch it to WAL mode (got {mode})")
        c.execute("PRAGMA synchronous=FULL")
        c.execute("PRAGMA busy_timeout=30000")
        return _SQLiteConn(c)

    def _begin(self, c: Any) -> None:
        c.execute("BEGIN IMMEDIATE")

    def _tables(self) -> set[str]:
        return {r[0] for r in self._query("SELECT name FROM sqlite_master WHERE type IN ('table', 'index')")}


class _SQLiteConn:
    """An autocommit :mod:`sqlite3` connection with the commit/rollback of a DB-API one
    (``BEGIN IMMEDIATE`` takes the write lock at the start, so writers queue rather
    than fail)."""

    def __init__(self, c: sqlite3.Connection) -> None:
        self.c = c

    def execute(self, q: str, args: tuple = ()) -> sqlite3.Cursor:
        return self.c.execute(q, args)

    def commit(self) -> None:
        if self.c.in_transaction:
            self.c.execute("COMMIT")

    def rollback(self) -> None:
        if self.c.in_transaction:
            self.c.execute("ROLLBACK")

    def close(self) -> None:
        self.c.close()


class _PostgresConn:
    """An autocommit psycopg connection (a read is one round trip, no transaction to
    end) with explicit transactions for writes."""

    def __init__(self, c: Any) -> None:
        self.c = c

    def execute(self, q: str, args: tuple = ()) -> Any:
        return self.c.execute(q, args)

    def _in_transaction(self) -> bool:
        from psycopg.pq import TransactionStatus

        return self.c.info.transaction_status != TransactionStatus.IDLE

    def commit(self) -> None:
        if self._in_transaction():
            self.c.execute("COMMIT")

    def rollback(self) -> None:
        if not self.c.closed and self._in_transaction():
            self.c.execute("ROLLBACK")

    def close(self) -> None:
        self.c.close()


class PostgresStore(_SQLStore):
    """A PostgreSQL database (psycopg 3): one connection per thread, the version check
    in the UPDATE serialising a mission's events across processes and machines."""

    kind = "postgresql"

    def __init__(self, url: str, *, connect_timeout: float = 5.0) -> None:
        super().__init__()
        try:
            import psycopg
        except ImportError:
            raise StoreError("a postgresql:// store needs psycopg 3: pip install 'psycopg[binary]'") from None
        self._psycopg = psycopg
        self._integrity = (psycopg.IntegrityError,)
        self._lost = (psycopg.OperationalError, psycopg.InterfaceError)
        self.url = url
        self._timeout = connect_timeout
        self._where = f"store {_redact(url)}"
        try:
            self._init_schema(self._where)
        except psycopg.Error as e:
            self.close()
            raise StoreError(f"{self._where}: {_first_line(e)}") from None

    def _connect(self) -> Any:
        psycopg = self._psycopg
        try:
            return _PostgresConn(psycopg.connect(self.url, connect_timeout=max(1, int(self._timeout)),
                                                 autocommit=True))
        except psycopg.Error as e:
            raise StoreError(f"{self._where}: does not answer ({_first_line(e)})") from None

    def _sql(self, q: str) -> str:
        return q.replace("?", "%s")

    def _begin(self, c: Any) -> None:
        c.execute("BEGIN")

    def _tables(self) -> set[str]:
        return {r[0] for r in self._query("SELECT tablename FROM pg_tables WHERE schemaname = current_schema()")}

    def _init_schema(self, what: str) -> None:
        # one process at a time creates or migrates the tables
        c = self._conn
        c.execute("SELECT pg_advisory_lock(714205)")
        c.commit()
        try:
            super()._init_schema(what)
        finally:
            c.execute("SELECT pg_advisory_unlock(714205)")
            c.commit()


class GroupCommit:
    """A thread that commits the appends handed to it, those that arrive together in
    one transaction: with several clients, one disk sync serves several events.

    ``submit`` returns a :class:`concurrent.futures.Future` of the append's result
    (``True``: committed; ``False``: refused, nothing written), set only once the
    transaction holding it has committed.
    """

    def __init__(self, store: Store, max_batch: int = 64) -> None:
        self.store, self.max_batch = store, max_batch
        self._queue: queue.SimpleQueue = queue.SimpleQueue()
        self._thread: threading.Thread | None = None
        self._start_lock = threading.Lock()

    def submit(self, item: tuple[str, int, EventRow, str, float]) -> Future:
        fut: Future = Future()
        self._queue.put((item, fut))
        if self._thread is None:
            with self._start_lock:
                if self._thread is None:
                    self._thread = threading.Thread(target=self._run, daemon=True, name="mustpass-commit")
                    self._thread.start()
        return fut

    def _run(self) -> None:
        while True:
            batch = [self._queue.get()]
            if batch[0] is None:
                return
            while len(batch) < self.max_batch:
                try:
                    nxt = self._queue.get_nowait()
                except queue.Empty:
                    break
                if nxt is None:
                    self._queue.put(None)
                    break
                batch.append(nxt)
            try:
                results = self.store.append_many([item for item, _ in batch])
            except BaseException as e:  # noqa: BLE001 - handed to every waiting request
                for _, fut in batch:
                    fut.set_exception(e)
                continue
            for (_, fut), ok in zip(batch, results):
                fut.set_result(ok)

    def close(self) -> None:
        if self._thread is not None:
            self._queue.put(None)
            self._thread.join(timeout=10)
            self._thread = None


def _first_line(e: BaseException) -> str:
    return (str(e).strip().splitlines() or [type(e).__name__])[0]


def _redact(url: str) -> str:
    """``url`` without its password."""
    head, sep, tail = url.partition("://")
    if sep and "@" in tail:
        cred, _, host = tail.rpartition("@")
        user = cred.split(":", 1)[0]
        return f"{head}://{user}{':***' if ':' in cred else ''}@{host}"
    return url


def open_store(spec: str | None) -> Store:
    """The store ``spec`` names: ``"memory"``, ``postgresql://...`` (or ``postgres://``),
    or an SQLite file path (``None``: :data:`DEFAULT_STORE` in the working directory).

    Raises
    ------
    StoreError
        The store cannot be opened, is not a mustpass store, is corrupt, or was
        written by a newer version. Nothing is overwritten.
    """
    spec = DEFAULT_STORE if spec is None else str(spec)
    if spec == "memory":
        return MemoryStore()
    if spec.startswith(("postgresql://", "postgres://")):
        return PostgresStore(spec)
    if spec.startswith("sqlite:///"):
        spec = spec[len("sqlite:///"):]
    if not spec:
        raise StoreError("--store: empty; give a file path, memory or postgresql://...")
    return SQLiteStore(spec)


def now() -> float:
    """Wall-clock seconds (what the store's times are)."""
    return time.time()
