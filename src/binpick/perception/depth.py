"""Depth image -> points, vectorised (checked against Drake's DepthImageToPointCloud in tests)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from binpick.perception.rig import CameraImage, Intrinsics

_CHUNK = 8192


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


def pixels_to_points_C(depth: np.ndarray, pixels: np.ndarray,
                       intrinsics: Intrinsics) -> np.ndarray:
    """(N, 3) points in C of the flat pixel indices ``pixels`` of ``depth`` (H, W)."""
    rows, cols = np.divmod(pixels, intrinsics.width)
    rx, ry = pixel_rays(intrinsics)
    z = np.asarray(depth, dtype=np.float64).reshape(-1)[pixels]
    return np.stack([rx[cols] * z, ry[rows] * z, z], axis=1)


def back_project(image: CameraImage, depth: np.ndarray | None = None,
                 stride: int = 1) -> DepthPoints:
    """Back-project ``image`` (or a replacement ``depth``, e.g. with noise) into W.

    Non-finite depths and depths outside ``image.depth_range`` (Drake reports 0
    for too close, inf for too far) are dropped and counted. With ``stride`` > 1
    only every stride-th pixel of every stride-th row becomes a point; ``valid``
    stays full-resolution, so pixel-window normals still use every neighbour.
    """
    depth = image.depth if depth is None else depth
    finite = np.isfinite(depth)
    lo, hi = image.depth_range
    with np.errstate(invalid="ignore"):
        valid = finite & (depth >= lo) & (depth <= hi)
    z = np.where(valid, depth, np.float32(0.0))
    if stride > 1:
        sampled = np.zeros_like(valid)
        sampled[::stride, ::stride] = valid[::stride, ::stride]
        pixels = np.flatnonzero(sampled)
    else:
        pixels = np.flatnonzero(valid)
    p_W = np.empty((len(pixels), 3))
    for i in range(0, len(pixels), _CHUNK):  # blocks: see normals.CHUNK
        sl = slice(i, i + _CHUNK)
        p_W[sl] = transform_points(image.X_WC, pixels_to_points_C(z, pixels[sl],
                                                                  image.intrinsics))
    n_finite = int(np.count_nonzero(finite))
    return DepthPoints(z, valid, p_W, pixels, int(depth.size - n_finite),
                       n_finite - int(np.count_nonzero(valid)))
