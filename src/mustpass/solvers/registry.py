"""Solvers by name.

A built-in solver lives in its own module, which defines ``SPEC``
(a :class:`~mustpass.solvers.spec.SolverSpec`); the module is imported the first
time its name is asked for, so ``import mustpass`` loads neither numba, HiGHS nor
OR-Tools. :func:`register` adds a solver of the caller's. The ``auto`` portfolio
chooses among every registered solver by its declared reach and its estimate of
the time to prove optimality, so a solver added later is used by ``auto``
without any change to callers; it reads the built-in solvers' reach from
:data:`BUILTIN_TRAITS`, so that only the solver it picks is imported.
"""

from __future__ import annotations

import importlib

from mustpass.errors import SolverError
from mustpass.solvers.spec import SolverFn, SolverSpec

__all__ = ["SolverSpec", "SolverFn", "register", "get_solver", "loaded_spec", "solver_names", "solver_specs", "BUILTIN",
           "BUILTIN_TRAITS"]

#: Built-in solver names and the module that defines each one's ``SPEC``.
BUILTIN: dict[str, str] = {
    name: f"mustpass.solvers.{name}" for name in ("bac", "bnb", "brute", "cpsat", "dp", "ilp", "paper")
}

#: What each built-in solver's ``SPEC`` declares for ``auto``: ``(exact, anytime,
#: max_k)``, or ``None`` for those ``auto`` never chooses (no ``estimate``: the
#: ``brute`` oracle, the ``paper`` baseline). ``auto`` ranks the built-in solvers by
#: these and the calibration without importing their modules (numba, HiGHS,
#: OR-Tools), and imports only the one it picks; a test checks them against the
#: modules' ``SPEC``.
BUILTIN_TRAITS: dict[str, tuple[bool, bool, int | None] | None] = {
    "bac": None,
    "bnb": (True, True, None),
    "brute": None,
    "cpsat": (True, True, None),
    "dp": (True, False, 23),
    "ilp": (True, True, None),
    "paper": None,
}

_REGISTRY: dict[str, SolverSpec] = {}


def register(spec: SolverSpec) -> SolverSpec:
    """Add ``spec`` to the registry (replacing a solver of the same name)."""
    if not isinstance(spec, SolverSpec):
        raise SolverError(f"register() takes a SolverSpec, got {spec!r}")
    _REGISTRY[spec.name] = spec
    return spec


def _load(name: str) -> SolverSpec | None:
    if name not in _REGISTRY and name in BUILTIN:
        module = importlib.import_module(BUILTIN[name])
        spec = getattr(module, "SPEC", None)
        if spec is not None:
            _REGISTRY.setdefault(name, spec)
    return _REGISTRY.get(name)


def get_solver(name: str) -> SolverSpec:
    """The solver registered as ``name``; :class:`SolverError` naming the known ones otherwise."""
    spec = _load(name) if isinstance(name, str) else None
    if spec is None:
        raise SolverError(f"unknown solver {name!r}; known: {', '.join(solver_names())}")
    return spec


def solver_specs() -> list[SolverSpec]:
    """Every registered solver (importing the built-in ones)."""
    for name in BUILTIN:
        _load(name)
    return [_REGISTRY[k] for k in sorted(_REGISTRY)]


def loaded_spec(name: str) -> SolverSpec | None:
    """The solver registered as ``name`` if its module is loaded (or it is a caller's);
    ``None`` otherwise. Imports nothing."""
    return _REGISTRY.get(name)


def solver_names() -> list[str]:
    """Names accepted by ``solve(..., solver=...)``."""
    return ["auto", *sorted(set(BUILTIN) | set(_REGISTRY))]
