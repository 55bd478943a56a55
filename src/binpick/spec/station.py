"""Scenario schema for the robot station: the iiwa arm, its motion, and the task planner.

SI units and radians. The joint limits are a model fact, so a home pose is
checked against them where the arm is built (``station.iiwa``), not here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

from binpick.errors import ScenarioError
from binpick.spec.checks import finite, int_at_least, nonneg, positive
from binpick.spec.selection import ObjectSelection

N_JOINTS = 7
PlannerKind = Literal["fsm", "bt"]


@dataclass(frozen=True)
class ArmSpec:
    """The iiwa7's joint control and motion limits.

    kp, kd: (7,) N m/rad and N m s/rad, the joint PD gains (SAP-integrated).
    speed_fraction: in (0, 1], the share of each joint's SDF velocity limit that
        joint-space moves use at their peak.
    home: (7,) rad, the pose between the bins where no camera sees the arm; the
        arm perceives from here.
    cartesian_speed: m/s, peak speed of the straight-line approach, lift and push.
    acceleration_limit: rad/s^2, the peak joint acceleration of every move. The joint
        PD lags by about a / 1000 rad at acceleration a (its 30 rad/s), so 12 keeps the
        lag near 0.012 rad, a quarter of the tracking tolerance; short transits timed
        by speed alone reached 56 rad/s^2 and tripped it with nothing in the way.
    ik_min_distance: m, the smallest distance IK allows between the robot and the
        bins, cameras and ground (below the grasp planner's collision margin).
    edge_step: rad, the collision checker's step along a joint-space edge.
    tracking_tolerance: rad, a joint error beyond this (about three times the
        nominal tracking) stops the motion and sends the arm home.
    """

    # About 30 rad/s and 0.9 damping on each joint's reflected rotor inertia
    # (rotor_inertia x 160^2 in the SDF: 1.4-4.5 kg m^2), which dominates the links'.
    kp: tuple[float, ...] = (1700.0, 4000.0, 2900.0, 1600.0, 1300.0, 1300.0, 1300.0)
    kd: tuple[float, ...] = (100.0, 240.0, 170.0, 100.0, 75.0, 75.0, 75.0)
    # 0.8 and 0.35 m/s (from 0.6 and 0.25): 417 against 309 objects moved per simulated
    # hour on the same 4 x 300 s rounds side by side, pick success 85% against 81%,
    # collision aborts 6% against 8% (bench_station, 3f72d94).
    speed_fraction: float = 0.8
    home: tuple[float, ...] = (-0.785, 0.1, 0.0, -1.7, 0.0, 1.35, 0.0)
    cartesian_speed: float = 0.35
    acceleration_limit: float = 12.0
    ik_min_distance: float = 0.003
    edge_step: float = 0.05
    tracking_tolerance: float = 0.05

    def validate(self, path: str = "station.arm") -> None:
        for name in ("kp", "kd", "home"):
            values = getattr(self, name)
            if len(values) != N_JOINTS:
                raise ScenarioError(f"{path}.{name}={list(values)}; expected {N_JOINTS} values")
            for i, v in enumerate(values):
                finite(v, f"{path}.{name}[{i}]")
        for i, (kp, kd) in enumerate(zip(self.kp, self.kd)):
            positive(kp, f"{path}.kp[{i}]")
            nonneg(kd, f"{path}.kd[{i}]")
        if not (math.isfinite(self.speed_fraction) and 0.0 < self.speed_fraction <= 1.0):
            raise ScenarioError(f"{path}.speed_fraction={self.speed_fraction}; "
                                "expected a fraction in (0, 1]")
        for name in ("cartesian_speed", "acceleration_limit", "edge_step",
                     "tracking_tolerance"):
            positive(getattr(self, name), f"{path}.{name}")
        nonneg(self.ik_min_distance, f"{path}.ik_min_distance")


@dataclass(frozen=True)
class PlannerSpec:
    """The task planner that clears one bin into the other and back.

    kind: "fsm" (the state machine, ``planning.state_machine``) or "bt" (the behaviour
        tree, ``planning.clearing_tree``); both drive the same skills.
    period: s, between the planner's decisions (a periodic Drake update).
    settle_time: s, how long the piles rest before the arm perceives: from the start,
        from the end of a push or of the way home after a failure, and from the release
        of a placed pick (its retreat and way home count).
    max_failures: failed attempts in a row on a bin before it pushes.
    max_pushes: pushes in a row on a bin (with no success between) before it
        switches bins.
    stuck_pushes: when the other bin has nothing to offer either (empty, or given up
        on), pushes in a row allowed before the run stops "stuck" (the tree asks for
        help): each push changes the pile, so it is worth more than a stop. At least
        max_pushes.
    empty_points: a bin whose cloud holds fewer points than this counts as empty (a
        3 cm sphere alone shows about 100 points; an empty bin none).
    push_min_points: a push needs at least this many points in the bin's cloud.
    push_distance: m, how far a push sweeps toward the bin centre.
    carry_height: m, z in W of the hand while it carries an object between the bins (at
        least the lift's height); over the drop point it goes down to place the object
        just above the target pile (``planning.arm_planner``).
    drop_grid: (nx, ny), the drop points over the target bin (least-used cell first).
    """

    kind: PlannerKind = "fsm"
    period: float = 0.1
    settle_time: float = 0.5
    max_failures: int = 3
    max_pushes: int = 2
    stuck_pushes: int = 6
    empty_points: int = 30
    # 50, not 200: a lone small object shows 100-150 points, and at 200 it was never
    # pushed (4 x 300 s at 031ee1d: pick success 95.8% against 93.3%, 3 of 14 directions
    # given up against 5 of 14; the floating rig's benchmark measured the same first).
    push_min_points: int = 50
    push_distance: float = 0.09
    carry_height: float = 0.35
    drop_grid: tuple[int, int] = (2, 3)

    def validate(self, path: str = "station.planner") -> None:
        for name in ("period", "push_distance", "carry_height"):
            positive(getattr(self, name), f"{path}.{name}")
        nonneg(self.settle_time, f"{path}.settle_time")
        int_at_least(self.max_failures, 1, f"{path}.max_failures")
        int_at_least(self.max_pushes, 0, f"{path}.max_pushes")
        int_at_least(self.stuck_pushes, 0, f"{path}.stuck_pushes")
        if self.stuck_pushes < self.max_pushes:
            raise ScenarioError(f"{path}.stuck_pushes={self.stuck_pushes}; expected at least "
                                f"max_pushes ({self.max_pushes}): the last-resort pushes "
                                "come after the ordinary ones")
        int_at_least(self.empty_points, 1, f"{path}.empty_points")
        int_at_least(self.push_min_points, 1, f"{path}.push_min_points")
        if len(self.drop_grid) != 2:
            raise ScenarioError(f"{path}.drop_grid={list(self.drop_grid)}; expected [nx, ny]")
        for i, n in enumerate(self.drop_grid):
            int_at_least(n, 1, f"{path}.drop_grid[{i}]")


def _reserve() -> ObjectSelection:
    return ObjectSelection(count=10, set="families")


@dataclass(frozen=True)
class TurnoverSpec:
    """The all-day run changes its objects: every ``interval`` the station adds new objects
    to the bin it is clearing and retires some from the other (``experiments.turnover``).

    interval: s, between turnovers; 0 turns it off (the default).
    add: objects dropped into the source bin each time, while it holds fewer than
        ``scene.objects.count``.
    retire: objects taken out of the target bin each time; they go back to the reserve.
    objects: the reserve the added objects come from, drawn once per round; ``count`` is
        its size (retired objects rejoin it, so a long run reuses them in turn).
    """

    interval: float = 0.0
    add: int = 2
    retire: int = 2
    objects: ObjectSelection = field(default_factory=_reserve)

    def validate(self, path: str = "station.turnover") -> None:
        nonneg(self.interval, f"{path}.interval")
        int_at_least(self.add, 0, f"{path}.add")
        int_at_least(self.retire, 0, f"{path}.retire")
        self.objects.validate(f"{path}.objects")
        if self.interval > 0 and self.add + self.retire == 0:
            raise ScenarioError(f"{path}: interval={self.interval} s but add and retire are "
                                "both 0; expected something to change (or interval 0)")

    @property
    def on(self) -> bool:
        return self.interval > 0


@dataclass(frozen=True)
class StationSpec:
    """The robot cell: arm and planner. The pile starts in ``scene.bin_index``.

    sim_time: s, how long a clearing run (one round) simulates.
    """

    arm: ArmSpec = field(default_factory=ArmSpec)
    planner: PlannerSpec = field(default_factory=PlannerSpec)
    turnover: TurnoverSpec = field(default_factory=TurnoverSpec)
    sim_time: float = 600.0

    def validate(self, path: str = "station") -> None:
        self.arm.validate(f"{path}.arm")
        self.planner.validate(f"{path}.planner")
        self.turnover.validate(f"{path}.turnover")
        positive(self.sim_time, f"{path}.sim_time")
