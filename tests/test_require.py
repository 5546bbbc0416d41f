"""``MUSTPASS_REQUIRE`` turns the skips of the kinds it names into failures (``_require``),
and the hypothesis ``ci`` profile is the one CI loads."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

TESTS = Path(__file__).resolve().parent

_CASES = '''
import pytest

@pytest.fixture
def shared_data():
    pytest.skip("shared test data not found")

@pytest.fixture
def pg_url():
    pytest.skip("PostgreSQL's initdb is not installed")

def test_uses_shared_data(shared_data):
    pass

@pytest.mark.shared_data
@pytest.mark.skipif(True, reason="shared TSPLIB data absent")
@pytest.mark.parametrize("name", [])
def test_over_no_files(name):
    pass

@pytest.mark.browser
def test_browser():
    pytest.skip("Chromium not found")

def test_store(pg_url):
    pass

def test_plain_skip():
    pytest.skip("not a required kind")

@pytest.mark.xfail(reason="expected")
@pytest.mark.browser
def test_browser_xfail():
    raise AssertionError

def test_passes():
    pass
'''

_MODULE = '''
import pytest
pytest.importorskip("no_such_module_here", reason="browser tests need Playwright")
pytestmark = pytest.mark.browser

def test_never_collected():
    pass
'''


def _run(tmp_path: Path, require: str | None) -> dict[str, str]:
    (tmp_path / "test_cases.py").write_text(_CASES)
    (tmp_path / "test_module_skip.py").write_text(_MODULE)
    (tmp_path / "pytest.ini").write_text("[pytest]\n")
    env = {k: v for k, v in os.environ.items() if k != "MUSTPASS_REQUIRE"}
    env["PYTEST_DISABLE_PLUGIN_AUTOLOAD"] = "1"  # only the two plugins: a quick start
    env["PYTHONPATH"] = os.pathsep.join([str(TESTS), env.get("PYTHONPATH", "")])
    if require is not None:
        env["MUSTPASS_REQUIRE"] = require
    report = tmp_path / "report.jsonl"
    plugin = tmp_path / "outcomes.py"
    plugin.write_text(textwrap.dedent(f'''
        import json
        def pytest_runtest_logreport(report):
            if report.when == "call" or report.outcome != "passed":
                with open({str(report)!r}, "a") as f:
                    f.write(json.dumps([report.nodeid, report.outcome]) + "\\n")
        def pytest_collectreport(report):
            if report.outcome != "passed":
                with open({str(report)!r}, "a") as f:
                    f.write(json.dumps([report.nodeid, "collect " + report.outcome]) + "\\n")
    '''))
    env["PYTHONPATH"] += os.pathsep + str(tmp_path)
    subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "_require", "-p", "outcomes", "-p",
                    "no:cacheprovider", "--continue-on-collection-errors", "."], cwd=tmp_path, env=env, capture_output=True, text=True,
                   timeout=120)
    out: dict[str, str] = {}
    for line in report.read_text().splitlines():
        nodeid, outcome = json.loads(line)
        out[nodeid.split("::")[-1] or nodeid] = out.get(nodeid.split("::")[-1] or nodeid, outcome)
    report.unlink()
    return out


def test_require_turns_the_named_kinds_skips_into_failures(tmp_path):
    free = _run(tmp_path, None)
    assert free["test_uses_shared_data"] == free["test_browser"] == free["test_store"] == "skipped", free
    assert free["test_plain_skip"] == "skipped" and free["test_passes"] == "passed"
    assert free["test_module_skip.py"] == "collect skipped", free
    assert [v for k, v in free.items() if k.startswith("test_over_no_files")] == ["skipped"], free

    strict = _run(tmp_path, "shared_data, browser,postgresql")
    for name in ("test_uses_shared_data", "test_browser", "test_store"):
        assert strict[name] == "failed", (name, strict)
    assert [v for k, v in strict.items() if k.startswith("test_over_no_files")] == ["failed"], strict
    assert strict["test_module_skip.py"] == "collect failed", strict
    assert strict["test_plain_skip"] == "skipped" and strict["test_passes"] == "passed"
    assert strict["test_browser_xfail"] == "skipped", strict  # an expected failure stays one

    some = _run(tmp_path, "postgresql")
    assert some["test_store"] == "failed" and some["test_uses_shared_data"] == some["test_browser"] == "skipped"


def test_the_ci_profile_fixes_the_seed_and_prints_the_blob():
    from hypothesis import settings

    ci = settings.get_profile("ci")
    assert ci.derandomize and ci.print_blob and ci.database is None and ci.deadline is None
    ci_run = (TESTS.parent / ".ci" / "run").read_text()
    assert "HYPOTHESIS_PROFILE=ci" in ci_run
    if os.environ.get("HYPOTHESIS_PROFILE") == "ci":
        assert settings.default.derandomize and settings.default.print_blob


@pytest.mark.shared_data
def test_the_folders_the_reader_tests_run_over_are_not_empty(shared_data):
    """The reader tests parametrised over files found when the module is imported run
    over at least one file each: an empty folder is a failure, not a silent skip."""
    import test_io

    assert test_io.OPT, "no TSPLIB instances listed in tsplib/optimal_values_saved_instances.csv"
    assert test_io.OPT_TOURS, "no TSPLIB instance with an optimal tour"
    assert len(test_io.STTSP_FILES) == 30, test_io.STTSP_FILES
    assert test_io.LKH_TOURS, "no LKH tours in sttsp/TOURS"
