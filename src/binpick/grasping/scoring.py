"""Batch scoring, ranking and top-K selection of grasp candidates.

``score_candidates`` scores M candidates against N points in chunks (memory
about chunk_size x N floats). ``plan_grasp`` runs the configured samplers,
scores everything, and returns a GraspResult whose status is PlanStatus.OK when
a finite-cost grasp exists, PlanStatus.NO_GRASP when none does, or the cloud's
CloudStatus (e.g. EMPTY, "empty_cloud") when there was nothing to sample from.
Bad input raises ScenarioError instead.
"""

from __future__ import annotations

import enum
import logging
import time
from dataclasses import dataclass, field

import numpy as np

from binpick.errors import ScenarioError
from binpick.grasping.cost import (
    CandidateCosts,
    CostReason,
    GraspScene,
    check_poses,
    evaluate,
)
from binpick.grasping.samplers import SAMPLER_FUNCTIONS
from binpick.models.gripper import WSG_50, WsgGeometry
from binpick.perception.cloud import CloudStatus
from binpick.spec.grasp import GraspConfig

log = logging.getLogger(__name__)


class PlanStatus(enum.StrEnum):
    """What ``plan_grasp`` found when the cloud had points to sample from (otherwise a
    GraspResult carries the cloud's CloudStatus)."""

    OK = "ok"  # a finite-cost grasp
    NO_GRASP = "no_grasp"  # candidates were scored, none is feasible

# The contact check reads this quantile of |n_Gx| in each band: the cameras see a
# box's top face far better than its sides, so most band points lie on the top edge.
CONTACT_QUANTILE = 0.9
# m, grid used to sort candidates into spatially coherent chunks (a speed knob only).
SORT_CELL = 0.05


def score_candidates(X_WG, scene: GraspScene, config: GraspConfig,
                     gripper: WsgGeometry = WSG_50) -> CandidateCosts:
    """The cost and terms of every candidate pose X_WG (M, 4, 4), in input order."""
    config.validate(max_separation=gripper.max_separation)
    X = check_poses(X_WG)
    if len(X) == 0:
        return CandidateCosts.empty()
    if len(scene.xyz) == 0:  # nothing to grasp: every candidate is empty-handed
        return CandidateCosts.nothing_between(X, config)
    # Chunks of nearby candidates touch few cells of the cloud: sort by where the hands
    # grasp (on a coarse grid), score in chunks, and restore the input order.
    lo, hi = gripper.region_G(config.opening)
    p_grasp = X[:, :3, 3] + np.einsum("mij,j->mi", X[:, :3, :3], 0.5 * (lo + hi))
    cell = np.floor(p_grasp / SORT_CELL).astype(np.int64)
    order = np.lexsort((cell[:, 2], cell[:, 1], cell[:, 0]))
    return evaluate(X[order], scene, config, gripper).take(np.argsort(order))


def rotation_angle(Ra: np.ndarray, Rb: np.ndarray) -> np.ndarray:
    """(K,) rad, angle of Ra^T Rb for stacked rotations (K, 3, 3) (Rb may be (3, 3))."""
    tr = np.einsum("kij,...ij->k", Ra, Rb) if Rb.ndim == 2 else np.einsum("kij,kij->k", Ra, Rb)
    return np.arccos(np.clip(0.5 * (tr - 1.0), -1.0, 1.0))


# The WSG 50 looks the same after a half turn about G's y (the fingers swap).
_FLIP_Y = np.diag([-1.0, 1.0, -1.0])


def pose_distance(X_a: np.ndarray, X_b: np.ndarray, rot_scale: float) -> np.ndarray:
    """(K,) |p_a - p_b| + rot_scale * angle, the smaller over the gripper's two symmetric poses.

    X_a: (K, 4, 4); X_b: (4, 4).
    """
    dp = np.linalg.norm(X_a[:, :3, 3] - X_b[:3, 3], axis=1)
    Ra, Rb = X_a[:, :3, :3], X_b[:3, :3]
    angle = np.minimum(rotation_angle(Ra, Rb), rotation_angle(Ra, Rb @ _FLIP_Y))
    return dp + rot_scale * angle


def contact_alignment(X_WG: np.ndarray, scene: GraspScene, config: GraspConfig,
                      gripper: WsgGeometry = WSG_50) -> np.ndarray:
    """(K,) the lower of the two contact bands' median |n_Gx| for poses X_WG (K, 4, 4).

    A band is the enclosed points (between the pads, see WsgGeometry.region_G)
    within config.contact_band of the outermost enclosed point on that side;
    0 where a side has no point. Vectorised over candidates and points, in chunks.
    """
    lo, hi = gripper.region_G(config.opening)
    out = np.zeros(len(X_WG))
    for c0 in range(0, len(X_WG), config.chunk_size):
        X = X_WG[c0:c0 + config.chunk_size]
        R, p = X[:, :3, :3], X[:, :3, 3]
        p_G = np.einsum("kji,knj->kni", R, scene.xyz[None] - p[:, None])  # (K, N, 3)
        inside = np.all((p_G > lo) & (p_G < hi), axis=2)
        n_x = np.abs(np.einsum("kj,nj->kn", R[:, :, 0], scene.normals))
        x = np.where(inside, p_G[:, :, 0], np.nan)
        with np.errstate(all="ignore"):  # candidates with no enclosed point give NaN
            x_min, x_max = np.nanmin(x, axis=1), np.nanmax(x, axis=1)
            left = inside & (p_G[:, :, 0] < x_min[:, None] + config.contact_band)
            right = inside & (p_G[:, :, 0] > x_max[:, None] - config.contact_band)
            med_l = np.nanquantile(np.where(left, n_x, np.nan), CONTACT_QUANTILE, axis=1)
            med_r = np.nanquantile(np.where(right, n_x, np.nan), CONTACT_QUANTILE, axis=1)
        out[c0:c0 + len(X)] = np.nan_to_num(np.minimum(med_l, med_r), nan=0.0)
    return out


def _reject_misaligned_contacts(costs: CandidateCosts, scene: GraspScene, config: GraspConfig,
                                gripper: WsgGeometry) -> CandidateCosts:
    """Costs with every finite candidate that fails the contact check set to inf
    (CostReason.CONTACTS_NOT_ANTIPODAL)."""
    pool = np.flatnonzero(np.isfinite(costs.total))
    if len(pool) == 0:
        return costs
    bad = pool[contact_alignment(costs.X_WG[pool], scene, config, gripper)
               < np.cos(config.contact_angle)]
    return costs.rejected(bad, CostReason.CONTACTS_NOT_ANTIPODAL)


def top_k_unique(costs: CandidateCosts, k: int, distance: float, rot_scale: float) -> np.ndarray:
    """Indices of up to ``k`` finite candidates, best first, no two within ``distance``.

    Greedy non-maximum suppression on the ranked list (k rounds, each vectorised).
    """
    order = np.argsort(costs.total, kind="stable")
    order = order[np.isfinite(costs.total[order])]
    keep = []
    alive = np.ones(len(order), dtype=bool)
    while len(keep) < k and alive.any():
        first = int(np.flatnonzero(alive)[0])
        keep.append(order[first])
        d = pose_distance(costs.X_WG[order], costs.X_WG[order[first]], rot_scale)
        alive &= d >= distance
    return np.array(keep, dtype=int)


@dataclass(frozen=True)
class GraspResult:
    """The outcome of ``plan_grasp``.

    status: PlanStatus.OK (best is a finite-cost grasp), PlanStatus.NO_GRASP
        (candidates were sampled and scored but none is feasible) or the cloud's
        CloudStatus (e.g. CloudStatus.EMPTY) when there was nothing to sample from.
    candidates: every scored candidate, ranked by cost (infinite last).
    sampler: (M,) name of the sampler that produced each ranked candidate.
    top: the top-K after near-duplicate removal (finite only), best first.
    top_sampler: sampler names of ``top``.
    counts: per sampler, (sampled, finite).
    timings: seconds for "sample" and "score".
    """

    status: PlanStatus | CloudStatus
    candidates: CandidateCosts
    sampler: np.ndarray
    top: CandidateCosts
    top_sampler: np.ndarray
    counts: dict[str, tuple[int, int]] = field(default_factory=dict)
    timings: dict[str, float] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.status == PlanStatus.OK

    @property
    def best_X_WG(self) -> np.ndarray | None:
        """(4, 4) pose of the best grasp, or None unless status is "ok"."""
        return self.top.X_WG[0] if self.ok else None

    def reason_counts(self) -> dict[str, int]:
        """Candidates per CostReason value, for the reasons that occur, sorted by name."""
        counts = self.candidates.reason_counts()
        return {r.value: counts[r] for r in sorted(counts) if counts[r]}


def plan_grasp(cloud, config: GraspConfig, rng: np.random.Generator, *, bins=(),
               obstacles=(), gripper: WsgGeometry = WSG_50) -> GraspResult:
    """Sample with each configured sampler, score all candidates, rank and pick the top-K.

    cloud: a ProcessedCloud in W. bins: BinGeometry obstacles. obstacles: extra
    OrientedBox obstacles (camera bodies). rng: the only source of randomness.
    """
    if not isinstance(rng, np.random.Generator):
        raise ScenarioError(f"rng is a {type(rng).__name__}; expected numpy.random.Generator")
    config.validate(max_separation=gripper.max_separation)
    scene = GraspScene.build(cloud, bins, obstacles)
    empty = CandidateCosts.empty()
    if scene.status != CloudStatus.OK:
        return GraspResult(scene.status, empty, np.zeros(0, str), empty, np.zeros(0, str))
    t0 = time.perf_counter()
    batches = [(name, SAMPLER_FUNCTIONS[name](scene, config, rng, gripper))
               for name in config.samplers]
    t1 = time.perf_counter()
    X = np.concatenate([b for _, b in batches]) if batches else np.zeros((0, 4, 4))
    names = np.concatenate([np.full(len(b), name) for name, b in batches])
    costs = score_candidates(X, scene, config, gripper)
    t2 = time.perf_counter()
    counts = {name: (int(np.sum(names == name)), int(np.sum(costs.finite[names == name])))
              for name, _ in batches}
    if config.contact_check:
        costs = _reject_misaligned_contacts(costs, scene, config, gripper)
    order = np.argsort(costs.total, kind="stable")
    ranked, ranked_names = costs.take(order), names[order]
    top_idx = top_k_unique(ranked, config.top_k, config.dedup_distance, config.dedup_rot_scale)
    status = PlanStatus.OK if len(top_idx) else PlanStatus.NO_GRASP
    log.info("grasp: %d candidates (%s), %d finite, status %s, sample %.1f ms, score %.1f ms",
             len(X), counts, int(costs.finite.sum()), status, 1e3 * (t1 - t0), 1e3 * (t2 - t1))
    return GraspResult(status, ranked, ranked_names, ranked.take(top_idx),
                       ranked_names[top_idx], counts,
                       {"sample": t1 - t0, "score": t2 - t1})
