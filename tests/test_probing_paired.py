"""``studies/general-probe/probing_paired.py``: the paired comparison of proofs (its functions, not its run)."""

from __future__ import annotations

import csv
import functools
import importlib.util
import math
import sys
from pathlib import Path

import pytest


@functools.cache
def _script():
    path = Path(__file__).resolve().parents[1] / "studies" / "general-probe" / "probing_paired.py"
    spec = importlib.util.spec_from_file_location("_probing_paired_script", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def test_paired_counts_only_discordant_instances_and_gives_the_exact_sign_test():
    ids = {f"i{j}" for j in range(100)}
    both = {f"i{j}" for j in range(50)}
    a = both | {"i50", "i51", "i52", "i53"}
    b = both | {"i60", "i61"}
    r = _script().paired(a, b, ids)
    assert (r["n"], r["a"], r["b"], r["only_a"], r["only_b"]) == (100, 54, 52, 4, 2)
    # two-sided exact binomial test of 2 against 4: 2 * (1 + 6 + 15) / 2**6
    assert r["p"] == pytest.approx(2 * 22 / 64)
    assert r["diff"] == pytest.approx(-0.02)
    se = math.sqrt(6 - 2**2 / 100) / 100
    assert (r["low"], r["high"]) == pytest.approx((-0.02 - 1.96 * se, -0.02 + 1.96 * se))


def test_paired_ignores_proofs_outside_the_shared_instances_and_handles_no_discordance():
    r = _script().paired({"x", "y"}, {"x", "z"}, {"x"})
    assert (r["a"], r["b"], r["only_a"], r["only_b"], r["p"], r["diff"]) == (1, 1, 0, 0, 1.0, 0.0)
    assert r["low"] == r["high"] == 0.0


def _write(path: Path, rows: list[tuple[str, str, str, str]]) -> Path:
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["scenario", "id", "config", "status"])
        w.writerows(rows)
    return path


def test_later_files_replace_rows_and_only_shared_instances_are_compared(tmp_path):
    s = _script()
    first = _write(tmp_path / "a.csv", [("m", "1", "A", "optimal"), ("m", "1", "B", "feasible"),
                                         ("m", "2", "A", "optimal"), ("m", "2", "B", "optimal"),
                                         ("e", "9", "A", "feasible"), ("e", "9", "B", "optimal")])
    rerun = _write(tmp_path / "b.csv", [("m", "1", "B", "optimal"),  # replaces the first file's row
                                         ("m", "3", "B", "optimal")])  # never run under A: left out
    out = dict(s.compare(s.read_rows([first, rerun]), "A", "B"))
    assert (out["m"]["n"], out["m"]["only_a"], out["m"]["only_b"]) == (2, 0, 0)
    assert (out["e"]["n"], out["e"]["only_a"], out["e"]["only_b"]) == (1, 0, 1)
    assert (out["both"]["n"], out["both"]["a"], out["both"]["b"], out["both"]["only_b"]) == (3, 2, 3, 1)
    only_first = dict(s.compare(s.read_rows([first]), "A", "B"))
    assert only_first["m"]["only_a"] == 1
