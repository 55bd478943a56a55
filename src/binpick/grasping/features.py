"""What the learned ranker sees of a grasp candidate: one row of numbers per pose.

``grasp_features`` describes each of K candidate poses (the centred X_WG of a
``CandidateCosts``) from the cloud around it, with quantities the geometric
cost already works with: its cost terms, the raw values of every post-check
(computed for every candidate, whether or not ``scoring`` ran the check on it, so
no feature depends on where a candidate fell in the checking order),
how the points between the pads are spread, and what lies beside and below the
pads. Nothing here needs object models, so the same row is computed when
grasps are labelled in physics and when a plan is ranked.

``FEATURE_VERSION`` changes whenever a feature's meaning does; a model trained
on another version is refused (``grasping.learned``).
"""

from __future__ import annotations

import numpy as np

from binpick.grasping.cost import CandidateCosts, GraspScene
from binpick.grasping.hand_geometry import (
    ARM_REACH,
    VALLEY_BIN,
    HandPairs,
    column_profile,
    contact_alignment,
    torque_arm,
)
from binpick.models.gripper import WSG_50, WsgGeometry
from binpick.spec.grasp import GraspConfig

FEATURE_VERSION = 1
# m: how far beside the pads (along z_G) and below the fingertips (along y_G) points
# still count as the grasped surface's surroundings.
BESIDE = 0.03
BELOW = 0.03
FEATURES = (
    "antipodal", "n_between", "width", "shift",
    "mean_alignment",  # -antipodal / n_between: the average (n_Gx)^2 of the enclosed points
    "hand_tilt_cos",  # -R_WG[2, 1]: 1 for a hand pointing straight down
    "closing_axis_z",  # |R_WG[2, 0]|: 1 when the fingers close vertically
    "clearance",  # m, pad-to-pad width minus the enclosed width
    "contact_alignment", "valley", "crease", "torque_arm", "half_length", "arm_ratio",
    "spread_z", "spread_y",  # m, std of the enclosed points along the pads' width and depth
    "depth_mean",  # m, mean y_G of the enclosed points minus the pads' lowest y
    "n_beside",  # points beside the pads (|z_G| past the finger, up to BESIDE further)
    "n_below",  # points under the fingertips, within the open span (up to BELOW deeper)
    "height",  # m, the pad centre's height above the lowest point of the cloud
)


def grasp_features(costs: CandidateCosts, scene: GraspScene, config: GraspConfig,
                   gripper: WsgGeometry = WSG_50) -> np.ndarray:
    """(K, len(FEATURES)) float64, one row per candidate of ``costs`` (K of them, in W)."""
    K = len(costs)
    if K == 0:
        return np.zeros((0, len(FEATURES)))
    X = costs.X_WG
    n_between = costs.n_between.astype(float)
    lo, hi = gripper.region_G(config.opening)
    # Every box below lies within this one: the cloud is queried once for all of them.
    reach = (round(ARM_REACH / VALLEY_BIN) + 0.5) * VALLEY_BIN
    palm_y, hz = gripper.palm_half_extents[1], hi[2]
    pairs = HandPairs.find(X, scene, [lo[0], palm_y, -reach], [hi[0], hi[1] + BELOW, reach])
    # Only the torque arm looks far along the pads' width axis; the rest read this slab.
    side = hz + max(BESIDE, config.double_pick_margin)
    near = pairs.within([lo[0], palm_y, -side], [hi[0], hi[1] + BELOW, side])
    between = near.within(lo, hi)
    alignment = contact_alignment(X, scene, config, gripper, between)
    valley, crease = column_profile(X, scene, config, gripper, near)
    arm, half = torque_arm(X, costs.width, scene, config, gripper, pairs)
    spread_z, spread_y, depth = _between_stats(K, between.inside(lo, hi), lo)
    beside = sum(_count_in(K, near.inside(np.array([lo[0], lo[1], z0]),
                                          np.array([hi[0], hi[1], z1])))
                 for z0, z1 in ((hz, hz + BESIDE), (-hz - BESIDE, -hz)))
    below = _count_in(K, near.inside(np.array([lo[0], hi[1], lo[2]]),
                                     np.array([hi[0], hi[1] + BELOW, hi[2]])))
    p_pad = X[:, :3, 3] + np.einsum("kij,j->ki", X[:, :3, :3], 0.5 * (lo + hi))
    floor = scene.xyz[:, 2].min() if len(scene.xyz) else 0.0
    with np.errstate(invalid="ignore", divide="ignore"):
        mean_alignment = np.where(n_between > 0, -costs.antipodal / n_between, 0.0)
        ratio = np.where(half > 0, arm / half, 0.0)
    columns = {
        "antipodal": costs.antipodal, "n_between": n_between,
        "width": costs.width, "shift": costs.shift,
        "mean_alignment": mean_alignment, "hand_tilt_cos": -X[:, 2, 1],
        "closing_axis_z": np.abs(X[:, 2, 0]),
        "clearance": gripper.pad_width(config.opening) - costs.width,
        "contact_alignment": alignment, "valley": valley, "crease": crease,
        "torque_arm": arm, "half_length": half, "arm_ratio": ratio,
        "spread_z": spread_z, "spread_y": spread_y, "depth_mean": depth,
        "n_beside": beside.astype(float), "n_below": below.astype(float),
        "height": p_pad[:, 2] - floor,
    }
    return np.column_stack([np.asarray(columns[name], float) for name in FEATURES])


def _count_in(K: int, pairs) -> np.ndarray:
    """(K,) int, the pairs (ci, pi, p_G) of each candidate."""
    return np.bincount(pairs[0], minlength=K)


def _between_stats(K: int, pairs, lo: np.ndarray):
    """(spread_z, spread_y, depth), each (K,) m, of the pairs (ci, pi, p_G) between the
    pads, whose box starts at ``lo``."""
    ci, _, p_G = pairs
    n = np.maximum(np.bincount(ci, minlength=K), 1)
    mean = np.stack([np.bincount(ci, p_G[:, j], K) for j in (1, 2)], axis=1) / n[:, None]
    sq = np.stack([np.bincount(ci, p_G[:, j] ** 2, K) for j in (1, 2)], axis=1) / n[:, None]
    std = np.sqrt(np.maximum(sq - mean ** 2, 0.0))
    has = np.bincount(ci, minlength=K) > 0
    depth = np.where(has, mean[:, 0] - lo[1], 0.0)
    return std[:, 1], std[:, 0], depth
