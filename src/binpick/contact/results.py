"""Status values shared by the contact solvers: outcomes are values, not exceptions."""

from __future__ import annotations

import enum

from pydrake.solvers import SolutionResult


class SolveStatus(enum.StrEnum):
    """What a contact optimisation found.

    FEASIBLE: a solution exists and is returned. INFEASIBLE: the solver proved
    none exists (e.g. no equilibrium, no force closure). FAILED: the solver
    stopped without an answer (iteration limit, numerical trouble); the
    result's ``message`` says why.
    """

    FEASIBLE = "feasible"
    INFEASIBLE = "infeasible"
    FAILED = "failed"


_INFEASIBLE = {SolutionResult.kInfeasibleConstraints, SolutionResult.kInfeasibleOrUnbounded,
               SolutionResult.kDualInfeasible}


def status_of(result) -> SolveStatus:
    """SolveStatus of a Drake MathematicalProgramResult."""
    if result.is_success():
        return SolveStatus.FEASIBLE
    if result.get_solution_result() in _INFEASIBLE:
        return SolveStatus.INFEASIBLE
    return SolveStatus.FAILED
