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

from binpick.grasping.boxes import BoxSet, bin_boxes, rigid_set_overlap
from binpick.models.bins import BinGeometry
from binpick.models.gripper import WSG_50, WsgGeometry

# m: how far behind the cluster's median a push starts (then closer, then farther).
PUSH_OFFSET = 0.06
# m: the fingertips' height above the bin floor during a push.
PUSH_HEIGHT = 0.015
# m: a cluster centre closer than this to the bin centre has no "away" side; one is drawn.
CENTRED = 0.02
# m: the closed hand's boxes are grown by this in the push's wall and landing tests.
PUSH_HAND_MARGIN = 0.005
# Random cloud points a push may start behind, besides the cloud's median.
PUSH_TARGETS = 6
# A stroke must sweep through this many cloud points (in xy) to move anything.
PUSH_MIN_POINTS = 20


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
                rng: np.random.Generator, gripper: WsgGeometry = WSG_50) -> PushStroke | None:
    """A push toward ``bin_``'s centre for the cloud ``xyz_W`` (N, 3) in that bin, or None.

    Candidate strokes, in order of preference: for the cloud's median, then for
    PUSH_TARGETS random cloud points, straight at the centre from beside the target on
    the side away from it, then turned by +-45 deg, then along the bin's axes that lead
    toward the centre; each starts PUSH_OFFSET behind the target, or closer, or
    farther, or shifted sideways. Of those whose closed hand, grown by
    PUSH_HAND_MARGIN, stays clear of the bin's floor and walls at the start, halfway
    and at the end (the grasp planner's box test) and lands on no cloud point, the one
    whose fingers sweep through the most cloud points wins (the first, on a tie); None
    when none sweeps PUSH_MIN_POINTS.
    ``rng`` draws the targets, and the side when a target is centred.
    """
    p_B = bin_.to_bin_frame(xyz_W)[:, :2] if len(xyz_W) else np.zeros((1, 2))
    # Targets: the cloud's median, then random cloud points (objects apart from the rest).
    picks = rng.choice(len(p_B), size=min(PUSH_TARGETS, len(p_B)), replace=False)
    strokes = []
    for c in np.vstack([np.median(p_B, axis=0), p_B[picks]]):
        away = c if np.linalg.norm(c) > CENTRED else rng.normal(size=2)
        away = away / np.linalg.norm(away)
        for d in _directions(-away):
            side = np.array([-d[1], d[0]])
            for back in (PUSH_OFFSET, 0.5 * PUSH_OFFSET, 1.5 * PUSH_OFFSET):
                for shift in (0.0, -0.04, 0.04, -0.08, 0.08):
                    strokes.append((c - back * d + shift * side, d))
    starts = np.array([s for s, _ in strokes])
    dirs = np.array([d for _, d in strokes])
    swept = _swept(starts, dirs, distance, bin_, p_B, xyz_W, gripper)
    if swept.max() < PUSH_MIN_POINTS:
        return None
    k = int(np.argmax(swept))  # the first of those that sweep the most
    p_W = bin_.X_WB.multiply(np.r_[starts[k], PUSH_HEIGHT])
    d_W = bin_.X_WB.rotation().multiply(np.r_[dirs[k], 0.0])
    return PushStroke(np.asarray(p_W, float), np.asarray(d_W, float), float(distance))


def _directions(toward: np.ndarray) -> list[np.ndarray]:
    """Unit sweep directions in the bin frame: ``toward``, it turned by +-45 deg, then the
    bin's axes with a component along it."""
    turn = lambda a: np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]]) @ toward  # noqa: E731
    axes = [a for a in (np.array(v, float) for v in ((1, 0), (-1, 0), (0, 1), (0, -1)))
            if a @ toward > 0.2]
    return [toward, turn(math.pi / 4), turn(-math.pi / 4)] + sorted(axes, key=lambda a: -a @ toward)


def _swept(starts_B: np.ndarray, dirs_B: np.ndarray, distance: float, bin_: BinGeometry,
           p_B: np.ndarray, xyz_W: np.ndarray, gripper: WsgGeometry) -> np.ndarray:
    """(S,) cloud points in the corridor the closed fingers sweep, per stroke (bin-frame xy
    starts and directions); 0 for a stroke whose hand meets the bin at the start, halfway
    or at the end, or lands on a cloud point."""
    S = len(starts_B)
    along = np.einsum("nj,sj->sn", p_B, dirs_B) - np.einsum("sj,sj->s", starts_B, dirs_B)[:, None]
    across = np.einsum("nj,sj->sn", p_B, dirs_B[:, ::-1] * [-1.0, 1.0]) \
        - np.einsum("sj,sj->s", starts_B, dirs_B[:, ::-1] * [-1.0, 1.0])[:, None]
    reach = gripper.finger_x_closed + 0.5 * gripper.finger_size[0]
    swept = ((along > 0) & (along < distance) & (np.abs(across) < reach)).sum(axis=1)
    centres_G, half = gripper.boxes_G(0.0, PUSH_HAND_MARGIN)
    env = BoxSet.of(bin_boxes([bin_]))
    R_WB = bin_.X_WB.rotation().matrix()
    d_W = np.c_[dirs_B, np.zeros(S)] @ R_WB.T
    # The hand's orientation is the stroke's; only its position moves along the sweep.
    X0 = [PushStroke(np.zeros(3), d, distance).X_WG(np.zeros(3)) for d in d_W]
    R = np.array([x.rotation().matrix() for x in X0])
    p_off_W = np.array([x.translation() for x in X0])  # G above its fingertips, in W
    hit = np.zeros(S, dtype=bool)
    for f in (0.0, 0.5, 1.0):
        p_tip_B = np.c_[starts_B + f * distance * dirs_B, np.full(S, PUSH_HEIGHT)]
        p = p_tip_B @ R_WB.T + bin_.X_WB.translation() + p_off_W
        c_W = p[:, None] + np.einsum("sij,bj->sbi", R, centres_G)
        hit |= rigid_set_overlap(c_W, R, half, env).any(axis=1)
        if f == 0.0 and len(xyz_W):  # the hand must come down beside the pile, not on it
            p_G = np.einsum("sji,snj->sni", R, xyz_W[None] - p[:, None])
            inside = np.all(np.abs(p_G[:, :, None] - centres_G) <= half, axis=3).any(axis=2)
            hit |= inside.any(axis=1)
    return np.where(hit, 0, swept)
