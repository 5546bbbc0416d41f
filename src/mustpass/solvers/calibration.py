"""What ``auto`` knows of each built-in solver's speed: time-to-prove and anytime-gap models.

The coefficients live in ``calibration.json`` beside this module (package data),
fitted on one machine by ``benchmarks/calibrate.py``, which records where they came
from (``provenance``: platform, CPU count, load, date, command, mustpass version).
Set ``MUSTPASS_CALIBRATION`` to another JSON file of the same shape to use numbers
fitted elsewhere, e.g. on the machine that will run the solves::

    .venv/bin/python benchmarks/calibrate.py --out ~/mustpass-calibration.json
    export MUSTPASS_CALIBRATION=~/mustpass-calibration.json

This module imports nothing heavy (no numba, HiGHS or OR-Tools; numpy only inside
the fitting function), so ``auto`` can consult it before loading any solver. It
holds ``dp``'s memory guard (:data:`DEFAULT_MEMORY_LIMIT`, :func:`dp_memory_bytes`),
which :mod:`mustpass.solvers.dp` takes from here.

Examples
--------
>>> from mustpass.solvers.calibration import estimate_time, expected_gap
>>> estimate_time("dp", 12) < estimate_time("dp", 20)
True
>>> expected_gap("ilp", 10, time_limit=60.0)   # the proof fits: no gap expected
0.0

Notes
-----
**Time to prove** (one model for every solver, some parameters fixed per solver)::

    t(k) = a + c * b**k * k**p

``dp`` fixes ``b = 2, p = 2`` (Held–Karp does ``2^k k^2`` steps; ``a`` is the
per-call overhead); ``bnb`` and ``cpsat`` fix ``p = 0`` and fit ``b`` (an overhead
plus an exponential); ``ilp`` fixes ``b = 1`` and fits ``p`` (an overhead plus a
power of ``k``: branch and cut grows polynomially on these instances, and an
exponential fitted up to ``k = 120`` would put the Steiner TSP proofs with 200–500
required nodes, measured at seconds, at hours). The fit (:func:`fit_time_model`)
minimises the squared error of ``log t``: for fixed ``b, p`` the model is linear in
``(a, c)``, solved by least squares on the relative error ``(model - t) / t`` (the
first-order expansion of the log error, exact when one term vanishes); the free
``b`` or ``p`` is searched on a grid refined three times. ``a, c >= 0``,
``b >= 1`` and ``p >= 0``, so estimates never decrease with ``k``. The fitted
points are per-``k`` medians (heavy tails: one instance in five may take 10x the
median).

On directed graphs a solver's ``time_directed`` model is used where the file has one
(``bnb`` and ``ilp``, fitted on the same graph with a share of its arcs one-way:
``bnb``'s 1-tree bound is symmetric, so its proofs grow much faster there); the
others keep their one model.

**Expected gap** after ``t`` seconds, for anytime solvers: a table of medians over
measured instances by (bucket of ``k``, time limit), interpolated linearly in
``log t`` between the measured limits, held below the first and, beyond the last,
brought down (linearly in ``log t``) to 0 at the estimated proof time; a walk not
found counts as gap 1. The limits count the whole solve, closure included, as
``mustpass.solve`` does. When the time estimate fits in ``t`` the expected gap is 0.
"""

from __future__ import annotations

import json
import math
import os
import re
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Mapping, Sequence

from mustpass._json import read_json
from mustpass.errors import SolverError

if TYPE_CHECKING:
    from mustpass.problem import Instance

__all__ = [
    "CALIBRATION_ENV",
    "DEFAULT_MEMORY_LIMIT",
    "DEFAULT_PATH",
    "Calibration",
    "GapTable",
    "TimeModel",
    "dp_memory_bytes",
    "estimate_time",
    "estimator",
    "expected_gap",
    "fit_time_model",
    "load_calibration",
]

#: Environment variable naming a calibration JSON file to use instead of the shipped one.
CALIBRATION_ENV = "MUSTPASS_CALIBRATION"
#: The shipped calibration (package data).
DEFAULT_PATH = Path(__file__).with_name("calibration.json")
FORMAT = 1

_LOG_MAX = 709.0  # math.exp overflows beyond


#: Bytes of Held–Karp state ``dp`` allocates at most by default
#: (:func:`mustpass.solvers.dp.solve_dp`'s ``memory_limit``); beyond it ``dp`` refuses
#: the instance, and :func:`estimate_time` puts it out of ``dp``'s reach.
DEFAULT_MEMORY_LIMIT = 2 * 1024**3


def dp_memory_bytes(k: int) -> int:
    """Bytes of Held–Karp state for ``k`` mandatory nodes: a float64 cost and an
    int8 parent for each of the ``2^k * k`` (subset, last node) pairs."""
    return (1 << k) * k * 9


# ---- time to prove ------------------------------------------------------------------


@dataclass(frozen=True)
class TimeModel:
    """``seconds(k) = a + c * b**k * k**p``; ``fitted`` names the parameters the fit chose
    (the others were fixed by the solver's form). ``k_range``, ``points`` and
    ``rms_log_error`` describe the fit."""

    a: float
    c: float
    b: float = 1.0
    p: float = 0.0
    fitted: tuple[str, ...] = ("a", "c", "b")
    k_range: tuple[int, int] | None = None
    points: int = 0
    rms_log_error: float | None = None

    def seconds(self, k: int) -> float:
        """Estimated seconds to prove an instance with ``k`` mandatory nodes."""
        if self.c == 0.0:
            return self.a
        if k <= 0:  # b**0 * 0**p
            return self.a + (self.c if self.p == 0 else 0.0)
        log_term = math.log(self.c) + k * math.log(self.b) + self.p * math.log(k)
        return math.inf if log_term > _LOG_MAX else self.a + math.exp(log_term)

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"a": self.a, "c": self.c, "b": self.b, "p": self.p, "fitted": list(self.fitted)}
        if self.k_range is not None:
            out["k_range"] = list(self.k_range)
        out["points"] = self.points
        if self.rms_log_error is not None:
            out["rms_log_error"] = self.rms_log_error
        return out

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> TimeModel:
        kr = d.get("k_range")
        m = cls(
            a=float(d["a"]), c=float(d["c"]), b=float(d.get("b", 1.0)), p=float(d.get("p", 0.0)),
            fitted=tuple(d.get("fitted", ("a", "c", "b"))),
            k_range=(int(kr[0]), int(kr[1])) if kr else None,
            points=int(d.get("points", 0)),
            rms_log_error=None if d.get("rms_log_error") is None else float(d["rms_log_error"]),
        )
        if m.a < 0 or m.c < 0 or m.b < 1 or m.p < 0:
            raise ValueError("needs a >= 0, c >= 0, b >= 1, p >= 0")
        return m


def fit_time_model(
    ks: Sequence[float],
    seconds: Sequence[float],
    *,
    b: float | None = None,
    p: float | None = 0.0,
    b_max: float = 4.0,
    p_max: float = 6.0,
) -> TimeModel:
    """Fit ``t = a + c * b**k * k**p`` to measured ``(k, seconds)`` on log time.

    ``b`` and ``p`` are fixed by a number or fitted when ``None`` (one of them at
    most): ``b`` in ``[1, b_max]``, ``p`` in ``[0, p_max]``. ``dp``: ``b=2, p=2``;
    ``ilp``: ``b=1, p=None``; ``bnb`` and ``cpsat``: ``b=None, p=0``.

    >>> ks = [4, 8, 12, 16, 20]
    >>> m = fit_time_model(ks, [1e-4 + 1e-9 * 2**k * k * k for k in ks], b=2.0, p=2.0)
    >>> round(m.a * 1e4, 6), round(m.c * 1e9, 6)
    (1.0, 1.0)
    """
    import numpy as np

    if b is None and p is None:
        raise ValueError("fix b or p: only one of them can be fitted")
    k = np.asarray(ks, dtype=float)
    t = np.asarray(seconds, dtype=float)
    if k.shape != t.shape or k.size < 2 or not np.all(t > 0) or not np.all(np.isfinite(t)):
        raise ValueError("need at least two (k, seconds) points with positive finite seconds")
    logt = np.log(t)
    logk = np.log(np.maximum(k, 1.0))

    def solve(base: float, power: float) -> tuple[float, float, float]:
        x = np.exp(k * math.log(base) + power * logk)
        A = np.column_stack([1.0 / t, x / t])
        (a, c), *_ = np.linalg.lstsq(A, np.ones_like(t), rcond=None)
        if a < 0 or c < 0:  # one term only: each has a closed form on log time
            cands = [(0.0, float(np.exp(np.mean(logt - np.log(x))))), (float(np.exp(np.mean(logt))), 0.0)]
        else:
            cands = [(float(a), float(c))]
        scored = [(float(np.sum((np.log(a_ + c_ * x) - logt) ** 2)), a_, c_) for a_, c_ in cands]
        sse, a, c = min(scored)
        return a, c, sse

    if b is not None and p is not None:
        base, power = float(b), float(p)
    else:  # a grid on the free parameter (log b, or p), refined around its best point
        lo, hi = (0.0, math.log(b_max)) if b is None else (0.0, p_max)
        top = hi

        def at(g: float) -> tuple[float, float]:
            return (math.exp(g), float(p)) if b is None else (float(b), g)

        for _ in range(4):
            grid = np.linspace(lo, hi, 201)
            _, g_best = min((solve(*at(float(g)))[2], float(g)) for g in grid)
            step = grid[1] - grid[0]
            lo, hi = max(0.0, g_best - step), min(top, g_best + step)
        base, power = at(g_best)
    a, c, sse = solve(base, power)
    return TimeModel(
        a=a, c=c, b=base, p=power,
        fitted=("a", "c") + (("b",) if b is None else ("p",) if p is None else ()),
        k_range=(int(k.min()), int(k.max())),
        points=int(k.size),
        rms_log_error=round(math.sqrt(sse / k.size), 4),
    )


# ---- expected gap -------------------------------------------------------------------


@dataclass(frozen=True)
class GapTable:
    """Median gaps by (bucket of ``k``, time limit) per anytime solver.

    Bucket ``i`` holds ``k <= k_edges[i]`` (and above the previous edge); the last
    bucket holds every ``k`` above the last edge. ``gaps[name][i][j]`` is the median
    gap of bucket ``i`` at ``limits[j]`` (``None``: not measured, read as 1).
    ``counts[i]`` is the number of instances measured in bucket ``i``.
    """

    limits: tuple[float, ...]
    k_edges: tuple[float, ...]
    gaps: dict[str, tuple[tuple[float | None, ...], ...]]
    counts: tuple[int, ...] = ()

    def bucket(self, k: int) -> int:
        """Index of the bucket that holds ``k``."""
        return next((i for i, e in enumerate(self.k_edges) if k <= e), len(self.k_edges))

    def lookup(self, name: str, k: int, time_limit: float, proof_seconds: float = math.inf) -> float:
        """Median gap of ``name`` at ``time_limit`` for ``k`` mandatory nodes (1 when unknown).

        Between measured limits: linear in ``log t``. Below the first: its value.
        Beyond the last: linear in ``log t`` from its value down to 0 at
        ``proof_seconds`` (the estimated time to prove), or its value when that is
        infinite or not beyond the last limit.
        """
        rows = self.gaps.get(name)
        if not rows:
            return 1.0
        row = [1.0 if g is None else float(g) for g in rows[min(self.bucket(k), len(rows) - 1)]]
        lim = self.limits
        if time_limit <= lim[0]:
            return row[0]
        if time_limit >= lim[-1]:
            if not lim[-1] < proof_seconds < math.inf:
                return row[-1]
            if time_limit >= proof_seconds:
                return 0.0
            return row[-1] * (1.0 - math.log(time_limit / lim[-1]) / math.log(proof_seconds / lim[-1]))
        j = next(j for j in range(1, len(lim)) if time_limit <= lim[j])
        w = math.log(time_limit / lim[j - 1]) / math.log(lim[j] / lim[j - 1])
        return row[j - 1] + w * (row[j] - row[j - 1])

    def to_dict(self) -> dict[str, Any]:
        return {"limits": list(self.limits), "k_edges": list(self.k_edges), "counts": list(self.counts),
                "gaps": {n: [list(r) for r in rows] for n, rows in self.gaps.items()}}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> GapTable:
        limits = tuple(float(x) for x in d["limits"])
        edges = tuple(float(x) for x in d["k_edges"])
        if not limits or any(x <= 0 for x in limits) or list(limits) != sorted(set(limits)):
            raise ValueError("limits must be positive and increasing")
        if list(edges) != sorted(set(edges)):
            raise ValueError("k_edges must be increasing")
        gaps = {
            str(n): tuple(tuple(None if g is None else float(g) for g in r) for r in rows)
            for n, rows in d["gaps"].items()
        }
        for n, rows in gaps.items():
            if len(rows) != len(edges) + 1 or any(len(r) != len(limits) for r in rows):
                raise ValueError(f"gaps[{n!r}] must have {len(edges) + 1} rows of {len(limits)} values")
        return cls(limits, edges, gaps, tuple(int(c) for c in d.get("counts", ())))


# ---- the whole file -----------------------------------------------------------------


@dataclass(frozen=True)
class Calibration:
    """A calibration file: time models and gap table by solver name, and their provenance.

    ``time_directed`` holds the time models of the solvers whose speed depends on
    the graph being directed (fitted on a directed graph with one-way arcs, where
    ``bnb``'s symmetric 1-tree bound is weak); a solver without one there takes
    its ``time`` model on directed graphs too.
    """

    time: dict[str, TimeModel]
    gap: GapTable
    provenance: dict[str, Any] = field(default_factory=dict)
    path: Path | None = None
    time_directed: dict[str, TimeModel] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        out = {"format": FORMAT, "provenance": self.provenance,
               "time": {n: m.to_dict() for n, m in sorted(self.time.items())}}
        if self.time_directed:
            out["time_directed"] = {n: m.to_dict() for n, m in sorted(self.time_directed.items())}
        out["gap"] = self.gap.to_dict()
        return out

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the JSON file (indented, keys in a stable order); returns its path."""
        p = Path(path)
        p.parent.mkdir(parents=True, exist_ok=True)
        text = json.dumps(self.to_dict(), indent=1)
        # one line per list of numbers, so the file reads as a table
        text = re.sub(r"\[\s+([^\[\]{}]*?)\s+\]", lambda m: "[" + re.sub(r"\s+", " ", m.group(1)) + "]", text)
        p.write_text(text + "\n", encoding="utf-8")
        return p

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], path: Path | None = None) -> Calibration:
        return cls(
            time={str(n): TimeModel.from_dict(m) for n, m in d["time"].items()},
            gap=GapTable.from_dict(d["gap"]),
            provenance=dict(d.get("provenance", {})),
            path=path,
            time_directed={str(n): TimeModel.from_dict(m) for n, m in d.get("time_directed", {}).items()},
        )


def load_calibration(path: str | os.PathLike[str] | None = None) -> Calibration:
    """The calibration in ``path``; by default ``$MUSTPASS_CALIBRATION`` when set, else
    the shipped ``calibration.json``. Read once per file version (path and mtime).

    Raises :class:`~mustpass.errors.SolverError` naming the file when it is missing
    or malformed.
    """
    origin = "path"
    if path is None:
        env = os.environ.get(CALIBRATION_ENV)
        path, origin = (env, f"${CALIBRATION_ENV}") if env else (DEFAULT_PATH, "shipped")
    # string operations and one os.stat: auto asks on every solve, and pathlib's
    # resolve() cost more than a paper-size solve's dynamic programme. abspath keeps
    # a relative path's cache key tied to the directory it was read from.
    p = os.path.abspath(os.path.expanduser(os.fspath(path)))
    try:
        st = os.stat(p)
    except OSError:
        raise SolverError(f"calibration file {p} ({origin}) not found") from None
    return _load(p, st.st_mtime_ns, st.st_size)


@lru_cache(maxsize=8)
def _load(path: str, mtime_ns: int, size: int) -> Calibration:
    data = read_json(path, SolverError)
    try:
        if data.get("format") != FORMAT:
            raise ValueError(f"format {data.get('format')!r}, expected {FORMAT}")
        return Calibration.from_dict(data, Path(path).resolve())
    except (KeyError, TypeError, ValueError, AttributeError, IndexError) as exc:
        what = f"missing key {exc}" if isinstance(exc, KeyError) else str(exc)
        raise SolverError(f"calibration file {path}: {what}") from None


# ---- what auto asks -----------------------------------------------------------------


def _k(inst: Instance | int) -> int:
    return inst if isinstance(inst, int) else inst.k


def _model(name: str, cal: Calibration, directed: bool = False) -> TimeModel:
    if directed and name in cal.time_directed:
        return cal.time_directed[name]
    try:
        return cal.time[name]
    except KeyError:
        raise SolverError(
            f"no time model for solver {name!r} in {cal.path}; calibrated: {', '.join(sorted(cal.time))}"
        ) from None


def estimate_time(name: str, inst: Instance | int, *, calibration: Calibration | None = None) -> float:
    """Estimated seconds for solver ``name`` to prove ``inst`` optimal (``inf`` out of reach).

    ``inst`` is an :class:`~mustpass.problem.Instance` or its number of mandatory
    nodes (a number counts as an undirected instance). On a directed graph the
    solver's ``time_directed`` model is used when the calibration has one. ``dp`` is
    out of reach when its table would exceed its default memory guard. Raises
    :class:`~mustpass.errors.SolverError` for a name with no model.
    """
    cal = calibration or load_calibration()
    directed = not isinstance(inst, int) and bool(inst.graph.directed)
    model, k = _model(name, cal, directed), _k(inst)
    if name == "dp" and dp_memory_bytes(k) > DEFAULT_MEMORY_LIMIT:
        return math.inf
    return model.seconds(k)


def estimator(name: str) -> Callable[[Instance], float]:
    """``estimate(inst)`` for solver ``name``'s :class:`~mustpass.solvers.spec.SolverSpec`:
    :func:`estimate_time` with the calibration in force when it is called."""

    def estimate(inst: Instance) -> float:
        return estimate_time(name, inst)

    estimate.__doc__ = f"Seconds for {name!r} to prove optimality, from the fitted calibration."
    return estimate


def expected_gap(
    name: str, inst: Instance | int, time_limit: float | None, *, calibration: Calibration | None = None
) -> float:
    """Expected relative gap ``(cost - bound) / cost`` of solver ``name`` stopped after
    ``time_limit`` seconds: 0 when its proof is estimated to fit, else the median
    measured gap for this many mandatory nodes at that limit (1: no walk expected; a
    solver with no gap measurements, such as ``dp``, counts as 1). See
    :meth:`GapTable.lookup` for limits between and beyond the measured ones.
    """
    cal = calibration or load_calibration()
    seconds = estimate_time(name, inst, calibration=cal)
    if time_limit is None or seconds <= time_limit:
        return 0.0
    return cal.gap.lookup(name, _k(inst), time_limit, seconds)
