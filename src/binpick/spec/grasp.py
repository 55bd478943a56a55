"""GraspConfig: the scenario's ``grasp`` section (weights, sampler counts, tolerances).

Angles are radians in code (YAML may write ``!Rpy``-style degrees only where
the loader supports it; plain numbers here are radians). Lengths are metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from binpick.errors import ScenarioError
from binpick.spec.checks import MAX_SIZE, finite, int_at_least, nonneg, positive

SAMPLERS = ("antipodal", "raycast", "curvature", "extent")
# Samplers the default runs first; the others are its fallback (``fallback_samplers``).
PRIMARY_SAMPLERS = ("antipodal", "raycast", "curvature")
RANKERS = ("geometric", "learned")


@dataclass(frozen=True)
class GraspConfig:
    """How grasp candidates are sampled and scored.

    alpha: weight of the hand-vertical term alpha * R_WG[2, 1] (rewards G's y pointing down).
    opening: m, finger separation (2 x the per-finger travel, not the pad-to-pad width)
        commanded while approaching; at most the gripper's max separation, which the
        grasping layer checks (``validate(max_separation=...)``). The default, 0.107 m,
        is 3 mm under the WSG 50's 0.11 m (tests/test_grasp_gripper.py ties the two).
    pregrasp_distance: m, back-off along -y of G for the pre-grasp pose, which must be free.
    min_points: fewest cloud points between the fingers for a finite cost. At the
        default 5 mm voxels, 15 points is about 4 cm^2 of seen surface: fewer is a
        sliver or a few noisy returns (with depth noise on, grasps on a median of 5
        stray points were the misses), not something the pads can hold.
    collision_margin: m, inflates every gripper box in the collision tests: room for the
        rig's tracking error and for surfaces the cameras saw a little off.
    samplers: which samplers ``plan_grasp`` runs, by name (antipodal, raycast, curvature,
        extent).
    fallback_samplers: samplers ``plan_grasp`` runs only when those of ``samplers`` give
        no feasible hand at all. The default, extent, reaches elongated objects lying by
        a wall; as one of the first samplers it also proposed grasps across the width of
        boxes the others had already found better grasps on, and lost 6 points of grasp
        success on the ycb clutter row (README, "Clutter removal").
    max_approach_angle: rad, samplers drop hands whose approach (G's y) is farther than this
        from straight down (-z of W), as grasp pose detection filters approach directions;
        pi keeps every hand.
    antipodal_samples: seed points of the antipodal heuristic.
    antipodal_rotations: hand orientations swept about each seed's normal.
    max_roll: rad, the sweep spans [-max_roll, max_roll] about the most vertical hand.
    contact_inset: m, how far inside the finger pad the seed point is placed (along x).
    raycast_samples: rays cast (one per random seed point).
    raycast_rotations: hand orientations per accepted pair, swept like the antipodal sampler.
    friction_cone_angle: rad, half-angle a pair's normals may deviate from the grasp line.
    voxel_size: m, the ray-cast occupancy grid's cell size.
    curvature_samples: seed points of the curvature (Darboux-frame) sampler.
    curvature_neighbours: neighbours per seed for the local frame.
    curvature_rotations: hand rotations about the curvature axis per seed.
    curvature_depths: approach depths per seed.
    curvature_depth_min, curvature_depth_max: m, how far the fingertips reach past the
        seed point along the approach; depths are spread evenly over this range.
    extent_samples: seed points of the extent sampler (top-down hands closing along the
        horizontal principal axes of the cloud within extent_radius (m, in xy) of the
        seed, at most extent_neighbours points).
    extent_depths, extent_depth_min, extent_depth_max: how far (m) the fingertips reach
        below the top of that neighbourhood, spread like the curvature depths.
    contact_check: after scoring, reject every feasible candidate whose two contact
        bands (the enclosed points within contact_band of each pad) are not antipodal:
        |n_Gx| (its 90th percentile) on either side below cos(contact_angle). The
        antipodal term sums over every enclosed point, so a hand closing diagonally
        across a box's corner can outscore a square grasp; such grasps slip in physics.
        On by default since rounds push instead of stopping when no grasp is left
        (README, "Clutter removal").
    contact_band: m, depth of each contact band along G's x.
    contact_angle: rad, how far a band's median normal may tilt from G's x.
    double_pick_guard: after scoring, reject every feasible candidate whose column
        between the fingers (palm to fingertips, grown by double_pick_margin across the
        pads) shows two tops: a valley at least double_pick_valley (m) deep between them,
        or a crease where the surface normals' x_G component drops by at least
        double_pick_crease (``hand_geometry.column_profile``). Two objects side by side would
        both be squeezed. It also rejects a column where something stands on what the
        pads would hold: within the enclosed width, between the palm and the fingertips,
        a top face at least double_pick_ledge (m) below the highest point there
        (``hand_geometry.ledge_points``); the lift would carry both.
    face_check: after scoring, reject every feasible candidate whose palm looks down onto
        a flat face wider than the open pads every way (``grasping.faces``; a cracker
        box lying flat): only a pinch across its corner or edge closes there. Rejected
        even without strict_checks, as the hand cannot hold such an object as it lies.
    torque_check: after scoring, reject every feasible candidate that holds the object
        (the surface between the pads, followed along the pads' width axis) farther
        from its middle than arm_fraction of its half-length, and more than
        arm_tolerance (m) (``hand_geometry.torque_arm``): gravity's torque about the closing
        axis turns long objects held near an end out of the grip.
    max_hand_tilt: rad, a hand whose approach is farther than this from straight down
        fails the first post-check (tier 1, or tier 2 when its closing axis is also
        farther than max_closing_tilt (rad) from horizontal: "pitched", its pads press
        at two heights); pad_clearance: m, one whose enclosed width leaves less than
        this between each pad and what it grasps fails the second. On the
        clutter benchmark's attempts, hands tilted over 25 deg succeeded 65-71% of the
        time and widths over 9 cm 82-84%, against 92-100% for the rest (README).
        pi and 0 turn these two off.
    These, the contact check, the guard and the torque check run on the best candidates
    until top_k pass. strict_checks: a candidate failing one is rejected; otherwise (the
    default) it is demoted, ranked after every passing one, so a pile whose only
    grasps fail a check is still tried before the round gives up.
    top_k: candidates kept after removing near-duplicates.
    dedup_distance: m, two poses closer than this (position + dedup_rot_scale * angle) are
        duplicates; the WSG's symmetry (a half turn about y) is taken into account.
    dedup_rot_scale: m per rad, converts the rotation angle into the pose distance.
    chunk_size: candidates scored together (bounds memory at about chunk_size x N floats).
    ranker: "geometric" ranks the feasible candidates by their cost; "learned" re-ranks
        the best rank_pool distinct ones (every post-check run on them) by the success
        probability of the model file ``model`` (``grasping.learned``), within their
        demotion tiers. Collision and width checks stay hard constraints either way.
        min_p_success: the learned ranker drops candidates whose success probability is
        under this: with a calibrated model, such a grasp more likely fails than not, and
        a push (or the round's end) is the better next step. 0 keeps every one.
    """

    alpha: float = 20.0
    opening: float = 0.107
    pregrasp_distance: float = 0.08
    min_points: int = 15
    collision_margin: float = 0.004
    samplers: tuple[str, ...] = PRIMARY_SAMPLERS
    fallback_samplers: tuple[str, ...] = ("extent",)
    max_approach_angle: float = math.radians(75.0)
    antipodal_samples: int = 100
    antipodal_rotations: int = 7
    max_roll: float = math.pi / 3
    contact_inset: float = 0.01
    raycast_samples: int = 400
    raycast_rotations: int = 5
    friction_cone_angle: float = math.radians(20.0)
    voxel_size: float = 0.004
    curvature_samples: int = 60
    curvature_neighbours: int = 24
    curvature_rotations: int = 3
    curvature_depths: int = 2
    curvature_depth_min: float = 0.02
    curvature_depth_max: float = 0.04
    extent_samples: int = 40
    extent_radius: float = 0.04
    extent_neighbours: int = 96
    extent_depths: int = 2
    extent_depth_min: float = 0.025
    extent_depth_max: float = 0.04
    contact_check: bool = True
    contact_band: float = 0.005
    contact_angle: float = math.radians(25.0)
    double_pick_guard: bool = True
    double_pick_margin: float = 0.005
    double_pick_valley: float = 0.015
    double_pick_crease: float = 0.8
    double_pick_ledge: float = 0.02
    face_check: bool = True
    torque_check: bool = True
    max_hand_tilt: float = math.radians(25.0)
    max_closing_tilt: float = math.radians(20.0)
    pad_clearance: float = 0.012
    strict_checks: bool = False
    arm_fraction: float = 0.35
    arm_tolerance: float = 0.02
    top_k: int = 10
    dedup_distance: float = 0.02
    dedup_rot_scale: float = 0.05
    chunk_size: int = 64
    ranker: str = "geometric"
    model: str = ""
    rank_pool: int = 40
    min_p_success: float = 0.5

    def validate(self, path: str = "grasp", max_separation: float | None = None) -> GraspConfig:
        """Raise ScenarioError naming the first bad field; return self.

        max_separation: m, the gripper's largest finger separation. Specs know no models,
        so the grasping layer passes it in (``WsgGeometry.max_separation``); None skips
        that check.
        """
        positive(self.contact_band, f"{path}.contact_band")
        nonneg(self.double_pick_margin, f"{path}.double_pick_margin")
        positive(self.double_pick_valley, f"{path}.double_pick_valley")
        positive(self.double_pick_crease, f"{path}.double_pick_crease")
        positive(self.double_pick_ledge, f"{path}.double_pick_ledge")
        nonneg(self.arm_tolerance, f"{path}.arm_tolerance")
        nonneg(self.pad_clearance, f"{path}.pad_clearance")
        if not (math.isfinite(self.max_closing_tilt)
                and 0 < self.max_closing_tilt <= math.pi / 2):
            raise ScenarioError(f"{path}.max_closing_tilt={self.max_closing_tilt}; expected an "
                                "angle in (0, pi/2] rad")
        if not (math.isfinite(self.max_hand_tilt) and 0 < self.max_hand_tilt <= math.pi):
            raise ScenarioError(f"{path}.max_hand_tilt={self.max_hand_tilt}; expected an "
                                "angle in (0, pi] rad")
        if not (math.isfinite(self.arm_fraction) and 0 < self.arm_fraction <= 1):
            raise ScenarioError(f"{path}.arm_fraction={self.arm_fraction}; expected a "
                                "fraction in (0, 1]")
        if not (math.isfinite(self.contact_angle) and 0 < self.contact_angle < math.pi / 2):
            raise ScenarioError(f"{path}.contact_angle={self.contact_angle}; expected an "
                                "angle in (0, pi/2) rad")
        finite(self.alpha, f"{path}.alpha")
        if self.alpha < 0:
            raise ScenarioError(f"{path}.alpha={self.alpha}; expected a weight >= 0")
        positive(self.opening, f"{path}.opening")
        if max_separation is not None and self.opening > max_separation:
            raise ScenarioError(f"{path}.opening={self.opening}; expected <= the gripper's "
                                f"maximum separation {max_separation} m")
        nonneg(self.pregrasp_distance, f"{path}.pregrasp_distance")
        nonneg(self.collision_margin, f"{path}.collision_margin")
        # Candidates are samples x rotations (x depths): each factor stays within reason.
        for name, high in (("min_points", MAX_SIZE), ("antipodal_rotations", 360),
                           ("raycast_rotations", 360), ("curvature_rotations", 360),
                           ("curvature_depths", 100), ("extent_depths", 100), ("top_k", 1000),
                           ("chunk_size", 4096)):
            int_at_least(getattr(self, name), 1, f"{path}.{name}", high)
        for name in ("antipodal_samples", "raycast_samples", "curvature_samples",
                     "extent_samples"):
            int_at_least(getattr(self, name), 0, f"{path}.{name}", 100_000)
        int_at_least(self.curvature_neighbours, 3, f"{path}.curvature_neighbours", 1000)
        int_at_least(self.extent_neighbours, 3, f"{path}.extent_neighbours", 1000)
        positive(self.extent_radius, f"{path}.extent_radius")
        unknown = [s for s in self.samplers if s not in SAMPLERS]
        if unknown or not self.samplers:
            raise ScenarioError(f"{path}.samplers={list(self.samplers)}; expected a non-empty "
                                f"list from {', '.join(SAMPLERS)}")
        unknown = [s for s in self.fallback_samplers if s not in SAMPLERS]
        if unknown:
            raise ScenarioError(f"{path}.fallback_samplers={list(self.fallback_samplers)}; "
                                f"expected a list from {', '.join(SAMPLERS)}")
        if not (math.isfinite(self.max_approach_angle) and 0 < self.max_approach_angle <= math.pi):
            raise ScenarioError(f"{path}.max_approach_angle={self.max_approach_angle}; "
                                "expected 0 < angle <= pi rad")
        if not (math.isfinite(self.max_roll) and 0 <= self.max_roll <= math.pi):
            raise ScenarioError(f"{path}.max_roll={self.max_roll}; expected 0..pi rad")
        if not (math.isfinite(self.friction_cone_angle)
                and 0 < self.friction_cone_angle < math.pi / 2):
            raise ScenarioError(f"{path}.friction_cone_angle={self.friction_cone_angle}; "
                                "expected 0 < angle < pi/2 rad")
        nonneg(self.contact_inset, f"{path}.contact_inset")
        positive(self.voxel_size, f"{path}.voxel_size")
        for kind in ("curvature", "extent"):
            low, high = f"{kind}_depth_min", f"{kind}_depth_max"
            nonneg(getattr(self, low), f"{path}.{low}")
            nonneg(getattr(self, high), f"{path}.{high}")
            if getattr(self, low) > getattr(self, high):
                raise ScenarioError(f"{path}.{low}={getattr(self, low)} > "
                                    f"{high}={getattr(self, high)}")
        if self.ranker not in RANKERS:
            raise ScenarioError(f"{path}.ranker={self.ranker!r}; expected one of "
                                f"{', '.join(RANKERS)}")
        if self.ranker == "learned" and not self.model:
            raise ScenarioError(f"{path}.ranker=learned needs {path}.model: the path of a "
                                "model file (binpick train writes one)")
        int_at_least(self.rank_pool, 1, f"{path}.rank_pool", 1000)
        if not (math.isfinite(self.min_p_success) and 0.0 <= self.min_p_success < 1.0):
            raise ScenarioError(f"{path}.min_p_success={self.min_p_success}; expected a "
                                "probability in [0, 1)")
        positive(self.dedup_distance, f"{path}.dedup_distance")
        nonneg(self.dedup_rot_scale, f"{path}.dedup_rot_scale")
        return self
