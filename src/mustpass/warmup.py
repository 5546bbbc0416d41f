"""One-off start-up costs of the solvers: paid up front, or kept inside the deadline.

A process's first solve pays costs that later solves do not:

* **numba's kernels** (``dp``'s sweep, ``bnb``, the heuristics, ``ilp``'s separation).
  Loading them from numba's on-disk cache costs 0.3-0.6 s for the first kernel of a
  process and 20-50 ms for each further one (a first compilation, without a cache,
  takes seconds). Each module loads its own kernels when it is imported
  (:func:`mustpass._kernels.load_kernels`): ``mustpass solve --solver NAME`` imports the solver before
  the clock starts, and :func:`warm_up` reports what each module paid
  (:data:`mustpass._kernels.KERNEL_LOAD_S`). ``dp`` needs no kernel up to 6 mandatory nodes (every
  order costed with numpy) and imports :mod:`mustpass.solvers.dp_kernel` beyond;
  ``auto`` imports only the solver it picks.
* **the backends**: OR-Tools CP-SAT (about 2 s to import on the 2-core reference
  machine), OR-Tools' original CP solver (about 0.3 s) and HiGHS (about 0.5 s). They
  are too slow to import with the solver modules (a service imports them all), so an
  engine gets its backend from :func:`mustpass.solvers.backends.backend`, which imports it
  in a background thread and waits at most for the time the engine can spare: a
  backend not loaded by then is not entered, the engine returns its heuristic walk,
  and the import completes in the background for the next call (under a limit too
  short for the import, it is not started: :data:`~mustpass.solvers.backends.IMPORT_S`).
* **first use** of a backend (a first model, HiGHS's banner, CP-SAT's first solve):
  small, and inside the deadline, which every engine checks between its phases.

:func:`warm_up` pays all of these now, for a process that will solve under short
limits: a service before its first request, a benchmark before its clock starts.
"""

from __future__ import annotations

import math
import time

import networkx as nx

from mustpass.api import solve
from mustpass.solvers.registry import BUILTIN, get_solver

__all__ = ["warm_up"]


def warm_up(*solvers: str) -> dict[str, float]:
    """Pay the one-off costs of ``solvers`` now (default: every built-in solver).

    For each solver: its module is imported (numba kernels included), then it
    solves a 10-node instance (seven mandatory nodes) once without a time limit, which imports its backend
    and makes a first model, and, when it takes missions, three small missions (optional waypoints
    under each objective, a time window), which load its mission engines. Returns the seconds each solver took; a second call
    costs next to nothing.

    Examples
    --------
    >>> from mustpass.warmup import warm_up
    >>> costs = warm_up("dp", "bnb")
    >>> sorted(costs)
    ['bnb', 'dp']
    """
    G = nx.cycle_graph(10)
    nx.set_edge_attributes(G, 1, "weight")
    G.add_edge(0, 5, weight=2)
    out: dict[str, float] = {}
    for name in solvers or tuple(BUILTIN):
        t = time.perf_counter()
        spec = get_solver(name)
        # seven mandatory nodes: beyond dp.SMALL_K, so dp's sweep kernel is loaded too
        solve(G, 0, 9, [1, 2, 3, 4, 6, 7, 8], solver=name, time_limit=math.inf)
        if spec.mission_run is not None:  # its mission engines and their kernels too
            for keywords in _MISSIONS:
                if set(keywords) <= spec.constraints:
                    solve(G, 0, 9, [1, 2, 3], solver=name, time_limit=math.inf, **keywords)
        out[name] = time.perf_counter() - t
    return out


#: The missions :func:`warm_up` solves with each solver that takes them: optional waypoints (the
#: orienteering engines, ``bac``'s prize-collecting tree among them) and time windows.
_MISSIONS: tuple[dict, ...] = (
    {"optional": {5: 3.0, 6: 1.0}},
    {"optional": {5: 3.0, 6: 1.0}, "objective": "reward", "budget": 12.0},
    {"time_windows": {2: (0.0, 4.0)}},
)
