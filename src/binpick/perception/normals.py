"""Normals and curvature, two ways, both vectorised.

(a) ``pca_normals``: the least-squares plane through each point's k nearest
    neighbours in 3D (scipy cKDTree), one batched closed-form 3x3
    eigen-decomposition for all points.
(b) ``image_normals`` (and its camera-frame form ``depth_image_normals``): the
    same plane fit over a window of neighbouring pixels of an organised point
    image, with no neighbour search. The ten window sums (count, first and
    second moments) come from separable box filters computed by shifted adds
    in row blocks that stay in cache; the few windows that straddle a depth
    discontinuity are redone with neighbours across the jump left out.

Both return unit normals pointing toward the camera and the curvature
lambda_min / (lambda_0 + lambda_1 + lambda_2) of the local covariance
(0 for a plane, 1/3 for an isotropic blob), from one eigen-solve per point.
"""

from __future__ import annotations

from dataclasses import dataclass
from math import factorial

import numpy as np
from scipy.spatial import cKDTree

from binpick.errors import ScenarioError

# Fewer neighbours than this cannot define a plane.
MIN_NEIGHBOURS = 3
# Relative size below which an adjugate column counts as zero (a repeated smallest eigenvalue).
_DEGENERATE = 1e-12
# Points per block in per-point arithmetic. Blocks this small keep numpy's temporaries
# in reused heap memory; whole-cloud temporaries (0.1-4 MB) are fresh pages every time,
# and on a VM the page faults cost more than the arithmetic (3-10x measured).
CHUNK = 8192
# Padded pixels per row block of the image box filters (10 float64 channels: ~1.3 MB,
# which stays in a 2 MB L2 cache across the filter passes).
_BLOCK_PIXELS = 16384
# Jumpy windows redone per block: (points x window pixels) gathers stay ~100k elements.
_GATED_BLOCK = 2048
# cos(x) = sum_k _COS[k] x^(2k); to x^16 the error is below 3e-16 for |x| <= pi/3.
_COS = tuple((-1) ** k / factorial(2 * k) for k in range(9))
_SQRT3_2 = np.sqrt(3.0) / 2.0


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

    @classmethod
    def empty(cls) -> NormalEstimate:
        return cls(np.zeros((0, 3)), np.zeros(0), np.zeros(0, bool), np.zeros((0, 3)))


def sym3_eigen_smallest(c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Closed-form eigen-decomposition of many symmetric 3x3 matrices.

    c: (N, 6) as (xx, xy, xz, yy, yz, zz), or (N, 3, 3).
    Returns (eigenvalues (N, 3) ascending, unit eigenvector of the smallest (N, 3)).
    """
    c = np.asarray(c, dtype=np.float64)
    if c.ndim == 3:
        c = np.stack([c[:, 0, 0], c[:, 0, 1], c[:, 0, 2], c[:, 1, 1], c[:, 1, 2], c[:, 2, 2]],
                     axis=1)
    eig, vec = np.empty((len(c), 3)), np.empty((len(c), 3))
    for sl in _chunks(len(c)):
        block = c[sl].T.copy()  # six contiguous component rows
        l_min, l_mid, l_max, v = sym3_smallest(*block)
        eig[sl, 0], eig[sl, 1], eig[sl, 2] = l_min, l_mid, l_max
        vec[sl] = v.T
    return eig, vec


def sym3_smallest(a00, a01, a02, a11, a12, a22, toward=None):
    """Eigenvalues and the smallest one's eigenvector of symmetric 3x3 matrices, by components.

    a00 ... a22: (N,) float64 arrays, the upper triangle. toward: optional (3, N);
    if given, each eigenvector is signed to have v . toward >= 0.
    Returns (l_min, l_mid, l_max) (N,) each, ascending, and v (3, N) unit, C v = l_min v.

    The eigenvalues come from the trigonometric solution of the characteristic
    cubic (Smith 1961), with cos(arccos(r) / 3) as a polynomial (np.cos on float64
    costs more than the rest of the solve). adj(C - l_min I) is rank one,
    (l1 - l0)(l2 - l0) v v^T, so the eigenvector is its column with the largest
    diagonal entry or, given ``toward``, adj(C - l_min I) toward, which is v
    already signed (and needs no selection); where that product vanishes
    (toward perpendicular to v, or l_min repeated) the largest column is used.
    """
    tr = a00 + a11 + a22
    q = tr / 3.0
    b00, b11, b22 = a00 - q, a11 - q, a22 - q
    p2 = b00 * b00
    p2 += b11 * b11
    p2 += b22 * b22
    off = a01 * a01
    off += a02 * a02
    off += a12 * a12
    off *= 2.0
    p2 += off
    p2 /= 6.0
    p = np.sqrt(p2)
    det = b11 * b22  # det(C - q I)
    det -= a12 * a12
    det *= b00
    t = a01 * b22
    t -= a12 * a02
    t *= a01
    det -= t
    np.multiply(a01, a12, out=t)
    t -= b11 * a02
    t *= a02
    det += t
    den = p2 * p
    den *= 2.0
    r = np.divide(det, den, out=np.ones_like(det), where=den > 0)  # C = q I: r = 1
    np.clip(r, -1.0, 1.0, out=r)
    x = np.arccos(r, out=r)
    x *= 1.0 / 3.0
    x *= x
    c_max = np.full_like(x, _COS[-1])
    for k in _COS[-2::-1]:  # Horner in x^2
        c_max *= x
        c_max += k
    np.clip(c_max, 0.5, 1.0, out=c_max)
    # cos(phi + 2 pi / 3) = -cos(phi) / 2 - sin(phi) sqrt(3) / 2, phi in [0, pi / 3]
    s = c_max * c_max
    np.subtract(1.0, s, out=s)
    np.maximum(s, 0.0, out=s)
    np.sqrt(s, out=s)
    s *= _SQRT3_2
    c_min = c_max * -0.5
    c_min -= s
    p *= 2.0
    l_max = c_max
    l_max *= p
    l_max += q
    l_min = c_min
    l_min *= p
    l_min += q
    l_mid = tr - l_max
    l_mid -= l_min

    m00, m11, m22 = a00 - l_min, a11 - l_min, a22 - l_min
    d0 = m11 * m22  # adj(M): diagonal d, off-diagonal e
    d0 -= a12 * a12
    d1 = m00 * m22
    d1 -= a02 * a02
    d2 = m00 * m11
    d2 -= a01 * a01
    e01 = a02 * a12
    e01 -= a01 * m22
    e02 = a01 * a12
    e02 -= a02 * m11
    e12 = a01 * a02
    e12 -= m00 * a12
    adj = (d0, e01, e02, d1, e12, d2)
    scale = l_max * l_max
    scale *= _DEGENERATE
    if toward is not None:
        v = _sym_matvec(adj, toward)
        nn = np.einsum("ij,ij->j", v, v)
        tn = np.einsum("ij,ij->j", toward, toward)
        # |adj t| = (l1 - l0)(l2 - l0) |v . t|: too small is a near-perpendicular t (or l0
        # repeated); redo those with the largest column.
        weak = nn <= (scale * scale) * tn
        if np.any(weak):
            idx = np.flatnonzero(weak)
            sub = _largest_column(tuple(a[idx] for a in adj))
            v[:, idx] = sub
            nn[idx] = np.einsum("ij,ij->j", sub, sub)
    else:
        v = _largest_column(adj)
        nn = np.einsum("ij,ij->j", v, v)
    degenerate = nn <= scale * scale
    inv = np.sqrt(nn)
    np.divide(1.0, inv, out=inv, where=inv > 0)
    if np.any(degenerate):
        inv[degenerate] = _degenerate_vectors(v, degenerate, m00, a01, a02, m11, a12, m22)
    if toward is not None:  # adj t is signed already, but not where l_min is nearly repeated
        np.copysign(inv, np.einsum("ij,ij->j", v, toward), out=inv)
    v *= inv
    return l_min, l_mid, l_max, v


def _sym_matvec(s, t) -> np.ndarray:
    """(3, N) products of symmetric matrices s = (s00, s01, s02, s11, s12, s22) and t (3, N)."""
    s00, s01, s02, s11, s12, s22 = s
    t0, t1, t2 = t
    v = np.empty((3, len(s00)))
    np.multiply(s00, t0, out=v[0])
    v[0] += s01 * t1
    v[0] += s02 * t2
    np.multiply(s01, t0, out=v[1])
    v[1] += s11 * t1
    v[1] += s12 * t2
    np.multiply(s02, t0, out=v[2])
    v[2] += s12 * t1
    v[2] += s22 * t2
    return v


def _largest_column(adj) -> np.ndarray:
    """(3, N) the column of the rank-one adj(M) = (d0, e01, e02, d1, e12, d2) with the
    largest diagonal entry."""
    d0, e01, e02, d1, e12, d2 = adj
    use1 = d1 > d0
    use2 = d2 > np.maximum(d0, d1)
    return np.stack([np.where(use2, e02, np.where(use1, e01, d0)),
                     np.where(use2, e12, np.where(use1, d1, e01)),
                     np.where(use2, d2, np.where(use1, e12, e02))])


def _degenerate_vectors(v, degenerate, m00, a01, a02, m11, a12, m22) -> np.ndarray:
    """Fill v (3, N) where ``degenerate`` (l_min repeated): any unit vector orthogonal to the
    largest row of C - l_min I works. Returns 1 / norm of the filled columns."""
    rows = np.stack([np.stack([m00, a01, a02], 1), np.stack([a01, m11, a12], 1),
                     np.stack([a02, a12, m22], 1)], axis=1)[degenerate]
    big = rows[np.arange(len(rows)), np.argmax(np.einsum("nij,nij->ni", rows, rows), axis=1)]
    other = np.where(np.abs(big[:, :1]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]])
    w = np.cross(big, other)
    wn = np.linalg.norm(w, axis=1)
    w[wn == 0] = (0.0, 0.0, 1.0)  # C = l I: every direction is an eigenvector
    v[:, degenerate] = w.T
    return 1.0 / np.where(wn > 0, wn, 1.0)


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
        return NormalEstimate.empty()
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


# ------------------------------------------------------------------ depth-image normals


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


def _window_sums(a: np.ndarray, n: int, step: int, out: np.ndarray, tmp: tuple,
                 op=np.add) -> int:
    """out[..., i] = op over k < n of a[..., i + k step]: sliding windows along the last axis.

    Binary doubling: log2(n) + popcount(n) - 1 passes (4 for n = 7), each a
    contiguous vectorised op, whatever n is. tmp: two scratch arrays shaped like a.
    Returns the number of valid outputs, a.shape[-1] - (n - 1) step.
    """
    length = a.shape[-1]
    cur, width = a, 1  # cur holds windows of ``width``: a, then tmp[0], tmp[1], ...
    acc, have = None, 0  # acc holds windows of ``have``: a or out
    bits, j = n, 0
    while True:
        if bits & 1:
            m = length - (have + width - 1) * step
            if acc is None and cur is a:
                acc, have = a, width
            elif acc is None:
                np.copyto(out[..., :m], cur[..., :m])
                acc, have = out, width
            else:
                op(acc[..., :m], cur[..., have * step:have * step + m], out=out[..., :m])
                acc, have = out, have + width
        bits >>= 1
        if not bits:
            break
        m = length - (2 * width - 1) * step
        nxt = tmp[j]
        j = 1 - j
        op(cur[..., :m], cur[..., width * step:width * step + m], out=nxt[..., :m])
        cur, width = nxt, 2 * width
    m = length - (n - 1) * step
    if acc is not out:
        np.copyto(out[..., :m], acc[..., :m])
    return m


def image_normals(img: PointImage, want: np.ndarray, window: int = 3,
                  depth_jump: float = 5.0) -> NormalEstimate:
    """Normals in F at the pixels ``want`` (H, W) bool of ``img``, in row-major pixel order.

    Each pixel's neighbours are the valid pixels of its (2 window + 1)^2 window.
    A window whose depth range exceeds ``depth_jump`` times ``window`` pixels' worth
    of lateral distance at the centre's depth straddles a depth discontinuity; it
    is redone leaving out each neighbour whose depth differs from the centre's by
    more than ``depth_jump`` times its own lateral distance. Normals face the camera.
    """
    if window < 1:
        raise ScenarioError(f"window={window}; expected a half-width >= 1 pixel")
    valid = np.asarray(img.valid, bool)
    H, W = valid.shape
    flat = np.flatnonzero(want)
    N = flat.size
    if N == 0:
        return NormalEstimate.empty()
    win, n = int(window), 2 * int(window) + 1
    rows, cols = np.divmod(flat, W)
    r0, r1, c0, c1 = int(rows[0]), int(rows[-1]) + 1, int(cols.min()), int(cols.max()) + 1
    h, Wp = r1 - r0, c1 - c0 + 2 * win
    Hp = h + 2 * win
    # The padded region: the wanted pixels' bounding box plus a window of margin.
    R0, R1, C0, C1 = max(r0 - win, 0), min(r1 + win, H), max(c0 - win, 0), min(c1 + win, W)
    inner = (slice(R0 - r0 + win, R1 - r0 + win), slice(C0 - c0 + win, C1 - c0 + win))
    v = valid[R0:R1, C0:C1]
    P = img.P_F
    step = max(1, N // 1024)
    origin = P[:, rows[::step], cols[::step]].mean(axis=1)  # sums near 0 keep their precision
    base = np.zeros((4, Hp, Wp))  # weight, x, y, z (0 where invalid or outside)
    base[0][inner] = v
    for i in range(3):
        np.subtract(P[i, R0:R1, C0:C1], origin[i], out=base[1 + i][inner])
        base[1 + i][inner] *= base[0][inner]
    zpad = np.full((Hp, Wp), np.nan)  # depth, NaN where invalid or outside
    np.copyto(zpad[inner], img.depth[R0:R1, C0:C1], where=v)
    base_f, z_f = base.reshape(4, -1), zpad.reshape(-1)
    pix = (rows - r0 + win) * Wp + (cols - c0 + win)  # padded flat index of each wanted pixel

    # Pass 1, row blocks: window sums by box filters -> covariance; depth range -> jumpy.
    cov = np.empty((6, N))
    count = np.empty(N)
    jumpy = np.empty(N, bool)
    zc = z_f[pix]
    k = img.intrinsics
    thr = zc * (depth_jump * win / k.fy)
    rows_per = max(1, _BLOCK_PIXELS // Wp)
    L_max = (min(rows_per, h) + 2 * win) * Wp
    ch, t0, t1, hs, vs = (np.empty((10, L_max)) for _ in range(5))
    z_bufs = [np.empty(L_max) for _ in range(4)]
    bounds = np.searchsorted(rows, np.arange(r0, r1, rows_per)).tolist() + [N]
    for b, s in enumerate(range(0, h, rows_per)):
        a0, a1 = bounds[b], bounds[b + 1]
        if a0 == a1:
            continue
        L = (min(rows_per, h - s) + 2 * win) * Wp
        src = base_f[:, s * Wp:s * Wp + L]
        c = ch[:, :L]
        c[:4] = src
        for j, (p, q) in enumerate(((1, 1), (1, 2), (1, 3), (2, 2), (2, 3), (3, 3))):
            np.multiply(src[p], src[q], out=c[4 + j])
        m = _window_sums(c, n, 1, hs[:, :L], (t0[:, :L], t1[:, :L]))
        hs[:, m:L] = 0.0  # row-wrapped tail, read only by unused outputs
        _window_sums(hs[:, :L], n, Wp, vs[:, :L], (t0[:, :L], t1[:, :L]))
        local = pix[a0:a1] - (s + win) * Wp - win
        g = vs[:, local]
        s0 = g[0]
        inv = np.divide(1.0, s0, out=np.zeros_like(s0), where=s0 > 0)
        mean = g[1:4] * inv
        for j, (p, q) in enumerate(((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))):
            np.multiply(g[4 + j], inv, out=cov[j, a0:a1])
            cov[j, a0:a1] -= mean[p] * mean[q]
        count[a0:a1] = s0
        # Depth range in each window (NaN, invalid, is ignored by fmax/fmin).
        zs = z_f[s * Wp:s * Wp + L]
        zh, zv, za, zb = (zb_[:L] for zb_ in z_bufs)
        zc_b, thr_b = zc[a0:a1], thr[a0:a1]
        hi = _window_sums(zs, n, 1, zh, (za, zb), np.fmax)
        zh[hi:] = np.nan
        _window_sums(zh, n, Wp, zv, (za, zb), np.fmax)
        jb = zv[local] - zc_b > thr_b
        hi = _window_sums(zs, n, 1, zh, (za, zb), np.fmin)
        zh[hi:] = np.nan
        _window_sums(zh, n, Wp, zv, (za, zb), np.fmin)
        jb |= zc_b - zv[local] > thr_b
        jumpy[a0:a1] = jb

    # Pass 2: windows across a depth jump, neighbour by neighbour.
    idx = np.flatnonzero(jumpy)
    if idx.size:
        ray_x = (cols[idx] - k.cx) / k.fx
        ray_y = (rows[idx] - k.cy) / k.fy
        allowed = zc[idx] * (depth_jump / k.fy)
        R_FC = np.asarray(img.X_FC, float)[:3, :3]
        for sl in _chunks(idx.size, _GATED_BLOCK):
            g_cov, g_count = _gated_covariance(z_f, pix[idx[sl]], zc[idx[sl]], allowed[sl],
                                               ray_x[sl], ray_y[sl], Wp, win, k, R_FC)
            cov[:, idx[sl]] = g_cov
            count[idx[sl]] = g_count

    # Pass 3: one eigen-solve per point; normals face the camera.
    ok = count >= MIN_NEIGHBOURS
    cov[:, ~ok] = 0.0
    toward = base_f[1:4][:, pix]
    np.subtract((np.asarray(img.X_FC, float)[:3, 3] - origin)[:, None], toward, out=toward)
    normals = np.empty((N, 3))
    eig = np.empty((N, 3))
    for sl in _chunks(N):
        l_min, l_mid, l_max, vec = sym3_smallest(*cov[:, sl], toward=toward[:, sl])
        normals[sl] = vec.T
        eig[sl, 0], eig[sl, 1], eig[sl, 2] = l_min, l_mid, l_max
    total = eig.sum(axis=1)
    curvature = np.divide(np.maximum(eig[:, 0], 0.0), total, out=np.zeros(N), where=total > 0)
    normals[~ok] = np.nan
    curvature[~ok] = np.nan
    return NormalEstimate(normals, curvature, ok, eig)


def _gated_covariance(z_f, pix, zc, allowed, ray_x, ray_y, Wp, win, k, R_FC):
    """(6, M) covariance in F and (M,) count of the windows at padded flat pixels ``pix``,
    leaving out neighbours with |depth - zc| > allowed * max(1, lateral distance in px).

    A neighbour at pixel offset (dr, dc) with depth z lies at, relative to the
    centre and in C, d = L e with e = (z dc / fx, z dr / fy, z - zc) and
    L = [[1, 0, ray_x], [0, 1, ray_y], [0, 0, 1]]; so the moments of e are
    matrix products of the (M, window) depth arrays with per-offset constants,
    and the covariance is L cov(e) L^T, rotated into F.
    """
    dr, dc = np.divmod(np.arange((2 * win + 1) ** 2), 2 * win + 1)
    dr, dc = dr - win, dc - win
    offsets = dr * Wp + dc
    lim = np.maximum(1.0, np.hypot(dr, dc))
    a, b = dc / k.fx, dr / k.fy
    zn = z_f[pix[:, None] + offsets]  # (M, n^2), NaN outside or invalid
    dz = zn - zc[:, None]
    keep = np.abs(dz) <= allowed[:, None] * lim  # NaN compares False
    kz = np.where(keep, zn, 0.0)
    kd = np.where(keep, dz, 0.0)
    cnt = keep.sum(axis=1).astype(float)
    s_e1, s_e2 = (kz @ np.stack([a, b], axis=1)).T
    s_e3 = kd.sum(axis=1)
    e11, e12, e22 = ((kz * kz) @ np.stack([a * a, a * b, b * b], axis=1)).T
    e13, e23 = ((kz * kd) @ np.stack([a, b], axis=1)).T
    e33 = (kd * kd).sum(axis=1)
    inv = np.divide(1.0, cnt, out=np.zeros_like(cnt), where=cnt > 0)
    m1, m2, m3 = s_e1 * inv, s_e2 * inv, s_e3 * inv
    e11 = e11 * inv - m1 * m1
    e12 = e12 * inv - m1 * m2
    e13 = e13 * inv - m1 * m3
    e22 = e22 * inv - m2 * m2
    e23 = e23 * inv - m2 * m3
    e33 = e33 * inv - m3 * m3
    # X = L cov(e); cov_C = X L^T
    x02, x12 = e13 + ray_x * e33, e23 + ray_y * e33
    c00 = e11 + ray_x * e13 + ray_x * x02
    c01 = e12 + ray_x * e23 + ray_y * x02
    c11 = e22 + ray_y * e23 + ray_y * x12
    return _rotate_sym(R_FC, (c00, c01, x02, c11, x12, e33)), cnt


def _rotate_sym(R: np.ndarray, c) -> np.ndarray:
    """(6, M) upper triangles of R C R^T for symmetric C given as six (M,) components."""
    full = ((c[0], c[1], c[2]), (c[1], c[3], c[4]), (c[2], c[4], c[5]))
    if np.array_equal(R, np.eye(3)):
        return np.stack(c)
    rc = [[sum(R[i, a] * full[a][j] for a in range(3)) for j in range(3)] for i in range(3)]
    out = np.empty((6, len(c[0])))
    for t, (i, j) in enumerate(((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))):
        out[t] = sum(rc[i][a] * R[j, a] for a in range(3))
    return out


def depth_image_normals(depth: np.ndarray, valid: np.ndarray, pixels: np.ndarray,
                        intrinsics, window: int = 3, depth_jump: float = 5.0) -> NormalEstimate:
    """Normals in camera frame C at flat pixel indices ``pixels`` (N,) of a depth image.

    depth: (H, W) m along C's +z; valid: (H, W) bool; intrinsics: the camera's
    ``Intrinsics``. See ``image_normals``; results are in the order of ``pixels``.
    """
    from binpick.perception.depth import point_image_C

    if window < 1:
        raise ScenarioError(f"window={window}; expected a half-width >= 1 pixel")
    pixels = np.asarray(pixels, dtype=np.int64).reshape(-1)
    if pixels.size == 0:
        return NormalEstimate.empty()
    want = np.zeros(valid.shape, bool)
    want.reshape(-1)[pixels] = True
    est = image_normals(point_image_C(depth, valid, intrinsics), want, window, depth_jump)
    order = np.searchsorted(np.flatnonzero(want), pixels)
    return NormalEstimate(est.normals[order], est.curvature[order], est.ok[order],
                          est.eigenvalues[order])
