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
4. The cost is infinite (with a ``CostReason``) when fewer than ``min_points``
   points are between the fingers, the object is wider than the pad-to-pad width
   (``WsgGeometry.pad_width``), a cloud point lies inside the body or a finger
   box, a gripper box overlaps an environment box (bin floor and walls, camera
   bodies, ...), or the pre-grasp pose (backed off along -y of G) has any of
   those collisions.

Speed comes from never pairing every candidate with every point. The cloud
is grouped into voxel cells (centroid + radius; ``cells.CellIndex``). Per chunk of
spatially sorted candidates, only cells near the chunk are considered, their centroids
are expressed in each G (float32), and a cell is kept for a candidate only if it
may reach the thin region between the pads (phase 1) or a gripper box (phase
3). The points of the kept cells are paired with the candidate and every exact
test runs on those pairs in float64, so the verdicts equal a brute-force
evaluation. The checks run in order and each only for the candidates still
feasible; the environment test (phase 2) is a grouped, exact separating-axis
test on the whole batch. (A KD-tree pre-filter was not needed: the cells play
its role with fixed-size arrays.)
"""

from __future__ import annotations

import dataclasses
import enum
import logging
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from binpick.errors import ScenarioError
from binpick.grasping.boxes import BoxSet, OrientedBox, bin_boxes, rigid_set_overlap
from binpick.grasping.cells import CellIndex
from binpick.grasping.faces import wide_faces
from binpick.models.gripper import WSG_50, WsgGeometry
from binpick.perception.cloud import CloudStatus
from binpick.spec.grasp import GraspConfig

log = logging.getLogger(__name__)


class CostReason(enum.StrEnum):
    """Why a candidate's cost is infinite (or OK). Members are in the order the checks
    run; the first failing check is reported."""

    OK = "ok"
    NO_POINTS_BETWEEN = "no_points_between"  # fewer than min_points between the pads
    TOO_WIDE = "too_wide"  # what is between the pads is wider than the pad-to-pad width
    ENV_COLLISION = "env_collision"
    PREGRASP_ENV_COLLISION = "pregrasp_env_collision"
    CLOUD_COLLISION = "cloud_collision"
    PREGRASP_CLOUD_COLLISION = "pregrasp_cloud_collision"
    # scoring's face check: the palm looks down onto a face wider than the open hand every
    # way, which only a pinch across its corner or edge can close on (always rejected).
    WIDE_FACE = "wide_face"
    TILTED = "tilted"  # scoring's post-checks: the hand far from vertical
    PITCHED = "pitched"  # scoring's post-checks: the closing axis far from horizontal too
    TIGHT = "tight"  # scoring's post-checks: too little room beside the pads
    CONTACTS_NOT_ANTIPODAL = "contacts_not_antipodal"  # scoring's contact check
    SECOND_OBJECT = "second_object"  # scoring's double-pick guard
    OFF_CENTRE = "off_centre"  # scoring's torque check: held far from the object's middle


# The per-candidate terms an attempt record keeps (CandidateCosts.record).
RECORDED_TERMS = ("antipodal", "vertical", "n_between", "width", "shift")
# Added (times the tier) to the cost of a candidate a post-check demotes: it ranks after
# every candidate of a lower tier.
DEMOTION = 1e6
# The demotion tier of each post-check's reason (CandidateCosts.tier).
TIER = {CostReason.TILTED: 1, CostReason.PITCHED: 2, CostReason.TIGHT: 1,
        CostReason.CONTACTS_NOT_ANTIPODAL: 2, CostReason.SECOND_OBJECT: 2,
        CostReason.OFF_CENTRE: 2}
# The vectorised checks write int8 codes, a reason's index in CostReason; only this
# module sees them (CandidateCosts.reason decodes).
_CODE = {reason: code for code, reason in enumerate(CostReason)}
_REASON_OF_CODE = np.array(list(CostReason), dtype=object)
_TIER_OF_CODE = np.array([TIER.get(reason, 0) for reason in CostReason], dtype=int)


@dataclass(frozen=True)
class CloudTolerances:
    """Numerical tolerances of the cost (dimensionless unless stated).

    unit_normal: largest allowed | |n| - 1 | of an input normal.
    rotation: largest allowed |R^T R - I| entry of a candidate's rotation.
    prefilter_pad: m, slack of the float32 cell pre-filter (exact tests follow in float64).
    cell_size: m, edge of the voxel cells the pre-filter tests before touching points
        (2 cm: a third faster to score than 1 cm on 10-object piles, same costs to 1e-13).
    """

    unit_normal: float = 1e-3
    rotation: float = 1e-6
    prefilter_pad: float = 1e-4
    cell_size: float = 0.02


TOL = CloudTolerances()


@dataclass(frozen=True)
class GraspScene:
    """What candidates are scored against: a validated cloud and environment boxes, in W.

    xyz: (N, 3) float, m. normals: (N, 3) unit. env: the obstacle boxes (bins, cameras, ...).
    status: OK, or why there is nothing to grasp: the cloud's own status, or EMPTY for an
        empty cloud whose status says OK.
    """

    xyz: np.ndarray
    normals: np.ndarray
    env: BoxSet
    status: CloudStatus = CloudStatus.OK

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

    def wide_faces(self, width: float) -> np.ndarray:
        """(N,) bool: points on a planar face wider than ``width`` m every way
        (``faces.wide_faces``), found once per width."""
        cached = self.__dict__.setdefault("_wide_faces", {})
        if width not in cached:
            cached[width] = wide_faces(self.xyz, self.normals, width)
        return cached[width]


def validate_cloud(cloud: Any) -> tuple[np.ndarray, np.ndarray, CloudStatus]:
    """(xyz, normals, status) of ``cloud``; ScenarioError on malformed input.

    An empty cloud (or one whose status is not OK) is not an error: its status says why
    (EMPTY when an empty cloud's own status says OK).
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
    status = CloudStatus.of(getattr(cloud, "status", CloudStatus.OK))
    if len(xyz) == 0:
        return xyz, normals, CloudStatus.EMPTY if status == CloudStatus.OK else status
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
    shift: m, the centering shift along G's x.
    _code: (M,) int8, ``reason`` as the checks write it (internal to this module).
    """

    X_WG: np.ndarray
    total: np.ndarray
    antipodal: np.ndarray
    vertical: np.ndarray
    n_between: np.ndarray
    width: np.ndarray
    shift: np.ndarray
    _code: np.ndarray

    def __len__(self) -> int:
        return len(self.total)

    @property
    def finite(self) -> np.ndarray:
        return np.isfinite(self.total)

    @property
    def reason(self) -> np.ndarray:
        """(M,) object array of CostReason: why each cost is infinite, or OK."""
        return _REASON_OF_CODE[self._code]

    def reason_counts(self) -> dict[CostReason, int]:
        """How many candidates have each reason, for every CostReason in check order."""
        counts = np.bincount(self._code, minlength=len(CostReason))
        return {reason: int(n) for reason, n in zip(CostReason, counts)}

    def take(self, index) -> CandidateCosts:
        return CandidateCosts(**{f.name: getattr(self, f.name)[index] for f in fields(self)})

    def rejected(self, index, reason: CostReason) -> CandidateCosts:
        """A copy with candidates ``index`` made infeasible (total inf) for ``reason``."""
        total, code = self.total.copy(), self._code.copy()
        total[index], code[index] = np.inf, _CODE[reason]
        return dataclasses.replace(self, total=total, _code=code)

    def demoted(self, index, reason: CostReason) -> CandidateCosts:
        """A copy with candidates ``index`` ranked after every candidate of a lower tier
        (total + tier x DEMOTION; ``tier``), ``reason`` saying why; they stay feasible."""
        total, code = self.total.copy(), self._code.copy()
        total[index] += DEMOTION * TIER[reason]
        code[index] = _CODE[reason]
        return dataclasses.replace(self, total=total, _code=code)

    @property
    def tier(self) -> np.ndarray:
        """(M,) int: 0 for a candidate that passed every post-check, 1 for one demoted
        for its pose alone (TILTED, TIGHT: most still hold), 2 for one whose closing
        axis is pitched too (PITCHED) or that failed a check of the cloud around it
        (most slip or take two)."""
        return _TIER_OF_CODE[self._code]

    def record(self, k: int) -> dict[str, float]:
        """Candidate ``k``'s cost breakdown for the attempt records: each term, its
        demotion tier (0: passed every post-check), and for a demoted one which check
        (``demoted_<reason>``: 1)."""
        terms = {name: float(getattr(self, name)[k]) for name in RECORDED_TERMS}
        terms["demoted"] = float(self.tier[k])
        if self.tier[k]:
            terms[f"demoted_{self.reason[k].value}"] = 1.0
        return terms

    @property
    def passing(self) -> np.ndarray:
        """(M,) bool: feasible and neither rejected nor demoted by a check."""
        return np.isfinite(self.total) & (self._code == _CODE[CostReason.OK])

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

    @classmethod
    def nothing_between(cls, X_WG: np.ndarray, config: GraspConfig) -> CandidateCosts:
        """Candidates X_WG (M, 4, 4) scored on an empty cloud: all NO_POINTS_BETWEEN."""
        M = len(X_WG)
        inf, zero = np.full(M, np.inf), np.zeros(M)
        return cls(X_WG.copy(), inf, zero, config.alpha * X_WG[:, 2, 1], np.zeros(M, int),
                   zero, zero, np.full(M, _CODE[CostReason.NO_POINTS_BETWEEN], np.int8))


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


def _cells_G(R_WG: np.ndarray, p_GW: np.ndarray, p_WK: np.ndarray) -> np.ndarray:
    """p_GK (M, 3, S) float32: x, y, z in each candidate's G of the cell centroids p_WK
    (3, S), for candidates R_WG (M, 3, 3) and p_GW (M, 3) (W's origin in G).

    Broadcasts, not a BLAS product: a 3-wide product gains nothing from BLAS threads.
    """
    R_GW = R_WG.transpose(0, 2, 1).astype(np.float32)
    x, y, z = p_WK
    p_GK = R_GW[:, :, 0:1] * x
    p_GK += R_GW[:, :, 1:2] * y
    p_GK += R_GW[:, :, 2:3] * z
    p_GK += p_GW.astype(np.float32)[:, :, None]
    return p_GK


def _frames_GW(R_WG: np.ndarray, p_WG: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(p_GW (M, 3), X_GW (12, M)) of candidates R_WG (M, 3, 3), p_WG (M, 3): W's origin
    in G, and each candidate's column of X_GW [R_GW row-major, p_GW] as ``_points_G``
    reads it."""
    p_GW = -np.einsum("mji,mj->mi", R_WG, p_WG)  # -R_WG^T p_WG
    return p_GW, np.concatenate([R_WG.transpose(2, 1, 0).reshape(9, len(R_WG)), p_GW.T])


def _points_G(X_GW: np.ndarray, ci: np.ndarray, p_W: np.ndarray):
    """x, y, z in G of points p_W (3, P) for pairs with candidates ci (sorted), and each
    pair's column of X_GW (12, M) = [R_GW row-major, p_GW] (rows, so that every product
    reads contiguous memory)."""
    X_GWk = np.repeat(X_GW, np.bincount(ci, minlength=X_GW.shape[1]), axis=1)
    px, py, pz = p_W
    x = px * X_GWk[0] + py * X_GWk[1] + pz * X_GWk[2] + X_GWk[9]
    y = px * X_GWk[3] + py * X_GWk[4] + pz * X_GWk[5] + X_GWk[10]
    z = px * X_GWk[6] + py * X_GWk[7] + pz * X_GWk[8] + X_GWk[11]
    return x, y, z, X_GWk


def evaluate(X_WG: np.ndarray, scene: GraspScene, config: GraspConfig,
             gripper: WsgGeometry = WSG_50) -> CandidateCosts:
    """The cost of each candidate in ``X_WG`` (M, 4, 4), vectorised.

    ``scoring.score_candidates`` validates inputs and orders candidates; call that.
    Checks run in CostReason order and later ones only for candidates still feasible. The
    cloud phases run in chunks of ``config.chunk_size`` candidates (memory about
    chunk_size x cells); the environment test runs on the whole batch at once.
    """
    X = np.asarray(X_WG, dtype=float)
    M = len(X)
    R_WG, p_WG = np.ascontiguousarray(X[:, :3, :3]), np.ascontiguousarray(X[:, :3, 3])
    p_GW, X_GW = _frames_GW(R_WG, p_WG)
    geo = _Geometry(gripper, config)
    chunks = [slice(s, min(s + config.chunk_size, M)) for s in range(0, M, config.chunk_size)]

    # 1. Points between the fingers at the sampled pose; the shift centres their x extent.
    n_between = np.zeros(M, dtype=np.int64)
    shift, width, antipodal = np.zeros(M), np.zeros(M), np.zeros(M)
    for c in chunks:
        n_between[c], shift[c], width[c], antipodal[c] = _between(
            R_WG[c], p_WG[c], p_GW[c], X_GW[:, c], scene.cells, geo)
    vertical = config.alpha * R_WG[:, 2, 1]
    code = np.zeros(M, dtype=np.int8)
    code[width > gripper.pad_width(config.opening)] = _CODE[CostReason.TOO_WIDE]
    code[n_between < config.min_points] = _CODE[CostReason.NO_POINTS_BETWEEN]

    # 2. Environment boxes (bins, cameras) at the centred grasp Gc and the pre-grasp pose.
    p_WGc = p_WG + shift[:, None] * R_WG[:, :, 0]
    p_WGpre = p_WGc - geo.d_pre * R_WG[:, :, 1]
    live = np.flatnonzero(code == _CODE[CostReason.OK])
    if live.size and len(scene.env):
        p_GBox_W = np.einsum("mij,bj->mbi", R_WG[live], geo.centres)  # (L, 3, 3)
        p_WBox = np.concatenate([p_WGc[live, None] + p_GBox_W, p_WGpre[live, None] + p_GBox_W],
                                axis=1)
        hit = rigid_set_overlap(p_WBox, R_WG[live], np.concatenate([geo.half, geo.half]),
                                scene.env)
        code[live[hit[:, 3:].any(axis=1)]] = _CODE[CostReason.PREGRASP_ENV_COLLISION]
        code[live[hit[:, :3].any(axis=1)]] = _CODE[CostReason.ENV_COLLISION]

    # 3. Cloud points strictly inside the body or a finger box at the centred grasp and
    # pre-grasp poses.
    live = np.flatnonzero(code == _CODE[CostReason.OK])
    for s in range(0, live.size, config.chunk_size):
        rows = live[s:s + config.chunk_size]
        grasp, pre = _cloud_hits(R_WG[rows], p_WG[rows], p_GW[rows], X_GW[:, rows], shift[rows],
                                 scene.cells, geo)
        code[rows[pre]] = _CODE[CostReason.PREGRASP_CLOUD_COLLISION]
        code[rows[grasp]] = _CODE[CostReason.CLOUD_COLLISION]

    total = np.where(code == _CODE[CostReason.OK], antipodal + vertical, np.inf)
    X_c = X.copy()
    X_c[:, :3, 3] = p_WGc
    return CandidateCosts(X_c, total, antipodal, vertical, n_between, width, shift, code)


class _Geometry:
    """The gripper numbers the cost phases need, for one opening and margin (m, in G)."""

    def __init__(self, gripper: WsgGeometry, config: GraspConfig):
        self.centres, self.half = gripper.boxes_G(config.opening, config.collision_margin)
        self.lo, self.hi = gripper.region_G(config.opening)
        self.d_pre = config.pregrasp_distance


def _between(R_WG, p_WG, p_GW, X_GW, cells: CellIndex, geo: _Geometry):
    """(n_between, shift, width, antipodal) for one chunk of candidates."""
    M = len(R_WG)
    lo, hi = geo.lo, geo.hi
    pad = cells.radii + np.float32(TOL.prefilter_pad)  # (C,) per-cell slack
    # Cell pre-filter: only cells near this chunk's regions, then cells that may touch a region.
    mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    reach = float(np.linalg.norm(half)) + cells.radius + TOL.prefilter_pad
    sub = cells.near(p_WG + np.einsum("mij,j->mi", R_WG, mid), reach)
    p_GK = _cells_G(R_WG, p_GW, cells.p_WK[:, sub])
    p = pad[sub]
    mid32, half32 = mid.astype(np.float32), half.astype(np.float32)
    mask = np.abs(p_GK[:, 0] - mid32[0]) <= half32[0] + p
    mask &= np.abs(p_GK[:, 1] - mid32[1]) <= half32[1] + p
    mask &= np.abs(p_GK[:, 2] - mid32[2]) <= half32[2] + p
    ci, pi = cells.pairs(mask, np.arange(M), sub)
    x, y, z, X_GWk = _points_G(X_GW, ci, cells.gather_xyz(pi))
    inr = (x >= lo[0]) & (x <= hi[0]) & (y >= lo[1]) & (y <= hi[1]) & (z >= lo[2]) & (z <= hi[2])
    ci, pi, x, R_GWx = ci[inr], pi[inr], x[inr], np.compress(inr, X_GWk[:3], axis=1)
    n_between = np.bincount(ci, minlength=M)
    xmin, xmax = _segment_minmax(x, ci, M)
    seen = n_between > 0
    shift, width = np.zeros(M), np.zeros(M)
    shift[seen] = 0.5 * (xmin[seen] + xmax[seen])
    width[seen] = xmax[seen] - xmin[seen]
    nx, ny, nz = cells.gather_normals(pi)
    n_Gx = nx * R_GWx[0] + ny * R_GWx[1] + nz * R_GWx[2]
    antipodal = -np.bincount(ci, weights=n_Gx * n_Gx, minlength=M)
    return n_between, shift, width, antipodal


def _cloud_hits(R_WG, p_WG, p_GW, X_GW, shift, cells: CellIndex, geo: _Geometry):
    """(grasp, pre) bool arrays: a cloud point is strictly inside the body or a finger box
    at the centred grasp pose / the pre-grasp pose, for one chunk of candidates.

    The fingers are mirror images in x, so |x| is tested against the right finger.
    """
    M = len(R_WG)
    centres_G, half_G, d_pre = geo.centres, geo.half, geo.d_pre
    pad = cells.radii + np.float32(TOL.prefilter_pad)
    corners = np.concatenate([centres_G, centres_G - [0.0, d_pre, 0.0]])
    reach = (float(np.linalg.norm(corners, axis=1).max())
             + float(np.linalg.norm(half_G, axis=1).max())
             + float(geo.hi[0]) + cells.radius + TOL.prefilter_pad)
    sub = cells.near(p_WG, reach)
    p_GK = _cells_G(R_WG, p_GW, cells.p_WK[:, sub])
    p = pad[sub]
    p_GK[:, 0] -= shift[:, None].astype(np.float32)  # x in the centred frame Gc
    ax, az = np.abs(p_GK[:, 0]), np.abs(p_GK[:, 2])
    hb, hf = half_G[0].astype(np.float32), half_G[2].astype(np.float32)
    xf, yf = np.float32(centres_G[2, 0]), np.float32(centres_G[2, 1])
    body = (ax <= hb[0] + p) & (az <= hb[2] + p)
    finger = (np.abs(ax - xf) <= hf[0] + p) & (az <= hf[2] + p)
    yy = p_GK[:, 1]
    y_pre = yy + np.float32(d_pre)
    near = body & ((np.abs(yy) <= hb[1] + p) | (np.abs(y_pre) <= hb[1] + p))
    near |= finger & ((np.abs(yy - yf) <= hf[1] + p) | (np.abs(y_pre - yf) <= hf[1] + p))
    ci, pi = cells.pairs(near, np.arange(M), sub)
    x, y, z, _ = _points_G(X_GW, ci, cells.gather_xyz(pi))
    ax, az = np.abs(x - shift[ci]), np.abs(z)
    hb, hf = half_G[0], half_G[2]
    xf, yf = centres_G[2, 0], centres_G[2, 1]
    body = (ax < hb[0]) & (az < hb[2])
    finger = (np.abs(ax - xf) < hf[0]) & (az < hf[2])
    y_pre = y + d_pre  # y of the points in the backed-off frame
    pre = (body & (np.abs(y_pre) < hb[1])) | (finger & (np.abs(y_pre - yf) < hf[1]))
    grasp = (body & (np.abs(y) < hb[1])) | (finger & (np.abs(y - yf) < hf[1]))
    return (np.bincount(ci[grasp], minlength=M) > 0), (np.bincount(ci[pre], minlength=M) > 0)
