"""Shared helpers for the benchmark and study scripts: timing, tables, shared data, the stamp.

Every script writes :func:`stamp` as the first line of each result file: the commit
it ran on, its command line, the date, the CPU and the Python version, so that a
figure can be traced to the code and the machine that produced it. Study scripts
under ``studies/`` import this module by putting ``benchmarks/`` on ``sys.path``
(see :data:`ROOT`).
"""

from __future__ import annotations

import csv
import datetime as dt
import os
import platform
import shlex
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Callable, Iterator, Sequence

from mustpass._tables import geometric_mean, markdown_table  # noqa: F401 - re-exported for the scripts

ROOT = Path(__file__).resolve().parents[1]


def shared_dir() -> Path | None:
    """``$MUSTPASS_SHARED`` or ``<repo>/../shared``; ``None`` when absent."""
    p = Path(os.environ.get("MUSTPASS_SHARED", ROOT.parent / "shared"))
    return p if p.is_dir() else None


def walk_graphs(quick: bool) -> dict[str, object]:
    """The graphs of the walk-instance benchmarks: the two scenarios and, unless ``quick``, the
    Rome road graph from the shared data when present."""
    import mustpass

    out = {"maneuver": mustpass.scenario("maneuver"), "exploration": mustpass.scenario("exploration")}
    shared = shared_dir()
    road = shared / "data" / "roads" / "dimacs9" / "rome99.gr" if shared else None
    if not quick and road is not None and road.is_file():
        from mustpass.io import read_graph

        out["rome99"] = read_graph(road)
    return out


def timed(fn: Callable[[], object]) -> tuple[float, object]:
    """Wall seconds of one call, and its result."""
    t = time.perf_counter()
    out = fn()
    return time.perf_counter() - t, out


def best_time(fn: Callable[[], object], repeat: int = 3) -> tuple[float, object]:
    """Smallest wall time of ``repeat`` calls, and the last result."""
    best, out = float("inf"), None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return best, out


def median(xs: Sequence[float]) -> float:
    return statistics.median(xs) if xs else float("nan")


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}"


def _git(*args: str, cwd: Path) -> str:
    try:
        out = subprocess.run(["git", *args], cwd=cwd, capture_output=True, text=True, timeout=30)
    except (OSError, subprocess.SubprocessError):
        return ""
    return out.stdout.strip() if out.returncode == 0 else ""


def _code_dir() -> Path:
    """The folder of the ``mustpass`` package this process imports (``PYTHONPATH`` may
    point at another checkout), or the repository root when it is not importable."""
    try:
        import mustpass
    except ImportError:
        return ROOT
    return Path(mustpass.__file__).resolve().parent


#: What a run executes, as git pathspecs from the repository root: a change there makes
#: a result irreproducible from its commit. Result files are left out, so that a script
#: run after another one of the same checkout still names a clean commit.
CODE_PATHS = ("src", "benchmarks", "studies", "tests", "pyproject.toml",
              ":(exclude,glob)**/results/**")


def commit(where: Path | None = None) -> str:
    """``<short hash>`` of the checkout whose ``mustpass`` this process imports, or
    ``<short hash> (uncommitted changes)`` when a tracked file of its code
    (:data:`CODE_PATHS`) differs from that commit (a loud warning goes to stderr: such a
    result names no reproducible code). ``where``: a folder of another checkout."""
    where = _code_dir() if where is None else where
    head = _git("rev-parse", "--short", "HEAD", cwd=where) or "unknown"
    top = _git("rev-parse", "--show-toplevel", cwd=where)
    if head != "unknown" and top and _git("status", "--porcelain", "--untracked-files=no", "--", *CODE_PATHS,
                                          cwd=Path(top)):
        print(f"WARNING: the checkout of commit {head} has uncommitted changes; the result file will say "
              "'(uncommitted changes)'. Run on a clean checkout (git worktree add) for a result to keep.",
              file=sys.stderr, flush=True)
        return f"{head} (uncommitted changes)"
    return head


def command(argv: Sequence[str] | None = None) -> str:
    """The command line of this process (``sys.argv``, the script relative to the
    repository root when it lies inside it), quoted for a shell."""
    argv = list(sys.argv if argv is None else argv)
    if argv:
        script = Path(argv[0])
        try:
            script = script.resolve().relative_to(ROOT)
        except ValueError:
            script = Path(script.name)
        argv[0] = script.as_posix()
    return "python " + shlex.join(argv)


def stamp(command_line: str | None = None) -> str:
    """One line naming what produced a result file: commit, command, UTC date, CPU
    model and core count, Python version.

    ``command_line`` replaces ``sys.argv`` when the script was not run from the shell
    (e.g. ``main(argv)`` called by a test). Markdown files start with it; CSV files
    with it behind ``# `` (:func:`read_csv` skips such lines); JSON files keep it
    under the key ``"stamp"``.
    """
    when = dt.datetime.now(dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    return f"commit {commit()}; `{command_line or command()}`; {when}; {machine()}"


def csv_stamp(line: str) -> str:
    """``line`` (a :func:`stamp`) as the comment line a CSV result file starts with."""
    return "# " + line.replace("\n", " ") + "\n"


def read_csv(path: str | os.PathLike[str]) -> Iterator[dict[str, str]]:
    """Rows of a result CSV as dicts, its ``# `` stamp line skipped."""
    with open(path, newline="") as f:
        yield from csv.DictReader(line for line in f if not line.startswith("# "))


def ms(x: float) -> str:
    if x != x:
        return "-"
    return f"{x * 1000:.3f}" if x < 0.01 else f"{x * 1000:.1f}"
