"""Training curves: the rows :func:`~mustpass.learn.fitting.fit` logs, as CSV and as plots.

A row holds ``step`` and ``epoch`` and the curve values measured there
(:data:`CURVE_COLUMNS`); :func:`write_curves` writes them to ``curves.csv`` of a model
directory, :func:`plot_curves` draws ``loss.png`` and ``accuracy.png`` from them,
smoothed by :func:`smooth` (TensorBoard's exponential smoothing, as in the paper's
appendix).
"""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any, Sequence

__all__ = ["CURVES_FILE", "CURVE_COLUMNS", "write_curves", "smooth", "plot_curves"]

#: The curves' file in a model directory.
CURVES_FILE = "curves.csv"
#: Its columns; a row leaves out what was not measured at its step.
CURVE_COLUMNS = ("step", "epoch", "train_loss", "train_accuracy", "val_loss", "val_accuracy", "val_top3",
                 "val_roots_accuracy")


def write_curves(path: Path, rows: Sequence[dict[str, Any]]) -> None:
    """``rows`` as CSV with the columns :data:`CURVE_COLUMNS` (empty where a row has no value)."""
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, fieldnames=CURVE_COLUMNS, restval="")
        w.writeheader()
        w.writerows(rows)


def smooth(values: Sequence[float], weight: float = 0.8) -> list[float]:
    """Exponential moving average ``s_t = weight s_{t-1} + (1 - weight) x_t``, ``s_0 = x_0``
    (TensorBoard's smoothing, as in the paper's appendix curves).

    >>> smooth([0.0, 1.0, 1.0], 0.5)
    [0.0, 0.5, 0.75]
    """
    out: list[float] = []
    for x in values:
        out.append(x if not out else weight * out[-1] + (1 - weight) * x)
    return out


def plot_curves(rows: Sequence[dict[str, Any]], out_dir: Path, smoothing: float = 0.8) -> None:
    """``loss.png`` and ``accuracy.png``: train and validation curves per step, smoothed."""
    from matplotlib.figure import Figure

    for metric, ylabel, name in (("loss", "average loss", "loss.png"), ("accuracy", "top-1 in the optimal set", "accuracy.png")):
        fig = Figure(figsize=(6, 4))
        ax = fig.add_subplot()
        for side, color in (("train", "tab:blue"), ("val", "tab:orange"), ("val_roots", "tab:green")):
            pts = [(r["step"], r[f"{side}_{metric}"]) for r in rows if f"{side}_{metric}" in r]
            if pts:
                ax.plot([p[0] for p in pts], smooth([p[1] for p in pts], smoothing), color=color,
                        label=side.replace("_", " "))
        ax.set_xlabel("step")
        ax.set_ylabel(ylabel)
        ax.set_title(f"{metric} (smoothing {smoothing})")
        ax.grid(alpha=0.3)
        ax.legend()
        fig.tight_layout()
        fig.savefig(out_dir / name, dpi=100)
