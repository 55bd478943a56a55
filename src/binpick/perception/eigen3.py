"""A batched closed-form eigen-solver for symmetric 3x3 matrices: the smallest
eigenvalue's eigenvector (a fitted plane's normal) and all three eigenvalues."""

from __future__ import annotations

from math import factorial

import numpy as np

from binpick.perception.scratch import chunks

# Relative size below which an adjugate column counts as zero (a repeated smallest eigenvalue).
_DEGENERATE = 1e-12
# cos(x) = sum_k _COS[k] x^(2k); to x^16 the error is below 3e-16 for |x| <= pi/3.
_COS = tuple((-1) ** k / factorial(2 * k) for k in range(9))
_SQRT3_2 = np.sqrt(3.0) / 2.0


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
    for sl in chunks(len(c)):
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
    np.minimum(r, 1.0, out=r)  # ufuncs, not np.clip: less call overhead
    np.maximum(r, -1.0, out=r)
    x = np.arccos(r, out=r)
    x *= 1.0 / 3.0
    x *= x
    c_max = np.full_like(x, _COS[-1])
    for k in _COS[-2::-1]:  # Horner in x^2
        c_max *= x
        c_max += k
    np.minimum(c_max, 1.0, out=c_max)
    np.maximum(c_max, 0.5, out=c_max)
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
