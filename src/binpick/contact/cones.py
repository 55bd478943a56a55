"""Coulomb friction cones and contact wrench cones.

A point contact C pushes on the body along its inward unit normal n (the
direction the contact force's normal part points). Its force f lies in the
friction cone ``||f - (f.n) n|| <= mu (f.n)``. The polyhedral approximation
keeps m edges ``n + mu (cos th_k t1 + sin th_k t2)`` (inscribed) or scales
mu by 1/cos(pi/m) so the polyhedron contains the exact cone (circumscribed).

A soft-finger (patch) contact adds a torsional moment about n bounded by
``|tau_n| <= torsion * (f.n)`` (torsion in metres, e.g. 2/3 mu a for a disc
of radius a under uniform pressure). Its generators are the cone edges with
no torsion plus ``(tau = +-torsion n, f = n)``.

The wrench cone of several contacts, in a common frame and about a common
point, is the Minkowski sum of the individual cones: the conic hull of all
generators stacked together.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from binpick.contact.spatial import reexpress, shift, wrench_of_force
from binpick.errors import ScenarioError


def check_points_and_normals(p: np.ndarray, n: np.ndarray) -> None:
    """Raise ScenarioError unless contact points p and normals n (N, 3) are finite and
    every normal has unit length."""
    if not (np.all(np.isfinite(p)) and np.all(np.isfinite(n))):
        raise ScenarioError("contact points or normals are not finite")
    norms = np.linalg.norm(n, axis=1)
    bad = np.flatnonzero(np.abs(norms - 1.0) > TOL.unit_normal)
    if bad.size:
        raise ScenarioError(f"contact normal {int(bad[0])} has length {norms[bad[0]]:.6g}; "
                            "expected a unit vector")

@dataclass(frozen=True)
class ContactTolerances:
    """Input-checking tolerances (dimensionless or metres, as named)."""

    unit_normal: float = 1e-6  # | ||n|| - 1 | allowed
    coincident: float = 1e-9  # m, two contacts closer than this are one point


TOL = ContactTolerances()


@dataclass(frozen=True)
class ContactSet:
    """Point (or soft-finger) contacts on one body, all in one frame F.

    p_FC: (N, 3) m, contact points. n_F: (N, 3) unit inward normals.
    mu: (N,) Coulomb coefficients >= 0. torsion: (N,) m, soft-finger
    torsional coefficients >= 0 (0 = point contact without torsion).
    """

    p_FC: np.ndarray
    n_F: np.ndarray
    mu: np.ndarray
    torsion: np.ndarray = field(default=None)

    def __post_init__(self):
        p = np.atleast_2d(np.asarray(self.p_FC, dtype=float))
        n = np.atleast_2d(np.asarray(self.n_F, dtype=float))
        if p.size == 0:
            raise ScenarioError("contact set is empty; expected at least one contact")
        if p.ndim != 2 or p.shape[1] != 3:
            raise ScenarioError(f"p_FC has shape {p.shape}; expected (N, 3)")
        if n.shape != p.shape:
            raise ScenarioError(f"n_F has shape {n.shape}; expected {p.shape} like p_FC")
        check_points_and_normals(p, n)
        mu = _per_contact("mu", self.mu, len(p))
        torsion = _per_contact("torsion", 0.0 if self.torsion is None else self.torsion, len(p))
        if len(p) > 1:
            d = np.linalg.norm(p[:, None, :] - p[None, :, :], axis=-1)
            i, j = np.nonzero(np.triu(d < TOL.coincident, k=1))
            if i.size:
                raise ScenarioError(f"contacts {int(i[0])} and {int(j[0])} coincide at "
                                    f"{p[i[0]].round(9).tolist()}; expected distinct points")
        for name, value in (("p_FC", p), ("n_F", n), ("mu", mu), ("torsion", torsion)):
            value.setflags(write=False)
            object.__setattr__(self, name, value)

    def __len__(self) -> int:
        return len(self.p_FC)

    @property
    def soft(self) -> bool:
        return bool(np.any(self.torsion > 0))


def _per_contact(name: str, value, n: int) -> np.ndarray:
    a = np.broadcast_to(np.asarray(value, dtype=float), (n,)).copy() if np.ndim(value) == 0 \
        else np.asarray(value, dtype=float)
    if a.shape != (n,):
        raise ScenarioError(f"{name} has shape {a.shape}; expected a number or ({n},)")
    if not np.all(np.isfinite(a)) or np.any(a < 0):
        raise ScenarioError(f"{name}={a.tolist()}; expected finite values >= 0")
    return a


def tangent_basis(n) -> tuple[np.ndarray, np.ndarray]:
    """(N, 3), (N, 3): unit tangents t1, t2 with (t1, t2, n) right-handed, for unit n (N, 3)."""
    n = np.atleast_2d(np.asarray(n, dtype=float))
    # Cross with the world axis least aligned with n: never near-parallel.
    axis = np.eye(3)[np.argmin(np.abs(n), axis=1)]
    t1 = np.cross(axis, n)
    t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
    return t1, np.cross(n, t1)


def friction_cone_edges(n, mu, edges: int = 8, circumscribed: bool = False) -> np.ndarray:
    """(N, edges, 3) cone edge directions with unit normal part: n + mu_eff (cos t1 + sin t2).

    circumscribed: scale mu by 1/cos(pi/edges) so the polyhedron contains the
    exact cone; otherwise the edges lie on it (inscribed).
    """
    if edges < 3:
        raise ScenarioError(f"edges={edges}; expected at least 3 friction-cone edges")
    n = np.atleast_2d(np.asarray(n, dtype=float))
    mu = _per_contact("mu", mu, len(n))
    if circumscribed:
        mu = mu / np.cos(np.pi / edges)
    t1, t2 = tangent_basis(n)
    th = 2 * np.pi * np.arange(edges) / edges
    tang = np.cos(th)[None, :, None] * t1[:, None, :] + np.sin(th)[None, :, None] * t2[:, None, :]
    return n[:, None, :] + mu[:, None, None] * tang


def in_friction_cone(f, n, mu, tol: float = 1e-9) -> np.ndarray:
    """(N,) bool: is each force f (N, 3) inside the exact cone about unit n (N, 3)?"""
    f, n = np.atleast_2d(f), np.atleast_2d(n)
    fn = np.einsum("ij,ij->i", f, n)
    ft = np.linalg.norm(f - fn[:, None] * n, axis=1)
    return (fn >= -tol) & (ft <= np.asarray(mu) * fn + tol)


def contact_wrench_generators(contacts: ContactSet, edges: int = 8, p_FP=(0.0, 0.0, 0.0),
                              circumscribed: bool = False) -> np.ndarray:
    """(N * k, 6) generators of the set's wrench cone, about point P, in frame F.

    Each generator has unit normal force (the L1 "primitive wrenches" of
    Ferrari and Canny). k = edges, plus 2 torsional generators per contact
    when any contact is soft. Rows are grouped by contact.
    """
    d = friction_cone_edges(contacts.n_F, contacts.mu, edges, circumscribed)  # (N, m, 3)
    p_PC = contacts.p_FC - np.asarray(p_FP, dtype=float)
    W = wrench_of_force(np.broadcast_to(p_PC[:, None, :], d.shape), d)  # (N, m, 6)
    if contacts.soft:
        tau = contacts.torsion[:, None, None] * np.array([1.0, -1.0])[None, :, None] \
            * contacts.n_F[:, None, :]
        W_t = wrench_of_force(np.broadcast_to(p_PC[:, None, :], tau.shape),
                              np.broadcast_to(contacts.n_F[:, None, :], tau.shape))
        W_t[..., :3] += tau
        W = np.concatenate([W, W_t], axis=1)
    return W.reshape(-1, 6)


def minkowski_sum(*generator_sets: np.ndarray) -> np.ndarray:
    """(sum K_i, 6) generators of the Minkowski sum of cones given by their generators.

    Every set must already be about the same point and in the same frame
    (see ``bring_to``).
    """
    if not generator_sets:
        raise ScenarioError("minkowski_sum needs at least one generator set")
    return np.concatenate([np.atleast_2d(g) for g in generator_sets], axis=0)


def bring_to(W_Bp_E, R_AE, p_BpBq_A) -> np.ndarray:
    """(K, 6) generators re-expressed in A (rotation R_AE) and shifted by p_BpBq_A (in A)."""
    return shift(reexpress(W_Bp_E, R_AE), p_BpBq_A)


def project(W: np.ndarray, part: str) -> np.ndarray:
    """(K, 3) the torque or force part of wrench generators, for drawing 3D projections."""
    if part not in ("torque", "force"):
        raise ScenarioError(f"part={part!r}; expected 'torque' or 'force'")
    return W[:, :3] if part == "torque" else W[:, 3:]
