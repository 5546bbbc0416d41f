"""What a solver declares: :class:`SolverSpec`, and the one call shape :class:`SolverFn`.

Solver modules import this module and define ``SPEC = SolverSpec(...)``; the
registry (:mod:`mustpass.solvers.registry`) imports a solver module only when its
name is first asked for, so neither module imports the other.
"""

from __future__ import annotations

import inspect
from dataclasses import dataclass
from functools import cached_property
from typing import Any, Callable, Protocol

from mustpass.errors import SolverError
from mustpass.problem import Instance
from mustpass.solvers.result import SolverResult

__all__ = ["MISSION_CONSTRAINTS", "SolverFn", "SolverSpec"]

#: The mission constraints a solver may declare (:attr:`SolverSpec.constraints`).
MISSION_CONSTRAINTS = frozenset({
    "time_windows", "service_time", "start_time", "precedence", "optional", "objective", "budget", "legs",
    "open_end",
})

#: Keyword parameters of a solver engine that are the driver's, not options.
_DRIVER_PARAMETERS = frozenset({"deadline"})


class SolverFn(Protocol):
    """The one call shape of every solver engine.

    ``deadline`` is an absolute ``time.perf_counter()`` value or ``None``. The
    instance has at least one mandatory node and passed the pairwise reachability
    check; trivial cases are settled by the driver. Every other keyword parameter
    of the function is an *option* of the solver (see :attr:`SolverSpec.accepted_options`).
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
    raw_graph:
        Works on the raw graph rather than the closure: the driver then hands it
        every instance with a walk, the trivial ones (no mandatory node) included.
    constraints:
        The mission constraints it takes (names of :data:`MISSION_CONSTRAINTS`);
        empty for a solver of the bare problem only.
    mission_run:
        ``mission_run(problem, *, deadline, **options) -> MissionResult``: its engine
        for missions (a :class:`~mustpass.solvers.missions.problem.MissionProblem`),
        required when :attr:`constraints` is not empty.
    options:
        Deprecated declaration of option names; each must be a keyword parameter
        of :attr:`run`. The accepted options are those parameters in any case
        (:attr:`accepted_options`).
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
    options: tuple[str, ...] | None = None
    constraints: frozenset[str] = frozenset()
    mission_run: Callable[..., Any] | None = None

    def __post_init__(self) -> None:
        if not self.constraints <= MISSION_CONSTRAINTS:
            raise SolverError(f"solver {self.name!r} declares unknown constraints "
                              f"{sorted(self.constraints - MISSION_CONSTRAINTS)}")
        if self.constraints and self.mission_run is None:
            raise SolverError(f"solver {self.name!r} declares constraints but no mission_run engine")
        if self.options is not None and not set(self.options) <= set(self.accepted_options):
            raise SolverError(
                f"solver {self.name!r} declares options {sorted(self.options)} but its run function "
                f"takes {sorted(self.accepted_options)}"
            )

    @cached_property
    def accepted_options(self) -> tuple[str, ...]:
        """The options the solver accepts: the keyword parameters of :attr:`run`
        other than ``deadline`` (a ``**kwargs`` catch-all accepts nothing more)."""
        params = list(inspect.signature(self.run).parameters.values())[1:]
        return tuple(
            p.name
            for p in params
            if p.kind in (p.KEYWORD_ONLY, p.POSITIONAL_OR_KEYWORD) and p.name not in _DRIVER_PARAMETERS
        )
