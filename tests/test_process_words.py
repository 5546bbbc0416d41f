"""No words of process in what the repository publishes.

The documentation, the studies, the benchmarks and their results, the committed
datasets' cards and the package's own text describe the software and its measurements.
Words that only make sense where and while the work was done -- a machine's folders,
tracker numbers, "this stop", a "session", "scratch" scripts, "other jobs" on a
"shared machine", its "load average", a "working tree" or "+changes" instead of a
commit, "notes kept" elsewhere, "today" -- name nothing a reader can check, so this test
fails on any of them, listing ``file:line: match``.

The matcher is tested on its own first (a line with each kind of violation is caught,
the look-alikes that are not violations pass).
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: Files and folders scanned, relative to the repository root.
SCANNED = ("README.md", "CHANGELOG.md", "docs", "studies", "benchmarks", "results", "src")
#: Text files that are read; everything else (Parquet, PNG, safetensors, numba caches) is skipped.
TEXT_SUFFIXES = frozenset({".md", ".py", ".txt", ".json", ".jsonl", ".csv", ".toml", ".yml", ".yaml",
                           ".html", ".js"})
#: Large line-per-record data files are skipped beyond this size.
MAX_JSONL_BYTES = 1 << 20

#: (name, pattern); every pattern is case-insensitive.
PATTERNS: tuple[tuple[str, re.Pattern[str]], ...] = tuple((name, re.compile(rx, re.IGNORECASE)) for name, rx in (
    # a machine's folders; not the tail of a URL or of a relative path (``x/tmp/``, ``../tmp/``)
    ("machine path", r"(?<![\w.~-])/(?:work|tmp|home|root)/"),
    ("tracker number", r"\bissue\s*#?\d+"),
    # ``#12`` in prose; not a Markdown heading (``# Title``), a link anchor ``](#12-x)``, an HTML
    # entity ``&#39;``, a colour in quotes or after a colon (``"#333"``, ``color: #333``), or ``a#1``
    ("tracker number", r"(?<![\w&/#\"':])(?<!\]\()(?<!: )#\d{1,3}\b(?![\w;\"'])"),
    ("process word", r"\bthis stop\b"),
    ("process word", r"\bstop \d+"),
    ("process word", r"\bsession\b"),
    ("process word", r"scratch"),
    ("process word", r"\bother jobs\b"),
    ("process word", r"\bshared machine\b"),
    ("process word", r"\bload average\b"),
    ("process word", r"\bworking tree\b"),
    ("process word", r"\+changes\b"),
    ("process word", r"\bnotes kept\b"),
    ("process word", r"\btoday\b"),
))

#: Phrases that contain a pattern's word in another sense; removed from a line before matching.
ALLOWED = re.compile("|".join(re.escape(p) for p in (
    "requests.Session", "sqlalchemy session", "pytest session", 'scope="session"', "scope='session'",
    "from scratch",
)), re.IGNORECASE)


def violations(line: str) -> list[str]:
    """The words of process in ``line`` (empty when it is clean)."""
    line = ALLOWED.sub(" ", line)
    return [m.group(0) for _, rx in PATTERNS for m in rx.finditer(line)]


def scan(text: str, name: str) -> list[str]:
    """``name:line: match`` for every violation in ``text``."""
    return [f"{name}:{i}: {hit}" for i, line in enumerate(text.splitlines(), 1) for hit in violations(line)]


def scanned_files(root: Path = ROOT) -> list[Path]:
    """The text files under :data:`SCANNED` (hidden folders, caches and large data skipped)."""
    out: list[Path] = []
    for entry in SCANNED:
        top = root / entry
        paths = [top] if top.is_file() else sorted(top.rglob("*")) if top.is_dir() else []
        for p in paths:
            rel = p.relative_to(root).parts
            if not p.is_file() or p.suffix not in TEXT_SUFFIXES:
                continue
            if any(part.startswith(".") or part == "__pycache__" or part.endswith(".egg-info") for part in rel):
                continue
            if p.suffix == ".jsonl" and p.stat().st_size > MAX_JSONL_BYTES:
                continue
            out.append(p)
    return out


# ---- the matcher ---------------------------------------------------------------------------


@pytest.mark.parametrize("line", [
    "The run wrote /work/main/out.md.",
    "see `/tmp/zs1` for the table",
    "cached under /home/user/.cache/",
    "as root: /root/.config",
    "the bug of issue 12 is fixed",
    "fixed in Issue #7",
    "as discussed in #12, the bound holds",
    "(see #3)",
    "measured this stop on the bench",
    "since stop 4 the walk is cheaper",
    "in one session on the machine",
    "a scratch script checked it",
    "with other jobs on the cores",
    "on the shared machine",
    "load average 3.5 at the start",
    "the working tree as it was",
    "commit 1a2b3c4 +changes",
    "the issue's figures are in notes kept elsewhere",
    "Today the solver proves more.",
])
def test_a_line_with_a_word_of_process_is_caught(line):
    assert violations(line), line


@pytest.mark.parametrize("line", [
    "# Heading of a Markdown file",
    "## 2. Results",
    "See [the quick start](#1-quick-start).",
    "color: #333; background: #fff; border: 1px solid #123456",
    'fill="#333"',
    "&#39;quoted&#39;",
    "client = requests.Session()",
    "a pytest session fixture, @pytest.fixture(scope=\"session\")",
    "trained from scratch on 1,200 graphs",
    "https://example.com/home/index.html and src/tmp/ and ../tmp/x",
    "with tempfile.TemporaryDirectory() as d:",
    "the stopwatch stops at 3 s; sessions of a server",
    "the load on the machine; the work tree of a planner",
    "x[0]  # 1 is the start",
    "commit 1a2b3c4 (uncommitted changes)",
])
def test_a_clean_line_passes(line):
    assert violations(line) == [], line


def test_scan_names_file_and_line():
    assert scan("clean\nmeasured today\n", "docs/x.md") == ["docs/x.md:2: today"]


def test_the_scan_reads_the_documentation_and_the_package():
    names = {p.relative_to(ROOT).as_posix() for p in scanned_files()}
    if not names:
        pytest.skip("no scanned files in this checkout")
    assert any(n.startswith("src/") for n in names)
    assert any(n.startswith("benchmarks/") for n in names)
    assert not any("__pycache__" in n or n.endswith((".parquet", ".png", ".safetensors")) for n in names)


# ---- the repository ------------------------------------------------------------------------


def test_no_words_of_process_in_the_repository():
    hits: list[str] = []
    for p in scanned_files():
        try:
            text = p.read_text(encoding="utf-8")
        except UnicodeDecodeError:
            continue  # not text after all
        hits += scan(text, p.relative_to(ROOT).as_posix())
    assert not hits, f"{len(hits)} word(s) of process:\n" + "\n".join(hits)
