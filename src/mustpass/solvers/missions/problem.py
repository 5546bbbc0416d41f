"""The index-based mission problem the constrained engines solve (time windows, service times,
precedence, optional waypoints with rewards, budget, open end), and its schedule.

Terminals are ``0 .. T-1``: ``0`` is the start, ``T-1`` the end, ``1 .. T-2`` the waypoints (mandatory or
optional). A *leg* ``u -> v`` costs ``cost[u, v]`` (``inf``: no leg) and takes ``time[u, v]``. A walk is an
order of served terminals ``[0, ..., T-1]``; each mandatory waypoint appears once, each optional one at
most once.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from mustpass.errors import MustpassError

__all__ = ["MissionProblem", "MissionResult", "OBJECTIVES", "OrderCheck", "budget_slack", "evaluate_order",
           "problem_from_matrix", "shortest_legs", "transitive"]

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

    @property
    def has_windows(self) -> bool:
        """Whether some terminal has a finite earliest or latest time."""
        return bool(np.isfinite(self.earliest).any() or np.isfinite(self.latest).any())


def shortest_legs(W: np.ndarray) -> np.ndarray:
    """All-pairs shortest distances over the finite entries of ``W`` (``inf``: no leg), with a zero
    diagonal: Floyd-Warshall in numpy, for the engines' reachability and leg bounds."""
    D = np.array(W, dtype=float)
    np.fill_diagonal(D, 0.0)
    for k in range(D.shape[0]):
        np.minimum(D, D[:, k : k + 1] + D[k : k + 1, :], out=D)
    return D


def transitive(P: np.ndarray) -> np.ndarray:
    """The transitive closure of the relation ``P`` (``P[a, b]``: ``a`` before ``b``), Warshall."""
    P = np.array(P, dtype=bool)
    for k in range(P.shape[0]):
        P |= P[:, k : k + 1] & P[k : k + 1, :]
    return P


def budget_slack(budget: float) -> float:
    """How far a walk's float cost may pass ``budget`` and still meet it: ``1e-9`` of the budget
    (at least ``1e-9``), the rounding of a sum of legs whose exact total is the budget."""
    return 1e-9 * max(1.0, abs(float(budget)))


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


@dataclass
class OrderCheck:
    """The schedule of one order of served terminals, as :func:`evaluate_order` finds it.

    ``feasible``: whether every constraint holds; ``reason``: the first broken constraint, naming the
    terminal ("" when feasible). ``cost``: the walk cost (sum of the legs walked so far when infeasible);
    ``arrival``: the time at the end (``max(a, earliest[end])``); ``reward``: the reward of the optional
    waypoints served; ``value``: the objective value (``None`` when infeasible). ``schedule``: one
    ``(terminal, arrival, start, departure)`` per served terminal, the start first and the end last.
    """

    feasible: bool
    reason: str = ""
    cost: float = math.inf
    arrival: float = math.inf
    reward: float = 0.0
    value: float | None = None
    schedule: list[tuple[int, float, float, float]] = field(default_factory=list)


def evaluate_order(problem: MissionProblem, order: Sequence[int]) -> OrderCheck:
    """Walk ``order`` (served terminals ``[0, ..., T-1]``) through ``problem``'s constraints.

    This is the reference the engines are checked against, for both value and schedule.

    Notes
    -----
    The walk leaves the start at ``start_time``: service there begins at ``max(start_time,
    earliest[0])``, which must not exceed ``latest[0]``, and lasts ``service[0]``. Reaching terminal
    ``v`` at time ``a`` (the previous departure plus ``time[u, v]``), service starts at ``max(a,
    earliest[v])``, which must not exceed ``latest[v]``, and the walk departs ``service[v]`` later. The
    end's window bounds the arrival: ``max(a, earliest[end]) <= latest[end]``. The walk cost is the sum
    of ``cost[u, v]`` over consecutive terminals; with ``open_end`` the legs into the end cost 0 and take
    no time. Every mandatory waypoint is served exactly once, an optional one at most once, no other
    terminal in between; for each ``(a, b)`` in ``precedence``, a served ``b`` has ``a`` served before it
    (``a == 0`` always holds); the cost must not exceed ``budget`` when one is given (by more than
    :func:`budget_slack`, float rounding). The value is the
    cost plus the rewards of the optional waypoints left unserved (``"cost"``), the arrival at the end
    (``"arrival"``) or the reward served (``"reward"``).

    Examples
    --------
    >>> p = problem_from_matrix([[0, 2, 5], [2, 0, 1], [5, 1, 0]], mandatory=[1], windows={1: (4, 6)})
    >>> check = evaluate_order(p, [0, 1, 2])
    >>> check.feasible, check.cost, check.arrival
    (True, 3.0, 5.0)
    """
    T = problem.T
    end = T - 1
    order = [int(v) for v in order]
    out = OrderCheck(feasible=False, cost=0.0)
    if len(order) < 2 or order[0] != 0 or order[-1] != end:
        out.reason = f"the order must run from terminal 0 to terminal {end}"
        return out
    position: dict[int, int] = {}
    for i, v in enumerate(order[1:-1], start=1):
        if not 0 < v < end:
            out.reason = f"terminal {v} is not a waypoint"
            return out
        if v in position:
            out.reason = f"terminal {v} is served twice"
            return out
        if not (problem.mandatory[v] or problem.optional[v]):
            out.reason = f"terminal {v} is neither mandatory nor optional"
            return out
        position[v] = i
    position[0] = 0
    position[end] = len(order) - 1
    for v in np.flatnonzero(problem.mandatory):
        if int(v) not in position:
            out.reason = f"mandatory terminal {int(v)} is not served"
            return out
    for a, b in problem.precedence:
        if b in position and a != 0 and not (a in position and position[a] < position[b]):
            out.reason = f"precedence ({a}, {b}): terminal {a} is not served before terminal {b}"
            return out
    earliest, latest, service = problem.earliest, problem.latest, problem.service
    t = float(problem.start_time)
    start = max(t, float(earliest[0]))
    if start > latest[0]:
        out.reason = f"terminal 0: service starts at {start:g}, after its latest {float(latest[0]):g}"
        return out
    dep = start + float(service[0])
    out.schedule.append((0, t, start, dep))
    cost = 0.0
    for u, v in zip(order[:-1], order[1:]):
        if problem.open_end and v == end:
            leg_cost, leg_time = 0.0, 0.0
        else:
            leg_cost, leg_time = float(problem.cost[u, v]), float(problem.time[u, v])
        if not math.isfinite(leg_cost) or not math.isfinite(leg_time):
            out.reason = f"no leg from terminal {u} to terminal {v}"
            out.cost = cost
            return out
        cost += leg_cost
        a = dep + leg_time
        start = max(a, float(earliest[v]))
        if start > latest[v]:
            out.reason = f"terminal {v}: service starts at {start:g}, after its latest {float(latest[v]):g}"
            out.cost = cost
            return out
        dep = start + (0.0 if v == end else float(service[v]))
        out.schedule.append((v, a, start, dep))
    out.cost = cost
    if problem.budget is not None and cost > problem.budget + budget_slack(problem.budget):
        out.reason = f"the walk costs {cost:g}, over the budget {float(problem.budget):g}"
        return out
    served = [v for v in range(1, end) if v in position and problem.optional[v]]
    out.reward = float(sum(float(problem.reward[v]) for v in served))
    out.arrival = out.schedule[-1][2]
    out.feasible = True
    if problem.objective == "cost":
        out.value = cost + float(sum(float(problem.reward[v]) for v in range(1, end)
                                     if problem.optional[v] and v not in position))
    elif problem.objective == "arrival":
        out.value = out.arrival
    else:
        out.value = out.reward
    return out


def problem_from_matrix(
    cost: object,
    *,
    time: object = None,
    mandatory: Sequence[int] = (),
    optional: dict[int, float] | Sequence[int] | None = None,
    windows: dict[int, tuple[float, float]] | None = None,
    service: dict[int, float] | None = None,
    start_time: float = 0.0,
    precedence: Sequence[tuple[int, int]] = (),
    objective: str = "cost",
    budget: float | None = None,
    open_end: bool = False,
) -> MissionProblem:
    """A :class:`MissionProblem` from a ``(T, T)`` leg-cost matrix and per-terminal dicts.

    ``time`` defaults to ``cost``; ``optional`` maps waypoints to rewards (a sequence: reward 0);
    ``windows`` maps terminals to ``(earliest, latest)``; ``service`` to service times. With
    ``open_end`` the legs into the end are set to cost 0 and time 0. Raises
    :class:`~mustpass.errors.MustpassError` naming the first bad entry.

    Examples
    --------
    >>> p = problem_from_matrix([[0, 1, 4], [1, 0, 2], [4, 2, 0]], mandatory=[1])
    >>> p.T, bool(p.mandatory[1])
    (3, True)
    """
    C = np.array(cost, dtype=float)
    if C.ndim != 2 or C.shape[0] != C.shape[1] or C.shape[0] < 2:
        raise MustpassError(f"the cost matrix must be square with at least 2 terminals, not {C.shape}")
    T = C.shape[0]
    Tm = C.copy() if time is None else np.array(time, dtype=float)
    if Tm.shape != C.shape:
        raise MustpassError(f"the time matrix has shape {Tm.shape}, the cost matrix {C.shape}")
    for name, M in (("cost", C), ("time", Tm)):
        if np.isnan(M).any() or (M < 0).any():
            raise MustpassError(f"the {name} matrix has a negative or NaN entry")
    if open_end:
        C[:, T - 1] = 0.0
        Tm[:, T - 1] = 0.0

    def terminal(v: object, what: str, waypoint: bool = False) -> int:
        i = int(v)  # type: ignore[call-overload]
        if not (0 < i < T - 1 if waypoint else 0 <= i < T):
            raise MustpassError(f"{what} {v!r} is not a {'waypoint' if waypoint else 'terminal'} "
                                f"of a {T}-terminal problem")
        return i

    mand = np.zeros(T, dtype=bool)
    for v in mandatory:
        mand[terminal(v, "mandatory terminal", True)] = True
    opt = np.zeros(T, dtype=bool)
    reward = np.zeros(T)
    items = optional.items() if isinstance(optional, dict) else ((v, 0.0) for v in (optional or ()))
    for v, r in items:
        i = terminal(v, "optional terminal", True)
        if mand[i]:
            raise MustpassError(f"terminal {i} is both mandatory and optional")
        if not (r >= 0 and math.isfinite(r)):
            raise MustpassError(f"the reward of terminal {i} must be finite and >= 0, not {r!r}")
        opt[i] = True
        reward[i] = float(r)
    earliest = np.full(T, -np.inf)
    latest = np.full(T, np.inf)
    for v, (e, l) in (windows or {}).items():
        i = terminal(v, "window terminal")
        earliest[i], latest[i] = float(e), float(l)
    serv = np.zeros(T)
    for v, s in (service or {}).items():
        i = terminal(v, "service terminal")
        if not (s >= 0 and math.isfinite(s)):
            raise MustpassError(f"the service time of terminal {i} must be finite and >= 0, not {s!r}")
        serv[i] = 0.0 if i == T - 1 else float(s)
    prec = tuple((terminal(a, "precedence terminal"), terminal(b, "precedence terminal"))
                 for a, b in precedence)
    if objective not in OBJECTIVES:
        raise MustpassError(f"unknown objective {objective!r} (one of {', '.join(OBJECTIVES)})")
    return MissionProblem(cost=C, time=Tm, mandatory=mand, optional=opt, reward=reward, earliest=earliest,
                          latest=latest, service=serv, start_time=float(start_time), precedence=prec,
                          objective=objective, budget=None if budget is None else float(budget),
                          open_end=bool(open_end))
