"""The Schunk WSG 50 geometry, in one place, in the gripper frame G.

Frame G is the body frame of link ``body`` in drake_models'
``wsg_50_description/sdf/schunk_wsg_50_with_tip.sdf`` (its ``body_frame``).
In that frame:

- x is the closing direction (the fingers slide along +-x),
- y is the approach direction, from the palm toward the fingertips,
- z = x cross y completes the right-handed frame.

So a pose X_WG from the planner is the pose of that SDF's ``body`` link in W
and can be sent unchanged to a floating WSG built from the SDF.

All numbers below are read from the SDF (metres). With the finger joints at
q_left = -w/2 and q_right = +w/2 (the convention of Drake's
SchunkWsgPositionController, where the command w is the finger separation),
the finger frames sit at x = -+(finger_x_closed + w/2). Each finger carries
four 1 mm tip spheres that stand ``tip_protrusion`` inward of its collision
box, so the gap between the tips is w + 2 * (finger_x_closed - finger_half_x -
tip_protrusion) = w + 0.005 m.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from binpick.errors import ScenarioError

SDF_URL = "package://drake_models/wsg_50_description/sdf/schunk_wsg_50_with_tip.sdf"
BODY_LINK = "body"
TIP_RADIUS = 0.001  # m, the SDF's fingertip contact spheres


@dataclass(frozen=True)
class WsgGeometry:
    """WSG 50 dimensions (metres) in frame G (= the SDF's ``body`` link frame).

    body_size: full size of the body (palm) collision box, centred at G's origin.
    finger_size: full size of each finger collision box (x thickness, y length, z width).
    finger_y: y of the finger boxes' centres in G.
    finger_x_closed: |x| of each finger box centre at joint position 0 (command 0).
    finger_travel: per-finger joint range (SDF limit), so the largest command is 2x this.
    tip_protrusion: how far the tip spheres stand inward of the finger box's inner face.
    tip_y_range: (low, high) y span of the tip spheres in G: the contact pad.
    """

    body_size: tuple[float, float, float] = (0.146, 0.0725, 0.05)
    finger_size: tuple[float, float, float] = (0.012, 0.082, 0.02)
    finger_y: float = 0.077133  # 0.028 (finger pose in the model) + 0.049133 (body offset)
    finger_x_closed: float = 0.0115
    finger_travel: float = 0.055
    tip_protrusion: float = 0.003  # the sphere at x = -0.008 in the finger frame, radius 0.001
    tip_y_range: tuple[float, float] = (0.097133, 0.119133)

    def validate(self, path: str = "gripper") -> None:
        for name in ("body_size", "finger_size"):
            for i, v in enumerate(getattr(self, name)):
                if not (math.isfinite(v) and v > 0):
                    raise ScenarioError(f"{path}.{name}[{i}]={v}; expected a size > 0 (m)")
        for name in ("finger_y", "finger_x_closed", "finger_travel", "tip_protrusion"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ScenarioError(f"{path}.{name}={v}; expected a finite value >= 0 (m)")
        lo, hi = self.tip_y_range
        if not lo < hi:
            raise ScenarioError(f"{path}.tip_y_range={self.tip_y_range}; expected low < high")

    @property
    def max_command(self) -> float:
        """m, the largest finger separation command (both joints at their limits)."""
        return 2.0 * self.finger_travel

    @property
    def fingertip_y(self) -> float:
        """m, y in G of the finger boxes' far ends (the fingertips)."""
        return self.finger_y + 0.5 * self.finger_size[1]

    def finger_inner_x(self, command: float) -> float:
        """m, |x| of a finger box's inner face for separation command ``command``."""
        return self.finger_x_closed + 0.5 * command - 0.5 * self.finger_size[0]

    def tip_gap(self, command: float) -> float:
        """m, distance between the two fingers' tip spheres: the widest graspable object."""
        return 2.0 * (self.finger_inner_x(command) - self.tip_protrusion)

    def boxes_G(self, command: float, margin: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """Centres (3, 3) and half sizes (3, 3) in G of body, left finger, right finger.

        command: m, finger separation. margin: m, added to every half size.
        Rows: 0 body, 1 left finger (-x), 2 right finger (+x). All boxes are axis-aligned in G.
        """
        x = self.finger_x_closed + 0.5 * command
        centres = np.array([[0.0, 0.0, 0.0], [-x, self.finger_y, 0.0], [x, self.finger_y, 0.0]])
        half = 0.5 * np.array([self.body_size, self.finger_size, self.finger_size]) + margin
        return centres, half

    # ---- the same gripper as the physics rig sees it (per-finger joint opening q)

    @property
    def pad_center_y(self) -> float:
        """m, y in G of the fingertip pad centre: the point to put mid-object."""
        return 0.5 * (self.tip_y_range[0] + self.tip_y_range[1])

    @property
    def tip_y(self) -> float:
        """m, y in G of the fingers' far ends (same as fingertip_y)."""
        return self.fingertip_y

    @property
    def pad_inset(self) -> float:
        """m, |x| in G of a pad's inner face (the tip spheres) with its joint at q = 0."""
        return self.finger_inner_x(0.0) - self.tip_protrusion

    @property
    def max_opening(self) -> float:
        """m, per-finger joint position at the open limit."""
        return self.finger_travel

    @property
    def min_width(self) -> float:
        """m, pad-to-pad width with the fingers closed."""
        return self.width(0.0)

    @property
    def max_width(self) -> float:
        """m, pad-to-pad width with the fingers open."""
        return self.width(self.max_opening)

    def width(self, q_open):
        """Pad-to-pad width (m) for per-finger joint opening ``q_open`` (m)."""
        return 2.0 * (self.pad_inset + np.asarray(q_open))

    @property
    def pad_half_length(self) -> float:
        """m, half the y span of the tip spheres' centres (the pad's length)."""
        return 0.5 * (self.tip_y_range[1] - self.tip_y_range[0]) - TIP_RADIUS

    @property
    def pad_half_depth(self) -> float:
        """m, half the z span of the tip spheres' centres (the pad's depth)."""
        return 0.5 * self.finger_size[2]

    @property
    def palm_half_extents(self) -> tuple[float, float, float]:
        return tuple(0.5 * v for v in self.body_size)

    def corners_G(self) -> np.ndarray:
        """(8, 3) corners in G of a box holding the whole open gripper, m."""
        x, y, z = self.palm_half_extents
        return np.array(np.meshgrid([-x, x], [-y, self.tip_y], [-z, z],
                                    indexing="ij")).reshape(3, -1).T

    @property
    def reach(self) -> float:
        """m, radius about G's origin of a sphere holding the whole open gripper."""
        return float(np.linalg.norm(self.corners_G(), axis=1).max())

    def lowest_point_offset(self, R_WG) -> float:
        """m, z in W of the open gripper's lowest point relative to G's origin, for
        orientation ``R_WG`` (a RotationMatrix or (3, 3); negative: below the origin)."""
        R = R_WG.matrix() if hasattr(R_WG, "matrix") else np.asarray(R_WG)
        return float((R @ self.corners_G().T)[2].min())

    def region_G(self, command: float) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) corners in G of the region between the finger pads.

        x spans the gap between the finger boxes' inner faces, y the tip pads'
        span (clipped to the fingertips), z the finger width.
        """
        xi = self.finger_inner_x(command)
        hz = 0.5 * self.finger_size[2]
        lo = np.array([-xi, self.tip_y_range[0], -hz])
        hi = np.array([xi, min(self.tip_y_range[1], self.fingertip_y), hz])
        return lo, hi


WSG_50 = WsgGeometry()
