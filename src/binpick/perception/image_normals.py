"""Normals from a window of neighbouring pixels of an organised point image.

The same plane fit as the kNN normals, with no neighbour search. The ten
window sums (count, first and second moments) come from separable box
filters computed by shifted adds in row blocks that stay in cache; the few
windows that straddle a depth discontinuity are redone with neighbours across
the jump left out. With a ``ball``, only the window's pixels within that 3D
distance of the centre count (a radius search's neighbours, without the
search), and windows that may reach outside it are redone pixel by pixel too.
"""

from __future__ import annotations

import numpy as np

from binpick.errors import ScenarioError
from binpick.perception.depth import PointImage, point_image_C
from binpick.perception.eigen3 import sym3_smallest
from binpick.perception.normals import MIN_NEIGHBOURS, NormalEstimate
from binpick.perception.scratch import chunks, scratch

# Padded pixels per row block of the image box filters (10 float64 channels: ~1.3 MB,
# which stays in a 2 MB L2 cache across the filter passes).
_BLOCK_PIXELS = 16384
# Jumpy windows redone per block: (points x window pixels) gathers stay ~100k elements.
_GATED_BLOCK = 2048
# Ball neighbourhoods whose middle eigenvalue is below this fraction of the largest are
# (nearly) collinear: they define no plane, and their normals were off by up to 90 degrees.
_LINE_RATIO = 0.02
# Depth stand-in for invalid pixels in the float32 depth planes (finite: 0 * it is 0).
_FAR = np.float32(1e30)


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
                  depth_jump: float = 5.0, neighbours: np.ndarray | None = None,
                  ball: float | None = None) -> NormalEstimate:
    """Normals in F at the pixels ``want`` (H, W) bool of ``img``, in row-major pixel order.

    Each pixel's neighbours are the valid pixels of its (2 window + 1)^2 window that
    are also in ``neighbours`` (H, W) bool, if given (the pipeline passes its crop,
    so that normals come from the cropped cloud alone, as kNN normals do).
    A window whose depth range exceeds ``depth_jump`` times ``window`` pixels' worth
    of lateral distance at the centre's depth straddles a depth discontinuity; it
    is redone leaving out each neighbour whose depth differs from the centre's by
    more than ``depth_jump`` times its own lateral distance. Normals face the camera.

    ball: optional radius in pixels' worth of distance at the centre's depth; then
    only neighbours inside that ball around the centre count (lateral distance at
    the centre's depth, plus depth difference). Windows that may reach outside it
    are redone neighbour by neighbour, so this is slower; it takes the neighbours a
    3D radius search would, and removes the bias of pixel windows on curved surfaces
    seen at an angle (their pixels spread unevenly along the surface).
    """
    if window < 1:
        raise ScenarioError(f"window={window}; expected a half-width >= 1 pixel")
    if ball is not None and not (np.isfinite(ball) and ball > 0):
        raise ScenarioError(f"ball={ball}; expected a radius > 0 pixels")
    valid = np.asarray(img.valid, bool)
    if neighbours is not None:
        valid = valid & neighbours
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
    # Depth and minus depth, float32 like the sensor's, -_FAR where invalid or outside:
    # both window maxima ignore those, and the gate always leaves them out.
    zpad = scratch("zpad", (2, Hp, Wp), np.float32)
    zpad.fill(-_FAR)
    np.copyto(zpad[0][inner], img.depth[R0:R1, C0:C1], where=v, casting="unsafe")
    np.negative(zpad[0][inner], out=zpad[1][inner], where=v)
    z_f = zpad[0].reshape(-1)
    pix = (rows - r0 + win) * Wp + (cols - c0 + win)  # padded flat index of each wanted pixel

    # Pass 1, blocks of rows, each cut to its wanted pixels' columns plus the window:
    # window sums by box filters -> covariance; depth range -> jumpy.
    cov = scratch("cov", (6, N))
    count = scratch("count", (N,))
    jumpy = scratch("jumpy", (N,), bool)
    toward = scratch("toward", (3, N))  # centre points (relative to origin), for now
    zc = z_f.take(pix)
    k = img.intrinsics
    thr = zc * np.float32(depth_jump * win / k.fy)
    if ball is not None:
        # A window lies inside the ball if even its corners (win sqrt(2) px away) do;
        # if they never can, every window is redone (ranges are >= 0 > -1).
        room = ball * ball - 2.0 * win * win
        if room > 0:
            np.minimum(thr, zc * np.float32(np.sqrt(room) / k.fy), out=thr)
        else:
            thr.fill(-1.0)
    span = N / h + 2 * win  # mean padded row length actually needed
    rows_per = max(1, int(_BLOCK_PIXELS / span) - 2 * win)
    starts = np.arange(0, h, rows_per)
    bounds = np.append(np.searchsorted(rows - r0, starts), N)
    nonempty = bounds[:-1] < bounds[1:]
    cb0 = np.zeros(len(starts), np.int64)
    cb1 = np.zeros(len(starts), np.int64)
    cb0[nonempty] = np.minimum.reduceat(cols, bounds[:-1][nonempty]) - c0
    cb1[nonempty] = np.maximum.reduceat(cols, bounds[:-1][nonempty]) - c0 + 1
    L_max = int(((np.minimum(rows_per, h - starts) + 2 * win) * (cb1 - cb0 + 2 * win)).max())
    ch, t0, t1, hs, vs = (scratch(f"block{i}", (10, L_max)) for i in range(5))
    zch, zh, zv, za = (scratch(f"zblock{i}", (2, L_max), np.float32) for i in range(4))
    for b in np.flatnonzero(nonempty).tolist():
        a0, a1, s = int(bounds[b]), int(bounds[b + 1]), int(starts[b])
        rb, x0, x1 = min(rows_per, h - s) + 2 * win, int(cb0[b]), int(cb1[b]) + 2 * win
        wb = x1 - x0
        L = rb * wb
        c = ch[:, :L]
        # Channels 0-3: weight and x, y, z relative to origin (0 where invalid or outside).
        blk = c[:4].reshape(4, rb, wb)
        i0, j0 = r0 - win + s, c0 - win + x0  # image pixel of the block's corner
        i1, j1 = i0 + rb, j0 + wb
        ci0, cj0, ci1, cj1 = max(i0, 0), max(j0, 0), min(i1, H), min(j1, W)
        if (ci0, cj0, ci1, cj1) != (i0, j0, i1, j1):
            blk.fill(0.0)
        blk = blk[:, ci0 - i0:ci1 - i0, cj0 - j0:cj1 - j0]
        blk[0] = valid[ci0:ci1, cj0:cj1]
        for i in range(3):
            np.subtract(P[i, ci0:ci1, cj0:cj1], origin[i], out=blk[1 + i])
            blk[1 + i] *= blk[0]
        for j, (p, q) in enumerate(((1, 1), (1, 2), (1, 3), (2, 2), (2, 3), (3, 3))):
            np.multiply(c[p], c[q], out=c[4 + j])
        m = _window_sums(c, n, 1, hs[:, :L], (t0[:, :L], t1[:, :L]))
        hs[:, m:L] = 0.0  # row-wrapped tail, read only by unused outputs
        _window_sums(hs[:, :L], n, wb, vs[:, :L], (t0[:, :L], t1[:, :L]))
        local = (rows[a0:a1] - (r0 + s)) * wb + (cols[a0:a1] - (c0 + x0))
        # Contiguous outputs and mode="clip" (the indices are in range): np.take buffers
        # ``out`` otherwise.
        g = scratch("gathered", (10, a1 - a0))
        np.take(vs[:, :L], local, axis=1, out=g, mode="clip")
        centres = scratch("centres", (3, a1 - a0))
        np.take(c[1:4], local + (win * wb + win), axis=1, out=centres, mode="clip")
        toward[:, a0:a1] = centres
        s0 = g[0]
        count[a0:a1] = s0
        np.divide(1.0, s0, out=s0, where=s0 > 0)  # s0 >= 1: the centre is valid
        g[1:] *= s0
        for j, (p, q) in enumerate(((1, 1), (1, 2), (1, 3), (2, 2), (2, 3), (3, 3))):
            np.multiply(g[p], g[q], out=cov[j, a0:a1])
            np.subtract(g[4 + j], cov[j, a0:a1], out=cov[j, a0:a1])
        # Depth range in each window: max z - zc and zc - min z = max(-z) + zc, both at once.
        zc_b, thr_b = zc[a0:a1], thr[a0:a1]
        zb_ = zch[:, :L]
        zb_.reshape(2, rb, wb)[:] = zpad[:, s:s + rb, x0:x1]
        m = _window_sums(zb_, n, 1, zh[:, :L], (zv[:, :L], za[:, :L]), np.maximum)
        zh[:, m:L] = -_FAR
        _window_sums(zh[:, :L], n, wb, zv[:, :L], (zb_, za[:, :L]), np.maximum)
        ext = np.take(zv[:, :L], local, axis=1)
        ext[0] -= zc_b
        ext[1] += zc_b
        np.maximum(ext[0], ext[1], out=ext[0])
        np.greater(ext[0], thr_b, out=jumpy[a0:a1])

    # Pass 2: windows across a depth jump, neighbour by neighbour.
    idx = np.flatnonzero(jumpy)
    if idx.size:
        ray_x = (cols[idx] - k.cx) / k.fx
        ray_y = (rows[idx] - k.cy) / k.fy
        allowed = zc[idx] * np.float32(depth_jump / k.fy)
        cov_C = np.empty((6, idx.size))
        for sl in chunks(idx.size, _GATED_BLOCK):
            cov_C[:, sl], count[idx[sl]] = _gated_covariance(
                z_f, pix[idx[sl]], zc[idx[sl]], allowed[sl], ray_x[sl], ray_y[sl], Wp, win, k,
                ball)
        cov[:, idx] = _rotate_sym(np.asarray(img.X_FC, float)[:3, :3], cov_C)

    # Pass 3: one eigen-solve per point; normals face the camera.
    ok = count >= MIN_NEIGHBOURS
    if not ok.all():
        cov[:, ~ok] = 0.0
    np.subtract((np.asarray(img.X_FC, float)[:3, 3] - origin)[:, None], toward, out=toward)
    normals = np.empty((3, N))
    eig = np.empty((3, N))
    curvature = np.empty(N)
    for sl in chunks(N):
        l_min, l_mid, l_max, normals[:, sl] = sym3_smallest(*cov[:, sl], toward=toward[:, sl])
        eig[0, sl], eig[1, sl], eig[2, sl] = l_min, l_mid, l_max
        total = l_min + l_mid
        total += l_max
        np.maximum(l_min, 0.0, out=l_min)
        np.divide(l_min, total, out=curvature[sl], where=total > 0)
        curvature[sl][total <= 0] = 0.0
    if ball is not None:
        # At grazing views a ball can keep only a row of pixels: a line spans no plane.
        ok = ok & (eig[1] >= _LINE_RATIO * eig[2])
    if not ok.all():
        normals[:, ~ok] = np.nan
        curvature[~ok] = np.nan
    return NormalEstimate(normals.T, curvature, ok, eig.T)


def _gated_covariance(z_f, pix, zc, allowed, ray_x, ray_y, Wp, win, k, ball=None):
    """(6, M) covariance in C and (M,) count of the windows at padded flat pixels ``pix``,
    leaving out neighbours with |depth - zc| > allowed * max(1, lateral distance in px)
    and, given ``ball`` (px), those with (lateral px)^2 + (depth difference in px at
    zc)^2 > ball^2.

    A neighbour at pixel offset (dr, dc) with depth z = zc + dz lies at, relative
    to the centre and in C, d = L e with e = (z dc / fx, z dr / fy, dz) and
    L = [[1, 0, ray_x], [0, 1, ray_y], [0, 0, 1]]. The moments of e are sums of
    1, dz and dz^2 over the kept neighbours, weighted by 1, dc, dr, dc^2, dc dr,
    dr^2: the large zc-terms are sums of small integers (exact in float32), and dz
    (exact in float32: both depths are float32 and close) carries only the small
    terms, so float32 sums lose little; they are combined in float64. The
    covariance is L cov(e) L^T.
    """
    dr, dc = np.divmod(np.arange((2 * win + 1) ** 2), 2 * win + 1)
    dr, dc = dr - win, dc - win
    f32 = np.float32
    lim = np.maximum(1.0, np.hypot(dr, dc)).astype(f32)
    weights = np.stack([np.ones(dr.size), dc, dr, dc * dc, dc * dr, dr * dr]).astype(f32)
    itype = np.int32 if z_f.size < 2 ** 31 else np.int64  # half the index traffic
    # Offset-major (n^2, M): every row is one neighbour offset for all M windows, so
    # the weighted sums below run along M (einsum is ~3x slower along a 49-long axis).
    dz = z_f.take((dr * Wp + dc).astype(itype)[:, None] + pix.astype(itype)[None, :])
    dz -= zc[None, :]  # -_FAR (invalid) stays far
    keep = np.abs(dz) <= lim[:, None] * allowed[None, :]
    if ball is not None:
        # dz^2 <= (ball^2 - lateral^2) (zc / fy)^2; -_FAR squared is inf, never kept.
        room = (ball * ball - (dr * dr + dc * dc)).astype(f32)
        px2 = zc / f32(k.fy)
        px2 *= px2
        with np.errstate(over="ignore"):
            keep &= dz * dz <= room[:, None] * px2[None, :]
    kept = keep.astype(f32)
    dz *= kept
    s1 = _weighted_sums(weights, kept)  # sum of w: exact
    sd = _weighted_sums(weights, dz)  # sum of dz w
    sdd = _weighted_sums(weights, np.multiply(dz, dz, out=dz))
    cnt = s1[0]
    inv = np.divide(1.0, cnt, out=np.zeros_like(cnt), where=cnt > 0)
    z = zc.astype(float)
    fx, fy = k.fx, k.fy
    m1 = (z * s1[1] + sd[1]) * inv / fx
    m2 = (z * s1[2] + sd[2]) * inv / fy
    m3 = sd[0] * inv
    z2 = z * z
    e11 = (z2 * s1[3] + 2.0 * z * sd[3] + sdd[3]) * inv / (fx * fx) - m1 * m1
    e12 = (z2 * s1[4] + 2.0 * z * sd[4] + sdd[4]) * inv / (fx * fy) - m1 * m2
    e22 = (z2 * s1[5] + 2.0 * z * sd[5] + sdd[5]) * inv / (fy * fy) - m2 * m2
    e13 = (z * sd[1] + sdd[1]) * inv / fx - m1 * m3
    e23 = (z * sd[2] + sdd[2]) * inv / fy - m2 * m3
    e33 = sdd[0] * inv - m3 * m3
    # X = L cov(e); cov_C = X L^T
    x02, x12 = e13 + ray_x * e33, e23 + ray_y * e33
    c00 = e11 + ray_x * e13 + ray_x * x02
    c01 = e12 + ray_x * e23 + ray_y * x02
    c11 = e22 + ray_y * e23 + ray_y * x12
    return np.stack((c00, c01, x02, c11, x12, e33)), cnt


# Columns per matrix product in _weighted_sums: 6 x 49 x 512 multiply-adds stay below
# OpenBLAS's threading threshold (4 x 65536), so no BLAS threads start (they can stall
# for ~100 ms when the other core is busy; see depth.transform_points).
_GEMM_COLUMNS = 512


def _weighted_sums(weights: np.ndarray, x: np.ndarray) -> np.ndarray:
    """(K, M) float64 weights @ x for float32 weights (K, J) and x (J, M), by single-threaded
    BLAS products (3x faster than einsum)."""
    out = np.empty((weights.shape[0], x.shape[1]), np.float32)
    for j in range(0, x.shape[1], _GEMM_COLUMNS):
        np.matmul(weights, x[:, j:j + _GEMM_COLUMNS], out=out[:, j:j + _GEMM_COLUMNS])
    return out.astype(float)


_SYM = np.array([[0, 1, 2], [1, 3, 4], [2, 4, 5]])
_UPPER = (np.array([0, 0, 0, 1, 1, 2]), np.array([0, 1, 2, 1, 2, 2]))


def _rotate_sym(R: np.ndarray, c: np.ndarray) -> np.ndarray:
    """(6, M) upper triangles (xx, xy, xz, yy, yz, zz) of R C R^T, for C given likewise."""
    full = c[_SYM]  # (3, 3, M)
    rc = np.einsum("ia,abm->ibm", R, full)
    return np.einsum("ibm,jb->ijm", rc, R)[_UPPER]


def depth_image_normals(depth: np.ndarray, valid: np.ndarray, pixels: np.ndarray,
                        intrinsics, window: int = 3, depth_jump: float = 5.0,
                        ball: float | None = None) -> NormalEstimate:
    """Normals in camera frame C at flat pixel indices ``pixels`` (N,) of a depth image.

    depth: (H, W) m along C's +z; valid: (H, W) bool; intrinsics: the camera's
    ``Intrinsics``. See ``image_normals``; results are in the order of ``pixels``.
    """
    if window < 1:
        raise ScenarioError(f"window={window}; expected a half-width >= 1 pixel")
    pixels = np.asarray(pixels, dtype=np.int64).reshape(-1)
    if pixels.size == 0:
        return NormalEstimate.empty()
    want = np.zeros(valid.shape, bool)
    want.reshape(-1)[pixels] = True
    est = image_normals(point_image_C(depth, valid, intrinsics), want, window, depth_jump,
                        ball=ball)
    order = np.searchsorted(np.flatnonzero(want), pixels)
    return NormalEstimate(est.normals[order], est.curvature[order], est.ok[order],
                          est.eigenvalues[order])
