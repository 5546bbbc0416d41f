"""Killing a long job leaves no worker alive and no half-written row."""

from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _children(pid: int) -> set[int]:
    out: set[int] = set()
    for task in Path(f"/proc/{pid}/task").glob("*"):
        try:
            out |= {int(c) for c in (task / "children").read_text().split()}
        except OSError:
            pass
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def _wait_for(cond, timeout: float) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if cond():
            return True
        time.sleep(0.1)
    return cond()


def _kill_and_check(proc: subprocess.Popen, workers: int, sig: int) -> None:
    # the pool's processes: spawned children that are not the resource tracker
    assert _wait_for(lambda: len(_children(proc.pid)) >= workers, 60), "the workers never started"
    time.sleep(0.5)
    kids = _children(proc.pid)
    os.kill(proc.pid, sig)
    proc.wait(timeout=30)
    assert _wait_for(lambda: not any(_alive(k) for k in kids), 10), [k for k in kids if _alive(k)]


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="needs Linux /proc")
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM])
def test_bounded_map_workers_exit_with_their_parent(sig):
    code = (
        "import time\n"
        "from mustpass._parallel import bounded_map\n"
        "for r in bounded_map(time.sleep, [30] * 8, 2):\n"
        "    pass\n"
    )
    proc = subprocess.Popen([sys.executable, "-c", code])
    _kill_and_check(proc, 2, sig)


@pytest.mark.torch
@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="needs Linux /proc")
def test_killing_evaluate_leaves_no_orphan_and_no_torn_row(tmp_path):
    pytest.importorskip("torch")
    model = ROOT / "results" / "models" / "maneuver"
    if not (model / "config.json").is_file():
        pytest.skip("no committed maneuver model")
    out = tmp_path / "ev"
    cmd = [sys.executable, "-m", "mustpass", "evaluate", "maneuver", "--model", str(model), "--out", str(out),
           "--per-cardinality", "6", "--time-limit", "1", "--workers", "2", "--no-progress"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    rows = out / "instances.csv"
    assert _wait_for(lambda: rows.is_file() and rows.read_text().count("\n") >= 3, 120), "no row was written"
    _kill_and_check(proc, 2, signal.SIGKILL)
    text = rows.read_text()
    assert text.endswith("\n")  # whole rows only
    with open(rows, newline="") as f:
        assert all(r["solver"] for r in csv.DictReader(f))


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="needs Linux /proc")
def test_killing_label_leaves_no_orphan(tmp_path):
    from mustpass.data import generate_directory
    from mustpass.scenarios import scenario

    d = tmp_path / "d"
    generate_directory(scenario("exploration"), d, cardinalities=(8, 10), per_pair=2, seed=3)
    cmd = [sys.executable, "-m", "mustpass", "label", str(d), "--solver", "paper", "--time-limit", "1",
           "--workers", "2", "--no-progress"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    _kill_and_check(proc, 2, signal.SIGKILL)
