"""Rows that SCIP constraint handlers add as global cuts, shared by the branch and cut engines
(:mod:`~mustpass.solvers.bac.tree`, :mod:`~mustpass.solvers.missions.bc`,
:mod:`~mustpass.solvers.missions.orienteering`). It calls only methods of the model it is given, so
importing it does not import PySCIPOpt."""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

__all__ = ["add_cut"]


def add_cut(m: Any, name: str, terms: Iterable[tuple[Any, float]], lhs: float | None, rhs: float | None,
            force: bool, removable: bool = True) -> bool:
    """Add ``lhs <= sum coef * var <= rhs`` (``None``: no side) over ``terms`` (transformed
    variables and their coefficients) to model ``m`` as a global cut, kept in SCIP's cut pool;
    whether SCIP found the node infeasible with it."""
    row = m.createEmptyRowUnspec(name=name, lhs=lhs, rhs=rhs, local=False, removable=removable)
    m.cacheRowExtensions(row)
    for var, coef in terms:
        m.addVarToRow(row, var, coef)
    m.flushRowExtensions(row)
    infeasible = m.addCut(row, forcecut=force)
    m.addPoolCut(row)
    m.releaseRow(row)
    return bool(infeasible)
