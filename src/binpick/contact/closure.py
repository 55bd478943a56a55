"""Force closure, the Ferrari-Canny epsilon quality, and wrench resistance.

Torques are divided by a length ``torque_scale`` (m) before forces and
torques are compared, so epsilon has units of force per unit normal force
and does not depend on the choice of metre vs millimetre. By default the
scale is the largest distance from the reference point to a contact.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass

import numpy as np
from pydrake.solvers import ClarabelSolver, MathematicalProgram
from scipy.optimize import linprog
from scipy.spatial import ConvexHull, QhullError

from binpick.contact.cones import ContactSet, contact_wrench_generators
from binpick.contact.forces import ForceSolution, balance_matrix, solve_contact_forces
from binpick.contact.results import SolveStatus, status_of
from binpick.errors import ScenarioError

log = logging.getLogger(__name__)

RANK_TOL = 1e-9  # singular values below this (relative) count as zero


@dataclass(frozen=True)
class ClosureResult:
    """Force closure of a contact set and its Ferrari-Canny quality.

    status: FEASIBLE when the solver answered (``force_closure`` says which way),
        FAILED when it did not. rank: of the wrench generators (6 needed).
    epsilon: the L1 Ferrari-Canny metric (0 when not in force closure).
    torque_scale: m, the length that divided torques.
    """

    status: SolveStatus
    force_closure: bool
    epsilon: float
    rank: int
    torque_scale: float
    solver: str
    solve_time: float
    message: str = ""


def default_torque_scale(contacts: ContactSet, p_FP) -> float:
    """m, the largest contact distance from P (1 m if every contact is at P)."""
    r = float(np.max(np.linalg.norm(contacts.p_FC - np.asarray(p_FP, float), axis=1)))
    return r if r > 0 else 1.0


def scaled_generators(contacts: ContactSet, edges: int, p_FP, torque_scale: float | None):
    """(K, 6) wrench generators about P with torques divided by the scale; and the scale."""
    if edges < 3:
        raise ScenarioError(f"edges={edges}; expected at least 3 friction-cone edges")
    L = default_torque_scale(contacts, p_FP) if torque_scale is None else float(torque_scale)
    if not (np.isfinite(L) and L > 0):
        raise ScenarioError(f"torque_scale={torque_scale}; expected a length > 0 (m)")
    W = contact_wrench_generators(contacts, edges, p_FP)
    W[:, :3] /= L
    return W, L


def epsilon_from_generators(W: np.ndarray) -> float:
    """The largest radius of a ball about 0 inside conv(W) (0 if 0 is not interior)."""
    if np.linalg.matrix_rank(W, tol=RANK_TOL * max(1.0, np.abs(W).max())) < W.shape[1]:
        return 0.0
    try:
        hull = ConvexHull(W)
    except QhullError as e:
        log.debug("qhull failed (%s); treating the hull as flat", str(e).splitlines()[0])
        return 0.0
    # Facets satisfy a.x + b <= 0 inside with unit a; the distance of 0 to a facet is -b.
    return max(0.0, float(np.min(-hull.equations[:, -1])))


def force_closure(contacts: ContactSet, *, edges: int = 8, p_FP=None,
                  torque_scale: float | None = None, backend: str = "drake") -> ClosureResult:
    """Does the contact wrench cone span R^6?

    True iff the generators G have rank 6 and some strictly positive
    combination sums to zero (an LP: G a = 0, a >= 1). backend: "drake"
    (MathematicalProgram + Clarabel) or "scipy" (linprog, HiGHS), for
    cross-checks. Also reports epsilon. p_FP: reference point (default the
    contacts' centroid), in F.
    """
    t0 = time.perf_counter()
    p_FP = contacts.p_FC.mean(axis=0) if p_FP is None else np.asarray(p_FP, float)
    W, L = scaled_generators(contacts, edges, p_FP, torque_scale)
    rank = int(np.linalg.matrix_rank(W, tol=RANK_TOL * max(1.0, np.abs(W).max())))
    K = len(W)
    if backend == "drake":
        prog = MathematicalProgram()
        a = prog.NewContinuousVariables(K, "a")
        prog.AddBoundingBoxConstraint(1.0, np.inf, a)
        prog.AddLinearEqualityConstraint(W.T, np.zeros(6), a)
        prog.AddLinearCost(np.ones(K), 0.0, a)
        solver = ClarabelSolver()
        result = solver.Solve(prog)
        status, name = status_of(result), solver.solver_id().name()
        message = str(result.get_solution_result())
    elif backend == "scipy":
        res = linprog(np.ones(K), A_eq=W.T, b_eq=np.zeros(6), bounds=(1.0, None), method="highs")
        status = {0: SolveStatus.FEASIBLE, 2: SolveStatus.INFEASIBLE}.get(res.status,
                                                                           SolveStatus.FAILED)
        name, message = "scipy-highs", res.message
    else:
        raise ScenarioError(f"backend={backend!r}; expected 'drake' or 'scipy'")
    if status is SolveStatus.FAILED:
        return ClosureResult(status, False, 0.0, rank, L, name, time.perf_counter() - t0, message)
    closure = status is SolveStatus.FEASIBLE and rank == 6
    eps = epsilon_from_generators(W) if closure else 0.0
    return ClosureResult(SolveStatus.FEASIBLE, closure, eps, rank, L, name,
                         time.perf_counter() - t0, message)


def ferrari_canny(contacts: ContactSet, *, edges: int = 8, p_FP=None,
                  torque_scale: float | None = None) -> float:
    """The L1 Ferrari-Canny epsilon: radius of the largest ball about the origin in the
    convex hull of the primitive (unit-normal-force) wrenches, torques over ``torque_scale``.
    """
    p_FP = contacts.p_FC.mean(axis=0) if p_FP is None else np.asarray(p_FP, float)
    W, _ = scaled_generators(contacts, edges, p_FP, torque_scale)
    return epsilon_from_generators(W)


def resist_wrench(contacts: ContactSet, w_ext_P, *, p_FP=(0.0, 0.0, 0.0), cone: str = "exact",
                  edges: int = 8) -> ForceSolution:
    """Contact forces (least total normal force) that cancel an external wrench.

    w_ext_P: (6,) [tau N m, f N] applied to the body about P, in F, e.g.
    ``spatial.gravity_wrench(m, p_PCm)``. Forces come back in F. INFEASIBLE
    means the contacts cannot resist it.
    """
    w = np.asarray(w_ext_P, float)
    if w.shape != (6,) or not np.all(np.isfinite(w)):
        raise ScenarioError(f"w_ext_P={w.tolist()}; expected 6 finite numbers [tau, f]")
    if cone not in ("exact", "polyhedral"):
        raise ScenarioError(f"cone={cone!r}; expected 'exact' or 'polyhedral'")
    N = len(contacts)
    A = balance_matrix(contacts.p_FC, contacts.n_F, np.zeros(N, int), np.full(N, -1),
                       np.asarray(p_FP, float)[None, :])
    return solve_contact_forces(A, -w, contacts.n_F, contacts.mu, contacts.torsion, cone, edges)
