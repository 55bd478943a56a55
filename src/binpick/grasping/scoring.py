"""Batch scoring, ranking and top-K selection of grasp candidates.

``score_candidates`` scores M candidates against N points in chunks (memory
about chunk_size x N floats). ``plan_grasp`` runs the configured samplers,
scores everything, and returns a GraspResult whose status is PlanStatus.OK when
a finite-cost grasp exists, PlanStatus.NO_GRASP when none does, or the cloud's
CloudStatus (e.g. EMPTY, "empty_cloud") when there was nothing to sample from.
Bad input raises ScenarioError instead.
"""

from __future__ import annotations

import dataclasses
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
from binpick.grasping.features import grasp_features
from binpick.grasping.hand_geometry import (
    LEDGE_POINTS,
    HandPairs,
    column_box,
    column_profile,
    contact_alignment,
    ledge_points,
    on_wide_face,
    pairs_in_box,
    torque_arm,
)
from binpick.grasping.learned import load_model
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

# The face check rejects a grasp when at least this share of the points facing its palm
# lie on a face wider than the open hand.
WIDE_FACE_SHARE = 0.5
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


def _post_check(costs: CandidateCosts, index: np.ndarray, scene: GraspScene,
                config: GraspConfig, gripper: WsgGeometry) -> CandidateCosts:
    """Costs with the finite candidates ``index`` that fail a post-check demoted, or
    rejected when config.strict_checks: first the face check (WIDE_FACE, always
    rejected), then a hand tilted more than max_hand_tilt (TILTED,
    or PITCHED when its closing axis is more than max_closing_tilt from horizontal),
    less than pad_clearance beside what it grasps (TIGHT), the contact check
    (CONTACTS_NOT_ANTIPODAL), the double-pick guard (SECOND_OBJECT) and the torque
    check (OFF_CENTRE), in that order."""
    mark = CandidateCosts.rejected if config.strict_checks else CandidateCosts.demoted
    if config.face_check and len(index):
        # Not a risk but a hand that cannot close on the object: always rejected.
        bad = on_wide_face(costs.X_WG[index], costs.width[index], scene, config,
                           gripper) >= WIDE_FACE_SHARE
        costs = CandidateCosts.rejected(costs, index[bad], CostReason.WIDE_FACE)
        index = index[~bad]
    if len(index):  # the hand's own pose first: no pass over the cloud
        bad = -costs.X_WG[index, 2, 1] < np.cos(config.max_hand_tilt)
        # A hand rolled about a level closing axis still pinches at one height; with
        # the axis pitched too, the pads sit at different heights, on a box across an
        # edge. Over four runs of both rigs, tilted hands held 39 of 54 times with the
        # axis within 20 deg of horizontal, 6 of 56 beyond (1 of 14 at 20-25 deg).
        pitched = bad & (np.abs(costs.X_WG[index, 2, 0]) > np.sin(config.max_closing_tilt))
        costs = mark(costs, index[pitched], CostReason.PITCHED)
        costs = mark(costs, index[bad & ~pitched], CostReason.TILTED)
        index = index[~bad]
        bad = costs.width[index] > gripper.pad_width(config.opening) - 2 * config.pad_clearance
        costs = mark(costs, index[bad], CostReason.TIGHT)
        index = index[~bad]
    if config.contact_check and len(index):
        bad = (contact_alignment(costs.X_WG[index], scene, config, gripper)
               < np.cos(config.contact_angle))
        costs = mark(costs, index[bad], CostReason.CONTACTS_NOT_ANTIPODAL)
        index = index[~bad]
    if config.double_pick_guard and len(index):
        # Both read the same column: one pass over the cloud (per pair, as before).
        lo, hi = column_box(config, gripper)
        pairs = HandPairs(lo, hi, *pairs_in_box(costs.X_WG[index], scene, lo, hi))
        valley, crease = column_profile(costs.X_WG[index], scene, config, gripper, pairs)
        ledge = ledge_points(costs.X_WG[index], costs.width[index], scene, config, gripper,
                             pairs)
        bad = ((valley >= config.double_pick_valley) | (crease >= config.double_pick_crease)
               | (ledge >= LEDGE_POINTS))
        costs = mark(costs, index[bad], CostReason.SECOND_OBJECT)
        index = index[~bad]
    if config.torque_check and len(index):
        arm, half = torque_arm(costs.X_WG[index], costs.width[index], scene, config, gripper)
        bad = arm > np.maximum(config.arm_tolerance, config.arm_fraction * half)
        costs = mark(costs, index[bad], CostReason.OFF_CENTRE)
    return costs


def _checked_top(ranked: CandidateCosts, scene: GraspScene, config: GraspConfig,
                 gripper: WsgGeometry) -> tuple[CandidateCosts, np.ndarray]:
    """(ranked with the post-checks applied, top-K indices into it).

    The checks cost a pass over the cloud per candidate, so they run on the best
    finite candidates, a chunk at a time, until top_k distinct ones pass. Greedy
    de-duplication picks in rank order, so the top-K is the one a check of every
    candidate would give; the unchecked rest keep their scores. With fewer than top_k
    passing, demoted candidates fill the rest, after every passing one.
    """
    finite = np.flatnonzero(np.isfinite(ranked.total))
    step = 2 * config.top_k
    prefix = ranked.take(np.zeros(0, dtype=int))
    for c0 in range(0, len(finite), step):
        ranked = _post_check(ranked, finite[c0:c0 + step], scene, config, gripper)
        prefix = ranked.take(np.arange(finite[min(c0 + step, len(finite)) - 1] + 1))
        passing = prefix.rejected(~prefix.passing, CostReason.OK)  # only passing ones count
        if len(top_k_unique(passing, config.top_k, config.dedup_distance,
                            config.dedup_rot_scale)) >= config.top_k:
            break
    top = top_k_unique(prefix, config.top_k, config.dedup_distance, config.dedup_rot_scale)
    return ranked, top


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
    timings: seconds for "sample" and "score" (and "rank", the learned ranker's).
    top_p_success: (K,) the learned ranker's success probability of each of ``top``
        (NaN with the geometric ranker).
    """

    status: PlanStatus | CloudStatus
    candidates: CandidateCosts
    sampler: np.ndarray
    top: CandidateCosts
    top_sampler: np.ndarray
    counts: dict[str, tuple[int, int]] = field(default_factory=dict)
    timings: dict[str, float] = field(default_factory=dict)
    top_p_success: np.ndarray = field(default_factory=lambda: np.zeros(0))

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
    X, names = _sampled(config.samplers, scene, config, rng, gripper)
    t1 = time.perf_counter()
    costs = score_candidates(X, scene, config, gripper)
    sampled, sample_s, score_s = list(config.samplers), t1 - t0, time.perf_counter() - t1
    if not costs.finite.any() and config.fallback_samplers:
        # Each candidate's cost is its own, so the fallback's are scored on their own.
        t1 = time.perf_counter()
        X_more, names_more = _sampled(config.fallback_samplers, scene, config, rng, gripper)
        t2 = time.perf_counter()
        costs = CandidateCosts.concat([costs, score_candidates(X_more, scene, config, gripper)])
        X, names = np.concatenate([X, X_more]), np.concatenate([names, names_more])
        sampled += config.fallback_samplers
        sample_s, score_s = sample_s + t2 - t1, score_s + time.perf_counter() - t2
    counts = {name: (int(np.sum(names == name)), int(np.sum(costs.finite[names == name])))
              for name in dict.fromkeys(sampled)}
    order = np.argsort(costs.total, kind="stable")
    ranked, ranked_names = costs.take(order), names[order]
    learned = config.ranker == "learned"
    pool = dataclasses.replace(config, top_k=config.rank_pool) if learned else config
    checked, top_idx = _checked_top(ranked, scene, pool, gripper)
    # Re-rank: the post-checks demoted (or, strict, rejected) some of the best candidates.
    order = np.argsort(checked.total, kind="stable")
    ranked, ranked_names = checked.take(order), ranked_names[order]
    top_idx = np.argsort(order)[top_idx]
    timings = {"sample": sample_s, "score": score_s}
    p_success = np.full(len(top_idx), np.nan)
    if learned and len(top_idx):
        t3 = time.perf_counter()
        top_idx, p_success = learned_order(ranked, top_idx, scene, config, gripper)
        timings["rank"] = time.perf_counter() - t3
    status = PlanStatus.OK if len(top_idx) else PlanStatus.NO_GRASP
    log.info("grasp: %d candidates (%s), %d finite, status %s, sample %.1f ms, score %.1f ms",
             len(X), counts, int(costs.finite.sum()), status, 1e3 * sample_s, 1e3 * score_s)
    return GraspResult(status, ranked, ranked_names, ranked.take(top_idx),
                       ranked_names[top_idx], counts, timings, p_success)


def _sampled(samplers, scene: GraspScene, config: GraspConfig, rng: np.random.Generator,
             gripper: WsgGeometry) -> tuple[np.ndarray, np.ndarray]:
    """The candidates X_WG (M, 4, 4) of the named samplers, in order, and (M,) the name
    of the sampler of each."""
    batches = [(name, SAMPLER_FUNCTIONS[name](scene, config, rng, gripper)) for name in samplers]
    X = np.concatenate([b for _, b in batches]) if batches else np.zeros((0, 4, 4))
    return X, np.concatenate([np.full(len(b), name) for name, b in batches])


def learned_order(ranked: CandidateCosts, pool: np.ndarray, scene: GraspScene,
                  config: GraspConfig, gripper: WsgGeometry) -> tuple[np.ndarray, np.ndarray]:
    """(top, p): the top_k of the candidates ``pool`` (indices into ``ranked``, all
    checked) by the model's success probability p, within their demotion tiers (the
    rounds' fallback order stays), ties kept in geometric order; those with p under
    config.min_p_success are dropped."""
    model = load_model(config.model)
    p = model.predict(grasp_features(ranked.take(pool), scene, config, gripper))
    order = np.lexsort((np.arange(len(pool)), -p, ranked.tier[pool]))
    order = order[p[order] >= config.min_p_success][:config.top_k]
    return pool[order], p[order]
