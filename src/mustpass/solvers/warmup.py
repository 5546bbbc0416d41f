"""Former home of the start-up functions, kept so that old imports keep working.

Kernel loading lives in :mod:`mustpass._kernels`, result building in
:mod:`mustpass.solvers.result`, the background imports of the backends in
:mod:`mustpass.solvers.backends`, and :func:`mustpass.warm_up` in
:mod:`mustpass.warmup`. No module of mustpass imports this one.
"""

from __future__ import annotations

from mustpass._kernels import KERNEL_LOAD_S, load_kernels
from mustpass.solvers.backends import (  # noqa: F401 - _loads: the import jobs, for tests
    BACKENDS,
    IMPORT_GUARD,
    IMPORT_S,
    _loads,
    backend,
    run_until,
)
from mustpass.solvers.result import REPORT_MARGIN, walk_result

__all__ = ["warm_up", "backend", "run_until", "load_kernels", "walk_result", "BACKENDS", "KERNEL_LOAD_S",
           "REPORT_MARGIN", "IMPORT_GUARD", "IMPORT_S"]


def warm_up(*solvers: str) -> dict[str, float]:
    """:func:`mustpass.warm_up`."""
    from mustpass.warmup import warm_up as _warm_up

    return _warm_up(*solvers)
