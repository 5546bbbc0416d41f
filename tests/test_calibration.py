"""auto's calibration: the shipped file and its provenance, the override, the models,
the choice under a short limit, and the refit (no test here reads a clock)."""

from __future__ import annotations

import functools
import importlib.util
import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

import mustpass
from mustpass.random_graphs import random_geometric, random_instance
from mustpass.solvers import calibration as calib
from mustpass.solvers import registry
from mustpass.solvers.portfolio import choose_solver

BUILTIN = ("dp", "ilp", "bnb", "cpsat")
ANYTIME = ("ilp", "bnb", "cpsat")


def _fake(tmp_path: Path, *, seconds: dict[str, float], gaps: dict[str, list[float]]) -> Path:
    """A calibration file: constant proof times and one k bucket of gaps at 0.05 / 0.3 / 1 s."""
    data = {
        "format": 1,
        "provenance": {"command": "written by a test", "platform": "test", "cpu_count": 1,
                       "date": "2000-01-01", "mustpass_version": "0"},
        "time": {n: {"a": t, "c": 0.0, "b": 1.0, "p": 0.0} for n, t in seconds.items()},
        "gap": {"limits": [0.05, 0.3, 1.0], "k_edges": [], "counts": [1], "gaps": {n: [g] for n, g in gaps.items()}},
    }
    p = tmp_path / "fake-calibration.json"
    p.write_text(json.dumps(data))
    return p


@pytest.fixture(scope="module")
def inst30():
    """30 mandatory nodes: beyond dp's reach, so the choice is among the anytime solvers."""
    G = random_geometric(80, seed=3)
    return G, random_instance(G, 30, seed=3)


# ---- the shipped file ------------------------------------------------------------------


def test_shipped_calibration_loads_and_says_where_it_came_from():
    cal = calib.load_calibration(calib.DEFAULT_PATH)
    prov = cal.provenance
    for key in ("platform", "cpu_count", "date", "command", "mustpass_version"):
        assert prov.get(key), key
    assert "benchmarks/calibrate.py" in prov["command"]
    assert set(BUILTIN) <= set(cal.time)
    assert set(ANYTIME) <= set(cal.gap.gaps)
    assert cal.time["dp"].b == 2 and cal.time["dp"].p == 2  # Held–Karp's 2^k k^2
    for name in ANYTIME:
        for row in cal.gap.gaps[name]:
            assert all(g is None or 0.0 <= g <= 1.0 for g in row)


def test_shipped_calibration_is_package_data():
    text = (Path(__file__).resolve().parents[1] / "pyproject.toml").read_text()
    assert '"solvers/calibration.json"' in text
    assert calib.DEFAULT_PATH.parent == Path(calib.__file__).parent


def test_estimates_grow_with_k():
    cal = calib.load_calibration(calib.DEFAULT_PATH)
    for name in BUILTIN:
        top = 23 if name == "dp" else 200
        est = [calib.estimate_time(name, k, calibration=cal) for k in range(1, top + 1)]
        assert all(a <= b for a, b in zip(est, est[1:])), name
        assert est[-1] > est[0] > 0, name


def test_dp_is_out_of_reach_beyond_its_memory_guard():
    from mustpass.solvers.dp import DEFAULT_MEMORY_LIMIT, dp_memory_bytes

    cal = calib.load_calibration(calib.DEFAULT_PATH)
    for k in range(1, 40):
        assert calib.dp_memory_bytes(k) == dp_memory_bytes(k)
        fits = calib.dp_memory_bytes(k) <= DEFAULT_MEMORY_LIMIT
        assert math.isfinite(calib.estimate_time("dp", k, calibration=cal)) == fits, k
    assert not math.isfinite(calib.estimate_time("dp", 24, calibration=cal))


def test_importing_calibration_loads_no_solver_library():
    code = (
        "import sys, mustpass; heavy = ('numba', 'highspy', 'ortools');"
        "before = {m for m in heavy if m in sys.modules};"
        "import mustpass.solvers.calibration as c; c.load_calibration();"
        "print(sorted({m for m in heavy if m in sys.modules} - before))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_estimate_takes_an_instance_or_k(inst30):
    G, (s, d, M) = inst30
    inst = mustpass.make_instance(G, s, d, M)
    assert calib.estimate_time("ilp", inst) == calib.estimate_time("ilp", 30)


def test_unknown_solver_name_is_refused():
    with pytest.raises(mustpass.SolverError, match="no time model for solver 'paper'"):
        calib.estimate_time("paper", 5)


# ---- MUSTPASS_CALIBRATION --------------------------------------------------------------


def test_environment_variable_overrides(tmp_path, monkeypatch):
    p = _fake(tmp_path, seconds={n: 7.0 for n in BUILTIN}, gaps={n: [0.5, 0.2, 0.1] for n in ANYTIME})
    monkeypatch.setenv(calib.CALIBRATION_ENV, str(p))
    cal = calib.load_calibration()
    assert cal.path == p.resolve() and cal.provenance["command"] == "written by a test"
    assert calib.estimate_time("bnb", 12) == 7.0
    monkeypatch.delenv(calib.CALIBRATION_ENV)
    assert calib.load_calibration().path == calib.DEFAULT_PATH.resolve()


def test_environment_variable_to_a_missing_or_bad_file(tmp_path, monkeypatch):
    monkeypatch.setenv(calib.CALIBRATION_ENV, str(tmp_path / "nope.json"))
    with pytest.raises(mustpass.SolverError, match=r"nope\.json .*MUSTPASS_CALIBRATION.* not found"):
        calib.load_calibration()
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"format": 1, "time": {}}))
    with pytest.raises(mustpass.SolverError, match="missing key 'gap'"):
        calib.load_calibration(bad)
    bad.write_text("{not json")
    with pytest.raises(mustpass.SolverError, match="not valid JSON"):
        calib.load_calibration(bad)


def test_a_rewritten_file_is_read_again(tmp_path):
    p = _fake(tmp_path, seconds={"bnb": 1.0}, gaps={})
    assert calib.estimate_time("bnb", 5, calibration=calib.load_calibration(p)) == 1.0
    data = json.loads(p.read_text())
    data["time"]["bnb"]["a"] = 2.0
    p.write_text(json.dumps(data) + "\n")  # another size, so another cache key even within one mtime tick
    assert calib.estimate_time("bnb", 5, calibration=calib.load_calibration(p)) == 2.0


def test_save_and_load_round_trip(tmp_path):
    cal = calib.load_calibration(calib.DEFAULT_PATH)
    again = calib.load_calibration(cal.save(tmp_path / "copy.json"))
    assert again.time == cal.time and again.gap == cal.gap and again.provenance == cal.provenance
    assert again.time_directed == cal.time_directed


def test_directed_models_round_trip_and_a_file_without_them_loads(tmp_path):
    cal = calib.load_calibration(_fake(tmp_path, seconds={"bnb": 1.0, "ilp": 2.0}, gaps={}))
    assert cal.time_directed == {}
    with_directed = calib.Calibration(cal.time, cal.gap, cal.provenance,
                                      time_directed={"bnb": calib.TimeModel(a=9.0, c=0.0)})
    again = calib.load_calibration(with_directed.save(tmp_path / "directed.json"))
    assert again.time == cal.time and again.time_directed == {"bnb": calib.TimeModel(a=9.0, c=0.0)}


def test_directed_instances_take_the_directed_model_where_there_is_one(tmp_path):
    base = calib.load_calibration(_fake(tmp_path, seconds={"dp": 50.0, "bnb": 0.01, "ilp": 0.1, "cpsat": 9.0},
                                        gaps={}))
    cal = calib.Calibration(base.time, base.gap, time_directed={"bnb": calib.TimeModel(a=5.0, c=0.0)})
    Gd = random_geometric(60, seed=4, directed=True, one_way=0.3)
    Gu = random_geometric(60, seed=4)
    directed = mustpass.make_instance(Gd, *random_instance(Gd, 20, seed=1))
    undirected = mustpass.make_instance(Gu, *random_instance(Gu, 20, seed=1))
    assert calib.estimate_time("bnb", directed, calibration=cal) == 5.0
    assert calib.estimate_time("bnb", undirected, calibration=cal) == 0.01
    assert calib.estimate_time("bnb", 20, calibration=cal) == 0.01  # a number counts as undirected
    assert calib.estimate_time("ilp", directed, calibration=cal) == 0.1  # no directed model: its one model
    assert choose_solver(directed, calibration=cal)[0].name == "ilp"
    assert choose_solver(undirected, calibration=cal)[0].name == "bnb"


def test_shipped_calibration_times_bnb_and_ilp_on_directed_graphs():
    cal = calib.load_calibration(calib.DEFAULT_PATH)
    assert set(cal.time_directed) == {"bnb", "ilp"}
    assert "directed=True" in cal.provenance["instances"]


# ---- the gap model ---------------------------------------------------------------------


def test_gap_table_buckets_and_interpolation():
    table = calib.GapTable((0.05, 0.3, 1.0), (35.0, 71.0), {"bnb": ((0.4, 0.2, 0.1), (0.6, 0.3, None), (0.9, 0.5, 0.2))})
    assert [table.bucket(k) for k in (1, 35, 36, 71, 72, 500)] == [0, 0, 1, 1, 2, 2]
    assert table.lookup("bnb", 10, 0.05) == 0.4
    assert table.lookup("bnb", 10, 0.001) == 0.4  # held below the first limit
    assert table.lookup("bnb", 10, 60.0) == 0.1  # and above the last
    mid = math.sqrt(0.05 * 0.3)  # halfway in log t
    assert table.lookup("bnb", 500, mid) == pytest.approx(0.7)
    assert table.lookup("bnb", 50, 1.0) == 1.0  # not measured
    # beyond the last limit: down to 0 at the proof time, linearly in log t
    assert table.lookup("bnb", 10, 10.0, proof_seconds=100.0) == pytest.approx(0.05)
    assert table.lookup("bnb", 10, 200.0, proof_seconds=100.0) == 0.0
    assert table.lookup("ilp", 50, 1.0) == 1.0  # no table for the solver


def test_expected_gap_is_zero_when_the_proof_fits(tmp_path):
    cal = calib.load_calibration(_fake(tmp_path, seconds={"ilp": 0.2, "dp": 0.2}, gaps={"ilp": [0.9, 0.8, 0.7]}))
    assert calib.expected_gap("ilp", 30, 0.05, calibration=cal) == 0.9
    assert calib.expected_gap("ilp", 30, 0.3, calibration=cal) == 0.0
    assert calib.expected_gap("ilp", 30, None, calibration=cal) == 0.0
    assert calib.expected_gap("dp", 10, 0.05, calibration=cal) == 1.0  # no gap model


# ---- what auto picks -------------------------------------------------------------------


def test_auto_picks_the_smallest_expected_gap_under_a_tiny_limit(tmp_path, monkeypatch, inst30):
    # the example, rome99_15percent at 0.05 s: ilp stops at 88 %, bnb at 5.8 %
    G, (s, d, M) = inst30
    inst = mustpass.make_instance(G, s, d, M)
    p = _fake(tmp_path, seconds={"dp": 1.0, "ilp": 5.0, "bnb": 50.0, "cpsat": 90.0},
              gaps={"ilp": [0.88, 0.5, 0.1], "bnb": [0.058, 0.05, 0.04], "cpsat": [1.0, 1.0, 0.9]})
    monkeypatch.setenv(calib.CALIBRATION_ENV, str(p))
    spec, why = choose_solver(inst, 0.05)
    assert spec.name == "bnb"
    assert "exceeds the 0.05 s limit" in why and "bnb has the smallest expected gap" in why
    assert "ilp 88 %" in why and "bnb 5.8 %" in why
    assert choose_solver(inst, 1.0)[0].name == "bnb"  # at 1 s: bnb's 4 % against ilp's 10 %
    spec, why = choose_solver(inst, None)  # no limit: the fastest prover, dp being out of reach (k = 30)
    assert spec.name == "ilp" and "fastest prover" in why
    assert choose_solver(inst, 10.0)[0].name == "ilp"  # the proof fits
    sol = mustpass.solve(G, s, d, M, time_limit=0.05)
    assert sol.solver == "auto:bnb" and "expected gap" in sol.solver_reason


def test_auto_follows_the_gaps_when_they_change(tmp_path, inst30):
    G, (s, d, M) = inst30
    inst = mustpass.make_instance(G, s, d, M)
    cal = calib.load_calibration(_fake(
        tmp_path, seconds={"dp": 1.0, "ilp": 5.0, "bnb": 50.0, "cpsat": 90.0},
        gaps={"ilp": [0.02, 0.01, 0.0], "bnb": [0.3, 0.2, 0.1], "cpsat": [0.01, 0.01, 0.01]}))
    assert choose_solver(inst, 0.05, calibration=cal)[0].name == "cpsat"
    assert choose_solver(inst, 1.0, calibration=cal)[0].name == "ilp"
    spec, why = choose_solver(inst, 1.0, calibration=cal)
    assert "also the fastest prover" in why


def test_a_callers_solver_brings_its_own_estimate(tmp_path, monkeypatch, inst30):
    G, (s, d, M) = inst30
    inst = mustpass.make_instance(G, s, d, M)
    cal = calib.load_calibration(_fake(tmp_path, seconds={n: 1.0 for n in BUILTIN},
                                       gaps={n: [0.5, 0.5, 0.5] for n in ANYTIME}))
    mustpass.get_solver("bnb")  # loaded before it is replaced below, so that it comes back
    mine = mustpass.SolverSpec(name="mine", run=_never, exact=True, anytime=True, estimate=lambda i: 1e-6)
    monkeypatch.setitem(registry._REGISTRY, "mine", mine)
    spec, why = choose_solver(inst, None, calibration=cal)
    assert spec is mine and "mine 1e-06 s" in why
    assert choose_solver(inst, 1e-4, calibration=cal)[0] is mine  # its proof fits the limit
    # below its own estimate it has no gap model (counts as 1): a built-in's measured 50 % wins
    spec, why = choose_solver(inst, 1e-7, calibration=cal)
    assert spec is not mine and spec.anytime and "mine 100 %" in why
    # registered under a built-in name, a caller's solver still uses its own estimate
    slow = mustpass.SolverSpec(name="bnb", run=_never, exact=True, anytime=True, estimate=lambda i: 1e-7)
    monkeypatch.setitem(registry._REGISTRY, "bnb", slow)
    assert choose_solver(inst, None, calibration=cal)[0] is slow


def _never(inst, *, deadline=None):
    raise AssertionError("choose_solver must not run solvers")


# ---- refitting -------------------------------------------------------------------------


def test_fit_recovers_known_coefficients():
    ks = [5, 10, 15, 20, 25, 30, 35, 40]
    m = calib.fit_time_model(ks, [2e-3 + 1e-5 * 1.3**k for k in ks])
    assert (m.a, m.c, m.b) == (pytest.approx(2e-3, rel=1e-3), pytest.approx(1e-5, rel=1e-2), pytest.approx(1.3, rel=1e-3))
    assert m.rms_log_error < 1e-3 and m.fitted == ("a", "c", "b") and m.k_range == (5, 40)
    ks = [4, 6, 8, 10, 12, 14, 16, 18, 20]
    m = calib.fit_time_model(ks, [5e-5 + 7e-10 * 2**k * k * k for k in ks], b=2.0, p=2.0)
    assert (m.a, m.c) == (pytest.approx(5e-5, rel=1e-6), pytest.approx(7e-10, rel=1e-6))
    # a pure exponential: the overhead is fitted as 0
    m = calib.fit_time_model(ks, [3e-3 * 1.25**k for k in ks])
    assert m.a == pytest.approx(0.0, abs=1e-6) and m.b == pytest.approx(1.25, rel=1e-3)
    # ilp's form: an overhead and a power of k
    ks = [5, 10, 20, 40, 80, 120]
    m = calib.fit_time_model(ks, [2e-3 + 3e-6 * k**2.5 for k in ks], b=1.0, p=None)
    assert (m.a, m.c, m.p) == (pytest.approx(2e-3, rel=1e-3), pytest.approx(3e-6, rel=1e-2), pytest.approx(2.5, rel=1e-3))
    assert m.fitted == ("a", "c", "p")


def test_fit_tolerates_noise():
    ks = list(range(5, 45, 5))
    noise = [1.3, 0.8, 1.2, 0.75, 1.25, 0.8, 1.2, 0.85]  # a deterministic +-25 %
    m = calib.fit_time_model(ks, [(1e-3 + 1e-5 * 1.3**k) * f for k, f in zip(ks, noise)])
    assert m.b == pytest.approx(1.3, rel=0.03)
    assert m.seconds(40) == pytest.approx(1e-3 + 1e-5 * 1.3**40, rel=0.3)


def test_fit_refuses_unusable_points():
    with pytest.raises(ValueError):
        calib.fit_time_model([5], [0.1])
    with pytest.raises(ValueError):
        calib.fit_time_model([5, 10], [0.1, 0.0])
    with pytest.raises(ValueError, match="only one"):
        calib.fit_time_model([5, 10, 15], [0.1, 0.2, 0.4], b=None, p=None)


@functools.cache
def _calibrate_script():
    """``benchmarks/calibrate.py`` as a module (its functions, not its run)."""
    path = Path(__file__).resolve().parents[1] / "benchmarks" / "calibrate.py"
    spec = importlib.util.spec_from_file_location("_calibrate_script", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


def test_calibrate_script_fits_medians_and_drops_capped_sizes():
    script = _calibrate_script()
    a, c, b, cap = 1e-3, 2e-5, 1.35, 5.0
    rows = []
    for k in (5, 10, 15, 20, 25, 30):
        true = a + c * b**k
        for seed, f in enumerate((0.5, 1.0, 4.0)):  # the median is the true time
            rows.append({"solver": "cpsat", "k": k, "seed": seed, "seconds": true * f, "proved": True})
    rows += [{"solver": "cpsat", "k": 60, "seed": i, "seconds": cap, "proved": False} for i in range(3)]
    m = script.fit_times(rows, ["cpsat"], cap)["cpsat"]
    assert m.k_range == (5, 30) and m.points == 6  # k = 60 never proved: left out
    assert m.b == pytest.approx(b, rel=1e-3) and m.c == pytest.approx(c, rel=2e-2)


def test_calibrate_script_gap_table():
    script = _calibrate_script()
    rows = [{"instance": f"i{k}", "k": k, "limit": lim, "solver": "bnb", "gap": g}
            for k, g in ((25, 0.1), (50, None), (400, 0.3)) for lim in script.LIMITS]
    table = script.gap_table(rows, (25, 50, 400), ["bnb"])
    assert table.k_edges == (35.0, 141.0)
    assert table.gaps["bnb"] == ((0.1,) * 3, (1.0,) * 3, (0.3,) * 3)  # no walk counts as 1
    assert table.counts == (1, 1, 1)
