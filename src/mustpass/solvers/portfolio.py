"""``auto``: pick the registered solver that proves fastest, or under a short limit
the one expected to stop closest to the optimum.

Rule
----
1. Candidates: every registered solver with an ``estimate`` whose ``max_k``
   admits the instance (the ``brute`` oracle and the ``paper`` baseline have none
   and are never chosen).
2. Take the exact candidate with the smallest estimated time to prove optimality.
3. Under a ``time_limit`` shorter than that estimate no proof is expected in time:
   take the *anytime* candidate with the smallest expected gap at that limit (ties:
   the smaller time estimate), so that the walk that comes back (status
   ``feasible``, with a bound) is as good as the calibration predicts.

Before the rule, one measured exception: on undirected graphs with at least
:data:`BAC_FROM_K` mandatory nodes, and no time limit or one of at least
:data:`BAC_MIN_LIMIT_S` seconds, ``bac`` (SCIP branch and cut) runs. In one run at
60 s each (``benchmarks/results/search_sttsp.md``, ``search_tsplib.md``), of the
instances of that size ``bac`` proved 7 of 9 Steiner TSP instances where ``ilp``
proved 4, and 9 of 18 TSPLIB files (152-318 cities) where ``ilp`` proved 8, faster
on all but pr152 and brg180; where neither proves in time, its walk is often the worse one
(gil262: 2,499 against 2,378), hence no short limits. It has no calibration model
yet, so the rule stands beside the ranking.

Estimates of the built-in solvers come from :mod:`mustpass.solvers.calibration`
(fitted by ``benchmarks/calibrate.py``, overridable with ``$MUSTPASS_CALIBRATION``);
a solver registered by the caller brings its own ``estimate`` and takes part with no
change here. Having no gap model, it counts as expected gap 0 when its estimate fits
the limit and 1 otherwise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from mustpass.problem import Instance
from mustpass.solvers.calibration import Calibration, estimate_time, expected_gap, load_calibration
from mustpass.solvers.registry import BUILTIN_TRAITS, SolverSpec, get_solver, loaded_spec, solver_names

__all__ = ["BAC_DIRECTED_BELOW_K", "BAC_DIRECTED_FROM_K", "BAC_DIRECTED_MIN_LIMIT_S", "BAC_FROM_K", "BAC_MIN_LIMIT_S", "BNB_TAIL_FROM_K",
           "choose_solver"]

#: Mandatory nodes from which ``auto`` runs ``bac`` on undirected graphs.
BAC_FROM_K = 150
#: The least time limit (seconds) under which that rule applies: under shorter ones
#: ``ilp``'s walks were the better ones where neither proved.
BAC_MIN_LIMIT_S = 30.0
#: Mandatory nodes from which ``auto`` runs ``bac`` on directed graphs: on fresh one-way and
#: asymmetric geometric graphs of 500-2,000 nodes with 40-150 mandatory nodes it proved 14 of 18
#: instances faster than ``ilp`` (the next best), in 0.61 of its time at the median; at 20-30
#: ``ilp`` or ``bnb`` was faster (``benchmarks/auto_fresh.py``; ``benchmarks/results/auto_fresh_770000.md``
#: and ``auto_fresh_directed_880000.md``).
BAC_DIRECTED_FROM_K = 40
#: Mandatory nodes from which the directed rule no longer applies: on TSPLIB's rbg323-rbg443
#: (323-443 nodes) ``ilp`` proved each within 6.9-13.9 s and ``bac`` two of four within 60 s
#: (``benchmarks/results/atsp/search_tsplib.md``); the fresh graphs above went to 150.
BAC_DIRECTED_BELOW_K = 200
#: The least time limit (seconds) under which the directed rule applies (those runs had 10 and 30 s).
BAC_DIRECTED_MIN_LIMIT_S = 10.0
#: Mandatory nodes from which ``auto`` no longer ranks ``bnb`` as a prover when another one can
#: take the instance: its time has a heavy tail there. On 20 fresh graphs of 500-2,000 nodes with
#: 30 or 40 mandatory nodes (the five families of ``benchmarks/auto_fresh.py``, two seed sets) it
#: took up to 26 times ``ilp``'s time, and timed out at 10 s where ``ilp`` proved in 0.034 s, while
#: ``ilp`` was never more than 3.3 times slower than it.
BNB_TAIL_FROM_K = 30


@dataclass(frozen=True)
class _Candidate:
    name: str
    exact: bool
    anytime: bool
    seconds: float
    calibrated: bool


def _is_builtin(spec: SolverSpec, cal: Calibration) -> bool:
    """A solver of this package that the calibration has a model for (a caller's
    solver registered under a built-in name keeps its own estimate)."""
    module = getattr(spec.run, "__module__", "") or ""
    return spec.name in cal.time and module.startswith("mustpass.solvers.")


def _candidates(inst: Instance, cal: Calibration) -> list[_Candidate]:
    """Every solver ``auto`` may choose for ``inst``: registered ones by their spec; a
    built-in one not yet imported by :data:`BUILTIN_TRAITS` and the calibration (its
    module is imported only if it is picked, or when the calibration has no model
    for it)."""
    out = []
    for name in solver_names()[1:]:
        spec = loaded_spec(name)
        if spec is None and name in BUILTIN_TRAITS:
            traits = BUILTIN_TRAITS[name]
            if traits is None:  # never auto's choice
                continue
            if name in cal.time:
                exact, anytime, max_k = traits
                if max_k is None or inst.k <= max_k:
                    out.append(_Candidate(name, exact, anytime, estimate_time(name, inst, calibration=cal), True))
                continue
        if spec is None:
            spec = get_solver(name)
        if spec.estimate is None or (spec.max_k is not None and inst.k > spec.max_k):
            continue
        if _is_builtin(spec, cal):
            out.append(_Candidate(name, spec.exact, spec.anytime, estimate_time(name, inst, calibration=cal), True))
        else:
            out.append(_Candidate(name, spec.exact, spec.anytime, float(spec.estimate(inst)), False))
    return out


def _gap(c: _Candidate, inst: Instance, time_limit: float, cal: Calibration) -> float:
    if c.calibrated:
        return expected_gap(c.name, inst, time_limit, calibration=cal)
    return 0.0 if c.seconds <= time_limit else 1.0


def _builtin(name: str) -> bool:
    """Whether the solver registered as ``name`` is the built-in one (not a caller's); imports nothing
    (a built-in name not loaded yet is the built-in one)."""
    spec = loaded_spec(name)
    if spec is None:
        return name in solver_names()
    return spec.run.__module__.startswith("mustpass.solvers.")


def choose_solver(
    inst: Instance, time_limit: float | None = None, *, calibration: Calibration | None = None
) -> tuple[SolverSpec, str]:
    """The solver ``auto`` runs on ``inst``, and a one-line reason.

    ``calibration`` defaults to :func:`~mustpass.solvers.calibration.load_calibration`
    (the shipped file, or ``$MUSTPASS_CALIBRATION``).
    """
    cal = calibration or load_calibration()
    directed = inst.graph.directed
    since, least = (BAC_DIRECTED_FROM_K, BAC_DIRECTED_MIN_LIMIT_S) if directed else (BAC_FROM_K, BAC_MIN_LIMIT_S)
    below = BAC_DIRECTED_BELOW_K if directed else math.inf
    if since <= inst.k < below and (time_limit is None or time_limit >= least) and _builtin("bac"):
        kind = "a directed" if directed else "an undirected"
        span = f"from {since} to {below - 1}" if math.isfinite(below) else f"from {since} on"
        return loaded_spec("bac") or get_solver("bac"), (f"{inst.k} mandatory nodes on {kind} graph: bac (branch "
                                                          f"and cut) {span}, measured faster than ilp there")
    cands = _candidates(inst, cal)
    exact = sorted((c for c in cands if c.exact and math.isfinite(c.seconds)), key=lambda c: c.seconds)
    if not exact:
        raise RuntimeError("no registered solver can take this instance")
    head = f"{inst.k} mandatory nodes"
    if inst.k >= BNB_TAIL_FROM_K and any(c.name != "bnb" for c in exact) and _builtin("bnb"):
        if any(c.name == "bnb" for c in exact):
            head += f" (bnb not ranked from {BNB_TAIL_FROM_K} on: a heavy tail)"
        exact = [c for c in exact if c.name != "bnb"]
    best = exact[0]
    ranking = " < ".join(f"{c.name} {c.seconds:.2g} s" for c in exact)
    if time_limit is None or math.isinf(time_limit) or best.seconds <= time_limit:
        within = "" if time_limit is None or math.isinf(time_limit) else f", within the {time_limit:g} s limit"
        return get_solver(best.name), f"{head}: {best.name} is the fastest prover{within} (est. {ranking})"
    anytime = [c for c in cands if c.anytime]
    over = f"{head}: proof by {best.name} est. {best.seconds:.2g} s exceeds the {time_limit:g} s limit"
    if not anytime:
        return get_solver(best.name), f"{over}; no anytime solver, so the fastest prover runs"
    scored = sorted(((_gap(c, inst, time_limit, cal), c.seconds, c) for c in anytime), key=lambda x: x[:2])
    gap, _, pick = scored[0]
    gaps = ", ".join(f"{c.name} {100 * g:.3g} %" for g, _, c in scored)
    also = ", also the fastest prover" if pick is best else ""
    return get_solver(pick.name), f"{over}; {pick.name} has the smallest expected gap at that limit{also} ({gaps})"
