"""A per-candidate reference scorer that uses Drake SceneGraph queries (benchmarks only).

This is the straightforward way introductory material scores a grasp: put a
floating gripper (the WSG's body and finger boxes, from binpick's WsgGeometry)
at each candidate pose, ask SceneGraph ``HasCollisions`` for the gripper
against the bins and obstacles, and call ``ComputeSignedDistanceToPoint`` for
every cloud point, one at a time. It computes the same cost as
``binpick.grasping.cost`` (same terms, same centering, same checks in the
same order) so the two can be compared for agreement and speed. It is never
imported by the library, nor by the tests: they run its agreement check as a
script, ``python benchmarks/baseline_grasp.py --check`` (JSON on stdout, exit
status 1 unless the two scorers agree).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys

import numpy as np
from pydrake.geometry import Box, ProximityProperties
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.multibody.tree import SpatialInertia
from pydrake.systems.framework import DiagramBuilder

from binpick.grasping import cost as C
from binpick.grasping.cost import CostReason
from binpick.models.gripper import WSG_50, WsgGeometry
from binpick.spec.grasp import GraspConfig


class SceneGraphScorer:
    """Scores candidates one by one with SceneGraph queries on a plant of gripper boxes + bins."""

    def __init__(self, cloud, config: GraspConfig, bins=(), obstacles=(),
                 gripper: WsgGeometry = WSG_50):
        self.config, self.gripper = config, gripper
        scene = C.GraspScene.build(cloud, bins, obstacles)
        self.xyz, self.normals = scene.xyz, scene.normals
        builder = DiagramBuilder()
        plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
        self.body = plant.AddRigidBody("gripper", SpatialInertia.SolidBoxWithMass(
            1.0, 0.1, 0.1, 0.1))
        centres, half = gripper.boxes_G(config.opening, config.collision_margin)
        for i, (c, h) in enumerate(zip(centres, half)):
            plant.RegisterCollisionGeometry(self.body, RigidTransform(c), Box(*(2 * h)),
                                            f"gripper_box{i}", ProximityProperties())
        # Every environment box (bin floor and walls, obstacles) welded to the world.
        world = plant.world_body()
        for i in range(len(scene.env)):
            X = RigidTransform(RotationMatrix(scene.env.rotations[i]), scene.env.centers[i])
            plant.RegisterCollisionGeometry(world, X, Box(*(2 * scene.env.half[i])),
                                            f"env{i}", ProximityProperties())
        plant.Finalize()
        self.plant = plant
        self.gripper_ids = set(plant.GetCollisionGeometriesForBody(self.body))
        self.diagram = builder.Build()
        self.context = self.diagram.CreateDefaultContext()
        self.plant_context = plant.GetMyMutableContextFromRoot(self.context)
        self.scene_graph = scene_graph
        self.sg_context = scene_graph.GetMyContextFromRoot(self.context)

    def _query(self, X_WG: RigidTransform):
        self.plant.SetFreeBodyPose(self.plant_context, self.body, X_WG)
        return self.scene_graph.get_query_output_port().Eval(self.sg_context)

    def _cloud_collides(self, query) -> bool:
        for p in self.xyz:  # one SceneGraph query per point, as the reference does
            for d in query.ComputeSignedDistanceToPoint(p, threshold=0.0):
                if d.distance < 0 and d.id_G in self.gripper_ids:
                    return True
        return False

    def score(self, X_WG: np.ndarray):
        """(total, antipodal, vertical, reason, X_WG centred) of one candidate (4, 4)."""
        cfg, gr = self.config, self.gripper
        X = RigidTransform(np.asarray(X_WG, float))
        R = X.rotation().matrix()
        lo, hi = gr.region_G(cfg.opening)
        p_G = X.inverse().multiply(self.xyz.T).T
        inside = np.all((p_G >= lo) & (p_G <= hi), axis=1)
        n = int(inside.sum())
        vertical = cfg.alpha * R[2, 1]
        antipodal = -float(np.sum((self.normals[inside] @ R[:, 0]) ** 2))
        if n == 0:
            return np.inf, antipodal, vertical, CostReason.NO_POINTS_BETWEEN, X.GetAsMatrix4()
        x = p_G[inside, 0]
        shift = 0.5 * (x.min() + x.max())
        X = RigidTransform(X.rotation(), X.translation() + shift * R[:, 0])
        X_pre = X.multiply(RigidTransform([0.0, -cfg.pregrasp_distance, 0.0]))
        if n < cfg.min_points:
            reason = CostReason.NO_POINTS_BETWEEN
        elif x.max() - x.min() > gr.pad_width(cfg.opening):
            reason = CostReason.TOO_WIDE
        elif self._query(X).HasCollisions():
            reason = CostReason.ENV_COLLISION
        elif self._query(X_pre).HasCollisions():
            reason = CostReason.PREGRASP_ENV_COLLISION
        elif self._cloud_collides(self._query(X)):
            reason = CostReason.CLOUD_COLLISION
        elif self._cloud_collides(self._query(X_pre)):
            reason = CostReason.PREGRASP_CLOUD_COLLISION
        else:
            reason = CostReason.OK
        total = antipodal + vertical if reason == CostReason.OK else np.inf
        return total, antipodal, vertical, reason, X.GetAsMatrix4()

    def score_all(self, X_WG: np.ndarray):
        """Arrays (total, antipodal, vertical, reason, X_WG) for candidates (M, 4, 4)."""
        rows = [self.score(X) for X in X_WG]
        return (np.array([r[0] for r in rows]), np.array([r[1] for r in rows]),
                np.array([r[2] for r in rows]), np.array([r[3] for r in rows]),
                np.array([r[4] for r in rows]).reshape(-1, 4, 4))


def agreement_check(seed: int = 11) -> dict:
    """Score sampled candidates on a small synthetic pile with both scorers; compare."""
    from binpick.grasping import samplers as S
    from binpick.grasping.scoring import score_candidates
    from binpick.grasping.synthetic import demo_pile, sample_shapes_cloud
    from binpick.models.bins import station_bins
    from binpick.perception.cloud import ProcessedCloud
    from binpick.spec import BinSpec

    bins = station_bins(BinSpec())
    rng = np.random.default_rng(seed)
    pile = sample_shapes_cloud(demo_pile(bins[0], rng), rng, 1500, floor_z=0.0)
    cloud = ProcessedCloud(pile.xyz[::3], pile.normals[::3])  # small: the baseline is slow
    scene = C.GraspScene.build(cloud, bins)
    # The sparse cloud holds few points between the pads: a low floor keeps both verdicts.
    config = dataclasses.replace(GraspConfig(), antipodal_samples=12, raycast_samples=200,
                                 curvature_samples=6, chunk_size=16, min_points=3)
    rng = np.random.default_rng(0)
    X = np.concatenate([f(scene, config, rng)[:30] for f in S.SAMPLER_FUNCTIONS.values()])
    batch = score_candidates(X, scene, config)
    total, antipodal, vertical, reason, X_c = SceneGraphScorer(cloud, config, bins).score_all(X)
    f = batch.finite
    report = {
        "candidates": len(X), "finite": int(np.isfinite(total).sum()),
        "same_finite": bool(np.array_equal(np.isfinite(total), f)),
        "same_reason": bool(np.array_equal(reason, batch.reason)),
        "max_total_difference": float(np.max(np.abs(batch.total[f] - total[f]), initial=0.0)),
        "max_antipodal_difference": float(np.max(np.abs(batch.antipodal - antipodal))),
        "max_vertical_difference": float(np.max(np.abs(batch.vertical - vertical))),
        "max_pose_difference": float(np.max(np.abs(batch.X_WG - X_c))),
    }
    report["agree"] = (report["same_finite"] and report["same_reason"]
                       and report["max_total_difference"] <= 1e-9
                       and report["max_antipodal_difference"] <= 1e-9
                       and report["max_vertical_difference"] <= 1e-12
                       and report["max_pose_difference"] <= 1e-12)
    return report


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", required=True,
                    help="compare the batch scorer with this baseline on a small pile")
    ap.add_argument("--seed", type=int, default=11, help="seed of the synthetic pile")
    args = ap.parse_args()
    report = agreement_check(args.seed)
    print(json.dumps(report, indent=1))
    return 0 if report["agree"] else 1


if __name__ == "__main__":
    sys.exit(main())
