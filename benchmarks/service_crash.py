"""Crash and load test of `mustpass serve` with a durable store.

Crash: ``mustpass serve exploration --store FILE`` in a child process on 127.0.0.1;
``--clients`` client threads, one mission each, post events back to back (block,
unblock, set_weight, advance, add and remove a waypoint, chosen from the mission's
current plan), each with its own ``Idempotency-Key``, retrying the same request with
the same key until it gets an answer. The server is killed with SIGKILL at random
moments, ``--rounds`` times, and restarted on the same store. Then every mission is
checked against the store: every acknowledged event is there exactly once, no event
is there that its client was refused or never acknowledged, versions run 0, 1, 2, ...
without a gap, and a replay of the stored events on a fresh planner gives, event by
event, the walk and cost that were stored (and the last one is what ``GET
/missions/{id}`` answers).

Load: the same clients without kills for ``--seconds``: events/s and latency
percentiles, with the SQLite store (one process, then ``--processes 2`` on the same
file) and, when a PostgreSQL cluster can be started (``initdb`` on the PATH or in
/usr/lib/postgresql), with PostgreSQL and ``--processes 2``.

Restart: a store of ``--restart-missions`` missions of 20 events each, then the time
from starting the server to its first answer of ``/health``, and the time of the
first event on a mission (which rebuilds it by replay).

    .venv/bin/python benchmarks/service_crash.py            # 20 kills, 3 x 10 s of load, 1,000 missions
    .venv/bin/python benchmarks/service_crash.py --quick    # 5 kills, 3 s of load, 200 missions
"""

from __future__ import annotations

import argparse
import os
import random
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from contextlib import ExitStack
from pathlib import Path
from typing import Any

import httpx

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import ROOT, command, markdown_table, stamp  # noqa: E402

GRAPH = "exploration"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Server:
    """``mustpass serve`` in a child process, restartable on the same port and store."""

    def __init__(self, store: str, *, processes: int = 1, warm: bool = False, workers: int = 2,
                 log: Path | None = None) -> None:
        self.store, self.processes, self.warm, self.workers = store, processes, warm, workers
        self.port = free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        self.proc: subprocess.Popen | None = None
        self.log = open(log, "ab") if log else subprocess.DEVNULL  # noqa: SIM115

    def start(self, timeout: float = 120.0) -> float:
        """Start it; seconds until ``/health`` answered."""
        cmd = [sys.executable, "-m", "mustpass", "serve", GRAPH, "--port", str(self.port), "--store", self.store,
               "--workers", str(self.workers), "--max-missions", "100000", "--processes", str(self.processes)]
        if not self.warm:
            cmd.append("--no-warm")
        t0 = time.perf_counter()
        self.proc = subprocess.Popen(cmd, stdout=self.log, stderr=self.log, start_new_session=True)
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise RuntimeError(f"the server exited with {self.proc.returncode}")
            try:
                if httpx.get(f"{self.url}/health", timeout=1).status_code == 200:
                    return time.perf_counter() - t0
            except httpx.HTTPError:
                pass
            time.sleep(0.02)
        self.kill()
        raise RuntimeError(f"the server did not answer /health within {timeout:g} s")

    def kill(self) -> None:
        """SIGKILL to the server and, with several processes, its workers."""
        if self.proc is not None and self.proc.poll() is None:
            try:
                os.killpg(self.proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            self.proc.wait(timeout=30)
        self.proc = None

    def stop(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGINT)
            try:
                self.proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                self.kill()
        self.proc = None
        if self.log is not subprocess.DEVNULL:
            self.log.close()


def group_cpu(pgid: int) -> float:
    """CPU seconds (user + system) of the live processes of process group ``pgid``."""
    total = 0.0
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[2]) == pgid:
            total += (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    return total


def machine_busy() -> float:
    """CPU seconds all processes of the machine have used since boot (``/proc/stat``)."""
    fields = Path("/proc/stat").read_text().splitlines()[0].split()[1:]
    user, nice, system, _idle, _iowait, irq, softirq, steal = (int(x) for x in fields[:8])
    return (user + nice + system + irq + softirq + steal) / os.sysconf("SC_CLK_TCK")


def mission_body(rng: random.Random, nodes: list[str]) -> dict[str, Any]:
    s, d, *M = rng.sample(nodes, 5)
    return {"graph": GRAPH, "start": s, "end": d, "mandatory": M}


def next_event(rng: random.Random, m: dict[str, Any], nodes: list[str]) -> dict[str, Any]:
    """An event that applies to the mission as last answered (mostly)."""
    path, blocked, waypoints = m["plan"]["path"], m["blocked"], m["waypoints"]
    choices = []
    if len(path) >= 2:
        choices += ["block", "set_weight", "set_weight", "advance"]
    if blocked:
        choices += ["unblock", "unblock"]
    if len(waypoints) < 5:
        choices += ["add_waypoint"]
    if waypoints:
        choices += ["remove_waypoint"]
    kind = rng.choice(choices or ["add_waypoint"])
    if kind in ("block", "set_weight"):
        i = rng.randrange(len(path) - 1)
        ev = {"type": kind, "u": path[i], "v": path[i + 1]}
        if kind == "set_weight":
            ev["weight"] = float(rng.randint(1, 3000))
        return ev
    if kind == "unblock":
        u, v = rng.choice(blocked)
        return {"type": "unblock", "u": u, "v": v}
    if kind == "advance":
        return {"type": "advance", "at": rng.randint(1, min(3, len(path) - 1))}
    if kind == "remove_waypoint":
        return {"type": "remove_waypoint", "node": rng.choice(waypoints)}
    free = [v for v in nodes if v not in waypoints and v != m["position"] and v != m["end"]]
    return {"type": "add_waypoint", "node": rng.choice(free)}


class Client(threading.Thread):
    """One mission, events back to back, each retried with its key until answered."""

    def __init__(self, i: int, url: str, nodes: list[str], stop: threading.Event, seed: int = 0) -> None:
        super().__init__(daemon=True, name=f"client-{i}")
        self.i, self.url, self.nodes, self.stop_flag = i, url, nodes, stop
        self.rng = random.Random(seed * 1000 + i)
        self.acked: list[str] = []  # keys answered 200
        self.refused: list[str] = []  # keys answered 4xx (nothing applied)
        self.latencies: list[float] = []  # answered at the first try
        self.retries = 0
        self.errors: list[str] = []
        self.mission: dict[str, Any] | None = None

    def post(self, c: httpx.Client, path: str, body: dict, key: str) -> httpx.Response:
        first = True
        while True:
            t0 = time.perf_counter()
            try:
                r = c.post(path, json=body, headers={"Idempotency-Key": key})
            except httpx.HTTPError:
                first = False
                self.retries += 1
                time.sleep(0.05)
                continue
            if r.status_code >= 500 or r.status_code == 429:
                first = False
                self.retries += 1
                time.sleep(0.05)
                continue
            if first:
                self.latencies.append(time.perf_counter() - t0)
            return r

    def run(self) -> None:
        try:
            with httpx.Client(base_url=self.url, timeout=30) as c:
                key = f"c{self.i}-create"
                r = self.post(c, "/missions", mission_body(self.rng, self.nodes), key)
                if r.status_code != 201:
                    self.errors.append(f"create: {r.status_code} {r.text[:100]}")
                    return
                self.mission = r.json()
                self.acked.append(key)
                n = 0
                while not self.stop_flag.is_set():
                    n += 1
                    key = f"c{self.i}-{n}"
                    ev = next_event(self.rng, self.mission, self.nodes)
                    r = self.post(c, f"/missions/{self.mission['id']}/events", ev, key)
                    if r.status_code == 200:
                        self.mission = r.json()
                        self.acked.append(key)
                    else:
                        self.refused.append(key)
        except Exception as e:  # noqa: BLE001 - reported, and fails the check
            self.errors.append(f"{type(e).__name__}: {e}")


def run_clients(url: str, n: int, seconds: float, *, kills: int = 0, server: Server | None = None,
                seed: int = 0) -> tuple[list[Client], float, list[float]]:
    """``n`` clients for ``seconds`` (or through ``kills`` kill-restart rounds); the
    clients, the wall time, and the restart times."""
    import mustpass

    nodes = [str(v) for v in mustpass.scenario(GRAPH)]
    stop = threading.Event()
    clients = [Client(i, url, nodes, stop, seed) for i in range(n)]
    t0 = time.perf_counter()
    for c in clients:
        c.start()
    restarts = []
    if kills:
        assert server is not None
        rng = random.Random(seed)
        for _ in range(kills):
            # under load: once every client has had an answer since the restart, at a random moment
            seen = sum(len(c.acked) + len(c.refused) for c in clients)
            deadline = time.monotonic() + 30
            while sum(len(c.acked) + len(c.refused) for c in clients) < seen + n and time.monotonic() < deadline:
                time.sleep(0.01)
            time.sleep(rng.uniform(0.0, 0.5))
            server.kill()
            restarts.append(server.start())
        time.sleep(1.0)
    else:
        time.sleep(seconds)
    stop.set()
    for c in clients:
        c.join(timeout=120)
    return clients, time.perf_counter() - t0, restarts


def verify(store: str, clients: list[Client], url: str) -> dict[str, Any]:
    """Check the store against what the clients were told; counts and the problems found."""
    import mustpass
    from mustpass.service import create_app
    from mustpass.service.book import replay
    from mustpass.service.store import open_store

    state = create_app({GRAPH: mustpass.scenario(GRAPH)}, warm=False).state.mustpass
    st = open_store(store)
    problems: list[str] = []
    counts = {"acknowledged": 0, "stored": 0, "lost": 0, "duplicated": 0, "unacknowledged": 0, "refused_stored": 0,
              "replayed": 0, "replay_mismatch": 0}
    try:
        with httpx.Client(base_url=url, timeout=60) as http:
            for c in clients:
                problems += [f"client {c.i}: {e}" for e in c.errors]
                if c.mission is None:
                    continue
                mid = c.mission["id"]
                rows = st.events(mid)
                keys = [r.idempotency_key for r in rows]
                acked = set(c.acked)
                counts["acknowledged"] += len(c.acked)
                counts["stored"] += len(rows)
                counts["lost"] += len(acked - set(keys))
                counts["duplicated"] += len(keys) - len(set(keys))
                counts["unacknowledged"] += len(set(keys) - acked)
                counts["refused_stored"] += len(set(c.refused) & set(keys))
                if [r.version for r in rows] != list(range(len(rows))):
                    problems.append(f"mission {mid}: versions {[r.version for r in rows][:10]}... not 0, 1, 2, ...")
                row = st.mission(mid)
                if row is None or row.version != len(rows) - 1:
                    problems.append(f"mission {mid}: its row says version {row and row.version}, "
                                    f"{len(rows)} events stored")
                m = None
                for r in rows:
                    m = replay([r], state.build, mid, into=m)
                    got = m.plan.to_dict() if m.plan is not None else None
                    counts["replayed"] += 1
                    if (got or {}).get("path") != (r.plan or {}).get("path") or \
                            (got or {}).get("cost") != (r.plan or {}).get("cost"):
                        counts["replay_mismatch"] += 1
                        problems.append(f"mission {mid} version {r.version}: replay {got and got['cost']} "
                                        f"{got and got['path']}, stored {r.plan and r.plan['cost']}")
                live = http.get(f"/missions/{mid}").json()
                if m is not None and (live["plan"]["path"], live["plan"]["cost"]) != (m.plan.to_dict()["path"],
                                                                                      m.plan.to_dict()["cost"]):
                    problems.append(f"mission {mid}: GET answers another plan than the replay")
                if live.get("version") != len(rows) - 1:
                    problems.append(f"mission {mid}: GET answers version {live.get('version')}")
    finally:
        st.close()
    counts["problems"] = problems
    return counts


def load(server: Server, label: str, n: int, seconds: float, seed: int) -> dict[str, Any]:
    """``n`` clients for ``seconds`` against ``server``, with the CPU time it and the
    clients took per event."""
    cpu0, mine0, all0 = group_cpu(server.proc.pid), time.process_time(), machine_busy()
    clients, wall, _ = run_clients(server.url, n, seconds, seed=seed)
    row = latency_row(label, clients, wall)
    server_cpu, client_cpu = group_cpu(server.proc.pid) - cpu0, time.process_time() - mine0
    row["server_cpu"] = server_cpu / max(row["events"], 1)
    row["client_cpu"] = client_cpu / max(row["events"], 1)
    # the cores' time that other processes took meanwhile, in cores (2.0: both, all the time)
    row["others"] = max(0.0, machine_busy() - all0 - server_cpu - client_cpu) / wall
    return row


def latency_row(label: str, clients: list[Client], wall: float) -> dict[str, Any]:
    lat = sorted(x for c in clients for x in c.latencies)
    q = lambda p: lat[min(len(lat) - 1, int(p * len(lat)))] if lat else float("nan")  # noqa: E731
    events = sum(len(c.acked) + len(c.refused) for c in clients)
    errors = sum(len(c.errors) for c in clients)
    return {"label": label, "events": events, "errors": errors, "retries": sum(c.retries for c in clients),
            "rps": events / wall, "p50": q(0.5), "p99": q(0.99), "max": lat[-1] if lat else float("nan"),
            "wall": wall}


def fill_store(path: str, missions: int, events: int = 20) -> None:
    """``missions`` missions of ``events`` events each: one made through the service,
    copied under new ids (the restart reads rows; it does not care they are alike)."""
    import mustpass
    from fastapi.testclient import TestClient

    from mustpass.service import create_app

    nodes = [str(v) for v in mustpass.scenario(GRAPH)]
    rng = random.Random(1)
    with TestClient(create_app({GRAPH: mustpass.scenario(GRAPH)}, warm=False, store=path)) as c:
        m = c.post("/missions", json=mission_body(rng, nodes)).json()
        n = 0
        while n < events:
            r = c.post(f"/missions/{m['id']}/events", json=next_event(rng, m, nodes))
            if r.status_code == 200:
                m, n = r.json(), n + 1
    import sqlite3

    with sqlite3.connect(path) as db:
        cols_m = "graph, graph_hash, version, state, created, touched"
        cols_e = "version, created, idempotency_key, body, record, state, plan"
        for i in range(1, missions):
            new = f"{m['id'][:24]}{i:08d}"
            db.execute(f"INSERT INTO mustpass_missions (id, {cols_m}) SELECT ?, {cols_m} FROM mustpass_missions "
                       "WHERE id = ?", (new, m["id"]))
            db.execute(f"INSERT INTO mustpass_events (mission, {cols_e}) SELECT ?, {cols_e} FROM mustpass_events "
                       "WHERE mission = ?", (new, m["id"]))


def postgres() -> Any:
    """A context manager yielding a throwaway cluster's URL (``tests/_postgres.py``)."""
    sys.path.insert(0, str(ROOT / "tests"))
    from _postgres import postgres_cluster

    return postgres_cluster()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--clients", type=int, default=8)
    ap.add_argument("--rounds", type=int, default=20, help="kill -9 and restart this many times")
    ap.add_argument("--seconds", type=float, default=10.0, help="load without kills, per store")
    ap.add_argument("--restart-missions", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--quick", action="store_true", help="5 kills, 3 s of load, 200 missions")
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "service_crash.md"))
    args = ap.parse_args(argv)
    if args.quick:
        args.rounds, args.seconds, args.restart_missions = min(args.rounds, 5), min(args.seconds, 3.0), 200
    head = stamp(None if argv is None else command([__file__, *argv]))
    tmp = Path(tempfile.mkdtemp(prefix="mustpass-crash-"))
    text = [head, "", "# Service crash and load", ""]
    try:
        # ---- crash
        store = str(tmp / "crash.db")
        server = Server(store, log=tmp / "crash.log")
        server.start()
        try:
            clients, wall, restarts = run_clients(server.url, args.clients, 0, kills=args.rounds, server=server,
                                                  seed=args.seed)
            counts = verify(store, clients, server.url)
        finally:
            server.stop()
        row = latency_row("crash", clients, wall)
        text += [f"`mustpass serve {GRAPH} --store FILE.db --no-warm` (SQLite, WAL, synchronous=FULL), "
                 f"{args.clients} clients (threads, one mission each, every event with its own Idempotency-Key, "
                 f"retried until answered), SIGKILL {args.rounds} times, each at a random moment (0 to 0.5 s) "
                 f"after the clients had {args.clients} answers since the last restart, "
                 "restarted on the same store each time.", "",
                 markdown_table(["kills", "acknowledged", "stored", "lost", "duplicated", "stored unacknowledged",
                                 "refused but stored", "events replayed", "replay != stored", "client retries",
                                 "restart to /health, median s"],
                                [[args.rounds, counts["acknowledged"], counts["stored"], counts["lost"],
                                  counts["duplicated"], counts["unacknowledged"], counts["refused_stored"],
                                  counts["replayed"], counts["replay_mismatch"], row["retries"],
                                  f"{sorted(restarts)[len(restarts) // 2]:.2f}" if restarts else "-"]]), ""]
        if counts["problems"]:
            text += ["Problems:", ""] + [f"- {p}" for p in counts["problems"][:20]] + [""]
        # ---- load
        rows = []
        server = Server(str(tmp / "load.db"), warm=True)
        server.start()
        try:
            rows.append(load(server, "SQLite, 1 process", args.clients, args.seconds, args.seed + 1))
        finally:
            server.stop()
        # one process is held to one core by the interpreter's lock; two share the file (WAL)
        server = Server(str(tmp / "load2.db"), processes=2, warm=True)
        server.start()
        try:
            rows.append(load(server, "SQLite, 2 processes", args.clients, args.seconds, args.seed + 1))
        finally:
            server.stop()
        pg_note = ""
        try:
            with ExitStack() as stack:
                url = stack.enter_context(postgres())
                server = Server(url, processes=2, warm=True)
                server.start()
                stack.callback(server.stop)
                rows.append(load(server, "PostgreSQL, 2 processes", args.clients, args.seconds, args.seed + 2))
        except BaseException as e:  # noqa: BLE001 - pytest's skip is a BaseException
            if isinstance(e, KeyboardInterrupt):
                raise
            pg_note = f"PostgreSQL was not measured: {e}"
        text += [f"Load: {args.clients} clients posting events back to back for {args.seconds:g} s, no kills "
                 "(latency of requests answered at the first try; `--workers 2`, warm; the clients run in this "
                 "process, on the same cores as the server; CPU ms per event of the server's processes and of "
                 "the clients, which bound the rate the cores allow; and the cores that other processes of the "
                 f"machine kept busy meanwhile, out of {os.cpu_count()}).", "",
                 markdown_table(["store", "events", "errors", "events/s", "p50 ms", "p99 ms", "max ms",
                                 "server CPU ms/event", "client CPU ms/event", "cores busy elsewhere"],
                                [[r["label"], r["events"], r["errors"], f"{r['rps']:.0f}", f"{1000 * r['p50']:.1f}",
                                  f"{1000 * r['p99']:.1f}", f"{1000 * r['max']:.1f}",
                                  f"{1000 * r['server_cpu']:.2f}", f"{1000 * r['client_cpu']:.2f}",
                                  f"{r['others']:.2f}"]
                                 for r in rows]), ""]
        if pg_note:
            text += [pg_note, ""]
        # ---- restart
        empty = Server(str(tmp / "empty.db"))
        try:
            ready_empty = empty.start()
        finally:
            empty.stop()
        big = str(tmp / "big.db")
        fill_store(big, args.restart_missions)
        size = Path(big).stat().st_size
        server = Server(big)
        ready = server.start()
        try:
            with httpx.Client(base_url=server.url, timeout=60) as c:
                listing = c.get("/missions").json()
                mid = listing[len(listing) // 2]["id"]
                t0 = time.perf_counter()
                got = c.get(f"/missions/{mid}")
                t_get = time.perf_counter() - t0
                t0 = time.perf_counter()
                r = c.post(f"/missions/{mid}/events", json={"type": "add_waypoint", "node": "0"})
                if r.status_code == 400:
                    r = c.post(f"/missions/{mid}/events", json={"type": "add_waypoint", "node": "1"})
                t_event = time.perf_counter() - t0
                t0 = time.perf_counter()
                c.post(f"/missions/{mid}/events", json={"type": "remove_waypoint", "node": r.json()["waypoints"][-1]})
                t_next = time.perf_counter() - t0
        finally:
            server.stop()
        text += [f"Restart: a store of {len(listing):,} missions of 20 events each ({size / 2**20:.1f} MiB); "
                 "missions are rebuilt lazily, by replay, on their first event.", "",
                 markdown_table(["start to /health s", "same, empty store s", "GET /missions/{id} ms",
                                 "first event (replays 20) ms", "next event ms"],
                                [[f"{ready:.2f}", f"{ready_empty:.2f}",
                                  f"{1000 * t_get:.1f}" if got.status_code == 200 else got.status_code,
                                  f"{1000 * t_event:.1f}", f"{1000 * t_next:.1f}"]]), ""]
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    print("\n".join(text))
    Path(args.out).write_text("\n".join(text) + "\n")
    print(f"written: {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
