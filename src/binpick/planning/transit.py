"""Collision-checked joint-space transits of the arm (``SceneGraphCollisionChecker``).

No move between keyframes goes unchecked: a transit goes straight if its edge
is free, else via the home pose, else it fails and the attempt's outcome is
``no_path``. The planning model holds the arm, the hand, the bins, the camera
bodies and the ground, not the objects (what the hand carries is kept clear
of the rims by the carry height).
"""

from __future__ import annotations

import numpy as np
from pydrake.planning import SceneGraphCollisionChecker

from binpick.station.builder import Station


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

    def path(self, q_a: np.ndarray, q_b: np.ndarray, q_home: np.ndarray,
             q_open: float) -> list[np.ndarray] | None:
        """Waypoints after ``q_a`` that reach ``q_b`` by checked edges, or None."""
        if self.edge_free(q_a, q_b, q_open):
            return [q_b]
        if self.edge_free(q_a, q_home, q_open) and self.edge_free(q_home, q_b, q_open):
            return [q_home, q_b]
        return None
