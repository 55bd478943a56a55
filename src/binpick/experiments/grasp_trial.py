"""Execute one grasp with the floating WSG 50 in physics and judge the outcome.

``run_grasp_trial(state, X_WG)`` builds the station of ``state`` (bins plus
free objects) with the floating gripper rig and runs the grasp motion of
``binpick.planning.floating_motion``, every move driven by the rig's
PD-controlled actuators (never teleported). The shared attempt judge
(``binpick.experiments.judge``) classifies the outcome from the physics
alone. A gripper that closes fully while touching no object stops there; on
the way to the grasp pose, touching a bin or being blocked (base error >
blocked_tolerance) aborts the trial as collision_abort.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator

from binpick.errors import ScenarioError
from binpick.experiments.judge import AttemptJudge, GraspStatus
from binpick.models.gripper import WSG_50
from binpick.models.objects import ObjectSpec
from binpick.models.poses import as_rigid_transform
from binpick.planning.floating_motion import (
    LIFT_PHASES,
    PRE_GRASP_PHASES,
    GraspMotion,
    RigMotion,
    pile_top,
    plan_motion,
)
from binpick.scene.state import SceneState, SceneTimings
from binpick.spec import ExecutionSpec, Scenario
from binpick.station.builder import StationBuilder
from binpick.station.floating_gripper import GripperRig, connect_rig
from binpick.station.meshcat import save_recording, start_recording

log = logging.getLogger(__name__)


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


def run_grasp_trial(state: SceneState, X_WG, *, scenario: Scenario | None = None,
                    execution: ExecutionSpec | None = None,
                    cost_terms: dict[str, float] | None = None,
                    meshcat=None, record: str | None = None,
                    frozen: Sequence[int] = (),
                    fixtures: Sequence[tuple[ObjectSpec, np.ndarray]] = ()) -> GraspOutcome:
    """Execute grasp pose ``X_WG`` (RigidTransform or (4, 4), m, in W) on ``state``.

    scenario: physics and bin from here (default ``state.scenario``);
    execution: default ``scenario.execution``. meshcat shows the trial live,
    ``record`` (an HTML path) also saves a replay. frozen: indices of objects welded
    where they lie (``far_objects``: those the gripper cannot reach stay put anyway,
    and a pile with fewer free bodies simulates faster); the outcome still indexes
    every object of ``state``.
    Returns a GraspOutcome; a physics blow-up is a status, not an exception.
    """
    if len(frozen):
        return _with_frozen(state, X_WG, frozen, scenario=scenario, execution=execution,
                            cost_terms=cost_terms, meshcat=meshcat, record=record)
    t_build = time.perf_counter()
    scenario = (scenario or state.scenario).validate()
    execution = execution or scenario.execution
    execution.validate()
    X_WG = as_rigid_transform(X_WG, "X_WG")
    pregrasp = scenario.grasp.pregrasp_distance
    q_open = min(0.5 * scenario.grasp.opening, WSG_50.finger_travel)

    def plan(rig: GripperRig, rim_z: float) -> GraspMotion:
        clear_height = max(rim_z, pile_top(state, X_WG, pregrasp)) + execution.start_clearance
        return plan_motion(X_WG, execution, clear_height, rig, q_open, pregrasp)

    sim = build_rig_simulation(state, scenario, execution, plan, meshcat, fixtures)
    plant_context, monitor, diagram = sim.plant_context, sim.judge, sim.diagram
    build_wall = time.perf_counter() - t_build

    t_sim = time.perf_counter()
    verdict = _simulate(sim, execution)
    simulate_wall = time.perf_counter() - t_sim
    if meshcat is not None and record:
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


def _with_frozen(state: SceneState, X_WG, frozen: Sequence[int], **kwargs) -> GraspOutcome:
    """``run_grasp_trial`` with the objects ``frozen`` welded, indices mapped back."""
    n = len(state.objects)
    frozen = sorted(set(int(i) for i in frozen))
    if frozen and not (0 <= frozen[0] and frozen[-1] < n):
        raise ScenarioError(f"frozen={frozen}; expected object indices in [0, {n})")
    X_WO = np.asarray(state.X_WO, float)
    fixtures = [(state.objects[i], X_WO[i]) for i in frozen]
    outcome = run_grasp_trial(state.without(frozen), X_WG, fixtures=fixtures, **kwargs)
    back = np.setdiff1d(np.arange(n), frozen)  # the free objects' indices in ``state``
    X_final = X_WO.copy()
    if len(outcome.X_WO_final) == len(back):
        X_final[back] = outcome.X_WO_final
    return dataclasses.replace(
        outcome, lifted=tuple(int(back[i]) for i in outcome.lifted),
        held_at_close=tuple(int(back[i]) for i in outcome.held_at_close),
        outside=tuple(int(back[i]) for i in outcome.outside), X_WO_final=X_final)


def far_objects(state: SceneState, X_WG: np.ndarray, reach: float, clear_height: float,
                pregrasp: float) -> list[int]:
    """Indices of the objects farther than ``reach`` (m) from every point of the
    gripper's way in: straight down from ``clear_height`` (m, z in W) above the
    pre-grasp pose, then along y_G to X_WG (4, 4), whose fingertips reach
    ``WSG_50.tip_y_range[1]`` further. An object's distance is its centre's, less its
    bounding radius."""
    X_WG = np.asarray(X_WG, float)
    p_grasp = X_WG[:3, 3]
    p_tip = p_grasp + WSG_50.tip_y_range[1] * X_WG[:3, 1]
    p_pre = p_grasp - pregrasp * X_WG[:3, 1]
    p_top = np.array([p_pre[0], p_pre[1], max(clear_height, p_pre[2])])
    centres = np.asarray(state.X_WO, float)[:, :3, 3]
    radius = np.array([o.bounding_radius for o in state.objects])
    d = np.minimum(_segment_distance(centres, p_pre, p_top),
                   _segment_distance(centres, p_tip, p_pre))
    return [int(i) for i in np.flatnonzero(d - radius > reach)]


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(N,) m, distance of points p (N, 3) to the segment from a to b."""
    ab = b - a
    t = np.clip((p - a) @ ab / max(float(ab @ ab), 1e-12), 0.0, 1.0)
    return np.linalg.norm(p - (a + t[:, None] * ab), axis=1)


@dataclass
class RigSimulation:
    """A floating-gripper trial, built and initialised, ready to advance."""

    simulator: Simulator
    diagram: object
    plant_context: object
    rig: GripperRig
    commander: object
    motion: RigMotion
    judge: AttemptJudge

    def check_times(self, period: float) -> np.ndarray:
        """s, the times the trial inspects the simulation: every ``period`` to the end."""
        n = int(math.ceil(self.motion.duration / period - 1e-9))
        return np.minimum(np.arange(1, n + 1) * period, self.motion.duration)

    def advance(self, t: float) -> str:
        """Advance to ``t``; "" or why the simulation is no longer usable (a failed
        step or a blow-up the judge sees)."""
        try:
            self.simulator.AdvanceTo(t)
        except RuntimeError as e:  # e.g. the contact solver failed to converge
            return f"simulator failed: {str(e)[:200]}"
        return self.judge.blow_up(self.plant_context)


def build_rig_simulation(state: SceneState, scenario: Scenario, execution: ExecutionSpec,
                         plan: Callable[[GripperRig, float], RigMotion],
                         meshcat=None, fixtures: Sequence[tuple[ObjectSpec, np.ndarray]] = (),
                         ) -> RigSimulation:
    """The station of ``state`` with the floating gripper, driven by ``plan(rig, rim_z)``
    (rim_z: m, the receiving bin's rim height in W), its objects at ``state.X_WO``;
    ``fixtures`` are (object, X_WO (4, 4)) welded to the world."""
    if scenario.scene.planar:
        raise ScenarioError("scene.planar=True: the floating-gripper trial needs a 3D scene")
    X_WO0 = np.asarray(state.X_WO, float)
    if X_WO0.shape != (len(state.objects), 4, 4):
        raise ScenarioError(f"state.X_WO has shape {X_WO0.shape}; expected "
                            f"({len(state.objects)}, 4, 4)")
    sb = StationBuilder(scenario)
    sb.add_objects(state.objects)
    for i, (spec, X_WO) in enumerate(fixtures):
        sb.add_fixed_object(spec, f"fixture{i:02d}_{spec.name}", as_rigid_transform(X_WO, "X_WO"))
    rig = sb.add_floating_gripper(execution.closing_force)
    sb.finalize()
    plant = sb.plant
    target = sb.receiving_bin
    rim_z = target.p_WB[2] + target.rim_height
    motion = plan(rig, rim_z)
    commander = connect_rig(sb.builder, rig, motion.base, motion.opening)
    if meshcat is not None:
        sb.add_meshcat(meshcat, look_into=sb.bins[scenario.scene.bin_index])
    scene = sb.build()
    simulator = Simulator(scene.diagram)
    plant_context = plant.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    for body, X in zip(scene.bodies, X_WO0):
        plant.SetFreeBodyPose(plant_context, body, RigidTransform(X))
    rig.set_nominal_orientation(plant_context, motion.R_WN)
    rig.set_base_positions(plant_context, motion.base.value(0.0)[:, 0])
    rig.set_opening(plant_context, motion.q_open)
    simulator.Initialize()
    if meshcat is not None:
        start_recording(scene.diagram)
    judge = AttemptJudge(plant, rig.bodies, rig.finger_bodies, scene.bodies, target, rim_z,
                         X_WO0, execution.lift_height, execution.lifted_fraction,
                         WSG_50.min_pad_width)
    return RigSimulation(simulator, scene.diagram, plant_context, rig, commander, motion, judge)


@dataclass
class _Verdict:
    status: GraspStatus | None
    reason: str
    phase: str
    t: float


def _simulate(sim: RigSimulation, execution: ExecutionSpec) -> _Verdict:
    """Advance in check periods, stopping early on an abort or a blow-up."""
    motion, monitor, rig, plant_context = sim.motion, sim.judge, sim.rig, sim.plant_context
    t_close_end = motion.end_of("close")
    close_checked = False
    t = 0.0
    for t in sim.check_times(execution.check_period):
        phase = motion.phase_at(t - 1e-9)
        problem = sim.advance(t)
        if problem:
            return _Verdict(GraspStatus.BLEW_UP, problem, phase, t)
        if phase in PRE_GRASP_PHASES:
            problem = _collision(plant_context, monitor, rig, sim.commander, motion, t,
                                 execution)
            if problem:
                return _Verdict(GraspStatus.COLLISION_ABORT, f"{problem} during {phase}",
                                phase, t)
        if not close_checked and t >= t_close_end - 1e-9:
            close_checked = True
            if monitor.record_close(plant_context, rig.pad_width(plant_context)):
                # Closed on nothing and touching nothing: nothing can be lifted.
                # The verdict belongs to the close, even if this check fell just after it.
                return _Verdict(GraspStatus.MISS, "the fingers closed on nothing", "close", t)
        if phase in LIFT_PHASES:
            monitor.track_lift(plant_context)
    return _Verdict(None, "", motion.phases[-1][0], t)


def _collision(plant_context, judge: AttemptJudge, rig: GripperRig, commander,
               motion: GraspMotion, t: float, execution: ExecutionSpec) -> str:
    """Why the pre-grasp motion must stop now: a bin touched, or the base blocked."""
    if judge.gripper_touches_bin(plant_context):
        return "the gripper touched a bin"
    q_desired, _ = commander.commanded(t)
    p_desired = rig.pose_from_base(q_desired[:6], motion.R_WN).translation()
    error = np.linalg.norm(rig.X_WG(plant_context).translation() - p_desired)
    if error > execution.blocked_tolerance:
        return f"the gripper was blocked ({error * 1e3:.1f} mm from its command)"
    return ""
