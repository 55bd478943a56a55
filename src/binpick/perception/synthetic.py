"""Analytic depth images with exact normals, for tests and the accuracy benchmark.

A pinhole camera's rays are intersected in closed form with planes and with
posed library shapes (``binpick.models.shapes``: each kind's own ray cast),
given directly as PosedShapes or by the conveniences Sphere, Cylinder (along
W's z) and Box (axis-aligned); each pixel keeps the nearest hit. Renderers
tessellate curved shapes, so they cannot give ground-truth normals; this can.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from binpick.errors import ScenarioError
from binpick.models.shapes import Shape
from binpick.perception.depth import pixel_rays
from binpick.spec.perception import CameraSpec
from binpick.station.cameras import CameraImage, Intrinsics


@dataclass(frozen=True)
class Plane:
    """Points p with n . p = offset (n unit, in W); normal n."""

    n: tuple[float, float, float]
    offset: float

    def ray_cast(self, o_W: np.ndarray, d_W: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(N,) ray parameter of the hit along d_W (N, 3) from o_W (3,) (inf if none), and
        the unit normal on the side the rays come from."""
        n = np.asarray(self.n, float) / np.linalg.norm(self.n)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (self.offset - n @ o_W) / (d_W @ n)
        t = np.where(np.isfinite(t) & (t > 0), t, np.inf)
        facing = np.where((d_W @ n < 0)[:, None], n, -n)  # the side the camera sees
        return t, facing


@dataclass(frozen=True, eq=False)  # X_WS is an array: no elementwise ==
class PosedShape:
    """A library Shape whose frame S is posed at X_WS (4, 4) in W (its p_OS, rpy_OS unused)."""

    shape: Shape
    X_WS: np.ndarray

    def ray_cast(self, o_W: np.ndarray, d_W: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(N,) ray parameter of the first hit along d_W (N, 3) (any length) from o_W (3,)
        (inf if none), and (N, 3) outward unit normals in W."""
        X = np.asarray(self.X_WS, float)
        R, p = X[:3, :3], X[:3, 3]
        scale = np.linalg.norm(d_W, axis=1)  # the shapes cast unit rays, in metres
        u_S = (d_W / scale[:, None]) @ R
        o_S = np.broadcast_to((np.asarray(o_W, float) - p) @ R, u_S.shape)
        t, n_S = self.shape.ray_cast(o_S, u_S)
        return t / scale, n_S @ R.T


def _translation(p_W) -> np.ndarray:
    X = np.eye(4)
    X[:3, 3] = p_W
    return X


@dataclass(frozen=True)
class Sphere:
    center: tuple[float, float, float]
    radius: float

    def posed(self) -> PosedShape:
        return PosedShape(Shape("sphere", (self.radius,)), _translation(self.center))

    def ray_cast(self, o_W, d_W):
        return self.posed().ray_cast(o_W, d_W)


@dataclass(frozen=True)
class Cylinder:
    """Axis along W's z from z0 to z1, capped at both ends."""

    center_xy: tuple[float, float]
    radius: float
    z0: float
    z1: float

    def posed(self) -> PosedShape:
        cx, cy = self.center_xy
        return PosedShape(Shape("cylinder", (self.radius, self.z1 - self.z0)),
                          _translation((cx, cy, 0.5 * (self.z0 + self.z1))))

    def ray_cast(self, o_W, d_W):
        return self.posed().ray_cast(o_W, d_W)


@dataclass(frozen=True)
class Box:
    """Axis-aligned box with corners lo, hi in W."""

    lo: tuple[float, float, float]
    hi: tuple[float, float, float]

    def posed(self) -> PosedShape:
        lo, hi = np.asarray(self.lo, float), np.asarray(self.hi, float)
        return PosedShape(Shape("box", tuple(float(v) for v in hi - lo)),
                          _translation(0.5 * (lo + hi)))

    def ray_cast(self, o_W, d_W):
        return self.posed().ray_cast(o_W, d_W)


@dataclass(frozen=True)
class SyntheticView:
    """image: the depth capture; normals_W: (H, W, 3) exact unit normals (NaN where no hit);
    shape: (H, W) int, index of the shape hit (-1 none)."""

    image: CameraImage
    normals_W: np.ndarray
    shape: np.ndarray


def look_at(p_WC, target_W) -> np.ndarray:
    """(4, 4) X_WC of a camera at ``p_WC`` looking at ``target_W`` (C: z forward, y down)."""
    return CameraSpec(p_BC=tuple(p_WC), target_B=tuple(target_W)).X_BC()


def intrinsics_for(width: int = 640, height: int = 480, fov_y: float = np.pi / 4) -> Intrinsics:
    f = 0.5 * height / np.tan(0.5 * fov_y)
    return Intrinsics(width, height, f, f, width / 2.0 - 0.5, height / 2.0 - 0.5)


def render(shapes, X_WC: np.ndarray, intrinsics: Intrinsics,
           depth_range: tuple[float, float] = (0.1, 3.0), name: str = "synthetic",
           camera: int = 0) -> SyntheticView:
    """Ray-cast ``shapes`` (Planes, PosedShapes, Spheres, Cylinders, Boxes) from camera
    pose ``X_WC``; depth is inf where nothing is hit."""
    if not shapes:
        raise ScenarioError("shapes is empty; expected at least one shape to render")
    for shape in shapes:
        if not isinstance(shape, Plane | PosedShape | Sphere | Cylinder | Box):
            raise ScenarioError(f"unknown synthetic shape {type(shape).__name__}; expected a "
                                "Plane, PosedShape, Sphere, Cylinder or Box")
    rx, ry = pixel_rays(intrinsics)
    H, W = intrinsics.height, intrinsics.width
    d_C = np.stack(np.broadcast_arrays(rx[None, :], ry[:, None], np.ones((H, 1))), axis=-1)
    R, o = X_WC[:3, :3], X_WC[:3, 3]
    d = np.einsum("ij,nj->ni", R, d_C.reshape(-1, 3))  # t along d is the depth z in C
    best_t = np.full(len(d), np.inf)
    best_n = np.full((len(d), 3), np.nan)
    best_s = np.full(len(d), -1)
    for s_index, shape in enumerate(shapes):
        t, n = shape.ray_cast(o, d)
        closer = t < best_t
        best_t[closer], best_n[closer], best_s[closer] = t[closer], n[closer], s_index
    lo, hi = depth_range
    best_t[(best_t < lo) | (best_t > hi)] = np.inf
    image = CameraImage(best_t.reshape(H, W).astype(np.float32), np.array(X_WC, float),
                        intrinsics, name, camera, depth_range)
    best_n[~np.isfinite(best_t)] = np.nan
    best_s[~np.isfinite(best_t)] = -1
    return SyntheticView(image, best_n.reshape(H, W, 3), best_s.reshape(H, W))


def angle_error_deg(n_est: np.ndarray, n_true: np.ndarray) -> np.ndarray:
    """(N,) degrees between estimated and true unit normals (sign matters)."""
    cos = np.einsum("ij,ij->i", n_est, n_true)
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
