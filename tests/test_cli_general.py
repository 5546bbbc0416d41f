"""`mustpass dataset --general` and `mustpass train --general` through main([...])."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from mustpass.cli import main
from mustpass.families import CARD_FILE, TRAIN_FAMILIES


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def usage_error(capsys, *argv) -> str:
    """The one stderr line of a command that exits 2 for bad usage."""
    code, _, err = run(capsys, *argv)
    assert code == 2 and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1, err
    return err


def test_dataset_general_writes_the_card_it_prints(tmp_path, capsys):
    out = tmp_path / "general"
    code, text, err = run(capsys, "dataset", "--general", "--out", out, "--count", "1", "--nodes", "8-10",
                          "--roots", "3", "--child-share", "0.5", "--seed", "4")
    assert code == 0, err
    card = json.loads(text)
    assert card == json.loads((out / CARD_FILE).read_text())
    assert {p.name for p in out.iterdir()} >= {"graphs.parquet", "data.parquet", CARD_FILE}
    s = card["settings"]
    assert s["families"] == list(TRAIN_FAMILIES) and s["count"] == 1 and s["n_range"] == [8, 10]
    assert s["roots"] == 3 and s["child_share"] == 0.5 and s["seed"] == 4
    assert sum(card["graphs"].values()) == len(TRAIN_FAMILIES)
    assert 8 <= card["nodes"]["min"] <= card["nodes"]["max"] <= 10
    assert card["roots"] == 3 * len(TRAIN_FAMILIES)


def test_dataset_general_families_flag(tmp_path, capsys):
    code, text, err = run(capsys, "dataset", "--general", "--out", tmp_path / "g", "--families", "grid",
                          "--count", "2", "--nodes", "8", "--roots", "2")
    assert code == 0, err
    card = json.loads(text)
    assert card["settings"]["families"] == ["grid"] and card["settings"]["n_range"] == [8, 8]
    assert sum(card["graphs"].values()) == 2


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["--general", "--count", "1"], "--general needs --out DIR"),
        (["--general", "--out", "X", "--nodes", "8-x"], "--nodes: expected a size range"),
        (["--general", "--out", "X", "--nodes", "9-8"], "--nodes: expected 0 < LOW <= HIGH"),
        (["--general", "--out", "X", "--families", "nope", "--count", "1", "--nodes", "8"], "unknown graph family"),
        (["--general", "--out", "X", "--count", "0"], "--count: must be at least 1"),
        (["--general", "--out", "X", "--child-share", "2"], "--child-share: must be between 0 and 1"),
        (["somedir", "--general", "--out", "X"], "DIR is for one labelled directory"),
        (["--general", "--out", "X", "--oracle"], "--oracle is for one labelled directory"),
        (["somedir", "--count", "3"], "--count needs --general"),
        ([], "the following arguments are required: dir"),
    ],
)
def test_dataset_general_bad_usage_one_line(tmp_path, capsys, monkeypatch, argv, needle):
    monkeypatch.chdir(tmp_path)
    assert needle in usage_error(capsys, "dataset", *argv)
    assert not (tmp_path / "X").exists()


def test_dataset_general_default_families_in_the_help_are_the_library_ones(capsys):
    assert main(["dataset", "--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    assert f"(default {','.join(TRAIN_FAMILIES)})" in text


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["data.parquet"], "the following arguments are required: --out"),
        (["data.parquet", "--out", "m", "--val-cap", "3"], "--val-cap needs --general"),
        (["data.parquet", "--out", "m", "--graphs-per-step", "2"], "--graphs-per-step needs --general"),
        (["d", "--general", "--graphs-per-step", "0"], "--graphs-per-step: must be at least 1"),
    ],
)
def test_train_flags_of_the_general_model_bad_usage(tmp_path, capsys, monkeypatch, argv, needle):
    monkeypatch.chdir(tmp_path)
    assert needle in usage_error(capsys, "train", *argv)


@pytest.fixture(scope="module")
def general_data(tmp_path_factory):
    """Six grid graphs of 8-10 nodes: one each on the val and test sides."""
    out = tmp_path_factory.mktemp("cli-general") / "data"
    assert main(["dataset", "--general", "--out", str(out), "--families", "grid", "--count", "6",
                 "--nodes", "8-10", "--roots", "3"]) == 0
    return out


@pytest.mark.torch
def test_train_general_tiny(general_data, tmp_path, capsys):
    pytest.importorskip("torch")
    capsys.readouterr()
    out = tmp_path / "model"
    code, text, err = run(capsys, "train", "--general", general_data, "--out", out, "--epochs", "1",
                          "--graphs-per-step", "2", "--val-cap", "5", "--batch-size", "16", "--no-progress")
    assert code == 0, err
    assert f"general model written to {out}" in text and "val graphs (" in text and "test graphs (" in text
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["scope"] == "any graph" and (out / "model.safetensors").is_file()
    t = cfg["training"]
    assert t["epochs"] == 1 and t["graphs_per_step"] == 2 and t["val_cap"] == 5 and t["batch_size"] == 16
    assert cfg["dataset"]["card"]["settings"]["families"] == ["grid"]


@pytest.mark.torch
def test_train_general_refuses_a_parquet_file(general_data, tmp_path, capsys):
    pytest.importorskip("torch")
    code, _, err = run(capsys, "train", "--general", general_data / "data.parquet", "--out", tmp_path / "m")
    assert code == 2 and "`mustpass dataset --general`" in err and "Traceback" not in err


@pytest.mark.torch
def test_python_dash_m_learn_general_still_runs(tmp_path):
    """The deprecated spelling runs as before and says, on stderr, what to use instead."""
    pytest.importorskip("torch")
    out = tmp_path / "g"
    r = subprocess.run([sys.executable, "-m", "mustpass.learn.general", "dataset", "--out", str(out),
                        "--families", "grid", "--count", "1", "--nodes", "8", "--roots", "2"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["settings"]["families"] == ["grid"]
    assert (out / CARD_FILE).is_file()
    assert "deprecated" in r.stderr and "mustpass dataset --general" in r.stderr
