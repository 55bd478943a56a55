"""Time-parameterised arm motions: joint-space moves and straight Cartesian lines.

A ``Motion`` is what the task planner sends to the arm: the iiwa's joint
positions q(t) (7,) and the WSG's per-finger opening (t) (1,), both in
absolute simulated time, plus named phases. Moves are built in sequence by
``MotionBuilder``:

- joint moves: one cubic per move with zero end velocities, timed so the peak
  joint speed (1.5x the mean for a cubic) is ``speed_fraction`` of the joint's
  SDF velocity limit, and the peak acceleration at most the arm's
  ``acceleration_limit`` (short moves would otherwise whip the wrist); moves away
  from the piles with the hand empty cruise instead (a trapezoidal time law under
  the same limits);
- Cartesian lines (approach, lift, push): IK at points along the line spaced
  by a smooth time law s = 3 tau^2 - 2 tau^3, joined by a cubic Hermite
  spline, peak speed ``cartesian_speed``, slower where a joint would pass the
  same speed or acceleration limit as the joint moves;
- holds, and finger ramps (close, open) at a speed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform
from pydrake.trajectories import PiecewisePolynomial

from binpick.planning.ik import ArmIk

# Knots per metre of Cartesian line (one every 2 cm, at least 3 per line).
LINE_KNOTS_PER_M = 50
# Shortest segment (s): keeps splines well conditioned for zero-length moves.
MIN_SEGMENT = 0.05


@dataclass(frozen=True)
class Motion:
    """q: (7,) rad; opening: (1,) m per finger; phases: (name, t_start, t_end), s."""

    q: PiecewisePolynomial
    opening: PiecewisePolynomial
    phases: tuple[tuple[str, float, float], ...]

    @property
    def start_time(self) -> float:
        return self.q.start_time()

    @property
    def end_time(self) -> float:
        return self.q.end_time()

    def phase_at(self, t: float) -> str:
        for name, _t0, t1 in self.phases:
            if t <= t1 + 1e-9:
                return name
        return self.phases[-1][0] if self.phases else ""

    def end_of(self, name: str) -> float:
        return next(t1 for n, _, t1 in self.phases if n == name)

    def q_at(self, t: float) -> np.ndarray:
        return self.q.value(min(max(t, self.start_time), self.end_time))[:, 0]

    def v_at(self, t: float) -> np.ndarray:
        if t <= self.start_time or t >= self.end_time:
            return np.zeros(self.q.rows())
        return self.q.EvalDerivative(t, 1)[:, 0]

    def opening_at(self, t: float) -> float:
        t = min(max(t, self.opening.start_time()), self.opening.end_time())
        return float(self.opening.value(t)[0, 0])

    @staticmethod
    def hold(t: float, q: np.ndarray, opening: float, duration: float = 1.0) -> Motion:
        """Stay at q with the fingers at ``opening`` from t on."""
        builder = MotionBuilder(t, q, opening, v_limit=np.ones(len(q)))
        builder.hold("hold", duration)
        return builder.build()


class MotionBuilder:
    """Appends moves to a motion starting at time ``t0`` from ``q0`` (7,), ``opening0``."""

    def __init__(self, t0: float, q0: np.ndarray, opening0: float, v_limit: np.ndarray,
                 cartesian_speed: float = 0.25, a_limit: float = np.inf):
        self.v_limit = np.asarray(v_limit, float)
        self.a_limit = float(a_limit)
        self.cartesian_speed = cartesian_speed
        self._t = [float(t0)]
        self._q = [np.asarray(q0, float)]
        self._v = [np.zeros(len(q0))]
        self._open_t = [float(t0)]
        self._open = [float(opening0)]
        self._phases: list[tuple[str, float, float]] = []

    @property
    def t(self) -> float:
        return self._t[-1]

    @property
    def q(self) -> np.ndarray:
        return self._q[-1]

    @property
    def opening(self) -> float:
        return self._open[-1]

    def _knot(self, t: float, q: np.ndarray, v: np.ndarray | None = None) -> None:
        self._t.append(t)
        self._q.append(np.asarray(q, float))
        self._v.append(np.zeros(len(q)) if v is None else np.asarray(v, float))

    def _phase(self, name: str, t0: float) -> None:
        self._phases.append((name, t0, self.t))

    def joint_move(self, name: str, waypoints: list[np.ndarray], cruise: bool = False) -> None:
        """Through each q of ``waypoints`` in turn, stopping at each, along the straight
        joint-space edges (the ones the collision checker passed). cruise: each edge by a
        trapezoidal time law (full acceleration, cruise at the speed limit, full
        deceleration), about a fifth shorter than the cubic under the same limits; for
        moves away from the piles with the hand empty."""
        t0 = self.t
        for q in waypoints:
            if cruise and self._trapezoid(np.asarray(q, float)):
                continue
            dq = np.abs(np.asarray(q, float) - self.q)
            # A cubic peaks at 1.5x the mean speed and 6 dq / T^2 acceleration.
            duration = max(1.5 * float(np.max(dq / self.v_limit)),
                           float(np.sqrt(6.0 * np.max(dq) / self.a_limit)), MIN_SEGMENT)
            self._knot(self.t + duration, q)
        self._hold_opening()
        self._phase(name, t0)

    def _trapezoid(self, q1: np.ndarray) -> bool:
        """Knots of q(t) = q0 + s(t) (q1 - q0) with a trapezoidal s (each piece of s a
        quadratic or a line, which a cubic Hermite between its end knots reproduces);
        False, adding none, for moves shorter than MIN_SEGMENT or with no acceleration
        limit (the cubic takes them)."""
        q0 = self.q
        dq = q1 - q0
        span = np.abs(dq)
        if not np.isfinite(self.a_limit) or float(np.max(span)) < 1e-9:
            return False
        moving = span > 1e-12
        v_s = float(np.min(self.v_limit[moving] / span[moving]))  # 1/s, the limits on ds/dt
        a_s = self.a_limit / float(np.max(span))
        t_acc = min(v_s / a_s, float(np.sqrt(1.0 / a_s)))  # a triangle when it never cruises
        v_peak, s_acc = a_s * t_acc, 0.5 * a_s * t_acc**2
        t_cruise = max((1.0 - 2.0 * s_acc) / v_peak, 0.0)
        if 2.0 * t_acc + t_cruise < MIN_SEGMENT:
            return False
        t0 = self.t
        self._knot(t0 + t_acc, q0 + s_acc * dq, v_peak * dq)
        if t_cruise > 1e-6:
            self._knot(t0 + t_acc + t_cruise, q1 - s_acc * dq, v_peak * dq)
        self._knot(t0 + 2.0 * t_acc + t_cruise, q1)
        return True

    def line(self, name: str, qs: list[np.ndarray], length: float) -> None:
        """A Cartesian line of ``length`` (m) through the IK solutions ``qs``, solved at
        the fractions ``line_fractions(length)`` (the first is the current q): equal time
        steps then trace the smooth time law, peaking at cartesian_speed."""
        self._await_fingers()
        t0 = self.t
        tau = np.linspace(0.0, 1.0, len(qs))
        Q = np.array(qs, float)
        dQ = np.gradient(Q, tau, axis=0)
        ddQ = np.gradient(dQ, tau, axis=0) if len(qs) > 2 else np.zeros_like(dQ)
        # Slower where the joints would pass their limits (a line near a singular pose).
        duration = max(1.5 * length / self.cartesian_speed, MIN_SEGMENT,
                       float(np.max(np.abs(dQ) / self.v_limit)),
                       float(np.sqrt(np.max(np.abs(ddQ)) / self.a_limit)))
        V = dQ / duration  # dq/dt = dq/dtau / T
        V[0] = V[-1] = 0.0  # the time law starts and ends at rest
        for k in range(1, len(qs)):
            self._knot(t0 + duration * tau[k], Q[k], V[k])
        self._hold_opening()
        self._phase(name, t0)

    def hold(self, name: str, duration: float) -> None:
        t0 = self.t
        self._knot(self.t + max(duration, MIN_SEGMENT), self.q)
        self._hold_opening()
        self._phase(name, t0)

    def fingers(self, name: str, opening: float, speed: float, settle: float = 0.0,
                along: bool = False) -> None:
        """Ramp the per-finger opening to ``opening`` (m) at ``speed`` (m/s), arm still,
        then wait ``settle`` (s). along: the ramp starts now and runs alongside the moves
        that follow, with no phase of its own; the next ramp, the next Cartesian line and
        the motion's end wait for it."""
        self._await_fingers()
        t0 = self.t
        ramp = max(abs(opening - self.opening) / speed, MIN_SEGMENT)
        self._open_t.append(t0 + ramp)
        self._open.append(float(opening))
        if along:
            return
        self._knot(t0 + ramp + settle, self.q)
        self._hold_opening()
        self._phase(name, t0)

    def _await_fingers(self) -> None:
        """Hold the arm until a ramp running alongside the moves has ended."""
        if self._open_t[-1] > self.t + 1e-9:
            self._knot(self._open_t[-1], self.q)

    def _hold_opening(self) -> None:
        if self._open_t[-1] < self.t:
            self._open_t.append(self.t)
            self._open.append(self._open[-1])

    def build(self) -> Motion:
        self._await_fingers()
        q = PiecewisePolynomial.CubicHermite(np.array(self._t), np.array(self._q).T,
                                             np.array(self._v).T)
        opening = PiecewisePolynomial.FirstOrderHold(np.array(self._open_t),
                                                     np.array([self._open]))
        return Motion(q, opening, tuple(self._phases))


def line_fractions(length: float) -> np.ndarray:
    """Fractions of a Cartesian line (0 to 1) where IK is solved: s(tau) of the time law."""
    n = max(int(np.ceil(length * LINE_KNOTS_PER_M)), 2) + 1
    tau = np.linspace(0.0, 1.0, n)
    return 3.0 * tau**2 - 2.0 * tau**3


def solve_line(ik: ArmIk, q_start: np.ndarray, X_start: RigidTransform, X_end: RigidTransform,
               q_open: float) -> list[np.ndarray] | None:
    """IK along the straight line from X_start to X_end (same orientation), each point
    seeded by the previous solution, no flips; None if any point fails."""
    p0, p1 = X_start.translation(), X_end.translation()
    qs = [np.asarray(q_start, float)]
    for s in line_fractions(float(np.linalg.norm(p1 - p0)))[1:]:
        X = RigidTransform(X_end.rotation(), p0 + s * (p1 - p0))
        result = ik.solve(X, [qs[-1]], q_open, flips=False)
        if not result.ok:
            return None
        qs.append(result.q)
    return qs
