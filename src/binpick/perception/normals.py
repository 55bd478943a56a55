"""Normals and curvature, two ways, both vectorised.

(a) ``pca_normals``: the least-squares plane through each point's k nearest
    neighbours in 3D (scipy cKDTree), one batched closed-form 3x3
    eigen-decomposition for all points.
(b) ``depth_image_normals``: the same plane fit over a window of neighbouring
    pixels of the depth image, with no neighbour search. Window sums come from
    box filters; the few windows that straddle a depth discontinuity are redone
    with neighbours across the jump left out.

Both return unit normals pointing toward the camera and the curvature
lambda_min / (lambda_0 + lambda_1 + lambda_2) of the local covariance
(0 for a plane, 1/3 for an isotropic blob).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage
from scipy.spatial import cKDTree

from binpick.errors import ScenarioError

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


def pca_normals(p: np.ndarray, p_camera: np.ndarray, k: int = 30,
                radius: float = np.inf, workers: int = -1) -> NormalEstimate:
    """Normals of points ``p`` (N, 3) from their ``k`` nearest neighbours within ``radius``.

    p_camera: (3,) the camera position in the same frame; normals face it.
    The neighbourhood includes the point itself.
    """
    p = np.asarray(p, dtype=np.float64).reshape(-1, 3)
    n_pts = len(p)
    if k < MIN_NEIGHBOURS:
        raise ScenarioError(f"k={k}; expected at least {MIN_NEIGHBOURS} neighbours")
    if n_pts == 0:
        return NormalEstimate(np.zeros((0, 3)), np.zeros(0), np.zeros(0, bool), np.zeros((0, 3)))
    origin = p.mean(axis=0)
    q = p - origin  # centred, so the covariance sums lose no precision
    k_eff = min(k, n_pts)
    tree = cKDTree(q, balanced_tree=False, compact_nodes=False)
    dist, idx = tree.query(q, k=k_eff, distance_upper_bound=radius, workers=workers)
    dist, idx = dist.reshape(n_pts, k_eff), idx.reshape(n_pts, k_eff)
    cov = np.empty((n_pts, 6))
    count = np.empty(n_pts)
    qx, qy, qz = (np.append(q[:, i], 0.0) for i in range(3))  # index n_pts: "no neighbour"
    for sl in _chunks(n_pts, max(CHUNK // k_eff, 64)):
        w = np.isfinite(dist[sl])
        nb = idx[sl]
        c = w.sum(axis=1)
        x, y, z = qx[nb], qy[nb], qz[nb]
        mx, my, mz = (v.sum(axis=1) / np.maximum(c, 1) for v in (x, y, z))
        x, y, z = (x - mx[:, None]) * w, (y - my[:, None]) * w, (z - mz[:, None]) * w
        cov[sl] = np.stack([(x * x).sum(1), (x * y).sum(1), (x * z).sum(1), (y * y).sum(1),
                            (y * z).sum(1), (z * z).sum(1)], axis=1) / np.maximum(c, 1)[:, None]
        count[sl] = c
    eig, n = sym3_eigen_smallest(cov)
    toward = np.asarray(p_camera, float) - p
    return _finish(eig, n, count >= MIN_NEIGHBOURS, toward)


def depth_image_normals(depth: np.ndarray, valid: np.ndarray, pixels: np.ndarray,
                        intrinsics, window: int = 3, depth_jump: float = 5.0) -> NormalEstimate:
    """Normals in camera frame C at ``pixels`` from a (2 window + 1)^2 pixel neighbourhood.

    depth: (H, W) m along C's +z; valid: (H, W) bool; pixels: (N,) flat indices of the
    pixels wanted; intrinsics: the camera's ``Intrinsics``. A neighbour whose depth
    differs from the centre's by more than ``depth_jump`` times its lateral distance
    is ignored. Normals face the camera (C's origin).
    """
    from binpick.perception.depth import depth_to_points_C
    from binpick.perception.rig import Intrinsics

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
