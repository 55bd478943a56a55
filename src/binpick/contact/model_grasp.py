"""Grasp analysis on a known object model: finger contacts by ray casting, then force
closure, Ferrari-Canny epsilon and gravity resistance.

A parallel-jaw grasp is a gripper pose X_WG: the fingers close along G's x
axis toward G's origin (the point between the fingers) and approach along
G's y. Each finger's contact is where a ray from outside the object, along
-+x_G through G's origin, first enters the model. This is model-based
ground truth for the point-cloud antipodal heuristic: ``antipodal`` says
whether both normals lie within the friction cone of the closing line, and
``closure`` whether the two (soft-finger) contacts are in force closure.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np

from binpick.contact.closure import ClosureResult, force_closure, resist_wrench
from binpick.contact.cones import ContactSet
from binpick.contact.forces import ForceSolution
from binpick.contact.raycast import first_hit
from binpick.contact.spatial import gravity_wrench
from binpick.errors import ScenarioError
from binpick.models.gripper import WSG_50
from binpick.models.objects import ObjectSpec


class ContactStatus(enum.StrEnum):
    """What the fingers' closing rays found on the object model."""

    OK = "ok"
    MISS = "miss"  # a ray missed the object
    TOO_WIDE = "too_wide"  # the contacts are farther apart than the fingers open




@dataclass(frozen=True)
class FingerModel:
    """mu: finger-object friction. torsion: m, soft-finger torsional coefficient (0 for
    point contacts). max_separation: m, contacts farther apart than this are "too_wide";
    the WSG 50's largest finger separation by default (0.11 m; its open pads are 5 mm
    wider, WSG_50.max_pad_width)."""

    mu: float = 0.5
    torsion: float = 0.005
    max_separation: float = WSG_50.max_separation

    def __post_init__(self):
        for name in ("mu", "torsion"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise ScenarioError(f"finger {name}={v}; expected a finite value >= 0")
        if not (np.isfinite(self.max_separation) and self.max_separation > 0):
            raise ScenarioError(f"finger max_separation={self.max_separation}; "
                                "expected > 0 (m)")


@dataclass(frozen=True)
class GraspAnalysis:
    """The model-based verdict on one grasp.

    status: "ok", "miss" (a finger ray misses the object) or "too_wide".
    p_WC, n_W: (2, 3) finger contact points (m) and inward normals, in W
        (the +x_G finger first). width: m between contacts. angles: (2,) rad
        between each inward normal and the finger's closing direction.
    antipodal: both angles <= atan(mu) (the heuristic's test on the model).
    closure: force closure and epsilon (torques over the object's bounding radius).
    gravity: least-normal-force contact forces that hold the object's weight.
    """

    status: str
    p_WC: np.ndarray
    n_W: np.ndarray
    width: float
    angles: np.ndarray
    antipodal: bool
    closure: ClosureResult | None
    gravity: ForceSolution | None

    @property
    def force_closure(self) -> bool:
        return self.closure is not None and self.closure.force_closure

    @property
    def epsilon(self) -> float:
        return 0.0 if self.closure is None else self.closure.epsilon


def finger_contacts(X_WG, spec: ObjectSpec, X_WO):
    """(2, 3) entry points and (2, 3) outward normals of the two finger rays, in W."""
    X_WG = np.asarray(X_WG, float)
    if X_WG.shape != (4, 4) or not np.all(np.isfinite(X_WG)):
        raise ScenarioError(f"X_WG has shape {X_WG.shape}; expected a finite (4, 4) pose")
    R = X_WG[:3, :3]
    if not np.allclose(R.T @ R, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
        raise ScenarioError("X_WG's rotation is not orthonormal and right-handed")
    x_G, p_WG = R[:, 0], X_WG[:3, 3]
    reach = 2.0 * spec.bounding_radius + float(np.linalg.norm(p_WG - np.asarray(X_WO)[:3, 3]))
    origins = np.array([p_WG + reach * x_G, p_WG - reach * x_G])
    dirs = np.array([-x_G, x_G])
    _, hit_W, n_out = first_hit(spec, X_WO, origins, dirs)
    return hit_W, n_out, dirs


def analyze_grasp(X_WG, spec: ObjectSpec, X_WO, fingers: FingerModel | None = None,
                  edges: int = 8) -> GraspAnalysis:
    """Contacts, antipodal test, force closure, epsilon and gravity resistance of a grasp."""
    fingers = fingers or FingerModel()
    hit_W, n_out, dirs = finger_contacts(X_WG, spec, X_WO)
    nan2 = np.full(2, np.nan)
    if not np.all(np.isfinite(hit_W)):
        return GraspAnalysis(ContactStatus.MISS, hit_W, -n_out, float("nan"), nan2, False,
                             None, None)
    n_in = -n_out
    width = float(np.linalg.norm(hit_W[0] - hit_W[1]))
    angles = np.arccos(np.clip(np.einsum("ij,ij->i", n_in, dirs), -1.0, 1.0))
    antipodal = bool(np.all(angles <= np.arctan(fingers.mu) + 1e-12))
    if width > fingers.max_separation:
        return GraspAnalysis(ContactStatus.TOO_WIDE, hit_W, n_in, width, angles, antipodal,
                             None, None)
    X_WO = np.asarray(X_WO, float)
    p_WCm = X_WO[:3, :3] @ np.asarray(spec.p_OCm) + X_WO[:3, 3]
    contacts = ContactSet(hit_W, n_in, fingers.mu, fingers.torsion)
    closure = force_closure(contacts, edges=edges, p_FP=p_WCm, torque_scale=spec.bounding_radius)
    gravity = resist_wrench(contacts, gravity_wrench(spec.mass), p_FP=p_WCm)
    return GraspAnalysis(ContactStatus.OK, hit_W, n_in, width, angles, antipodal, closure, gravity)
