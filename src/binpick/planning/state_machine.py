"""The task planner: a LeafSystem state machine that clears one bin into the other
and back, pushing when nothing can be grasped.

All task state lives in the Context (abstract state), updated by a periodic
unrestricted update and an initialization event, so a simulation can be
saved, cloned and replayed. pydrake deep-copies Python abstract values on
every update, so the state is a small frozen dataclass and the current
``Motion`` is its own abstract value.

The planner knows only the robot's own sensors: the arm's joint positions
(tracking) and the finger opening (a miss is a closed width after the
close; a drop is the width collapsing during the lift or the carry). It never
reads object poses; the ground-truth judge of the clearing run does that.

Modes::

    SETTLE --(settle_time)--> PERCEIVE --grasp planned--> PICK --done--> SETTLE
       ^                          |  \\--no passing grasp / K failures--> PUSH --done--> SETTLE
       |                          |--no push left--> a demoted grasp (planning.fallback)
       |                          |--source empty, or nothing left to try--> switch source
       |                          |--both empty--> DONE(empty)
       |                          |--nothing to try in one bin, the other empty or also
       |                          |  stuck--> DONE(stuck)
       +---- HOME <-- miss, drop, tracking error (a checked move home)
"""

from __future__ import annotations

import enum
import time
from dataclasses import dataclass, field, replace

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.framework import BasicVector, LeafSystem

from binpick.grasping.grasp_cloud import cloud_in_gripper
from binpick.grasping.scoring import pose_distance
from binpick.models.bins import BinGeometry
from binpick.models.gripper import WSG_50
from binpick.planning.arm_planner import ArmPlanner, PlanFailure, PlannedMotion
from binpick.planning.fallback import fallback_tiers
from binpick.planning.grasp_selector import GraspSelection
from binpick.planning.motion import Motion
from binpick.planning.push import push_stroke
from binpick.seeds import Stream, generator
from binpick.spec import Scenario

# m: a pad-to-pad width within this of fully closed means the fingers hold nothing.
EMPTY_WIDTH_TOLERANCE = 2e-3
# m: drop points keep this far from the target bin's walls.
DROP_WALL_CLEARANCE = 0.05
# Candidates planned per perception before the bin counts as having no reachable grasp.
MAX_CANDIDATES = 4
# A push's hand meets the pile by design: its tracking tolerance is this many times the
# arm's while it lowers and sweeps.
PUSH_TRACKING_FACTOR = 3.0
# m: a grasp whose pad centre lies this close to a failed grasp's aims at the same spot
# of the same object; like a person, the planner tries elsewhere first.
FAILED_SPOT_RADIUS = 0.04


class Mode(enum.StrEnum):
    SETTLE = "settle"
    PERCEIVE = "perceive"
    PICK = "pick"
    PUSH = "push"
    HOME = "home"
    DONE = "done"


class Done(enum.StrEnum):
    """Why the planner stopped."""

    EMPTY = "empty"  # both bins empty
    STUCK = "stuck"  # no grasp after the allowed pushes, in both bins
    NO_PATH_HOME = "no_path_home"  # the arm cannot get home by a checked move


class RobotView(enum.StrEnum):
    """How an attempt ended, as the robot's own sensors tell it."""

    PLACED = "placed"  # the motion ran to the end with something held until release
    MISS = "miss"  # closed on nothing
    DROP = "drop"  # the width collapsed during the lift or carry
    TRACKING = "tracking"  # the joint error exceeded the tolerance
    NO_PATH = "no_path"  # no candidate could be planned (IK or checked transits)
    PUSHED = "pushed"  # a push ran to the end


@dataclass(frozen=True)
class Event:
    """One attempt (a pick or a push) as the planner saw it; ``index`` counts events.
    cloud_G: (K, 6) float32, the cloud near the chosen grasp, in G (for the dataset)."""

    index: int
    kind: str  # "pick" or "push"
    source: int
    target: int
    t_start: float
    t_end: float
    view: RobotView
    phase: str = ""  # the motion phase the attempt ended in
    X_WG: tuple = ()  # (16,) the grasp pose, row-major (picks)
    cost: float = float("nan")
    terms: tuple = ()  # (name, value) pairs of the cost breakdown
    candidates_tried: int = 0
    plan_wall_s: float = 0.0  # s wall: capture + perception + grasp selection + motion planning
    selection_wall_s: float = 0.0  # s wall: the capture, perception and grasp selection part
    width_at_close: float = float("nan")
    n_points: int = 0
    cloud_G: np.ndarray = field(default_factory=lambda: np.zeros((0, 6), np.float32),
                                compare=False)


@dataclass(frozen=True)
class TaskState:
    """Everything the planner decides from (held as abstract state)."""

    mode: Mode = Mode.SETTLE
    t_mode: float = 0.0
    source: int = 0
    events: int = 0  # attempts (picks and pushes) started
    failures: int = 0  # failed picks in a row on the source
    pushes: int = 0  # pushes on the source since its last success
    stuck: tuple[int, ...] = ()  # bins with no grasp after the allowed pushes
    failed: tuple = ()  # (16,) X_WG of picks that failed on the source since a push or switch
    drops: tuple = ((), ())  # per bin: drop-grid cell counts
    closed_checked: bool = False
    width_at_close: float = float("nan")
    pending: Event | None = None  # the attempt in progress
    last: Event | None = None  # the last finished attempt
    done: str = ""


class TaskPlanner(LeafSystem):
    """Inputs: ``iiwa_state`` (14,), ``wsg_state`` (4,), ``grasps_<b>`` (GraspSelection)
    for each bin. Outputs: ``iiwa_desired_state`` (14,), ``wsg_desired_state`` (4,),
    ``attempt`` (1,), the next attempt's number, which seeds the grasp selectors."""

    def __init__(self, scenario: Scenario, planner: ArmPlanner,
                 bins: tuple[BinGeometry, BinGeometry], source: int = 0):
        super().__init__()
        self.scenario, self.planner, self.bins = scenario, planner, bins
        self.spec = scenario.station.planner
        self.arm_spec = scenario.station.arm
        self.home = planner.home
        self.q_open = planner.q_open
        nx, ny = self.spec.drop_grid
        self._iiwa = self.DeclareVectorInputPort("iiwa_state", BasicVector(14))
        self._wsg = self.DeclareVectorInputPort("wsg_state", BasicVector(4))
        self._grasps = [self.DeclareAbstractInputPort(
            f"grasps_{b}", AbstractValue.Make(GraspSelection.empty(b))) for b in (0, 1)]
        initial = TaskState(source=source, drops=(tuple([0] * nx * ny),) * 2)
        self._task = self.DeclareAbstractState(AbstractValue.Make(initial))
        self._motion = self.DeclareAbstractState(
            AbstractValue.Make(Motion.hold(0.0, self.home, self.q_open, 1e6)))
        state_only = {self.abstract_state_ticket(self._task),
                      self.abstract_state_ticket(self._motion), self.time_ticket()}
        self.DeclareVectorOutputPort("iiwa_desired_state", BasicVector(14), self._desired_q,
                                     prerequisites_of_calc=state_only)
        self.DeclareVectorOutputPort("wsg_desired_state", BasicVector(4), self._desired_wsg,
                                     prerequisites_of_calc=state_only)
        self.DeclareVectorOutputPort("attempt", BasicVector(1), self._attempt_out,
                                     prerequisites_of_calc={
                                         self.abstract_state_ticket(self._task)})
        self.DeclarePeriodicUnrestrictedUpdateEvent(self.spec.period, 0.0, self._update)
        self.DeclareInitializationUnrestrictedUpdateEvent(self._initialize)

    # ------------------------------------------------------------------ ports
    def task_state(self, context) -> TaskState:
        return context.get_abstract_state(int(self._task)).get_value()

    def motion(self, context) -> Motion:
        return context.get_abstract_state(int(self._motion)).get_value()

    def _desired_q(self, context, output) -> None:
        m, t = self.motion(context), context.get_time()
        output.SetFromVector(np.r_[m.q_at(t), m.v_at(t)])

    def _desired_wsg(self, context, output) -> None:
        q = self.motion(context).opening_at(context.get_time())
        output.SetFromVector([-q, q, 0.0, 0.0])

    def _attempt_out(self, context, output) -> None:
        output.SetFromVector([self.task_state(context).events])

    # ---------------------------------------------------------------- events
    def _initialize(self, context, state) -> None:
        t = context.get_time()
        q = self._iiwa.Eval(context)[:7]
        task = replace(self.task_state(context), t_mode=t)
        self._set(state, task, Motion.hold(t, q, self._opening(context), 1e6))

    def _set(self, state, task: TaskState, motion: Motion | None = None) -> None:
        state.get_mutable_abstract_state(int(self._task)).set_value(task)
        if motion is not None:
            state.get_mutable_abstract_state(int(self._motion)).set_value(motion)

    def _opening(self, context) -> float:
        x = self._wsg.Eval(context)
        return 0.5 * float(x[1] - x[0])

    def _width(self, context) -> float:
        return float(WSG_50.pad_width(2.0 * self._opening(context)))

    def _update(self, context, state) -> None:
        task, t = self.task_state(context), context.get_time()
        if task.mode is Mode.DONE:
            return
        if task.mode in (Mode.PICK, Mode.PUSH, Mode.HOME):
            self._follow(context, state, task, t)
        elif task.mode is Mode.SETTLE:
            if t - task.t_mode >= self.spec.settle_time - 1e-9:
                self._set(state, replace(task, mode=Mode.PERCEIVE, t_mode=t))
        elif task.mode is Mode.PERCEIVE:
            self._perceive(context, state, task, t)

    # ------------------------------------------------------------ following
    def _follow(self, context, state, task: TaskState, t: float) -> None:
        motion = self.motion(context)
        q = self._iiwa.Eval(context)[:7]
        error = float(np.max(np.abs(q - motion.q_at(t))))
        phase = motion.phase_at(t)
        tolerance = self.arm_spec.tracking_tolerance
        if task.mode is Mode.PUSH and phase in ("lower", "sweep"):
            tolerance *= PUSH_TRACKING_FACTOR
        if error > tolerance and task.mode is not Mode.HOME:
            self._abort(context, state, task, t, RobotView.TRACKING, phase)
            return
        if task.mode is Mode.PICK:
            width = self._width(context)
            closed = width < WSG_50.min_pad_width + EMPTY_WIDTH_TOLERANCE
            if not task.closed_checked and t >= motion.end_of("close") - 1e-9:
                task = replace(task, closed_checked=True, width_at_close=width)
                if closed:
                    self._abort(context, state, task, t, RobotView.MISS, "close")
                    return
                self._set(state, task)
            if task.closed_checked and phase in ("lift", "carry") and closed:
                self._abort(context, state, task, t, RobotView.DROP, phase)
                return
        if t < motion.end_time - 1e-9:
            return
        view = {Mode.PICK: RobotView.PLACED, Mode.PUSH: RobotView.PUSHED}.get(task.mode)
        if view is None:  # home after an abort
            self._set(state, replace(task, mode=Mode.SETTLE, t_mode=t))
            return
        task = self._finish(task, t, view, motion.phases[-1][0])
        if view is RobotView.PLACED:
            # Failed spots stay: the other objects did not move (a push or a switch clears them).
            task = replace(task, failures=0, pushes=0, stuck=())
        self._set(state, replace(task, mode=Mode.SETTLE, t_mode=t))

    def _abort(self, context, state, task: TaskState, t: float, view: RobotView,
               phase: str) -> None:
        """End the attempt as ``view`` and go home by a checked move."""
        task = self._finish(task, t, view, phase)
        if task.last is not None and task.last.kind == "pick":
            failed = task.failed + (task.last.X_WG,)
            task = replace(task, failures=task.failures + 1, failed=failed)
        q = self._iiwa.Eval(context)[:7]
        home = self.planner.go_home(t, q, self.motion(context).opening_at(t))
        if not home.ok:
            self._set(state, replace(task, mode=Mode.DONE, t_mode=t, done=Done.NO_PATH_HOME),
                      Motion.hold(t, q, self._opening(context), 1e6))
            return
        self._set(state, replace(task, mode=Mode.HOME, t_mode=t), home.motion)

    def _finish(self, task: TaskState, t: float, view: RobotView, phase: str) -> TaskState:
        if task.pending is None:
            return task
        event = replace(task.pending, t_end=t, view=view, phase=phase,
                        width_at_close=task.width_at_close)
        return replace(task, pending=None, last=event, closed_checked=False,
                       width_at_close=float("nan"))

    # ------------------------------------------------------------ perceiving
    def _perceive(self, context, state, task: TaskState, t: float) -> None:
        t0 = time.perf_counter()
        source, target = task.source, 1 - task.source
        grasps: GraspSelection = self._grasps[source].Eval(context)
        if grasps.n_points < self.spec.push_min_points:
            other: GraspSelection = self._grasps[target].Eval(context)
            if other.n_points < self.spec.push_min_points:
                self._set(state, replace(task, mode=Mode.DONE, t_mode=t, done=Done.EMPTY))
                return
            self._switch(state, task, t)
            return
        rng = generator(self.scenario.seed, Stream.STATION_PLAN, task.events)
        q = self._iiwa.Eval(context)[:7]
        # Grasps that pass the post-checks first, then a push, then demoted grasps
        # (planning.fallback).
        if task.failures < self.spec.max_failures:
            task, started = self._start_pick(state, task, grasps, q, t, t0, rng, 0)
            if started:
                return
        if task.pushes < self.spec.max_pushes:
            pushed = self._plan_push(grasps, source, q, t, rng)
            if pushed.ok:
                event = Event(task.events, "push", source, source, t, t, RobotView.PUSHED,
                              n_points=grasps.n_points,
                              plan_wall_s=time.perf_counter() - t0)
                self._set(state, replace(task, mode=Mode.PUSH, t_mode=t, pending=event,
                                         events=task.events + 1, pushes=task.pushes + 1,
                                         failures=0, failed=()), pushed.motion)
                return
        for tier in fallback_tiers(task.failures, self.spec.max_failures):
            task, started = self._start_pick(state, task, grasps, q, t, t0, rng, tier,
                                             record_no_path=False)
            if started:
                return
        stuck = tuple(sorted(set(task.stuck) | {source}))
        other_empty = self._grasps[target].Eval(context).n_points < self.spec.push_min_points
        if set(stuck) >= {0, 1} or other_empty:
            # Nothing left to try in either bin: a switch would only come back here.
            self._set(state, replace(task, mode=Mode.DONE, t_mode=t, stuck=stuck,
                                     done=Done.STUCK))
            return
        self._switch(state, replace(task, stuck=stuck), t)

    def _start_pick(self, state, task: TaskState, grasps: GraspSelection,
                    q: np.ndarray, t: float, t0: float, rng: np.random.Generator, tier: int,
                    record_no_path: bool = True) -> tuple[TaskState, bool]:
        """Start the pick of the best untried reachable grasp of demotion ``tier``; if
        there is none, the task (with a no_path attempt when candidates were tried and
        ``record_no_path``) and False."""
        source, target = task.source, 1 - task.source
        cell, p_drop = self._drop_point(task, target)
        planned, k, tried = self._plan_pick(task, grasps, q, t, p_drop, rng,
                                            grasps.tier == tier)
        if planned is not None and planned.ok:
            drops = list(task.drops)
            counts = list(drops[target])
            counts[cell] += 1
            drops[target] = tuple(counts)
            event = Event(task.events, "pick", source, target, t, t, RobotView.PLACED,
                          X_WG=tuple(grasps.X_WG[k].reshape(-1)), cost=float(grasps.cost[k]),
                          terms=tuple(grasps.terms[k].items()),
                          candidates_tried=tried, plan_wall_s=time.perf_counter() - t0,
                          selection_wall_s=grasps.plan_s, n_points=grasps.n_points,
                          cloud_G=cloud_in_gripper(grasps.xyz, grasps.normals,
                                                   grasps.X_WG[k]))
            self._set(state, replace(task, mode=Mode.PICK, t_mode=t, pending=event,
                                     events=task.events + 1, drops=tuple(drops)),
                      planned.motion)
            return task, True
        if tried and record_no_path:  # untried grasps exist but none can be reached
            event = Event(task.events, "pick", source, target, t, t, RobotView.NO_PATH,
                          candidates_tried=tried, n_points=grasps.n_points,
                          plan_wall_s=time.perf_counter() - t0)
            task = replace(task, events=task.events + 1, last=event,
                           failures=task.failures + 1)
        return task, False

    def _switch(self, state, task: TaskState, t: float) -> None:
        """Clear the other bin next (the direction reverses)."""
        self._set(state, replace(task, source=1 - task.source, failures=0, pushes=0,
                                 failed=(), mode=Mode.PERCEIVE, t_mode=t))

    def _plan_pick(self, task: TaskState, grasps: GraspSelection, q: np.ndarray, t: float,
                   p_drop: np.ndarray, rng: np.random.Generator, allowed: np.ndarray
                   ) -> tuple[PlannedMotion | None, int, int]:
        """The best untried grasp among the ``allowed`` (K,) that plans (releasing over
        ``p_drop``), its index, and the candidates tried."""
        config = self.scenario.grasp
        failed = [np.asarray(X, float).reshape(4, 4) for X in task.failed]
        failed_spots = np.array([_pad_centre(X) for X in failed]).reshape(-1, 3)
        target = self.bins[1 - task.source]
        tried, last = 0, None
        for k in np.flatnonzero(allowed):
            X = grasps.X_WG[k]
            if any(pose_distance(X[None], X_f, config.dedup_rot_scale)[0]
                   < config.dedup_distance for X_f in failed):
                continue
            if len(failed_spots) and np.min(np.linalg.norm(
                    failed_spots - _pad_centre(X), axis=1)) < FAILED_SPOT_RADIUS:
                continue
            if tried >= MAX_CANDIDATES:
                break
            tried += 1
            last = self.planner.pick(t, q, RigidTransform(X), target, p_drop, rng)
            if last.ok:
                return last, int(k), tried
        return last, -1, tried

    def _drop_point(self, task: TaskState, target: int) -> tuple[int, np.ndarray]:
        """The least-used cell of the drop grid over bin ``target``, and its centre in W."""
        nx, ny = self.spec.drop_grid
        counts = np.asarray(task.drops[target])
        cell = int(np.argmin(counts))
        bin_ = self.bins[target]
        half = bin_.inner_half[:2] - DROP_WALL_CLEARANCE
        ix, iy = divmod(cell, ny)
        p_B = np.array([(-half[0] + (2 * ix + 1) * half[0] / nx),
                        (-half[1] + (2 * iy + 1) * half[1] / ny), 0.0])
        return cell, bin_.X_WB.multiply(p_B)

    def _plan_push(self, grasps: GraspSelection, source: int, q: np.ndarray, t: float,
                   rng: np.random.Generator) -> PlannedMotion:
        """A push toward the bin centre, from beside the cluster on the side away from it."""
        stroke = push_stroke(grasps.xyz, self.bins[source], self.spec.push_distance, rng)
        if stroke is None:
            return PlannedMotion(None, PlanFailure.NO_PATH, "no push clear of the walls")
        return self.planner.push(t, q, stroke, rng)


def _pad_centre(X_WG: np.ndarray) -> np.ndarray:
    """p_W of the pads' centre for grasp pose X_WG (4, 4)."""
    return X_WG[:3, 3] + WSG_50.pad_center_y * X_WG[:3, 1]


@dataclass
class EventLog:
    """Collects the planner's finished events from a running simulation, in order."""

    planner: TaskPlanner
    events: list[Event] = field(default_factory=list)

    def poll(self, planner_context) -> list[Event]:
        """New events since the last poll."""
        task = self.planner.task_state(planner_context)
        new = []
        if task.last is not None and (not self.events
                                      or task.last.index > self.events[-1].index):
            new.append(task.last)
        self.events += new
        return new
