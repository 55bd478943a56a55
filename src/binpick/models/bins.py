"""The project's bin (a floor plus four walls) and the two-bin station layout.

Frame B is the bin's frame: origin at the centre of the floor's top face,
z up, x and y along the inner edges. Everything here is plain data; it is
registered with a plant by ``binpick.models.register``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw

from binpick.errors import ScenarioError
from binpick.spec import BinSpec

# The standard two-bin station (robot base at the world origin): bin 0 beside the
# robot on -y, turned 90 degrees; bin 1 in front of it on +x. Metres, radians.
STATION_BIN_POSES = (
    ((0.0, -0.6, 0.0), math.pi / 2),
    ((0.6, 0.0, 0.0), 0.0),
)


@dataclass(frozen=True)
class BoxPiece:
    """One box of the bin, in B: centre p_BP (m), full size (m)."""

    name: str
    p_BP: tuple[float, float, float]
    size: tuple[float, float, float]


@dataclass(frozen=True)
class BinGeometry:
    """A bin's dimensions and pose in W.

    spec: the inner size and wall/floor thickness.
    p_WB: m, yaw_WB: rad (bins stand upright, so only yaw is free).
    """

    name: str
    spec: BinSpec
    p_WB: tuple[float, float, float]
    yaw_WB: float

    @property
    def X_WB(self) -> RigidTransform:
        return RigidTransform(RollPitchYaw(0.0, 0.0, self.yaw_WB), np.array(self.p_WB))

    @property
    def inner_half(self) -> np.ndarray:
        """(3,) m, half the inner size; z is half the wall height."""
        return 0.5 * np.array(self.spec.inner_size)

    @property
    def rim_height(self) -> float:
        """m, height of the wall tops above the floor's top face (z in B)."""
        return self.spec.inner_size[2]

    def pieces(self) -> list[BoxPiece]:
        """Floor and four walls as boxes in B."""
        ix, iy, h = self.spec.inner_size
        t, f = self.spec.wall_thickness, self.spec.floor_thickness
        ox, oy = ix + 2 * t, iy + 2 * t
        return [
            BoxPiece("floor", (0.0, 0.0, -0.5 * f), (ox, oy, f)),
            BoxPiece("wall_px", (0.5 * (ix + t), 0.0, 0.5 * h), (t, oy, h)),
            BoxPiece("wall_nx", (-0.5 * (ix + t), 0.0, 0.5 * h), (t, oy, h)),
            BoxPiece("wall_py", (0.0, 0.5 * (iy + t), 0.5 * h), (ix, t, h)),
            BoxPiece("wall_ny", (0.0, -0.5 * (iy + t), 0.5 * h), (ix, t, h)),
        ]

    def inner_box_W(self, height_above_rim: float = 0.0,
                    margin: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """Axis-aligned (lower, upper) corners in W of the bin's inside, m.

        The box spans floor top to rim + ``height_above_rim`` and is shrunk by
        ``margin`` from the walls. This is the perception crop region.
        """
        lo_B = np.array([-self.inner_half[0] + margin, -self.inner_half[1] + margin, 0.0])
        hi_B = np.array([self.inner_half[0] - margin, self.inner_half[1] - margin,
                         self.rim_height + height_above_rim])
        corners_B = np.array(np.meshgrid(*zip(lo_B, hi_B), indexing="ij")).reshape(3, -1)
        corners_W = self.X_WB.multiply(corners_B)
        return corners_W.min(axis=1), corners_W.max(axis=1)

    def to_bin_frame(self, p_W: np.ndarray) -> np.ndarray:
        """(N, 3) points in W -> (N, 3) in B."""
        return self.X_WB.inverse().multiply(np.asarray(p_W, float).T).T

    def contains_xy(self, p_W: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """(N,) bool: is each point within the inner walls (in B's x and y), less margin?"""
        p_B = self.to_bin_frame(p_W)
        return np.all(np.abs(p_B[:, :2]) <= self.inner_half[:2] - margin, axis=1)


def station_bins(spec: BinSpec) -> tuple[BinGeometry, BinGeometry]:
    """The two bins of the standard station, both built from ``spec``."""
    spec.validate()
    return tuple(
        BinGeometry(f"bin{i}", spec, p, yaw) for i, (p, yaw) in enumerate(STATION_BIN_POSES)
    )


def capacity_check(bin_: BinGeometry, total_volume: float, count: int,
                   packing_fraction: float = 0.35) -> None:
    """Raise ScenarioError if ``count`` objects of ``total_volume`` m^3 cannot fit.

    Random piles of convex objects pack at well under 0.5; the bin is allowed
    to fill to ``packing_fraction`` of its volume up to the rim.
    """
    capacity = packing_fraction * float(np.prod(bin_.spec.inner_size))
    if total_volume > capacity:
        raise ScenarioError(
            f"scene.objects.count={count}: the objects' volume {total_volume * 1e3:.1f} L exceeds "
            f"what bin {bin_.name} can hold ({capacity * 1e3:.1f} L at packing fraction "
            f"{packing_fraction}); expected fewer or smaller objects"
        )
