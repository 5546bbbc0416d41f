"""``ilp``: branch and cut over the metric closure with HiGHS.

Notes
-----
Circuit nodes are the terminals ``0 = s, 1..k, k+1 = d`` (``T = k + 2``); a
Hamiltonian path ``s -> d`` is a Hamiltonian circuit through a fixed link
``d -> s``. Two formulations:

* Directed graphs (asymmetric closure): a binary ``x_ij`` per usable arc (finite
  distance, not into ``s``, not out of ``d``, not ``s -> d`` since ``k >= 1``).
  The fixed arc ``d -> s`` is implicit: out-degree 1 for every terminal but
  ``d``, in-degree 1 for every terminal but ``s``. Only sets ``S`` of mandatory
  terminals need subtour elimination (by flow conservation a set holding ``s``
  or ``d`` but not both is always entered); the cut ``x(delta-(S)) >= 1`` and
  the clique form ``x(E(S)) <= |S| - 1`` are equivalent under the degree rows,
  and the one with fewer non-zeros is added.
* Undirected graphs (symmetric closure): one binary per unordered pair, degree
  2 everywhere, the edge ``{s, d}`` fixed to 1 at cost 0 (distinct circuit nodes
  even when ``s`` and ``d`` are the same graph node). Subtour cuts
  ``x(delta(S)) >= 2``, or ``x(E(S)) <= |S| - 1`` on ``S`` or its complement,
  whichever is sparsest.

``T = 3`` (one mandatory node) has a single order and is answered directly.

Subtour cuts are added lazily. At the root, LP relaxations are separated exactly
(support components, then Stoer–Wagner minimum cuts — every phase cut below 2 is
added — for the symmetric model, or a max-flow ``s -> t`` per terminal with
``scipy.sparse.csgraph.maximum_flow`` for the directed one) until no cut is
violated or the bound stalls for 20 rounds. The last root LP gives a greedy tour
(arcs by decreasing LP value) and reduced costs: before each MIP a column whose
reduced cost lifts the root bound above the incumbent is fixed (it is 0 in every
better tour; a MIP made infeasible by this proves the incumbent optimal). Then
a loop of MIP solves: HiGHS 1.16's Python interface cannot add lazy rows from a
callback (``kCallbackMipDefineLazyConstraints`` exists but
``HighsCallbackInput`` carries no cut fields), so each MIP is solved to
optimality over the current cuts, the subtours of its optimum *and* of every
integer solution HiGHS met on the way (``cbMipSolution``) are cut off, and the
MIP is solved again. Subtour solutions are patched into tours (cheapest splice
of each cycle into the ``s -> d`` path, then 2-opt/or-opt) to improve the
incumbent, whose first value is
:func:`~mustpass.search.heuristics.heuristic_order`. The deadline reaches HiGHS
as ``time_limit`` and through ``cbMipInterrupt``.

Fractional separation at the root pays by large factors from k = 40 on, and
reduced-cost fixing by about 2x on undirected graphs; no MIP start is given
(with presolve on, HiGHS 1.16 can then declare a wrong optimum). The
measurements, and what else was tried and dropped, are in
``benchmarks/results/ilp_notes.md``.

Precedence (:func:`~mustpass.solvers.ilp.mission.solve_mission`): for a pair
``a`` before ``b`` (both waypoints) and a set ``S`` holding ``s`` and ``b`` but
neither ``a`` nor ``d``, the path starts in ``S``, leaves it to serve ``a``,
comes back to serve ``b`` and leaves again for ``d``: it leaves ``S`` at least
twice. Directed model: ``x(delta+(S)) >= 2`` (the implicit ``d -> s`` arc enters
``S`` and is not counted); with out-degree 1 in ``S`` this is ``x(E(S)) <= |S| -
2``, and with in-degree 1 in ``S`` but at ``s``, ``x(delta-(S)) >= 1``.
Symmetric model: the path crosses ``S``'s boundary an odd number of times, so at
least 3; the fixed edge ``{s, d}`` crosses it too (``s`` in ``S``, ``d`` not),
so the cut over the path's columns, the fixed one left out, is ``>= 3``
(``x(delta(S)) >= 4`` with it), equivalently ``x(E(S)) <= |S| - 2`` and the same
for the complement; the sparsest form is added. The cuts are separated on every
integer solution (``S`` the prefix of its ``s -> d`` path up to each ``b``
served without its ``a`` before it, subtours or not) and at the root, once no
subtour cut is violated, exactly by one max-flow ``s -> d`` per pair with
unbounded arcs ``s -> b`` and ``a -> d``. An integer optimum is a tour only when
it also meets every precedence. Tours found on the way (the heuristic walk, the
patched and greedy tours) are made to meet the precedences before they are
offered. The pairs are closed under transitivity, and no column is made for a
leg that breaks one (``b -> a`` directed; ``s`` to ``b``, ``a`` to ``d``). With
precedences the directed model is used and gets position columns too
(Miller–Tucker–Zemlin rows ``u_j >= u_i + 1`` on every arc taken and ``u_b >=
u_a + 1`` per pair), so that every integer solution is a tour that meets them and
one MIP solve settles the mission: by cuts alone each MIP optimum breaks another
precedence and the rounds crawl (15 waypoints, 7 pairs, directed geometric
graph: 11 MIP solves in 20 s left a walk of 5135 over a bound of 5037; with
positions one solve proved the optimum, 5073, in 10 s). ``positions=False`` (and the symmetric model, which has no
arc directions) keeps to the cuts. A budget is checked against the proved
optimum (or a lower bound above it proves the mission infeasible).

The package holds the model (:mod:`~mustpass.solvers.ilp.model`), the
separation routines (:mod:`~mustpass.solvers.ilp.separation`), the run
(:mod:`~mustpass.solvers.ilp.loop`) and the mission engine
(:mod:`~mustpass.solvers.ilp.mission`).

Tolerances: an arc is "in" an integer solution when ``x > 0.5``; HiGHS runs with
``mip_rel_gap = 0`` and its default ``mip_abs_gap = 1e-6``, so optimality is
exact for integral costs and up to ``1e-6`` for float costs. A tour is declared
optimal when its closure cost is within ``1e-6 + 1e-9 |cost|`` of the best
bound. ``lower_bound`` is the largest bound proved by any relaxation (root LP,
or a MIP's dual bound, which with fixed columns bounds every tour better than
the incumbent), capped at the incumbent's cost; the reported cost is
``inst.closure.order_cost(order)``.
"""

from __future__ import annotations

from mustpass.solvers.calibration import estimator
from mustpass.solvers.ilp.loop import solve_ilp
from mustpass.solvers.ilp.mission import solve_mission
from mustpass.solvers.spec import SolverSpec

__all__ = ["solve_ilp", "solve_mission"]


SPEC = SolverSpec(
    name="ilp",
    run=solve_ilp,
    exact=True,
    anytime=True,
    max_k=None,
    estimate=estimator("ilp"),
    description="HiGHS branch and cut over the closure (lazy subtour cuts, min-cut separation at the root); exact and anytime",
    constraints=frozenset({"precedence", "legs", "budget", "start_time"}),
    mission_run=solve_mission,
)
