"""Solvers by name.

Each solver module registers a :class:`SolverSpec`; :func:`mustpass.solve` looks
solvers up here, and the ``auto`` portfolio chooses among every registered solver
by its declared reach and its ``estimate`` of the time to prove optimality, so a
solver added later is used by ``auto`` without any change to callers.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Protocol

from mustpass.errors import SolverError
from mustpass.problem import Instance
from mustpass.solvers.result import SolverResult

__all__ = ["SolverSpec", "SolverFn", "register", "get_solver", "solver_names", "solver_specs"]


class SolverFn(Protocol):
    """The one call shape of every solver engine.

    ``deadline`` is an absolute ``time.perf_counter()`` value or ``None``. The
    instance has at least one mandatory node and passed the pairwise reachability
    check; trivial cases are settled by the driver.
    """

    def __call__(self, inst: Instance, *, deadline: float | None, **options: Any) -> SolverResult: ...


@dataclass(frozen=True)
class SolverSpec:
    """A registered solver.

    Attributes
    ----------
    name:
        Registry key, also the CLI's ``--solver`` value.
    run:
        The engine, see :class:`SolverFn`.
    exact:
        Proves optimality when given time.
    anytime:
        Returns improving walks under a time limit.
    max_k:
        Largest number of mandatory nodes it accepts (``None``: no limit);
        beyond it the solver raises :class:`~mustpass.errors.SolverLimitError`.
    estimate:
        ``estimate(inst) -> seconds`` to prove optimality (``inf`` when out of
        reach); used by ``auto``. ``None``: never chosen by ``auto``.
    description:
        One line for ``mustpass solvers`` and the docs.
    default_time_limit:
        Seconds applied when the caller gives no ``time_limit`` (the paper's
        planner: 3 s); ``None``: no limit. Pass ``time_limit=math.inf`` to lift it.
    options:
        Names of the solver's keyword options.
    raw_graph:
        Works on the raw graph rather than the closure: the driver then hands it
        every instance with a walk, the trivial ones (no mandatory node) included.
    """

    name: str
    run: SolverFn
    exact: bool
    anytime: bool
    max_k: int | None = None
    estimate: Callable[[Instance], float] | None = None
    description: str = ""
    default_time_limit: float | None = None
    raw_graph: bool = False
    options: tuple[str, ...] = field(default=())


_REGISTRY: dict[str, SolverSpec] = {}


def register(spec: SolverSpec) -> SolverSpec:
    """Add ``spec`` to the registry (replacing a solver of the same name)."""
    _REGISTRY[spec.name] = spec
    return spec


def get_solver(name: str) -> SolverSpec:
    """The solver registered as ``name``; :class:`SolverError` naming the known ones otherwise."""
    _load_builtin()
    try:
        return _REGISTRY[name]
    except KeyError:
        known = ", ".join(["auto", *sorted(_REGISTRY)])
        raise SolverError(f"unknown solver {name!r}; known: {known}") from None


def solver_specs() -> list[SolverSpec]:
    """Every registered solver."""
    _load_builtin()
    return [_REGISTRY[k] for k in sorted(_REGISTRY)]


def solver_names() -> list[str]:
    """Names accepted by ``solve(..., solver=...)``."""
    return ["auto", *(s.name for s in solver_specs())]


def _load_builtin() -> None:
    # Importing the modules registers them; done lazily so that importing
    # mustpass stays cheap (OR-Tools is only loaded when used).
    from mustpass.solvers import bnb, brute, cpsat, dp, ilp, paper  # noqa: F401
