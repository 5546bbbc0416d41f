"""``benchmarks/_common.py``: the stamp line that heads every result file."""

from __future__ import annotations

import importlib.util
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _common():
    spec = importlib.util.spec_from_file_location("_bench_common", ROOT / "benchmarks" / "_common.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


@pytest.fixture()
def repo(tmp_path):
    if shutil.which("git") is None:
        pytest.skip("git is not installed")
    def git(*args):
        subprocess.run(["git", *args], cwd=tmp_path, check=True, capture_output=True)
    git("init", "-q")
    (tmp_path / "src").mkdir()
    (tmp_path / "src" / "code.py").write_text("x = 1\n")
    (tmp_path / "studies" / "q" / "results").mkdir(parents=True)
    (tmp_path / "studies" / "q" / "results" / "table.md").write_text("| a |\n")
    git("add", ".")
    git("-c", "user.name=t", "-c", "user.email=t@t", "commit", "-q", "-m", "init")
    return tmp_path


def test_a_clean_checkout_is_named_by_its_hash(repo, capsys):
    head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=repo, capture_output=True,
                          text=True).stdout.strip()
    c = _common()
    assert c.commit(repo) == head
    (repo / "studies" / "q" / "results" / "table.md").write_text("| b |\n")  # a result written by a run
    assert c.commit(repo) == head
    assert "WARNING" not in capsys.readouterr().err


def test_changed_code_is_marked_and_warned_about(repo, capsys):
    (repo / "src" / "code.py").write_text("x = 2\n")
    assert _common().commit(repo).endswith(" (uncommitted changes)")
    assert "WARNING" in capsys.readouterr().err


def test_the_stamp_names_command_date_cpu_and_python():
    c = _common()
    line = c.stamp("python benchmarks/exact.py --quick")
    assert line.startswith("commit ")
    assert "`python benchmarks/exact.py --quick`" in line and " UTC; " in line
    assert f"{__import__('os').cpu_count()} cores" in line and "Python " in line
    assert "\n" not in line
    assert c.command([str(ROOT / "benchmarks" / "exact.py"), "--seeds", "2"]) == "python benchmarks/exact.py --seeds 2"
    assert c.csv_stamp(line).startswith("# commit ")


def test_read_csv_skips_the_stamp_line(tmp_path):
    c = _common()
    p = tmp_path / "r.csv"
    p.write_text(c.csv_stamp("commit abc; `python x.py`") + "a,b\n1,2\n")
    assert list(c.read_csv(p)) == [{"a": "1", "b": "2"}]


def test_fuzz_findings_name_files_not_folders(tmp_path):
    spec = importlib.util.spec_from_file_location("_fuzz_volume", ROOT / "benchmarks" / "fuzz_volume.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    import sysconfig

    site = sysconfig.get_paths()["purelib"]
    text = (f'  File "{ROOT}/src/mustpass/io/_limits.py", line 77\n'
            f'  File "{site}/hypothesis/core.py", line 2416\n'
            f"    workdir=PosixPath('{tmp_path}'),\n")
    out = module.short_paths(text, tmp_path)
    assert '"<repo>/src/mustpass/io/_limits.py"' in out
    assert '"<site-packages>/hypothesis/core.py"' in out
    assert "PosixPath('<workdir>')" in out
    assert str(ROOT) not in out and str(tmp_path) not in out
