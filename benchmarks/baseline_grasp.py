"""A per-candidate reference scorer that uses Drake SceneGraph queries (benchmarks only).

This is the straightforward way introductory material scores a grasp: put a
floating gripper (the WSG's body and finger boxes, from binpick's WsgGeometry)
at each candidate pose, ask SceneGraph ``HasCollisions`` for the gripper
against the bins and obstacles, and call ``ComputeSignedDistanceToPoint`` for
every cloud point, one at a time. It computes the same cost as
``binpick.grasping.cost`` (same terms, same centering, same checks in the
same order) so the two can be compared for agreement and speed. It is never
imported by the library.
"""

from __future__ import annotations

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
