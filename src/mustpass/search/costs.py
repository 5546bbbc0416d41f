"""Integer costs for solvers that need them (CP-SAT, the original CP solver)."""

from __future__ import annotations

import numpy as np

__all__ = ["integer_costs"]


def integer_costs(values: np.ndarray, terms: int, max_total: float = 2.0**52) -> tuple[np.ndarray, float]:
    """Integer version of the finite entries of ``values`` and the scale applied.

    Integral arrays are returned unscaled (exact). Otherwise the largest power of
    ten, at most 10^6, that keeps a sum of ``terms`` of the largest value below
    ``max_total``; infinite entries become 0 (callers leave those out).
    """
    fin = np.isfinite(values)
    vals = values[fin]
    if vals.size == 0 or np.all(vals == np.round(vals)):
        return np.where(fin, values, 0).astype(np.int64), 1.0
    top = float(vals.max()) * max(terms, 1) + 1.0
    scale = 1e6
    while scale > 1 and top * scale > max_total:
        scale /= 10
    return np.where(fin, np.round(values * scale), 0).astype(np.int64), scale
