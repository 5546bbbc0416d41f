"""The service's missions over a :mod:`~mustpass.service.store`: committed before
acknowledged, rebuilt by replay, exactly once under ``Idempotency-Key``.

Each process keeps the missions it has used in memory (a :class:`Mission` with its
planner). Before an event it reads the mission's version from the store and, when
another process has moved it on, replays the events it missed; it then applies the
event, and commits it only if the version is still the one it read (else it starts
again). A mission this process has never seen, or whose event failed half-way, is
rebuilt by replaying all its stored events on a fresh :class:`~mustpass.Planner`:
the replans are deterministic, so the rebuilt mission answers the next event as the
lost one would have. Rebuilding is lazy (on first use), so a restart is ready as
soon as the store is open, whatever it holds.

The functions here are synchronous; the app runs them in its worker threads, one
at a time per mission.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from datetime import datetime, timezone
from typing import Any, Callable

from mustpass.service.errors import ServiceError
from mustpass.service.missions import Mission
from mustpass.service.store import EventRow, MissionRow, Store, now

__all__ = ["Book", "Built", "Pending", "replay", "iso_time", "clean"]


@dataclass
class Pending:
    """An event applied in memory, waiting for its commit: the mission and the
    arguments of :meth:`Store.append <mustpass.service.store.Store.append>`."""

    mission: Mission
    item: tuple[str, int, EventRow, str, float]


@dataclass
class Built:
    """A mission made from its creation request, before its first plan."""

    mission: Mission
    blocked: list[tuple[str, str]]


def clean(x: Any) -> Any:
    """JSON-safe: non-finite floats become ``None``, tuples lists."""
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, dict):
        return {k: clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [clean(v) for v in x]
    return x


def iso_time(t: float) -> str:
    """Wall-clock seconds as ISO 8601 in UTC (``2026-01-02T03:04:05.678901Z``)."""
    return datetime.fromtimestamp(t, timezone.utc).strftime("%Y-%m-%dT%H:%M:%S.%fZ")


def replay(rows: list[EventRow], build: Callable[[dict[str, Any]], Built], mission_id: str | None = None,
           into: Mission | None = None) -> Mission:
    """The mission of ``rows`` (version 0 first), replayed on a fresh planner; or
    ``into`` (at the version before ``rows``) moved on by them. Each replan keeps the
    record that was stored (its time)."""
    m = into
    for row in rows:
        if m is None:
            if row.version != 0:
                raise ServiceError(409, "replay_failed", f"mission {mission_id!r}: its first stored event is "
                                   f"version {row.version}, not 0")
            built = build(row.body)
            m = built.mission
            if mission_id is not None:
                m.id = mission_id
            m.start(built.blocked)
        else:
            if row.version != m.version + 1:
                raise ServiceError(409, "replay_failed", f"mission {m.id!r}: version {row.version} follows "
                                   f"{m.version}")
            m.apply(row.body)
        m.replans[-1] = row.record
        m.version = row.version
    if m is None:
        raise ServiceError(409, "replay_failed", f"mission {mission_id!r} has no stored events")
    return m


class Book:
    """Missions over ``store``.

    Parameters
    ----------
    store:
        Where missions and events are committed.
    graphs:
        Loaded graph name -> its hash (:func:`mustpass.graph.graph_hash`).
    build:
        A stored creation body -> the mission (the app parses it as a request).
    ttl_s:
        A mission untouched this long expires (wall-clock time, shared by processes).
    max_missions:
        Missions held (not expired) at once.
    check:
        Called with the mission and an event before it is applied, to refuse it.
    """

    def __init__(self, store: Store, graphs: dict[str, str], build: Callable[[dict[str, Any]], Built],
                 ttl_s: float, max_missions: int,
                 check: Callable[[Mission, dict[str, Any]], None] | None = None) -> None:
        self.store, self.graphs, self.build, self.check = store, graphs, build, check
        self.ttl_s, self.max_missions = ttl_s, max_missions
        self.cache: dict[str, Mission] = {}

    # ------------------------------------------------------------------ helpers
    def _row(self, mission_id: str) -> MissionRow:
        row = self.store.mission(mission_id)
        if row is None:
            raise ServiceError(404, "unknown_mission", f"mission {mission_id!r} does not exist")
        if row.state != "expired" and row.touched < now() - self.ttl_s:
            self.expire()
            row = self.store.mission(mission_id) or row
        return row

    def problem(self, row: MissionRow) -> tuple[str, str] | None:
        """Why the mission's graph cannot be used here (code, message), or ``None``."""
        digest = self.graphs.get(row.graph)
        if digest is None:
            return "graph_not_loaded", (f"mission {row.id!r} runs on graph {row.graph!r}, which this server has "
                                        f"not loaded; loaded: {', '.join(self.graphs) or 'none'}")
        if digest != row.graph_hash:
            return "graph_changed", (f"mission {row.id!r} was planned on graph {row.graph!r} with hash "
                                     f"{row.graph_hash[:12]}, the loaded one hashes {digest[:12]}: it is not "
                                     "replanned on another graph")
        return None

    def _usable(self, row: MissionRow) -> None:
        if row.state == "expired":
            raise ServiceError(409, "mission_expired", f"mission {row.id!r} expired after {self.ttl_s:g} s idle; "
                               "its history stays until DELETE")
        p = self.problem(row)
        if p is not None:
            raise ServiceError(409, *p)

    def _current(self, row: MissionRow) -> Mission:
        """The cached mission brought to ``row.version`` (rebuilt when needed)."""
        m = self.cache.get(row.id)
        try:
            # only up to the row's version: another process may append after the row was read (its
            # commit then fails the version check, and the event is tried again from the new row)
            if m is None or m.version != row.version:
                into = m if m is not None and m.version < row.version else None  # else from the start
                after = -1 if into is None else into.version
                rows = [e for e in self.store.events(row.id, after=after) if e.version <= row.version]
                m = replay(rows, self.build, row.id, into=into)
        except ServiceError:
            self.cache.pop(row.id, None)
            raise
        except Exception as e:
            self.cache.pop(row.id, None)
            raise ServiceError(409, "replay_failed", f"mission {row.id!r} could not be rebuilt from its stored "
                               f"events: {e}") from None
        if m.version != row.version:
            self.cache.pop(row.id, None)
            raise ServiceError(409, "replay_failed", f"mission {row.id!r}: rebuilt at version {m.version}, the "
                               f"store holds {row.version}")
        self.cache[row.id] = m
        return m

    def _row_of(self, m: Mission, key: str | None, body: dict[str, Any], record: dict[str, Any],
                t: float) -> EventRow:
        plan = clean(m.plan.to_dict()) if m.plan is not None else None
        return EventRow(m.id, m.version, t, key, body, clean(record), clean(m.summary()), plan)

    def answer(self, mission_id: str, version: int | None = None, state: str | None = None) -> dict[str, Any]:
        """The mission as it was at ``version`` (default: the latest), from the store:
        what its request was answered with."""
        row = self.store.mission(mission_id) if version is None or state is None else None
        if version is None:
            if row is None:
                raise ServiceError(404, "unknown_mission", f"mission {mission_id!r} does not exist")
            version = row.version
        keep = Mission.max_replans
        rows = [e for e in self.store.events(mission_id, after=version - keep) if e.version <= version][-keep:]
        if not rows or rows[-1].version != version:
            raise ServiceError(404, "unknown_mission", f"mission {mission_id!r} has no version {version}")
        last = rows[-1]
        out = {**last.state, "plan": last.plan, "replans": [e.record for e in rows]}
        if state is not None:
            out["state"] = state
        elif row is not None and row.state == "expired" and version == row.version:
            out["state"] = "expired"
        return out

    # ------------------------------------------------------------------ requests
    def create(self, body: dict[str, Any], graph: str, key: str | None) -> tuple[dict[str, Any], bool]:
        """Make, plan and commit a mission; ``(answer, created)``. A known ``key``
        answers with the mission it created (``created`` false)."""
        if key is not None:
            known = self._known_create(key, body)
            if known is not None:
                return known, False
        self.expire()
        held = self.store.held()
        if held >= self.max_missions:
            raise ServiceError(429, "too_many_missions", f"this server holds at most {self.max_missions} missions; "
                               "DELETE /missions/{id} one that is over")
        built = self.build(body)
        m = built.mission
        m.start(built.blocked)
        t = now()
        first = self._row_of(m, key, body, m.replans[-1], t)
        mrow = MissionRow(m.id, graph, self.graphs[graph], 0, m.state, t, t, key)
        if not self.store.create(mrow, first):
            known = self._known_create(key, body) if key is not None else None
            if known is None:
                raise ServiceError(409, "conflict", "the mission could not be stored (an id or key clash); retry")
            return known, False
        self.cache[m.id] = m
        return m.to_dict(), True

    def _known_create(self, key: str, body: dict[str, Any]) -> dict[str, Any] | None:
        row = self.store.mission_by_key(key)
        if row is None:
            return None
        first = self.store.events(row.id, last=None)[:1]
        if first and first[0].body != body:
            raise ServiceError(422, "idempotency_key_reused", f"Idempotency-Key {key!r} was used for another "
                               "request; use a new key for a new mission")
        return self.answer(row.id, 0, first[0].state.get("state") if first else None)

    def event(self, mission_id: str, event: dict[str, Any], key: str | None,
              if_version: int | None) -> dict[str, Any]:
        """Apply ``event`` to the mission, commit it, answer with the mission."""
        for _ in range(20):
            answer, pending = self.prepare(mission_id, event, key, if_version)
            if pending is None:
                return answer
            if self.store.append(*pending.item):
                return self.settle(pending)
            self.evict(mission_id)  # another process came first: catch up and try again
        raise ServiceError(409, "version_conflict", f"mission {mission_id!r} changed under every try; retry")

    def prepare(self, mission_id: str, event: dict[str, Any], key: str | None,
                if_version: int | None) -> tuple[dict[str, Any] | None, Pending | None]:
        """The first half of :meth:`event`: the stored answer of a known ``key``
        (``(answer, None)``), or the event applied in memory and the append that
        commits it (``(None, pending)``: hand ``pending.item`` to the store, then
        :meth:`settle` it, or :meth:`evict` the mission if the store refused it)."""
        row = self._row(mission_id)
        if key is not None:
            done = self.store.event_by_key(mission_id, key)
            if done is not None:
                if done.body != event:
                    raise ServiceError(422, "idempotency_key_reused", f"Idempotency-Key {key!r} was used for "
                                       f"another event of mission {mission_id!r} (version {done.version})")
                return self.answer(mission_id, done.version, done.state.get("state")), None
        self._usable(row)
        if if_version is not None and if_version != row.version:
            raise ServiceError(409, "version_conflict", f"mission {mission_id!r} is at version {row.version}, "
                               f"not {if_version}: another event came first")
        m = self._current(row)
        if self.check is not None:
            self.check(m, event)
        try:
            record = m.apply(event)
        except BaseException:
            self.evict(mission_id)  # the planner may be half-changed: rebuild on next use
            raise
        m.version = row.version + 1
        t = now()
        return None, Pending(m, (mission_id, m.version, self._row_of(m, key, event, record, t), m.state, t))

    def settle(self, pending: Pending) -> dict[str, Any]:
        """The answer to an event whose append committed."""
        return pending.mission.to_dict()

    def evict(self, mission_id: str) -> None:
        """Forget the mission in memory: the next use rebuilds it from the store."""
        self.cache.pop(mission_id, None)

    def get(self, mission_id: str) -> dict[str, Any]:
        row = self._row(mission_id)
        p = self.problem(row)
        if p is not None:
            raise ServiceError(409, *p)
        return self.answer(mission_id, row.version, "expired" if row.state == "expired" else None)

    def history(self, mission_id: str) -> list[dict[str, Any]]:
        self._row(mission_id)
        out = []
        for e in self.store.events(mission_id):
            item = {"version": e.version, "time": iso_time(e.created), "event": e.record.get("event"),
                    "idempotency_key": e.idempotency_key}
            if e.version == 0:
                item["request"] = e.body.get("request")
            item.update({k: e.record.get(k) for k in ("status", "cost", "solver", "time_s")})
            item["plan"] = e.plan
            out.append(item)
        return out

    def list(self) -> list[dict[str, Any]]:
        self.expire()
        out = []
        for row in self.store.missions():
            p = self.problem(row)
            out.append({"id": row.id, "graph": row.graph, "state": row.state, "version": row.version,
                        "created": iso_time(row.created), "touched": iso_time(row.touched),
                        "problem": None if p is None else p[0]})
        return out

    def delete(self, mission_id: str) -> None:
        if not self.store.delete(mission_id):
            raise ServiceError(404, "unknown_mission", f"mission {mission_id!r} does not exist")
        self.cache.pop(mission_id, None)

    def expire(self) -> None:
        for mid in self.store.expire(now() - self.ttl_s):
            self.cache.pop(mid, None)
