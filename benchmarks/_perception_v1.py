"""The perception pipeline as first merged (commit 7fdfe63): the "before" peer of the benchmark.

A frozen copy of depth.back_project, crop.crop_mask, normals.depth_image_normals
and downsample.voxel_downsample as they were before the speed-up, so the
benchmark can time old and new on the same images in one run. Not library code.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from binpick.errors import ScenarioError
from binpick.perception.cloud import ProcessedCloud
from binpick.station.cameras import CameraImage, Intrinsics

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


def crop_mask(p_W: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """(N,) bool: is each point of ``p_W`` (N, 3) inside the box [lower, upper] (inclusive)?"""
    lower, upper = np.asarray(lower, float), np.asarray(upper, float)
    if lower.shape != (3,) or upper.shape != (3,) or np.any(lower > upper):
        raise ScenarioError(f"crop box lower={lower}, upper={upper}; "
                            "expected two 3-vectors with lower <= upper")
    p = np.asarray(p_W, float).reshape(-1, 3)
    keep = (p[:, 0] >= lower[0]) & (p[:, 0] <= upper[0])
    for i in (1, 2):  # column by column: no (N, 3) temporaries
        keep &= (p[:, i] >= lower[i]) & (p[:, i] <= upper[i])
    return keep


# Fewer neighbours than this cannot define a plane.
MIN_NEIGHBOURS = 3
# Relative size below which a cross product counts as zero (a degenerate covariance).
_DEGENERATE = 1e-12
# Points per block in per-point arithmetic. Blocks this small keep numpy's temporaries
# in reused heap memory; whole-cloud temporaries (0.1-4 MB) are fresh pages every time,
# and on a VM the page faults cost more than the arithmetic (3-10x measured).
CHUNK = 8192


def _chunks(n: int, size: int = CHUNK):
    return (slice(i, min(i + size, n)) for i in range(0, n, size))


@dataclass(frozen=True)
class NormalEstimate:
    """normals: (N, 3) unit, toward the camera; curvature: (N,); ok: (N,) bool, enough
    neighbours for a plane (normals and curvature are NaN where not ok).
    eigenvalues: (N, 3) ascending, m^2, of the neighbourhood covariance."""

    normals: np.ndarray
    curvature: np.ndarray
    ok: np.ndarray
    eigenvalues: np.ndarray


def sym3_eigen_smallest(c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Closed-form eigen-decomposition of many symmetric 3x3 matrices (see ``_sym3``)."""
    c = np.asarray(c, dtype=np.float64)
    if c.ndim == 3:
        c = np.stack([c[:, 0, 0], c[:, 0, 1], c[:, 0, 2], c[:, 1, 1], c[:, 1, 2], c[:, 2, 2]],
                     axis=1)
    eig, vec = np.empty((len(c), 3)), np.empty((len(c), 3))
    for sl in _chunks(len(c)):
        eig[sl], vec[sl] = _sym3(c[sl])
    return eig, vec


def _sym3(c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Closed-form eigen-decomposition of many symmetric 3x3 matrices.

    c: (N, 6) as (xx, xy, xz, yy, yz, zz), or (N, 3, 3).
    Returns (eigenvalues (N, 3) ascending, eigenvector of the smallest (N, 3) unit).
    Uses the trigonometric solution of the characteristic cubic (Smith 1961),
    then the largest cross product of two rows of (C - lambda_min I); all
    component-wise on (N,) arrays, which is several times faster than
    ``np.linalg.eigh`` on (N, 3, 3).
    """
    a00, a01, a02, a11, a12, a22 = (np.ascontiguousarray(c[:, i]) for i in range(6))
    q = (a00 + a11 + a22) / 3.0
    b00, b11, b22 = a00 - q, a11 - q, a22 - q
    p1 = a01 * a01 + a02 * a02 + a12 * a12
    p = np.sqrt((b00 * b00 + b11 * b11 + b22 * b22 + 2.0 * p1) / 6.0)
    det_b = (b00 * (b11 * b22 - a12 * a12) - a01 * (a01 * b22 - a12 * a02)
             + a02 * (a01 * a12 - b11 * a02))
    with np.errstate(invalid="ignore", divide="ignore"):
        r = np.clip(det_b / (2.0 * p * p * p), -1.0, 1.0)
    r[p == 0] = 1.0  # C = q I
    phi = np.arccos(r) / 3.0
    l_max = q + 2.0 * p * np.cos(phi)
    l_min = q + 2.0 * p * np.cos(phi + 2.0 * np.pi / 3.0)
    eig = np.stack([l_min, 3.0 * q - l_max - l_min, l_max], axis=1)

    # Rows of M = C - l_min I; the null vector is the largest cross product of two rows.
    m00, m11, m22 = a00 - l_min, a11 - l_min, a22 - l_min
    x0, y0, z0 = a01 * a12 - a02 * m11, a02 * a01 - m00 * a12, m00 * m11 - a01 * a01
    x1, y1, z1 = a01 * m22 - a02 * a12, a02 * a02 - m00 * m22, m00 * a12 - a01 * a02
    x2, y2, z2 = m11 * m22 - a12 * a12, a12 * a02 - a01 * m22, a01 * a12 - m11 * a02
    n0, n1, n2 = x0 * x0 + y0 * y0 + z0 * z0, x1 * x1 + y1 * y1 + z1 * z1, \
        x2 * x2 + y2 * y2 + z2 * z2
    use1 = n1 > n0
    x, y, z, nn = np.where(use1, x1, x0), np.where(use1, y1, y0), np.where(use1, z1, z0), \
        np.maximum(n0, n1)
    use2 = n2 > nn
    v = np.stack([np.where(use2, x2, x), np.where(use2, y2, y), np.where(use2, z2, z)], axis=1)
    vn = np.sqrt(np.maximum(nn, n2))
    scale = np.maximum(np.abs(l_max), 1e-300) ** 2
    degenerate = vn <= _DEGENERATE * scale
    if np.any(degenerate):
        # lambda_min is a repeated root: any unit vector orthogonal to the largest row works.
        rows = np.stack([np.stack([m00, a01, a02], 1), np.stack([a01, m11, a12], 1),
                         np.stack([a02, a12, m22], 1)], axis=1)[degenerate]
        big = rows[np.arange(len(rows)), np.argmax(np.einsum("nij,nij->ni", rows, rows), axis=1)]
        other = np.where(np.abs(big[:, :1]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]])
        w = np.cross(big, other)
        wn = np.linalg.norm(w, axis=1)
        w[wn == 0] = (0.0, 0.0, 1.0)  # C = l I: every direction is an eigenvector
        v[degenerate] = w
        vn[degenerate] = np.where(wn > 0, wn, 1.0)
    return eig, v / vn[:, None]


def _finish(eig: np.ndarray, n: np.ndarray, ok: np.ndarray, toward: np.ndarray) -> NormalEstimate:
    """Flip each normal to face ``toward`` (N, 3) (the camera, from the point) and mask."""
    flip = np.einsum("ij,ij->i", n, toward) < 0
    n = np.where(flip[:, None], -n, n)
    total = eig.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        curvature = np.where(total > 0, np.maximum(eig[:, 0], 0.0) / total, 0.0)
    n[~ok] = np.nan
    curvature[~ok] = np.nan
    return NormalEstimate(n, curvature, ok, eig)


def depth_image_normals(depth: np.ndarray, valid: np.ndarray, pixels: np.ndarray,
                        intrinsics, window: int = 3, depth_jump: float = 5.0) -> NormalEstimate:
    """Normals in camera frame C at ``pixels`` from a (2 window + 1)^2 pixel neighbourhood.

    depth: (H, W) m along C's +z; valid: (H, W) bool; pixels: (N,) flat indices of the
    pixels wanted; intrinsics: the camera's ``Intrinsics``. A neighbour whose depth
    differs from the centre's by more than ``depth_jump`` times its lateral distance
    is ignored. Normals face the camera (C's origin).
    """
    H, W = valid.shape
    pixels = np.asarray(pixels, dtype=np.int64)
    if pixels.size == 0:
        return NormalEstimate(np.zeros((0, 3)), np.zeros(0), np.zeros(0, bool), np.zeros((0, 3)))
    if window < 1:
        raise ScenarioError(f"window={window}; expected a half-width >= 1 pixel")
    rows, cols = np.divmod(pixels, W)
    # Work on the sub-image that the wanted pixels' windows cover.
    r0, r1 = max(rows.min() - window, 0), min(rows.max() + window + 1, H)
    c0, c1 = max(cols.min() - window, 0), min(cols.max() + window + 1, W)
    k = intrinsics
    sub_k = Intrinsics(c1 - c0, r1 - r0, k.fx, k.fy, k.cx - c0, k.cy - r0)
    sub_valid = valid[r0:r1, c0:c1]
    sub_p = depth_to_points_C(np.where(sub_valid, depth[r0:r1, c0:c1], 0.0), sub_k)
    focal = k.fy
    h, w = sub_valid.shape
    sub_pixels = (rows - r0) * w + (cols - c0)
    origin = sub_p[sub_valid].mean(axis=0) if sub_valid.any() else np.zeros(3)
    # Ten channels: weight, x, y, z and the six products, zero where invalid.
    channels = np.empty((10, h, w))
    channels[0] = sub_valid
    for i in range(3):
        np.subtract(sub_p[..., i], origin[i], out=channels[1 + i])
        channels[1 + i] *= channels[0]
    for j, (a, b) in enumerate(((1, 1), (1, 2), (1, 3), (2, 2), (2, 3), (3, 3))):
        np.multiply(channels[a], channels[b], out=channels[4 + j])
    size = 2 * window + 1
    sums = ndimage.uniform_filter(channels, size=(1, size, size), mode="constant")
    s = sums.reshape(10, -1)[:, sub_pixels]  # means over the window; ratios are what matter
    # Depth range in each window, both signs in one filter call: [max z, max -z].
    z = sub_p[..., 2]
    zz = np.stack([np.where(sub_valid, z, -np.inf), np.where(sub_valid, -z, -np.inf)])
    z_ext = ndimage.maximum_filter(zz, size=(1, size, size), mode="nearest")
    z_ext = z_ext.reshape(2, -1)[:, sub_pixels]
    p_pix = sub_p.reshape(-1, 3)[sub_pixels]
    n = len(sub_pixels)
    out_n, out_c, out_ok, out_e = np.empty((n, 3)), np.empty(n), np.empty(n, bool), \
        np.empty((n, 3))
    for sl in _chunks(n):
        sc = s[:, sl]
        s0 = sc[0]
        with np.errstate(invalid="ignore", divide="ignore"):
            m = sc[1:4] / s0
            cov = np.stack([sc[4] - m[0] * m[0] * s0, sc[5] - m[0] * m[1] * s0,
                            sc[6] - m[0] * m[2] * s0, sc[7] - m[1] * m[1] * s0,
                            sc[8] - m[1] * m[2] * s0, sc[9] - m[2] * m[2] * s0],
                           axis=1) / s0[:, None]
        count = np.rint(s0 * size * size)
        # Windows with a depth jump are redone with the far side left out.
        zc = p_pix[sl, 2]
        allowed = depth_jump * zc / focal  # m of depth change per pixel of lateral offset
        jumpy = np.maximum(z_ext[0, sl] - zc, z_ext[1, sl] + zc) > allowed * window
        if np.any(jumpy):
            idx = np.flatnonzero(jumpy)
            cov[idx], count[idx] = _gated_covariance(sub_p, sub_valid, sub_pixels[sl][idx],
                                                     window, allowed[idx])
        ok = count >= MIN_NEIGHBOURS
        cov[~ok] = 0.0
        eig, vec = _sym3(cov)
        est = _finish(eig, vec, ok, -p_pix[sl])  # the camera is C's origin
        out_n[sl], out_c[sl], out_ok[sl], out_e[sl] = est.normals, est.curvature, ok, eig
    return NormalEstimate(out_n, out_c, out_ok, out_e)


def _gated_covariance(p: np.ndarray, valid: np.ndarray, pixels: np.ndarray, window: int,
                      allowed: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(M, 6) covariance and (M,) neighbour count at ``pixels``, leaving out depth jumps."""
    h, w = valid.shape
    rows, cols = np.divmod(pixels, w)
    flat_p = p.reshape(-1, 3)
    flat_valid = valid.reshape(-1)
    centre = flat_p[pixels]
    s0 = np.zeros(len(pixels))
    s1 = np.zeros((len(pixels), 3))
    s2 = np.zeros((len(pixels), 6))
    for dr in range(-window, window + 1):  # a loop over window offsets, not over points
        rr = np.clip(rows + dr, 0, h - 1)
        for dc in range(-window, window + 1):
            cc = np.clip(cols + dc, 0, w - 1)
            nb_idx = rr * w + cc
            d = flat_p[nb_idx] - centre
            inside = (rows + dr == rr) & (cols + dc == cc)
            keep = (flat_valid[nb_idx] & inside
                    & (np.abs(d[:, 2]) <= allowed * max(1.0, np.hypot(dr, dc))))
            d = d * keep[:, None]
            s0 += keep
            s1 += d
            s2 += np.stack([d[:, 0] * d[:, 0], d[:, 0] * d[:, 1], d[:, 0] * d[:, 2],
                            d[:, 1] * d[:, 1], d[:, 1] * d[:, 2], d[:, 2] * d[:, 2]], axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        m = s1 / s0[:, None]
        outer = np.stack([m[:, 0] * m[:, 0], m[:, 0] * m[:, 1], m[:, 0] * m[:, 2],
                          m[:, 1] * m[:, 1], m[:, 1] * m[:, 2], m[:, 2] * m[:, 2]], axis=1)
        cov = s2 / s0[:, None] - outer
    return np.nan_to_num(cov), s0


def merge(clouds: Sequence[ProcessedCloud], status: str = "ok") -> ProcessedCloud:
    """Concatenate clouds; every point keeps its normal, curvature and camera index."""
    if not clouds:
        return ProcessedCloud.empty_cloud("no_points")
    return ProcessedCloud(
        np.concatenate([c.xyz for c in clouds]),
        np.concatenate([c.normals for c in clouds]),
        np.concatenate([c.curvature for c in clouds]),
        np.concatenate([c.camera for c in clouds]),
        status=status,
    )


# A dense voxel grid (no sort) is used while it has at most this many cells per point.
_DENSE_CELLS_PER_POINT = 16


def voxel_index(xyz: np.ndarray, voxel_size: float) -> tuple[np.ndarray, int]:
    """(N,) voxel id in [0, M) of each point and the number M of occupied voxels.

    Cells have edge ``voxel_size`` m, aligned to W's origin. A cloud inside a
    bin spans few cells, so ids come from a dense grid with ``bincount``; a
    sparse, far-flung cloud falls back to a sort (``np.unique``).
    """
    if not (np.isfinite(voxel_size) and voxel_size > 0):
        raise ScenarioError(f"voxel_size={voxel_size}; expected a size > 0 (m)")
    xyz = np.asarray(xyz, float)
    lo = np.floor(xyz.min(axis=0) / voxel_size)
    extent = np.floor(xyz.max(axis=0) / voxel_size) - lo + 1
    if np.prod(extent) >= 2.0 ** 62:
        raise ScenarioError(f"voxel_size={voxel_size} gives {extent} cells; expected a coarser "
                            "voxel or a smaller cloud")
    ex = extent.astype(np.int64)
    key = np.empty(len(xyz), dtype=np.int64)
    for sl in _chunks(len(xyz)):
        cell = np.floor(xyz[sl] / voxel_size - lo).astype(np.int64)
        np.clip(cell, 0, ex - 1, out=cell)  # guards the floor() of values on a cell boundary
        key[sl] = (cell[:, 0] * ex[1] + cell[:, 1]) * ex[2] + cell[:, 2]
    n_cells = int(np.prod(ex))
    if n_cells <= _DENSE_CELLS_PER_POINT * len(xyz) + 1024:
        occupied = np.bincount(key, minlength=n_cells) > 0
        lut = np.cumsum(occupied) - 1
        return lut[key], int(occupied.sum())
    _, inverse = np.unique(key, return_inverse=True)
    return inverse.reshape(-1), int(inverse.max()) + 1


def voxel_downsample(cloud: ProcessedCloud, voxel_size: float) -> ProcessedCloud:
    """One point per occupied voxel: the centroid of its points.

    The normal is the re-normalised mean of the voxel's normals, the curvature
    their mean, and the camera the one that contributed most points.
    """
    if cloud.empty:
        return ProcessedCloud.empty_cloud(cloud.status if cloud.status != "ok" else "no_points")
    inverse, n_vox = voxel_index(cloud.xyz, voxel_size)
    counts = np.bincount(inverse, minlength=n_vox)
    # Per-voxel sums of xyz, normals, curvature, accumulated in blocks (see normals.CHUNK).
    values = (cloud.xyz, cloud.normals, cloud.curvature[:, None])
    sums = np.zeros((7, n_vox))
    for sl in _chunks(len(inverse)):
        inv = inverse[sl]
        block = np.concatenate([v[sl] for v in values], axis=1)
        for j in range(7):
            sums[j] += np.bincount(inv, weights=block[:, j], minlength=n_vox)
    sums /= counts
    xyz, normals = sums[0:3].T.copy(), sums[3:6].T.copy()
    norm = np.linalg.norm(normals, axis=1)
    # Opposite normals in one voxel (a thin wall seen from both sides) cancel: keep the first.
    first = np.zeros(n_vox, dtype=np.int64)
    first[inverse[::-1]] = np.arange(len(inverse))[::-1]
    cancelled = norm < 1e-6
    normals[cancelled] = cloud.normals[first[cancelled]]
    norm[cancelled] = 1.0
    normals /= norm[:, None]
    curvature = sums[6]
    n_cam = int(cloud.camera.max()) + 2  # camera -1 (unknown) maps to column 0
    votes = np.bincount(inverse * n_cam + (cloud.camera + 1), minlength=n_vox * n_cam)
    camera = votes.reshape(n_vox, n_cam).argmax(axis=1) - 1
    return ProcessedCloud(xyz, normals, curvature, camera, status=cloud.status)


def process_images(images, spec, crop_box) -> tuple[ProcessedCloud, ProcessedCloud, dict]:
    """The old pipeline (depth-image normals, no noise): (final, merged, stage ms)."""
    lower, upper = (np.asarray(v, float) for v in crop_box)
    t = dict.fromkeys(("back_project", "crop", "normals", "merge", "downsample"), 0.0)
    clouds = []
    for image in images:
        t1 = time.perf_counter()
        points = back_project(image, image.depth, spec.pixel_stride)
        t2 = time.perf_counter()
        keep = crop_mask(points.p_W, lower, upper)
        cropped = points.p_W[keep]
        t3 = time.perf_counter()
        est = depth_image_normals(points.depth, points.valid, points.pixels[keep],
                                  image.intrinsics, spec.normals.window, spec.normals.depth_jump)
        normals = rotate_vectors(image.X_WC[:3, :3], est.normals)
        clouds.append(ProcessedCloud(cropped[est.ok], normals[est.ok], est.curvature[est.ok],
                                     np.full(int(est.ok.sum()), image.camera)))
        t4 = time.perf_counter()
        t["back_project"] += t2 - t1
        t["crop"] += t3 - t2
        t["normals"] += t4 - t3
    t5 = time.perf_counter()
    merged = merge(clouds)
    t6 = time.perf_counter()
    final = voxel_downsample(merged, spec.voxel_size)
    t7 = time.perf_counter()
    t["merge"], t["downsample"] = t6 - t5, t7 - t6
    return final, merged, {k: 1e3 * v for k, v in t.items()}
