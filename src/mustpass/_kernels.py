"""Loading numba kernels at import, and what each module paid for it.

A module with numba kernels calls :func:`load_kernels` at its end, with a function
that calls each kernel once on tiny inputs of the types the engine passes: numba
then loads the compiled code from its on-disk cache (or compiles it) at import,
before any solve starts its clock. :data:`KERNEL_LOAD_S` records the seconds each
module spent; :func:`mustpass.warm_up` reports them.

This module imports nothing of mustpass, so any module may use it.
"""

from __future__ import annotations

import time
from typing import Callable

__all__ = ["load_kernels", "KERNEL_LOAD_S"]

#: Seconds each module spent loading its numba kernels when it was imported.
KERNEL_LOAD_S: dict[str, float] = {}


def load_kernels(owner: str, warm: Callable[[], object]) -> None:
    """Run ``warm`` (calls of ``owner``'s numba kernels on tiny inputs of the types the
    engine passes) and record its seconds in :data:`KERNEL_LOAD_S`.

    Examples
    --------
    >>> from mustpass._kernels import KERNEL_LOAD_S, load_kernels
    >>> load_kernels("example", lambda: None)
    >>> KERNEL_LOAD_S["example"] >= 0.0
    True
    """
    t = time.perf_counter()
    warm()
    KERNEL_LOAD_S[owner] = time.perf_counter() - t
