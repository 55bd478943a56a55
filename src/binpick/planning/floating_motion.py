"""The floating gripper's motion for one grasp: keyframes and time-scheduled commands.

Start open above the pre-grasp pose (clear of the bin rim and the pile), move
down to the pre-grasp pose (backed off along -y_G), approach along y_G, close,
lift straight up in W, hold, optionally shake, hold again. Each move is a
cubic with zero end velocities.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.trajectories import PiecewisePolynomial

from binpick.models.gripper import WSG_50
from binpick.planning.push import PushStroke
from binpick.scene.state import SceneState
from binpick.spec import ExecutionSpec
from binpick.station.floating_gripper import GripperRig

PHASES = ("descend", "approach", "close", "lift", "hold", "shake", "hold_after_shake")
PRE_GRASP_PHASES = ("descend", "approach")
LIFT_PHASES = ("lift", "hold", "shake", "hold_after_shake")



@dataclass(frozen=True, kw_only=True)
class RigMotion:
    """The time-scheduled commands of one trial (a grasp or a push).

    phases: (name, t_start, t_end) in order, s.
    base: q_base(t) (6,), opening: per-finger opening q(t) (1,), m.
    R_WN: the rig's nominal orientation (the hand's).
    q_open: m, per-finger opening at the start.
    """

    phases: tuple[tuple[str, float, float], ...]
    base: PiecewisePolynomial
    opening: PiecewisePolynomial
    R_WN: RotationMatrix
    q_open: float = WSG_50.finger_travel

    @property
    def duration(self) -> float:
        return self.phases[-1][2]

    def phase_at(self, t: float) -> str:
        for name, _t0, t1 in self.phases:
            if t <= t1 + 1e-9:
                return name
        return self.phases[-1][0]

    def end_of(self, name: str) -> float:
        return next(t1 for n, _, t1 in self.phases if n == name)


@dataclass(frozen=True, kw_only=True)
class GraspMotion(RigMotion):
    """A grasp's commands, with its keyframes: X_WG at start, pre-grasp, grasp and after
    the lift."""

    X_WG_start: RigidTransform
    X_WG_pre: RigidTransform
    X_WG: RigidTransform
    X_WG_lift: RigidTransform


def plan_motion(X_WG: RigidTransform, execution: ExecutionSpec, clear_height: float,
                rig: GripperRig, q_open: float, pregrasp_distance: float) -> GraspMotion:
    """The commanded trajectories for grasp pose ``X_WG``.

    clear_height: m, z in W that the gripper's lowest point must clear at the start.
    q_open: m, per-finger travel while approaching: half the planner's separation
        (grasp.opening), at most WSG_50.finger_travel;
    pregrasp_distance: m, the planner's back-off along -y_G. Both come from the
        grasp config, so the fingers move where the planner checked for collisions.
    Each move is a cubic with zero end velocities, timed so its peak speed is
    the spec's speed (1.5x the mean speed).
    """
    ex = execution
    R = X_WG.rotation()
    y_G = R.col(1)
    X_pre = RigidTransform(R, X_WG.translation() - pregrasp_distance * y_G)
    lowest = WSG_50.lowest_point_offset(R)  # z of the lowest gripper point relative to G
    z_start = max(X_pre.translation()[2], clear_height - lowest)
    X_start = RigidTransform(R, np.r_[X_pre.translation()[:2], z_start])
    X_lift = RigidTransform(R, X_WG.translation() + np.array([0.0, 0.0, ex.lift_height]))

    knots_t, knots_X = [0.0], [X_start]
    phases = []

    def add(name: str, X_end: RigidTransform, duration: float) -> None:
        t0 = knots_t[-1]
        knots_t.append(t0 + duration)
        knots_X.append(X_end)
        phases.append((name, t0, t0 + duration))

    add("descend", X_pre, _move_time(z_start - X_pre.translation()[2], ex.move_speed, ex))
    add("approach", X_WG, _move_time(pregrasp_distance, ex.approach_speed, ex))
    overclose = rig.gains.finger_overclose
    close_ramp = (q_open + overclose) / ex.closing_speed
    add("close", X_WG, close_ramp + ex.close_settle_time)
    add("lift", X_lift, _move_time(ex.lift_height, ex.lift_speed, ex))
    add("hold", X_lift, max(ex.hold_time, ex.check_period))
    q_knots = [rig.base_positions(X, R) for X in knots_X]
    v_knots = [np.zeros(6) for _ in knots_X]
    if ex.shake and ex.shake_cycles > 0:
        t_shake, q_shake, v_shake = shake_samples(q_knots[-1], knots_t[-1], ex)
        phases.append(("shake", knots_t[-1], t_shake[-1]))
        knots_t += list(t_shake[1:])
        q_knots += list(q_shake[1:])
        v_knots += list(v_shake[1:])
        knots_t.append(knots_t[-1] + max(ex.hold_time, ex.check_period))
        q_knots.append(q_knots[-1])
        v_knots.append(np.zeros(6))
        phases.append(("hold_after_shake", phases[-1][2], knots_t[-1]))
    base = PiecewisePolynomial.CubicHermite(np.array(knots_t), np.array(q_knots).T,
                                            np.array(v_knots).T)
    t_close = phases[2][1]
    opening = PiecewisePolynomial.FirstOrderHold(
        [0.0, t_close, t_close + close_ramp, knots_t[-1] + 1.0],
        np.array([[q_open, q_open, -overclose, -overclose]]))
    return GraspMotion(X_WG_start=X_start, X_WG_pre=X_pre, X_WG=X_WG, X_WG_lift=X_lift,
                       phases=tuple(phases), base=base, opening=opening, R_WN=R, q_open=q_open)


def _move_time(distance: float, speed: float, ex: ExecutionSpec) -> float:
    """s, a cubic move's duration: its peak speed (1.5x the mean) is ``speed``."""
    return max(1.5 * abs(distance) / speed, ex.check_period)


def plan_push_motion(stroke: PushStroke, execution: ExecutionSpec, clear_height: float,
                     rig: GripperRig) -> RigMotion:
    """The commands of a push: closed fingers lowered straight down at the stroke's start
    from ``clear_height`` (m, z in W the gripper's lowest point clears), swept along the
    stroke at the approach speed (slowly: objects slide instead of flying), raised."""
    ex = execution
    X_low, X_end = stroke.X_WG(stroke.p_start_W), stroke.X_WG(stroke.p_end_W)
    R = X_low.rotation()
    z_start = max(X_low.translation()[2], clear_height - WSG_50.lowest_point_offset(R))
    rise = z_start - X_low.translation()[2]
    X_above = RigidTransform(R, np.r_[X_low.translation()[:2], z_start])
    X_raised = RigidTransform(R, np.r_[X_end.translation()[:2], z_start])
    knots = [(0.0, X_above)]
    phases = []
    for name, X, d, v in (("lower", X_low, rise, ex.move_speed),
                          ("sweep", X_end, stroke.distance, ex.approach_speed),
                          ("raise", X_raised, rise, ex.move_speed)):
        t0 = knots[-1][0]
        knots.append((t0 + _move_time(d, v, ex), X))
        phases.append((name, t0, knots[-1][0]))
    t = np.array([k[0] for k in knots])
    q = np.array([rig.base_positions(X, R) for _, X in knots]).T
    base = PiecewisePolynomial.CubicHermite(t, q, np.zeros_like(q))
    closed = -rig.gains.finger_overclose
    opening = PiecewisePolynomial.ZeroOrderHold([0.0, t[-1] + 1.0], np.array([[closed, closed]]))
    return RigMotion(phases=tuple(phases), base=base, opening=opening, R_WN=R, q_open=0.0)


def shake_samples(q_hold: np.ndarray, t0: float, ex: ExecutionSpec):
    """Knots of a shake about ``q_hold``: x_W, y_W translation and every rotation joint.

    Each axis oscillates at ``shake_frequency`` under a sin^2 envelope over the
    whole shake, so it starts and ends at rest at ``q_hold``; 16 knots per
    cycle, with exact velocities. Returns (t (K,), q (K, 6), v (K, 6)).
    """
    omega = 2.0 * math.pi * ex.shake_frequency
    duration = ex.shake_cycles / ex.shake_frequency
    tau = np.arange(16 * ex.shake_cycles + 1) / (16 * ex.shake_frequency)
    amplitude = np.array([ex.shake_amplitude, ex.shake_amplitude, 0.0,
                          ex.shake_angle, ex.shake_angle, ex.shake_angle])
    phase = np.array([0.0, 0.5 * math.pi, 0.0, 0.0, 0.5 * math.pi, math.pi])
    envelope = np.sin(math.pi * tau / duration) ** 2
    d_envelope = (math.pi / duration) * np.sin(2.0 * math.pi * tau / duration)
    wave = np.sin(omega * tau[:, None] + phase)
    d_wave = omega * np.cos(omega * tau[:, None] + phase)
    q = q_hold + amplitude * envelope[:, None] * wave
    v = amplitude * (d_envelope[:, None] * wave + envelope[:, None] * d_wave)
    return t0 + tau, q, v


def pile_top(state: SceneState, X_WG: RigidTransform, pregrasp_distance: float) -> float:
    """m, a bound on the highest point of the objects near the gripper's path.

    Near means within the object's bounding radius plus the gripper's reach
    (``WSG_50.reach``) plus the pre-grasp distance, horizontally, of the grasp
    point; the bound is the object's origin height plus its bounding radius.
    """
    if not len(state.objects):
        return -math.inf
    radii = np.array([o.bounding_radius for o in state.objects])
    p_WO = np.asarray(state.X_WO)[:, :3, 3]
    d = np.linalg.norm(p_WO[:, :2] - X_WG.translation()[:2], axis=1)
    near = d <= radii + WSG_50.reach + pregrasp_distance
    return float(np.max(p_WO[near, 2] + radii[near])) if near.any() else -math.inf
