"""Oriented boxes and exact, vectorised box-box overlap by separating axes.

An oriented box is a centre c_W (m), a rotation R_WBox whose columns are the
box axes in W, and half sizes (m). Two convex boxes are disjoint if and only
if one of 15 axes (3 face normals of each, 9 edge cross products) separates
them (the separating-axis theorem), so the test is exact, not sampled.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from binpick.errors import ScenarioError

# Added to |R| so that near-parallel edges (degenerate cross-product axes)
# never separate boxes by round-off alone; see Ericson, Real-Time Collision Detection 4.4.
_PARALLEL_EPS = 1e-12


@dataclass(frozen=True)
class OrientedBox:
    """A box obstacle in W: centre (3,) m, rotation (3, 3) (columns = axes in W), half (3,) m."""

    name: str
    center: np.ndarray
    rotation: np.ndarray
    half: np.ndarray

    @classmethod
    def from_pose(cls, name: str, X_WBox, size) -> OrientedBox:
        """A box of full ``size`` (3,) m centred at the origin of frame Box, posed by X_WBox.

        X_WBox: a pydrake RigidTransform or a (4, 4) homogeneous matrix, metres.
        """
        X = np.asarray(X_WBox.GetAsMatrix4() if hasattr(X_WBox, "GetAsMatrix4") else X_WBox,
                       dtype=float)
        size = np.asarray(size, dtype=float).reshape(-1)
        if X.shape != (4, 4) or not np.all(np.isfinite(X)):
            raise ScenarioError(f"obstacle {name!r}: pose must be a finite 4x4 transform")
        R = X[:3, :3]
        if not np.allclose(R.T @ R, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
            raise ScenarioError(f"obstacle {name!r}: pose rotation is not a rotation matrix")
        if size.shape != (3,) or not np.all(np.isfinite(size)) or np.any(size <= 0):
            raise ScenarioError(f"obstacle {name!r}: size={size.tolist()}; expected 3 sizes > 0 m")
        return cls(name, X[:3, 3].copy(), R.copy(), 0.5 * size)

    @property
    def bounding_radius(self) -> float:
        return float(np.linalg.norm(self.half))


def bin_boxes(bins: Sequence) -> list[OrientedBox]:
    """The floor and wall boxes of each BinGeometry in ``bins``, in W."""
    out = []
    for b in bins:
        X_WB = b.X_WB.GetAsMatrix4()
        for piece in b.pieces():
            X_WP = X_WB.copy()
            X_WP[:3, 3] = X_WB[:3, :3] @ np.array(piece.p_BP) + X_WB[:3, 3]
            out.append(OrientedBox.from_pose(f"{b.name}/{piece.name}", X_WP, piece.size))
    return out


@dataclass(frozen=True)
class BoxSet:
    """Many boxes stacked as arrays: centers (E, 3), rotations (E, 3, 3), half (E, 3)."""

    names: tuple[str, ...]
    centers: np.ndarray
    rotations: np.ndarray
    half: np.ndarray

    @classmethod
    def of(cls, boxes: Sequence[OrientedBox]) -> BoxSet:
        boxes = list(boxes)
        if not boxes:
            return cls((), np.zeros((0, 3)), np.zeros((0, 3, 3)), np.zeros((0, 3)))
        return cls(tuple(b.name for b in boxes), np.array([b.center for b in boxes]),
                   np.array([b.rotation for b in boxes]), np.array([b.half for b in boxes]))

    def __len__(self) -> int:
        return len(self.names)

    @property
    def radii(self) -> np.ndarray:
        return np.linalg.norm(self.half, axis=1)

    def rotation_groups(self) -> list[np.ndarray]:
        """Indices of boxes sharing one rotation (a bin's floor and walls), group by group."""
        groups: list[list[int]] = []
        for i, R in enumerate(self.rotations):
            for g in groups:
                if np.array_equal(self.rotations[g[0]], R):
                    g.append(i)
                    break
            else:
                groups.append([i])
        return [np.array(g) for g in groups]


def obb_overlap(cA, RA, hA, cB, RB, hB) -> np.ndarray:
    """(K,) bool: do paired boxes A[k] and B[k] overlap (touching counts as overlap)?

    cA, cB: (K, 3) centres in W; RA, RB: (K, 3, 3) rotations (columns = axes in W);
    hA, hB: (K, 3) half sizes. Exact separating-axis test over all 15 axes.
    """
    R = np.einsum("kji,kjl->kil", RA, RB)  # R_AB = R_WA^T R_WB
    t = np.einsum("kji,kj->ki", RA, cB - cA)  # centre offset in A's axes
    absR = np.abs(R) + _PARALLEL_EPS
    # A's face axes, then B's face axes.
    sep = np.any(np.abs(t) > hA + np.einsum("kij,kj->ki", absR, hB), axis=1)
    tB = np.abs(np.einsum("ki,kij->kj", t, R))
    sep |= np.any(tB > np.einsum("ki,kij->kj", hA, absR) + hB, axis=1)
    live = np.flatnonzero(~sep)
    if live.size:
        R, t, absR, a, b = R[live], t[live], absR[live], hA[live], hB[live]
        cross_sep = np.zeros(live.size, dtype=bool)
        for i in range(3):  # 9 edge-edge axes A_i x B_j (a fixed 3x3 loop, not over data)
            i1, i2 = (i + 1) % 3, (i + 2) % 3
            for j in range(3):
                j1, j2 = (j + 1) % 3, (j + 2) % 3
                ra = a[:, i1] * absR[:, i2, j] + a[:, i2] * absR[:, i1, j]
                rb = b[:, j1] * absR[:, i, j2] + b[:, j2] * absR[:, i, j1]
                d = np.abs(t[:, i2] * R[:, i1, j] - t[:, i1] * R[:, i2, j])
                cross_sep |= d > ra + rb
        sep[live] = cross_sep
    return ~sep


def rigid_set_overlap(c: np.ndarray, R: np.ndarray, half: np.ndarray, env: BoxSet) -> np.ndarray:
    """(M, B) bool: does box b of rigid set m overlap any box of ``env``?

    c: (M, B, 3) box centres in W; R: (M, 3, 3) one rotation shared by the B boxes of set m
    (a gripper's body and fingers); half: (B, 3) half sizes. The same exact 15-axis test
    as ``obb_overlap``; the rotation products are computed once per (set, group of env
    boxes sharing a rotation), and the env boxes' own face axes, which separate most
    pairs, run first so the other 12 axes only see the pairs they leave.
    """
    M, B = c.shape[:2]
    hit = np.zeros((M, B), dtype=bool)
    if M == 0 or len(env) == 0:
        return hit
    b = np.asarray(half, float)
    r_set = np.linalg.norm(b, axis=1).max()
    for idx in env.rotation_groups():
        Rg, a, ce = env.rotations[idx[0]], env.half[idx], env.centers[idx]  # A = env boxes
        # Cull sets whose bounding spheres miss the group's bounding sphere.
        g_c = ce.mean(axis=0)
        g_r = np.max(np.linalg.norm(ce - g_c, axis=1) + np.linalg.norm(a, axis=1))
        near = np.linalg.norm(c - g_c, axis=2).min(axis=1) <= g_r + r_set
        m = np.flatnonzero(near)
        if m.size == 0:
            continue
        # einsum, not matmul: stacked 3x3 products and thin BLAS calls are slow here.
        Rr = np.einsum("ji,ljk->lik", Rg, R[m])  # R_AB = R_WA^T R_WB, (L, 3, 3)
        absR = np.abs(Rr) + _PARALLEL_EPS
        t = np.einsum("lbej,ji->lbei", c[m, :, None, :] - ce[None, None], Rg)  # (L, B, E, 3)
        rb = np.einsum("lij,bj->lbi", absR, b)  # B's extent along A's axes, (L, B, 3)
        live = ~np.any(np.abs(t) > a[None, None] + rb[:, :, None], axis=3)  # A's face axes
        lm, lb, le = np.nonzero(live)
        if lm.size == 0:
            continue
        over = _remaining_axes(t[lm, lb, le], Rr[lm], absR[lm], a[le], b[lb])
        hit[m[lm[over]], lb[over]] = True
    return hit


def _remaining_axes(t, R, absR, a, b) -> np.ndarray:
    """(K,) bool: no separation along B's face axes or the 9 edge-edge axes (A's faces done)."""
    sep = np.any(np.abs(np.einsum("ki,kij->kj", t, R))
                 > np.einsum("ki,kij->kj", a, absR) + b, axis=1)
    for i in range(3):  # the 9 edge-edge axes A_i x B_j (a fixed 3x3 loop, not over data)
        i1, i2 = (i + 1) % 3, (i + 2) % 3
        for j in range(3):
            j1, j2 = (j + 1) % 3, (j + 2) % 3
            ra = a[:, i1] * absR[:, i2, j] + a[:, i2] * absR[:, i1, j]
            rb = b[:, j1] * absR[:, i, j2] + b[:, j2] * absR[:, i, j1]
            sep |= np.abs(t[:, i2] * R[:, i1, j] - t[:, i1] * R[:, i2, j]) > ra + rb
    return ~sep
