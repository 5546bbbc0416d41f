"""The paper's evaluation end to end on a few instances."""

from __future__ import annotations

import csv
import json

import pytest

pytest.importorskip("torch")

from mustpass.evaluate import evaluate, write_tables  # noqa: E402
from mustpass.learn import train  # noqa: E402
from mustpass.scenarios import scenario  # noqa: E402

from _pipeline import maneuver_dataset  # noqa: E402

pytestmark = pytest.mark.torch


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    root = tmp_path_factory.mktemp("eval")
    data = maneuver_dataset(root, cardinalities=(0, 1, 2, 3), per_pair=2, seed=0)
    train(data, root / "m", max_steps=40, lr=3e-3, progress=False)
    return root


def _rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_evaluate_end_to_end_and_resume(trained):
    G = scenario("maneuver")
    out = trained / "ev"
    path = evaluate(G, trained / "m", out, per_cardinality=2, cardinalities=(3, 5), time_limit=1.0, progress=False)
    rows = _rows(path)
    assert len(rows) == 2 * 2 * 3
    train_ids = {json.loads(line)["id"] for line in (trained / "d" / "instances.jsonl").read_text().splitlines()}
    assert not {r["id"] for r in rows} & train_ids
    by = {}
    for r in rows:
        by.setdefault(r["id"], {})[r["config"]] = r
    for res in by.values():  # probing never changes the optimum
        opt = [float(res[c]["cost"]) for c in ("reference", "probing", "auto") if res[c]["status"] == "optimal"]
        assert len(set(opt)) <= 1
        assert res["auto"]["status"] == "optimal"
    evaluate(G, trained / "m", out, per_cardinality=2, cardinalities=(3, 5), time_limit=1.0, progress=False)
    assert len(_rows(path)) == len(rows)  # resumed: nothing solved twice
    text = write_tables(out, command="test")
    assert "Table 2" in text and "Table 3" in text
    both = [i for i, res in by.items() if res["reference"]["status"] == res["probing"]["status"] == "optimal"]
    assert ("geometric mean" in text) == bool(both)
    for name in ("table2.md", "table2.csv", "table3.md", "table3.csv", "solved_vs_time.png", "summary.md"):
        assert (out / name).is_file()
    assert (out / "solved_vs_time.png").read_bytes()[:4] == b"\x89PNG"


def test_evaluate_resumes_after_a_torn_line(trained):
    G = scenario("maneuver")
    out = trained / "ev-torn"
    path = evaluate(G, trained / "m", out, per_cardinality=1, cardinalities=(3,), time_limit=1.0, progress=False)
    full = path.read_text()
    lines = full.splitlines(keepends=True)
    path.write_text("".join(lines[:-1]) + lines[-1][:7])  # the last row cut mid-write
    evaluate(G, trained / "m", out, per_cardinality=1, cardinalities=(3,), time_limit=1.0, progress=False)
    rows = _rows(path)
    assert len(rows) == len(lines) - 1 and all(r["solver"] for r in rows)
    assert sorted((r["id"], r["config"]) for r in rows) == sorted(
        (r["id"], r["config"]) for r in csv.DictReader(full.splitlines()))


def test_evaluate_over_processes_matches_serial(trained):
    G = scenario("maneuver")
    kw = dict(per_cardinality=1, cardinalities=(3,), time_limit=5.0, progress=False)
    a = _rows(evaluate(G, trained / "m", trained / "ev-serial", workers=1, **kw))
    b = _rows(evaluate(G, trained / "m", trained / "ev-procs", workers=2, **kw))
    key = lambda r: (r["id"], r["config"])  # noqa: E731
    assert sorted(map(key, a)) == sorted(map(key, b))
    costs = {key(r): r["cost"] for r in a if r["status"] == "optimal"}
    assert all(costs[key(r)] == r["cost"] for r in b if r["status"] == "optimal" and key(r) in costs)


def test_evaluate_refuses_to_resume_with_other_settings(trained):
    from mustpass.errors import MustpassError

    G = scenario("maneuver")
    out = trained / "ev-settings"
    kw = dict(per_cardinality=1, cardinalities=(3,), progress=False)
    evaluate(G, trained / "m", out, time_limit=1.0, **kw)
    with pytest.raises(MustpassError, match=r"probe_path 'follow' here, 'dijkstra' asked"):
        evaluate(G, trained / "m", out, time_limit=1.0, probe_path="dijkstra", **kw)
    with pytest.raises(MustpassError, match=r"time_limit 1.0 here, 2.0 asked"):
        evaluate(G, trained / "m", out, time_limit=2.0, **kw)
    with pytest.raises(MustpassError, match=r"backtrack_limit None here, 500 asked"):
        evaluate(G, trained / "m", out, time_limit=1.0, backtrack_limit=500, **kw)
    # another model (same graph, other weights) must not add its rows to this run
    other = trained / "m-other"
    train(trained / "d" / "data.parquet", other, max_steps=3, lr=3e-3, seed=7, progress=False)
    with pytest.raises(MustpassError, match=r"model_sha256"):
        evaluate(G, other, out, time_limit=1.0, **kw)


def test_evaluate_under_a_backtrack_limit_is_reproducible(trained, tmp_path):
    """``backtrack_limit``: both paper configurations stop after that many backtracks
    (just past: the open nodes fail as the search unwinds), recorded in the run's
    settings; two runs give the same statuses and backtracks, whatever the load."""
    G = scenario("maneuver")
    kw = dict(per_cardinality=2, cardinalities=(9,), time_limit=60.0, backtrack_limit=300, progress=False)
    runs = [_rows(evaluate(G, trained / "m", tmp_path / f"ev{i}", **kw)) for i in range(2)]
    key = lambda r: (r["id"], r["config"])  # noqa: E731
    a, b = ({key(r): (r["status"], r["backtracks"]) for r in rows} for rows in runs)
    assert a == b
    paper = [v for (_, c), v in a.items() if c != "auto"]
    assert paper and all(int(bt) < 300 + 200 for _, bt in paper)
    assert any(status == "feasible" for status, _ in paper)  # the limit binds on |M| = 9
    assert json.loads((tmp_path / "ev0" / "instances.json").read_text())["backtrack_limit"] == 300


def test_evaluate_with_the_shipped_general_model(tmp_path):
    """``model="general"``: the package's model, recorded by name and digest; no training ids to leave out."""
    G = scenario("exploration")
    path = evaluate(G, "general", tmp_path / "ev", per_cardinality=1, cardinalities=(3,), time_limit=2.0,
                    progress=False)
    rows = _rows(path)
    assert sorted(r["config"] for r in rows) == ["auto", "probing", "reference"]
    assert len({r["cost"] for r in rows if r["status"] == "optimal"}) == 1
    meta = json.loads((tmp_path / "ev" / "instances.json").read_text())
    assert meta["model"] == "general" and len(meta["model_sha256"]) == 64


def test_evaluation_instances_top_up_what_the_training_set_covers(monkeypatch):
    """A training set that holds most of the first draw: the evaluation still gets its
    instances per cardinality, none of them training instances, the first draw's
    remaining ones first."""
    import mustpass.evaluate as ev

    G = scenario("maneuver")
    first = ev.evaluation_instances(G, "general", 30, cardinalities=(3, 5))
    taken = {r.id for r in first[::3]} | {r.id for r in first[1::3]}  # two thirds "trained on"
    monkeypatch.setattr(ev, "_training_ids", lambda model_dir: taken)
    todo = ev.evaluation_instances(G, "general", 30, cardinalities=(3, 5))
    assert [sum(r.cardinality == c for r in todo) for c in (3, 5)] == [30, 30]
    assert not taken & {r.id for r in todo} and len({r.id for r in todo}) == 60
    kept = [r.id for r in first if r.id not in taken]
    assert [r.id for r in todo if r.id in set(kept)] == kept  # in their order, before the top-up
