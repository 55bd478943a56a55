"""Where a push goes: the stroke both rigs (the iiwa and the floating gripper) execute.

When a bin still holds points but no grasp is feasible or reachable, the
closed hand is lowered beside the cluster on the side away from the bin
centre and swept toward the centre: objects pressed against a wall or a
corner come free, and a pile that hides every grasp spreads out. Only the
cloud is read, never object poses.

Behind a small object a few centimetres from a wall there is often no room:
the upright palm (5 cm deep along the stroke, 15 cm across, 8 cm above the
fingertips, so inside the bin) must clear the wall, which keeps the fingers
3 cm from it. When no stroke from beside the cluster qualifies, a top stroke
presses the closed fingertips onto the highest point under them and sweeps
from there: a sphere, a can or an ellipsoid lying by the wall rolls out under
them (about half the sweep), where the hand fits beside it.

A face wider than the open hand that lies above the floor is a roof: a flat
cracker box resting on lower boxes hides them, and strokes at the floor only
shove what is under it. Given the cloud's normals, such a face is pushed first,
from beside its edge with the fingertips just below its top, far enough to slide
it half its width off what carries it.

In a corner the palm is what does not fit: 15 cm across the stroke, it keeps
a stroke's fingers 7.8 cm from the wall beside it, so a small object there can
only be swept at its end. A hand rolled about the stroke (PUSH_ROLL), its palm
leaning away from that wall, brings the fingers within 3 cm of it; rolled
strokes are tried where no upright one from beside the cluster qualifies, and
top strokes compete upright and rolled.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from scipy.spatial import cKDTree

from binpick.grasping.boxes import BoxSet, bin_boxes, rigid_set_overlap
from binpick.grasping.faces import wide_face_labels
from binpick.models.bins import BinGeometry
from binpick.models.gripper import WSG_50, WsgGeometry

# m: how far behind the cluster's median a push starts (then closer, then farther).
PUSH_OFFSET = 0.06
# m: the fingertips' height above the bin floor during a push.
PUSH_HEIGHT = 0.015
# m: a cluster centre closer than this to the bin centre has no "away" side; one is drawn.
CENTRED = 0.02
# m: the closed hand's boxes are grown by this in the push's wall and landing tests.
PUSH_HAND_MARGIN = 0.005
# Cloud points a push may start behind, besides the cloud's median: this many spread
# over the cloud, and as many drawn at random.
PUSH_TARGETS = 12
# A stroke must sweep through this many cloud points (in xy) to move anything.
PUSH_MIN_POINTS = 20
# m: a top stroke's fingertips start this far below the highest cloud point under them.
TOP_PRESS = 0.004
# Cloud points under the closed fingertips for a top stroke to stand on something.
TOP_MIN_POINTS = 5
# m: cloud points this far above a top stroke's contact may not be inside the hand.
TOP_CLEARANCE = 0.002
# m: a push target this close to a wall lies by it: strokes along which its distance to
# the nearest wall grows (at LEAVE_WALL_COS a metre or faster) come first. The palm's
# half-width: nearer, no upright hand fits between the target and the wall.
NEAR_WALL = 0.08
LEAVE_WALL_COS = 0.5
WALL_PROBE = 0.04  # m: the step along a stroke over which that growth is measured
WALL_NEIGHBOURHOOD = 0.05  # m: the cloud around a target that must leave the walls
# rad: how far a rolled stroke's hand leans about the sweep direction: the palm (8-11 cm
# above the fingertips) moves 4 cm sideways and the closed fingers' outer corner dips
# 7 mm, still above the floor at PUSH_HEIGHT.
PUSH_ROLL = math.radians(25.0)
# m: a wide face whose top lies this far above the floor rests on something (a box lying
# flat on the floor shows its top at its thickness, 6 cm for the cracker box).
ROOF_HEIGHT = 0.075
# m: a roof is pushed at its side this far below its top.
ROOF_DEPTH = 0.015
# m: a roof stroke's fingertips start this far before the face's near edge.
ROOF_BACK = (0.03, 0.05)
# A face whose normal is farther than this from vertical is no roof (its side has no
# one height to push at).
ROOF_LEVEL_COS = math.cos(math.radians(20.0))


@dataclass(frozen=True)
class PushStroke:
    """A straight sweep of the closed fingertips, in W.

    p_start_W: (3,) m, the fingertips' point where the sweep starts: PUSH_HEIGHT above
        the floor, or pressed onto the top of what it rolls (``on_top``).
    direction_W: (3,) horizontal unit vector of the sweep. distance: m.
    roll: rad, the hand turned about the sweep direction (0: upright; +-PUSH_ROLL leans
        the palm to one side, away from a wall).
    """

    p_start_W: np.ndarray
    direction_W: np.ndarray
    distance: float
    on_top: bool = False
    roll: float = 0.0
    roof: bool = False

    @property
    def kind(self) -> str:
        """"top" for a top stroke, "beside" for one from beside the cluster, "roof" for
        one at the side of a raised wide face; "rolled top" or "rolled beside" for a
        rolled hand."""
        if self.roof:
            return "roof"
        return ("rolled " if self.roll else "") + ("top" if self.on_top else "beside")

    @property
    def p_end_W(self) -> np.ndarray:
        return self.p_start_W + self.distance * self.direction_W

    def X_WG(self, p_tip_W: np.ndarray) -> RigidTransform:
        """The top-down hand whose fingertips are at ``p_tip_W``, its closed fingers
        sweeping broadside (the closing axis x_G across the stroke)."""
        R_WG = hand_rotations(np.asarray(self.direction_W, float)[None],
                              np.array([self.roll]))[0]
        p_WG = np.asarray(p_tip_W, float) - WSG_50.fingertip_y * R_WG[:, 1]
        return RigidTransform(RotationMatrix(R_WG), p_WG)


def hand_rotations(d_W: np.ndarray, roll: np.ndarray | None = None) -> np.ndarray:
    """(S, 3, 3) R_WG of pushing hands sweeping along horizontal unit vectors d_W (S, 3):
    x_G across the sweep, y_G straight down (the ``top_down`` hand at yaw atan2(d) + 90
    deg), z_G = -d; then turned by ``roll`` (S,) rad about the sweep direction."""
    x = np.c_[-d_W[:, 1], d_W[:, 0], np.zeros(len(d_W))]
    y = np.broadcast_to([0.0, 0.0, -1.0], x.shape)
    if roll is not None:
        c, s = np.cos(roll)[:, None], np.sin(roll)[:, None]
        x, y = c * x + s * y, c * y - s * x  # a turn about z_G = -d
    return np.stack([x, y, np.cross(x, y)], axis=2)


def top_down(p_W: np.ndarray, yaw: float) -> RigidTransform:
    """X_WG with y_G straight down and x_G (the closing axis) at ``yaw`` in the xy plane."""
    return RigidTransform(RollPitchYaw(-math.pi / 2, 0.0, yaw), np.asarray(p_W, float))


def push_stroke(xyz_W: np.ndarray, bin_: BinGeometry, distance: float,
                rng: np.random.Generator, gripper: WsgGeometry = WSG_50,
                roofs: tuple[np.ndarray, float] | None = None) -> PushStroke | None:
    """The best push toward ``bin_``'s centre for the cloud ``xyz_W`` (N, 3) in that bin
    (``push_strokes``' first), or None. A roof stroke, when there is one, is the best: the
    floor strokes are then not searched, nor their random targets drawn from ``rng``."""
    if roofs is not None and len(xyz_W):
        roof = roof_strokes(xyz_W, *roofs, bin_, distance, gripper)
        if roof:
            return roof[0]
    strokes = _floor_strokes(xyz_W, bin_, distance, rng, gripper, 1)
    return strokes[0] if strokes else None


def push_strokes(xyz_W: np.ndarray, bin_: BinGeometry, distance: float,
                 rng: np.random.Generator, gripper: WsgGeometry = WSG_50,
                 count: int = 1,
                 roofs: tuple[np.ndarray, float] | None = None) -> list[PushStroke]:
    """Up to ``count`` pushes toward ``bin_``'s centre for the cloud ``xyz_W`` (N, 3) in
    that bin (after up to ``count`` roof strokes, given ``roofs``), best first, each of
    its own sweep direction, roll or kind (a robot that cannot reach one tries the
    next); [] when none qualifies.

    roofs: (normals_W (N, 3), width m): first up to ``count`` strokes that push the faces
    wider than ``width`` lying above the floor (``roof_strokes``), then the others (so
    a robot that reaches no roof stroke still has those).

    Candidate strokes, in order of preference: for each of ``push_targets``, straight
    at the centre from beside the target on the side away from it, then turned by
    +-45 deg, then along the bin's axes that lead toward the centre; each starts
    PUSH_OFFSET behind the target, or closer, or farther, or shifted sideways. Of
    those whose closed hand, grown by PUSH_HAND_MARGIN, stays clear of the bin's
    floor and walls at the start, halfway and at the end (the grasp planner's box
    test) and lands on no cloud point, the ones whose fingers sweep through the most
    cloud points come first (the first listed, on a tie); a stroke must sweep
    PUSH_MIN_POINTS. ``rng`` draws the random targets, and the side when a target is
    centred. After those, the same strokes with the hand rolled by +-PUSH_ROLL; then the
    same sweeps as top strokes (``top_strokes``), upright and rolled together. All that
    first for the strokes that take their target off the wall it lies by (NEAR_WALL),
    then for the rest.
    """
    first: dict[tuple, PushStroke] = {}
    if roofs is not None and len(xyz_W):
        for stroke in roof_strokes(xyz_W, *roofs, bin_, distance, gripper):
            key = tuple(np.round(stroke.direction_W, 3))
            if key not in first and len(first) < count:
                first[key] = stroke
    return list(first.values()) + _floor_strokes(xyz_W, bin_, distance, rng, gripper, count)


def _floor_strokes(xyz_W: np.ndarray, bin_: BinGeometry, distance: float,
                   rng: np.random.Generator, gripper: WsgGeometry,
                   count: int) -> list[PushStroke]:
    """Up to ``count`` of ``push_strokes``' strokes from beside or on top of the cloud."""
    found: dict[tuple, PushStroke] = {}
    p_B = bin_.to_bin_frame(xyz_W)[:, :2] if len(xyz_W) else np.zeros((1, 2))
    beside, on = [], []  # (start, direction, leaves the target's wall)
    for c in push_targets(p_B, rng):
        away = c if np.linalg.norm(c) > CENTRED else rng.normal(size=2)
        away = away / np.linalg.norm(away)
        near = p_B[np.linalg.norm(p_B - c, axis=1) <= WALL_NEIGHBOURHOOD]
        for d in _directions(-away):
            side = np.array([-d[1], d[0]])
            leaves = _leaves_walls(np.vstack([c, near]), d, bin_)
            for back in (PUSH_OFFSET, 0.5 * PUSH_OFFSET, 1.5 * PUSH_OFFSET):
                for shift in (0.0, -0.04, 0.04, -0.08, 0.08):
                    beside.append((c - back * d + shift * side, d, leaves))
            for shift in (0.0, -0.02, 0.02):
                on.append((c + shift * side, d, leaves))
    upright, rolled = (0.0,), (PUSH_ROLL, -PUSH_ROLL)
    classes = ((False, upright), (False, rolled), (True, upright + rolled))
    R_WB = bin_.X_WB.rotation()
    # Strokes that take their target off the wall it lies by first: one along that wall
    # only slides it there (as the only stroke left, it may still free something).
    for leaving, (top, rolls) in [(x, c) for x in (True, False) for c in classes]:
        strokes = [(p, d) for p, d, leaves in (on if top else beside) if leaves == leaving]
        if not strokes:
            continue
        starts = np.array([p for p, _ in strokes for _ in rolls])
        dirs = np.array([d for _, d in strokes for _ in rolls])
        roll = np.tile(rolls, len(strokes))
        if top:
            heights, swept = top_strokes(starts, dirs, distance, bin_, xyz_W, gripper, roll)
        else:
            heights = np.full(len(starts), PUSH_HEIGHT)
            swept = _swept(starts, dirs, distance, bin_, p_B, xyz_W, gripper, roll)
        for k in np.argsort(-swept, kind="stable"):
            if swept[k] < PUSH_MIN_POINTS or len(found) >= count:
                break
            key = (top, float(np.sign(roll[k])), *np.round(dirs[k], 3))
            if key not in found:
                found[key] = PushStroke(
                    np.asarray(bin_.X_WB.multiply(np.r_[starts[k], heights[k]]), float),
                    np.asarray(R_WB.multiply(np.r_[dirs[k], 0.0]), float), float(distance),
                    top, float(roll[k]))
        if len(found) >= count:
            break
    return list(found.values())


def roof_strokes(xyz_W: np.ndarray, normals_W: np.ndarray, width: float, bin_: BinGeometry,
                 distance: float, gripper: WsgGeometry = WSG_50) -> list[PushStroke]:
    """Upright strokes at the side of each roof of the cloud xyz_W (N, 3) with normals_W
    (N, 3): a face wider than ``width`` m (``faces.wide_face_labels``), within 20 deg of
    level, whose median height above the floor is ROOF_HEIGHT or more. Each sweeps from
    ROOF_BACK before the face's near edge, the fingertips ROOF_DEPTH below its top,
    in eight directions 45 deg apart (toward the bin centre first), by the back offset
    plus half the face's extent along it, or plus a quarter, or ``distance`` if longer,
    shifted 0 or +-4 cm across. Strokes whose hand meets the bin or lands on a
    cloud point, or that sweep fewer than PUSH_MIN_POINTS of the face, are dropped; the
    rest are sorted by the face points they sweep, most first."""
    labels = wide_face_labels(xyz_W, normals_W, width)
    if labels.max(initial=-1) < 0:
        return []
    p_B = bin_.to_bin_frame(xyz_W)
    n_B = normals_W @ bin_.X_WB.rotation().matrix()
    starts, dirs, heights, dists, faces = [], [], [], [], []
    for face in range(int(labels.max()) + 1):
        on = labels == face
        z = float(np.median(p_B[on, 2]))
        if z < ROOF_HEIGHT or abs(float(np.median(n_B[on, 2]))) < ROOF_LEVEL_COS:
            continue
        pts = p_B[on, :2]
        centre = pts.mean(axis=0)
        toward = -centre / np.linalg.norm(centre) if np.linalg.norm(centre) > CENTRED \
            else np.array([1.0, 0.0])
        # A roof lies by a wall as often as not: every way off it competes (toward the
        # centre first on a tie), each also cut shorter where the full sweep meets a wall.
        for turn in np.radians([0, 45, -45, 90, -90, 135, -135, 180]):
            c, s_ = math.cos(turn), math.sin(turn)
            d = np.array([c * toward[0] - s_ * toward[1], s_ * toward[0] + c * toward[1]])
            side = np.array([-d[1], d[0]])
            a = (pts - centre) @ d
            full = 0.5 * float(a.max() - a.min())
            for back in ROOF_BACK:
                for shift in (0.0, -0.04, 0.04):
                    for length in (back + full, back + 0.5 * full):
                        starts.append(centre + (a.min() - back) * d + shift * side)
                        dirs.append(d)
                        heights.append(z - ROOF_DEPTH)
                        dists.append(max(distance, length))
                        faces.append(face)
    if not starts:
        return []
    starts, dirs = np.array(starts), np.array(dirs)
    heights, dists, faces = np.array(heights), np.array(dists), np.array(faces)
    along, across = _stroke_coordinates(p_B[:, :2], starts, dirs)
    mine = labels[None, :] == faces[:, None]
    swept = (mine & (along > 0) & (along < dists[:, None])
             & (np.abs(across) < _reach(gripper))).sum(axis=1)
    roll = np.zeros(len(starts))
    hit = swept < PUSH_MIN_POINTS
    hit |= _hits(starts, heights, dirs, roll, dists, bin_, xyz_W, ~hit, gripper)
    R_WB = bin_.X_WB.rotation()
    return [PushStroke(np.asarray(bin_.X_WB.multiply(np.r_[starts[k], heights[k]]), float),
                       np.asarray(R_WB.multiply(np.r_[dirs[k], 0.0]), float), float(dists[k]),
                       roof=True)
            for k in np.argsort(-swept, kind="stable") if not hit[k]]


def _leaves_walls(p_B: np.ndarray, d_B: np.ndarray, bin_: BinGeometry) -> bool:
    """Does a sweep along d_B (2,) take the bin-frame points p_B (M, 2) (a target and the
    cloud around it) off the walls they lie by: True if none is within NEAR_WALL, else if
    their least distance to a wall grows at LEAVE_WALL_COS a metre or faster along d_B
    (by a corner, or an object's end by a second wall, only a stroke out of the corner
    does)."""
    half = bin_.inner_half[:2]

    def gap(p):
        return float(np.min(np.c_[half - p, half + p]))

    now = gap(p_B)
    return now >= NEAR_WALL or gap(p_B + WALL_PROBE * d_B) >= now + LEAVE_WALL_COS * WALL_PROBE


def push_targets(p_B: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """(K, 2) bin-frame xy points a push may start behind: the cloud's median, then
    PUSH_TARGETS cloud points spread over it (farthest-point order from the median, so
    every cluster gets one), then PUSH_TARGETS random ones."""
    median = np.median(p_B, axis=0)
    spread = []
    gap = np.linalg.norm(p_B - median, axis=1)
    for _ in range(min(PUSH_TARGETS, len(p_B))):
        k = int(np.argmax(gap))
        spread.append(p_B[k])
        gap = np.minimum(gap, np.linalg.norm(p_B - p_B[k], axis=1))
    picks = rng.choice(len(p_B), size=min(PUSH_TARGETS, len(p_B)), replace=False)
    return np.vstack([median[None], np.reshape(spread, (-1, 2)), p_B[picks]])


def _directions(toward: np.ndarray) -> list[np.ndarray]:
    """Unit sweep directions in the bin frame: ``toward``, it turned by +-45 deg, then the
    bin's axes with a component along it."""
    turn = lambda a: np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]]) @ toward  # noqa: E731
    axes = [a for a in (np.array(v, float) for v in ((1, 0), (-1, 0), (0, 1), (0, -1)))
            if a @ toward > 0.2]
    return [toward, turn(math.pi / 4), turn(-math.pi / 4)] + sorted(axes, key=lambda a: -a @ toward)


def _swept(starts_B: np.ndarray, dirs_B: np.ndarray, distance: float, bin_: BinGeometry,
           p_B: np.ndarray, xyz_W: np.ndarray, gripper: WsgGeometry,
           roll: np.ndarray) -> np.ndarray:
    """(S,) cloud points in the corridor the closed fingers sweep, per stroke (bin-frame xy
    starts and directions, the hand rolled by ``roll`` (S,) rad); 0 for a stroke that
    sweeps fewer than PUSH_MIN_POINTS, or whose hand meets the bin at the start, halfway
    or at the end, or lands on a cloud point."""
    along, across = _stroke_coordinates(p_B, starts_B, dirs_B)
    swept = ((along > 0) & (along < distance) & (np.abs(across) < _reach(gripper))).sum(axis=1)
    hit = swept < PUSH_MIN_POINTS  # too few points to matter: not tested further
    hit |= _hits(starts_B, np.full(len(starts_B), PUSH_HEIGHT), dirs_B, roll, distance, bin_,
                 xyz_W, ~hit, gripper)
    return np.where(hit, 0, swept)


def top_strokes(starts_B: np.ndarray, dirs_B: np.ndarray, distance: float, bin_: BinGeometry,
                xyz_W: np.ndarray, gripper: WsgGeometry = WSG_50,
                roll: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Top strokes from bin-frame xy starts along dirs (S, 2), the hand rolled by ``roll``
    (S,) rad (None: upright): the closed fingertips
    pressed TOP_PRESS below the highest cloud point under them. Returns (S,) fingertip
    heights above the floor and (S,) cloud points in the corridor the fingers sweep
    (from under them on), 0 for a stroke with fewer than TOP_MIN_POINTS under the
    fingertips, whose hand meets the bin at the start, halfway or at the end, or holds a
    cloud point more than TOP_CLEARANCE above the contact."""
    S = len(starts_B)
    roll = np.zeros(S) if roll is None else np.asarray(roll, float)
    if not len(xyz_W):
        return np.full(S, PUSH_HEIGHT), np.zeros(S, int)
    p_B = bin_.to_bin_frame(xyz_W)
    along, across = _stroke_coordinates(p_B[:, :2], starts_B, dirs_B)
    within = np.abs(across) < _reach(gripper)
    under = (np.abs(along) <= 0.5 * gripper.finger_size[2]) & within
    top = np.where(under, p_B[None, :, 2], -np.inf).max(axis=1)
    heights = top - TOP_PRESS
    swept = ((along >= -0.5 * gripper.finger_size[2]) & (along < distance) & within).sum(axis=1)
    hit = (under.sum(axis=1) < TOP_MIN_POINTS) | (swept < PUSH_MIN_POINTS)
    # Only the strokes still in play are tested, so their heights are finite.
    hit |= _hits(starts_B, heights, dirs_B, roll, distance, bin_, xyz_W, ~hit, gripper,
                 (p_B[:, 2], top + TOP_CLEARANCE))
    return heights, np.where(hit, 0, swept)


def _reach(gripper: WsgGeometry) -> float:
    """m, |x| in G of the closed fingers' outer faces: half the width a stroke sweeps."""
    return gripper.finger_x_closed + 0.5 * gripper.finger_size[0]


def _stroke_coordinates(p_B: np.ndarray, starts_B: np.ndarray,
                        dirs_B: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(S, N) coordinates of bin-frame xy points p_B (N, 2) along and across each stroke,
    from its start."""
    normals = dirs_B[:, ::-1] * [-1.0, 1.0]
    along = p_B @ dirs_B.T - np.einsum("sj,sj->s", starts_B, dirs_B)
    across = p_B @ normals.T - np.einsum("sj,sj->s", starts_B, normals)
    return along.T, across.T


def _hits(starts_B: np.ndarray, heights: np.ndarray, dirs_B: np.ndarray, roll: np.ndarray,
          distance, bin_: BinGeometry, xyz_W: np.ndarray, test: np.ndarray,
          gripper: WsgGeometry,
          pressed: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """(S,) bool, for the strokes ``test`` selects: does the closed hand, rolled by ``roll``
    (S,) rad and grown by PUSH_HAND_MARGIN, with its fingertips ``heights`` (S,) above
    the floor, meet the bin
    at the start, halfway or at the end, or hold a cloud point at the start? A top
    stroke's hand may hold the points it presses; ``distance``: m, one for all strokes
    or (S,) each its own. ``pressed`` is (z_B (N,), the cloud's
    heights above the floor; z_free (S,)), and only points above z_free count."""
    S = len(starts_B)
    hit = np.zeros(S, bool)
    live = np.flatnonzero(test)
    if not live.size:
        return hit
    centres_G, half = gripper.boxes_G(0.0, PUSH_HAND_MARGIN)
    env = BoxSet.of(bin_boxes([bin_]))
    R_WB = bin_.X_WB.rotation().matrix()
    d_W = np.c_[dirs_B[live], np.zeros(live.size)] @ R_WB.T
    # The hand's orientation is the stroke's; only its position moves along the sweep.
    R = hand_rotations(d_W, roll[live])
    p_off_W = -gripper.fingertip_y * R[:, :, 1]  # G from its fingertips, in W
    # G at the start, halfway and at the end of each stroke, in W.
    dist = np.broadcast_to(np.asarray(distance, float), (S,))[live, None]
    p_WG = [np.c_[starts_B[live] + f * dist * dirs_B[live], heights[live]] @ R_WB.T
            + bin_.X_WB.translation() + p_off_W for f in (0.0, 0.5, 1.0)]
    clash = np.zeros(live.size, bool)
    for p in p_WG:
        c_W = p[:, None] + np.einsum("sij,bj->sbi", R, centres_G)
        clash |= rigid_set_overlap(c_W, R, half, env).any(axis=1)
    # The hand must come down beside the pile, or on the top it presses, not into it
    # (tested last: a pass over the cloud per stroke, for the strokes still clear).
    clear = np.flatnonzero(~clash)
    if clear.size and len(xyz_W):
        # Only the points within the boxes' bounding sphere can be inside the hand.
        lo, hi = (centres_G - half).min(axis=0), (centres_G + half).max(axis=0)
        c_W = p_WG[0][clear] + R[clear] @ (0.5 * (lo + hi))
        near = cKDTree(xyz_W).query_ball_point(c_W, 0.5 * float(np.linalg.norm(hi - lo)))
        si = np.repeat(np.arange(clear.size), [len(n) for n in near])
        pi = np.concatenate([np.asarray(n, int) for n in near])
        p_G = np.einsum("kji,kj->ki", R[clear][si], xyz_W[pi] - p_WG[0][clear][si])
        inside = np.all(np.abs(p_G[:, None] - centres_G) <= half, axis=2).any(axis=1)
        if pressed is not None:
            z_B, z_free = pressed
            inside &= z_B[pi] > z_free[live[clear]][si]
        clash[clear[np.unique(si[inside])]] = True
    hit[live] = clash
    return hit
