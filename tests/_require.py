"""``MUSTPASS_REQUIRE``: skips that must not happen.

A comma list of kinds, ``shared_data``, ``browser`` and ``postgresql`` (CI sets all
three): a test of a kind it names that is skipped (the shared data absent, Chromium or
Playwright missing, no PostgreSQL) fails instead, with the skip's reason. A test is of
a kind when it carries the marker of that name or uses the fixture that provides it
(``shared_data``; ``pg_url``); a test module skipped whole at collection is of the
kinds whose markers it applies. Unset, skips stay skips (and ``-rs`` lists them).

Loaded by ``tests/conftest.py``; ``python -m pytest -p _require`` loads it alone.
"""

from __future__ import annotations

import os
import re
from pathlib import Path
from typing import Any

import pytest

__all__ = ["KINDS", "kinds_of", "module_kinds", "required", "pytest_make_collect_report",
           "pytest_runtest_makereport"]

#: The kinds ``MUSTPASS_REQUIRE`` may name.
KINDS = ("shared_data", "browser", "postgresql")
#: Fixtures that make a test of a kind.
FIXTURES = {"shared_data": "shared_data", "pg_url": "postgresql"}
_MARK = re.compile(r"pytest\.mark\.(" + "|".join(KINDS) + r")\b")


def required() -> set[str]:
    """The kinds ``MUSTPASS_REQUIRE`` names."""
    return {w.strip().lower() for w in os.environ.get("MUSTPASS_REQUIRE", "").split(",") if w.strip()}


def kinds_of(item: pytest.Item) -> set[str]:
    """The kinds of a test: its markers and the fixtures it uses."""
    out = {m.name for m in item.iter_markers() if m.name in KINDS}
    out |= {FIXTURES[f] for f in getattr(item, "fixturenames", ()) if f in FIXTURES}
    return out


def module_kinds(path: Path) -> set[str]:
    """The kinds whose markers a test module's source applies."""
    try:
        return set(_MARK.findall(Path(path).read_text(encoding="utf-8")))
    except OSError:
        return set()


def _reason(longrepr: Any) -> str:
    if isinstance(longrepr, tuple) and len(longrepr) == 3:  # (file, line, "Skipped: why")
        return str(longrepr[2])
    return str(longrepr)


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo) -> Any:
    outcome = yield
    rep = outcome.get_result()
    if not rep.skipped or hasattr(rep, "wasxfail"):
        return
    hit = kinds_of(item) & required()
    if hit:
        rep.outcome = "failed"
        rep.longrepr = (f"MUSTPASS_REQUIRE names {', '.join(sorted(hit))}, but the test was skipped: "
                        f"{_reason(rep.longrepr)}")


@pytest.hookimpl(hookwrapper=True)
def pytest_make_collect_report(collector: pytest.Collector) -> Any:
    outcome = yield
    rep = outcome.get_result()
    if not rep.skipped or not isinstance(collector, pytest.Module):
        return
    hit = module_kinds(collector.path) & required()
    if hit:
        rep.outcome = "failed"
        rep.longrepr = (f"MUSTPASS_REQUIRE names {', '.join(sorted(hit))}, but {collector.path.name} was "
                        f"skipped: {_reason(rep.longrepr)}")
