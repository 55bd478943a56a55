"""Which object a grasp aimed at, and the grasp in that object's frame: the failure
analysis groups attempts by them (misses and slips lift nothing, so what was lifted
cannot say)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.math import RollPitchYaw

from binpick.models.gripper import WSG_50

# m: a cloud point within this of an object's collision shapes belongs to it (the
# cameras' depth is exact, but voxel centroids sit up to half a voxel off the surface).
TARGET_MARGIN = 0.005


@dataclass(frozen=True)
class GraspTarget:
    """index: into the objects (-1 when there are none). name, size: its name and
    bounding radius (m). X_OG: (4, 4) the grasp pose in the object's frame."""

    index: int
    name: str
    size: float
    X_OG: np.ndarray


NO_TARGET = GraspTarget(-1, "", float("nan"), np.full((4, 4), np.nan))


def grasp_target(objects, X_WO: np.ndarray, X_WG: np.ndarray, xyz_W: np.ndarray,
                 opening: float) -> GraspTarget:
    """The object owning most cloud points between the pads of grasp ``X_WG`` (4, 4).

    objects: ObjectSpecs with poses X_WO (N, 4, 4); xyz_W: (K, 3) the cloud the grasp was
    planned on, m; opening: m, the commanded separation. With no point between the pads
    near any object, the object whose origin is nearest the pads' centre is the target.
    """
    X_WO = np.asarray(X_WO, float).reshape(-1, 4, 4)
    X_WG = np.asarray(X_WG, float)
    if not len(objects) or not np.all(np.isfinite(X_WG)):
        return NO_TARGET
    lo, hi = WSG_50.region_G(opening)
    p_G = (np.asarray(xyz_W, float).reshape(-1, 3) - X_WG[:3, 3]) @ X_WG[:3, :3]
    p_W = np.asarray(xyz_W, float).reshape(-1, 3)[np.all((p_G >= lo) & (p_G <= hi), axis=1)]
    owned = np.array([_points_on(o, X, p_W).sum() for o, X in zip(objects, X_WO)])
    if owned.max(initial=0) > 0:
        i = int(np.argmax(owned))
    else:
        p_pad = X_WG[:3, 3] + WSG_50.pad_center_y * X_WG[:3, 1]
        i = int(np.argmin(np.linalg.norm(X_WO[:, :3, 3] - p_pad, axis=1)))
    X_OG = np.linalg.inv(X_WO[i]) @ X_WG
    return GraspTarget(i, objects[i].name, float(objects[i].bounding_radius), X_OG)


def _points_on(obj, X_WO: np.ndarray, p_W: np.ndarray) -> np.ndarray:
    """(K,) bool: points p_W within TARGET_MARGIN of any of ``obj``'s collision shapes."""
    p_O = (p_W - X_WO[:3, 3]) @ X_WO[:3, :3]
    hit = np.zeros(len(p_W), dtype=bool)
    for shape in obj.collision:
        R_OS = RollPitchYaw(shape.rpy_OS).ToRotationMatrix().matrix()
        p_S = (p_O - np.asarray(shape.p_OS)) @ R_OS
        hit |= shape.contains(p_S, shrink=-TARGET_MARGIN)
    return hit
