"""Analytic depth images with exact normals, for tests and the accuracy benchmark.

A pinhole camera's rays are intersected in closed form with planes, spheres,
z-axis cylinders (side and top cap) and axis-aligned boxes; each pixel keeps
the nearest hit. Renderers tessellate curved shapes, so they cannot give
ground-truth normals; this can.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from binpick.errors import ScenarioError
from binpick.perception.depth import pixel_rays
from binpick.spec.perception import CameraSpec
from binpick.station.cameras import CameraImage, Intrinsics


@dataclass(frozen=True)
class Plane:
    """Points p with n . p = offset (n unit, in W); normal n."""

    n: tuple[float, float, float]
    offset: float


@dataclass(frozen=True)
class Sphere:
    center: tuple[float, float, float]
    radius: float


@dataclass(frozen=True)
class Cylinder:
    """Axis along W's z from z0 to z1, with a top cap at z1 (the bottom is hidden)."""

    center_xy: tuple[float, float]
    radius: float
    z0: float
    z1: float


@dataclass(frozen=True)
class Box:
    """Axis-aligned box with corners lo, hi in W."""

    lo: tuple[float, float, float]
    hi: tuple[float, float, float]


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
    """Ray-cast ``shapes`` from camera pose ``X_WC``; depth is inf where nothing is hit."""
    if not shapes:
        raise ScenarioError("shapes is empty; expected at least one shape to render")
    rx, ry = pixel_rays(intrinsics)
    H, W = intrinsics.height, intrinsics.width
    d_C = np.stack(np.broadcast_arrays(rx[None, :], ry[:, None], np.ones((H, 1))), axis=-1)
    R, o = X_WC[:3, :3], X_WC[:3, 3]
    d = np.einsum("ij,nj->ni", R, d_C.reshape(-1, 3))  # t along d is the depth z in C
    best_t = np.full(len(d), np.inf)
    best_n = np.full((len(d), 3), np.nan)
    best_s = np.full(len(d), -1)
    for s_index, shape in enumerate(shapes):
        t, n = _intersect(shape, o, d)
        closer = t < best_t
        best_t[closer], best_n[closer], best_s[closer] = t[closer], n[closer], s_index
    lo, hi = depth_range
    best_t[(best_t < lo) | (best_t > hi)] = np.inf
    image = CameraImage(best_t.reshape(H, W).astype(np.float32), np.array(X_WC, float),
                        intrinsics, name, camera, depth_range)
    best_n[~np.isfinite(best_t)] = np.nan
    best_s[~np.isfinite(best_t)] = -1
    return SyntheticView(image, best_n.reshape(H, W, 3), best_s.reshape(H, W))


def _intersect(shape, o: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(N,) ray parameter of the first hit (inf if none) and (N, 3) outward unit normals."""
    if isinstance(shape, Plane):
        n = np.asarray(shape.n, float) / np.linalg.norm(shape.n)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (shape.offset - n @ o) / (d @ n)
        t = np.where(np.isfinite(t) & (t > 0), t, np.inf)
        facing = np.where((d @ n < 0)[:, None], n, -n)  # the side the camera sees
        return t, facing
    if isinstance(shape, Sphere):
        c = np.asarray(shape.center, float)
        oc = o - c
        a = np.einsum("ij,ij->i", d, d)
        b = 2.0 * d @ oc
        disc = b * b - 4.0 * a * (oc @ oc - shape.radius ** 2)
        with np.errstate(invalid="ignore"):
            t = (-b - np.sqrt(disc)) / (2.0 * a)
        t = np.where((disc >= 0) & (t > 0), t, np.inf)
        p = o + np.where(np.isfinite(t), t, 0.0)[:, None] * d
        return t, (p - c) / shape.radius
    if isinstance(shape, Cylinder):
        cx, cy = shape.center_xy
        ox, oy = o[0] - cx, o[1] - cy
        a = d[:, 0] ** 2 + d[:, 1] ** 2
        b = 2.0 * (ox * d[:, 0] + oy * d[:, 1])
        disc = b * b - 4.0 * a * (ox * ox + oy * oy - shape.radius ** 2)
        with np.errstate(invalid="ignore", divide="ignore"):
            t_side = (-b - np.sqrt(disc)) / (2.0 * a)
            z = o[2] + t_side * d[:, 2]
            t_side = np.where((disc >= 0) & (t_side > 0) & (z >= shape.z0) & (z <= shape.z1),
                              t_side, np.inf)
            t_cap = (shape.z1 - o[2]) / d[:, 2]
        px, py = ox + t_cap * d[:, 0], oy + t_cap * d[:, 1]
        t_cap = np.where((t_cap > 0) & (px * px + py * py <= shape.radius ** 2), t_cap, np.inf)
        side = t_side <= t_cap
        t = np.minimum(t_side, t_cap)
        p = o + np.where(np.isfinite(t), t, 0.0)[:, None] * d
        radial = np.stack([p[:, 0] - cx, p[:, 1] - cy, np.zeros(len(p))], axis=1) / shape.radius
        return t, np.where(side[:, None], radial, [[0.0, 0.0, 1.0]])
    if isinstance(shape, Box):
        lo, hi = np.asarray(shape.lo, float), np.asarray(shape.hi, float)
        with np.errstate(divide="ignore", invalid="ignore"):
            t1, t2 = (lo - o) / d, (hi - o) / d
        t_near = np.minimum(t1, t2)
        t_near = np.where(np.isnan(t_near), -np.inf, t_near)
        t_far = np.where(np.isnan(np.maximum(t1, t2)), np.inf, np.maximum(t1, t2))
        t_in, axis = t_near.max(axis=1), t_near.argmax(axis=1)
        t_out = t_far.min(axis=1)
        t = np.where((t_in <= t_out) & (t_in > 0), t_in, np.inf)
        n = np.zeros((len(d), 3))
        n[np.arange(len(d)), axis] = -np.sign(d[np.arange(len(d)), axis])
        return t, n
    raise ScenarioError(f"unknown synthetic shape {type(shape).__name__}")


def angle_error_deg(n_est: np.ndarray, n_true: np.ndarray) -> np.ndarray:
    """(N,) degrees between estimated and true unit normals (sign matters)."""
    cos = np.einsum("ij,ij->i", n_est, n_true)
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
