"""The Schunk WSG 50 geometry, in one place, in the gripper frame G.

Frame G is the body frame of link ``body`` in drake_models'
``wsg_50_description/sdf/schunk_wsg_50_with_tip.sdf`` (its ``body_frame``).
In that frame:

- x is the closing direction (the fingers slide along +-x),
- y is the approach direction, from the palm toward the fingertips,
- z = x cross y completes the right-handed frame.

So a pose X_WG from the planner is the pose of that SDF's ``body`` link in W
and can be sent unchanged to a floating WSG built from the SDF.

Three opening quantities, one name each (metres):

- **per-finger travel** q: each finger joint's position, q in [0, finger_travel]
  (q_left = -q, q_right = +q);
- **separation** s = 2 q: the command of Drake's SchunkWsgPositionController,
  s in [0, max_separation]; ``GraspConfig.opening`` is a separation;
- **pad-to-pad width** ``pad_width(s)``: the distance between the two fingers'
  tip spheres, the widest graspable object. Each finger carries four 1 mm tip
  spheres that stand ``tip_protrusion`` inward of its collision box, so
  pad_width(s) = s + 2 * (finger_x_closed - finger_half_x - tip_protrusion)
  = s + 0.005 m.

All numbers below are read from the SDF. The finger frames sit at
x = -+(finger_x_closed + s/2).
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
    finger_x_closed: |x| of each finger box centre at separation 0.
    finger_travel: per-finger joint travel (SDF limit): each joint's q is in
        [0, finger_travel], so the largest separation is twice this.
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

    # ---- opening: separation s = 2 q, per-finger travel q, pad-to-pad width

    @property
    def max_separation(self) -> float:
        """m, the largest finger separation (both joints at their travel limits)."""
        return 2.0 * self.finger_travel

    @property
    def pad_inset(self) -> float:
        """m, |x| in G of a pad's inner face (the tip spheres) at separation 0."""
        return self.finger_inner_x(0.0) - self.tip_protrusion

    def pad_width(self, separation):
        """m, pad-to-pad width (between the tip spheres) at finger separation
        ``separation`` (m, scalar or array; 2 x the per-finger travel q)."""
        return 2.0 * (self.pad_inset + 0.5 * np.asarray(separation))

    @property
    def min_pad_width(self) -> float:
        """m, pad-to-pad width with the fingers closed (separation 0)."""
        return self.pad_width(0.0)

    @property
    def max_pad_width(self) -> float:
        """m, pad-to-pad width with the fingers open (separation max_separation)."""
        return self.pad_width(self.max_separation)

    def finger_inner_x(self, separation: float) -> float:
        """m, |x| of a finger box's inner face at finger separation ``separation`` (m)."""
        return self.finger_x_closed + 0.5 * separation - 0.5 * self.finger_size[0]

    # ---- lengths along the approach (y of G)

    @property
    def fingertip_y(self) -> float:
        """m, y in G of the finger boxes' far ends (the fingertips)."""
        return self.finger_y + 0.5 * self.finger_size[1]

    @property
    def pad_center_y(self) -> float:
        """m, y in G of the fingertip pad centre: the point to put mid-object."""
        return 0.5 * (self.tip_y_range[0] + self.tip_y_range[1])

    @property
    def pad_half_length(self) -> float:
        """m, half the y span of the tip spheres' centres (the pad's length)."""
        return 0.5 * (self.tip_y_range[1] - self.tip_y_range[0]) - TIP_RADIUS

    @property
    def pad_half_depth(self) -> float:
        """m, half the z span of the tip spheres' centres (the pad's depth)."""
        return 0.5 * self.finger_size[2]

    # ---- boxes and regions in G

    def boxes_G(self, separation: float, margin: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """Centres (3, 3) and half sizes (3, 3) in G of body, left finger, right finger.

        separation: m, finger separation. margin: m, added to every half size.
        Rows: 0 body, 1 left finger (-x), 2 right finger (+x). All boxes are axis-aligned in G.
        """
        x = self.finger_x_closed + 0.5 * separation
        centres = np.array([[0.0, 0.0, 0.0], [-x, self.finger_y, 0.0], [x, self.finger_y, 0.0]])
        half = 0.5 * np.array([self.body_size, self.finger_size, self.finger_size]) + margin
        return centres, half

    def region_G(self, separation: float) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) corners in G of the region between the finger pads at finger
        separation ``separation`` (m).

        x spans the gap between the finger boxes' inner faces, y the tip pads'
        span (clipped to the fingertips), z the finger width.
        """
        xi = self.finger_inner_x(separation)
        hz = 0.5 * self.finger_size[2]
        lo = np.array([-xi, self.tip_y_range[0], -hz])
        hi = np.array([xi, min(self.tip_y_range[1], self.fingertip_y), hz])
        return lo, hi

    @property
    def palm_half_extents(self) -> tuple[float, float, float]:
        return tuple(0.5 * v for v in self.body_size)

    def corners_G(self) -> np.ndarray:
        """(8, 3) corners in G of a box holding the whole open gripper, m."""
        x, y, z = self.palm_half_extents
        return np.array(np.meshgrid([-x, x], [-y, self.fingertip_y], [-z, z],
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


WSG_50 = WsgGeometry()
