"""The shape of the command line package: one home, imported only by the entry points."""

from __future__ import annotations

import ast
import importlib
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

import mustpass

SRC = Path(mustpass.__file__).resolve().parent
ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "figure3.json"
#: What may import mustpass.cli: the package itself, ``python -m mustpass`` and the deprecated module.
ENTRY_POINTS = {"__main__.py", "data/cli.py"}


def imported_modules(path: Path) -> set[str]:
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
            names.update(f"{node.module}.{a.name}" for a in node.names)
    return names


def test_no_library_module_imports_the_cli():
    offenders = []
    for path in SRC.rglob("*.py"):
        rel = path.relative_to(SRC).as_posix()
        if rel.startswith("cli/") or rel in ENTRY_POINTS:
            continue
        if any(m == "mustpass.cli" or m.startswith("mustpass.cli.") for m in imported_modules(path)):
            offenders.append(rel)
    assert offenders == []


def test_the_entry_point_is_mustpass_cli_main():
    scripts = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]["scripts"]
    assert scripts == {"mustpass": "mustpass.cli:main"}
    module, _, func = scripts["mustpass"].partition(":")
    assert callable(getattr(importlib.import_module(module), func))


def test_the_data_cli_module_warns_and_re_exports():
    sys.modules.pop("mustpass.data.cli", None)
    with pytest.warns(DeprecationWarning, match="mustpass.cli.data"):
        old = importlib.import_module("mustpass.data.cli")
    from mustpass.cli import data

    assert old.add_subcommands is data.register
    assert (old.cmd_generate, old.cmd_label, old.cmd_dataset) == (data.cmd_generate, data.cmd_label, data.cmd_dataset)


def test_solve_imports_no_torch():
    code = ("import sys; from mustpass.cli import main; "
            f"code = main(['solve', {str(EXAMPLE)!r}, '--start', '3', '--end', '1', '--mandatory', '0,6', '--json']); "
            "print(code, 'torch' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=120).stdout
    assert out.strip().splitlines()[-1] == "0 False"


def test_python_dash_m_mustpass_solves():
    r = subprocess.run([sys.executable, "-m", "mustpass", "solve", str(EXAMPLE), "--start", "3", "--end", "1",
                        "--mandatory", "0,6"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert "status: optimal" in r.stdout and "cost: 17" in r.stdout
    r = subprocess.run([sys.executable, "-m", "mustpass", "solve", str(EXAMPLE), "--start", "nope"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and r.stderr.strip() == "mustpass: error: start node 'nope' is not in the graph"
