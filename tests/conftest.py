"""Shared pytest fixtures.

``shared_data``: the directory of public test data (TSPLIB, STTSP, road networks,
contest cases). It is ``$MUSTPASS_SHARED/data`` when the environment variable is
set, else ``<repo>/../shared/data``; tests that use it are skipped, with the reason,
when it is absent. Mark such tests ``@pytest.mark.shared_data``.

``MUSTPASS_REQUIRE`` (a comma list of ``shared_data``, ``browser``, ``postgresql``)
turns the skips of tests of those kinds into failures (see ``_require``); CI names
all three.

Hypothesis: ``HYPOTHESIS_PROFILE=ci`` (set by CI) loads the ``ci`` profile, a fixed
seed per test (``derandomize``), no example database, no per-example deadline (a
wall-clock limit), and ``print_blob`` so that a failure prints the line that
reproduces it.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest
from hypothesis import settings

from _require import pytest_make_collect_report, pytest_runtest_makereport  # noqa: F401  (hooks)

REPO_ROOT = Path(__file__).resolve().parents[1]

try:  # run from a checkout without `pip install -e .`
    import mustpass  # noqa: F401
except ImportError:  # pragma: no cover
    sys.path.insert(0, str(REPO_ROOT / "src"))


settings.register_profile("ci", derandomize=True, database=None, deadline=None, print_blob=True)
if os.environ.get("HYPOTHESIS_PROFILE"):
    settings.load_profile(os.environ["HYPOTHESIS_PROFILE"])


def shared_data_dir() -> Path:
    """Where the shared data should be (it may not exist)."""
    root = Path(os.environ.get("MUSTPASS_SHARED") or REPO_ROOT.parent / "shared")
    if (root / "data").is_dir():
        return root / "data"
    if (root / "tsplib").is_dir():  # MUSTPASS_SHARED pointing at the data folder itself
        return root
    return root / "data"


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """The shared data directory; skips the test when it is absent."""
    d = shared_data_dir()
    if not d.is_dir():
        pytest.skip(
            f"shared test data not found at {d} (set MUSTPASS_SHARED to the folder holding data/)"
        )
    return d
