"""Clearing runs: the iiwa station moves a pile from one bin to the other and back.

``build_clearing_station`` composes the robot cell (bins, pile, cameras, the
iiwa with the WSG 50, one grasp-selection System per bin, the task-planner
state machine, gravity compensation). ``run_clearing`` simulates it for a
span of simulated time and judges every attempt from the ground truth (the
objects' poses, which the planner never reads):

- success: exactly one object moved from the source bin into the target bin;
- double_pick: two or more did;
- miss, slip (``reason`` notes a drop during transport), collision_abort
  (the arm touched a bin or camera body, or the tracking error tripped),
  no_path (no candidate could be planned), push (a push, not a pick);
- blew_up: the simulation failed or the state became non-finite; the run
  stops there with everything so far kept. An object flung out of the cell
  is lost (counted), not a blow-up.

With ``station.turnover`` on, the run also adds objects to the source bin and
retires some from the target bin as it goes (``experiments.turnover``).
"""

from __future__ import annotations

import dataclasses
import enum
import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator
from pydrake.systems.primitives import ConstantVectorSource

from binpick.experiments import dataset
from binpick.experiments.clutter import round_scenario
from binpick.experiments.judge import AttemptJudge
from binpick.experiments.rest_width import too_wide
from binpick.experiments.stats import by_frequency, percentile, wilson
from binpick.experiments.target import NO_TARGET, GraspTarget, grasp_target
from binpick.experiments.turnover import PARKED, Turnover, TurnoverEvent
from binpick.grasping.boxes import OrientedBox
from binpick.loader import from_dict
from binpick.models.gripper import WSG_50
from binpick.models.objects import ObjectSpec
from binpick.planning.arm_planner import ArmPlanner
from binpick.planning.clearing_tree import TreePlanner
from binpick.planning.grasp_selector import GraspSelector
from binpick.planning.ik import ArmIk
from binpick.planning.state_machine import TaskPlanner
from binpick.planning.task_state import Event, EventLog, RobotView
from binpick.planning.transit import TransitChecker
from binpick.runtime import keep_freed_memory
from binpick.scene.drop import draw_scene_objects, generate
from binpick.scene.state import SceneState
from binpick.seeds import Stream
from binpick.spec import Scenario
from binpick.station.builder import Station, StationBuilder
from binpick.station.cameras import camera_body_boxes
from binpick.station.gravity_hold import GravityHold, add_gravity_hold
from binpick.station.iiwa import GravityCompensation
from binpick.station.meshcat import look_at_station, save_recording, start_recording

log = logging.getLogger(__name__)

# The task planners, by ``station.planner.kind``.
PLANNERS = {"fsm": TaskPlanner, "bt": TreePlanner}
# m: an object held this far above a bin's rim is not "in" it (it is in the hand); one
# not held is, up to STACK_ABOVE_RIM: it rests on the bin's pile (a sphere released
# onto a standing cracker box stayed 5 cm over the rim and was counted lost).
IN_BIN_ABOVE_RIM = 0.05
STACK_ABOVE_RIM = 0.4
LOST = -1  # the bins-of code of an object in neither bin (PARKED: waiting off the cell)
IN_HAND = -3  # held between the fingers when the run ended


class ClearOutcome(enum.StrEnum):
    """How one attempt of a clearing run ended (the ground truth)."""

    SUCCESS = "success"
    DOUBLE_PICK = "double_pick"
    MISS = "miss"
    SLIP = "slip"
    COLLISION_ABORT = "collision_abort"
    NO_PATH = "no_path"
    PUSH = "push"
    BLEW_UP = "blew_up"


@dataclass
class ClearingStation:
    station: Station
    planner: TaskPlanner | TreePlanner
    arm_planner: ArmPlanner
    hold: GravityHold | None = None  # holds the turnover's parked objects (when it is on)


@dataclass(frozen=True)
class JudgedAttempt:
    """One attempt: the planner's event and the ground truth."""

    event: Event
    outcome: ClearOutcome
    reason: str
    moved: tuple[int, ...]  # objects that went from the source into the target bin
    lost: tuple[int, ...]  # objects in neither bin at the end of the attempt
    objects_before: int  # objects in the source bin at the start
    target: GraspTarget = NO_TARGET  # what a pick aimed at, at its start


@dataclass(frozen=True)
class Direction:
    """One direction of the run: clearing ``source`` into the other bin.
    emptied: the source held no object when the planner switched (else it gave up).
    left: the objects still in the source at the end. by_clock: the run's time ran out
    before the planner switched or stopped (a run that blows up records no last
    direction)."""

    source: int
    t_start: float
    t_end: float
    attempts: int
    emptied: bool
    left: tuple[str, ...] = ()
    by_clock: bool = False
    # Of ``left``, those wider than the open hand across every horizontal direction as
    # they lay (rest_width): no top-down grasp could hold them there.
    too_wide: tuple[str, ...] = ()


@dataclass
class ClearingResult:
    attempts: list[JudgedAttempt] = field(default_factory=list)
    stop: str = ""
    stop_reason: str = ""  # what went wrong (blew_up), or the planner's own words
    tree: str = ""  # the behaviour tree with each node's last status (kind "bt")
    sim_time: float = 0.0
    wall_s: float = 0.0
    bins_at_end: tuple[int, int] = (0, 0)
    lost_at_end: int = 0  # in neither bin nor the hand
    in_hand_at_end: int = 0
    directions: list[Direction] = field(default_factory=list)
    turnovers: list[TurnoverEvent] = field(default_factory=list)


def planning_station(scenario: Scenario) -> Station:
    """The planning model: arm, hand, bins, camera bodies and ground; no objects."""
    sb = StationBuilder(scenario, robot_diagram=True)
    sb.add_cameras(sensors=False)
    sb.add_arm()
    return sb.build()


def build_clearing_station(scenario: Scenario, state: SceneState, *,
                           reserve: tuple[ObjectSpec, ...] = (),
                           meshcat=None) -> ClearingStation:
    """The robot cell with ``state``'s objects, then the turnover's ``reserve`` (poses are
    set by ``run_clearing``)."""
    sb = StationBuilder(scenario)
    sb.add_objects(list(state.objects) + list(reserve))
    rig = sb.add_cameras()
    arm = sb.add_arm()
    arm.check_q(np.array(scenario.station.arm.home), "station.arm.home")
    sb.finalize()
    builder, plant = sb.builder, sb.plant
    ik = ArmIk(planning_station(scenario), scenario.station.arm.ik_min_distance)
    transit = TransitChecker(planning_station(scenario), scenario.station.arm.edge_step)
    arm_planner = ArmPlanner(scenario, ik, transit, sb.bins)
    obstacles = [OrientedBox.from_pose(name, X, size)
                 for name, X, size in camera_body_boxes(scenario)]
    planner_type = PLANNERS[scenario.station.planner.kind]
    planner = builder.AddSystem(planner_type(scenario, arm_planner, sb.bins,
                                             source=scenario.scene.bin_index))
    planner.set_name("task_planner")
    for b in (0, 1):
        selector = builder.AddSystem(GraspSelector(scenario, b, rig, sb.bins, obstacles))
        selector.set_name(f"grasp_selector_{b}")
        for i, sensor in enumerate(rig.sensors[b]):
            builder.Connect(sensor.depth_image_32F_output_port(),
                            selector.GetInputPort(f"depth_{i}"))
        builder.Connect(planner.GetOutputPort("attempt"), selector.GetInputPort("attempt"))
        builder.Connect(selector.GetOutputPort("grasps"), planner.GetInputPort(f"grasps_{b}"))
        builder.Connect(selector.GetOutputPort("surface"), planner.GetInputPort(f"surface_{b}"))
    builder.Connect(plant.get_state_output_port(arm.iiwa), planner.GetInputPort("iiwa_state"))
    builder.Connect(plant.get_state_output_port(arm.wsg.instance),
                    planner.GetInputPort("wsg_state"))
    builder.Connect(planner.GetOutputPort("iiwa_desired_state"),
                    plant.get_desired_state_input_port(arm.iiwa))
    builder.Connect(planner.GetOutputPort("wsg_desired_state"),
                    plant.get_desired_state_input_port(arm.wsg.instance))
    gravity = builder.AddSystem(GravityCompensation(arm))
    builder.Connect(plant.get_state_output_port(arm.iiwa), gravity.get_input_port(0))
    builder.Connect(gravity.get_output_port(0), plant.get_actuation_input_port(arm.iiwa))
    no_push = builder.AddSystem(ConstantVectorSource(np.zeros(2)))  # fingers: PD only
    builder.Connect(no_push.get_output_port(), plant.get_actuation_input_port(arm.wsg.instance))
    hold = add_gravity_hold(builder, plant, sb.bodies) if scenario.station.turnover.on else None
    if meshcat is not None:
        sb.add_meshcat(meshcat)
        look_at_station(meshcat)
    return ClearingStation(sb.build(), planner, arm_planner, hold)


ProgressFn = Callable[[float, float, dict], None]


def run_clearing(scenario: Scenario, state: SceneState, sim_time: float, *, meshcat=None,
                 record: str | None = None, progress: ProgressFn | None = None,
                 on_attempt: Callable[[JudgedAttempt], None] | None = None,
                 reserve: tuple[ObjectSpec, ...] = ()) -> ClearingResult:
    """Simulate the station clearing ``state``'s pile for ``sim_time`` simulated seconds.

    progress(t, sim_time, tally) is called about once per planner period; on_attempt
    gets every judged attempt as it ends (for writing results as they come). With
    ``station.turnover`` on, ``reserve`` holds the objects it may add (indices after the
    pile's).
    """
    t_wall = time.perf_counter()
    cell = build_clearing_station(scenario, state, reserve=reserve, meshcat=meshcat)
    station, planner = cell.station, cell.planner
    plant = station.plant
    simulator = Simulator(station.diagram)
    context = simulator.get_mutable_context()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    planner_context = planner.GetMyContextFromRoot(context)
    for body, X in zip(station.bodies, np.asarray(state.X_WO, float)):
        plant.SetFreeBodyPose(plant_context, body, RigidTransform(X))
    objects = list(state.objects) + list(reserve)  # the plant's bodies, in order
    turnover = None
    if cell.hold is not None:
        radii = np.array([o.bounding_radius for o in objects])
        turnover = Turnover(scenario.station.turnover, plant, cell.hold, station.bodies, radii,
                            len(state), station.bins, scenario.scene.objects.count,
                            scenario.rng(Stream.TURNOVER))
        turnover.park_reserve(context)
    station.arm.set_q(plant_context, cell.arm_planner.home)
    station.arm.wsg.set_opening(plant_context, cell.arm_planner.q_open)
    simulator.Initialize()
    if meshcat is not None:
        start_recording(station.diagram)
    judge = _GroundTruth(station, state, objects, plant_context, turnover)
    events = EventLog(planner)
    result = ClearingResult()
    period = scenario.station.planner.period
    pending_index, snapshot = -1, None
    source, t_source, picks_in_direction = planner.task_state(planner_context).source, 0.0, 0
    t = 0.0
    while t < sim_time - 1e-9:
        t = min(t + period, sim_time)
        try:
            simulator.AdvanceTo(t)
        except RuntimeError as e:  # e.g. the contact solver failed to converge
            result.stop = ClearOutcome.BLEW_UP
            result.stop_reason = f"simulator failed at t={t:.2f} s: {str(e)[:200]}"
            log.warning("clearing: %s", result.stop_reason)
            break
        problem = judge.blew_up(plant_context)
        if problem:
            result.stop = ClearOutcome.BLEW_UP
            result.stop_reason = f"{problem} at t={t:.2f} s"
            log.warning("clearing: %s", result.stop_reason)
            break
        task = planner.task_state(planner_context)
        judge.watch_contacts(plant_context, planner.motion(planner_context).phase_at(t))
        if task.pending is not None and task.pending.index != pending_index:
            pending_index = task.pending.index
            snapshot = judge.bins_of(plant_context)
            judge.start_attempt(plant_context)
        for event in events.poll(planner_context):
            judged = judge.judge(event, snapshot if event.index == pending_index else
                                 judge.bins_of(plant_context), plant_context)
            result.attempts.append(judged)
            picks_in_direction += event.kind == "pick"
            if on_attempt is not None:
                on_attempt(judged)
        if turnover is not None and turnover.due(t, task.mode):
            changed = turnover.apply(context, judge.bins_of(plant_context), task.source, t)
            result.turnovers += [changed] if changed else []
        if task.source != source:
            result.directions.append(judge.direction(plant_context, source, t_source, t,
                                                     picks_in_direction))
            source, t_source, picks_in_direction = task.source, t, 0
        if progress is not None:
            progress(t, sim_time, _tally(result))
        if task.done:
            result.stop, result.stop_reason = str(task.done), task.note
            break
    result.sim_time = t
    if not result.stop:
        result.stop = "time"
    if result.stop != ClearOutcome.BLEW_UP:
        result.directions.append(judge.direction(plant_context, source, t_source, t,
                                                 picks_in_direction, result.stop == "time"))
    if result.stop != ClearOutcome.BLEW_UP:
        where = judge.bins_of(plant_context)
        # Carried when the time ran out: in the hand, neither in a bin nor lost.
        held = list(judge.contacts.held(plant_context))
        where[held] = IN_HAND
        result.bins_at_end = (int(np.sum(where == 0)), int(np.sum(where == 1)))
        result.in_hand_at_end = len(held)
        result.lost_at_end = int(np.sum(where == LOST))
    if isinstance(planner, TreePlanner):
        result.tree = planner.render(planner_context)
    if meshcat is not None and record:
        save_recording(station.diagram, meshcat, record)
    result.wall_s = time.perf_counter() - t_wall
    return result


def _tally(result: ClearingResult) -> dict:
    outcomes = [a.outcome for a in result.attempts]
    return {"attempts": sum(o is not ClearOutcome.PUSH for o in outcomes),
            "moved": sum(len(a.moved) for a in result.attempts),
            "pushes": outcomes.count(ClearOutcome.PUSH),
            "successes": outcomes.count(ClearOutcome.SUCCESS)}


class _GroundTruth:
    """Where the objects are, and whether the robot touched a bin or a camera: the shared
    attempt judge reads the contacts and blow-ups, with the whole robot as its gripper."""

    def __init__(self, station: Station, state: SceneState, objects: list[ObjectSpec],
                 plant_context, turnover: Turnover | None = None):
        self.station, self.plant = station, station.plant
        self.bodies = list(station.bodies)
        self.bins = station.bins
        self.turnover = turnover
        arm, plant = station.arm, self.plant
        robot = [plant.get_body(i) for inst in (arm.iiwa, arm.wsg.instance)
                 for i in plant.GetBodyIndices(inst)]
        source = self.bins[state.scenario.scene.bin_index]
        ex = state.scenario.execution
        X_WO0 = np.array([plant.EvalBodyPoseInWorld(plant_context, b).GetAsMatrix4()
                          for b in self.bodies]).reshape(-1, 4, 4)  # the reserve's parked
        self.contacts = AttemptJudge(plant, robot, arm.wsg.finger_bodies, self.bodies, source,
                                     source.p_WB[2] + source.rim_height, X_WO0,
                                     ex.lift_height, ex.lifted_fraction, WSG_50.min_pad_width)
        fixtures = [plant.GetBodyByName(f"bin{b}_body") for b in (0, 1)]
        if station.cameras is not None:
            fixtures += [plant.GetBodyByName(n) for names in station.cameras.names.values()
                         for n in names]
        self.fixtures = {b.index() for b in fixtures}
        self.objects, self.opening = objects, state.scenario.grasp.opening
        self.touched = ""  # the motion phase of the attempt's first touch ("" if none)
        self.touched_pair = ""  # what touched what then, by body names
        self.robot_contacts = ""  # the robot's contacts at the last watch, by body names
        self.X_start = None

    def start_attempt(self, plant_context) -> None:
        self.touched = self.touched_pair = self.robot_contacts = ""
        self.X_start = np.array([self.plant.EvalBodyPoseInWorld(plant_context, b).GetAsMatrix4()
                                 for b in self.bodies]).reshape(-1, 4, 4)

    def positions(self, plant_context) -> np.ndarray:
        return np.array([self.plant.EvalBodyPoseInWorld(plant_context, b).translation()
                         for b in self.bodies]).reshape(-1, 3)

    def target_of(self, event: Event) -> GraspTarget:
        """The object a pick aimed at: the one owning most of its cloud between the pads."""
        if event.kind != "pick" or not event.X_WG or self.X_start is None:
            return NO_TARGET
        X_WG = np.asarray(event.X_WG, float).reshape(4, 4)
        p_W = np.asarray(event.cloud_G, float).reshape(-1, 6)[:, :3] @ X_WG[:3, :3].T \
            + X_WG[:3, 3]
        return grasp_target(self.objects, self.X_start, X_WG, p_W, self.opening)

    def direction(self, plant_context, source: int, t_start: float, t_end: float,
                  attempts: int, by_clock: bool = False) -> Direction:
        """The direction that cleared ``source`` from t_start to t_end, as it ends now."""
        left = np.flatnonzero(self.bins_of(plant_context) == source)
        wide = too_wide([self.objects[i] for i in left],
                        self.contacts.object_poses(plant_context)[left],
                        WSG_50.pad_width(self.opening))
        return Direction(source, t_start, t_end, attempts, not len(left),
                         tuple(self.objects[i].name for i in left), by_clock,
                         tuple(self.objects[left[k]].name for k in wide))

    def bins_of(self, plant_context) -> np.ndarray:
        """(N,) the bin each object rests in (0 or 1), LOST, or PARKED (turnover)."""
        p = self.positions(plant_context)
        where = np.full(len(p), LOST)
        above = np.full(len(p), STACK_ABOVE_RIM)
        above[list(self.contacts.held(plant_context))] = IN_BIN_ABOVE_RIM
        for k, bin_ in enumerate(self.bins):
            z = p[:, 2] - bin_.p_WB[2]
            inside = bin_.contains_xy(p) & (z > -0.01) & (z < bin_.rim_height + above)
            where[inside] = k
        if self.turnover is not None:
            where[self.turnover.parked] = PARKED
        return where

    def blew_up(self, plant_context) -> str:
        """Why the simulation is no longer usable ("" while it is). An object flung out of
        the cell is not a blow-up here: it is lost (in neither bin), and the run goes on."""
        x = self.plant.GetPositionsAndVelocities(plant_context)
        return "" if np.all(np.isfinite(x)) else "non-finite state"

    def watch_contacts(self, plant_context, phase: str) -> None:
        """Note the robot's contacts now, and the attempt's first touch of a fixture."""
        gripper = self.contacts.gripper
        pairs = [(a, b) if a in gripper else (b, a)
                 for a, b in self.contacts.body_pairs(plant_context)
                 if (a in gripper) != (b in gripper)]  # robot against something else
        self.robot_contacts = self._names(pairs)
        touching = [pair for pair in pairs if pair[1] in self.fixtures]
        if not self.touched and touching:
            self.touched, self.touched_pair = phase or "?", self._names(touching)

    def _names(self, pairs) -> str:
        """'robot body on other body' for (robot, other) BodyIndex pairs, sorted."""
        name = lambda i: self.plant.get_body(i).name()  # noqa: E731
        return ", ".join(sorted({f"{name(a)} on {name(b)}" for a, b in pairs}))

    def judge(self, event: Event, before: np.ndarray, plant_context) -> JudgedAttempt:
        after = self.bins_of(plant_context)
        moved = () if event.kind == "push" else tuple(
            int(i) for i in np.flatnonzero((before == event.source) & (after == event.target)))
        lost = tuple(int(i) for i in np.flatnonzero(after == LOST))
        n_before = int(np.sum(before == event.source))
        if event.kind == "push":
            outcome, reason = ClearOutcome.PUSH, f"push ({event.stroke or 'beside'} stroke)"
        elif event.view is RobotView.NO_PATH:
            outcome = ClearOutcome.NO_PATH
            reason = (f"no candidate could be planned ({event.candidates_tried} tried: "
                      f"{event.plan_failures})")
        elif len(moved) >= 2:
            outcome, reason = ClearOutcome.DOUBLE_PICK, f"{len(moved)} objects moved"
        elif len(moved) == 1:
            outcome, reason = ClearOutcome.SUCCESS, "one object moved to the target bin"
        elif self.touched or event.view is RobotView.TRACKING:
            outcome = ClearOutcome.COLLISION_ABORT
            reason = (f"the arm touched a bin or camera during {self.touched} "
                      f"({self.touched_pair})" if self.touched
                      else f"tracking error during {event.phase}"
                      + (f" (touching: {self.robot_contacts})" if self.robot_contacts else ""))
        elif event.view is RobotView.MISS:
            outcome, reason = ClearOutcome.MISS, "the fingers closed on nothing"
        elif event.view is RobotView.DROP:
            outcome = ClearOutcome.SLIP
            reason = ("dropped during transport" if event.phase == "carry"
                      else f"dropped during {event.phase}")
        else:
            outcome, reason = ClearOutcome.SLIP, "placed, but nothing arrived in the target bin"
        if self.touched and outcome is ClearOutcome.SUCCESS:
            reason += (f" (the arm touched a bin or camera during {self.touched}: "
                       f"{self.touched_pair})")
        newly_lost = np.flatnonzero((after == LOST) & (before != LOST))
        if len(newly_lost):  # so a run's lost objects can be traced to their attempts
            reason += "; left both bins: " + ", ".join(self.objects[i].name for i in newly_lost)
        return JudgedAttempt(event, outcome, reason, moved, lost, n_before,
                             self.target_of(event))


# ------------------------------------------------------------- rounds and records


def clear_round(scenario: Scenario, round_index: int, out: Path, *, meshcat=None,
                record: str | None = None, progress: ProgressFn | None = None) -> dict:
    """One clearing episode (a round): drop a pile into ``scene.bin_index``, clear it back
    and forth for ``station.sim_time``; each attempt is written to ``out`` as it ends.
    Returns the round's summary (also written as its marker)."""
    scenario = round_scenario(scenario, round_index)
    seed = scenario.seed
    t0 = time.perf_counter()
    state = generate(scenario)
    summary = {"round": round_index, "scene_seed": seed, "scene_status": state.quality.status,
               "objects": len(state), "objects_lost_at_drop": len(state.quality.lost),
               "scene_wall_s": time.perf_counter() - t0, "attempts": 0, "successes": 0,
               "moved": 0, "stop": "", "object_names": [o.name for o in state.objects]}
    if state.quality.blew_up:
        summary["stop"] = ClearOutcome.BLEW_UP
        dataset.write_round_marker(out, round_index, summary)
        return summary
    if state.quality.lost:  # objects that fell out while settling are not in the pile
        state = state.without(state.quality.lost)
    reserve = tuple(draw_scene_objects(scenario, scenario.station.turnover.objects,
                                       Stream.TURNOVER_OBJECTS, "station.turnover.objects")
                    if scenario.station.turnover.on else ())
    summary.update(objects=len(state), object_names=[o.name for o in state.objects],
                   reserve_names=[o.name for o in reserve])
    names = [o.name for o in list(state.objects) + list(reserve)]
    sampler = ",".join(scenario.grasp.samplers)
    counter = {"attempt": 0}

    def write(a: JudgedAttempt) -> None:
        e = a.event
        X_WG = np.asarray(e.X_WG, float).reshape(4, 4) if e.X_WG else np.full((4, 4), np.nan)
        dataset.write_attempt(out, dataset.attempt_row(
            scene_seed=seed, round=round_index, attempt=counter["attempt"],
            sampler=sampler if e.kind == "pick" else "push",
            objects_before=a.objects_before, X_WG=X_WG, cost=e.cost,
            cost_terms=dict(e.terms), outcome=str(a.outcome), reason=a.reason,
            target=a.target.name, target_size=a.target.size, X_OG=a.target.X_OG,
            lifted=a.moved, lifted_names=[names[i] for i in a.moved],
            finger_width=e.width_at_close, perceive_wall_s=e.selection_wall_s,
            select_wall_s=e.plan_wall_s - e.selection_wall_s,
            execute_wall_s=0.0, sim_time_s=e.t_end - e.t_start, cloud_G=e.cloud_G))
        counter["attempt"] += 1

    result = run_clearing(scenario, state, scenario.station.sim_time, meshcat=meshcat,
                          record=record, progress=progress, on_attempt=write, reserve=reserve)
    summary.update(round_summary(result, names))
    summary["wall_s"] = time.perf_counter() - t0
    dataset.write_round_marker(out, round_index, summary)
    return summary


def run_clear_round(scenario_data: dict, round_index: int, out: Path) -> dict:
    """``clear_round`` for the runner's worker processes (plain-data scenario)."""
    keep_freed_memory()  # this may be a fresh worker process
    return clear_round(from_dict(Scenario, scenario_data).validate(), round_index, out)


def round_summary(result: ClearingResult, names: list[str]) -> dict:
    """The figures of one round, as plain data (``names``: the objects' names)."""
    picks = [a for a in result.attempts if a.outcome is not ClearOutcome.PUSH]
    by_object: dict[str, dict[str, int]] = {}
    for a in picks:
        name = a.target.name or "(none)"
        counts = by_object.setdefault(name, {})
        counts[a.outcome.value] = counts.get(a.outcome.value, 0) + 1
    outcomes = [a.outcome for a in picks]
    plan = [a.event.plan_wall_s for a in picks if a.event.X_WG]
    return {
        "attempts": len(picks), "successes": outcomes.count(ClearOutcome.SUCCESS),
        "moved": sum(len(a.moved) for a in result.attempts),
        "pushes": len(result.attempts) - len(picks),
        "drops": sum(a.outcome is ClearOutcome.SLIP and "drop" in a.reason for a in picks),
        "double_picks": outcomes.count(ClearOutcome.DOUBLE_PICK),
        "outcomes": {o.value: outcomes.count(o) for o in ClearOutcome if o in outcomes},
        "lost": result.lost_at_end, "in_hand_at_end": result.in_hand_at_end,
        "bins_at_end": list(result.bins_at_end),
        "sim_time_s": result.sim_time, "sim_wall_s": result.wall_s,
        "rtf": result.sim_time / result.wall_s if result.wall_s > 0 else math.nan,
        "plan_wall_s": plan,
        "directions": [dataclasses.asdict(d) for d in result.directions],
        "by_object": by_object,
        "added": sum(len(e.added) for e in result.turnovers),
        "retired": sum(len(e.retired) for e in result.turnovers),
        "turnovers": [{"t": e.t, "source": e.source,
                       "added": [names[i] for i in e.added],
                       "retired": [names[i] for i in e.retired]} for e in result.turnovers],
        "stop": result.stop,
        "stop_reason": result.stop_reason,
        "tree": result.tree,
    }


def summarize_clearing(rounds: list[dict]) -> dict:
    """The run's summary.json figures over its rounds (``round_summary`` dicts)."""
    picks = sum(r.get("attempts", 0) for r in rounds)
    successes = sum(r.get("successes", 0) for r in rounds)
    sim = sum(r.get("sim_time_s", 0.0) for r in rounds)
    wall = sum(r.get("sim_wall_s", 0.0) for r in rounds)
    moved = sum(r.get("moved", 0) for r in rounds)
    plan = [s for r in rounds for s in r.get("plan_wall_s", [])]
    directions = [d for r in rounds for d in r.get("directions", [])]
    emptied = [d for d in directions if d["emptied"]]
    # Directions the planner ended with objects left (the clock did not end them): what
    # it could not pick, by name.
    given_up = [d for d in directions if not d["emptied"] and not d.get("by_clock", True)]
    # A direction after a given-up one carries back only what was just moved: only one
    # that starts with the whole pile says whether the planner can empty a bin.
    piles = [d for r in rounds for d in whole_pile_directions(r.get("directions", []))]
    piles_emptied = [d for d in piles if d["emptied"]]
    piles_ended = [d for d in piles if d["emptied"] or not d.get("by_clock", True)]
    rate = wilson(successes, picks)
    return {
        "rounds": len(rounds), "moved": moved, "attempts": picks,
        "pick_success": {"successes": successes, "trials": picks, "rate": rate.value,
                         "ci95": [rate.low, rate.high]},
        "pushes": sum(r.get("pushes", 0) for r in rounds),
        "drops": sum(r.get("drops", 0) for r in rounds),
        "double_picks": sum(r.get("double_picks", 0) for r in rounds),
        "lost": sum(r.get("lost", 0) for r in rounds),
        "moved_per_sim_hour": 3600.0 * moved / sim if sim > 0 else math.nan,
        "time_to_empty_s": [d["t_end"] - d["t_start"] for d in emptied],
        "attempts_to_empty": [d["attempts"] for d in emptied],
        "directions_emptied": len(emptied), "directions": len(directions),
        "directions_given_up": len(given_up),
        "piles_emptied": len(piles_emptied), "piles": len(piles_ended),
        "piles_cut_by_clock": len(piles) - len(piles_ended),
        "attempts_to_empty_pile": [d["attempts"] for d in piles_emptied],
        "left_when_given_up": by_frequency(name for d in given_up
                                           for name in d.get("left", ())),
        "too_wide_when_given_up": by_frequency(name for d in given_up
                                               for name in d.get("too_wide", ())),
        "piles_given_up_too_wide": sum(bool(d.get("too_wide")) for d in piles_ended
                                       if not d["emptied"]),
        "planning_wall_s": {"median": percentile(plan, 50), "p95": percentile(plan, 95)},
        "sim_time_s": sim, "wall_s": wall, "rtf": sim / wall if wall > 0 else math.nan,
        "by_object": _merge_counts(r.get("by_object", {}) for r in rounds),
        "added": sum(r.get("added", 0) for r in rounds),
        "retired": sum(r.get("retired", 0) for r in rounds),
        "stop": [r.get("stop", "") for r in rounds],
    }


def piles_emptied_text(summary: dict) -> str:
    """"emptied/ended" whole piles of a ``summarize_clearing`` summary, those the clock
    cut named apart; "-" for a summary written before they were counted."""
    if "piles" not in summary:
        return "-"
    cut = summary.get("piles_cut_by_clock", 0)
    return (f"{summary['piles_emptied']}/{summary['piles']}"
            + (f" (+{cut} cut by the clock)" if cut else ""))


def whole_pile_directions(directions: list[dict]) -> list[dict]:
    """The directions of one round (in order, ``Direction`` dicts) that start with the
    whole pile in their source: the round's first, and each after one that emptied its
    bin (lost objects aside)."""
    return [d for i, d in enumerate(directions) if i == 0 or directions[i - 1]["emptied"]]


def _merge_counts(dicts) -> dict[str, dict[str, int]]:
    out: dict[str, dict[str, int]] = {}
    for d in dicts:
        for name, counts in d.items():
            mine = out.setdefault(name, {})
            for k, v in counts.items():
                mine[k] = mine.get(k, 0) + v
    return dict(sorted(out.items()))
