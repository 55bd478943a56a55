"""The antipodal grasp cost of candidate poses X_WG on a cloud, vectorised.

For each candidate (see ``evaluate``):

1. Transform the cloud into G. Keep the points inside the region between the
   finger pads (``WsgGeometry.region_G``).
2. Centre: shift the hand along its x axis so that those points' x extent is
   centred between the fingers. As in the course's reference cost, the points
   between the fingers are the ones found before the shift; collisions are
   tested at the shifted pose.
3. Cost = antipodal + vertical, where antipodal = -sum over those points of
   (n_Gx)^2 and vertical = alpha * R_WG[2, 1] (negative when G's y points down).
4. The cost is infinite (with a reason code) when fewer than ``min_points``
   points are between the fingers, the object is wider than the gap between the
   finger tips, a cloud point lies inside the body or a finger box, a gripper box
   overlaps an environment box (bin floor and walls, camera bodies, ...), or the
   pre-grasp pose (backed off along -y of G) has any of those collisions.

Speed comes from never pairing every candidate with every point. The cloud
is grouped into voxel cells (centroid + radius). Per chunk of spatially
sorted candidates, only cells near the chunk are considered, their centres are
expressed in each G (float32), and a cell is kept for a candidate only if it
may reach the thin region between the pads (phase 1) or a gripper box (phase
3). The points of the kept cells are paired with the candidate and every exact
test runs on those pairs in float64, so the verdicts equal a brute-force
evaluation. The checks run in order and each only for the candidates still
feasible; the environment test (phase 2) is a grouped, exact separating-axis
test on the whole batch. (A KD-tree pre-filter was not needed: the cells play
its role with fixed-size arrays.)
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from binpick.errors import ScenarioError
from binpick.grasping.boxes import BoxSet, OrientedBox, bin_boxes, rigid_set_overlap
from binpick.models.gripper import WSG_50, WsgGeometry
from binpick.spec.grasp import GraspConfig

log = logging.getLogger(__name__)

# Reason codes for an infinite cost, in the order they are checked (the first failing
# check is reported).
(OK, NO_POINTS, TOO_WIDE, ENV_COLLISION, PREGRASP_ENV_COLLISION, CLOUD_COLLISION,
 PREGRASP_CLOUD_COLLISION, CONTACTS_NOT_ANTIPODAL) = range(8)
REASONS = ("ok", "no_points", "too_wide", "env_collision", "pregrasp_env_collision",
           "cloud_collision", "pregrasp_cloud_collision", "contacts_not_antipodal")


@dataclass(frozen=True)
class CloudTolerances:
    """Numerical tolerances of the cost (dimensionless unless stated).

    unit_normal: largest allowed | |n| - 1 | of an input normal.
    rotation: largest allowed |R^T R - I| entry of a candidate's rotation.
    prefilter_pad: m, slack of the float32 cell pre-filter (exact tests follow in float64).
    cell_size: m, edge of the voxel cells the pre-filter tests before touching points.
    """

    unit_normal: float = 1e-3
    rotation: float = 1e-6
    prefilter_pad: float = 1e-4
    cell_size: float = 0.01


TOL = CloudTolerances()


@dataclass(frozen=True)
class GraspScene:
    """What candidates are scored against: a validated cloud and environment boxes, in W.

    xyz: (N, 3) float, m. normals: (N, 3) unit. env: the obstacle boxes (bins, cameras, ...).
    status: "ok", or why there is nothing to grasp ("empty_cloud" or the cloud's own status).
    """

    xyz: np.ndarray
    normals: np.ndarray
    env: BoxSet
    status: str = "ok"

    @classmethod
    def build(cls, cloud: Any, bins=(), obstacles=()) -> GraspScene:
        """Validate ``cloud`` (a ProcessedCloud or anything with xyz and normals) and the boxes.

        bins: BinGeometry objects whose floor and walls are obstacles.
        obstacles: extra OrientedBox obstacles in W (e.g. camera bodies).
        Raises ScenarioError for missing, NaN or non-unit normals and NaN points.
        """
        xyz, normals, status = validate_cloud(cloud)
        for i, ob in enumerate(obstacles):
            if not isinstance(ob, OrientedBox):
                raise ScenarioError(f"obstacles[{i}] is a {type(ob).__name__}; expected an "
                                    "OrientedBox (OrientedBox.from_pose(name, X_W, size))")
        env = BoxSet.of(bin_boxes(bins) + list(obstacles))
        return cls(xyz, normals, env, status)

    @property
    def cells(self) -> CellIndex:
        cached = self.__dict__.get("_cells")
        if cached is None:
            cached = CellIndex.build(self.xyz, self.normals, TOL.cell_size)
            object.__setattr__(self, "_cells", cached)
        return cached


@dataclass(frozen=True)
class CellIndex:
    """The cloud's points grouped by voxel cell, for the candidate pre-filter.

    order: (N,) point indices sorted by cell; start, count: (C,) each cell's slice of
    ``order``; centers_T: (3, C) float32 centroids; radius: m, the largest distance of
    a point from its cell's centroid; radii: (C,) float32, that distance per cell;
    xyz, normals: (N, 3) the points in ``order``.
    """

    order: np.ndarray
    start: np.ndarray
    count: np.ndarray
    centers_T: np.ndarray
    radius: float
    radii: np.ndarray
    xyz: np.ndarray
    normals: np.ndarray

    @classmethod
    def build(cls, xyz: np.ndarray, normals: np.ndarray, size: float) -> CellIndex:
        if len(xyz) == 0:
            z = np.zeros(0, dtype=np.int64)
            return cls(z, z, z, np.zeros((3, 0), np.float32), 0.0, np.zeros(0, np.float32),
                       xyz, normals)
        ijk = np.floor((xyz - xyz.min(axis=0)) / size).astype(np.int64)
        dims = ijk.max(axis=0) + 1
        if float(np.prod(dims.astype(float))) >= 2.0**62:
            raise ScenarioError(f"the cloud spans {dims.tolist()} cells of {size} m; expected a "
                                "cloud of one workspace (metres, not kilometres)")
        key = (ijk[:, 0] * dims[1] + ijk[:, 1]) * dims[2] + ijk[:, 2]
        order = np.argsort(key, kind="stable")
        _, start, count = np.unique(key[order], return_index=True, return_counts=True)
        centers = np.add.reduceat(xyz[order], start, axis=0) / count[:, None]
        cell_of = np.repeat(np.arange(len(start)), count)
        dist = np.linalg.norm(xyz[order] - centers[cell_of], axis=1)
        radii = np.maximum.reduceat(dist, start)
        return cls(order, start, count, np.ascontiguousarray(centers.T, dtype=np.float32),
                   float(radii.max()), radii.astype(np.float32), xyz[order], normals[order])


def validate_cloud(cloud: Any) -> tuple[np.ndarray, np.ndarray, str]:
    """(xyz, normals, status) of ``cloud``; ScenarioError on malformed input.

    An empty cloud (or one whose status is not "ok") is not an error: its status says why.
    """
    if cloud is None:
        raise ScenarioError("cloud is None; expected a ProcessedCloud")
    normals = getattr(cloud, "normals", None)
    if normals is None:
        raise ScenarioError("cloud has no normals; expected (N, 3) unit normals in W")
    xyz = np.asarray(getattr(cloud, "xyz", None), dtype=float)
    normals = np.asarray(normals, dtype=float)
    if xyz.ndim != 2 or xyz.shape[1] != 3 or normals.shape != xyz.shape:
        raise ScenarioError(f"cloud xyz shape {xyz.shape} and normals shape {normals.shape}; "
                            "expected equal (N, 3)")
    status = str(getattr(cloud, "status", "ok"))
    if len(xyz) == 0:
        return xyz, normals, status if status != "ok" else "empty_cloud"
    bad = np.flatnonzero(~np.all(np.isfinite(xyz), axis=1))
    if bad.size:
        raise ScenarioError(f"cloud has {bad.size} non-finite points (first at index {bad[0]}); "
                            "expected finite xyz in metres")
    norm = np.linalg.norm(normals, axis=1)
    bad = np.flatnonzero(~np.isfinite(norm) | (np.abs(norm - 1.0) > TOL.unit_normal))
    if bad.size:
        raise ScenarioError(
            f"cloud has {bad.size} missing, NaN or non-unit normals (first at index {bad[0]}, "
            f"norm {norm[bad[0]]:.3g}); expected unit normals within {TOL.unit_normal}")
    return xyz, normals, status


def check_poses(X_WG: Any) -> np.ndarray:
    """X_WG as a (M, 4, 4) float array; ScenarioError unless each is a finite rigid transform."""
    X = np.asarray(X_WG, dtype=float)
    if X.ndim == 2:
        X = X[None]
    if X.ndim != 3 or X.shape[1:] != (4, 4):
        raise ScenarioError(f"candidate poses have shape {X.shape}; expected (M, 4, 4)")
    if not np.all(np.isfinite(X)):
        raise ScenarioError("candidate poses contain NaN or inf")
    R = X[:, :3, :3]
    err = np.abs(np.einsum("mji,mjk->mik", R, R) - np.eye(3)).max(axis=(1, 2)) if len(X) else []
    bad = np.flatnonzero(np.asarray(err) > TOL.rotation)
    if bad.size:
        raise ScenarioError(f"candidate {bad[0]} has a non-orthonormal rotation "
                            f"(error {err[bad[0]]:.2g}); expected rotation matrices")
    return X


@dataclass(frozen=True)
class CandidateCosts:
    """Per-candidate cost and its terms; arrays of length M (X_WG is (M, 4, 4)).

    X_WG: the centred poses (input poses shifted along their x axis), m, in W.
    total: antipodal + vertical, or inf when infeasible (see ``reason``).
    antipodal: -sum (n_Gx)^2 over the points between the fingers (after centering).
    vertical: alpha * R_WG[2, 1].
    n_between: points between the fingers. width: m, their x extent (0 if none).
    shift: m, the centering shift along G's x. reason: code into REASONS (0 = ok).
    """

    X_WG: np.ndarray
    total: np.ndarray
    antipodal: np.ndarray
    vertical: np.ndarray
    n_between: np.ndarray
    width: np.ndarray
    shift: np.ndarray
    reason: np.ndarray

    def __len__(self) -> int:
        return len(self.total)

    @property
    def finite(self) -> np.ndarray:
        return np.isfinite(self.total)

    def take(self, index) -> CandidateCosts:
        return CandidateCosts(**{f.name: getattr(self, f.name)[index] for f in fields(self)})

    @classmethod
    def concat(cls, parts: list[CandidateCosts]) -> CandidateCosts:
        if not parts:
            return cls.empty()
        return cls(**{f.name: np.concatenate([getattr(p, f.name) for p in parts])
                      for f in fields(cls)})

    @classmethod
    def empty(cls) -> CandidateCosts:
        z = np.zeros(0)
        return cls(np.zeros((0, 4, 4)), z, z, z, np.zeros(0, int), z, z, np.zeros(0, np.int8))

    def reason_names(self) -> list[str]:
        return [REASONS[r] for r in self.reason]


def _segment_minmax(values: np.ndarray, seg: np.ndarray, M: int):
    """Per-segment min and max of ``values`` grouped by sorted segment ids ``seg`` (M rows)."""
    lo = np.full(M, np.inf)
    hi = np.full(M, -np.inf)
    if seg.size:
        starts = np.flatnonzero(np.r_[True, seg[1:] != seg[:-1]])
        ids = seg[starts]
        lo[ids] = np.minimum.reduceat(values, starts)
        hi[ids] = np.maximum.reduceat(values, starts)
    return lo, hi


def _pairs(cells: CellIndex, mask: np.ndarray, rows: np.ndarray, cols: np.ndarray):
    """(candidate, sorted-point) index pairs for the cells selected in ``mask`` (R, S).

    rows: (R,) the candidate index of each mask row; cols: (S,) the cell of each column.
    Pairs come sorted by candidate; point indices index the cell-sorted ``cells.xyz``, so
    gathers read contiguous runs.
    """
    r, col = np.nonzero(mask)
    cell = cols[col]
    n_per = cells.count[cell]
    ci = np.repeat(rows[r], n_per)
    pi = np.repeat(cells.start[cell] - np.cumsum(n_per) + n_per, n_per) + np.arange(len(ci))
    return ci, pi


def _cells_near(cells: CellIndex, p_W: np.ndarray, reach: float) -> np.ndarray:
    """Indices of cells whose centre lies in the box around points p_W (K, 3) grown by reach."""
    lo = (p_W.min(axis=0) - reach).astype(np.float32)[:, None]
    hi = (p_W.max(axis=0) + reach).astype(np.float32)[:, None]
    return np.flatnonzero(np.all((cells.centers_T >= lo) & (cells.centers_T <= hi), axis=0))


def _cell_coords(R: np.ndarray, Rt_t: np.ndarray, centers_T: np.ndarray) -> np.ndarray:
    """(M, 3, S) float32: x, y, z in G of each cell centre (3, S), for candidates R, R^T t.

    Broadcasts, not a BLAS product: a 3-wide product gains nothing from BLAS threads.
    """
    Rt = R.transpose(0, 2, 1).astype(np.float32)
    cx, cy, cz = centers_T
    g = Rt[:, :, 0:1] * cx
    g += Rt[:, :, 1:2] * cy
    g += Rt[:, :, 2:3] * cz
    g -= Rt_t.astype(np.float32)[:, :, None]
    return g


def _coords(A: np.ndarray, ci: np.ndarray, p: np.ndarray):
    """x, y, z in G of points p (K, 3) for pairs with candidates ci; A (M, 12) = [R^T, R^T t]."""
    Ak = np.repeat(A, np.bincount(ci, minlength=len(A)), axis=0)  # ci is sorted
    x = p[:, 0] * Ak[:, 0] + p[:, 1] * Ak[:, 1] + p[:, 2] * Ak[:, 2] - Ak[:, 9]
    y = p[:, 0] * Ak[:, 3] + p[:, 1] * Ak[:, 4] + p[:, 2] * Ak[:, 5] - Ak[:, 10]
    z = p[:, 0] * Ak[:, 6] + p[:, 1] * Ak[:, 7] + p[:, 2] * Ak[:, 8] - Ak[:, 11]
    return x, y, z, Ak


def evaluate(X_WG: np.ndarray, scene: GraspScene, config: GraspConfig,
             gripper: WsgGeometry = WSG_50) -> CandidateCosts:
    """The cost of each candidate in ``X_WG`` (M, 4, 4), vectorised.

    ``scoring.score_candidates`` validates inputs and orders candidates; call that.
    Checks run in REASONS order and later ones only for candidates still feasible. The
    cloud phases run in chunks of ``config.chunk_size`` candidates (memory about
    chunk_size x cells); the environment test runs on the whole batch at once.
    """
    X = np.asarray(X_WG, dtype=float)
    M = len(X)
    R, t = np.ascontiguousarray(X[:, :3, :3]), np.ascontiguousarray(X[:, :3, 3])
    Rt_t = np.einsum("mji,mj->mi", R, t)  # R^T t: G-frame offset of each candidate
    A = np.concatenate([R.transpose(0, 2, 1).reshape(M, 9), Rt_t], axis=1)
    geo = _Geometry(gripper, config)
    chunks = [slice(s, min(s + config.chunk_size, M)) for s in range(0, M, config.chunk_size)]

    # 1. Points between the fingers at the sampled pose; the shift centres their x extent.
    n_between = np.zeros(M, dtype=np.int64)
    shift, width, antipodal = np.zeros(M), np.zeros(M), np.zeros(M)
    for c in chunks:
        n_between[c], shift[c], width[c], antipodal[c] = _between(
            R[c], t[c], Rt_t[c], A[c], scene.cells, geo)
    vertical = config.alpha * R[:, 2, 1]
    reason = np.zeros(M, dtype=np.int8)
    reason[width > gripper.pad_width(config.opening)] = TOO_WIDE
    reason[n_between < config.min_points] = NO_POINTS

    # 2. Environment boxes (bins, cameras) at the centred grasp and pre-grasp poses.
    t_c = t + shift[:, None] * R[:, :, 0]
    t_pre = t_c - geo.d_pre * R[:, :, 1]
    live = np.flatnonzero(reason == OK)
    if live.size and len(scene.env):
        box_c = np.einsum("mij,bj->mbi", R[live], geo.centres)  # (L, 3, 3) relative to G
        cA = np.concatenate([t_c[live, None] + box_c, t_pre[live, None] + box_c], axis=1)
        hit = rigid_set_overlap(cA, R[live], np.concatenate([geo.half, geo.half]), scene.env)
        reason[live[hit[:, 3:].any(axis=1)]] = PREGRASP_ENV_COLLISION
        reason[live[hit[:, :3].any(axis=1)]] = ENV_COLLISION

    # 3. Cloud points strictly inside the body or a finger box at the centred grasp and
    # pre-grasp poses.
    live = np.flatnonzero(reason == OK)
    for s in range(0, live.size, config.chunk_size):
        rows = live[s:s + config.chunk_size]
        grasp, pre = _cloud_hits(R[rows], t[rows], Rt_t[rows], A[rows], shift[rows],
                                 scene.cells, geo)
        reason[rows[pre]] = PREGRASP_CLOUD_COLLISION
        reason[rows[grasp]] = CLOUD_COLLISION

    total = np.where(reason == OK, antipodal + vertical, np.inf)
    X_c = X.copy()
    X_c[:, :3, 3] = t_c
    return CandidateCosts(X_c, total, antipodal, vertical, n_between, width, shift, reason)


class _Geometry:
    """The gripper numbers the cost phases need, for one opening and margin (m, in G)."""

    def __init__(self, gripper: WsgGeometry, config: GraspConfig):
        self.centres, self.half = gripper.boxes_G(config.opening, config.collision_margin)
        self.lo, self.hi = gripper.region_G(config.opening)
        self.d_pre = config.pregrasp_distance


def _between(R, t, Rt_t, A, cells: CellIndex, geo: _Geometry):
    """(n_between, shift, width, antipodal) for one chunk of candidates."""
    M = len(R)
    lo, hi = geo.lo, geo.hi
    pad = cells.radii + np.float32(TOL.prefilter_pad)  # (C,) per-cell slack
    # Cell pre-filter: only cells near this chunk's regions, then cells that may touch a region.
    mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    reach = float(np.linalg.norm(half)) + cells.radius + TOL.prefilter_pad
    sub = _cells_near(cells, t + np.einsum("mij,j->mi", R, mid), reach)
    g = _cell_coords(R, Rt_t, cells.centers_T[:, sub])
    p = pad[sub]
    mid32, half32 = mid.astype(np.float32), half.astype(np.float32)
    mask = np.abs(g[:, 0] - mid32[0]) <= half32[0] + p
    mask &= np.abs(g[:, 1] - mid32[1]) <= half32[1] + p
    mask &= np.abs(g[:, 2] - mid32[2]) <= half32[2] + p
    ci, pi = _pairs(cells, mask, np.arange(M), sub)
    x, y, z, Ak = _coords(A, ci, cells.xyz[pi])
    inr = (x >= lo[0]) & (x <= hi[0]) & (y >= lo[1]) & (y <= hi[1]) & (z >= lo[2]) & (z <= hi[2])
    ci, pi, x, Ak = ci[inr], pi[inr], x[inr], Ak[inr]
    n_between = np.bincount(ci, minlength=M)
    xmin, xmax = _segment_minmax(x, ci, M)
    seen = n_between > 0
    shift, width = np.zeros(M), np.zeros(M)
    shift[seen] = 0.5 * (xmin[seen] + xmax[seen])
    width[seen] = xmax[seen] - xmin[seen]
    n = cells.normals[pi]
    nx = n[:, 0] * Ak[:, 0] + n[:, 1] * Ak[:, 1] + n[:, 2] * Ak[:, 2]
    antipodal = -np.bincount(ci, weights=nx * nx, minlength=M)
    return n_between, shift, width, antipodal


def _cloud_hits(R, t, Rt_t, A, shift, cells: CellIndex, geo: _Geometry):
    """(grasp, pre) bool arrays: a cloud point is strictly inside the body or a finger box
    at the centred grasp pose / the pre-grasp pose, for one chunk of candidates.

    The fingers are mirror images in x, so |x| is tested against the right finger.
    """
    M = len(R)
    centres_G, half_G, d_pre = geo.centres, geo.half, geo.d_pre
    pad = cells.radii + np.float32(TOL.prefilter_pad)
    corners = np.concatenate([centres_G, centres_G - [0.0, d_pre, 0.0]])
    reach = (float(np.linalg.norm(corners, axis=1).max())
             + float(np.linalg.norm(half_G, axis=1).max())
             + float(geo.hi[0]) + cells.radius + TOL.prefilter_pad)
    sub = _cells_near(cells, t, reach)
    gl = _cell_coords(R, Rt_t, cells.centers_T[:, sub])
    p = pad[sub]
    gl[:, 0] -= shift[:, None].astype(np.float32)
    ax, az = np.abs(gl[:, 0]), np.abs(gl[:, 2])
    hb, hf = half_G[0].astype(np.float32), half_G[2].astype(np.float32)
    xf, yf = np.float32(centres_G[2, 0]), np.float32(centres_G[2, 1])
    body = (ax <= hb[0] + p) & (az <= hb[2] + p)
    finger = (np.abs(ax - xf) <= hf[0] + p) & (az <= hf[2] + p)
    yy = gl[:, 1]
    y_pre = yy + np.float32(d_pre)
    near = body & ((np.abs(yy) <= hb[1] + p) | (np.abs(y_pre) <= hb[1] + p))
    near |= finger & ((np.abs(yy - yf) <= hf[1] + p) | (np.abs(y_pre - yf) <= hf[1] + p))
    ci, pi = _pairs(cells, near, np.arange(M), sub)
    x, y, z, _ = _coords(A, ci, cells.xyz[pi])
    ax, az = np.abs(x - shift[ci]), np.abs(z)
    hb, hf = half_G[0], half_G[2]
    xf, yf = centres_G[2, 0], centres_G[2, 1]
    body = (ax < hb[0]) & (az < hb[2])
    finger = (np.abs(ax - xf) < hf[0]) & (az < hf[2])
    y_pre = y + d_pre  # y of the points in the backed-off frame
    pre = (body & (np.abs(y_pre) < hb[1])) | (finger & (np.abs(y_pre - yf) < hf[1]))
    grasp = (body & (np.abs(y) < hb[1])) | (finger & (np.abs(y - yf) < hf[1]))
    return (np.bincount(ci[grasp], minlength=M) > 0), (np.bincount(ci[pre], minlength=M) > 0)
