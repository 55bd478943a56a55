"""The cloud around a grasp, in the gripper frame G: what the attempt dataset stores
for learning a grasp metric (``cloud_G``)."""

from __future__ import annotations

import numpy as np

from binpick.models.gripper import WSG_50, WsgGeometry

# m: cloud_G reaches this far past the open gripper on every side, so a learned metric
# also sees what lies just outside the pads and fingers (a neighbour of a double pick).
CLOUD_G_MARGIN = 0.02


def cloud_G_box(gripper: WsgGeometry = WSG_50,
                margin: float = CLOUD_G_MARGIN) -> tuple[np.ndarray, np.ndarray]:
    """(lower, upper) corners (3,) in G, m, of the box ``cloud_G`` keeps.

    The box holds the palm, both fingers at their widest opening and the region
    between the pads (so every point the cost can score at any allowed opening),
    grown by ``margin`` on every side.
    """
    opening = gripper.max_separation
    centres, half = gripper.boxes_G(opening)
    region_lo, region_hi = gripper.region_G(opening)
    lo = np.minimum((centres - half).min(axis=0), region_lo) - margin
    hi = np.maximum((centres + half).max(axis=0), region_hi) + margin
    return lo, hi


def cloud_in_gripper(xyz_W: np.ndarray, normals_W: np.ndarray, X_WG: np.ndarray,
                     gripper: WsgGeometry = WSG_50) -> np.ndarray:
    """(K, 6) float32 [x, y, z, nx, ny, nz] in G of the points inside ``cloud_G_box``.

    xyz_W, normals_W: (N, 3) points (m) and unit normals in W; X_WG: (4, 4) the grasp pose.
    """
    R_WG, p_WG = X_WG[:3, :3], X_WG[:3, 3]
    p_G = (xyz_W - p_WG) @ R_WG
    lo, hi = cloud_G_box(gripper)
    keep = np.all((p_G >= lo) & (p_G <= hi), axis=1)
    return np.hstack([p_G[keep], normals_W[keep] @ R_WG]).astype(np.float32)
