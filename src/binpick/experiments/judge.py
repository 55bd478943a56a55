"""The attempt judge: what a grasp attempt did, from the physics alone.

It reads object poses and contact results of the plant, never the planner's
beliefs, and classifies the attempt:

- success: exactly one object lifted (risen >= lifted_fraction * lift_height,
  origin above the bin rim) and touching both fingers at the end;
- double_pick: two or more objects lifted;
- miss: the fingers closed on nothing (or what was lifted is not between them);
- slip: an object was held at the close or lifted, and nothing is lifted at the end;
- collision_abort: the gripper touched a bin or was blocked (decided by the caller);
- blew_up: non-finite state, a body flung out of the world, or a solver failure.
"""

from __future__ import annotations

import enum
import math

import numpy as np

from binpick.models.bins import BinGeometry
from binpick.scene.drop import WORLD_RADIUS

# An object this far below the bin floor (m) has fallen out of the station.
FALLEN_DEPTH = 0.1
# m: a closed width within this of fully closed means the fingers hold nothing.
EMPTY_WIDTH_TOLERANCE = 1e-3


class GraspStatus(enum.StrEnum):
    """How a grasp attempt ended: the one list of attempt outcomes."""

    SUCCESS = "success"
    DOUBLE_PICK = "double_pick"
    MISS = "miss"
    SLIP = "slip"
    COLLISION_ABORT = "collision_abort"
    BLEW_UP = "blew_up"


class AttemptJudge:
    """Reads the plant during an attempt: contacts, what was lifted, blow-ups.

    Gripper-agnostic: it knows the gripper only as its bodies and its two
    finger bodies, so the floating rig and the arm share one judge.

    gripper_bodies: every body of the gripper (palm and fingers).
    fingers: (left, right) finger bodies.
    objects: the object bodies, in the SceneState's order.
    target: the bin the objects start in; rim_z: m, z in W of its rim.
    X_WO0: (N, 4, 4) the objects' poses at the start.
    lift_height, lifted_fraction: an object counts as lifted once it has risen
        lifted_fraction * lift_height (m) and its origin is above the rim.
    closed_pad_width: m, the pad-to-pad width of the closed fingers (WSG_50.min_pad_width).
    """

    def __init__(self, plant, gripper_bodies, fingers, objects, target: BinGeometry,
                 rim_z: float, X_WO0: np.ndarray, lift_height: float, lifted_fraction: float,
                 closed_pad_width: float):
        self.plant, self.bodies = plant, list(objects)
        self.target, self.rim_z = target, rim_z
        self.rise = lifted_fraction * lift_height
        self.closed_pad_width = closed_pad_width
        self.z0 = X_WO0[:, 2, 3].copy()
        self.floor_z = target.p_WB[2]
        self.object_of = {b.index(): i for i, b in enumerate(self.bodies)}
        self.gripper_bodies = list(gripper_bodies)
        self.gripper = {b.index() for b in self.gripper_bodies}
        left, right = fingers
        self.left, self.right = left.index(), right.index()
        self.bin_bodies = {plant.GetBodyByName(f"{name}_body").index()
                           for name in ("bin0", "bin1")}
        self._inspector = None
        self.held_at_close: tuple[int, ...] = ()
        self.width_at_close = math.nan
        self.ever_lifted: set[int] = set()

    # ------------------------------------------------------------- contacts
    def body_pairs(self, plant_context) -> set[tuple[int, int]]:
        """Unordered (BodyIndex, BodyIndex) pairs in contact now."""
        results = self.plant.get_contact_results_output_port().Eval(plant_context)
        pairs = set()
        for i in range(results.num_point_pair_contacts()):
            info = results.point_pair_contact_info(i)
            pairs.add(_pair(info.bodyA_index(), info.bodyB_index()))
        if results.num_hydroelastic_contacts():
            inspector = self._query_inspector(plant_context)
            for i in range(results.num_hydroelastic_contacts()):
                surface = results.hydroelastic_contact_info(i).contact_surface()
                a = self.plant.GetBodyFromFrameId(inspector.GetFrameId(surface.id_M()))
                b = self.plant.GetBodyFromFrameId(inspector.GetFrameId(surface.id_N()))
                pairs.add(_pair(a.index(), b.index()))
        return pairs

    def _query_inspector(self, plant_context):
        if self._inspector is None:
            query = self.plant.get_geometry_query_input_port().Eval(plant_context)
            self._inspector = query.inspector()
        return self._inspector

    def held(self, plant_context) -> set[int]:
        """Indices of the objects touching both fingers now."""
        return self._between_fingers(self.body_pairs(plant_context))

    def _between_fingers(self, pairs) -> set[int]:
        touching = {side: {self.object_of[o] for pair in pairs for o in pair
                           if side in pair and o in self.object_of}
                    for side in (self.left, self.right)}
        return touching[self.left] & touching[self.right]

    # --------------------------------------------------------------- checks
    def blow_up(self, plant_context) -> str:
        x = self.plant.GetPositionsAndVelocities(plant_context)
        if not np.all(np.isfinite(x)):
            return "non-finite state"
        p = np.array([self.plant.EvalBodyPoseInWorld(plant_context, b).translation()
                      for b in self.bodies + self.gripper_bodies[:1]])
        far = (np.linalg.norm(p[:, :2], axis=1) > WORLD_RADIUS) | (p[:, 2] > WORLD_RADIUS)
        if np.any(far):
            k = int(np.flatnonzero(far)[0])
            return f"a body left the world (body {k} at {p[k].round(2).tolist()} m)"
        return ""

    def touches(self, plant_context, bodies: set) -> bool:
        """Does any gripper body touch one of ``bodies`` (BodyIndex set) now?"""
        return any((a in self.gripper and b in bodies) or (b in self.gripper and a in bodies)
                   for a, b in self.body_pairs(plant_context))

    def gripper_touches_bin(self, plant_context) -> bool:
        return self.touches(plant_context, self.bin_bodies)

    def record_close(self, plant_context, width: float) -> bool:
        """Record the pad-to-pad ``width`` (m) and what is held; True if the gripper
        closed empty and touches no object."""
        self.width_at_close = width
        pairs = self.body_pairs(plant_context)
        self.held_at_close = tuple(sorted(self._between_fingers(pairs)))
        touching = any((a in self.gripper and b in self.object_of)
                       or (b in self.gripper and a in self.object_of) for a, b in pairs)
        return width < self.closed_pad_width + EMPTY_WIDTH_TOLERANCE and not touching

    def track_lift(self, plant_context) -> None:
        self.ever_lifted |= set(self.lifted(self.object_poses(plant_context)))

    # ---------------------------------------------------------------- state
    def object_poses(self, plant_context) -> np.ndarray:
        return np.array([self.plant.EvalBodyPoseInWorld(plant_context, b).GetAsMatrix4()
                         for b in self.bodies]).reshape(-1, 4, 4)

    def lifted(self, X_WO: np.ndarray) -> tuple[int, ...]:
        z = X_WO[:, 2, 3]
        return tuple(int(i) for i in np.flatnonzero((z - self.z0 >= self.rise)
                                                    & (z > self.rim_z)))

    def outside(self, X_WO: np.ndarray) -> tuple[int, ...]:
        p = X_WO[:, :3, 3]
        inside = self.target.contains_xy(p) & (p[:, 2] > self.floor_z - FALLEN_DEPTH) & (
            p[:, 2] < self.rim_z)
        return tuple(int(i) for i in np.flatnonzero(~inside))

    def max_speed(self, plant_context, exclude=()) -> float:
        keep = [b for i, b in enumerate(self.bodies) if i not in set(exclude)]
        if not keep:
            return 0.0
        V = np.array([self.plant.EvalBodySpatialVelocityInWorld(plant_context, b).get_coeffs()
                      for b in keep])
        return float(np.linalg.norm(V[:, 3:], axis=1).max())

    def penetration(self, plant_context, exclude=()) -> float:
        """m, the deepest point-pair penetration not involving the gripper or ``exclude``."""
        query = self.plant.get_geometry_query_input_port().Eval(plant_context)
        inspector = query.inspector()
        skip = self.gripper | {self.bodies[i].index() for i in exclude}
        depth = 0.0
        for pair in query.ComputePointPairPenetration():
            bodies = {self.plant.GetBodyFromFrameId(inspector.GetFrameId(g)).index()
                      for g in (pair.id_A, pair.id_B)}
            if not bodies & skip:
                depth = max(depth, pair.depth)
        return depth

    def classify(self, plant_context, lifted: tuple[int, ...]) -> tuple[GraspStatus, str]:
        if len(lifted) >= 2:
            return GraspStatus.DOUBLE_PICK, f"{len(lifted)} objects lifted"
        if len(lifted) == 1:
            if lifted[0] in self._between_fingers(self.body_pairs(plant_context)):
                return GraspStatus.SUCCESS, "one object held between the fingers"
            return GraspStatus.MISS, "one object lifted but not held between the fingers"
        if self.ever_lifted:
            return GraspStatus.SLIP, f"object(s) {sorted(self.ever_lifted)} lifted, then dropped"
        if self.held_at_close:
            return GraspStatus.SLIP, (f"object(s) {list(self.held_at_close)} held at the close, "
                                      "lost during the lift")
        return GraspStatus.MISS, "the fingers closed on nothing"


def _pair(a, b) -> tuple[int, int]:
    return (a, b) if int(a) <= int(b) else (b, a)


def _pair(a, b) -> tuple[int, int]:
    return (a, b) if int(a) <= int(b) else (b, a)
