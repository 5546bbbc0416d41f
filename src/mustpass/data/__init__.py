"""The data pipeline of the paper's section 5: generate, label, split, store.

Three stages pass one *dataset directory* along (layout in
:mod:`mustpass.data.generate`)::

    generate_directory(G, "runs/maneuver")          # instances.jsonl + manifest + graph
    label_directory("runs/maneuver", solver="paper") # labels/shard-*.jsonl, table1.md/.csv
    build_dataset("runs/maneuver", "runs/maneuver/data.parquet")   # Lemma 1 samples

The command line offers the same as ``mustpass generate | label | dataset``
(:func:`mustpass.data.cli.add_subcommands`).
"""

from __future__ import annotations

from mustpass.data.dataset import Sample, build_dataset, lemma_split, read_card, read_dataset
from mustpass.data.generate import (
    DatasetDirectory,
    DatasetError,
    InstanceRecord,
    generate_directory,
    generate_instances,
    graph_hash,
    instance_count,
    instance_id,
    kept_pairs,
    load_directory,
)
from mustpass.data.label import LabelSummary, Table1, label_directory, read_labels, table1, write_table1

__all__ = [
    "DatasetError",
    "InstanceRecord",
    "DatasetDirectory",
    "generate_instances",
    "generate_directory",
    "load_directory",
    "kept_pairs",
    "instance_id",
    "instance_count",
    "graph_hash",
    "label_directory",
    "read_labels",
    "LabelSummary",
    "Table1",
    "table1",
    "write_table1",
    "Sample",
    "lemma_split",
    "build_dataset",
    "read_dataset",
    "read_card",
]
