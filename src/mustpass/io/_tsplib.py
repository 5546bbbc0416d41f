"""TSPLIB 95 (``.tsp``, ``.atsp``) and LKH-3's Steiner TSP (``.sttsp``) files.

The distance functions follow G. Reinelt's TSPLIB 95 document (DOC.PS/DOC.PDF),
computed with numpy over all pairs at once. ``nint(x)`` is ``(int)(x + 0.5)``.

* ``EUC_2D`` / ``EUC_3D``: ``nint(sqrt(dx² + dy² [+ dz²]))``
* ``CEIL_2D``: ``ceil(sqrt(dx² + dy²))``
* ``MAN_2D`` / ``MAN_3D``: ``nint(|dx| + |dy| [+ |dz|])``
* ``MAX_2D`` / ``MAX_3D``: ``max(nint(|dx|), nint(|dy|) [, nint(|dz|)])``
* ``ATT``: ``r = sqrt((dx² + dy²) / 10)``, ``t = nint(r)``, ``t + 1`` if ``t < r`` else ``t``
* ``GEO``: coordinates are ``DDD.MM`` (degrees, minutes); ``PI = 3.141592``,
  ``RRR = 6378.388``, ``q1 = cos(lon_i - lon_j)``, ``q2 = cos(lat_i - lat_j)``,
  ``q3 = cos(lat_i + lat_j)``, ``d = (int)(RRR * acos(0.5 ((1 + q1) q2 - (1 - q1) q3)) + 1)``.
  The degrees are the *integer part* of the coordinate (C's ``(int)x``). Reinelt's
  document writes ``nint(x)`` there, but the published optima of the GEO instances
  (gr96, gr202, gr666, ulysses16, ulysses22) are only reproduced with the integer
  part, which is also what the ``DDD.MM`` notation means.
* ``EXPLICIT`` with ``FULL_MATRIX``, ``UPPER_ROW``, ``LOWER_ROW``, ``UPPER_DIAG_ROW``,
  ``LOWER_DIAG_ROW`` and the column-wise ``*_COL`` variants; the numbers may wrap
  across lines anywhere.

Coordinate types stay implicit: :class:`TsplibProblem` keeps the coordinates and
computes distances on demand (:meth:`TsplibProblem.distances`), so parsing costs
``O(n)`` memory; the dense matrix is built only when :attr:`TsplibProblem.matrix` is
read. Every distance must be at most :data:`MAX_DISTANCE` (``2**53``, the largest
integer that float arithmetic computes exactly): coordinates whose distance overflows
are refused when the file is parsed, naming the two nodes.

:func:`problem_to_graph` builds the instance, the complete graph, within the memory
ceiling (:mod:`mustpass.io._limits`), or on request (``candidate="knn"``) a sparse
candidate graph of the nearest neighbours, a different graph (see there).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Iterator

import networkx as nx
import numpy as np

from mustpass.errors import GraphFormatError, WeightError

from ._common import (
    EdgeAccumulator,
    check_duplicates_rule,
    parse_coordinate,
    parse_int,
    parse_number,
    read_text,
)
from ._limits import EDGE_BYTES, check_memory, graph_bytes, max_memory

__all__ = [
    "TsplibProblem",
    "parse_tsplib",
    "read_tsplib_graph",
    "read_sttsp",
    "problem_to_graph",
    "CANDIDATES",
    "MAX_DISTANCE",
]

#: Peak memory per byte of file while parsing (tokens and arrays; the graph is
#: checked apart from its declared size). Measured 37 on pa561.tsp, 28 on rbg443.atsp,
#: 34 on a 20,000-city EUC_2D file.
_READ_FACTOR = 60

#: The largest distance a file may give: ``2**53``, beyond which float arithmetic
#: (the rounding of the distance functions, float64 explicit weights) is not exact.
MAX_DISTANCE = 2**53

#: The graphs :func:`problem_to_graph` can build.
CANDIDATES = ("complete", "knn")

# --------------------------------------------------------------------------------------
# The problem record
# --------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class TsplibProblem:
    """A parsed TSPLIB ``.tsp`` / ``.atsp`` file.

    Attributes
    ----------
    name:
        The ``NAME`` header without a trailing ``.tsp``/``.atsp``, else the file stem.
    type:
        ``"TSP"`` or ``"ATSP"``.
    dimension:
        Number of nodes ``n``; the nodes are ``1..n`` (index ``i`` is node ``i + 1``).
    edge_weight_type:
        ``"EUC_2D"``, ``"GEO"``, ``"EXPLICIT"``, ...
    edge_weight_format:
        ``"FULL_MATRIX"``, ``"UPPER_ROW"``, ... or ``"FUNCTION"``; ``None`` when absent.
    comment:
        The ``COMMENT`` header(s), joined by newlines; ``None`` when absent.
    coords:
        ``(n, 2)`` float array (``(n, 3)`` for the 3-D types) of the
        ``NODE_COORD_SECTION``, else of the ``DISPLAY_DATA_SECTION`` (drawing only),
        else ``None``. :attr:`coords_source` says which.
    explicit:
        ``(n, n)`` int64 distances of an ``EXPLICIT`` file (diagonal 0, the file's
        diagonal is ignored); ``None`` for the coordinate types, whose distances
        are computed on demand.
    coords_source:
        ``"NODE_COORD_SECTION"``, ``"DISPLAY_DATA_SECTION"`` or ``None``.
    fixed_edges:
        Pairs of 1-based nodes from a ``FIXED_EDGES_SECTION`` (e.g. linhp318), which
        a tour must contain. :func:`read_graph` records them in
        ``G.graph["fixed_edges"]`` but does not enforce them.
    """

    name: str
    type: str
    dimension: int
    edge_weight_type: str
    edge_weight_format: str | None
    comment: str | None
    coords: np.ndarray | None
    explicit: np.ndarray | None = None
    coords_source: str | None = None
    fixed_edges: tuple[tuple[int, int], ...] = field(default=())

    @property
    def nodes(self) -> list[str]:
        """The node ids as :func:`read_graph` names them: ``"1"`` .. ``"n"``."""
        return [str(i) for i in range(1, self.dimension + 1)]

    @property
    def directed(self) -> bool:
        """Whether this is an asymmetric (ATSP) instance."""
        return self.type == "ATSP"

    def distances(self, i, j) -> np.ndarray:
        """``d(i, j)`` as int64 for 0-based index arrays ``i`` and ``j`` (broadcast
        against each other); ``0`` where ``i == j``.

        Example: ``prob.distances(0, np.arange(prob.dimension))`` is the first row.
        """
        i = np.asarray(i, dtype=np.int64)
        j = np.asarray(j, dtype=np.int64)
        if self.explicit is not None:
            return self.explicit[i, j]
        return _function_distances(self.edge_weight_type, self.coords, i, j, self.name)

    @cached_property
    def matrix(self) -> np.ndarray:
        """``(n, n)`` int64 distances, diagonal 0, read-only.

        For the coordinate types it is computed on first use, after checking its
        ``8 n²`` bytes against the memory ceiling; prefer :meth:`distances`.
        """
        if self.explicit is not None:
            return self.explicit
        n = self.dimension
        check_memory(8 * n * n, f"the {n:,} x {n:,} distance matrix of {self.name}")
        m = np.empty((n, n), dtype=np.int64)
        for rows, cols in _index_blocks(n):
            m[rows[:, 0]] = self.distances(rows, cols)
        m.setflags(write=False)
        return m

    def tour_length(self, tour) -> int:
        """Length of the closed tour through the 1-based nodes ``tour`` (ints or strings)."""
        idx = np.asarray([int(t) for t in tour], dtype=np.int64) - 1
        if idx.size == 0:
            return 0
        if idx.min() < 0 or idx.max() >= self.dimension:
            raise ValueError(f"tour has a node outside 1..{self.dimension}")
        return int(self.distances(idx, np.roll(idx, -1)).sum())


# --------------------------------------------------------------------------------------
# Scanning: header lines and sections
# --------------------------------------------------------------------------------------


@dataclass
class _Section:
    name: str
    line: int  # 1-based line of the *_SECTION keyword
    rows: list[tuple[int, list[str]]]  # (line, tokens) of each data line
    end_line: int  # last line that belongs to the section (for "ends after" messages)


_ONE_VALUE_KEYS = ("NAME", "TYPE", "DIMENSION", "EDGE_WEIGHT_TYPE", "EDGE_WEIGHT_FORMAT", "EDGE_DATA_FORMAT")


def _scan(text: str, path: Path) -> tuple[dict[str, tuple[str, int]], dict[str, _Section]]:
    """Split a TSPLIB-like file into ``KEY: value`` headers and ``*_SECTION`` blocks.

    A line starting with a letter is a keyword line (a header, a section keyword or
    ``EOF``); any other non-blank line is data of the current section.
    """
    header: dict[str, tuple[str, int]] = {}
    sections: dict[str, _Section] = {}
    comments: list[str] = []
    current: _Section | None = None
    for lineno, raw in enumerate(text.splitlines(), start=1):
        s = raw.strip()
        if not s:
            continue
        if not s[0].isalpha():
            if current is None:
                raise GraphFormatError(
                    f"data line outside any section: {s[:40]!r}", path=path, line=lineno
                )
            current.rows.append((lineno, s.split()))
            current.end_line = lineno
            continue
        current = None
        if ":" in s:
            key, _, value = s.partition(":")
            key = key.strip().upper()
            value = value.strip()
        else:
            key = s.split(None, 1)[0].upper()
            value = s[len(key):].strip()
            if key != "EOF" and not key.endswith("_SECTION"):
                raise GraphFormatError(
                    f"unexpected line {s[:40]!r} (expected 'KEY: value', a *_SECTION keyword or EOF)",
                    path=path,
                    line=lineno,
                )
        if key == "EOF":
            break
        if key.endswith("_SECTION"):
            if key in sections:
                raise GraphFormatError(f"{key} appears twice", path=path, line=lineno)
            current = _Section(key, lineno, [], lineno)
            sections[key] = current
            if value:  # numbers on the keyword line itself
                current.rows.append((lineno, value.split()))
            continue
        if not key.replace("_", "").isalnum() or " " in key:
            raise GraphFormatError(
                f"unexpected line {s[:40]!r} (expected 'KEY: value', a *_SECTION keyword or EOF)",
                path=path,
                line=lineno,
            )
        if key == "COMMENT":
            comments.append(value)
            continue
        if key in _ONE_VALUE_KEYS and key in header and header[key][0].upper() != value.upper():
            raise GraphFormatError(
                f"{key} given twice ({header[key][0]!r} on line {header[key][1]}, then {value!r})",
                path=path,
                line=lineno,
            )
        header[key] = (value, lineno)
    if comments:
        header["COMMENT"] = ("\n".join(comments), 0)
    return header, sections


def _strip_ext(name: str) -> str:
    for ext in (".tsp", ".atsp", ".sttsp"):
        if name.lower().endswith(ext):
            return name[: -len(ext)]
    return name


def _dimension(header, path: Path) -> int:
    if "DIMENSION" not in header:
        raise GraphFormatError("missing DIMENSION header", path=path)
    value, line = header["DIMENSION"]
    n = parse_int(value, "DIMENSION", path, line)
    if n < 1:
        raise GraphFormatError(f"DIMENSION must be positive, got {n}", path=path, line=line)
    return n


def _flat_numbers(sec: _Section, path: Path) -> tuple[np.ndarray, np.ndarray]:
    """All numbers of a section as float64, with the line of each."""
    tokens = [t for _, toks in sec.rows for t in toks]
    lines = np.repeat(
        np.fromiter((ln for ln, _ in sec.rows), dtype=np.int64, count=len(sec.rows)),
        [len(toks) for _, toks in sec.rows],
    )
    try:
        values = np.array(tokens, dtype=np.float64)
    except ValueError:
        values = None
    if values is None or len(values) != len(tokens):
        for ln, toks in sec.rows:
            for t in toks:
                try:
                    float(t)
                except ValueError:
                    raise GraphFormatError(
                        f"non-numeric token {t!r} in {sec.name}", path=path, line=ln
                    ) from None
        raise GraphFormatError(f"cannot read the numbers of {sec.name}", path=path, line=sec.line)
    return values, lines


def _coords_section(sec: _Section, n: int, dim: int, path: Path) -> np.ndarray:
    """``(n, dim)`` coordinates from ``id x y [z]`` lines; ids must be 1..n, each once.

    Nothing of size ``n`` is allocated before the section is known to hold ``n``
    lines: a ten-byte ``DIMENSION`` cannot claim memory the file does not describe.
    """
    rows: list[tuple[int, list[float]]] = []
    seen: set[int] = set()
    for ln, toks in sec.rows:
        if len(toks) != dim + 1:
            raise GraphFormatError(
                f"expected {dim + 1} numbers per line in {sec.name} (node id and {dim} coordinates),"
                f" got {len(toks)}",
                path=path,
                line=ln,
            )
        if len(rows) == n:
            raise GraphFormatError(
                f"{sec.name} has more than DIMENSION = {n} lines", path=path, line=ln
            )
        i = parse_int(toks[0], f"node id in {sec.name}", path, ln)
        if not 1 <= i <= n:
            raise GraphFormatError(f"node id {i} outside 1..{n}", path=path, line=ln)
        if i in seen:
            raise GraphFormatError(f"node {i} listed twice in {sec.name}", path=path, line=ln)
        seen.add(i)
        rows.append((i - 1, [parse_coordinate(t, "coordinate", path, ln) for t in toks[1:]]))
    if len(rows) < n:
        raise GraphFormatError(
            f"{sec.name} ends after {len(rows)} of {n} nodes", path=path, line=sec.end_line
        )
    coords = np.empty((n, dim), dtype=np.float64)
    for i, xyz in rows:
        coords[i] = xyz
    return coords


# --------------------------------------------------------------------------------------
# Distance functions
# --------------------------------------------------------------------------------------

# Each function maps coordinates ``a`` (..., dim) and ``b`` (..., dim), broadcast
# against each other, to the float distances ``d(a, b)`` (..., ) before the cast to
# int64: :func:`_function_distances` checks them against MAX_DISTANCE first, so that
# an overflow is an error naming the nodes, not a wrapped-around negative integer.


def _nint(x: np.ndarray) -> np.ndarray:
    return np.floor(x + 0.5)


def _euc(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    d = a - b
    return _nint(np.sqrt((d * d).sum(axis=-1)))


def _ceil2d(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    d = a - b
    return np.ceil(np.sqrt((d * d).sum(axis=-1)))


def _man(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return _nint(np.abs(a - b).sum(axis=-1))


def _max(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return _nint(np.abs(a - b)).max(axis=-1)


def _att(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    d = a - b
    r = np.sqrt((d * d).sum(axis=-1) / 10.0)
    t = _nint(r)
    return np.where(t < r, t + 1, t)


_PI = 3.141592
_RRR = 6378.388


def _geo_radians(v: np.ndarray) -> np.ndarray:
    deg = np.trunc(v)  # C's (int)x: DDD of DDD.MM (see the module docstring)
    minutes = v - deg
    return _PI * (deg + 5.0 * minutes / 3.0) / 180.0


def _geo(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    lat_a, lon_a = _geo_radians(a[..., 0]), _geo_radians(a[..., 1])
    lat_b, lon_b = _geo_radians(b[..., 0]), _geo_radians(b[..., 1])
    q1 = np.cos(lon_a - lon_b)
    q2 = np.cos(lat_a - lat_b)
    q3 = np.cos(lat_a + lat_b)
    arg = np.clip(0.5 * ((1.0 + q1) * q2 - (1.0 - q1) * q3), -1.0, 1.0)
    return np.trunc(_RRR * np.arccos(arg) + 1.0)


_FUNCTIONS = {
    "EUC_2D": (2, _euc),
    "EUC_3D": (3, _euc),
    "CEIL_2D": (2, _ceil2d),
    "MAN_2D": (2, _man),
    "MAN_3D": (3, _man),
    "MAX_2D": (2, _max),
    "MAX_3D": (3, _max),
    "ATT": (2, _att),
    "GEO": (2, _geo),
}

#: EDGE_WEIGHT_TYPEs read_graph can compute.
SUPPORTED_EDGE_WEIGHT_TYPES = ("EXPLICIT", *_FUNCTIONS)

_BLOCK_ELEMENTS = 1 << 20  # distances computed ~1M pairs at a time


def _function_distances(ewt: str, coords: np.ndarray, i: np.ndarray, j: np.ndarray, where: object) -> np.ndarray:
    """The int64 distances of ``ewt`` between the nodes ``i`` and ``j`` (broadcast);
    a distance above :data:`MAX_DISTANCE` (or not a number) is a :class:`WeightError`
    naming ``where``, the two nodes and their coordinates."""
    fdim, func = _FUNCTIONS[ewt]
    c = coords[:, :fdim]
    same = i == j
    with np.errstate(over="ignore", invalid="ignore"):
        d = func(c[i], c[j])
        bad = ~(d <= MAX_DISTANCE) & ~same
    if bad.any():
        ii, jj = np.broadcast_arrays(i, j)
        k = tuple(np.argwhere(bad)[0])
        a, b = int(ii[k]), int(jj[k])
        raise WeightError(
            f"{where}: the {ewt} distance between nodes {a + 1} and {b + 1} overflows: coordinates"
            f" {tuple(coords[a].tolist())} and {tuple(coords[b].tolist())} give {float(d[k]):g},"
            f" beyond {MAX_DISTANCE:,} (2**53, the largest distance computed exactly)"
        )
    return np.where(same, 0.0, d).astype(np.int64)


def _index_blocks(n: int) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """``(rows, cols)`` index arrays, ``(k, 1)`` and ``(1, n)``, covering all pairs
    about a million at a time."""
    step = max(1, _BLOCK_ELEMENTS // max(n, 1))
    cols = np.arange(n, dtype=np.int64)[None, :]
    for lo in range(0, n, step):
        yield np.arange(lo, min(n, lo + step), dtype=np.int64)[:, None], cols


def _check_range(prob: TsplibProblem, path: Path) -> None:
    """Refuse coordinates whose distances overflow, naming the first such pair.

    Fast path: the distance across the bounding box bounds every pair's (the
    functions grow with each ``|dx|``), and a GEO distance is at most about 20,040 km
    once every coordinate converts to finite radians. Only when that test fails are
    the pairs scanned, block by block.
    """
    coords = prob.coords[:, : _FUNCTIONS[prob.edge_weight_type][0]]
    with np.errstate(over="ignore", invalid="ignore"):
        if prob.edge_weight_type == "GEO":
            fits = bool(np.isfinite(_geo_radians(coords)).all())
        else:
            func = _FUNCTIONS[prob.edge_weight_type][1]
            fits = bool(func(coords.min(axis=0), coords.max(axis=0)) <= MAX_DISTANCE)
    if fits:
        return
    for rows, cols in _index_blocks(prob.dimension):
        _function_distances(prob.edge_weight_type, prob.coords, rows, cols, path)


def _explicit_size(fmt: str, n: int) -> int | None:
    """How many numbers an EXPLICIT section of format ``fmt`` holds; ``None`` if unknown."""
    if fmt == "FULL_MATRIX":
        return n * n
    if fmt in ("UPPER_ROW", "LOWER_COL", "LOWER_ROW", "UPPER_COL"):
        return n * (n - 1) // 2
    if fmt in ("UPPER_DIAG_ROW", "LOWER_DIAG_COL", "LOWER_DIAG_ROW", "UPPER_DIAG_COL"):
        return n * (n + 1) // 2
    return None


def _explicit_indices(fmt: str, n: int) -> tuple[np.ndarray, np.ndarray, bool]:
    """(rows, cols, symmetric) in file order for a known EXPLICIT format.

    Column-wise upper triangles list the same entries, in the same order, as
    row-wise lower triangles of the transpose, and vice versa.
    """
    if fmt == "FULL_MATRIX":
        r, c = np.divmod(np.arange(n * n, dtype=np.int64), n)
        return r, c, False
    if fmt in ("UPPER_ROW", "LOWER_COL"):
        r, c = np.triu_indices(n, 1)
    elif fmt in ("LOWER_ROW", "UPPER_COL"):
        r, c = np.tril_indices(n, -1)
    elif fmt in ("UPPER_DIAG_ROW", "LOWER_DIAG_COL"):
        r, c = np.triu_indices(n, 0)
    else:  # LOWER_DIAG_ROW, UPPER_DIAG_COL
        r, c = np.tril_indices(n, 0)
    return r.astype(np.int64), c.astype(np.int64), True


_EXPLICIT_FORMATS = (
    "FULL_MATRIX",
    "UPPER_ROW",
    "LOWER_ROW",
    "UPPER_DIAG_ROW",
    "LOWER_DIAG_ROW",
    "UPPER_COL",
    "LOWER_COL",
    "UPPER_DIAG_COL",
    "LOWER_DIAG_COL",
)


def _explicit_matrix(sec: _Section | None, fmt: str | None, n: int, path: Path, header) -> np.ndarray:
    if fmt is None:
        raise GraphFormatError("EDGE_WEIGHT_TYPE EXPLICIT needs an EDGE_WEIGHT_FORMAT", path=path)
    fmt_line = header["EDGE_WEIGHT_FORMAT"][1]
    need = _explicit_size(fmt, n)
    if need is None:
        raise GraphFormatError(
            f"unsupported EDGE_WEIGHT_FORMAT {fmt!r} for EXPLICIT weights; supported: "
            + ", ".join(_EXPLICIT_FORMATS),
            path=path,
            line=fmt_line,
        )
    if sec is None:
        raise GraphFormatError("EDGE_WEIGHT_TYPE EXPLICIT but no EDGE_WEIGHT_SECTION", path=path)
    values, lines = _flat_numbers(sec, path)  # as many as the file holds
    if len(values) < need:
        raise GraphFormatError(
            f"EDGE_WEIGHT_SECTION ends after {len(values)} of {need} numbers ({fmt}, DIMENSION {n})",
            path=path,
            line=sec.end_line,
        )
    if len(values) > need:
        raise GraphFormatError(
            f"EDGE_WEIGHT_SECTION has {len(values)} numbers, but {fmt} with DIMENSION {n} needs {need}",
            path=path,
            line=int(lines[need]),
        )
    check_memory(48 * need + 8 * n * n, f"the {n:,} x {n:,} EXPLICIT matrix", path)
    r, c, symmetric = _explicit_indices(fmt, n)
    off = r != c
    bad = off & ~np.isfinite(values)
    if bad.any():
        k = int(np.argmax(bad))
        raise WeightError(
            f"{path}:{int(lines[k])}: edge ({r[k] + 1}, {c[k] + 1}) has non-finite weight {values[k]}"
        )
    bad = off & (values < 0)
    if bad.any():
        k = int(np.argmax(bad))
        raise WeightError(
            f"{path}:{int(lines[k])}: edge ({r[k] + 1}, {c[k] + 1}) has negative weight {values[k]:g}"
        )
    bad = off & (values != np.floor(values))
    if bad.any():
        k = int(np.argmax(bad))
        raise GraphFormatError(
            f"edge weight {values[k]!r} of ({r[k] + 1}, {c[k] + 1}) is not an integer",
            path=path,
            line=int(lines[k]),
        )
    bad = off & (values > MAX_DISTANCE)
    if bad.any():
        k = int(np.argmax(bad))
        raise WeightError(
            f"{path}:{int(lines[k])}: edge ({r[k] + 1}, {c[k] + 1}) has weight {values[k]:g},"
            f" beyond {MAX_DISTANCE:,} (2**53, the largest integer a float holds exactly)"
        )
    vals = np.where(off, values, 0).astype(np.int64)
    m = np.zeros((n, n), dtype=np.int64)
    m[r, c] = vals
    if symmetric:
        m[c, r] = vals
    np.fill_diagonal(m, 0)
    return m


def parse_tsplib(path) -> TsplibProblem:
    """Parse a TSPLIB 95 ``.tsp`` or ``.atsp`` file into a :class:`TsplibProblem`.

    Headers may be written ``KEY: value`` or ``KEY : value`` (stray spaces are
    fine); a missing ``EOF`` is fine. Every problem in the file is reported as a
    :class:`~mustpass.errors.GraphFormatError` naming the line (negative,
    non-finite or overflowing weights and distances: :class:`~mustpass.errors.WeightError`).

    Memory: coordinate files cost ``O(n)`` (no distance matrix, see
    :attr:`TsplibProblem.matrix`); sections are checked against ``DIMENSION``
    before anything of that size is allocated.
    """
    path = Path(path)
    text = read_text(path, _READ_FACTOR)
    header, sections = _scan(text, path)
    del text
    n = _dimension(header, path)

    # the first word: si175/si535 say "TSP (M.~Hofmeister)"
    ptype = (header.get("TYPE", ("", 0))[0].upper().split() or [""])[0]
    if not ptype:
        ptype = "ATSP" if path.suffix.lower() == ".atsp" else "TSP"
    if ptype not in ("TSP", "ATSP"):
        raise GraphFormatError(
            f"unsupported TYPE {ptype!r} (supported: TSP, ATSP; use .sttsp for STTSP)",
            path=path,
            line=header["TYPE"][1],
        )
    if "EDGE_WEIGHT_TYPE" not in header:
        raise GraphFormatError("missing EDGE_WEIGHT_TYPE header", path=path)
    ewt, ewt_line = header["EDGE_WEIGHT_TYPE"]
    ewt = ewt.upper()
    ewf = header["EDGE_WEIGHT_FORMAT"][0].upper() if "EDGE_WEIGHT_FORMAT" in header else None
    name = _strip_ext(header["NAME"][0]) if header.get("NAME", ("", 0))[0] else path.stem
    comment = header["COMMENT"][0] if "COMMENT" in header else None

    if ewt == "EXPLICIT":
        dim = 2
    elif ewt in _FUNCTIONS:
        dim = _FUNCTIONS[ewt][0]
    else:
        raise GraphFormatError(
            f"unsupported EDGE_WEIGHT_TYPE {ewt!r}; supported: " + ", ".join(SUPPORTED_EDGE_WEIGHT_TYPES),
            path=path,
            line=ewt_line,
        )
    nct = header.get("NODE_COORD_TYPE", ("", 0))[0].upper()
    if nct == "THREED_COORDS":
        dim = 3

    coords = None
    source = None
    matrix = None
    if "NODE_COORD_SECTION" in sections:
        coords = _coords_section(sections["NODE_COORD_SECTION"], n, dim, path)
        source = "NODE_COORD_SECTION"
    if ewt in _FUNCTIONS:
        if coords is None:
            raise GraphFormatError(f"EDGE_WEIGHT_TYPE {ewt} needs a NODE_COORD_SECTION", path=path)
    else:
        matrix = _explicit_matrix(sections.get("EDGE_WEIGHT_SECTION"), ewf, n, path, header)
        if ptype == "TSP" and not np.array_equal(matrix, matrix.T):
            i, j = (int(a[0]) for a in np.nonzero(matrix != matrix.T))
            raise GraphFormatError(
                f"TYPE TSP but the {ewf} is not symmetric: d({i + 1},{j + 1}) = {matrix[i, j]},"
                f" d({j + 1},{i + 1}) = {matrix[j, i]}",
                path=path,
                line=sections["EDGE_WEIGHT_SECTION"].line,
            )
    if coords is None and "DISPLAY_DATA_SECTION" in sections:
        coords = _coords_section(sections["DISPLAY_DATA_SECTION"], n, 2, path)
        source = "DISPLAY_DATA_SECTION"

    fixed: list[tuple[int, int]] = []
    if "FIXED_EDGES_SECTION" in sections:
        sec = sections["FIXED_EDGES_SECTION"]
        terminated = False
        for ln, toks in sec.rows:
            if toks == ["-1"]:
                terminated = True
                break
            if len(toks) != 2:
                raise GraphFormatError(
                    f"expected 2 node ids per fixed edge, got {len(toks)}", path=path, line=ln
                )
            u, v = (parse_int(t, "node id", path, ln) for t in toks)
            for x in (u, v):
                if not 1 <= x <= n:
                    raise GraphFormatError(f"node id {x} outside 1..{n}", path=path, line=ln)
            fixed.append((u, v))
        if not terminated:
            raise GraphFormatError("FIXED_EDGES_SECTION not ended by -1", path=path, line=sec.end_line)

    if matrix is not None:
        matrix.setflags(write=False)
    if coords is not None:
        coords.setflags(write=False)
    prob = TsplibProblem(
        name=name,
        type=ptype,
        dimension=n,
        edge_weight_type=ewt,
        edge_weight_format=ewf,
        comment=comment,
        coords=coords,
        explicit=matrix,
        coords_source=source,
        fixed_edges=tuple(fixed),
    )
    if matrix is None:
        _check_range(prob, path)
    return prob


def check_candidate(candidate: str, neighbours: int) -> None:
    """Refuse an unknown ``candidate=`` or a ``neighbours=`` that is not a positive int
    (argument errors, not file errors)."""
    if candidate not in CANDIDATES:
        raise ValueError(f"candidate must be one of {', '.join(map(repr, CANDIDATES))}; got {candidate!r}")
    if isinstance(neighbours, bool) or not isinstance(neighbours, int) or neighbours < 1:
        raise ValueError(f"neighbours must be a positive int; got {neighbours!r}")


def problem_to_graph(
    prob: TsplibProblem, weight: str = "weight", *, candidate: str = "complete", neighbours: int = 10
) -> nx.Graph:
    """The graph of a TSPLIB problem: the instance itself, or on request a sparse
    candidate graph.

    Parameters
    ----------
    prob:
        A parsed problem.
    weight:
        The edge attribute that receives the distances.
    candidate:
        ``"complete"`` (default): the complete graph (DiGraph for ATSP; diagonal
        ignored), which *is* the instance: walks and their optima are the file's.
        Built row by row, without a dense matrix, after checking its estimated size
        (``n`` nodes, ``n(n-1)/2`` edges) against the memory ceiling; beyond it a
        :class:`GraphFormatError` names the size, the estimate and the ceiling.

        ``"knn"``: a **different graph** for symmetric problems too large for the
        complete one: each node joined to its ``neighbours`` nearest nodes (by
        coordinates: Euclidean, Manhattan or maximum norm as the type says, chords of
        the sphere for GEO; by the matrix row for EXPLICIT), plus, when those edges
        leave the graph disconnected, a minimum spanning tree of the instance's
        distances. Every edge weighs its exact TSPLIB distance, so a walk on this
        graph is a walk of the instance at the same cost; but an optimal walk on it
        may cost more than the instance's optimum (the shortcut it lacks is not an
        edge). ``G.graph["candidate"]`` records which graph was built.
    neighbours:
        ``k`` for ``candidate="knn"``.

    Example::

        prob = parse_tsplib("pr2392.tsp")
        G = problem_to_graph(prob, candidate="knn", neighbours=8)   # ~11,000 edges
    """
    check_candidate(candidate, neighbours)
    n = prob.dimension
    names = prob.nodes
    G: nx.Graph = nx.DiGraph() if prob.directed else nx.Graph()
    if candidate == "complete":
        edges = n * (n - 1) // (1 if prob.directed else 2)
        check_memory(
            graph_bytes(n, edges),
            f"the complete graph of {prob.name} ({n:,} nodes, {edges:,} edges)",
            hint=f"the ceiling allows complete graphs of about {_largest_complete(prob.directed):,} nodes;"
            " or read it with candidate='knn', a sparse nearest-neighbour graph on which optimal walks"
            " may cost more",
        )
    elif prob.directed:
        raise ValueError(f"candidate='knn' needs a symmetric (TSP) problem; {prob.name} is ATSP")
    _add_nodes(G, prob, names)
    if candidate == "complete":
        cols = np.arange(n, dtype=np.int64)
        for i in range(n):
            js = cols if prob.directed else cols[i + 1 :]
            row = prob.distances(i, js).tolist()
            G.add_edges_from(
                (names[i], names[j], {weight: x}) for j, x in zip(js.tolist(), row) if j != i
            )
    else:
        u, v = _knn_pairs(prob, neighbours)
        w = prob.distances(u, v).tolist()
        G.add_edges_from((names[a], names[b], {weight: x}) for a, b, x in zip(u.tolist(), v.tolist(), w))
        G.graph["neighbours"] = neighbours
    G.graph.update(
        name=prob.name,
        format=prob.type.lower(),
        type=prob.type,
        dimension=n,
        edge_weight_type=prob.edge_weight_type,
        candidate=candidate,
        dropped_self_loops=0,
        merged_duplicates=0,
    )
    if prob.edge_weight_format is not None:
        G.graph["edge_weight_format"] = prob.edge_weight_format
    if prob.comment is not None:
        G.graph["comment"] = prob.comment
    if prob.fixed_edges:
        G.graph["fixed_edges"] = [(str(u), str(v)) for u, v in prob.fixed_edges]
    return G


def _largest_complete(directed: bool) -> int:
    """About the most nodes whose complete graph fits the memory ceiling."""
    per_pair = EDGE_BYTES * (2 if directed else 1)
    return math.isqrt(2 * max_memory() // per_pair)


def _add_nodes(G: nx.Graph, prob: TsplibProblem, names: list[str]) -> None:
    if prob.coords is None:
        G.add_nodes_from(names)
        return
    for name, xy in zip(names, prob.coords.tolist()):
        attrs = {"x": xy[0], "y": xy[1]}
        if len(xy) > 2:
            attrs["z"] = xy[2]
        G.add_node(name, **attrs)


def _knn_pairs(prob: TsplibProblem, k: int) -> tuple[np.ndarray, np.ndarray]:
    """The pairs ``u < v`` of the k-nearest-neighbour graph (plus a minimum spanning
    tree when it is disconnected), sorted."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    n = prob.dimension
    if n <= k + 1:
        u, v = np.triu_indices(n, 1)
        return u.astype(np.int64), v.astype(np.int64)
    if prob.explicit is not None:
        rows = prob.explicit.astype(np.float64)
        np.fill_diagonal(rows, np.inf)
        idx = np.argpartition(rows, k, axis=1)[:, :k]
    else:
        from scipy.spatial import cKDTree

        points, p = _knn_space(prob)
        _, idx = cKDTree(points).query(points, k=k + 1, p=p)
    own = np.broadcast_to(np.arange(n, dtype=np.int64)[:, None], idx.shape)
    keep = idx != own
    a, b = own[keep], idx[keep].astype(np.int64)
    keys = np.unique(np.minimum(a, b) * n + np.maximum(a, b))
    u, v = np.divmod(keys, n)
    graph = coo_matrix((np.ones(len(u)), (u, v)), shape=(n, n))
    if connected_components(graph, directed=False)[0] > 1:
        mu, mv = _mst_pairs(prob)
        keys = np.union1d(keys, np.minimum(mu, mv) * n + np.maximum(mu, mv))
        u, v = np.divmod(keys, n)
    return u, v


def _knn_space(prob: TsplibProblem) -> tuple[np.ndarray, float]:
    """Points and Minkowski ``p`` in which nearest means nearest for the distance type."""
    ewt = prob.edge_weight_type
    fdim = _FUNCTIONS[ewt][0]
    c = np.asarray(prob.coords[:, :fdim])
    if ewt == "GEO":
        lat, lon = _geo_radians(c[:, 0]), _geo_radians(c[:, 1])
        return np.column_stack([np.cos(lat) * np.cos(lon), np.cos(lat) * np.sin(lon), np.sin(lat)]), 2.0
    if ewt.startswith("MAN"):
        return c, 1.0
    if ewt.startswith("MAX"):
        return c, np.inf
    return c, 2.0


def _mst_pairs(prob: TsplibProblem) -> tuple[np.ndarray, np.ndarray]:
    """A minimum spanning tree of the instance's distances (Prim, one row at a time:
    ``O(n^2)`` time, ``O(n)`` memory)."""
    n = prob.dimension
    big = np.iinfo(np.int64).max
    best = np.full(n, big, dtype=np.int64)
    parent = np.zeros(n, dtype=np.int64)
    in_tree = np.zeros(n, dtype=bool)
    cols = np.arange(n, dtype=np.int64)
    us, vs = [], []
    cur = 0
    for _ in range(n - 1):
        in_tree[cur] = True
        d = prob.distances(cur, cols)
        closer = ~in_tree & (d < best)
        best[closer] = d[closer]
        parent[closer] = cur
        cur = int(np.argmin(np.where(in_tree, big, best)))
        us.append(int(parent[cur]))
        vs.append(cur)
    return np.asarray(us, dtype=np.int64), np.asarray(vs, dtype=np.int64)


def read_tsplib_graph(
    path, *, weight: str = "weight", candidate: str = "complete", neighbours: int = 10
) -> nx.Graph:
    """:func:`parse_tsplib` then :func:`problem_to_graph`."""
    check_candidate(candidate, neighbours)
    return problem_to_graph(parse_tsplib(path), weight=weight, candidate=candidate, neighbours=neighbours)


# --------------------------------------------------------------------------------------
# Steiner TSP (.sttsp)
# --------------------------------------------------------------------------------------


def _until_minus_one(sec: _Section, path: Path) -> tuple[list[tuple[int, list[str]]], int]:
    """Rows before the ``-1`` ending ``sec``; data after the ``-1`` is an error."""
    for k, (ln, toks) in enumerate(sec.rows):
        if toks and toks[-1] == "-1" and (len(toks) == 1 or sec.name == "REQUIRED_NODES_SECTION"):
            rows = sec.rows[:k]
            if len(toks) > 1:
                rows = rows + [(ln, toks[:-1])]
            if k + 1 < len(sec.rows):
                extra_ln = sec.rows[k + 1][0]
                raise GraphFormatError(
                    f"unexpected data after the -1 that ends {sec.name}", path=path, line=extra_ln
                )
            return rows, ln
    raise GraphFormatError(
        f"{sec.name} not ended by -1 (file truncated?)", path=path, line=sec.end_line
    )


def read_sttsp(path, *, weight: str = "weight", duplicates: str = "min") -> nx.Graph:
    """Read a Steiner TSP instance (LKH-3's ``.sttsp``) as an undirected graph.

    The file has a TSPLIB-like header (``NAME``, ``TYPE: STTSP``, ``DIMENSION``,
    ``EDGE_DATA_FORMAT: EDGE_LIST``), an ``EDGE_DATA_SECTION`` of ``u v w`` lines
    ended by ``-1`` and a ``REQUIRED_NODES_SECTION`` ended by ``-1``. Nodes
    ``"1"`` .. ``"DIMENSION"`` are all added, isolated ones too;
    ``G.graph["required"]`` lists the required nodes in file order.

    Duplicate edges: some instances (the rome99 ones) list a node pair twice with
    different weights. ``duplicates="min"`` (default) keeps the cheapest weight;
    ``duplicates="first"`` keeps the first listed, which is LKH-3's rule. The two
    rules give different optima on rome99 (10 %: 605007 cheapest vs 605047 first;
    15 %: 769229 vs 769236). ``G.graph["merged_duplicates"]`` counts the dropped
    lines and ``G.graph["duplicates"]`` records the rule used.
    """
    check_duplicates_rule(duplicates)
    path = Path(path)
    text = read_text(path, _READ_FACTOR)
    header, sections = _scan(text, path)
    del text
    n = _dimension(header, path)
    ptype = header.get("TYPE", ("STTSP", 0))[0].upper()
    if ptype not in ("STTSP", "STSP"):
        raise GraphFormatError(f"TYPE {ptype!r} is not STTSP", path=path, line=header["TYPE"][1])
    fmt = header.get("EDGE_DATA_FORMAT", ("EDGE_LIST", 0))
    if fmt[0].upper() != "EDGE_LIST":
        raise GraphFormatError(
            f"unsupported EDGE_DATA_FORMAT {fmt[0]!r} (only EDGE_LIST)", path=path, line=fmt[1]
        )
    if "EDGE_DATA_SECTION" not in sections:
        raise GraphFormatError("no EDGE_DATA_SECTION", path=path)

    rows, _ = _until_minus_one(sections["EDGE_DATA_SECTION"], path)
    check_memory(
        graph_bytes(n, len(rows)), f"a graph of {n:,} nodes (DIMENSION)", path, header["DIMENSION"][1]
    )
    names = [str(i) for i in range(1, n + 1)]
    G = nx.Graph()
    G.add_nodes_from(names)
    acc = EdgeAccumulator(False, duplicates, weight, path)
    for ln, toks in rows:
        if len(toks) != 3:
            raise GraphFormatError(f"expected 3 numbers per edge, got {len(toks)}", path=path, line=ln)
        u = parse_int(toks[0], "node id", path, ln)
        v = parse_int(toks[1], "node id", path, ln)
        for x in (u, v):
            if not 1 <= x <= n:
                raise GraphFormatError(f"node id {x} outside 1..{n}", path=path, line=ln)
        w = parse_number(toks[2], "edge weight", path, ln)
        acc.add(names[u - 1], names[v - 1], w, ln)

    if "REQUIRED_NODES_SECTION" not in sections:
        raise GraphFormatError("no REQUIRED_NODES_SECTION", path=path)
    rows, _ = _until_minus_one(sections["REQUIRED_NODES_SECTION"], path)
    required: dict[str, None] = {}
    for ln, toks in rows:
        for t in toks:
            r = parse_int(t, "required node", path, ln)
            if not 1 <= r <= n:
                raise GraphFormatError(f"required node {r} outside 1..{n}", path=path, line=ln)
            required[names[r - 1]] = None
    acc.fill(G)
    name = header.get("NAME", ("", 0))[0]
    G.graph.update(
        name=_strip_ext(name) if name else path.stem,
        format="sttsp",
        dimension=n,
        required=list(required),
        duplicates=duplicates,
    )
    if "COMMENT" in header:
        G.graph["comment"] = header["COMMENT"][0]
    return G
