"""Load test of `mustpass serve` on loopback: POST /solve, 1 / 8 / 32 concurrent clients.

Starts ``mustpass serve GRAPH`` in a child process on 127.0.0.1 (a free port), waits
for its warm-up, then for each client count runs that many concurrent clients (threads,
one httpx keep-alive connection each) for ``--seconds`` each, every client posting random
instances with ``--k`` mandatory nodes back to back. Reports throughput, p50 / p99
latency and errors (any status but 200, or a transport error), then stops the server.
Bounded: each level stops after ``--seconds`` (and at most ``--max-requests``), every
request has a 10 s timeout; only 127.0.0.1 is contacted.

    .venv/bin/python benchmarks/service_load.py          # 3 levels x 10 s = 30 s of load
"""

from __future__ import annotations

import argparse
import random
import signal
import socket
import statistics
import subprocess
import sys
import threading
import time
from pathlib import Path

import httpx

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import ROOT, command, markdown_table, stamp  # noqa: E402

import mustpass  # noqa: E402


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start_server(graph: str, port: int, workers: int) -> subprocess.Popen:
    cmd = [str(Path(sys.executable).with_name("mustpass")), "serve", graph, "--port", str(port),
           "--workers", str(workers)]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise RuntimeError(f"the server exited: {proc.stderr.read()}")
        try:
            if httpx.get(f"http://127.0.0.1:{port}/health", timeout=1).status_code == 200:
                return proc
        except httpx.HTTPError:
            pass
        time.sleep(0.2)
    proc.kill()
    raise RuntimeError("the server did not answer /health within 120 s")


def level(url: str, clients: int, seconds: float, bodies: list[dict], max_requests: int) -> dict:
    """``clients`` threads, one keep-alive connection each, posting back to back."""
    latencies: list[float] = []
    errors: list[str] = []
    stop = time.perf_counter() + seconds

    def client(i: int) -> None:
        rng = random.Random(i)
        with httpx.Client(base_url=url, timeout=10) as c:
            while time.perf_counter() < stop and len(latencies) + len(errors) < max_requests:
                body = bodies[rng.randrange(len(bodies))]
                t0 = time.perf_counter()
                try:
                    r = c.post("/solve", json=body)
                    ok = r.status_code == 200 and r.json()["status"] == "optimal"
                except httpx.HTTPError as e:
                    errors.append(type(e).__name__)
                    continue
                if ok:
                    latencies.append(time.perf_counter() - t0)
                else:
                    errors.append(f"{r.status_code} {r.text[:80]}")

    threads = [threading.Thread(target=client, args=(i,)) for i in range(clients)]
    t0 = time.perf_counter()
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    wall = time.perf_counter() - t0
    lat = sorted(latencies)
    q = lambda p: lat[min(len(lat) - 1, int(p * len(lat)))] if lat else float("nan")  # noqa: E731
    return {"clients": clients, "requests": len(lat), "errors": len(errors), "wall": wall,
            "rps": len(lat) / wall, "p50": q(0.50), "p99": q(0.99), "mean": statistics.mean(lat) if lat else 0.0,
            "samples": errors[:3]}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--graph", default="exploration")
    ap.add_argument("--k", type=int, default=8, help="mandatory nodes per request")
    ap.add_argument("--clients", type=int, nargs="+", default=[1, 8, 32])
    ap.add_argument("--seconds", type=float, default=10.0, help="load per client count")
    ap.add_argument("--max-requests", type=int, default=200_000, help="cap per client count")
    ap.add_argument("--workers", type=int, default=2, help="the server's solver threads")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--quick", action="store_true", help="a short run: 2 s per client count")
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "service_load.md"))
    args = ap.parse_args(argv)
    if args.quick:
        args.seconds = min(args.seconds, 2.0)
    head = stamp(None if argv is None else command([__file__, *argv]))
    G = mustpass.scenario(args.graph)
    rng = random.Random(args.seed)
    nodes = [str(v) for v in G]
    bodies = []
    for _ in range(500):
        s, d, *M = rng.sample(nodes, args.k + 2)
        bodies.append({"graph": args.graph, "start": s, "end": d, "mandatory": M})
    port = free_port()
    proc = start_server(args.graph, port, args.workers)
    try:
        url = f"http://127.0.0.1:{port}"
        rows = [level(url, n, args.seconds, bodies, args.max_requests) for n in args.clients]
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
    table = markdown_table(
        ["clients", "requests", "errors", "solves/s", "p50 ms", "p99 ms", "mean ms"],
        [[r["clients"], r["requests"], r["errors"], f"{r['rps']:.0f}", f"{1000 * r['p50']:.1f}",
          f"{1000 * r['p99']:.1f}", f"{1000 * r['mean']:.1f}"] for r in rows])
    text = [head, "", "# Service load", "",
            f"`mustpass serve {args.graph} --workers "
            f"{args.workers}` in its own process on 127.0.0.1, the clients (threads, one httpx keep-alive "
            "connection each) in this one, both on "
            f"the same cores. `POST /solve` on {args.graph}, |M| = {args.k}, random instances, "
            f"{args.seconds:g} s per client count.", "", table, ""]
    for r in rows:
        if r["samples"]:
            text.append(f"errors at {r['clients']} clients, e.g.: {r['samples']}")
    print("\n".join(text))
    Path(args.out).write_text("\n".join(text) + "\n")
    print(f"written: {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
