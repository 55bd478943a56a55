"""Collision-checked joint-space transits of the arm (``SceneGraphCollisionChecker``).

No move between keyframes goes unchecked: a transit goes straight if its edge
is free, else via the home pose, else along a trajectory from Drake's
``KinematicTrajectoryOptimization`` (minimum-distance constraints at sample
points, then every edge between its waypoints checked), else it fails and the
attempt's outcome is ``no_path``. The planning model holds the arm, the hand, the bins, the camera
bodies and the ground, not the objects (what the hand carries is kept clear
of the rims by the carry height).
"""

from __future__ import annotations

import numpy as np
from pydrake.multibody.inverse_kinematics import MinimumDistanceLowerBoundConstraint
from pydrake.planning import KinematicTrajectoryOptimization, SceneGraphCollisionChecker
from pydrake.solvers import Solve

from binpick.station.builder import Station

# The optimised fallback: B-spline control points, the path parameters where the
# minimum distance is constrained (m), and the waypoints its result is checked at.
KTO_CONTROL_POINTS = 10
KTO_SAMPLES = 60
KTO_MIN_DISTANCE = 0.02
KTO_WAYPOINTS = 30


class TransitChecker:
    """Edge checks on a planning model (built with ``robot_diagram=True``; the checker
    takes ownership of it, so build one model for it and another for IK)."""

    def __init__(self, planning: Station, edge_step: float):
        self.arm = planning.arm
        self.checker = SceneGraphCollisionChecker(
            model=planning.diagram,
            robot_model_instances=[self.arm.iiwa, self.arm.wsg.instance],
            edge_step_size=edge_step, env_collision_padding=0.0, self_collision_padding=0.0)

    def edge_free(self, q_a: np.ndarray, q_b: np.ndarray, q_open: float) -> bool:
        return bool(self.checker.CheckEdgeCollisionFree(self.arm.full_q(q_a, q_open),
                                                        self.arm.full_q(q_b, q_open)))

    def config_free(self, q: np.ndarray, q_open: float) -> bool:
        return bool(self.checker.CheckConfigCollisionFree(self.arm.full_q(q, q_open)))

    def path(self, q_a: np.ndarray, q_b: np.ndarray, q_home: np.ndarray,
             q_open: float, clearance: float = 0.0) -> list[np.ndarray] | None:
        """Waypoints after ``q_a`` that reach ``q_b`` by checked edges, or None. With a
        ``clearance`` (m), edges that keep that far from everything are preferred; the
        unpadded path is the fallback."""
        if clearance > 0.0:
            self.checker.SetPaddingAllRobotEnvironmentPairs(clearance)
            try:
                padded = self.path(q_a, q_b, q_home, q_open)
            finally:
                self.checker.SetPaddingAllRobotEnvironmentPairs(0.0)
            if padded is not None:
                return padded
        if self.edge_free(q_a, q_b, q_open):
            return [q_b]
        if self.edge_free(q_a, q_home, q_open) and self.edge_free(q_home, q_b, q_open):
            return [q_home, q_b]
        return self.optimised(q_a, q_b, q_home, q_open)

    def optimised(self, q_a: np.ndarray, q_b: np.ndarray, q_home: np.ndarray,
                  q_open: float) -> list[np.ndarray] | None:
        """Waypoints after ``q_a`` to ``q_b`` from a kinematic trajectory optimisation
        (shortest and fastest within the joint limits, KTO_MIN_DISTANCE from everything
        at KTO_SAMPLES points, seeded through ``q_home``), each edge between them
        checked; None when the solver fails or an edge collides."""
        plant = self.checker.plant()
        context = self.checker.MakeStandaloneModelContext()  # kept alive with the constraint
        plant_context = context.plant_context()
        a, b, home = (self.arm.full_q(q, q_open) for q in (q_a, q_b, q_home))
        n = len(a)
        arm = np.array([j.position_start() for j in self.arm.joints])
        lower, upper = a.copy(), a.copy()  # the fingers hold their opening
        lower[arm] = plant.GetPositionLowerLimits()[arm]
        upper[arm] = plant.GetPositionUpperLimits()[arm]
        v_max = np.zeros(n)
        v_max[arm] = plant.GetVelocityUpperLimits()[arm]
        kto = KinematicTrajectoryOptimization(n, KTO_CONTROL_POINTS)
        kto.AddDurationCost(1.0)
        kto.AddPathLengthCost(1.0)
        kto.AddPositionBounds(lower, upper)
        kto.AddVelocityBounds(-v_max, v_max)
        kto.AddDurationConstraint(0.1, 30.0)
        kto.AddPathPositionConstraint(a, a, 0.0)
        kto.AddPathPositionConstraint(b, b, 1.0)
        kto.AddPathVelocityConstraint(np.zeros(n), np.zeros(n), 0.0)
        kto.AddPathVelocityConstraint(np.zeros(n), np.zeros(n), 1.0)
        clearance = MinimumDistanceLowerBoundConstraint(plant, KTO_MIN_DISTANCE, plant_context)
        for s in np.linspace(0.0, 1.0, KTO_SAMPLES):
            kto.AddPathPositionConstraint(clearance, s)
        prog = kto.get_mutable_prog()
        # Seed: a -> home -> b, spread over the control points.
        f = np.linspace(0.0, 2.0, KTO_CONTROL_POINTS)
        guess = np.where(f[:, None] <= 1.0, a + f[:, None] * (home - a),
                         home + (f[:, None] - 1.0) * (b - home))
        prog.SetInitialGuess(kto.control_points(), guess.T)
        result = Solve(prog)
        if not result.is_success():
            return None
        traj = kto.ReconstructTrajectory(result)
        t = np.linspace(traj.start_time(), traj.end_time(), KTO_WAYPOINTS)
        waypoints = [traj.value(ti)[:, 0] for ti in t]
        waypoints[0], waypoints[-1] = a, b
        for q0, q1 in zip(waypoints[:-1], waypoints[1:]):
            if not self.checker.CheckEdgeCollisionFree(q0, q1):
                return None
        return [q[arm] for q in waypoints[1:]]
