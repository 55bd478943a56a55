"""The geometry of the post-checks: what lies between and around a hand's pads.

Each function looks at the cloud points inside boxes of the gripper frame G of
K candidate poses at once (``pairs_in_box``) and returns one number per
candidate: how antipodal the contact bands are, whether two objects stand
between the fingers, how far from the held object's middle the pads are.
``scoring`` turns them into its post-checks; ``features`` feeds them to the
learned ranker.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from binpick.grasping.cost import (
    TOL,
    GraspScene,
    _cells_G,
    _frames_GW,
    _points_G,
    _segment_minmax,
)
from binpick.models.gripper import WSG_50, WsgGeometry
from binpick.spec.grasp import GraspConfig

# The contact check reads this quantile of |n_Gx| in each band: the cameras see a
# box's top face far better than its sides, so most band points lie on the top edge.
CONTACT_QUANTILE = 0.9
# m: the closing axis is cut into slices this wide (``column_profile``).
VALLEY_BIN = 0.005
# m: the torque check looks this far along the pads' width axis for the object's ends.
ARM_REACH = 0.16
# m: points this far outside the enclosed width still count as the held object's.
TOL_SPAN = 0.003
# ``ledge_points``: a top face is a point whose normal is within 30 deg of facing the
# palm; this many on a ledge (a patch of about 1.3 cm^2 at the 4 mm voxels) make one.
LEDGE_NORMAL_COS = math.cos(math.radians(30.0))
LEDGE_POINTS = 8

@dataclass(frozen=True)
class HandPairs:
    """Every (candidate, point) pair inside the box [lo, hi] of the candidates' G, found
    once (``pairs_in_box``) so that several smaller boxes are filtered from it instead
    of each querying the whole cloud again (the learned ranker's features)."""

    lo: np.ndarray
    hi: np.ndarray
    ci: np.ndarray
    pi: np.ndarray
    p_G: np.ndarray

    @classmethod
    def find(cls, X_WG: np.ndarray, scene: GraspScene, lo, hi) -> HandPairs:
        lo, hi = np.asarray(lo, float), np.asarray(hi, float)
        return cls(lo, hi, *pairs_in_box(X_WG, scene, lo, hi, per_candidate=True))

    def within(self, lo, hi) -> HandPairs:
        """The pairs inside [lo, hi] (within this box), as pairs of their own: smaller
        boxes filtered from it read fewer pairs."""
        lo, hi = np.asarray(lo, float), np.asarray(hi, float)
        return HandPairs(lo, hi, *self.inside(lo, hi))

    def inside(self, lo: np.ndarray, hi: np.ndarray):
        """(ci, pi, p_G) of the pairs inside [lo, hi], which must lie within this box."""
        if np.any(lo < self.lo - 1e-12) or np.any(hi > self.hi + 1e-12):
            raise ValueError(f"box [{lo}, {hi}] reaches outside the pairs' box "
                             f"[{self.lo}, {self.hi}]")
        # One axis at a time, the most selective first, skipping those where the box spans
        # all of this one's: each test reads only the pairs the ones before it kept (the
        # same pairs, in the same order, as testing all three).
        keep = None
        for axis in np.argsort((hi - lo) / np.maximum(self.hi - self.lo, 1e-12)):
            if lo[axis] <= self.lo[axis] and hi[axis] >= self.hi[axis]:
                continue
            v = self.p_G[:, axis] if keep is None else self.p_G[keep, axis]
            hit = (v >= lo[axis]) & (v <= hi[axis])
            keep = np.flatnonzero(hit) if keep is None else keep[hit]
        if keep is None:
            return self.ci, self.pi, self.p_G
        return self.ci[keep], self.pi[keep], np.take(self.p_G.T, keep, axis=1).T


def pairs_in_box(X_WG: np.ndarray, scene: GraspScene, lo: np.ndarray, hi: np.ndarray,
                 pairs: HandPairs | None = None, per_candidate: bool = False):
    """(ci, pi, p_G): every (candidate, point) pair with the point inside the box [lo, hi]
    of the candidate's G, candidates X_WG (K, 4, 4); sorted by ci, then by the cloud's
    voxel cell (pi is an index of scene.xyz); p_G (P, 3) in G.
    pairs: found before for these candidates in a box holding this one; filtered, not
    queried again (the same pairs, in the same order).
    per_candidate: transform the points by one 3 x 3 product per candidate instead of
    a copy of the frame per pair (several times faster on the long boxes of the learned
    features; the same p_G to rounding, so the post-checks keep the per-pair form).

    The scene's voxel cells are tested first, in G: a point lies in the box only if its
    cell's centroid lies within the cell's radius of it, so only the points of cells
    that pass are transformed and tested exactly.
    """
    if pairs is not None:
        return pairs.inside(lo, hi)
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    cells, K = scene.cells, len(X_WG)
    R, p = X_WG[:, :3, :3], X_WG[:, :3, 3]
    sub = cells.near(p + R @ (0.5 * (lo + hi)),
                     float(np.linalg.norm(0.5 * (hi - lo))) + cells.radius + TOL.prefilter_pad)
    p_GW, X_GW = _frames_GW(R, p)
    p_GK = _cells_G(R, p_GW, cells.p_WK[:, sub])  # (K, 3, S)
    pad = (cells.radii[sub] + np.float32(TOL.prefilter_pad))[None, None, :]
    near = np.all((p_GK >= lo.astype(np.float32)[None, :, None] - pad)
                  & (p_GK <= hi.astype(np.float32)[None, :, None] + pad), axis=1)
    # Pairs come sorted by candidate, each candidate's points in cell order: the order
    # every consumer needs, with no sort of the (often 10^5) pairs.
    ci, pj = cells.pairs(near, np.arange(K), sub)
    p_W = cells.gather_xyz(pj)
    if per_candidate:
        p_G = _points_G_per_candidate(X_WG, ci, p_W)
    else:
        p_G = np.stack(_points_G(X_GW, ci, p_W)[:3])
    x, y, z = p_G
    inside = (x >= lo[0]) & (x <= hi[0])
    inside &= (y >= lo[1]) & (y <= hi[1])
    inside &= (z >= lo[2]) & (z <= hi[2])
    # p_G (P, 3) as the transpose of (3, P) rows: each consumer reads one coordinate.
    return ci[inside], cells.order[pj[inside]], np.compress(inside, p_G, axis=1).T


def _points_G_per_candidate(X_WG: np.ndarray, ci: np.ndarray, p_W: np.ndarray) -> np.ndarray:
    """(3, P) the points p_W (3, P) in the G of their pair's candidate, ci sorted."""
    K = len(X_WG)
    bounds = np.searchsorted(ci, np.arange(K + 1)).tolist()
    p_WoG = p_W - np.repeat(X_WG[:, :3, 3].T, np.bincount(ci, minlength=K), axis=1)
    p_G = np.empty_like(p_W)
    for k in range(K):
        s, e = bounds[k], bounds[k + 1]
        if e > s:
            np.matmul(X_WG[k, :3, :3].T, p_WoG[:, s:e], out=p_G[:, s:e])
    return p_G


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
                      gripper: WsgGeometry = WSG_50, pairs: HandPairs | None = None
                      ) -> np.ndarray:
    """(K,) the lower of the two contact bands' |n_Gx| (CONTACT_QUANTILE) for poses X_WG.

    A band is the enclosed points (between the pads, see WsgGeometry.region_G)
    within config.contact_band of the outermost enclosed point on that side;
    0 where a side has no point.
    """
    K = len(X_WG)
    ci, pi, p_G = pairs_in_box(X_WG, scene, *gripper.region_G(config.opening), pairs)
    n_x = np.abs(np.einsum("kj,kj->k", X_WG[ci, :3, 0], scene.normals[pi]))
    x_min, x_max = _segment_minmax(p_G[:, 0], ci, K)
    left = p_G[:, 0] < x_min[ci] + config.contact_band
    right = p_G[:, 0] > x_max[ci] - config.contact_band
    q_l = _group_quantile(n_x[left], ci[left], K, CONTACT_QUANTILE)
    q_r = _group_quantile(n_x[right], ci[right], K, CONTACT_QUANTILE)
    return np.nan_to_num(np.minimum(q_l, q_r), nan=0.0)


def column_box(config: GraspConfig, gripper: WsgGeometry = WSG_50
               ) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi) in G of the column the double-pick guard reads (``column_profile``,
    ``ledge_points``): between the fingers, palm to fingertips, the pads' width grown by
    config.double_pick_margin."""
    lo, hi = gripper.region_G(config.opening)
    return (np.array([lo[0], gripper.palm_half_extents[1], lo[2] - config.double_pick_margin]),
            np.array([hi[0], hi[1], hi[2] + config.double_pick_margin]))


def column_profile(X_WG: np.ndarray, scene: GraspScene, config: GraspConfig,
                   gripper: WsgGeometry = WSG_50, pairs: HandPairs | None = None
                   ) -> tuple[np.ndarray, np.ndarray]:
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
    lo, hi = column_box(config, gripper)
    n_bins = int(np.ceil((hi[0] - lo[0]) / VALLEY_BIN))
    ci, pi, p_G = pairs_in_box(X_WG, scene, lo, hi, pairs)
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


def ledge_points(X_WG: np.ndarray, widths: np.ndarray, scene: GraspScene, config: GraspConfig,
                 gripper: WsgGeometry = WSG_50, pairs: HandPairs | None = None) -> np.ndarray:
    """(K,) for centred poses X_WG (K, 4, 4) and their enclosed widths (K,): the top-face
    points within the enclosed width, between the palm and the fingertips, that lie at
    least config.double_pick_ledge below the highest point there. Such a ledge is the top of
    what the pads would hold with something standing on it, inside the grip: the lift
    carries both (most double picks at the station, where placed objects land on the
    target pile). One object's top face is the highest thing over its grip.

    The column is ``column_box``'s; a top face's normal is within 30 deg of -y_G.
    """
    K = len(X_WG)
    ci, pi, p_G = pairs_in_box(X_WG, scene, *column_box(config, gripper), pairs)
    within = np.abs(p_G[:, 0]) <= 0.5 * np.asarray(widths, float)[ci] + TOL_SPAN
    ci, pi, y = ci[within], pi[within], p_G[within, 1]
    y_top = np.full(K, np.inf)  # y in G grows from the palm to the fingertips
    np.minimum.at(y_top, ci, y)
    n_y = np.einsum("kj,kj->k", X_WG[ci, :3, 1], scene.normals[pi])
    ledge = (n_y <= -LEDGE_NORMAL_COS) & (y >= y_top[ci] + config.double_pick_ledge)
    return np.bincount(ci[ledge], minlength=K)


def torque_arm(X_WG: np.ndarray, widths: np.ndarray, scene: GraspScene, config: GraspConfig,
               gripper: WsgGeometry = WSG_50, pairs: HandPairs | None = None
               ) -> tuple[np.ndarray, np.ndarray]:
    """(arm, half_length), each (K,) m: where the held object's middle lies along the pads'
    width axis z_G, and its half-length there, for centred poses X_WG (K, 4, 4) (the
    object as ``held_span`` finds it). Gravity pulls at the middle, so a grasp ``arm``
    off it must hold a torque about x_G by friction alone: long objects held near an end
    turn and slip.
    """
    z_lo, z_hi = held_span(X_WG, widths, scene, config, gripper, pairs)
    return np.abs(0.5 * (z_hi + z_lo)), 0.5 * (z_hi - z_lo)


def held_span(X_WG: np.ndarray, widths: np.ndarray, scene: GraspScene, config: GraspConfig,
              gripper: WsgGeometry = WSG_50, pairs: HandPairs | None = None
              ) -> tuple[np.ndarray, np.ndarray]:
    """(z_lo, z_hi), each (K,) m: how far the held object reaches each way along the pads'
    width axis z_G, for centred poses X_WG (K, 4, 4); 0 and 0 where nothing is held.

    The object is the surface within the closing span (|x_G| <= width / 2) and the
    fingers' height (palm to fingertips), found slice by slice (VALLEY_BIN) along z_G
    out to +-ARM_REACH from the pads, as far as the slices stay occupied (one empty
    slice is bridged).
    """
    K = len(X_WG)
    lo, hi = gripper.region_G(config.opening)
    n_half = int(round(ARM_REACH / VALLEY_BIN))
    lo = np.array([lo[0], gripper.palm_half_extents[1], -(n_half + 0.5) * VALLEY_BIN])
    hi = np.array([hi[0], hi[1], (n_half + 0.5) * VALLEY_BIN])
    ci, _, p_G = pairs_in_box(X_WG, scene, lo, hi, pairs)
    inside = np.abs(p_G[:, 0]) <= 0.5 * widths[ci] + TOL_SPAN
    ci, z = ci[inside], p_G[:, 2][inside]
    n = 2 * n_half + 1
    occupied = np.zeros((K, n), dtype=bool)
    occupied.reshape(-1)[ci * n + np.clip(np.round(z / VALLEY_BIN).astype(int) + n_half,
                                          0, n - 1)] = True
    bridged = occupied.copy()  # one empty slice between two occupied ones is bridged
    bridged[:, 1:-1] |= occupied[:, :-2] & occupied[:, 2:]
    # The run of occupied slices through the pads' centre slice, each way.
    up = np.cumprod(bridged[:, n_half:], axis=1).sum(axis=1)
    down = np.cumprod(bridged[:, n_half::-1], axis=1).sum(axis=1)
    held = up > 0
    return (np.where(held, -(down - 0.5) * VALLEY_BIN, 0.0),
            np.where(held, (up - 0.5) * VALLEY_BIN, 0.0))


def on_wide_face(X_WG: np.ndarray, widths: np.ndarray, scene: GraspScene, config: GraspConfig,
                 gripper: WsgGeometry = WSG_50) -> np.ndarray:
    """(K,) the share of what each centred pose X_WG (K, 4, 4) holds, of the points facing
    its palm (normals within 30 deg of -y_G) within the closing span (|x_G| <= width / 2)
    between the palm and the fingertips, that lies on a face wider than the open pads
    every way (``GraspScene.wide_faces``); 0 where none faces the palm."""
    K = len(X_WG)
    wide = scene.wide_faces(gripper.pad_width(config.opening))
    if not wide.any():
        return np.zeros(K)
    lo, hi = gripper.region_G(config.opening)
    lo = np.array([lo[0], gripper.palm_half_extents[1], lo[2]])
    ci, pi, p_G = pairs_in_box(X_WG, scene, lo, hi)
    n_y = np.einsum("kj,kj->k", X_WG[ci, :3, 1], scene.normals[pi])
    keep = (np.abs(p_G[:, 0]) <= 0.5 * widths[ci] + TOL_SPAN) & (n_y <= -LEDGE_NORMAL_COS)
    ci, pi = ci[keep], pi[keep]
    facing = np.bincount(ci, minlength=K)
    on_wide = np.bincount(ci, weights=wide[pi], minlength=K)
    return np.where(facing > 0, on_wide / np.maximum(facing, 1), 0.0)
