"""``auto``: pick the fastest registered solver that proves optimality at this size.

Rule
----
1. Candidates: every registered solver with an ``estimate`` whose ``max_k``
   admits the instance (the ``brute`` oracle has none and is never chosen).
2. Take the exact candidate with the smallest estimated time to prove optimality.
3. Under a ``time_limit`` shorter than that estimate, take the *anytime*
   candidate with the smallest estimate instead, so that a walk comes back in time
   (status ``feasible`` with a bound when the proof does not fit).

Estimates are per-solver functions of the instance, calibrated by
``benchmarks/exact.py``; a solver registered later takes part with no change here.
"""

from __future__ import annotations

import math

from mustpass.problem import Instance
from mustpass.solvers.registry import SolverSpec, solver_specs

__all__ = ["choose_solver"]


def choose_solver(inst: Instance, time_limit: float | None = None) -> tuple[SolverSpec, str]:
    """The solver ``auto`` runs on ``inst``, and a one-line reason."""
    cands = [
        (s.estimate(inst), s)
        for s in solver_specs()
        if s.estimate is not None and (s.max_k is None or inst.k <= s.max_k)
    ]
    exact = sorted([c for c in cands if c[1].exact and math.isfinite(c[0])], key=lambda c: c[0])
    if not exact:
        raise RuntimeError("no registered solver can take this instance")
    est, best = exact[0]
    reason = f"{inst.k} mandatory nodes: {best.name} is the fastest prover (est. {est:.2g} s)"
    if time_limit is not None and est > time_limit:
        anytime = sorted([c for c in cands if c[1].anytime], key=lambda c: c[0])
        if anytime:
            a_est, a = anytime[0]
            head = f"{inst.k} mandatory nodes: proof by {best.name} est. {est:.2g} s exceeds the {time_limit:g} s limit; "
            if a is best:
                return a, head + f"{a.name} is anytime and returns its best walk in time"
            return a, head + f"{a.name} is anytime (est. {a_est:.2g} s)"
    return best, reason
