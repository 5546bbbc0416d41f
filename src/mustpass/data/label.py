"""Labelling (paper, section 5.2): solve every generated instance, resumably, in parallel.

Shards
------
Labels are appended, as they complete, to ``DIR/labels/shard-<time_ns>-<pid>-<uuid>.jsonl``:
one JSON object per instance and line, ``id, status, cost, lower_bound, path, nodes,
backtracks, time_s, solver`` (as the solution reports it, ``auto:dp`` for instance),
``requested_solver, solver_options, time_limit, message``. Every run opens a new
shard and never touches an old one; a chunk of results is written, flushed and
``fsync``-ed before the next is taken, so a kill loses at most the chunks in flight.

Resume semantics
----------------
:func:`read_labels` reads every shard in name (= creation) order. A last line
without its newline is a torn write from a killed run and is ignored (its instance
is simply labelled again); any other unreadable line is corruption and is refused.
If an id ever appears twice, the first occurrence is kept and the duplicates are
counted and reported. A run labels exactly the instances with no kept label, so
repeated runs after kills label every instance once. A lock (``labels/.lock``,
``flock``) refuses a second concurrent run on the same directory; the kernel drops
it when its holder dies, even by ``kill -9``. A run must use the same solver, time
limit and options as the labels already there (mixing would make Table 1 and the
dataset ambiguous). An instance the solver refuses with a
:class:`~mustpass.errors.MustpassError` (beyond its reach, say) is labelled
``status: "error"`` with the message, and not retried: such refusals are
deterministic.

Parallelism
-----------
Instances are cut into chunks. ``workers=1`` solves them in the calling process;
more workers use a :func:`mustpass._parallel.bounded_map` (``spawn``
start method: the parent may hold threads of OR-Tools, tqdm or Dask, which ``fork``
does not survive reliably; a script that calls :func:`label_directory` therefore
needs the usual ``if __name__ == "__main__":`` guard). Each worker compiles the
graph once. With ``scheduler="tcp://HOST:PORT"`` the chunks are submitted to an
existing Dask distributed cluster instead (the graph is scattered to every worker
once; workers need mustpass installed); the client process still writes the shards,
so resume works the same way.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import sys
import time
import uuid
from collections import Counter
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator, Sequence

import networkx as nx

from mustpass._parallel import bounded_map
from mustpass._tables import markdown_table
from mustpass.api import solve
from mustpass.data.generate import DatasetDirectory, DatasetError, load_directory
from mustpass.errors import MustpassError, SolverError

__all__ = ["label_directory", "read_labels", "Labels", "LabelSummary", "Table1", "table1", "write_table1"]

_REQUIRED = ("id", "status", "cost", "path", "nodes", "backtracks", "time_s", "solver",
             "requested_solver", "solver_options", "time_limit")
_STATUSES = ("optimal", "feasible", "infeasible", "unknown", "error")

# --------------------------------------------------------------------------------------
# worker side
# --------------------------------------------------------------------------------------

_GRAPHS: dict[str, Any] = {}  # graph hash -> CompiledGraph, one per worker process


def _init_worker(graph: nx.Graph, digest: str) -> None:
    from mustpass.graph import compile_graph

    _GRAPHS.clear()
    _GRAPHS[digest] = compile_graph(graph)


def _json_limit(time_limit: float | None) -> float | str | None:
    """``time_limit`` as recorded: strict JSON has no infinity, so no limit is ``"inf"``."""
    return "inf" if time_limit is not None and math.isinf(time_limit) else time_limit


def _label_chunk(graph: nx.Graph | None, digest: str, chunk: Sequence[tuple[str, str, str, list[str]]],
                 solver: str, time_limit: float | None, options: dict[str, Any]) -> list[dict[str, Any]]:
    """Solve ``chunk`` of ``(id, s, d, M)``; runs in a worker (local process or Dask)."""

    if digest not in _GRAPHS:
        if graph is None:
            raise RuntimeError("worker was started without the graph")
        _init_worker(graph, digest)
    cg = _GRAPHS[digest]
    out = []
    for iid, s, d, M in chunk:
        rec: dict[str, Any] = {"id": iid}
        try:
            sol = solve(cg, s, d, M, solver=solver, time_limit=time_limit, **options)
        except MustpassError as exc:  # e.g. beyond the solver's reach: a label, not a crash
            rec.update(status="error", cost=None, lower_bound=None, path=[], nodes=0, backtracks=0,
                       time_s=0.0, solver=solver, message=str(exc))
        else:
            js = sol.to_dict()
            rec.update(status=js["status"], cost=js["cost"], lower_bound=js["lower_bound"], path=js["path"],
                       nodes=int(sol.stats.nodes), backtracks=int(sol.stats.backtracks),
                       time_s=float(sol.stats.time_s), solver=sol.solver, message=sol.message)
        rec.update(requested_solver=solver, solver_options=options, time_limit=_json_limit(time_limit))
        out.append(rec)
    return out


# --------------------------------------------------------------------------------------
# reading shards
# --------------------------------------------------------------------------------------


@dataclass
class Labels:
    """Every kept label of a directory (see :func:`read_labels`).

    Attributes
    ----------
    by_id:
        Instance id -> label object (the first occurrence), in shard order.
    duplicates:
        Ids that appeared more than once (later copies dropped), in order seen.
    torn:
        Torn last lines ignored (one per killed run at most).
    shards:
        The shard files read.
    """

    by_id: dict[str, dict[str, Any]]
    duplicates: list[str] = field(default_factory=list)
    torn: int = 0
    shards: list[Path] = field(default_factory=list)


def _shards(labels_dir: Path) -> list[Path]:
    return sorted(labels_dir.glob("shard-*.jsonl")) if labels_dir.is_dir() else []


def read_labels(directory: str | os.PathLike[str] | DatasetDirectory) -> Labels:
    """Read the label shards of a dataset directory (resume rules in the module doc).

    Raises
    ------
    DatasetError
        A shard line other than a torn last one is not a label object, or a label
        names an id that is not among the directory's instances.
    """
    dd = directory if isinstance(directory, DatasetDirectory) else load_directory(directory)
    known = {r.id for r in dd.instances}
    out = Labels({})
    for shard in _shards(dd.labels_dir):
        out.shards.append(shard)
        data = shard.read_bytes()
        lines = data.split(b"\n")
        if lines and lines[-1] != b"":  # no final newline: a write cut by a kill
            out.torn += 1
        for lineno, raw in enumerate(lines[:-1], 1):
            if not raw.strip():
                continue
            where = f"{shard}:{lineno}"
            try:
                rec = json.loads(raw.decode("utf-8"))
            except (UnicodeDecodeError, json.JSONDecodeError):
                raise DatasetError(f"{where}: corrupt label line (not JSON)") from None
            if not isinstance(rec, dict) or any(k not in rec for k in _REQUIRED):
                raise DatasetError(f"{where}: not a label object (needs {', '.join(_REQUIRED)})")
            if rec["status"] not in _STATUSES:
                raise DatasetError(f"{where}: unknown status {rec['status']!r}")
            iid = rec["id"]
            if iid not in known:
                raise DatasetError(f"{where}: label for id {iid!r}, which is not an instance of "
                                   f"{dd.path} (labels of another directory?)")
            if iid in out.by_id:
                out.duplicates.append(iid)
                continue
            out.by_id[iid] = rec
    return out


# --------------------------------------------------------------------------------------
# Table 1
# --------------------------------------------------------------------------------------


@dataclass
class Table1:
    """The paper's Table 1 for one directory: per cardinality, generated and solved counts.

    Attributes
    ----------
    graph_id:
        From the manifest.
    cardinalities:
        Column order (the generator's).
    generated, labelled, optimal:
        Counts per cardinality.
    statuses:
        Per cardinality, a count per status.
    """

    graph_id: str
    cardinalities: list[int]
    generated: dict[int, int]
    labelled: dict[int, int]
    optimal: dict[int, int]
    statuses: dict[int, dict[str, int]]

    def _rows(self) -> list[tuple[str, dict[int, int]]]:
        rows = [("generated", self.generated)]
        if self.labelled != self.generated:
            rows.append(("labelled", self.labelled))
        rows.append(("optimally solved", self.optimal))
        return rows

    def to_markdown(self) -> str:
        """A Markdown table in the paper's shape (a ``labelled`` row while incomplete)."""
        head = ["mandatory waypoints #", *map(str, self.cardinalities), "total"]
        body = [[name, *(row.get(c, 0) for c in self.cardinalities), sum(row.values())]
                for name, row in self._rows()]
        table = markdown_table(head, body, align=["l", *["r"] * (len(head) - 1)])
        return f"Instances of {self.graph_id}\n\n{table}\n"

    def to_csv(self) -> str:
        """One row per cardinality (and a ``total`` row): counts of every status."""
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(["cardinality", "generated", "labelled", "optimal", *_STATUSES[1:]])
        for c in [*self.cardinalities, "total"]:
            if c == "total":
                g, la, o = (sum(x.values()) for x in (self.generated, self.labelled, self.optimal))
                st = Counter()
                for v in self.statuses.values():
                    st.update(v)
            else:
                g, la, o, st = self.generated.get(c, 0), self.labelled.get(c, 0), self.optimal.get(c, 0), \
                    self.statuses.get(c, {})
            w.writerow([c, g, la, o, *(st.get(s, 0) for s in _STATUSES[1:])])
        return buf.getvalue()


def table1(directory: str | os.PathLike[str] | DatasetDirectory, labels: Labels | None = None) -> Table1:
    """Table 1 of a directory from its instances and labels."""
    dd = directory if isinstance(directory, DatasetDirectory) else load_directory(directory)
    labels = labels if labels is not None else read_labels(dd)
    cards = [int(c) for c in dd.manifest.get("generator", {}).get("cardinalities", [])]
    for r in dd.instances:
        if r.cardinality not in cards:
            cards.append(r.cardinality)
    gen: Counter[int] = Counter()
    lab: Counter[int] = Counter()
    opt: Counter[int] = Counter()
    st: dict[int, Counter[str]] = {c: Counter() for c in cards}
    for r in dd.instances:
        gen[r.cardinality] += 1
        rec = labels.by_id.get(r.id)
        if rec is not None:
            lab[r.cardinality] += 1
            st[r.cardinality][rec["status"]] += 1
            opt[r.cardinality] += rec["status"] == "optimal"
    return Table1(str(dd.manifest.get("graph_id", "")), cards, {c: gen[c] for c in cards},
                  {c: lab[c] for c in cards}, {c: opt[c] for c in cards}, {c: dict(st[c]) for c in cards})


def write_table1(directory: str | os.PathLike[str] | DatasetDirectory, labels: Labels | None = None) -> Table1:
    """Write ``DIR/table1.md`` and ``DIR/table1.csv``; returns the table."""
    dd = directory if isinstance(directory, DatasetDirectory) else load_directory(directory)
    t = table1(dd, labels)
    (dd.path / "table1.md").write_text(t.to_markdown(), encoding="utf-8")
    (dd.path / "table1.csv").write_text(t.to_csv(), encoding="utf-8")
    return t


# --------------------------------------------------------------------------------------
# the driver
# --------------------------------------------------------------------------------------


@dataclass
class LabelSummary:
    """What one :func:`label_directory` call did.

    Attributes
    ----------
    total:
        Instances in the directory.
    already:
        Labelled before this run (kept labels).
    labelled:
        Labelled by this run.
    duplicates:
        Duplicate ids found in the shards (first kept), reported, not fatal.
    torn:
        Torn last lines ignored.
    statuses:
        Count per status over all kept labels after the run.
    elapsed_s:
        Wall time of the run.
    shard:
        The shard this run wrote (``None`` when nothing was left to do).
    table:
        Table 1 after the run (also written as ``table1.md`` and ``table1.csv``).
    """

    directory: Path
    total: int
    already: int
    labelled: int
    duplicates: int
    torn: int
    statuses: dict[str, int]
    elapsed_s: float
    shard: Path | None
    table: Table1

    @property
    def throughput(self) -> float:
        """Instances labelled per second by this run."""
        return self.labelled / self.elapsed_s if self.elapsed_s > 0 else math.nan


class _ShardWriter:
    """Append-only JSON-lines shard, created on first write, fsync-ed per batch."""

    def __init__(self, labels_dir: Path) -> None:
        self.dir = labels_dir
        self.path: Path | None = None
        self._f: io.TextIOWrapper | None = None

    def write(self, recs: Sequence[dict[str, Any]]) -> None:
        if self._f is None:
            name = f"shard-{time.time_ns():020d}-{os.getpid()}-{uuid.uuid4().hex[:8]}.jsonl"
            self.path = self.dir / name
            self._f = open(self.path, "x", encoding="utf-8")
            _fsync_dir(self.dir)
        self._f.write("".join(json.dumps(r, separators=(",", ":")) + "\n" for r in recs))
        self._f.flush()
        os.fsync(self._f.fileno())

    def close(self) -> None:
        if self._f is not None:
            self._f.close()
            self._f = None


def _fsync_dir(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:  # pragma: no cover - platforms without directory fds
        return
    try:
        os.fsync(fd)
    except OSError:  # pragma: no cover
        pass
    finally:
        os.close(fd)


@contextmanager
def _lock(labels_dir: Path) -> Iterator[None]:
    try:
        import fcntl
    except ImportError:  # pragma: no cover - Windows: no lock
        yield
        return
    f = open(labels_dir / ".lock", "a+")
    try:
        try:
            fcntl.flock(f.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise DatasetError(f"another labelling run holds {labels_dir / '.lock'}; "
                               "wait for it or stop it first") from None
        yield
    finally:
        f.close()


def _check_solver(solver: str, time_limit: float | None, options: dict[str, Any]) -> float | None:
    from mustpass.solvers.registry import get_solver

    if not isinstance(solver, str):
        raise SolverError(f"solver must be a name, got {solver!r}")
    if solver != "auto":
        from mustpass.api import check_options

        check_options(get_solver(solver), options)
    try:
        json.dumps(options)
    except (TypeError, ValueError):
        raise DatasetError("solver options must be JSON values (they are recorded with each label)") from None
    from mustpass.api import check_time_limit

    return check_time_limit(time_limit)


def _check_same_run(labels: Labels, solver: str, time_limit: float | None, options: dict[str, Any]) -> None:
    # every run is checked the same way, so the first label stands for all of them
    rec = next(iter(labels.by_id.values()), None)
    if rec is None:
        return
    theirs = (rec["requested_solver"], rec["time_limit"], rec["solver_options"])
    if theirs != (solver, _json_limit(time_limit), options):
        raise DatasetError(
            f"the directory already has labels from solver {theirs[0]!r}, time_limit {theirs[1]!r}, "
            f"options {theirs[2]!r}; this run asks for {solver!r}, {time_limit!r}, {options!r} "
            "(use the same settings to resume, or a fresh directory)")


def _chunks(items: list[Any], size: int) -> list[list[Any]]:
    return [items[i:i + size] for i in range(0, len(items), size)]


def label_directory(
    directory: str | os.PathLike[str],
    *,
    solver: str = "paper",
    time_limit: float | None = 3.0,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: bool = True,
    chunksize: int | None = None,
    **solver_options: Any,
) -> LabelSummary:
    """Solve every unlabelled instance of a dataset directory and write Table 1.

    Parameters
    ----------
    directory:
        A directory made by :func:`~mustpass.data.generate_directory`.
    solver, time_limit, **solver_options:
        Passed to :func:`mustpass.solve` per instance (the paper: ``paper``, 3 s).
        ``time_limit=None`` means the solver's default. Options must be JSON values.
    workers:
        Local worker processes (default ``os.cpu_count()``; ``1`` solves in this
        process). Ignored with ``scheduler``.
    scheduler:
        ``"tcp://HOST:PORT"`` of a running Dask distributed scheduler: solve there.
    progress:
        Show a tqdm bar on stderr (counts, optimal share, ETA).
    chunksize:
        Instances per task (default: about 8 tasks per worker, 1 to 32 instances).

    Returns
    -------
    LabelSummary
        Counts, the shard written, and :class:`Table1` (printed by the CLI).

    Raises
    ------
    DatasetError
        Malformed or foreign directory, corrupt shards, labels of other settings,
        a concurrent run, an unreachable scheduler.
    SolverError
        Unknown solver or option, bad time limit.

    Notes
    -----
    Resume semantics and the shard format are in the module docstring: a run killed
    at any point, even by ``kill -9``, is resumed by calling this again, and every
    instance ends up labelled exactly once.
    """
    t0 = time.perf_counter()
    options = dict(solver_options)
    time_limit = _check_solver(solver, time_limit, options)
    nworkers = 0  # with a scheduler, the cluster decides
    if scheduler is None:
        nworkers = (os.cpu_count() or 1) if workers is None else workers
        if isinstance(nworkers, bool) or not isinstance(nworkers, int) or nworkers < 1:
            raise DatasetError(f"workers must be an integer >= 1, got {workers!r}")
    elif not isinstance(scheduler, str) or "://" not in scheduler:
        raise DatasetError(f"scheduler must be an address like tcp://HOST:PORT, got {scheduler!r}")
    if chunksize is not None and (isinstance(chunksize, bool) or not isinstance(chunksize, int) or chunksize < 1):
        raise DatasetError(f"chunksize must be an integer >= 1, got {chunksize!r}")
    dd = load_directory(directory)
    dd.labels_dir.mkdir(exist_ok=True)
    writer = _ShardWriter(dd.labels_dir)
    with _lock(dd.labels_dir):
        before = read_labels(dd)
        _check_same_run(before, solver, time_limit, options)
        if before.duplicates and progress:
            print(f"mustpass: {len(before.duplicates)} duplicate label(s) in {dd.labels_dir} "
                  "(first kept)", file=sys.stderr)
        pending = [(r.id, r.start, r.end, list(r.mandatory)) for r in dd.instances if r.id not in before.by_id]
        statuses = Counter(rec["status"] for rec in before.by_id.values())
        done_now = 0
        if pending:
            par = nworkers if scheduler is None else 4
            size = chunksize or max(1, min(32, math.ceil(len(pending) / (8 * par))))
            chunks = _chunks(pending, size)
            bar = _bar(progress, len(dd.instances), len(before.by_id), statuses)
            results: Iterator[list[dict[str, Any]]] = iter(())
            try:
                if scheduler is not None:
                    results = _run_dask(scheduler, dd, chunks, solver, time_limit, options)
                elif nworkers == 1:
                    results = (_label_chunk(dd.graph, dd.graph_hash, ch, solver, time_limit, options)
                               for ch in chunks)
                else:
                    results = _run_local(min(nworkers, len(chunks)), dd, chunks, solver, time_limit, options)
                for recs in results:
                    writer.write(recs)
                    done_now += len(recs)
                    statuses.update(rec["status"] for rec in recs)
                    if bar is not None:
                        bar.update(len(recs))
                        _postfix(bar, statuses)
            finally:
                getattr(results, "close", lambda: None)()  # stop the pool / cluster work now
                writer.close()
                if bar is not None:
                    bar.close()
        after = read_labels(dd)
    t = write_table1(dd, after)
    return LabelSummary(dd.path, len(dd.instances), len(before.by_id), done_now, len(after.duplicates),
                        after.torn, dict(Counter(rec["status"] for rec in after.by_id.values())),
                        time.perf_counter() - t0, writer.path, t)


def _bar(progress: bool, total: int, initial: int, statuses: Counter[str]) -> Any:
    if not progress:
        return None
    from tqdm.auto import tqdm

    bar = tqdm(total=total, initial=initial, unit="inst", desc="labelling", file=sys.stderr,
               dynamic_ncols=True, smoothing=0.05)
    _postfix(bar, statuses)
    return bar


def _postfix(bar: Any, statuses: Counter[str]) -> None:
    n = sum(statuses.values())
    if n:
        bar.set_postfix_str(f"optimal {statuses['optimal']}/{n} ({statuses['optimal'] / n:.0%})", refresh=False)


def _run_local(nworkers: int, dd: DatasetDirectory, chunks: list[list[Any]], solver: str,
               time_limit: float | None, options: dict[str, Any]) -> Iterator[list[dict[str, Any]]]:
    # a bounded window in flight: an interrupt leaves little work behind, and the
    # workers exit by themselves if this process is killed
    return bounded_map(_label_one_chunk, chunks, nworkers, args=(dd.graph_hash, solver, time_limit, options),
                       initializer=_init_worker, initargs=(dd.graph, dd.graph_hash))


def _label_one_chunk(chunk: list[Any], digest: str, solver: str, time_limit: float | None,
                     options: dict[str, Any]) -> list[dict[str, Any]]:
    return _label_chunk(None, digest, chunk, solver, time_limit, options)


#: Seconds to reach a Dask scheduler before giving up (a refused port fails at once,
#: an unreachable host within this time).
SCHEDULER_TIMEOUT_S = 5


def _probe_scheduler(address: str) -> None:
    """A refused or unreachable ``tcp://HOST:PORT`` fails here at once, not after the
    Dask client's own retries."""
    import socket
    from urllib.parse import urlsplit

    parts = urlsplit(address if "://" in address else f"tcp://{address}")
    if parts.scheme != "tcp" or not parts.hostname or parts.port is None:
        return  # another transport: Dask says what is wrong with it
    try:
        with socket.create_connection((parts.hostname, parts.port), timeout=SCHEDULER_TIMEOUT_S):
            pass
    except OSError as exc:
        raise DatasetError(f"cannot reach the Dask scheduler at {address}: {exc.strerror or exc}") from None


def _run_dask(address: str, dd: DatasetDirectory, chunks: list[list[Any]], solver: str,
              time_limit: float | None, options: dict[str, Any]) -> Iterator[list[dict[str, Any]]]:
    try:
        from distributed import Client, as_completed
    except ImportError:  # pragma: no cover - a dependency of mustpass
        raise DatasetError("scheduler= needs the 'distributed' package (pip install 'dask[distributed]')") from None
    _probe_scheduler(address)
    try:
        client = Client(address, timeout=SCHEDULER_TIMEOUT_S, set_as_default=False)
    except (OSError, TimeoutError) as exc:
        raise DatasetError(f"cannot reach the Dask scheduler at {address}: {exc}") from None
    try:
        graph = client.scatter(dd.graph, broadcast=True, hash=False)
        futs = [client.submit(_label_chunk, graph, dd.graph_hash, ch, solver, time_limit, options, pure=False)
                for ch in chunks]
        try:
            for fut in as_completed(futs, loop=client.loop):
                yield fut.result()
        finally:
            client.cancel(futs)
    finally:
        client.close()
