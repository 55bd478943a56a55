"""Depth image -> points, vectorised (checked against Drake's DepthImageToPointCloud in tests)."""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from binpick.perception.scratch import scratch
from binpick.station.cameras import CameraImage, Intrinsics


@dataclass(frozen=True)
class PointImage:
    """An organised point cloud: one camera's depth image back-projected into a frame F.

    depth: (H, W) m along the optical axis (any value where not valid);
    valid: (H, W) bool; P_F: (3, H, W) float64, m, each pixel's point in F (finite
    everywhere; its value where not valid is ignored); intrinsics: the camera's;
    X_FC: (4, 4) the camera's pose in F (identity for F = C).
    """

    depth: np.ndarray
    valid: np.ndarray
    P_F: np.ndarray
    intrinsics: object
    X_FC: np.ndarray


@dataclass(frozen=True)
class DepthPoints:
    """A camera's back-projected depth image.

    depth: (H, W) float32, m, the depth used (0 where invalid).
    valid: (H, W) bool, a finite depth inside the camera's depth range.
    p_W: (N, 3) float, m, the valid points in W, in row-major pixel order.
    pixels: (N,) int, flat pixel index (v * W + u) of each row of p_W.
    nonfinite: number of NaN or inf depths dropped; out_of_range: finite but outside the range.
    """

    depth: np.ndarray
    valid: np.ndarray
    p_W: np.ndarray
    pixels: np.ndarray
    nonfinite: int
    out_of_range: int


def transform_points(X_AB: np.ndarray, p_B: np.ndarray) -> np.ndarray:
    """(N, 3) points in B -> A with the (4, 4) pose X_AB.

    einsum, not matmul: OpenBLAS's threaded gemm on (N, 3) x (3, 3) can stall for
    ~100 ms when the other core is busy.
    """
    return np.einsum("ij,nj->ni", X_AB[:3, :3], p_B) + X_AB[:3, 3]


def rotate_vectors(R_AB: np.ndarray, v_B: np.ndarray) -> np.ndarray:
    """(N, 3) vectors in B -> A with the (3, 3) rotation R_AB."""
    return np.einsum("ij,nj->ni", R_AB, v_B)


def pixel_rays(intrinsics: Intrinsics) -> tuple[np.ndarray, np.ndarray]:
    """(W,) x/z of each pixel column and (H,) y/z of each pixel row of the rays in C."""
    k = intrinsics
    return (np.arange(k.width) - k.cx) / k.fx, (np.arange(k.height) - k.cy) / k.fy


def depth_to_points_C(depth: np.ndarray, intrinsics: Intrinsics) -> np.ndarray:
    """(H, W) depth (m along +z of C) -> (H, W, 3) points in C."""
    z = np.asarray(depth, dtype=np.float64)
    rx, ry = pixel_rays(intrinsics)
    return np.stack([rx[None, :] * z, ry[:, None] * z, z], axis=-1)


def point_image_C(depth: np.ndarray, valid: np.ndarray, intrinsics: Intrinsics) -> PointImage:
    """The organised cloud in C of ``depth`` (H, W) m; invalid pixels become C's origin."""
    z = np.where(valid, np.asarray(depth, dtype=np.float64), 0.0)
    rx, ry = pixel_rays(intrinsics)
    P = np.stack([rx[None, :] * z, ry[:, None] * z, z])
    return PointImage(z, np.asarray(valid, bool), P, intrinsics, np.eye(4))


@lru_cache(maxsize=8)
def _rays_W(intrinsics: Intrinsics, R_WC: bytes) -> np.ndarray:
    """(3, H, W) each pixel's ray direction in W, scaled to unit depth (z = 1 in C)."""
    R = np.frombuffer(R_WC).reshape(3, 3)
    rx, ry = pixel_rays(intrinsics)
    d = np.empty((3, intrinsics.height, intrinsics.width))
    for i in range(3):
        d[i] = R[i, 0] * rx[None, :] + R[i, 1] * ry[:, None] + R[i, 2]
    d.flags.writeable = False
    return d


def ray_directions_W(intrinsics: Intrinsics, X_WC: np.ndarray) -> np.ndarray:
    """(3, H, W) read-only, cached: p_W = p_WC + depth * rays at each pixel."""
    R = np.ascontiguousarray(np.asarray(X_WC, dtype=np.float64)[:3, :3])
    return _rays_W(intrinsics, R.tobytes())


@dataclass(frozen=True)
class DepthImage:
    """A camera's depth image back-projected into W, pixel by pixel (no point list yet).

    points: the organised cloud (PointImage in W: depth (H, W) float32, 0 where
    invalid; valid (H, W); P_F (3, H, W) float64 points in W, the camera origin
    where invalid). nonfinite: NaN or inf depths dropped; out_of_range: finite
    depths outside the camera's range.
    """

    points: PointImage
    nonfinite: int
    out_of_range: int

    def select(self, mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(N, 3) points in W and (N,) flat pixel indices of the pixels in ``mask``.

        The points are a transposed (3, N) array: each coordinate is contiguous.
        """
        pixels = np.flatnonzero(mask)
        return np.take(self.points.P_F.reshape(3, -1), pixels, axis=1).T, pixels


def back_project_image(image: CameraImage, depth: np.ndarray | None = None,
                       out: np.ndarray | None = None) -> DepthImage:
    """Back-project every pixel of ``image`` (or of a replacement ``depth``) into W.

    Non-finite depths and depths outside ``image.depth_range`` (Drake reports 0
    for too close, inf for too far) are invalid and counted. out: optional
    (3, H, W) float64 array to hold the points (e.g. a reused work array).
    """
    depth = np.asarray(image.depth if depth is None else depth)
    lo, hi = image.depth_range
    with np.errstate(invalid="ignore"):
        valid = depth >= lo  # NaN compares False
        valid &= depth <= hi
    z = np.where(valid, depth, np.float32(0.0))
    rays = ray_directions_W(image.intrinsics, image.X_WC)
    P = np.empty(rays.shape) if out is None else out
    z64 = scratch("z64", z.shape)
    np.copyto(z64, z)  # one cast, not one per coordinate
    for i in range(3):
        np.multiply(rays[i], z64, out=P[i])
        P[i] += image.X_WC[i, 3]
    n_finite = int(np.count_nonzero(np.isfinite(depth)))
    n_valid = int(np.count_nonzero(valid))
    return DepthImage(PointImage(z, valid, P, image.intrinsics, np.asarray(image.X_WC, float)),
                      int(depth.size - n_finite), n_finite - n_valid)


def back_project(image: CameraImage, depth: np.ndarray | None = None,
                 stride: int = 1) -> DepthPoints:
    """Back-project ``image`` (or a replacement ``depth``, e.g. with noise) into W.

    Non-finite depths and depths outside ``image.depth_range`` (Drake reports 0
    for too close, inf for too far) are dropped and counted. With ``stride`` > 1
    only every stride-th pixel of every stride-th row becomes a point; ``valid``
    stays full-resolution, so pixel-window normals still use every neighbour.
    """
    img = back_project_image(image, depth)
    valid = img.points.valid
    mask = stride_mask(valid, stride)
    p_W, pixels = img.select(mask)
    return DepthPoints(img.points.depth, valid, p_W, pixels, img.nonfinite, img.out_of_range)


def stride_mask(mask: np.ndarray, stride: int) -> np.ndarray:
    """``mask`` (H, W) kept only at every stride-th pixel of every stride-th row."""
    if stride <= 1:
        return mask
    out = np.zeros_like(mask)
    out[::stride, ::stride] = mask[::stride, ::stride]
    return out
