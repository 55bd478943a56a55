"""ExecutionSpec: how the floating gripper executes one grasp (SI units).

Like every spec module, it imports only the errors and the shared range checks.
"""

from __future__ import annotations

from dataclasses import dataclass

from binpick.errors import ScenarioError
from binpick.spec.checks import int_at_least, nonneg, positive


@dataclass(frozen=True)
class ExecutionSpec:
    """Parameters of one grasp trial: motion, closing, lifting and judging.

    Motion (m, m/s, s):
    (The pre-grasp back-off along -y_G is grasp.pregrasp_distance: the planner
    checks that pose for collisions, so the trial must use the same one.)
    start_clearance: the gripper starts above the pre-grasp pose, at least this
        high above the bin rim, and moves down to it.
    move_speed: speed of the free-space move to the pre-grasp pose.
    approach_speed: speed along y_G from the pre-grasp to the grasp pose.
    Closing:
    closing_force: N, the force limit of each finger's actuator.
    closing_speed: m/s, how fast each finger's commanded position closes.
    close_settle_time: s, extra time for the grip force to build after the
        command reaches fully closed.
    Lifting and holding:
    lift_height: m, straight up in W from the grasp pose.
    lift_speed: m/s. hold_time: s, held still after the lift (and again after a shake).
    shake: shake after the hold: ``shake_cycles`` cycles at ``shake_frequency`` Hz of
        a translation of ``shake_amplitude`` m along x_W and y_W and a rotation of
        ``shake_angle`` rad about each of the base's rotation axes.
    Judging:
    check_period: s, how often the trial inspects the simulation.
    blocked_tolerance: m, base position error that counts as blocked on the way
        to the grasp pose (a collision abort).
    lifted_fraction: an object counts as lifted when it has risen at least this
        fraction of ``lift_height`` and its origin is above the bin rim.
    """

    start_clearance: float = 0.04
    move_speed: float = 0.5
    approach_speed: float = 0.25
    closing_force: float = 40.0
    closing_speed: float = 0.3
    close_settle_time: float = 0.15
    lift_height: float = 0.2
    lift_speed: float = 0.4
    hold_time: float = 0.3
    shake: bool = False
    shake_amplitude: float = 0.02
    shake_angle: float = 0.15
    shake_frequency: float = 2.0
    shake_cycles: int = 2
    check_period: float = 0.01
    blocked_tolerance: float = 0.015
    lifted_fraction: float = 0.5

    def validate(self, path: str = "execution") -> None:
        for name in ("start_clearance", "shake_amplitude", "shake_angle",
                     "close_settle_time", "hold_time"):
            nonneg(getattr(self, name), f"{path}.{name}")
        for name in ("move_speed", "approach_speed", "closing_force", "closing_speed",
                     "lift_height", "lift_speed", "shake_frequency", "check_period",
                     "blocked_tolerance"):
            positive(getattr(self, name), f"{path}.{name}")
        int_at_least(self.shake_cycles, 0, f"{path}.shake_cycles", 1000)
        if not (0.0 < self.lifted_fraction <= 1.0):
            raise ScenarioError(
                f"{path}.lifted_fraction={self.lifted_fraction}; expected a value in (0, 1]")


@dataclass(frozen=True)
class BenchmarkSpec:
    """Recovery and stopping rules of the clutter-removal protocol.

    After ``max_consecutive_failures`` failed attempts in a row, or when no untried
    grasp is found, the floating gripper pushes the pile toward the bin centre and
    re-perceives, as long as the crop holds ``push_min_points`` points and fewer than
    ``max_pushes`` pushes ran since the last success (a push also clears the memory of
    failed grasps, and the failure count). With no push left, grasps the post-checks
    demoted are tried (``planning.fallback``); with none of those either, the round ends.
    max_attempts_per_object: a cap on grasp attempts, per object of the pile.
    push_distance: m, the length of a push's sweep.
    settle_between: after a trial that lifted an object, left the pile moving, or
        pushed, simulate the pile to rest (``scene.settle``) before perceiving again,
        so an object that leant on the one carried away has fallen when the camera looks
        (clutter rounds, and the labelling's stages after their first success).
    """

    max_consecutive_failures: int = 3
    max_attempts_per_object: float = 2.0
    max_pushes: int = 2
    # 50, not 200: a lone small object shows 100-150 points, and at 200 it was never
    # pushed (DR 92.0% against 90.5% on 5-object piles of all, 98.0% against 97.5% on
    # primitives, bench_clutter at d1c5324 against fd02b33).
    push_min_points: int = 50
    push_distance: float = 0.09
    settle_between: bool = True

    def validate(self, path: str = "benchmark") -> None:
        if self.max_consecutive_failures <= 0:
            raise ScenarioError(f"{path}.max_consecutive_failures="
                                f"{self.max_consecutive_failures}; expected >= 1")
        for name in ("max_pushes", "push_min_points"):
            int_at_least(getattr(self, name), 0, f"{path}.{name}")
        positive(self.push_distance, f"{path}.push_distance")
        if not self.max_attempts_per_object >= 1:
            raise ScenarioError(f"{path}.max_attempts_per_object="
                                f"{self.max_attempts_per_object}; expected >= 1")
