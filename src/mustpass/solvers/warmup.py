"""One-off start-up costs of the solvers: paid up front, or kept inside the deadline.

A process's first solve pays costs that later solves do not:

* **numba's kernels** (``dp``'s sweep, ``bnb``, the heuristics, ``ilp``'s separation).
  Loading them from numba's on-disk cache costs 0.3-0.6 s for the first kernel of a
  process and 20-50 ms for each further one (a first compilation, without a cache,
  takes seconds). Each module loads its own kernels when it is imported
  (:func:`load_kernels`): ``mustpass solve --solver NAME`` imports the solver before
  the clock starts, and :func:`warm_up` reports what each module paid
  (:data:`KERNEL_LOAD_S`). ``dp`` needs no kernel up to 6 mandatory nodes (every
  order costed with numpy) and imports :mod:`mustpass.solvers.dp_kernel` beyond;
  ``auto`` imports only the solver it picks.
* **the backends**: OR-Tools CP-SAT (about 2 s to import on the 2-core reference
  machine), OR-Tools' original CP solver (about 0.3 s) and HiGHS (about 0.5 s). They
  are too slow to import with the solver modules (a service imports them all), so an
  engine gets its backend from :func:`backend`, which imports it
  in a background thread and waits at most for the time the engine can spare: a
  backend not loaded by then is not entered, the engine returns its heuristic walk,
  and the import completes in the background for the next call (under a limit too
  short for the import, it is not started: :data:`IMPORT_S`).
* **first use** of a backend (a first model, HiGHS's banner, CP-SAT's first solve):
  small, and inside the deadline, which every engine checks between its phases.

:func:`warm_up` pays all of these now, for a process that will solve under short
limits: a service before its first request, a benchmark before its clock starts.
"""

from __future__ import annotations

import atexit
import importlib
import math
import sys
import threading
import time
from types import ModuleType
from typing import TYPE_CHECKING, Any, Callable

from mustpass.solvers.result import SolverResult, Status

if TYPE_CHECKING:
    from mustpass.problem import Instance

__all__ = ["warm_up", "backend", "run_until", "load_kernels", "walk_result", "BACKENDS", "KERNEL_LOAD_S",
           "REPORT_MARGIN", "IMPORT_GUARD", "IMPORT_S"]

#: The module each backend-driven solver imports on first use.
BACKENDS: dict[str, str] = {
    "cpsat": "ortools.sat.python.cp_model",
    "paper": "ortools.constraint_solver.pywrapcp",
    "ilp": "highspy",
}

#: Seconds each module spent loading its numba kernels when it was imported.
KERNEL_LOAD_S: dict[str, float] = {}

#: Seconds an engine keeps back from its backend for reporting: reading the backend's
#: answer, building the result, and the driver's expansion and check of the walk.
REPORT_MARGIN = 0.01


def walk_result(inst: Instance, order: list[int] | None, message: str, **fields: Any) -> SolverResult:
    """An engine's result when its deadline stops it with ``order`` (a terminal
    order, typically the heuristic's) as its best walk: ``feasible`` with that walk,
    or ``unknown`` when there is none or it cannot be walked. ``fields`` go to
    :class:`~mustpass.solvers.result.SolverResult` (``lower_bound``, counters, ``extra``)."""
    cost = inst.closure.order_cost(order) if order else math.inf
    if not math.isfinite(cost):
        return SolverResult(Status.UNKNOWN, message=message, **fields)
    return SolverResult(Status.FEASIBLE, order=list(order), cost=cost, message=message, **fields)


def load_kernels(owner: str, warm: Callable[[], object]) -> None:
    """Run ``warm`` (calls of ``owner``'s numba kernels on tiny inputs of the types the
    engine passes) and record its seconds in :data:`KERNEL_LOAD_S`."""
    t = time.perf_counter()
    warm()
    KERNEL_LOAD_S[owner] = time.perf_counter() - t


class _Job:
    """``fn()`` in a daemon thread: ``done`` is set when it returns or raises."""

    def __init__(self, fn: Callable[[], Any], name: str) -> None:
        self.fn = fn
        self.done = threading.Event()
        self.value: Any = None
        self.error: BaseException | None = None
        with _jobs_lock:
            _jobs[:] = [j for j in _jobs if not j.done.is_set()]
            _jobs.append(self)
        threading.Thread(target=self._run, name=name, daemon=True).start()

    def _run(self) -> None:
        try:
            self.value = self.fn()
        except BaseException as e:  # noqa: BLE001 - handed to the waiting engine
            self.error = e
        finally:
            self.done.set()

    def wait(self, seconds: float | None) -> bool:
        """Whether it finished within ``seconds``; its error, if any, is raised here."""
        if not self.done.wait(None if seconds is None else max(0.0, seconds)):
            return False
        if self.error is not None:
            raise self.error
        return True


_jobs: list[_Job] = []  # started and, until they finish, waited for at exit
_jobs_lock = threading.RLock()
_loads: dict[str, _Job] = {}


@atexit.register
def _finish_jobs() -> None:
    """At exit, let the imports and solves still running in the background finish (at
    most 10 s each): a process must not tear down a C++ library that a thread is
    initialising or running."""
    for job in list(_jobs):
        job.done.wait(10.0)


def run_until(fn: Callable[[], Any], seconds: float | None, name: str = "mustpass-solve") -> tuple[bool, Any]:
    """``(True, fn())``, or ``(False, None)`` when ``fn`` has not returned within
    ``seconds`` (``None``: no limit; ``fn`` then runs in this thread).

    Under a limit ``fn`` runs in a thread of its own, for a backend call that may not
    look at its clock for a while (a presolve, a first factorisation) and releases
    the GIL: the engine stops waiting on time, tells the backend to stop, and returns
    its incumbent; the call left behind ends in the background and must not be read.
    """
    if seconds is None:
        return True, fn()
    job = _Job(fn, name)
    return (True, job.value) if job.wait(seconds) else (False, None)


def _loaded(name: str) -> ModuleType | None:
    """``sys.modules[name]`` when its import has completed."""
    mod = sys.modules.get(name)
    if mod is None or getattr(getattr(mod, "__spec__", None), "_initializing", False):
        return None
    return mod


#: Seconds before the end of its ``wait`` that :func:`backend` stops waiting. An
#: import left running holds the GIL in long stretches (native library
#: initialisation), which delays the rest of the call: cpsat under a 0.3 s limit on
#: 60 terminals returned after 0.43-0.48 s while OR-Tools loaded behind it. A backend
#: that arrives in the last :data:`IMPORT_GUARD` seconds would have too little time
#: to be of use anyway.
IMPORT_GUARD = 0.15

#: The least ``wait`` (beyond :data:`IMPORT_GUARD`) for which :func:`backend` starts an
#: import: about what it takes with the library's files in the page cache (cold:
#: CP-SAT 2.1 s, HiGHS 0.5 s, the CP solver 0.3 s on the 2-core machine); an import
#: that cannot finish would only slow the rest of the call.
IMPORT_S: dict[str, float] = {
    "ortools.sat.python.cp_model": 0.4,
    "ortools.constraint_solver.pywrapcp": 0.05,
    "highspy": 0.05,
}


def backend(name: str, wait: float | None = None) -> ModuleType | None:
    """Module ``name``, imported in a background thread; ``None`` when it is not
    loaded within ``wait`` seconds (``None``: wait as long as it takes).

    The waiting stops :data:`IMPORT_GUARD` seconds early, and a module not yet
    imported is not started on with less than :data:`IMPORT_S` to wait beyond that:
    :func:`warm_up` loads it up front. An import that is started goes on after a
    ``None``, so a later call finds the module. An import that fails (the package is
    not installed) raises here, in the engine's thread.
    """
    mod = _loaded(name)
    if mod is not None:
        return mod
    with _jobs_lock:
        job = _loads.get(name)
        if job is None:
            if wait is not None and wait < IMPORT_GUARD + IMPORT_S.get(name, 0.0):
                return None
            job = _loads[name] = _Job(lambda: importlib.import_module(name), f"mustpass-import-{name}")
    return job.value if job.wait(None if wait is None else wait - IMPORT_GUARD) else None


def warm_up(*solvers: str) -> dict[str, float]:
    """Pay the one-off costs of ``solvers`` now (default: every built-in solver).

    For each solver: its module is imported (numba kernels included), then it
    solves a 10-node instance (seven mandatory nodes) once without a time limit, which imports its backend
    and makes a first model. Returns the seconds each solver took; a second call
    costs next to nothing.

    Examples
    --------
    >>> from mustpass.solvers.warmup import warm_up
    >>> costs = warm_up("dp", "bnb")
    >>> sorted(costs)
    ['bnb', 'dp']
    """
    import networkx as nx

    import mustpass
    from mustpass.solvers.registry import BUILTIN, get_solver

    G = nx.cycle_graph(10)
    nx.set_edge_attributes(G, 1, "weight")
    G.add_edge(0, 5, weight=2)
    out: dict[str, float] = {}
    for name in solvers or tuple(BUILTIN):
        t = time.perf_counter()
        get_solver(name)
        # seven mandatory nodes: beyond dp.SMALL_K, so dp's sweep kernel is loaded too
        mustpass.solve(G, 0, 9, [1, 2, 3, 4, 6, 7, 8], solver=name, time_limit=math.inf)
        out[name] = time.perf_counter() - t
    return out
