"""Exact label-setting dynamic program for missions (time windows, precedence, rewards, budget).

Notes
-----
A *label* ``(S, j, c, t)`` is a walk from the start that has served the set ``S`` of waypoints, stands
at ``j`` (the last one served), has cost ``c`` and is ready to leave at ``t`` (service done). Labels go
by *stages*, ``|S| = k``; a label of stage ``k`` is extended by every waypoint ``v`` it may serve next
(``v`` not in ``S``, every precedence predecessor of ``v`` in ``S``, the leg exists, the window is met),
giving ``(S + v, v, c + cost[j, v], max(t + time[j, v], earliest[v]) + service[v])``. Within one group
``(S, j)`` a label is kept only if no other has both lower-or-equal cost and lower-or-equal time (cost is
left out of the comparison when neither the objective nor a budget reads it, time when there are no
windows and the objective is not the arrival). Rewards follow from ``S``, so they never break a tie.

Each label is completed by the leg to the end (when every mandatory waypoint is in ``S``), which may
improve the incumbent. A child is cut when

* a mandatory waypoint ``m`` left unserved can no longer be reached in time:
  ``t + tmin[v, m] > latest[m]``, with ``tmin`` the shortest-path closure of the time matrix (a lower
  bound on any later arrival, whatever is served in between); the same for the end's window;
* ``c + togo > budget``, where ``togo = max(sum of min incoming leg cost over the unserved mandatory
  waypoints and the end, cclos[v, end])`` (every terminal still to serve is entered by one leg; ``cclos``
  is the closure of the cost matrix);
* it cannot beat the incumbent: ``c + togo' >= incumbent`` for ``"cost"`` (``togo'`` adds, per optional
  waypoint not in ``S``, the smaller of its min incoming leg and its reward), an earliest arrival
  ``t + tmin[v, end]`` not below the incumbent's for ``"arrival"``, a reward ``reward(S) + rewards still
  servable`` below the incumbent's for ``"reward"`` (equal: its cost bound must be lower).

Once a stage holds :data:`_STAGE_BOUND_FROM` labels (a cost objective or a budget), the cost still
to pay is also bounded by ``hk``: the cheapest order on the cost closure through the unserved ones
among the :data:`_STAGE_BOUND_MAX` mandatory waypoints that close last, to the end (windows and
precedence dropped; through some of the waypoints left it is no dearer than through all). On the
exploration scenario with 20 mandatory waypoints and windows as wide as the walk, it took the
four missions that reach the sweep from 3.7-10 s (one unproved at 10 s) to 0.11-1.33 s.

Before the exact sweep two beam searches (the same extension, keeping the best labels of each stage by
bound and by time; then a wider one by time if neither reached the end) give an incumbent. Up front,
waypoints that can never be served are found and removed: on or after a precedence cycle, a window that
closes before the waypoint can be reached, one that closes before a precedence predecessor can be served
and left, or no leg path to the end; a mandatory one among them makes the mission infeasible, with the
reason in ``message``.

When the deadline stops the sweep at stage ``k``, every walk better than the incumbent extends a label
of stage ``k`` (or of an earlier stage, already completed), so the bound is the incumbent's value
combined with the best label bound of stage ``k``: ``min c + togo'`` (``"cost"``), ``min
max(t + tmin[j, end], earliest[end])`` (``"arrival"``), ``max reward(S) + rewards still servable``
(``"reward"``).

With at most :data:`_SMALL_MAX` servable waypoints a dense sweep runs instead, with no beam search
(it is complete, so it needs no incumbent), in one kernel call per few thousand subsets: the subsets
``S`` of the waypoints by increasing size (a queue: each subset that holds a label queues its
one-larger supersets), and for each ``j`` in ``S`` the Pareto set of the labels of ``(S, j)``, pulled
from the labels of every ``(S - j, i)`` by the same extension and the same window, reachability and
budget cuts. Its labels sit in one pool with back-pointers, so the optimal order is read back at the
end. A sweep that passes :data:`_SMALL_BOUND_FROM` labels (wide windows: most orders stay feasible)
then adds a stronger bound and an incumbent: ``hk[R, j]``, the cheapest order from ``j`` through the
unserved mandatory waypoints ``R`` to the end on the cost closure, windows and precedence dropped
(Held-Karp run backwards, :func:`~mustpass.solvers.missions.small_kernel.completion_bounds`), is a
lower bound on the cost still to pay that joins the budget and incumbent cuts; and a walk through the
mandatory waypoints by the pilot method (each step to the waypoint whose greedy completion, least leg
plus ``hk``, is cheapest, where the windows allow; the greedy walk alone first) seeds the incumbent
when it is better. When every waypoint is mandatory and that walk costs ``hk`` from the start, the
relaxation's optimum, it is optimal and the sweep stops there. On the
exploration scenario with 10 mandatory waypoints and windows as wide as the walk, the two took the
sweep from about 5,500 labels to about 300. A state with more than :data:`_SMALL_LABELS` Pareto labels stops it and the stage-wise sweep
solves the mission instead: no label is ever dropped. When the deadline stops the dense sweep, its
best walk so far is returned with the start's bound (every walk extends the start's label); from
:data:`_BEAM_MIN` waypoints on, a deadline that leaves less time than the dense sweep may need sends
the mission to the stage-wise sweep, whose beams find a walk early.

The extensions run in :mod:`mustpass.solvers.missions.dp_kernel` and
:mod:`mustpass.solvers.missions.small_kernel`, compiled with numba and cached on disk; importing this
module loads them (:func:`mustpass._kernels.load_kernels`), before any clock starts.
"""

from __future__ import annotations

import math
import time as _time
from dataclasses import dataclass

import numpy as np

from mustpass._kernels import load_kernels
from mustpass.errors import MustpassError, SolverLimitError
from mustpass.solvers.missions import dp_kernel, small_kernel
from mustpass.solvers.missions.problem import OBJECTIVES, MissionProblem, MissionResult, budget_slack, evaluate_order

__all__ = ["solve_mission_dp", "DEFAULT_MEMORY_LIMIT", "BEAM_WIDTH"]

#: Bytes of labels the sweep may hold when ``memory_limit`` is not given.
DEFAULT_MEMORY_LIMIT = 2 * 1024**3

#: Labels kept per stage by each of the two beam searches that seed the incumbent.
BEAM_WIDTH = 48

#: At most this many unserved mandatory waypoints (earliest closing first) are checked for
#: reachability per child.
_KCAP = 24
_CHUNK = 4096  # labels per kernel call between deadline checks
_BEAM_MIN = 10  # servable waypoints below which the exact sweep runs alone

#: At most this many servable waypoints: the dense subset sweep runs first (see the module's Notes).
_SMALL_MAX = 16
#: Servable waypoints from which a prize-collecting dense sweep starts from a beam's walk.
_SEED_MIN = 8
_SMALL_LABELS = 16  # Pareto labels a state of the dense sweep may hold (at most 127); more: the stage-wise sweep
_SMALL_CHUNK = 1 << 12  # subsets per dense kernel call between deadline checks
_SMALL_CHUNK_LABELS = 1 << 16  # and labels
#: Labels of one stage from which the stage-wise sweep computes completion bounds over at most
#: :data:`_STAGE_BOUND_MAX` mandatory waypoints (:meth:`_Sweep._bounds`).
_STAGE_BOUND_FROM = 4096
_STAGE_BOUND_MAX = 14
_STAGE_BOUND_BYTES = 64 * 1024**2  # the most the table of those bounds may take
#: Labels of the dense sweep from which it computes its completion bounds and a first walk
#: (:func:`~mustpass.solvers.missions.small_kernel.completion_bounds`; a narrow sweep is done sooner).
_SMALL_BOUND_FROM = 256
#: Seconds per state ``(S, j)`` the dense sweep may take (about 0.4 s for the 2**16 * 16 states of 16
#: waypoints without windows); with less time left than that before the deadline, from
#: :data:`_BEAM_MIN` waypoints on, the stage-wise sweep runs instead, so its beams find a walk in time.
_SMALL_STATE_S = 5e-7


@dataclass
class _Prep:
    """The arrays the kernel reads, derived once from a problem."""

    T: int
    W: int
    C: np.ndarray
    Tm: np.ndarray
    tmin: np.ndarray
    cclos: np.ndarray
    cclos_end: np.ndarray
    early: np.ndarray
    late: np.ndarray
    serv: np.ndarray
    cand: np.ndarray
    premask: np.ndarray
    mandeff: np.ndarray
    isopt: np.ndarray
    reward: np.ndarray
    minin: np.ndarray
    optlb: np.ndarray
    mord: np.ndarray
    rowmax: np.ndarray
    budget: float
    btol: float
    rlost: float
    objective: int
    use_cost: bool
    use_time: bool
    dep0: float
    lbm0: float
    lbo0: float
    orem0: float
    need0: int

    @property
    def bounds_cut(self) -> bool:
        """Whether completion bounds over the mandatory waypoints can cut a label: a waypoint must be
        served, and the cost counts (its objective, or a budget)."""
        return bool(self.mord.size) and (self.objective == 0 or math.isfinite(self.budget))


def _closure(M: np.ndarray) -> np.ndarray:
    """All-pairs shortest path lengths of the leg matrix ``M`` (Floyd–Warshall, in the kernel)."""
    D = M.copy()
    np.fill_diagonal(D, 0.0)
    dp_kernel.closure(D)
    return D


def _check(problem: MissionProblem) -> None:
    T = problem.T
    if T < 2:
        raise MustpassError(f"a mission needs at least 2 terminals (start and end), got {T}")
    for name in ("cost", "time"):
        M = np.asarray(getattr(problem, name))
        if M.shape != (T, T):
            raise MustpassError(f"the {name} matrix has shape {M.shape}, expected {(T, T)}")
        if not (M >= 0).all():  # NaN compares False too
            raise MustpassError(f"the {name} matrix has a negative or NaN entry")
    for name in ("mandatory", "optional", "reward", "earliest", "latest", "service"):
        if np.asarray(getattr(problem, name)).shape != (T,):
            raise MustpassError(f"{name} must have shape {(T,)}")
    if problem.objective not in OBJECTIVES:
        raise MustpassError(f"unknown objective {problem.objective!r} (one of {', '.join(OBJECTIVES)})")
    r = np.asarray(problem.reward, dtype=float)
    if not ((r >= 0) & (r < np.inf)).all():
        raise MustpassError("rewards must be finite and >= 0")
    s = np.asarray(problem.service, dtype=float)
    if not ((s >= 0) & (s < np.inf)).all():
        raise MustpassError("service times must be finite and >= 0")
    for a, b in problem.precedence:
        if not (0 <= a < T and 0 <= b < T):
            raise MustpassError(f"precedence ({a}, {b}) names a terminal outside 0..{T - 1}")
    if problem.budget is not None and math.isnan(problem.budget):
        raise MustpassError("the budget is NaN")


def _prepare(problem: MissionProblem) -> _Prep | str:
    """The kernel's arrays, or the reason the mission is infeasible."""
    T = problem.T
    end = T - 1
    C = np.array(problem.cost, dtype=np.float64)
    Tm = np.array(problem.time, dtype=np.float64)
    if problem.open_end:
        C[:, end] = 0.0
        Tm[:, end] = 0.0
    np.fill_diagonal(C, np.inf)
    C[end, :] = np.inf
    C[:, 0] = np.inf
    Tm[~np.isfinite(C)] = np.inf
    C[~np.isfinite(Tm)] = np.inf
    early = np.array(problem.earliest, dtype=np.float64)
    late = np.array(problem.latest, dtype=np.float64)
    serv = np.array(problem.service, dtype=np.float64)
    serv[end] = 0.0
    mand = np.array(problem.mandatory, dtype=bool)
    opt = np.array(problem.optional, dtype=bool) & ~mand
    mand[[0, end]] = False
    opt[[0, end]] = False
    reward = np.where(opt, np.asarray(problem.reward, dtype=np.float64), 0.0)

    s0 = max(float(problem.start_time), float(early[0]))
    if s0 > late[0]:
        return f"the start's window closes at {float(late[0]):g}, before the start time {s0:g}"
    dep0 = s0 + float(serv[0])
    if early[end] > late[end]:
        return "the end's window is empty"

    servable = mand | opt
    why: dict[int, str] = {}
    preds: dict[int, set[int]] = {}  # a terminal's precedence predecessors (none: not a key)
    for a, b in problem.precedence:
        a, b = int(a), int(b)
        if a == 0:
            continue
        if b == 0:
            return f"precedence ({a}, 0): nothing is served before the start"
        if a == end:
            if b != end:
                why.setdefault(b, f"precedence ({end}, {b}) puts the end before it")
            else:
                why.setdefault(end, "precedence puts the end before itself")
            continue
        preds.setdefault(b, set()).add(a)
    if end in why:
        return why[end]
    # precedence cycles: what Kahn's algorithm cannot order lies on or after a cycle
    topo: list[int] = list(range(T))  # without precedence, any order is topological
    if preds:
        indeg = {v: len(preds.get(v, ())) for v in range(T)}
        succ: dict[int, list[int]] = {v: [] for v in range(T)}
        for b, ps in preds.items():
            for a in ps:
                succ[a].append(b)
        queue = [v for v in range(T) if indeg[v] == 0]
        topo = []
        while queue:
            v = queue.pop()
            topo.append(v)
            for b in succ[v]:
                indeg[b] -= 1
                if indeg[b] == 0:
                    queue.append(b)
        for v in range(T):
            if indeg[v] > 0:
                why.setdefault(v, f"terminal {v} lies on or after a precedence cycle")
    # the forced set: mandatory waypoints, the end's predecessors, and theirs
    forced = set(np.flatnonzero(mand).tolist()) | {end}
    stack = list(forced) if preds else []
    while stack:
        v = stack.pop()
        for a in preds.get(v, ()):
            if a not in forced:
                forced.add(a)
                stack.append(a)
    for v in forced - {end}:
        if not (mand[v] or opt[v]):
            return f"precedence requires terminal {v}, which is neither mandatory nor optional"
    mandeff = np.zeros(T, dtype=bool)
    mandeff[list(forced - {end})] = True

    tmin = _closure(np.where(np.isfinite(Tm), Tm, np.inf))
    cclos = _closure(C)
    # earliest departures, with the precedences (in topological order), and windows that cannot be met
    # (on Python floats: the same arithmetic as numpy's, without its per-element cost)
    tl, el, ll, sl, ok = tmin.tolist(), early.tolist(), late.tolist(), serv.tolist(), servable.tolist()
    est = [math.inf] * T
    for v in topo:
        if v == 0 or v == end or not ok[v] or v in why:
            continue
        a = dep0 + tl[0][v]
        for p in preds.get(v, ()):
            if p in why or not ok[p]:
                why.setdefault(v, f"terminal {v} needs terminal {p} first, which cannot be served")
                break
            a = max(a, est[p] + tl[p][v])
        if v in why:
            continue
        if not math.isfinite(a):
            why[v] = f"terminal {v} cannot be reached from the start"
            continue
        st = max(a, el[v])
        if st > ll[v]:
            if any(est[p] + tl[p][v] > ll[v] for p in preds.get(v, ())):
                why[v] = (f"terminal {v}'s window closes at {ll[v]:g}, before its precedence "
                          f"predecessors can be served and left")
            else:
                why[v] = f"terminal {v}'s window closes at {ll[v]:g}, before it can be reached ({st:g})"
            continue
        est[v] = st + sl[v]
        arr_end = max(est[v] + tl[v][end], el[end])
        if arr_end > ll[end]:
            why[v] = (f"terminal {v} cannot be served and the end reached before the end's window closes "
                      f"at {ll[end]:g}")
            continue
    for v in sorted(forced - {end}):
        if v in why:
            return why[v]
    for v in list(why):
        servable[v] = False
    mand_only = servable & mandeff
    for a, b in problem.precedence:
        if a != 0 and 0 < b < end and servable[b] and not (0 < a < end and servable[a]):
            servable[b] = False
    # leg bounds over the terminals that can still take part
    part = servable.copy()
    part[0] = True
    into = servable.copy()
    into[end] = True  # the diagonal of C is inf, so a terminal's own row never counts
    minin = np.where(into, np.where(part[:, None], C, np.inf).min(axis=0), 0.0)
    cand = np.flatnonzero(servable[: end]).astype(np.int64)
    W = max(1, (T + 63) // 64)
    premask = np.zeros((T, W), dtype=np.uint64)
    for b, ps in preds.items():
        for a in ps:
            premask[b, a >> 6] |= np.uint64(1) << np.uint64(a & 63)
    optlb = np.where(opt & servable & ~mandeff, np.minimum(minin, reward), 0.0)
    lost = opt & ~servable
    rlost = float(reward[lost].sum())
    mord = np.flatnonzero(mand_only)
    mord = mord[np.argsort(late[mord], kind="stable")].astype(np.int64)
    if mord.size:
        sub = tmin[:, mord]
        rowmax = np.where(np.isfinite(sub), sub, np.inf).max(axis=1)
    else:
        rowmax = np.zeros(T)
    has_windows = bool(np.isfinite(late[servable]).any() or math.isfinite(late[end]))
    objective = OBJECTIVES.index(problem.objective)
    budget = math.inf if problem.budget is None else float(problem.budget)
    return _Prep(
        T=T, W=W, C=C, Tm=Tm, tmin=tmin, cclos=cclos, cclos_end=np.ascontiguousarray(cclos[:, end]), early=early,
        late=late, serv=serv, cand=cand, premask=premask, mandeff=mandeff, isopt=opt & servable,
        reward=reward, minin=minin, optlb=optlb, mord=mord, rowmax=np.ascontiguousarray(rowmax),
        # the kernels compare a walk's cost with the budget and its float slack (evaluate_order's rule)
        budget=budget + budget_slack(budget) if math.isfinite(budget) else budget,
        btol=budget_slack(budget) if math.isfinite(budget) else 0.0, rlost=rlost,
        objective=objective, use_cost=objective != 1 or problem.budget is not None,
        use_time=objective == 1 or has_windows, dep0=dep0,
        lbm0=float(minin[mand_only].sum() + minin[end]), lbo0=float(optlb.sum()),
        orem0=float(reward[opt & servable].sum()), need0=int(mand_only.sum()),
    )


class _Stage:
    """The labels of one stage (or the buffers of the next): parallel arrays."""

    FIELDS = (("S", np.uint64), ("last", np.int64), ("cost", np.float64), ("time", np.float64),
              ("lbm", np.float64), ("lbo", np.float64), ("orem", np.float64), ("rew", np.float64),
              ("need", np.int64), ("par", np.int64),  # the labels; the next stage's table:
              ("alive", np.bool_), ("nxt", np.int64), ("head", np.bool_))

    def __init__(self, cap: int, W: int) -> None:
        self.cap = cap
        self.W = W
        for name, dt in self.FIELDS:
            shape = (cap, W) if name == "S" else (cap,)
            setattr(self, name, np.empty(shape, dtype=dt))

    @staticmethod
    def bytes_per_label(W: int) -> int:
        return 8 * W + 8 * 10 + 2 + 16  # fields + two table slots

    def grow(self, cap: int) -> None:
        for name, _ in self.FIELDS:
            old = getattr(self, name)
            new = np.empty((cap,) + old.shape[1:], dtype=old.dtype)
            new[: self.cap] = old
            setattr(self, name, new)
        self.cap = cap

    def take(self, idx: np.ndarray) -> _Stage:
        out = _Stage.__new__(_Stage)
        out.W = self.W
        out.cap = int(idx.size)
        for name, _ in self.FIELDS[:10]:  # the table's bookkeeping stays behind
            setattr(out, name, np.ascontiguousarray(getattr(self, name)[idx]))
        return out


class _Sweep:
    """One stage-by-stage run of the kernel: exact (``beam`` 0) or a beam search."""

    def __init__(self, P: _Prep, inc: np.ndarray, memory_limit: int, deadline: float | None) -> None:
        self.P = P
        self.inc = inc
        self.inc_idx = np.full(1, -1, dtype=np.int64)
        self.memory_limit = memory_limit
        self.deadline = deadline
        self.history: list[tuple[np.ndarray, np.ndarray]] = []
        self.hist_labels = 0
        self.created = 0
        self.best_order: list[int] | None = None
        self.tmp = np.zeros(P.W, dtype=np.uint64)
        self.unm = np.zeros(_KCAP + 1, dtype=np.int64)
        # completion bounds over some mandatory waypoints, once a stage is large (see _bounds)
        self.hk = np.zeros((1, 1))
        self.qterm = np.zeros(0, dtype=np.int64)
        self.qbit = np.full(P.T, -1, dtype=np.int64)
        self.bounded = not P.bounds_cut

    def _bounds(self) -> None:
        """Turn on the completion bounds: ``hk`` over the :data:`_STAGE_BOUND_MAX` mandatory
        waypoints that close last (they stay unserved longest, so they bound the most labels); the
        cheapest order through some of the waypoints left is a lower bound on one through all."""
        P = self.P
        self.bounded = True
        size = min(_STAGE_BOUND_MAX, int(P.mord.size))
        while size > 1 and (1 << size) * (P.T + 1) * 8 > _STAGE_BOUND_BYTES:
            size -= 1  # many terminals: fewer waypoints in the bound, so its table stays small
        q = P.mord[P.mord.size - size:].astype(np.int64)
        self.hk = small_kernel.completion_bounds(P.T, np.arange(P.T, dtype=np.int64), q, P.cclos, P.T - 1)
        self.qterm = q
        self.qbit[q] = np.arange(q.size)

    def _root(self) -> _Stage:
        P = self.P
        s = _Stage(1, P.W)
        s.S[0] = 0
        s.last[0] = 0
        s.cost[0] = 0.0
        s.time[0] = P.dep0
        s.lbm[0] = P.lbm0
        s.lbo[0] = P.lbo0
        s.orem[0] = P.orem0
        s.rew[0] = 0.0
        s.need[0] = P.need0
        s.par[0] = -1
        return s

    def _order(self, idx: int) -> list[int]:
        order = []
        for last, par in reversed(self.history):
            order.append(int(last[idx]))
            idx = int(par[idx])
        order.reverse()
        order[0] = 0
        return order + [self.P.T - 1]

    def _guard(self, cap: int, cur: int) -> None:
        need = (cap + cur) * _Stage.bytes_per_label(self.P.W) + 16 * self.hist_labels
        if need > self.memory_limit:
            raise SolverLimitError(
                f"mission dp: {cap + cur + self.hist_labels:,} labels need about {need / 2**20:,.0f} MiB, "
                f"over the memory limit of {self.memory_limit / 2**20:,.0f} MiB"
            )

    def run(self, beam: int = 0, key: int = 0) -> tuple[str, float | None, int]:
        """Sweep the stages; return ``("done" | "deadline", bound, stage)``."""
        P = self.P
        cur = self._root()
        self.history.append((cur.last.copy(), cur.par.copy()))
        self.hist_labels += 1
        L = 1
        stage = 0
        ncand = max(1, int(P.cand.size))
        while L > 0:
            if self.deadline is not None and _time.perf_counter() >= self.deadline:
                return "deadline", self._bound(cur, L), stage
            if not self.bounded and L >= _STAGE_BOUND_FROM:
                self._bounds()
            cap = max(1024, min(4 * L * ncand, 1 << 16))
            self._guard(cap, L)
            nxt = _Stage(cap, P.W)
            table = np.full(1 << max(11, (2 * cap - 1).bit_length()), -1, dtype=np.int64)
            cnt = np.zeros(2, dtype=np.int64)
            pos = 0
            while pos < L:
                hi = min(L, pos + _CHUNK)
                pos = dp_kernel.expand(
                    pos, hi, cur.S, cur.last, cur.cost, cur.time, cur.lbm, cur.lbo, cur.orem, cur.rew,
                    cur.need, nxt.S, nxt.last, nxt.cost, nxt.time, nxt.lbm, nxt.lbo, nxt.orem, nxt.rew,
                    nxt.need, nxt.par, nxt.alive, nxt.nxt, nxt.head, cnt, table, P.C, P.Tm, P.tmin,
                    P.cclos_end, P.early, P.late, P.serv, P.cand, P.premask, P.mandeff, P.isopt, P.reward,
                    P.minin, P.optlb, P.mord, P.rowmax, P.T - 1, P.budget, P.btol, P.rlost, P.objective,
                    P.use_cost, P.use_time, _KCAP, self.inc, self.inc_idx, self.tmp, self.unm, self.hk,
                    self.qterm, self.qbit,
                )
                if self.inc_idx[0] >= 0:
                    self.best_order = self._order(int(self.inc_idx[0]))
                    self.inc_idx[0] = -1
                if self.deadline is not None and _time.perf_counter() >= self.deadline:
                    return "deadline", self._bound(cur, L), stage
                if pos < hi:  # the next stage's buffers are full
                    n = int(cnt[0])
                    if n + ncand > nxt.cap:
                        self._guard(2 * nxt.cap, L)
                        nxt.grow(2 * nxt.cap)
                    if 2 * (n + ncand) > table.size:
                        table = np.full(2 * table.size, -1, dtype=np.int64)
                        dp_kernel.rehash(nxt.S, nxt.last, nxt.head, n, table)
            self.created += int(cnt[0])
            idx = np.flatnonzero(nxt.alive[: int(cnt[0])])
            if beam and idx.size > beam:
                if key == 0:
                    score = nxt.cost[idx] + nxt.lbm[idx] + nxt.lbo[idx]
                    if P.objective == 2:
                        score = np.lexsort((nxt.cost[idx], -nxt.rew[idx]))
                        idx = idx[score[:beam]]
                    else:
                        idx = idx[np.argsort(score, kind="stable")[:beam]]
                else:
                    idx = idx[np.argsort(nxt.time[idx], kind="stable")[:beam]]
                idx.sort()
            cur = nxt.take(idx)
            L = int(idx.size)
            stage += 1
            self.history.append((cur.last, cur.par))
            self.hist_labels += L
        return "done", None, stage

    def _bound(self, cur: _Stage, L: int) -> float:
        """A proved bound on the optimum when the sweep stops at ``cur`` (see the module's Notes)."""
        P = self.P
        found = self.inc[3] != 0.0
        if P.objective == 0:
            lb = np.maximum(cur.cost[:L] + cur.lbm[:L] + cur.lbo[:L],
                            cur.cost[:L] + P.cclos_end[cur.last[:L]]) + P.rlost
            b = float(lb.min()) if L else math.inf
            return min(b, float(self.inc[0])) if found else b
        if P.objective == 1:
            ea = np.maximum(cur.time[:L] + P.tmin[cur.last[:L], P.T - 1], P.early[P.T - 1])
            b = float(ea.min()) if L else math.inf
            return min(b, float(self.inc[0])) if found else b
        ub = float((cur.rew[:L] + cur.orem[:L]).max()) if L else -math.inf
        return max(ub, float(self.inc[0])) if found else ub


def _root_bound(P: _Prep) -> float:
    """A proved bound on the optimum from the start's label alone (see ``_Sweep._bound``)."""
    end = P.T - 1
    if P.objective == 0:
        return max(P.lbm0 + P.lbo0, float(P.cclos_end[0])) + P.rlost
    if P.objective == 1:
        return max(P.dep0 + float(P.tmin[0, end]), float(P.early[end]))
    return P.orem0


def _rollout(P: _Prep, n: int, term: np.ndarray, pmask: np.ndarray, mlist: np.ndarray, needmask: int,
             hk: np.ndarray, inc: np.ndarray) -> list[int] | None:
    """The dense sweep's incumbent ``inc`` (cost objective) replaced by
    :func:`~mustpass.solvers.missions.small_kernel.rollout`'s walk through the mandatory waypoints
    where that is better; the walk (terminals) when it is, else ``None``."""
    walk = np.empty(mlist.size, dtype=np.int64)
    end = P.T - 1
    c = small_kernel.rollout(n, term, pmask, mlist, hk, P.C, P.Tm, P.tmin, P.early, P.late, P.serv, end,
                             P.dep0, P.budget, walk)
    if not math.isfinite(c):
        return None
    left = float(sum(P.reward[term[j]] for j in range(n) if not needmask >> j & 1))  # optional, unserved
    value = c + left + P.rlost
    if inc[2] != 0.0 and value >= inc[0]:
        return None
    inc[0], inc[1], inc[2], inc[3] = value, c, 1.0, -1.0
    return [0, *term[walk].tolist(), end]


def _dense(P: _Prep, limit: int, deadline: float | None, seed: tuple[np.ndarray, list[int]] | None = None,
           bound_from: int | None = None) -> tuple[str, list[int] | None, int, str] | None:
    """The dense subset sweep: ``(state, order, labels, source)``, ``state`` ``"done"`` or ``"deadline"``,
    ``source`` where the order comes from (``"beam0"``: the seed, ``"walk"``: the first walk,
    ``"dense"``: the sweep, ``""``: none);
    ``None`` when a state overflows its Pareto buffer or the tables would pass ``limit`` bytes.
    ``seed``: an incumbent ``(inc, order)`` found before (the stage-wise kernel's ``inc``), which the
    sweep's cuts start from and which stands unless a strictly better walk is found. ``bound_from``:
    the labels from which the completion bounds and the first walk join (:data:`_SMALL_BOUND_FROM`
    when ``None``)."""
    n = int(P.cand.size)
    term = P.cand.astype(np.int64)
    local = {int(t): i for i, t in enumerate(term)}
    pmask = np.zeros(n, dtype=np.int64)
    needmask = optmask = 0
    for j, tj in enumerate(term):
        for w in range(P.W):
            word = int(P.premask[tj, w])
            while word:
                b = (word & -word).bit_length() - 1
                word &= word - 1
                pmask[j] |= 1 << local[64 * w + b]
        needmask |= int(P.mandeff[tj]) << j
        optmask |= int(P.isopt[tj]) << j
    mlist = np.array([j for j in range(n) if needmask >> j & 1], dtype=np.int64)
    full = 1 << n
    states = full * n
    cap = 1 << 12
    per_label = 8 + 8 + 4 + 1
    if states * 5 + full * 6 + cap * per_label > limit:
        return None
    off = np.empty(states, dtype=np.int32)
    cnt = np.zeros(states, dtype=np.int8)
    live = np.zeros(full, dtype=np.bool_)
    live[0] = True
    queue = np.empty(full, dtype=np.int32)
    queue[0] = 0
    queued = np.zeros(full, dtype=np.bool_)
    queued[0] = True
    tail = np.ones(1, dtype=np.int64)
    pool = [np.empty(cap, dtype=np.float64), np.empty(cap, dtype=np.float64),
            np.empty(cap, dtype=np.int32), np.empty(cap, dtype=np.int8)]
    pool[0][0] = 0.0
    pool[1][0] = P.dep0
    pool[2][0] = -1
    pool[3][0] = -1
    top = np.ones(1, dtype=np.int64)
    inc = np.zeros(4)
    seed_from = "beam0"
    if seed is not None:  # the stage-wise kernel's layout: [value, cost, reward, found]
        inc[0], inc[1], inc[2] = seed[0][0], seed[0][1], 1.0
        inc[3] = -1.0  # the seed's walk, not a label of the pool
    kmax = min(_SMALL_LABELS, 127)  # a state's label count is an int8
    buf = (np.empty(kmax), np.empty(kmax), np.empty(kmax, dtype=np.int64))
    end = P.T - 1
    bound_from = _SMALL_BOUND_FROM if bound_from is None else bound_from
    hk = np.zeros((1, n + 1))  # no completion bound until the sweep proves big enough to need one
    bounded = not P.bounds_cut
    head = calls = 0
    while head < tail[0]:
        if deadline is not None and _time.perf_counter() >= deadline:
            break
        if not bounded and calls:  # the first call stopped at its room: a wide sweep
            bounded = True
            hk = small_kernel.completion_bounds(n, term, mlist, P.cclos, end)
            if P.objective == 0:
                walk = _rollout(P, n, term, pmask, mlist, needmask, hk, inc)
                if walk is not None:
                    seed, seed_from = (inc.copy(), walk), "walk"
                    if not optmask and inc[1] <= hk[-1, n] + 1e-9 * max(1.0, abs(hk[-1, n])):
                        # the walk costs the relaxation's optimum (every waypoint mandatory): proved
                        return "done", walk, int(top[0]) - 1, seed_from
        room = bound_from + n * kmax if not bounded else int(top[0]) + _SMALL_CHUNK_LABELS
        calls += 1
        head = small_kernel.sweep(
            head, head + _SMALL_CHUNK, room, queue, tail, queued, n, term,
            pmask, mlist, needmask, optmask, P.C, P.Tm, P.tmin, P.cclos_end, P.early, P.late, P.serv,
            P.minin, P.reward, P.optlb, hk, P.T - 1, P.budget, P.btol, P.rlost, P.objective, P.use_cost, P.use_time, off, cnt, live, *pool, top,
            inc, *buf,
        )
        if head == small_kernel.OVERFLOW:
            return None
        if int(top[0]) + n * kmax > cap:  # the pool may not hold the next subset's labels
            cap *= 2
            if states * 5 + full * 6 + cap * per_label > limit:
                return None
            for k, old in enumerate(pool):
                new = np.empty(cap, dtype=old.dtype)
                new[: old.size] = old
                pool[k] = new
    order = None
    source = ""
    if inc[2] != 0.0 and inc[3] < 0:
        order, source = seed[1], seed_from  # type: ignore[index]
    elif inc[2] != 0.0:
        source = "dense"
        order = []
        q = int(inc[3])
        while q > 0:
            order.append(int(term[pool[3][q]]))
            q = int(pool[2][q])
        order = [0, *reversed(order), P.T - 1]
    return ("done" if head >= tail[0] else "deadline"), order, int(top[0]) - 1, source


def solve_mission_dp(
    problem: MissionProblem, *, deadline: float | None = None, memory_limit: int | None = None
) -> MissionResult:
    """Solve ``problem`` exactly by label-setting dynamic programming (see the module's Notes).

    Parameters
    ----------
    problem:
        The mission.
    deadline:
        An absolute :func:`time.perf_counter` time; when it passes, the best walk found so far is
        returned as ``"feasible"`` with a proved bound (``"unknown"`` when there is none).
    memory_limit:
        Bytes the labels may take (:data:`DEFAULT_MEMORY_LIMIT` when ``None``); beyond it
        :class:`~mustpass.errors.SolverLimitError` is raised.

    Returns
    -------
    MissionResult
        ``"optimal"`` (proved), ``"feasible"``, ``"infeasible"`` (proved: no walk meets every
        constraint; ``message`` says why where a cheap reason is known) or ``"unknown"``. ``nodes``
        counts the labels created; ``extra`` holds ``stages``, ``seconds`` and ``incumbent_from``.

    Examples
    --------
    >>> from mustpass.solvers.missions.problem import problem_from_matrix
    >>> p = problem_from_matrix([[0, 1, 5, 9], [1, 0, 1, 5], [5, 1, 0, 1], [9, 5, 1, 0]],
    ...                         mandatory=[1, 2], windows={2: (0, 3)})
    >>> r = solve_mission_dp(p)
    >>> r.status, r.order, r.value
    ('optimal', [0, 1, 2, 3], 3.0)
    """
    t0 = _time.perf_counter()
    _check(problem)
    P = _prepare(problem)
    if isinstance(P, str):
        return MissionResult("infeasible", message=P, extra={"seconds": _time.perf_counter() - t0})
    limit = DEFAULT_MEMORY_LIMIT if memory_limit is None else int(memory_limit)
    n = int(P.cand.size)
    dense = None
    if n <= _SMALL_MAX and (deadline is None or n < _BEAM_MIN
                            or deadline - _time.perf_counter() >= _SMALL_STATE_S * n * 2**n):
        seed, created = None, 0
        if P.objective == 0 and P.isopt.any() and n >= _SEED_MIN:
            # prize-collecting: a beam's walk first, for the sweep's incumbent cut
            inc = np.zeros(4)
            sw = _Sweep(P, inc, limit, deadline)
            sw.run(beam=BEAM_WIDTH, key=0)
            created = sw.created
            if sw.best_order is not None:
                seed = (inc, sw.best_order)
        dense = _dense(P, limit, deadline, seed)
    if dense is not None:
        state, best, labels, source = dense
        extra = {"sweep": "dense", "stages": int(P.cand.size) + 1 if state == "done" else 0, "seconds": 0.0,
                 "incumbent_from": source}
        return _result(problem, state, best, _root_bound(P), created + labels, extra, t0)
    return _staged(problem, P, limit, deadline, t0)


def _staged(problem: MissionProblem, P: _Prep, limit: int, deadline: float | None, t0: float) -> MissionResult:
    """The stage-wise sweep, after the beam searches when there are :data:`_BEAM_MIN` waypoints or more."""
    inc = np.zeros(4)
    best: list[int] | None = None
    source = ""
    created = 0
    if P.cand.size >= _BEAM_MIN:
        # by bound, then by time; a wider beam by time when neither found a walk
        for key, width in ((0, BEAM_WIDTH), (1, BEAM_WIDTH), (1, 8 * BEAM_WIDTH)):
            if width > BEAM_WIDTH and best is not None:
                break
            sw = _Sweep(P, inc, limit, deadline)
            state, _, _ = sw.run(beam=width, key=key)
            created += sw.created
            if sw.best_order is not None:
                best, source = sw.best_order, f"beam{key}" + ("" if width == BEAM_WIDTH else "-wide")
            if state == "deadline":
                break
    sw = _Sweep(P, inc, limit, deadline)
    state, bound, stages = sw.run()
    created += sw.created
    if sw.best_order is not None:
        best, source = sw.best_order, "sweep"
    extra = {"sweep": "stages", "stages": stages, "seconds": 0.0, "incumbent_from": source}
    return _result(problem, state, best, bound, created, extra, t0)


def _result(problem: MissionProblem, state: str, best: list[int] | None, bound: float | None, created: int,
            extra: dict, t0: float) -> MissionResult:
    """The result of a sweep that ended in ``state`` with the walk ``best`` and the ``bound``."""
    extra["seconds"] = _time.perf_counter() - t0
    if best is None:
        if state == "done":
            return MissionResult("infeasible", message="no walk meets every constraint", nodes=created,
                                 extra=extra)
        return MissionResult("unknown", bound=bound, message="deadline reached before a walk was found",
                             nodes=created, extra=extra)
    check = evaluate_order(problem, best)
    if not check.feasible:  # the kernel and the reference disagree: never report such a walk
        raise AssertionError(f"mission dp built an infeasible walk {best}: {check.reason}")
    if state == "done":
        return MissionResult("optimal", order=best, value=check.value, bound=check.value, nodes=created,
                             extra=extra)
    if problem.objective == "reward":
        bound = max(float(bound), float(check.value)) if bound is not None else None
    else:
        bound = min(float(bound), float(check.value)) if bound is not None else None
    return MissionResult("feasible", order=best, value=check.value, bound=bound,
                         message="deadline reached", nodes=created, extra=extra)


def _warm() -> None:
    """A 3-terminal mission by both sweeps (the dense one with its completion bounds and first walk
    too), and one rehash: every kernel, with the engine's types."""
    from mustpass.solvers.missions.problem import problem_from_matrix

    problem = problem_from_matrix([[0, 1, 2], [1, 0, 1], [2, 1, 0]], mandatory=[1])
    P = _prepare(problem)
    assert not isinstance(P, str)
    _dense(P, DEFAULT_MEMORY_LIMIT, None)
    _dense(P, DEFAULT_MEMORY_LIMIT, None, bound_from=-1000)  # bounds from the first subset
    _staged(problem, P, DEFAULT_MEMORY_LIMIT, None, _time.perf_counter())
    dp_kernel.rehash(np.zeros((1, 1), dtype=np.uint64), np.zeros(1, dtype=np.int64),
                     np.ones(1, dtype=np.bool_), 1, np.full(2, -1, dtype=np.int64))


load_kernels("missions_dp", _warm)
