"""Inverse kinematics of the iiwa7 for a gripper pose X_WG, clear of the station.

Each solve is a ``pydrake.multibody.inverse_kinematics.InverseKinematics``
program on the planning model (arm, hand, bins, camera bodies, ground; no
objects): G's position and orientation within small tolerances, the joint
limits, a minimum distance between the robot and everything else, and a cost
toward the seed. The WSG 50 is symmetric under a half turn about its approach
axis y_G, so both flips of a grasp are tried. Seeds are tried in order (the
caller passes the current q, the bin's home, ...), then a few seeded random
restarts; the first feasible answer closest to the first seed wins.
"""

from __future__ import annotations

import enum
import math
import time
from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.inverse_kinematics import InverseKinematics
from pydrake.solvers import Solve

from binpick.station.builder import Station

# A half turn about y_G: the other way to hold the same grasp.
R_FLIP = RotationMatrix.MakeYRotation(math.pi)


class IkStatus(enum.StrEnum):
    OK = "ok"
    NO_SOLUTION = "no_solution"


@dataclass(frozen=True)
class IkTolerances:
    """position: m, of G's origin; angle: rad, of G's orientation."""

    position: float = 1e-3
    angle: float = 0.01


@dataclass(frozen=True)
class IkResult:
    """status; q (7,) rad (NaN unless ok); flipped: the half-turn-about-y_G twin was used;
    solves: programs solved; seconds: wall time of the whole search."""

    status: IkStatus
    q: np.ndarray
    flipped: bool
    solves: int
    seconds: float

    @property
    def ok(self) -> bool:
        return self.status is IkStatus.OK


class ArmIk:
    """IK on a planning model built with ``StationBuilder(..., robot_diagram=True)``."""

    def __init__(self, planning: Station, min_distance: float,
                 tolerances: IkTolerances | None = None, restarts: int = 1):
        self.station = planning
        self.plant, self.arm = planning.plant, planning.arm
        self.min_distance = min_distance
        self.tolerances = tolerances or IkTolerances()
        self.restarts = restarts
        self._context = planning.diagram.CreateDefaultContext()
        self._plant_context = self.plant.GetMyMutableContextFromRoot(self._context)
        self._iiwa_q = np.array([j.position_start() for j in self.arm.joints])
        self._finger_q = np.array([self.arm.wsg.left.position_start(),
                                   self.arm.wsg.right.position_start()])

    def solve(self, X_WG: RigidTransform, seeds: list[np.ndarray], q_open: float,
              rng: np.random.Generator | None = None, flips: bool = True) -> IkResult:
        """q for pose ``X_WG`` (or its flip) with the fingers at ``q_open`` (m per finger).

        rng: draws the random restarts (none without it). Never raises for an
        unreachable pose: that is status no_solution.
        """
        t0 = time.perf_counter()
        targets = [(X_WG, False)]
        if flips:
            targets.append((RigidTransform(X_WG.rotation().multiply(R_FLIP),
                                           X_WG.translation()), True))
        starts = [np.asarray(s, float) for s in seeds]
        if rng is not None:
            lo, hi = self.arm.q_lower, self.arm.q_upper
            starts += [rng.uniform(0.8 * lo, 0.8 * hi) for _ in range(self.restarts)]
        solves = 0
        for q_seed in starts:
            best = None
            for X, flipped in targets:
                solves += 1
                q = self._solve_one(X, q_seed, starts[0], q_open)
                if q is not None:
                    d = float(np.linalg.norm(q - starts[0]))
                    if best is None or d < best[0]:
                        best = (d, q, flipped)
            if best is not None:
                return IkResult(IkStatus.OK, best[1], best[2], solves,
                                time.perf_counter() - t0)
        return IkResult(IkStatus.NO_SOLUTION, np.full(len(self.arm.joints), np.nan), False,
                        solves, time.perf_counter() - t0)

    def X_WG(self, q_arm: np.ndarray) -> RigidTransform:
        """The gripper pose at arm q (7,) (fingers closed)."""
        self.plant.SetPositions(self._plant_context, self.arm.full_q(q_arm, 0.0))
        return self.arm.X_WG(self._plant_context)

    def clearance_ok(self, q_arm: np.ndarray, q_open: float) -> bool:
        """True if no robot geometry is within ``min_distance`` of anything at q (7,)."""
        self.plant.SetPositions(self._plant_context, self.arm.full_q(q_arm, q_open))
        sg = self.station.scene_graph
        query = sg.get_query_output_port().Eval(sg.GetMyContextFromRoot(self._context))
        return not query.ComputeSignedDistancePairwiseClosestPoints(self.min_distance)

    def _solve_one(self, X_WG: RigidTransform, q_seed: np.ndarray, q_cost: np.ndarray,
                   q_open: float) -> np.ndarray | None:
        # The distance constraint makes a solve about 4x slower (and SNOPT fails more
        # often from a far seed), so solve without it first and add it only if needed.
        q = self._program(X_WG, q_seed, q_cost, q_open, clearance=False)
        if q is not None and (self.min_distance <= 0 or self.clearance_ok(q, q_open)):
            return q
        if self.min_distance <= 0:
            return None
        return self._program(X_WG, q_seed if q is None else q, q_cost, q_open, clearance=True)

    def _program(self, X_WG: RigidTransform, q_seed: np.ndarray, q_cost: np.ndarray,
                 q_open: float, clearance: bool) -> np.ndarray | None:
        plant, G, W = self.plant, self.arm.wsg.body.body_frame(), self.plant.world_frame()
        tol = self.tolerances
        ik = InverseKinematics(plant, self._plant_context, with_joint_limits=True)
        q = ik.q()
        p = X_WG.translation()
        ik.AddPositionConstraint(G, np.zeros(3), W, p - tol.position, p + tol.position)
        ik.AddOrientationConstraint(W, X_WG.rotation(), G, RotationMatrix(), tol.angle)
        if clearance:
            ik.AddMinimumDistanceLowerBoundConstraint(self.min_distance)
        prog = ik.get_mutable_prog()
        fingers = np.array([-q_open, q_open])
        prog.AddBoundingBoxConstraint(fingers, fingers, q[self._finger_q])
        prog.AddQuadraticErrorCost(np.eye(len(self._iiwa_q)), q_cost, q[self._iiwa_q])
        prog.SetInitialGuess(q, self.arm.full_q(q_seed, q_open))
        result = Solve(prog)
        if not result.is_success():
            return None
        return result.GetSolution(q)[self._iiwa_q]
