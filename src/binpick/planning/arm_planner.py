"""Keyframes and motions of the iiwa station: picks, places, pushes, the way home.

A pick of grasp X_WG from the home pose is one Motion with the phases

    transit   home -> the entry: the pre-grasp pose backed off along -y_G until the
              fingertips clear the source bin's rim, and the highest point its
              cameras see, by ENTRY_CLEARANCE
    enter     straight line down the approach axis to the pre-grasp (back along -y_G
              by the planner's pregrasp_distance); the joint-space transit never
              sweeps the hand through the pile, which the planning model cannot see
    approach  straight line to X_WG
    close     the fingers close past contact (the grip force saturates at the limit)
    lift      straight up by the rim height plus RIM_CLEARANCE (at least to the carry
              height), so the object's lowest possible point (the floor) clears the rims
    carry     joint-space transit to above a drop point of the other bin
    place     down to just above the target pile: the object's lowest possible point
              (the source floor, as seen from the grasp) PLACE_CLEARANCE over the
              highest point the target bin's cameras see near the drop point
    release   the fingers open
    retreat   back up to the carry pose
    home      transit back to the home pose

The place is a guarded move: a joint error beyond the tracking tolerance on the
way down means the held object met the target pile (or a wall) early, so the
fingers open where the arm stopped and the pick goes on with the retreat and
home (``release_on_contact``) instead of carrying the object home.

The place keeps the falls short: released at the carry height, objects hit the
floor at about 2 m/s, and near-flat landings at that speed rebound out of the
bin in the simulator (``benchmarks/bench_impacts.py``). Without a view of the
target pile, or with a hand that had to turn for the drop, the fingers open at
the carry pose instead.

Every joint-space transit is collision-checked (straight, else via home, else via
the pose ABOVE its goal);
IK failure or no path makes the pick fail with a reason, and the task planner
moves on to the next-best grasp. A push is the same kind of Motion: closed
hand beside the cluster, a slow sweep toward the bin centre, up, home.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix

from binpick.models.bins import BinGeometry
from binpick.models.gripper import WSG_50
from binpick.planning.ik import R_FLIP, ArmIk
from binpick.planning.motion import Motion, MotionBuilder, solve_line
from binpick.planning.push import PushStroke, top_down
from binpick.planning.transit import TransitChecker
from binpick.spec import Scenario

# m, how far past fully closed the finger command goes, so the grip force
# saturates at the actuator limit however thin the object.
FINGER_OVERCLOSE = 0.02
# s, the wait after the fingers' opening ramp before the hand moves on: a placed
# object falls its 2 cm (PLACE_CLEARANCE) in 64 ms, and the finger PD (4000 N/m,
# 40 N s/m) follows its ramp within about 20 ms.
RELEASE_SETTLE = 0.1
# m: a transit that is not free straight or via home goes through the pose this far
# above its goal (the way a hand drops into a bin from above).
ABOVE = 0.15
# m: the lift raises the grasp by the source bin's rim height plus this, so that even
# an object that reached down to the floor clears the rim while it is carried. The carry
# eats into it: its joint-space path dips up to 2 cm below the lift, the arm lags 1-2 cm
# at speed, and a bottle held by its top swings 20 deg in the grip (its bottom edge 1.6 cm
# lower). At 5 cm, mustard bottles held that way caught the target bin's outer wall and
# tripped the tracking check (about one pick in 140 in every station run).
RIM_CLEARANCE = 0.08
# m: the lift clearances a pick tries, highest first: where 8 cm cannot be planned (a lift
# line or a drop pose out of reach; 7 picks of 139 in a 4 x 300 s run had no candidate
# left), 5 cm.
RIM_CLEARANCES = (RIM_CLEARANCE, 0.05)
# m: the carry and the way home from a drop keep this clear of the bins and cameras
# where they can: the arm tracks within 1-2 cm at speed, and checked at zero, link 6
# grazed a camera mid-carry and knocked the held object out of the cell.
CARRY_CLEARANCE = 0.02
# m: a pick's joint-space transit ends with the fingertips this far above the source
# bin's rim and its pile; a straight line down the approach axis takes them on to the
# pre-grasp. Transits straight to the pre-grasp swept the fingers through neighbouring
# objects, and ones that ended just over the rim through a box standing taller.
ENTRY_CLEARANCE = 0.03
# m: a placed object's lowest possible point stops this far above the target pile.
PLACE_CLEARANCE = 0.02
# m: the target pile's height is its highest point within this of the drop point (about
# half the longest object of the shipped sets, which a grasp holds near its middle).
PLACE_RADIUS = 0.1
# |cos| of the approach axis to the vertical above which a hand counts as vertical.
VERTICAL_COS = 0.98
# m: a place shorter than this is not worth its two moves: the fingers open at the carry.
MIN_PLACE_DROP = 0.03
# m: rises straight up the way home tries when the straight move is not free (a hand
# stopped low in a bin after a drop or a tracking error).
HOME_RISES = (0.1, 0.2)
# s: the way back along an aborted motion, when no other way home is free, samples it
# this often (its knots are about as far apart on the lines).
RETRACE_STEP = 0.1


class PlanFailure(enum.StrEnum):
    """Why a motion could not be planned (the attempt's outcome when nothing else works)."""

    IK = "no_ik"
    NO_PATH = "no_path"


@dataclass(frozen=True)
class PlannedMotion:
    """motion, or the failure; grasp_index: which candidate it was planned for."""

    motion: Motion | None
    failure: PlanFailure | None = None
    detail: str = ""

    @property
    def ok(self) -> bool:
        return self.motion is not None


class ArmPlanner:
    """Plans the station's motions. ``ik`` and ``transit`` work on two planning models
    of the same station (see ``StationBuilder(..., robot_diagram=True)``)."""

    def __init__(self, scenario: Scenario, ik: ArmIk, transit: TransitChecker,
                 bins: tuple[BinGeometry, BinGeometry]):
        self.scenario = scenario
        self.ik, self.transit, self.bins = ik, transit, bins
        self.arm_spec = scenario.station.arm
        self.planner_spec = scenario.station.planner
        self.execution = scenario.execution
        self.home = np.array(self.arm_spec.home, float)
        self.v_limit = self.arm_spec.speed_fraction * ik.arm.v_max
        self.q_open = min(0.5 * scenario.grasp.opening, WSG_50.finger_travel)

    def builder(self, t: float, q: np.ndarray, opening: float) -> MotionBuilder:
        return MotionBuilder(t, q, opening, self.v_limit, self.arm_spec.cartesian_speed,
                             self.arm_spec.acceleration_limit)

    # ------------------------------------------------------------------ picks
    def pick(self, t: float, q: np.ndarray, X_WG: RigidTransform, target: BinGeometry,
             p_drop_W: np.ndarray, rng: np.random.Generator,
             surface_z: float | None = None,
             pile_top_z: float | None = None) -> PlannedMotion:
        """The whole pick-and-place of grasp ``X_WG`` from q (7,), ending at home.
        surface_z: m, z in W of the target pile's top near the drop point (None: the
        fingers open at the carry height). pile_top_z: m, z in W of the source pile's
        highest point (None: the entry clears the rim only)."""
        grasp = self.ik.solve(X_WG, [q, self.home], self.q_open, rng)
        if not grasp.ok:
            return PlannedMotion(None, PlanFailure.IK, "grasp pose")
        R = X_WG.rotation()
        if grasp.flipped:
            R = R.multiply(R_FLIP)
        X_grasp = RigidTransform(R, X_WG.translation())
        y_G = R.col(1)
        X_pre = RigidTransform(R, X_WG.translation()
                               - self.scenario.grasp.pregrasp_distance * y_G)
        pre = self.ik.solve(X_pre, [grasp.q], self.q_open, flips=False)
        if not pre.ok:
            return PlannedMotion(None, PlanFailure.IK, "pre-grasp pose")
        approach = solve_line(self.ik, pre.q, X_pre, X_grasp, self.q_open)
        if approach is None:
            return PlannedMotion(None, PlanFailure.IK, "approach line")
        source = min(self.bins, key=lambda b: np.linalg.norm(
            np.subtract(b.p_WB[:2], X_WG.translation()[:2])))
        for clearance in RIM_CLEARANCES:  # the highest lift that can be planned
            transport = self._transport(approach[-1], X_grasp, source, target, p_drop_W,
                                        clearance, surface_z)
            if not isinstance(transport, PlannedMotion):
                break
        else:
            return transport  # the last clearance's failure
        z_lift, lift, carry, drop, place, back = transport
        # The entry, once the rest is reachable.
        X_entry, enter = self._entry(pre.q, X_pre, source, pile_top_z)
        to_pre = self.transit_to(q, enter[0], X_entry, self.q_open)
        if to_pre is None and len(enter) > 1:  # no way to the entry: straight to the pre-grasp
            X_entry, enter = X_pre, [pre.q]
            to_pre = self.transit_to(q, pre.q, X_pre, self.q_open)
        if to_pre is None:
            return PlannedMotion(None, PlanFailure.NO_PATH, "transit")
        ex = self.execution
        b = self.builder(t, q, self.q_open)
        b.joint_move("transit", to_pre)
        if len(enter) > 1:
            b.line("enter", enter, float(np.linalg.norm(X_pre.translation()
                                                          - X_entry.translation())))
        b.line("approach", approach, self.scenario.grasp.pregrasp_distance)
        b.fingers("close", -FINGER_OVERCLOSE, ex.closing_speed, ex.close_settle_time)
        b.line("lift", lift, z_lift - X_grasp.translation()[2])
        b.joint_move("carry", carry)
        if place is not None:
            b.joint_move("place", [place])
        b.fingers("release", self.q_open, ex.closing_speed, RELEASE_SETTLE)
        if place is not None:
            b.joint_move("retreat", [drop], cruise=True)
        b.joint_move("home", back, cruise=True)
        return PlannedMotion(b.build())

    def _transport(self, q_grasp: np.ndarray, X_grasp: RigidTransform, source: BinGeometry,
                   target: BinGeometry, p_drop_W: np.ndarray, clearance: float,
                   surface_z: float | None):
        """(z_lift, lift, carry, drop, place, back) of a pick from grasp X_grasp (held at
        q_grasp) lifted to the source rim plus ``clearance`` (at least the carry height),
        or the PlannedMotion failure that stops it."""
        R = X_grasp.rotation()
        z_lift = max(X_grasp.translation()[2] + source.rim_height + clearance,
                     self.planner_spec.carry_height)
        X_lift = RigidTransform(R, np.r_[X_grasp.translation()[:2], z_lift])
        lift = solve_line(self.ik, q_grasp, X_grasp, X_lift, 0.0)
        if lift is None:
            return PlannedMotion(None, PlanFailure.IK, "lift line")
        drop, kept = self._drop_q(lift[-1], R, target, np.r_[np.asarray(p_drop_W)[:2], z_lift])
        if drop is None:
            return PlannedMotion(None, PlanFailure.IK, "drop pose")
        # The object reaches at most down to the source floor below the grasp; a hand that
        # kept its orientation holds it the same way over the target.
        place = None
        if surface_z is not None and kept:
            z_place = (surface_z + X_grasp.translation()[2] - source.p_WB[2]
                       + PLACE_CLEARANCE)
            if z_place <= z_lift - MIN_PLACE_DROP:
                place = self._place_q(drop, np.r_[np.asarray(p_drop_W)[:2], z_place])
        carry = self.transit.path(lift[-1], drop, self.home, 0.0, CARRY_CLEARANCE)
        if carry is None:
            return PlannedMotion(None, PlanFailure.NO_PATH, "carry")
        back = self.transit.path(drop, self.home, self.home, self.q_open, CARRY_CLEARANCE)
        if back is None:
            return PlannedMotion(None, PlanFailure.NO_PATH, "home")
        return z_lift, lift, carry, drop, place, back

    def _entry(self, q_pre: np.ndarray, X_pre: RigidTransform, source: BinGeometry,
               pile_top_z: float | None) -> tuple[RigidTransform, list[np.ndarray]]:
        """(X_entry, the line's q from the entry down to q_pre): the pre-grasp pose backed
        off along -y_G until the fingertips clear the rim, and ``pile_top_z`` unless None, by
        ENTRY_CLEARANCE. Already clear, a hand that does not point down, or no IK along the
        way: (X_pre, [q_pre])."""
        y_G = X_pre.rotation().col(1)
        tip_z = X_pre.translation()[2] + WSG_50.fingertip_y * y_G[2]
        top_z = source.p_WB[2] + source.rim_height
        if pile_top_z is not None:
            top_z = max(top_z, pile_top_z)
        rise = top_z + ENTRY_CLEARANCE - tip_z
        if rise <= 0.0 or y_G[2] > -0.5:  # clear already, or a hand far from vertical
            return X_pre, [q_pre]
        X_entry = RigidTransform(X_pre.rotation(), X_pre.translation() + rise / -y_G[2] * -y_G)
        up = solve_line(self.ik, q_pre, X_pre, X_entry, self.q_open)  # solved from q_pre,
        return (X_pre, [q_pre]) if up is None else (X_entry, up[::-1])  # so it ends there

    def transit_to(self, q_from: np.ndarray, q_to: np.ndarray, X_to: RigidTransform,
                   q_open: float) -> list[np.ndarray] | None:
        """Checked waypoints from q_from to q_to (whose gripper pose is X_to): straight,
        via home, or via the pose ABOVE X_to (then straight down); None if none is free."""
        path = self.transit.path(q_from, q_to, self.home, q_open)
        if path is not None:
            return path
        X_above = RigidTransform(X_to.rotation(), X_to.translation() + [0.0, 0.0, ABOVE])
        above = self.ik.solve(X_above, [q_to], q_open, flips=False)
        if not above.ok or not self.transit.edge_free(above.q, q_to, q_open):
            return None
        head = self.transit.path(q_from, above.q, self.home, q_open)
        return None if head is None else head + [q_to]

    def _drop_q(self, q_seed: np.ndarray, R_grasp: RotationMatrix, target: BinGeometry,
                p_drop_W: np.ndarray) -> tuple[np.ndarray | None, bool]:
        """(q with G at ``p_drop_W``, above the drop point at the lift's height, or None;
        whether G kept the grasp's orientation): the grasp's own orientation if reachable
        (the object keeps its pose in the hand), else top-down."""
        p = np.asarray(p_drop_W, float)
        # A flip turns the hand about its approach axis: the object's heights stay only if
        # that axis is vertical.
        vertical = abs(R_grasp.col(1)[2]) > VERTICAL_COS
        for kept, X in ((True, RigidTransform(R_grasp, p)),
                        (False, top_down(p, target.yaw_WB))):
            result = self.ik.solve(X, [q_seed, self.home], 0.0)
            if result.ok:
                return result.q, kept and (vertical or not result.flipped)
        return None, False

    def _place_q(self, q_drop: np.ndarray, p_place_W: np.ndarray) -> np.ndarray | None:
        """q with G at ``p_place_W`` (straight below the drop pose, in its orientation),
        reached from q_drop by a free joint-space move, or None."""
        R_drop = self.ik.X_WG(q_drop).rotation()
        result = self.ik.solve(RigidTransform(R_drop, np.asarray(p_place_W, float)), [q_drop],
                               0.0, flips=False)
        if not result.ok or not self.transit.edge_free(q_drop, result.q, 0.0):
            return None
        return result.q

    def release_on_contact(self, motion: Motion, t: float, q: np.ndarray) -> Motion | None:
        """The rest of pick ``motion`` after its place stopped short at q (the held object
        met the target pile): the fingers open here, then the retreat up to the drop pose
        (back along the checked place move) and the checked way home from there, which
        the pick planned too; None if that way is gone."""
        q_drop = motion.q_at(motion.end_of("carry"))
        back = self.transit.path(q_drop, self.home, self.home, self.q_open, CARRY_CLEARANCE)
        if back is None:
            return None
        b = self.builder(t, q, motion.opening_at(t))
        b.fingers("release", self.q_open, self.execution.closing_speed, RELEASE_SETTLE)
        b.joint_move("retreat", [q_drop], cruise=True)
        b.joint_move("home", back, cruise=True)
        return b.build()

    # ------------------------------------------------------------- homing
    def go_home(self, t: float, q: np.ndarray, opening: float,
                came_along: Motion | None = None) -> PlannedMotion:
        """A checked move home from q: straight; else straight up by each of HOME_RISES
        first; else the optimised path (``TransitChecker.optimised``); else back along
        ``came_along`` (the motion that brought the arm to q at t) to its first pose with
        a checked edge home; else no path. The fingers keep ``opening`` on the way (what
        is held stays held) and open at home."""
        q_open = max(opening, 0.0)
        path = [self.home] if self.transit.edge_free(q, self.home, q_open) else None
        X_now = self.ik.X_WG(q)
        # A hand already touching a bin can only rise out of it: that first edge is then
        # taken as it is (the way up is the way out of the contact).
        stuck = path is None and not self.transit.config_free(q, q_open)
        for rise in HOME_RISES if path is None else ():
            X_up = RigidTransform(X_now.rotation(), X_now.translation() + [0.0, 0.0, rise])
            up = self.ik.solve(X_up, [q], q_open, flips=False)
            if (up.ok and (stuck or self.transit.edge_free(q, up.q, q_open))
                    and self.transit.edge_free(up.q, self.home, q_open)):
                path = [up.q, self.home]
                break
        if path is None:
            path = self.transit.optimised(q, self.home, self.home, q_open)
        if path is None and came_along is not None:
            path = self._retrace(came_along, t, q_open)
        if path is None:
            return PlannedMotion(None, PlanFailure.NO_PATH, "home")
        b = self.builder(t, q, opening)
        b.joint_move("home", path)
        b.fingers("open", self.q_open, self.execution.closing_speed)
        return PlannedMotion(b.build())

    def _retrace(self, motion: Motion, t: float, q_open: float) -> list[np.ndarray] | None:
        """Waypoints back along ``motion`` from t (every RETRACE_STEP of it, the way the
        arm came, which it has just travelled) to its latest pose with a checked edge
        home, then home; None if no pose of it has one."""
        times = np.arange(t, motion.start_time, -RETRACE_STEP)[1:]
        path = []
        for tk in np.r_[times, motion.start_time]:
            path.append(motion.q_at(tk))
            if self.transit.edge_free(path[-1], self.home, q_open):
                return path + [self.home]
        return None

    # ------------------------------------------------------------------ push
    def push(self, t: float, q: np.ndarray, stroke: PushStroke, rng: np.random.Generator,
             opening: float | None = None) -> PlannedMotion:
        """The closed hand lowered at the stroke's start, swept along it, lifted, and home.
        opening: m, the fingers' now (None: open). The hand closes on its way out where
        that way is clear with the fingers open too, else before it; it stays closed at
        home, where the next pick opens it as it leaves."""
        X_low = stroke.X_WG(stroke.p_start_W)
        X_above = RigidTransform(X_low.rotation(), X_low.translation() + [0.0, 0.0, 0.12])
        X_end = stroke.X_WG(stroke.p_end_W)
        X_up = RigidTransform(X_low.rotation(), X_end.translation() + [0.0, 0.0, 0.12])
        above = self.ik.solve(X_above, [q, self.home], 0.0, rng)
        if not above.ok:
            return PlannedMotion(None, PlanFailure.IK, "push start")
        R = X_above.rotation()
        if above.flipped:
            R = R.multiply(R_FLIP)
        X_low, X_end, X_up = (RigidTransform(R, X.translation()) for X in (X_low, X_end, X_up))
        X_above = RigidTransform(R, X_above.translation())
        down = solve_line(self.ik, above.q, X_above, X_low, 0.0)
        sweep = None if down is None else solve_line(self.ik, down[-1], X_low, X_end, 0.0)
        up = None if sweep is None else solve_line(self.ik, sweep[-1], X_end, X_up, 0.0)
        if up is None:
            return PlannedMotion(None, PlanFailure.IK, "push lines")
        to_start = self.transit.path(q, above.q, self.home, 0.0)
        back = self.transit.path(up[-1], self.home, self.home, 0.0)
        if to_start is None or back is None:
            return PlannedMotion(None, PlanFailure.NO_PATH, "push transit")
        close_along = all(self.transit.edge_free(a, b, self.q_open)
                          for a, b in zip([q] + to_start[:-1], to_start))
        b = self.builder(t, q, self.q_open if opening is None else opening)
        b.fingers("close", -FINGER_OVERCLOSE, self.execution.closing_speed, along=close_along)
        b.joint_move("transit", to_start)
        b.line("lower", down, 0.12)
        slow = self.arm_spec.cartesian_speed
        b.cartesian_speed = 0.25 * slow  # sweep slowly: objects slide instead of flying
        b.line("sweep", sweep, stroke.distance)
        b.cartesian_speed = slow
        b.line("raise", up, 0.12)
        b.joint_move("home", back, cruise=True)
        return PlannedMotion(b.build())
