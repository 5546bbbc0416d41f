"""`mustpass --version`: the package version, the one CHANGELOG.md and pyproject.toml name."""

from __future__ import annotations

import re
import subprocess
import sys
import tomllib
from pathlib import Path

from mustpass.cli import main

ROOT = Path(__file__).resolve().parents[1]
#: A released version's heading in Keep a Changelog: ``## [0.1.0] - 2026-12-15``.
RELEASE = re.compile(r"^## \[(\d+\.\d+\.\d+[^\]]*)\] - (\d{4}-\d{2}-\d{2})\s*$", re.M)


def version_line(capsys) -> str:
    assert main(["--version"]) == 0
    out, err = capsys.readouterr()
    assert err == ""
    return out.strip()


def test_version_prints_the_package_version(capsys):
    import mustpass

    line = version_line(capsys)
    assert re.fullmatch(r"mustpass \d+\.\d+\.\d+\S*", line), line
    assert line == f"mustpass {mustpass.__version__}"


def test_version_is_the_pyproject_one(capsys):
    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    assert version_line(capsys) == f"mustpass {project['version']}"


def test_changelog_first_release_is_the_version(capsys):
    text = (ROOT / "CHANGELOG.md").read_text(encoding="utf-8")
    first = RELEASE.search(text)
    assert first is not None, "CHANGELOG.md names no released version (## [X.Y.Z] - YYYY-MM-DD)"
    assert 0 <= text.find("## [Unreleased]") < first.start()
    assert version_line(capsys) == f"mustpass {first.group(1)}"


def test_python_dash_m_mustpass_version():
    out = subprocess.run([sys.executable, "-m", "mustpass", "--version"], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    assert re.fullmatch(r"mustpass \d+\.\d+\.\d+\S*", out.stdout.strip())
