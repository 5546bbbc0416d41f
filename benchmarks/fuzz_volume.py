"""The fuzz suite of ``tests/test_fuzz.py`` at volume, with a record of what it tried.

Runs every fuzz test of that module in this process with ``MUSTPASS_FUZZ_SCALE``
multiplying each ``max_examples`` (default 25: about 100,000 inputs), under the same
guards as in CI (per-call alarm, 64 MiB reader ceiling, soft ``RLIMIT_AS``), and
counts the inputs each test actually tried. A test that fails is a finding: its
error (Hypothesis's shrunk example) is printed and recorded, and the run goes on.

Run: ``nice -n 19 .venv/bin/python benchmarks/fuzz_volume.py [--scale 25]``; writes
``benchmarks/results/fuzz.md``.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import sys
import sysconfig
import tempfile
import time
import traceback
from pathlib import Path
from typing import Sequence

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import ROOT, command, markdown_table, stamp  # noqa: E402

OUT = ROOT / "benchmarks" / "results" / "fuzz.md"


def short_paths(text: str, workdir: str | os.PathLike[str] | None = None) -> str:
    """``text`` (a traceback) with this machine's folders left out: the checkout's root,
    the installed packages and ``workdir`` (the run's temporary folder) become
    ``<repo>/``, ``<site-packages>/`` and ``<workdir>``, so a result file names files, not
    where they happened to lie."""
    subs = [(str(Path(p).resolve()) + os.sep, "<site-packages>/") for p in
            {sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]}]
    subs.append((str(ROOT) + os.sep, "<repo>/"))
    if workdir is not None:
        subs.append((str(Path(workdir).resolve()), "<workdir>"))
        subs.append((str(workdir), "<workdir>"))
    for old, new in sorted(subs, key=lambda x: -len(x[0])):
        text = text.replace(old, new)
    return text


def load_suite(scale: float):
    """Import tests/test_fuzz.py with ``scale`` in force (its settings read it at import)."""
    os.environ["MUSTPASS_FUZZ_SCALE"] = str(scale)
    spec = importlib.util.spec_from_file_location("fuzz_suite", ROOT / "tests" / "test_fuzz.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def runs(suite, workdir: Path) -> list[tuple[str, object]]:
    """(name, zero-argument callable) for every fuzz test, parameters filled in."""
    out: list[tuple[str, object]] = []
    for kind in sorted(suite.SEEDS):
        out.append((f"mutated {kind}", lambda k=kind: suite.test_mutated_files_fail_cleanly(workdir=workdir, kind=k)))
    for ext in suite._EXTENSIONS:
        out.append((f"random .{ext}", lambda e=ext: suite.test_random_bytes_fail_cleanly(workdir=workdir, ext=e)))
    out.append(("random contest", lambda: suite.test_random_bytes_as_a_contest_case_fail_cleanly(workdir)))
    out.append(("solve", suite.test_solve_answers_or_refuses_cleanly))
    return out


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scale", type=float, default=25.0, help="multiplier of every max_examples (default 25)")
    ap.add_argument("--only", default="", help="run only the tests whose name contains this (e.g. 'graphml')")
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args(argv)
    suite = load_suite(args.scale)
    head = stamp(None if argv is None else command([__file__, *argv]))  # before others commit more
    rows, findings = [], []
    t_all = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="mustpass-fuzz-volume-") as d:
        for name, run in runs(suite, Path(d)):
            if args.only not in name:
                continue
            before = sum(suite.CALLS.values())
            t = time.perf_counter()
            try:
                run()
                outcome = "clean"
            except Exception as exc:  # a finding: keep going
                outcome = f"FAILED: {type(exc).__name__}"
                findings.append((name, short_paths("".join(traceback.format_exception(exc)), d)[-3000:]))
            dt = time.perf_counter() - t
            n = sum(suite.CALLS.values()) - before
            rows.append([name, f"{n:,}", f"{dt:.1f}", f"{1000 * dt / max(n, 1):.2f}", outcome])
            print(f"{name:24s} {n:8,d} inputs {dt:8.1f} s  {outcome}", flush=True)
    total = sum(suite.CALLS.values())
    elapsed = time.perf_counter() - t_all
    table = markdown_table(["test", "inputs", "seconds", "ms / input", "outcome"], rows)
    text = (
        f"{head}\n\n"
        "# Fuzzing at volume\n\n"
        f"**{total:,} inputs in {elapsed / 60:.1f} min, {len(findings)} finding(s).**\n\n"
        "Every input must end in success or a `MustpassError`: any other exception, a hang "
        f"(alarm: {suite.READ_SECONDS} s per read, {suite.SOLVE_SECONDS} s per solve) or a `MemoryError` "
        f"(reader ceiling {suite.FUZZ_MEMORY}, soft RLIMIT_AS) is a finding. `solve` inputs also check the walk "
        "with `mustpass.verify` and optimal / infeasible answers against an independent brute-force oracle.\n\n"
        + table
        + "\n"
    )
    if findings:
        text += "\n## Findings\n\n" + "\n\n".join(f"### {n}\n\n```\n{tb}\n```" for n, tb in findings) + "\n"
    args.out.write_text(text)
    print(f"\n{total:,} inputs in {elapsed:.0f} s, {len(findings)} finding(s); wrote {args.out}")
    return 1 if findings else 0


if __name__ == "__main__":
    sys.exit(main())
