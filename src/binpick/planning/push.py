"""Where a push goes: the stroke both rigs (the iiwa and the floating gripper) execute.

When a bin still holds points but no grasp is feasible or reachable, the
closed hand is lowered beside the cluster on the side away from the bin
centre and swept toward the centre: objects pressed against a wall or a
corner come free, and a pile that hides every grasp spreads out. Only the
cloud is read, never object poses.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw

from binpick.models.bins import BinGeometry
from binpick.models.gripper import WSG_50

# m: how far beside the cluster a push starts, and its clearance from the walls.
PUSH_OFFSET, PUSH_WALL_CLEARANCE = 0.06, 0.05
# m: the fingertips' height above the bin floor during a push.
PUSH_HEIGHT = 0.015
# m: a cluster centre closer than this to the bin centre has no "away" side; one is drawn.
CENTRED = 0.02


@dataclass(frozen=True)
class PushStroke:
    """A straight sweep of the closed fingertips, in W.

    p_start_W: (3,) m, the fingertips' point where the sweep starts (PUSH_HEIGHT above
        the floor). direction_W: (3,) horizontal unit vector of the sweep. distance: m.
    """

    p_start_W: np.ndarray
    direction_W: np.ndarray
    distance: float

    @property
    def p_end_W(self) -> np.ndarray:
        return self.p_start_W + self.distance * self.direction_W

    def X_WG(self, p_tip_W: np.ndarray) -> RigidTransform:
        """The top-down hand whose fingertips are at ``p_tip_W``, its closed fingers
        sweeping broadside (the closing axis x_G across the stroke)."""
        yaw = math.atan2(self.direction_W[1], self.direction_W[0]) + math.pi / 2
        return top_down(np.asarray(p_tip_W, float) + [0.0, 0.0, WSG_50.fingertip_y], yaw)


def top_down(p_W: np.ndarray, yaw: float) -> RigidTransform:
    """X_WG with y_G straight down and x_G (the closing axis) at ``yaw`` in the xy plane."""
    return RigidTransform(RollPitchYaw(-math.pi / 2, 0.0, yaw), np.asarray(p_W, float))


def push_stroke(xyz_W: np.ndarray, bin_: BinGeometry, distance: float,
                rng: np.random.Generator) -> PushStroke:
    """The push toward ``bin_``'s centre for the cloud ``xyz_W`` (N, 3) in that bin.

    Starts PUSH_OFFSET beyond the cloud's median on the side away from the centre
    (clipped PUSH_WALL_CLEARANCE inside the walls); ``rng`` draws the side when the
    cloud is centred.
    """
    p_B = bin_.to_bin_frame(xyz_W) if len(xyz_W) else np.zeros((1, 3))
    c = np.median(p_B[:, :2], axis=0)
    away = c if np.linalg.norm(c) > CENTRED else rng.normal(size=2)
    away = away / np.linalg.norm(away)
    half = bin_.inner_half[:2] - PUSH_WALL_CLEARANCE
    start = np.clip(c + PUSH_OFFSET * away, -half, half)
    p_W = bin_.X_WB.multiply(np.r_[start, PUSH_HEIGHT])
    d_W = bin_.X_WB.rotation().multiply(np.r_[-away, 0.0])
    return PushStroke(np.asarray(p_W, float), np.asarray(d_W, float), float(distance))
