"""Execute one grasp with the floating WSG 50 in physics and judge the outcome.

``run_grasp_trial(state, X_WG)`` rebuilds the settled scene of ``state``
(bins plus free objects) with the floating gripper rig, then runs, with
every motion driven by the rig's PD-controlled actuators (never teleported):

1. start open, above the pre-grasp pose (clear of the bin rim and the pile);
2. move down to the pre-grasp pose, backed off grasp.pregrasp_distance along -y_G;
3. approach along y_G to the grasp pose X_WG;
4. close the fingers with the force limit ``closing_force``;
5. lift ``lift_height`` straight up in W; hold; optionally shake; hold again.

The outcome comes from the physics alone (object poses and contact results):

- success: exactly one object lifted (risen >= lifted_fraction * lift_height,
  origin above the bin rim) and touching both fingers at the end;
- double_pick: two or more objects lifted;
- miss: the fingers closed on nothing (or what was lifted is not between them);
  a gripper that closes fully while touching no object stops there;
- slip: an object was held at the close or lifted, and nothing is lifted at the end;
- collision_abort: on the way to the grasp pose the gripper touched a bin or
  was blocked (base error > blocked_tolerance); the trial stops there;
- blew_up: non-finite state, a body flung out of the world, or a solver failure.
"""

from __future__ import annotations

import enum
import logging
import math
import time
from dataclasses import dataclass, field, replace

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.trajectories import PiecewisePolynomial

from binpick.config import Scenario
from binpick.errors import ScenarioError
from binpick.experiments.spec import ExecutionSpec
from binpick.models.bins import BinGeometry
from binpick.scene.drop import WORLD_RADIUS, build_scene_plant
from binpick.scene.state import QualityReport, SceneState, SceneTimings
from binpick.station.floating_gripper import WSG, GripperRig, add_floating_wsg, connect_rig

log = logging.getLogger(__name__)

# An object this far below the bin floor (m) has fallen out of the station.
FALLEN_DEPTH = 0.1
# m: a closed width within this of fully closed means the fingers hold nothing.
EMPTY_WIDTH_TOLERANCE = 1e-3
# Rotation matrices within this of orthonormal (Frobenius norm) are accepted as poses.
ROTATION_TOLERANCE = 1e-6


class GraspStatus(enum.StrEnum):
    """How a grasp trial ended."""

    SUCCESS = "success"
    DOUBLE_PICK = "double_pick"
    MISS = "miss"
    SLIP = "slip"
    COLLISION_ABORT = "collision_abort"
    BLEW_UP = "blew_up"


# A trial's timings have a scene's fields: build and simulate wall, simulated seconds.
TrialTimings = SceneTimings


@dataclass(frozen=True)
class GraspOutcome:
    """The result of one grasp trial.

    X_WG: (4, 4) the commanded grasp pose (m, in W).
    lifted: indices (into the SceneState's objects) lifted at the end.
    held_at_close: indices touching both fingers when the close ended.
    width_at_close: m, pad-to-pad finger width when the close ended (nan if the
        trial stopped before).
    phase: the phase the trial ended in (``PHASES``).
    X_WO_final: (N, 4, 4) every object's pose at the end of the simulation.
    outside: indices of objects no longer inside the bin at the end (lifted ones included).
    final_max_speed: m/s, the fastest object (not lifted) at the end.
    final_penetration: m, the deepest penetration among the objects left behind
        and the bins at the end (SceneGraph point-pair query; gripper excluded).
    cost_terms: the planner's cost breakdown for this grasp, passed through.
    """

    status: GraspStatus
    X_WG: np.ndarray
    lifted: tuple[int, ...]
    held_at_close: tuple[int, ...]
    width_at_close: float
    timings: TrialTimings
    phase: str
    reason: str = ""
    X_WO_final: np.ndarray = field(default_factory=lambda: np.zeros((0, 4, 4)))
    outside: tuple[int, ...] = ()
    final_max_speed: float = 0.0
    final_penetration: float = 0.0
    cost_terms: dict[str, float] = field(default_factory=dict)

    @property
    def success(self) -> bool:
        return self.status is GraspStatus.SUCCESS


PHASES = ("descend", "approach", "close", "lift", "hold", "shake", "hold_after_shake")
_PRE_GRASP_PHASES = ("descend", "approach")
_LIFT_PHASES = ("lift", "hold", "shake", "hold_after_shake")


@dataclass(frozen=True)
class GraspMotion:
    """The time-scheduled commands of one trial.

    poses: X_WG at start, pre-grasp, grasp and after the lift.
    phases: (name, t_start, t_end) in order, s.
    base: q_base(t) (6,), opening: per-finger opening q(t) (1,), m.
    R_WN: the rig's nominal orientation (the grasp's).
    """

    X_WG_start: RigidTransform
    X_WG_pre: RigidTransform
    X_WG: RigidTransform
    X_WG_lift: RigidTransform
    phases: tuple[tuple[str, float, float], ...]
    base: PiecewisePolynomial
    opening: PiecewisePolynomial
    R_WN: RotationMatrix
    q_open: float = WSG.max_opening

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


def plan_motion(X_WG: RigidTransform, execution: ExecutionSpec, clear_height: float,
                rig: GripperRig, q_open: float, pregrasp_distance: float) -> GraspMotion:
    """The commanded trajectories for grasp pose ``X_WG``.

    clear_height: m, z in W that the gripper's lowest point must clear at the start.
    q_open: m, per-finger opening while approaching: the planner's opening / 2;
    pregrasp_distance: m, the planner's back-off along -y_G. Both come from the
        grasp config, so the fingers move where the planner checked for collisions.
    Each move is a cubic with zero end velocities, timed so its peak speed is
    the spec's speed (1.5x the mean speed).
    """
    ex = execution
    R = X_WG.rotation()
    y_G = R.col(1)
    X_pre = RigidTransform(R, X_WG.translation() - pregrasp_distance * y_G)
    lowest = WSG.lowest_point_offset(R)  # z of the lowest gripper point relative to G
    z_start = max(X_pre.translation()[2], clear_height - lowest)
    X_start = RigidTransform(R, np.r_[X_pre.translation()[:2], z_start])
    X_lift = RigidTransform(R, X_WG.translation() + np.array([0.0, 0.0, ex.lift_height]))

    def move_time(distance: float, speed: float) -> float:
        return max(1.5 * distance / speed, ex.check_period)

    knots_t, knots_X = [0.0], [X_start]
    phases = []

    def add(name: str, X_end: RigidTransform, duration: float) -> None:
        t0 = knots_t[-1]
        knots_t.append(t0 + duration)
        knots_X.append(X_end)
        phases.append((name, t0, t0 + duration))

    add("descend", X_pre, move_time(z_start - X_pre.translation()[2], ex.move_speed))
    add("approach", X_WG, move_time(pregrasp_distance, ex.approach_speed))
    overclose = rig.gains.finger_overclose
    close_ramp = (q_open + overclose) / ex.closing_speed
    add("close", X_WG, close_ramp + ex.close_settle_time)
    add("lift", X_lift, move_time(ex.lift_height, ex.lift_speed))
    add("hold", X_lift, max(ex.hold_time, ex.check_period))
    q_knots = [rig.base_positions(X, R) for X in knots_X]
    v_knots = [np.zeros(6) for _ in knots_X]
    if ex.shake and ex.shake_cycles > 0:
        t_shake, q_shake, v_shake = _shake_samples(q_knots[-1], knots_t[-1], ex)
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
    return GraspMotion(X_start, X_pre, X_WG, X_lift, tuple(phases), base, opening, R, q_open)


def _shake_samples(q_hold: np.ndarray, t0: float, ex: ExecutionSpec):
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


def run_grasp_trial(state: SceneState, X_WG, *, scenario: Scenario | None = None,
                    execution: ExecutionSpec | None = None,
                    cost_terms: dict[str, float] | None = None,
                    meshcat=None, record: str | None = None) -> GraspOutcome:
    """Execute grasp pose ``X_WG`` (RigidTransform or (4, 4), m, in W) on ``state``.

    scenario: physics and bin from here (default ``state.scenario``);
    execution: default ``scenario.execution``. meshcat shows the trial live,
    ``record`` (an HTML path) also saves a replay.
    Returns a GraspOutcome; a physics blow-up is a status, not an exception.
    """
    t_build = time.perf_counter()
    scenario = (scenario or state.scenario).validate()
    execution = execution or scenario.execution
    execution.validate()
    X_WG = _as_pose(X_WG)
    if scenario.scene.planar:
        raise ScenarioError("scene.planar=True: the floating-gripper trial needs a 3D scene")
    X_WO0 = np.asarray(state.X_WO, float)
    if X_WO0.shape != (len(state.objects), 4, 4):
        raise ScenarioError(f"state.X_WO has shape {X_WO0.shape}; expected "
                            f"({len(state.objects)}, 4, 4)")

    builder = DiagramBuilder()
    scene = build_scene_plant(scenario, state.objects, finalize=False, builder=builder)
    plant = scene.plant
    rig = add_floating_wsg(plant, scene.scene_graph, scenario.physics, execution.closing_force)
    plant.Finalize()
    target = scene.bins[scenario.scene.bin_index]
    rim_z = target.p_WB[2] + target.rim_height
    pregrasp = scenario.grasp.pregrasp_distance
    clear_height = max(rim_z, _pile_top(state, X_WG, pregrasp)) + execution.start_clearance
    q_open = min(0.5 * scenario.grasp.opening, WSG.max_opening)
    motion = plan_motion(X_WG, execution, clear_height, rig, q_open, pregrasp)
    commander = connect_rig(builder, rig, motion.base, motion.opening)
    if meshcat is not None:
        from binpick.viz.meshcat import add_visualizer

        add_visualizer(builder, scene.scene_graph, meshcat)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    for body, X in zip(scene.bodies, X_WO0):
        plant.SetFreeBodyPose(plant_context, body, RigidTransform(X))
    rig.set_nominal_orientation(plant_context, motion.R_WN)
    rig.set_base_positions(plant_context, motion.base.value(0.0)[:, 0])
    rig.set_opening(plant_context, motion.q_open)
    simulator.Initialize()
    if meshcat is not None:
        from binpick.viz.meshcat import start_recording

        start_recording(diagram)
    monitor = _Monitor(plant, rig, scene.bodies, target, rim_z, X_WO0, execution)
    build_wall = time.perf_counter() - t_build

    t_sim = time.perf_counter()
    verdict = _simulate(simulator, plant_context, motion, commander, monitor, execution)
    simulate_wall = time.perf_counter() - t_sim
    if meshcat is not None and record:
        from binpick.viz.meshcat import save_recording

        save_recording(diagram, meshcat, record)

    X_WO = monitor.object_poses(plant_context)
    if verdict.status is GraspStatus.BLEW_UP:
        lifted, outside, speed, depth = (), tuple(range(len(X_WO))), math.inf, math.inf
    else:
        lifted = monitor.lifted(X_WO)
        outside = monitor.outside(X_WO)
        speed = monitor.max_speed(plant_context, exclude=lifted)
        depth = monitor.penetration(plant_context, exclude=lifted)
    status, reason = verdict.status, verdict.reason
    if status is None:
        status, reason = monitor.classify(plant_context, lifted)
    outcome = GraspOutcome(
        status=status, X_WG=X_WG.GetAsMatrix4(), lifted=lifted,
        held_at_close=monitor.held_at_close, width_at_close=monitor.width_at_close,
        timings=TrialTimings(build_wall, simulate_wall, float(verdict.t)), phase=verdict.phase,
        reason=reason, X_WO_final=X_WO, outside=outside, final_max_speed=speed,
        final_penetration=depth,
        cost_terms=dict(cost_terms or {}),
    )
    log.info("grasp trial: %s (%s) lifted=%s width=%.4f in %.2f s wall (%.2f s simulated)",
             status.value, reason, lifted, monitor.width_at_close, outcome.timings.total_wall,
             verdict.t)
    return outcome


@dataclass
class _Verdict:
    status: GraspStatus | None
    reason: str
    phase: str
    t: float


def _simulate(simulator: Simulator, plant_context, motion: GraspMotion, commander,
              monitor: _Monitor, execution: ExecutionSpec) -> _Verdict:
    """Advance in check periods, stopping early on an abort or a blow-up."""
    t_close_end = motion.end_of("close")
    n_checks = int(math.ceil(motion.duration / execution.check_period - 1e-9))
    close_checked = False
    t = 0.0
    for k in range(1, n_checks + 1):
        t = min(k * execution.check_period, motion.duration)
        phase = motion.phase_at(t - 1e-9)
        try:
            simulator.AdvanceTo(t)
        except RuntimeError as e:  # e.g. the contact solver failed to converge
            return _Verdict(GraspStatus.BLEW_UP, f"simulator failed: {str(e)[:200]}", phase, t)
        problem = monitor.blow_up(plant_context)
        if problem:
            return _Verdict(GraspStatus.BLEW_UP, problem, phase, t)
        if phase in _PRE_GRASP_PHASES:
            q_desired, _ = commander.commanded(t)
            problem = monitor.collision(plant_context, q_desired[:6], motion.R_WN)
            if problem:
                return _Verdict(GraspStatus.COLLISION_ABORT, f"{problem} during {phase}",
                                phase, t)
        if not close_checked and t >= t_close_end - 1e-9:
            close_checked = True
            if monitor.record_close(plant_context):
                # Closed on nothing and touching nothing: nothing can be lifted.
                # The verdict belongs to the close, even if this check fell just after it.
                return _Verdict(GraspStatus.MISS, "the fingers closed on nothing", "close", t)
        if phase in _LIFT_PHASES:
            monitor.track_lift(plant_context)
    return _Verdict(None, "", motion.phases[-1][0], t)


class _Monitor:
    """Reads the plant during a trial: contacts, tracking, what was lifted."""

    def __init__(self, plant, rig: GripperRig, bodies, target: BinGeometry, rim_z: float,
                 X_WO0: np.ndarray, execution: ExecutionSpec):
        self.plant, self.rig, self.bodies = plant, rig, list(bodies)
        self.target, self.rim_z, self.execution = target, rim_z, execution
        self.z0 = X_WO0[:, 2, 3].copy()
        self.floor_z = target.p_WB[2]
        self.object_of = {b.index(): i for i, b in enumerate(self.bodies)}
        self.gripper = {b.index() for b in rig.bodies}
        left, right = rig.finger_bodies
        self.left, self.right = left.index(), right.index()
        self.bin_bodies = {plant.GetBodyByName(f"{name}_body").index()
                           for name in ("bin0", "bin1")}
        self._inspector = None
        self.held_at_close: tuple[int, ...] = ()
        self.width_at_close = math.nan
        self.ever_lifted: set[int] = set()

    # ------------------------------------------------------------- contacts
    def _body_pairs(self, plant_context) -> set[tuple[int, int]]:
        """Unordered (BodyIndex, BodyIndex) pairs in contact now."""
        results = self.plant.get_contact_results_output_port().Eval(plant_context)
        pairs = set()
        for i in range(results.num_point_pair_contacts()):
            info = results.point_pair_contact_info(i)
            pairs.add(_pair(info.bodyA_index(), info.bodyB_index()))
        if results.num_hydroelastic_contacts():
            inspector = self._query_inspector(plant_context)
            for i in range(results.num_hydroelastic_contacts()):
                surface = results.hydroelastic_contact_info(i).contact_surface()
                a = self.plant.GetBodyFromFrameId(inspector.GetFrameId(surface.id_M()))
                b = self.plant.GetBodyFromFrameId(inspector.GetFrameId(surface.id_N()))
                pairs.add(_pair(a.index(), b.index()))
        return pairs

    def _query_inspector(self, plant_context):
        if self._inspector is None:
            query = self.plant.get_geometry_query_input_port().Eval(plant_context)
            self._inspector = query.inspector()
        return self._inspector

    def _between_fingers(self, pairs) -> set[int]:
        touching = {side: {self.object_of[o] for pair in pairs for o in pair
                           if side in pair and o in self.object_of}
                    for side in (self.left, self.right)}
        return touching[self.left] & touching[self.right]

    # --------------------------------------------------------------- checks
    def blow_up(self, plant_context) -> str:
        x = self.plant.GetPositionsAndVelocities(plant_context)
        if not np.all(np.isfinite(x)):
            return "non-finite state"
        p = np.array([self.plant.EvalBodyPoseInWorld(plant_context, b).translation()
                      for b in self.bodies + [self.rig.body]])
        if np.any(np.linalg.norm(p[:, :2], axis=1) > WORLD_RADIUS) or np.any(
                p[:, 2] > WORLD_RADIUS):
            return "a body left the world"
        return ""

    def collision(self, plant_context, q_desired: np.ndarray, R_WN: RotationMatrix) -> str:
        pairs = self._body_pairs(plant_context)
        for a, b in pairs:
            if (a in self.gripper and b in self.bin_bodies) or (
                    b in self.gripper and a in self.bin_bodies):
                return "the gripper touched a bin"
        p_desired = self.rig.pose_from_base(q_desired, R_WN).translation()
        error = np.linalg.norm(self.rig.X_WG(plant_context).translation() - p_desired)
        if error > self.execution.blocked_tolerance:
            return f"the gripper was blocked ({error * 1e3:.1f} mm from its command)"
        return ""

    def record_close(self, plant_context) -> bool:
        """Record the width and what is held; True if the gripper closed empty and
        touches no object."""
        self.width_at_close = self.rig.finger_width(plant_context)
        pairs = self._body_pairs(plant_context)
        self.held_at_close = tuple(sorted(self._between_fingers(pairs)))
        touching = any((a in self.gripper and b in self.object_of)
                       or (b in self.gripper and a in self.object_of) for a, b in pairs)
        return self.width_at_close < WSG.min_width + EMPTY_WIDTH_TOLERANCE and not touching

    def track_lift(self, plant_context) -> None:
        self.ever_lifted |= set(self.lifted(self.object_poses(plant_context)))

    # ---------------------------------------------------------------- state
    def object_poses(self, plant_context) -> np.ndarray:
        return np.array([self.plant.EvalBodyPoseInWorld(plant_context, b).GetAsMatrix4()
                         for b in self.bodies]).reshape(-1, 4, 4)

    def lifted(self, X_WO: np.ndarray) -> tuple[int, ...]:
        z = X_WO[:, 2, 3]
        rise = self.execution.lifted_fraction * self.execution.lift_height
        return tuple(int(i) for i in np.flatnonzero((z - self.z0 >= rise) & (z > self.rim_z)))

    def outside(self, X_WO: np.ndarray) -> tuple[int, ...]:
        p = X_WO[:, :3, 3]
        inside = self.target.contains_xy(p) & (p[:, 2] > self.floor_z - FALLEN_DEPTH) & (
            p[:, 2] < self.rim_z)
        return tuple(int(i) for i in np.flatnonzero(~inside))

    def max_speed(self, plant_context, exclude=()) -> float:
        keep = [b for i, b in enumerate(self.bodies) if i not in set(exclude)]
        if not keep:
            return 0.0
        V = np.array([self.plant.EvalBodySpatialVelocityInWorld(plant_context, b).get_coeffs()
                      for b in keep])
        return float(np.linalg.norm(V[:, 3:], axis=1).max())

    def penetration(self, plant_context, exclude=()) -> float:
        """m, the deepest point-pair penetration not involving the gripper or ``exclude``."""
        query = self.plant.get_geometry_query_input_port().Eval(plant_context)
        inspector = query.inspector()
        skip = self.gripper | {self.bodies[i].index() for i in exclude}
        depth = 0.0
        for pair in query.ComputePointPairPenetration():
            bodies = {self.plant.GetBodyFromFrameId(inspector.GetFrameId(g)).index()
                      for g in (pair.id_A, pair.id_B)}
            if not bodies & skip:
                depth = max(depth, pair.depth)
        return depth

    def classify(self, plant_context, lifted: tuple[int, ...]) -> tuple[GraspStatus, str]:
        if len(lifted) >= 2:
            return GraspStatus.DOUBLE_PICK, f"{len(lifted)} objects lifted"
        if len(lifted) == 1:
            if lifted[0] in self._between_fingers(self._body_pairs(plant_context)):
                return GraspStatus.SUCCESS, "one object held between the fingers"
            return GraspStatus.MISS, "one object lifted but not held between the fingers"
        if self.ever_lifted:
            return GraspStatus.SLIP, f"object(s) {sorted(self.ever_lifted)} lifted, then dropped"
        if self.held_at_close:
            return GraspStatus.SLIP, (f"object(s) {list(self.held_at_close)} held at the close, "
                                      "lost during the lift")
        return GraspStatus.MISS, "the fingers closed on nothing"


def _pair(a, b) -> tuple[int, int]:
    return (a, b) if int(a) <= int(b) else (b, a)


def _pile_top(state: SceneState, X_WG: RigidTransform, pregrasp_distance: float) -> float:
    """m, a bound on the highest point of the objects near the gripper's path.

    Near means within the object's bounding radius plus the gripper's reach
    (``WSG.reach``) plus the pre-grasp distance, horizontally, of the grasp
    point; the bound is the object's origin height plus its bounding radius.
    """
    if not len(state.objects):
        return -math.inf
    radii = np.array([o.bounding_radius for o in state.objects])
    p_WO = np.asarray(state.X_WO)[:, :3, 3]
    d = np.linalg.norm(p_WO[:, :2] - X_WG.translation()[:2], axis=1)
    near = d <= radii + WSG.reach + pregrasp_distance
    return float(np.max(p_WO[near, 2] + radii[near])) if near.any() else -math.inf


def _as_pose(X_WG) -> RigidTransform:
    """Validate a grasp pose given as a RigidTransform or a (4, 4) matrix."""
    if isinstance(X_WG, RigidTransform):
        return X_WG
    X = np.asarray(X_WG, dtype=float)
    if X.shape != (4, 4) or not np.all(np.isfinite(X)):
        raise ScenarioError(f"X_WG has shape {X.shape} or non-finite entries; expected a finite "
                            "(4, 4) homogeneous transform")
    R = X[:3, :3]
    if (np.linalg.norm(R.T @ R - np.eye(3)) > ROTATION_TOLERANCE or np.linalg.det(R) <= 0
            or not np.allclose(X[3], [0, 0, 0, 1])):
        raise ScenarioError("X_WG is not a rigid transform; expected an orthonormal rotation "
                            "with det +1 and last row [0, 0, 0, 1]")
    return RigidTransform(RotationMatrix(R), X[:3, 3])


# ----------------------------------------------------- for the clutter loop


def remove_lifted(state: SceneState, outcome: GraspOutcome,
                  drop_outside: bool = False) -> SceneState:
    """A new SceneState without the objects ``outcome`` lifted.

    The remaining objects take their poses as simulated at the end of the
    trial. ``drop_outside`` also removes objects that ended outside the bin.
    The quality report describes the remaining objects at the end of the trial;
    after a blow-up it says so (``quality.blew_up``) and the poses are not usable.
    """
    if outcome.X_WO_final.shape != (len(state.objects), 4, 4):
        raise ScenarioError(f"outcome has {outcome.X_WO_final.shape[0]} object poses but the "
                            f"state has {len(state.objects)} objects; expected the same scene")
    removed = set(outcome.lifted) | (set(outcome.outside) if drop_outside else set())
    keep = [i for i in range(len(state.objects)) if i not in removed]
    blew_up = outcome.status is GraspStatus.BLEW_UP
    lost = tuple(k for k, i in enumerate(keep) if i in set(outcome.outside))
    quality = QualityReport(
        at_rest=(not blew_up) and outcome.final_max_speed
        < state.scenario.scene.settle.speed_threshold,
        inside_bin=not lost, max_penetration=outcome.final_penetration, lost=lost,
        blew_up=blew_up, max_speed=outcome.final_max_speed,
        reason=outcome.reason if blew_up else "",
        max_penetration_allowed=state.quality.max_penetration_allowed,
    )
    t = outcome.timings
    return replace(
        state, objects=[state.objects[i] for i in keep],
        X_WO=outcome.X_WO_final[keep].copy().reshape(len(keep), 4, 4), quality=quality,
        timings=SceneTimings(t.build_wall, t.simulate_wall, t.sim_time), q_planar=None,
    )
