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
    _segment_minmax,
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
# m: the closing axis is cut into slices this wide (``column_profile``).
VALLEY_BIN = 0.005
# m: the torque check looks this far along the pads' width axis for the object's ends.
ARM_REACH = 0.16
# m: points this far outside the enclosed width still count as the held object's.
TOL_SPAN = 0.003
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


def _pairs_in_box(X_WG: np.ndarray, scene: GraspScene, lo: np.ndarray, hi: np.ndarray):
    """(ci, pi, p_G): every (candidate, point) pair with the point inside the box [lo, hi]
    of the candidate's G, candidates X_WG (K, 4, 4); ci sorted, p_G (P, 3) in G.

    The points within the box's bounding ball (one (N, 3) x (3, K) product) are the
    only ones transformed into G: the post-checks see tens of candidates. A long box
    is cut along its longest side into pieces about as long as its second side, so
    the balls stay tight.
    """
    half = 0.5 * (hi - lo)
    longest, second = np.argsort(half)[::-1][:2]
    n = int(np.ceil(half[longest] / max(half[second], 1e-9) - 1e-9))
    if n < 2:
        return _pairs_in_piece(X_WG, scene, lo, hi)
    edges = np.linspace(lo[longest], hi[longest], n + 1)
    pieces = []
    for a, b in zip(edges[:-1], edges[1:]):
        lo_j, hi_j = lo.copy(), hi.copy()
        lo_j[longest], hi_j[longest] = a, b
        pieces.append(_pairs_in_piece(X_WG, scene, lo_j, hi_j))
    ci, pi, p_G = (np.concatenate(v) for v in zip(*pieces))
    _, first = np.unique(ci * len(scene.xyz) + pi, return_index=True)  # sorted by ci
    return ci[first], pi[first], p_G[first]


def _pairs_in_piece(X_WG: np.ndarray, scene: GraspScene, lo: np.ndarray, hi: np.ndarray):
    """``_pairs_in_box`` for one piece, through its bounding ball."""
    R, p = X_WG[:, :3, :3], X_WG[:, :3, 3]
    centre = p + R @ (0.5 * (lo + hi))  # (K, 3)
    r2 = float(np.sum((0.5 * (hi - lo)) ** 2))
    xyz = scene.xyz
    d2 = (np.einsum("ij,ij->i", xyz, xyz)[:, None] - 2.0 * (xyz @ centre.T)
          + np.einsum("ij,ij->i", centre, centre)[None, :])  # (N, K)
    pi, ci = np.nonzero(d2 <= r2 + 1e-9)
    order = np.argsort(ci, kind="stable")
    ci, pi = ci[order], pi[order]
    p_G = np.einsum("kji,kj->ki", R[ci], xyz[pi] - p[ci])
    inside = np.all((p_G >= lo) & (p_G <= hi), axis=1)
    return ci[inside], pi[inside], p_G[inside]


def _group_quantile(values: np.ndarray, group: np.ndarray, n: int, q: float) -> np.ndarray:
    """(n,) the q-quantile (nearest rank) of ``values`` per ``group`` id; NaN for none."""
    out = np.full(n, np.nan)
    if not len(values):
        return out
    order = np.lexsort((values, group))
    g = group[order]
    starts = np.flatnonzero(np.r_[True, g[1:] != g[:-1]])
    counts = np.diff(np.r_[starts, len(g)])
    out[g[starts]] = values[order][starts + np.round(q * (counts - 1)).astype(int)]
    return out


def contact_alignment(X_WG: np.ndarray, scene: GraspScene, config: GraspConfig,
                      gripper: WsgGeometry = WSG_50) -> np.ndarray:
    """(K,) the lower of the two contact bands' |n_Gx| (CONTACT_QUANTILE) for poses X_WG.

    A band is the enclosed points (between the pads, see WsgGeometry.region_G)
    within config.contact_band of the outermost enclosed point on that side;
    0 where a side has no point.
    """
    K = len(X_WG)
    ci, pi, p_G = _pairs_in_box(X_WG, scene, *gripper.region_G(config.opening))
    n_x = np.abs(np.einsum("kj,kj->k", X_WG[ci, :3, 0], scene.normals[pi]))
    x_min, x_max = _segment_minmax(p_G[:, 0], ci, K)
    left = p_G[:, 0] < x_min[ci] + config.contact_band
    right = p_G[:, 0] > x_max[ci] - config.contact_band
    q_l = _group_quantile(n_x[left], ci[left], K, CONTACT_QUANTILE)
    q_r = _group_quantile(n_x[right], ci[right], K, CONTACT_QUANTILE)
    return np.nan_to_num(np.minimum(q_l, q_r), nan=0.0)


def column_profile(X_WG: np.ndarray, scene: GraspScene, config: GraspConfig,
                   gripper: WsgGeometry = WSG_50) -> tuple[np.ndarray, np.ndarray]:
    """(valley, crease), each (K,), for poses X_WG (K, 4, 4): the signs of two objects
    side by side between the fingers, both of which the closing fingers would squeeze.

    The column between the fingers (palm to fingertips, grown by
    config.double_pick_margin across the pads) is cut into VALLEY_BIN slices along the
    closing axis x_G; each slice's top is its point nearest the palm. Over one convex
    object the tops rise then fall, and their normals' x_G component only grows.
    valley: m, how far a slice lies below the highest top on each side of it (an
        empty slice is as deep as the fingertips): a gap between two objects.
    crease: how far the tops' n_x drops below its largest value to the left: where two
        objects touch, the normals of their facing sides point at each other.
    """
    K = len(X_WG)
    lo, hi = gripper.region_G(config.opening)
    lo = np.array([lo[0], gripper.palm_half_extents[1], lo[2] - config.double_pick_margin])
    hi = np.array([hi[0], hi[1], hi[2] + config.double_pick_margin])
    n_bins = int(np.ceil((hi[0] - lo[0]) / VALLEY_BIN))
    ci, pi, p_G = _pairs_in_box(X_WG, scene, lo, hi)
    if n_bins < 3 or not len(ci):
        return np.zeros(K), np.zeros(K)
    slot = ci * n_bins + np.minimum(((p_G[:, 0] - lo[0]) / VALLEY_BIN).astype(int), n_bins - 1)
    order = np.lexsort((p_G[:, 1], slot))  # per slice, the top (smallest y) first
    first = order[np.r_[True, slot[order][1:] != slot[order][:-1]]]
    top = np.full(K * n_bins, hi[1])  # y in G grows from the palm to the fingertips
    n_x = np.full(K * n_bins, np.nan)
    top[slot[first]] = p_G[first, 1]
    n_x[slot[first]] = np.einsum("kj,kj->k", X_WG[ci[first], :3, 0], scene.normals[pi[first]])
    top, n_x = top.reshape(K, n_bins), n_x.reshape(K, n_bins)
    left = np.minimum.accumulate(top, axis=1)
    right = np.minimum.accumulate(top[:, ::-1], axis=1)[:, ::-1]
    sides = np.maximum(left[:, :-2], right[:, 2:])  # the lower of the two sides' highest tops
    valley = np.maximum((top[:, 1:-1] - sides).max(axis=1), 0.0)
    rising = np.fmax.accumulate(np.where(np.isnan(n_x), -np.inf, n_x), axis=1)
    with np.errstate(invalid="ignore"):
        crease = np.nan_to_num(rising[:, :-1] - n_x[:, 1:], nan=0.0, posinf=0.0, neginf=0.0)
    return valley, np.maximum(crease.max(axis=1), 0.0)


def torque_arm(X_WG: np.ndarray, widths: np.ndarray, scene: GraspScene, config: GraspConfig,
               gripper: WsgGeometry = WSG_50) -> tuple[np.ndarray, np.ndarray]:
    """(arm, half_length), each (K,) m: where the held object's middle lies along the pads'
    width axis z_G, and its half-length there, for centred poses X_WG (K, 4, 4).

    The object is the surface within the closing span (|x_G| <= width / 2) and the
    fingers' height (palm to fingertips), found slice by slice (VALLEY_BIN) along z_G
    out to +-ARM_REACH from the pads, as far as the slices stay occupied (one empty
    slice is bridged). Gravity pulls at the middle, so a grasp ``arm`` off it must hold
    a torque about x_G by friction alone: long objects held near an end turn and slip.
    """
    K = len(X_WG)
    lo, hi = gripper.region_G(config.opening)
    n_half = int(round(ARM_REACH / VALLEY_BIN))
    lo = np.array([lo[0], gripper.palm_half_extents[1], -(n_half + 0.5) * VALLEY_BIN])
    hi = np.array([hi[0], hi[1], (n_half + 0.5) * VALLEY_BIN])
    ci, _, p_G = _pairs_in_box(X_WG, scene, lo, hi)
    inside = np.abs(p_G[:, 0]) <= 0.5 * widths[ci] + TOL_SPAN
    ci, p_G = ci[inside], p_G[inside]
    n = 2 * n_half + 1
    occupied = np.zeros((K, n), dtype=bool)
    occupied[ci, np.clip(np.round(p_G[:, 2] / VALLEY_BIN).astype(int) + n_half, 0, n - 1)] = True
    bridged = occupied.copy()  # one empty slice between two occupied ones is bridged
    bridged[:, 1:-1] |= occupied[:, :-2] & occupied[:, 2:]
    # The run of occupied slices through the pads' centre slice, each way.
    up = np.cumprod(bridged[:, n_half:], axis=1).sum(axis=1)
    down = np.cumprod(bridged[:, n_half::-1], axis=1).sum(axis=1)
    z_hi, z_lo = (up - 0.5) * VALLEY_BIN, -(down - 0.5) * VALLEY_BIN
    arm = np.where(up > 0, np.abs(0.5 * (z_hi + z_lo)), 0.0)
    return arm, np.where(up > 0, 0.5 * (z_hi - z_lo), 0.0)


def _post_check(costs: CandidateCosts, index: np.ndarray, scene: GraspScene,
                config: GraspConfig, gripper: WsgGeometry) -> CandidateCosts:
    """Costs with the finite candidates ``index`` that fail a post-check demoted, or
    rejected when config.strict_checks: a hand tilted more than max_hand_tilt (TILTED),
    less than pad_clearance beside what it grasps (TIGHT), the contact check
    (CONTACTS_NOT_ANTIPODAL), the double-pick guard (SECOND_OBJECT) and the torque
    check (OFF_CENTRE), in that order."""
    mark = CandidateCosts.rejected if config.strict_checks else CandidateCosts.demoted
    if len(index):  # the hand's own pose first: no pass over the cloud
        bad = -costs.X_WG[index, 2, 1] < np.cos(config.max_hand_tilt)
        costs = mark(costs, index[bad], CostReason.TILTED)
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
        valley, crease = column_profile(costs.X_WG[index], scene, config, gripper)
        bad = (valley >= config.double_pick_valley) | (crease >= config.double_pick_crease)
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
    order = np.argsort(costs.total, kind="stable")
    ranked, ranked_names = costs.take(order), names[order]
    checked, top_idx = _checked_top(ranked, scene, config, gripper)
    # Re-rank: the post-checks demoted (or, strict, rejected) some of the best candidates.
    order = np.argsort(checked.total, kind="stable")
    ranked, ranked_names = checked.take(order), ranked_names[order]
    top_idx = np.argsort(order)[top_idx]
    status = PlanStatus.OK if len(top_idx) else PlanStatus.NO_GRASP
    log.info("grasp: %d candidates (%s), %d finite, status %s, sample %.1f ms, score %.1f ms",
             len(X), counts, int(costs.finite.sum()), status, 1e3 * (t1 - t0), 1e3 * (t2 - t1))
    return GraspResult(status, ranked, ranked_names, ranked.take(top_idx),
                       ranked_names[top_idx], counts,
                       {"sample": t1 - t0, "score": t2 - t1})
