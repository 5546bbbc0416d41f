"""Solver backends imported in the background, and backend calls bounded by a deadline.

OR-Tools CP-SAT (about 2 s to import on the 2-core reference machine), OR-Tools'
original CP solver (about 0.3 s) and HiGHS (about 0.5 s) are too slow to import with
the solver modules (a service imports them all), so an engine gets its backend from
:func:`backend`, which imports it in a background thread and waits at most for the
time the engine can spare: a backend not loaded by then is not entered, the engine
returns its heuristic walk, and the import completes in the background for the next
call (under a limit too short for the import, it is not started: :data:`IMPORT_S`).
:func:`run_until` runs a backend call that may not look at its clock for a while
under a limit of its own. :func:`mustpass.warm_up` loads the backends up front.
"""

from __future__ import annotations

import atexit
import importlib
import sys
import threading
from types import ModuleType
from typing import Any, Callable

__all__ = ["backend", "run_until", "BACKENDS", "IMPORT_GUARD", "IMPORT_S"]

#: The module each backend-driven solver imports on first use.
BACKENDS: dict[str, str] = {
    "cpsat": "ortools.sat.python.cp_model",
    "paper": "ortools.constraint_solver.pywrapcp",
    "ilp": "highspy",
}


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
    :func:`mustpass.warm_up` loads it up front. An import that is started goes on after a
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
