"""The data pipeline of the paper's section 5: generate, label, split, store.

Three stages pass one *dataset directory* along (layout in
:mod:`mustpass.data.generate`)::

    generate_directory(G, "runs/maneuver")          # instances.jsonl + manifest + graph
    label_directory("runs/maneuver", solver="paper") # labels/shard-*.jsonl, table1.md/.csv
    build_dataset("runs/maneuver", "runs/maneuver/data.parquet")   # Lemma 1 samples

Every sample carries its exact set of optimal next nodes (:mod:`mustpass.data.oracle`,
one backward Held–Karp DP per root). At scale no solver is needed:
``exact_dataset(G, "runs/big", 50_000)`` draws the roots, walks them with the oracle
and writes the dataset; :func:`fresh_test_set` draws test instances none of which is
a sample of it.

The command line offers the same as ``mustpass generate | label | dataset``
(:func:`mustpass.data.cli.add_subcommands`).
"""

from __future__ import annotations

from mustpass.data.dataset import (
    DEFAULT_HOLDOUT,
    Holdout,
    Sample,
    build_dataset,
    dataset_keys,
    exact_dataset,
    fresh_test_set,
    lemma_split,
    read_card,
    read_dataset,
)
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
    sample_instances,
)
from mustpass.data.oracle import (
    Oracle,
    cost_to_go,
    fresh_instances,
    lemma_samples,
    optimal_next,
    rule_nearest_mandatory,
    rule_towards_end,
    score_ordering,
)
from mustpass.data.label import LabelSummary, Table1, label_directory, read_labels, table1, write_table1

__all__ = [
    "DatasetError",
    "InstanceRecord",
    "DatasetDirectory",
    "generate_instances",
    "generate_directory",
    "sample_instances",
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
    "Holdout",
    "DEFAULT_HOLDOUT",
    "exact_dataset",
    "dataset_keys",
    "fresh_test_set",
    "Oracle",
    "optimal_next",
    "cost_to_go",
    "lemma_samples",
    "fresh_instances",
    "score_ordering",
    "rule_nearest_mandatory",
    "rule_towards_end",
]
