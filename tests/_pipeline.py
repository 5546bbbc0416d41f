"""The data pipeline up to a Lemma 1 dataset, for the learning tests."""

from __future__ import annotations

from pathlib import Path

from mustpass.data import build_dataset, generate_directory, label_directory
from mustpass.scenarios import scenario


def maneuver_dataset(root: Path, *, cardinalities: tuple[int, ...], per_pair: int, seed: int) -> Path:
    """Generate maneuver instances in ``root/d``, label them with ``dp`` and build
    ``root/d/data.parquet``; returns its path."""
    generate_directory(scenario("maneuver"), root / "d", cardinalities=cardinalities, per_pair=per_pair, seed=seed)
    label_directory(root / "d", solver="dp", workers=1, progress=False)
    build_dataset(root / "d", root / "d" / "data.parquet")
    return root / "d" / "data.parquet"
