"""The index-based mission problem the constrained engines solve (time windows, service times,
precedence, optional waypoints with rewards, budget, open end), and its schedule.

Terminals are ``0 .. T-1``: ``0`` is the start, ``T-1`` the end, ``1 .. T-2`` the waypoints (mandatory or
optional). A *leg* ``u -> v`` costs ``cost[u, v]`` (``inf``: no leg) and takes ``time[u, v]``. A walk is an
order of served terminals ``[0, ..., T-1]``; each mandatory waypoint appears once, each optional one at
most once.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["MissionProblem", "MissionResult", "OBJECTIVES"]

OBJECTIVES = ("cost", "arrival", "reward")


@dataclass(frozen=True, eq=False)
class MissionProblem:
    """A mission on ``T`` terminals.

    Attributes
    ----------
    cost, time:
        ``(T, T)`` float arrays: leg cost and leg travel time (``inf``: no leg; the diagonal is unused).
        With ``open_end`` the end terminal ``T-1`` is virtual: ``cost[:, T-1] == time[:, T-1] == 0``.
    mandatory:
        ``(T,)`` bool: waypoints that must be served (never 0 or T-1).
    reward:
        ``(T,)`` float >= 0: the reward of each optional waypoint (0 elsewhere).
    optional:
        ``(T,)`` bool: waypoints that may be served.
    earliest, latest:
        ``(T,)`` float: service at terminal ``v`` starts in ``[earliest[v], latest[v]]``; arriving early
        waits. ``-inf`` / ``inf`` where there is no window. For the end, the window bounds the arrival.
        For the start, service begins at ``max(start_time, earliest[0])`` and must not exceed ``latest[0]``.
    service:
        ``(T,)`` float >= 0: time spent serving before leaving (0 for the end).
    start_time:
        Departure time from the start (before its own service, if any).
    precedence:
        ``(a, b)`` terminal pairs: if ``b`` is served, ``a`` is served before ``b`` (``a`` may be 0).
    objective:
        ``"cost"``: minimise walk cost + rewards of optional waypoints left unserved;
        ``"arrival"``: minimise the arrival time at the end; ``"reward"``: maximise the reward served with
        walk cost <= budget (ties: lower cost).
    budget:
        Upper bound on the walk's cost, or ``None``.
    open_end:
        The walk ends at its last served terminal (the end terminal is virtual, reached at cost 0).
    """

    cost: np.ndarray
    time: np.ndarray
    mandatory: np.ndarray
    optional: np.ndarray
    reward: np.ndarray
    earliest: np.ndarray
    latest: np.ndarray
    service: np.ndarray
    start_time: float = 0.0
    precedence: tuple[tuple[int, int], ...] = ()
    objective: str = "cost"
    budget: float | None = None
    open_end: bool = False

    @property
    def T(self) -> int:
        return int(self.cost.shape[0])


@dataclass
class MissionResult:
    """What a constrained engine returns.

    ``order``: served terminals ``[0, ..., T-1]`` of the best walk found (``None``: none found).
    ``value``: its objective value; ``bound``: a proved bound on the optimum (a lower bound for
    ``cost`` / ``arrival``, an upper bound for ``reward``); ``status``: ``"optimal"``, ``"feasible"``,
    ``"infeasible"`` (proved) or ``"unknown"``; ``message``: a reason where one is known.
    """

    status: str
    order: list[int] | None = None
    value: float | None = None
    bound: float | None = None
    message: str = ""
    nodes: int = 0
    extra: dict = field(default_factory=dict)
