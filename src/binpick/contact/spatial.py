"""Spatial force algebra on (..., 6) arrays: torque over force, Drake's ordering.

A spatial force F_Bp_E is the wrench on body B applied at point Bp,
expressed in frame E: ``[tau (3), f (3)]`` in N m and N. Shifting it to
another point Bq keeps f and changes the torque, tau_Bq = tau_Bp + p_BqBp x f.
Re-expressing it in frame A rotates both halves by R_AE. Every function
here is vectorised over leading dimensions; ``to_drake``/``from_drake``
convert one wrench to and from ``pydrake.multibody.math.SpatialForce``.
"""

from __future__ import annotations

import numpy as np
from pydrake.multibody.math import SpatialForce

from binpick.errors import ScenarioError

STANDARD_GRAVITY = 9.81  # m/s^2, as in Drake's MultibodyPlant default

_DRAKE_GRAVITY = np.array([0.0, 0.0, -STANDARD_GRAVITY])


def _vec(name: str, value, last: int) -> np.ndarray:
    a = np.asarray(value, dtype=float)
    if a.ndim == 0 or a.shape[-1] != last:
        raise ScenarioError(f"{name} has shape {a.shape}; expected (..., {last})")
    if not np.all(np.isfinite(a)):
        raise ScenarioError(f"{name} has non-finite entries; expected finite numbers")
    return a


def spatial_force(tau, f) -> np.ndarray:
    """(..., 6) [tau, f] from torques (..., 3) N m and forces (..., 3) N."""
    tau, f = _vec("tau", tau, 3), _vec("f", f, 3)
    tau, f = np.broadcast_arrays(tau, f)
    return np.concatenate([tau, f], axis=-1)


def wrench_of_force(p_PC_E, f_E) -> np.ndarray:
    """(..., 6) F_Bp_E of a pure force f_E applied at point C, taken about P.

    p_PC_E: (..., 3) m, from the reference point P to the application point C, in E.
    """
    p, f = _vec("p_PC_E", p_PC_E, 3), _vec("f_E", f_E, 3)
    p, f = np.broadcast_arrays(p, f)
    return np.concatenate([np.cross(p, f), f], axis=-1)


def shift(F_Bp_E, p_BpBq_E) -> np.ndarray:
    """(..., 6) F_Bq_E: the same wrench taken about Bq (tau_Bq = tau_Bp - p_BpBq x f).

    p_BpBq_E: (..., 3) m, from the old point Bp to the new point Bq, in E.
    """
    F, p = _vec("F_Bp_E", F_Bp_E, 6), _vec("p_BpBq_E", p_BpBq_E, 3)
    F, p = np.broadcast_arrays(F, np.concatenate([p, np.zeros_like(p)], axis=-1))
    tau = F[..., :3] - np.cross(p[..., :3], F[..., 3:])
    return np.concatenate([tau, F[..., 3:]], axis=-1)


def reexpress(F_Bp_E, R_AE) -> np.ndarray:
    """(..., 6) F_Bp_A: rotate both halves by R_AE (3, 3) or (..., 3, 3)."""
    F = _vec("F_Bp_E", F_Bp_E, 6)
    R = np.asarray(R_AE, dtype=float)
    if R.shape[-2:] != (3, 3):
        raise ScenarioError(f"R_AE has shape {R.shape}; expected (..., 3, 3)")
    tau = np.einsum("...ij,...j->...i", R, F[..., :3])
    f = np.einsum("...ij,...j->...i", R, F[..., 3:])
    return np.concatenate([tau, f], axis=-1)


def transform(F_Bp_E, X_AE) -> np.ndarray:
    """(..., 6) F_Ao_A: re-express in A and shift to A's origin; X_AE is a 4x4 pose.

    Used to bring contact wrenches from a contact frame E (about its origin)
    into a body frame A (about A's origin).
    """
    X = np.asarray(X_AE, dtype=float)
    if X.shape[-2:] != (4, 4):
        raise ScenarioError(f"X_AE has shape {X.shape}; expected (..., 4, 4)")
    F_A = reexpress(F_Bp_E, X[..., :3, :3])
    p_AoEo_A = X[..., :3, 3]
    return shift(F_A, -p_AoEo_A)


def gravity_wrench(mass: float, p_PCm_E=(0.0, 0.0, 0.0), g_E=_DRAKE_GRAVITY) -> np.ndarray:
    """(6,) the weight of a body (mass kg, centre of mass Cm) as a wrench about P, in E.

    At the centre of mass (p_PCm_E = 0) it is a pure force ``mass * g_E``.
    """
    if not (np.isfinite(mass) and mass > 0):
        raise ScenarioError(f"mass={mass}; expected a finite mass > 0 (kg)")
    return wrench_of_force(p_PCm_E, mass * _vec("g_E", g_E, 3))


def to_drake(F) -> SpatialForce:
    """One (6,) wrench as a Drake SpatialForce."""
    F = _vec("F", F, 6)
    if F.shape != (6,):
        raise ScenarioError(f"F has shape {F.shape}; expected (6,)")
    return SpatialForce(tau=F[:3], f=F[3:])


def from_drake(F: SpatialForce) -> np.ndarray:
    """(6,) [tau, f] of a Drake SpatialForce."""
    return np.array(F.get_coeffs(), dtype=float)
