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
