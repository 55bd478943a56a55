"""Scenario schema for perception: the camera rig, the crop, normals, down-sampling, noise.

Camera poses are given in the bin frame B (origin at the floor's top centre,
z up) as a position ``p_BC`` and a look-at point ``target_B``, so the same rig
fits both station bins. Camera frame C follows Drake: +z forward, +x right,
+y down. Metres and radians throughout.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from binpick.errors import ScenarioError
from binpick.spec.checks import int_at_least

NormalMethod = Literal["pca", "depth_image"]
Neighbourhood = Literal["window", "ball"]


# pixels: a camera side beyond any depth sensor's (an image is allocated at this size).
MAX_IMAGE_SIDE = 8192


@dataclass(frozen=True)
class CameraSpec:
    """One RGB-D camera, placed relative to a bin.

    p_BC: m, camera origin in the bin frame B.
    target_B: m, the point in B the optical axis passes through.
    width, height: pixels. fov_y: rad, vertical field of view, in (0, pi).
    """

    p_BC: tuple[float, float, float] = (0.0, 0.45, 0.55)
    target_B: tuple[float, float, float] = (0.0, 0.0, 0.05)
    width: int = 640
    height: int = 480
    fov_y: float = math.pi / 4

    def validate(self, path: str) -> None:
        for name in ("p_BC", "target_B"):
            v = getattr(self, name)
            if len(v) != 3 or not all(math.isfinite(x) and abs(x) <= 100.0 for x in v):
                raise ScenarioError(f"{path}.{name}={v}; expected 3 finite numbers within "
                                    "100 m of the bin")
        int_at_least(self.width, 1, f"{path}.width", MAX_IMAGE_SIDE)
        int_at_least(self.height, 1, f"{path}.height", MAX_IMAGE_SIDE)
        if not (math.isfinite(self.fov_y) and 0.0 < self.fov_y < math.pi):
            raise ScenarioError(f"{path}.fov_y={self.fov_y}; expected a field of view "
                                "in (0, pi) rad")
        if np.linalg.norm(np.subtract(self.target_B, self.p_BC)) < 1e-6:
            raise ScenarioError(f"{path}.target_B={self.target_B} equals p_BC; "
                                "expected a look-at point away from the camera")

    def X_BC(self) -> np.ndarray:
        """(4, 4) pose of camera frame C in B: z toward the target, y pointing down."""
        p = np.asarray(self.p_BC, float)
        z = np.asarray(self.target_B, float) - p
        z /= np.linalg.norm(z)
        up = np.array([0.0, 0.0, 1.0])
        if abs(z @ up) > 0.999:  # looking straight down or up: any horizontal "right" will do
            up = np.array([0.0, 1.0, 0.0])
        x = np.cross(z, up)
        x /= np.linalg.norm(x)
        y = np.cross(z, x)
        X = np.eye(4)
        X[:3, :3] = np.column_stack([x, y, z])
        X[:3, 3] = p
        return X

    @property
    def intrinsics(self) -> tuple[float, float, float, float]:
        """(fx, fy, cx, cy) in pixels, for Drake's CameraInfo(width, height, fov_y)."""
        f = 0.5 * self.height / math.tan(0.5 * self.fov_y)
        return f, f, self.width / 2.0 - 0.5, self.height / 2.0 - 0.5


def _default_cameras() -> tuple[CameraSpec, ...]:
    # Three cameras 120 degrees apart around the bin, above the rim, so the pile's
    # sides are seen from several directions.
    radius, height = 0.45, 0.55
    return tuple(
        CameraSpec(p_BC=(round(radius * math.cos(a), 6), round(radius * math.sin(a), 6), height))
        for a in np.radians([90.0, 210.0, 330.0])
    )


@dataclass(frozen=True)
class CameraRigSpec:
    """The cameras mounted around each bin.

    cameras: the same set is mounted at every bin listed in ``bins``.
    bins: indices of the station bins (0, 1) that get cameras.
    depth_range: (min, max) m; depths outside it are "no return".
    body_size: (x, y, z) m, the camera body box (in C), drawn behind the lens.
    """

    cameras: tuple[CameraSpec, ...] = field(default_factory=_default_cameras)
    bins: tuple[int, ...] = (0, 1)
    depth_range: tuple[float, float] = (0.1, 3.0)
    body_size: tuple[float, float, float] = (0.09, 0.03, 0.04)

    def validate(self, path: str) -> None:
        if not self.cameras:
            raise ScenarioError(f"{path}.cameras is empty; expected at least one camera")
        for i, cam in enumerate(self.cameras):
            cam.validate(f"{path}.cameras[{i}]")
        if not self.bins or len(set(self.bins)) != len(self.bins) or \
                any(b not in (0, 1) for b in self.bins):
            raise ScenarioError(f"{path}.bins={self.bins}; expected distinct indices among 0, 1")
        lo, hi = self.depth_range
        if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo < hi):
            raise ScenarioError(f"{path}.depth_range={self.depth_range}; "
                                "expected 0 < min < max (m)")
        if len(self.body_size) != 3 or not all(math.isfinite(v) and v > 0
                                               for v in self.body_size):
            raise ScenarioError(f"{path}.body_size={self.body_size}; expected 3 sizes > 0 (m)")


@dataclass(frozen=True)
class CropSpec:
    """The region of interest: the bin's inside, from the floor to above the rim (m).

    floor_margin: points this close above the floor's top face are dropped: the floor
        itself, which no grasp can use (the planner knows the floor from the bin model).
    """

    height_above_rim: float = 0.1
    wall_margin: float = 0.002
    floor_margin: float = 0.005

    def validate(self, path: str) -> None:
        for name in ("height_above_rim", "wall_margin", "floor_margin"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ScenarioError(f"{path}.{name}={v}; expected a finite value >= 0 (m)")


@dataclass(frozen=True)
class NormalSpec:
    """How normals and curvature are estimated, per camera.

    method: "pca" (k nearest neighbours in 3D, cKDTree) or "depth_image" (a pixel
        window of the depth image, no neighbour search).
    k: neighbours for "pca". radius: m, neighbours farther away are ignored by "pca".
    window: pixels, the half-width of the "depth_image" window ((2w+1)^2 pixels).
    depth_jump: a neighbour whose depth differs by more than depth_jump times its
        lateral distance is across a depth discontinuity and ignored ("depth_image").
    neighbourhood: "window" (every pixel of the window; box filters, the fastest) or
        "ball" (only the window's pixels within ``ball_radius`` of the centre in 3D,
        as a radius search would take: kNN accuracy on curved surfaces, slower).
    ball_radius: pixels' worth of distance at the centre's depth ("ball"). The
        default, 4.2, is just inside the 7x7 window's half-diagonal (4.24), so the
        ball is round; smaller balls follow curved surfaces more closely, larger
        ones average more sensor noise (4.2 matches or beats kNN normals on both,
        see the README).
    """

    method: NormalMethod = "depth_image"
    k: int = 30
    radius: float = 0.02
    window: int = 3
    depth_jump: float = 5.0
    neighbourhood: Neighbourhood = "window"
    ball_radius: float = 4.2

    def validate(self, path: str) -> None:
        int_at_least(self.k, 3, f"{path}.k", 1000)
        if not (math.isfinite(self.radius) and self.radius > 0):
            raise ScenarioError(f"{path}.radius={self.radius}; expected a radius > 0 (m)")
        int_at_least(self.window, 1, f"{path}.window", 50)
        if not (math.isfinite(self.depth_jump) and self.depth_jump > 0):
            raise ScenarioError(f"{path}.depth_jump={self.depth_jump}; expected a ratio > 0")
        if self.neighbourhood not in ("window", "ball"):
            raise ScenarioError(f"{path}.neighbourhood={self.neighbourhood!r}; expected "
                                "'window' or 'ball'")
        if not (math.isfinite(self.ball_radius) and self.ball_radius > 0):
            raise ScenarioError(f"{path}.ball_radius={self.ball_radius}; expected a radius "
                                "> 0 pixels")


@dataclass(frozen=True)
class NoiseSpec:
    """Optional, seeded sensor realism (off by default).

    Depth noise is Gaussian along each ray with standard deviation
    ``sigma_base + sigma_scale * z**2`` (m, z in m); ``dropout`` is the fraction
    of pixels that return nothing.
    """

    enabled: bool = False
    sigma_base: float = 0.0005
    sigma_scale: float = 0.0015
    dropout: float = 0.01

    def validate(self, path: str) -> None:
        for name in ("sigma_base", "sigma_scale"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ScenarioError(f"{path}.{name}={v}; expected a finite value >= 0 (m)")
        if not (0.0 <= self.dropout < 1.0):
            raise ScenarioError(f"{path}.dropout={self.dropout}; expected a fraction in [0, 1)")


@dataclass(frozen=True)
class PerceptionSpec:
    """The ``perception`` section of a scenario.

    voxel_size: m, the down-sampling voxel edge (one point per voxel, the centroid).
    pixel_stride: 1 turns every pixel into a point; s > 1 keeps every s-th pixel of
        every s-th row (s^2 times fewer points; normals still use full-resolution
        neighbours), a speed knob that barely changes the down-sampled cloud.
    """

    rig: CameraRigSpec = field(default_factory=CameraRigSpec)
    crop: CropSpec = field(default_factory=CropSpec)
    normals: NormalSpec = field(default_factory=NormalSpec)
    noise: NoiseSpec = field(default_factory=NoiseSpec)
    voxel_size: float = 0.005
    pixel_stride: int = 1

    def validate(self, path: str = "perception") -> None:
        self.rig.validate(f"{path}.rig")
        self.crop.validate(f"{path}.crop")
        self.normals.validate(f"{path}.normals")
        self.noise.validate(f"{path}.noise")
        if not (math.isfinite(self.voxel_size) and self.voxel_size > 0):
            raise ScenarioError(f"{path}.voxel_size={self.voxel_size}; expected a size > 0 (m)")
        int_at_least(self.pixel_stride, 1, f"{path}.pixel_stride", 64)
