"""Contact forces that balance given wrenches: one SOCP (or LP) through MathematicalProgram.

The unknowns are a force f_i (3, N, in W) and, for soft contacts, a
torsional moment tau_i (N m, about n_i) per contact. Linear balance
``A x = b`` holds per body; each contact's force lies in its cone:

- exact: ``||f_t|| <= mu f_n`` (point), or the elliptic soft-finger cone
  ``sqrt(||f_t||^2 / mu^2 + tau^2 / torsion^2) <= f_n``;
- polyhedral: f_i is a non-negative combination of m cone edges, and
  ``|tau_i| <= torsion_i f_n``.

The cost is the total normal force, so the solver returns the least
squeezing that works. Clarabel solves it; a failure is a status.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from pydrake.solvers import ClarabelSolver, MathematicalProgram

from binpick.contact.cones import friction_cone_edges, tangent_basis
from binpick.contact.results import SolveStatus, status_of

CONES = ("exact", "polyhedral")


@dataclass(frozen=True)
class ForceSolution:
    """Contact forces found by ``solve_contact_forces``.

    forces: (N, 3) N, in W (nan when not FEASIBLE). torsion: (N,) N m about each normal.
    solve_time: s wall. residual: max |A x - b| at the solution.
    """

    status: SolveStatus
    forces: np.ndarray
    torsion: np.ndarray
    solver: str
    solve_time: float
    residual: float = float("nan")
    message: str = ""

    @property
    def feasible(self) -> bool:
        return self.status is SolveStatus.FEASIBLE


def balance_matrix(p_WC: np.ndarray, n_W: np.ndarray, body_b: np.ndarray, body_a: np.ndarray,
                   p_WCm: np.ndarray) -> np.ndarray:
    """(6 B, 4 N) map from [f_i (3), tau_i] per contact to each body's wrench about its Cm, in W.

    Contact i pushes body ``body_b[i]`` with +f_i and body ``body_a[i]`` with -f_i
    (index -1 is the world, which gets no row). Rows are [tau, f] per body.
    """
    n_bodies, N = len(p_WCm), len(p_WC)
    A = np.zeros((n_bodies, 6, N, 4))
    for sign, body in ((1.0, body_b), (-1.0, body_a)):
        idx = np.flatnonzero(body >= 0)
        r = p_WC[idx] - p_WCm[body[idx]]  # (k, 3)
        skew = np.zeros((len(idx), 3, 3))
        skew[:, 0, 1], skew[:, 0, 2], skew[:, 1, 2] = -r[:, 2], r[:, 1], -r[:, 0]
        skew[:, 1, 0], skew[:, 2, 0], skew[:, 2, 1] = r[:, 2], -r[:, 1], r[:, 0]
        block = np.zeros((len(idx), 6, 4))
        block[:, :3, :3], block[:, 3:, :3] = skew, np.eye(3)
        block[:, :3, 3] = n_W[idx]
        np.add.at(A, (body[idx], slice(None), idx), sign * block)
    return A.reshape(6 * n_bodies, 4 * N)


def solve_contact_forces(A: np.ndarray, b: np.ndarray, n_W: np.ndarray, mu: np.ndarray,
                         torsion: np.ndarray, cone: str = "exact",
                         edges: int = 8) -> ForceSolution:
    """Least total normal force x = [f_i, tau_i] with A x = b and every f_i in its cone."""
    t0 = time.perf_counter()
    N = len(n_W)
    prog = MathematicalProgram()
    f = prog.NewContinuousVariables(N, 3, "f")
    soft = torsion > 0
    tau = prog.NewContinuousVariables(N, "tau")
    prog.AddBoundingBoxConstraint(0.0, 0.0, tau[~soft])
    x = np.concatenate([f, tau[:, None]], axis=1).reshape(-1)
    keep = np.any(A != 0, axis=1) | (b != 0)
    prog.AddLinearEqualityConstraint(A[keep], b[keep], x)
    prog.AddLinearCost(n_W.reshape(-1), 0.0, f.reshape(-1))  # sum of normal forces
    # n.f >= 0 always: with mu = 0 the Lorentz cone alone would not bound the sign of f_n.
    for i in range(N):
        prog.AddLinearConstraint(n_W[i][None, :], [0.0], [np.inf], f[i])
    t1, t2 = tangent_basis(n_W)
    if cone == "polyhedral":
        D = friction_cone_edges(n_W, mu, edges)  # (N, m, 3)
        alpha = prog.NewContinuousVariables(N, edges, "alpha")
        prog.AddBoundingBoxConstraint(0.0, np.inf, alpha.reshape(-1))
    for i in range(N):  # one cone per contact (contacts are few; points never loop here)
        fn = n_W[i]
        if cone == "polyhedral":
            prog.AddLinearEqualityConstraint(
                np.hstack([np.eye(3), -D[i].T]), np.zeros(3), np.concatenate([f[i], alpha[i]]))
            if soft[i]:
                prog.AddLinearConstraint(np.concatenate([torsion[i] * fn, [-1.0]]), 0.0,
                                         np.inf, np.concatenate([f[i], [tau[i]]]))
                prog.AddLinearConstraint(np.concatenate([torsion[i] * fn, [1.0]]), 0.0,
                                         np.inf, np.concatenate([f[i], [tau[i]]]))
        elif not soft[i]:
            prog.AddLorentzConeConstraint(np.vstack([mu[i] * fn, t1[i], t2[i]]), np.zeros(3),
                                          f[i])
        elif mu[i] > 0:
            # sqrt(ft^2/mu^2 + tau^2/torsion^2) <= fn, scaled by mu*torsion to stay linear.
            M = np.zeros((4, 4))
            M[0, :3] = mu[i] * torsion[i] * fn
            M[1, :3], M[2, :3] = torsion[i] * t1[i], torsion[i] * t2[i]
            M[3, 3] = mu[i]
            prog.AddLorentzConeConstraint(M, np.zeros(4), np.concatenate([f[i], [tau[i]]]))
        else:  # frictionless soft contact: no tangential force, torsion bounded by fn
            prog.AddLinearEqualityConstraint(np.vstack([t1[i], t2[i]]), np.zeros(2), f[i])
            M = np.zeros((2, 4))
            M[0, :3], M[1, 3] = torsion[i] * fn, 1.0
            prog.AddLorentzConeConstraint(M, np.zeros(2), np.concatenate([f[i], [tau[i]]]))
    solver = ClarabelSolver()
    result = solver.Solve(prog)
    status = status_of(result)
    elapsed = time.perf_counter() - t0
    name = solver.solver_id().name()
    if status is not SolveStatus.FEASIBLE:
        nan = np.full((N, 3), np.nan)
        return ForceSolution(status, nan, np.full(N, np.nan), name, elapsed,
                             message=str(result.get_solution_result()))
    fs, ts = result.GetSolution(f), result.GetSolution(tau)
    xs = np.concatenate([fs, ts[:, None]], axis=1).reshape(-1)
    return ForceSolution(status, fs, ts, name, elapsed, float(np.max(np.abs(A @ xs - b))))
