"""The station's action layer, shared by the state machine and the behaviour tree.

Each skill is a pure step from a ``TaskState`` (and what the robot senses) to
the next one, plus the arm ``Motion`` to run, if any: plan a pick of the best
untried reachable grasp of a tier, plan a push, end an attempt, count a
failure, switch bins. The planners differ only in how they choose the next
skill; what a skill does, and what it records, is the same for both.
"""

from __future__ import annotations

import time
from collections import Counter
from collections.abc import Callable
from dataclasses import replace

import numpy as np
from pydrake.math import RigidTransform

from binpick.grasping.grasp_cloud import cloud_in_gripper
from binpick.grasping.scoring import pose_distance
from binpick.models.bins import BinGeometry
from binpick.models.gripper import WSG_50
from binpick.planning.arm_planner import PLACE_RADIUS, ArmPlanner, PlanFailure, PlannedMotion
from binpick.planning.fallback import reach_fallback
from binpick.planning.grasp_selector import BinSurface, GraspSelection
from binpick.planning.motion import Motion
from binpick.planning.push import push_strokes
from binpick.planning.task_state import Event, RobotView, TaskState
from binpick.spec import Scenario

# m: a pad-to-pad width within this of fully closed means the fingers hold nothing.
EMPTY_WIDTH_TOLERANCE = 2e-3
# m: drop points keep this far from the target bin's walls.
DROP_WALL_CLEARANCE = 0.05
# m, how far inside the target bin's walls the held object's ends are placed.
PLACE_WALL_MARGIN = 0.02
# Pushes planned per push decision, best first, before the bin counts as having none the
# arm can reach (a rolled hand out of a corner may be out of the wrist's reach).
PUSH_CHOICES = 4
# A push's hand meets the pile by design: its tracking tolerance is this many times the
# arm's while it lowers and sweeps.
PUSH_TRACKING_FACTOR = 3.0
# m: a grasp whose pad centre lies this close to a failed grasp's aims at the same spot
# of the same object; like a person, the planner tries elsewhere first.
FAILED_SPOT_RADIUS = 0.04
# The motion phase after which a finished attempt's motion leaves the piles alone.
LEFT_ALONE_AFTER = {RobotView.PLACED: "release", RobotView.PUSHED: "raise"}


class TaskSkills:
    """What the station's planners can do. ``planner`` plans the arm's motions."""

    def __init__(self, scenario: Scenario, planner: ArmPlanner,
                 bins: tuple[BinGeometry, BinGeometry]):
        self.scenario, self.planner, self.bins = scenario, planner, bins
        self.spec = scenario.station.planner
        self.arm_spec = scenario.station.arm

    # ------------------------------------------------------------ sensing
    def is_empty(self, grasps: GraspSelection) -> bool:
        """The bin's cloud is too small to hold an object."""
        return grasps.n_points < self.spec.empty_points

    @staticmethod
    def grip_closed(width: float) -> bool:
        """The pads are (nearly) fully closed: they hold nothing."""
        return width < WSG_50.min_pad_width + EMPTY_WIDTH_TOLERANCE

    def tracking_ok(self, task: TaskState, motion: Motion, q: np.ndarray, t: float) -> bool:
        """The arm follows its command within the tolerance (wider while a push presses
        into the pile)."""
        error = float(np.max(np.abs(q - motion.q_at(t))))
        tolerance = self.arm_spec.tracking_tolerance
        pushing = task.pending is not None and task.pending.kind == "push"
        if pushing and motion.phase_at(t) in ("lower", "sweep"):
            tolerance *= PUSH_TRACKING_FACTOR
        return error <= tolerance

    def untried(self, task: TaskState, grasps: GraspSelection, tier: int) -> np.ndarray:
        """(M,) indices of the grasps of demotion ``tier`` that are not near a failed one,
        best first."""
        config = self.scenario.grasp
        failed = [np.asarray(X, float).reshape(4, 4) for X in task.failed]
        failed_spots = np.array([_pad_centre(X) for X in failed]).reshape(-1, 3)
        keep = []
        for k in np.flatnonzero(grasps.tier == tier):
            X = grasps.X_WG[k]
            if any(pose_distance(X[None], X_f, config.dedup_rot_scale)[0]
                   < config.dedup_distance for X_f in failed):
                continue
            if len(failed_spots) and np.min(np.linalg.norm(
                    failed_spots - _pad_centre(X), axis=1)) < FAILED_SPOT_RADIUS:
                continue
            keep.append(int(k))
        return np.array(keep, dtype=int)

    # ------------------------------------------------------------ picks
    def start_pick(self, task: TaskState, grasps: GraspSelection, q: np.ndarray, t: float,
                   t0: float, rng: np.random.Generator, tier: int,
                   record_no_path: bool = True,
                   target_surface: Callable[[], BinSurface] | None = None,
                   ) -> tuple[TaskState, Motion | None]:
        """The pick of the best untried reachable grasp of demotion ``tier``, or, when
        the tier has grasps but none is reachable, of the tier after it
        (``fallback.reach_fallback``) (an attempt pending, its motion). With none: the
        task (with a no_path attempt counted as a failure when candidates were tried and
        ``record_no_path``) and None.
        t0: perf_counter at the start of this decision (for the planning wall time).
        target_surface: what the target bin's cameras see, asked for (and rendered) only
        when there is a grasp to plan; None releases at the carry height."""
        target = 1 - task.source
        cell, p_drop = self.drop_point(task, target)
        # Every untried grasp of the selection (the selector's top-K) is planned before
        # the bin counts as having none reachable: a candidate that fails to plan costs
        # milliseconds, a no_path attempt a failed pick and a push.
        candidates = self.untried(task, grasps, tier)
        next_tier = reach_fallback(tier)
        if len(candidates) and next_tier is not None:  # the next tier, should none be reached
            candidates = np.r_[candidates, self.untried(task, grasps, next_tier)]
        surface = (target_surface() if len(candidates) and target_surface is not None
                   else None)
        spans = grasps.held_spans(candidates, self.scenario.grasp)
        pile_top_z = float(np.max(grasps.xyz[:, 2])) if len(grasps.xyz) else None
        tried, planned, k, failures = 0, None, -1, Counter()
        for k, span in zip(candidates, spans):
            tried += 1
            width = float(grasps.terms[k]["width"])
            p_k = held_inside(p_drop, grasps.X_WG[k], span, width, self.bins[target])
            surface_z = None if surface is None else surface.top_near(p_k, PLACE_RADIUS)
            planned = self.planner.pick(t, q, RigidTransform(grasps.X_WG[k]),
                                        self.bins[target], p_k, rng, surface_z,
                                        pile_top_z)
            if planned.ok:
                break
            failures[planned.detail or str(planned.failure)] += 1
        if planned is not None and planned.ok:
            drops = list(task.drops)
            counts = list(drops[target])
            counts[cell] += 1
            drops[target] = tuple(counts)
            event = Event(task.events, "pick", task.source, target, t, t, RobotView.PLACED,
                          X_WG=tuple(grasps.X_WG[k].reshape(-1)), cost=float(grasps.cost[k]),
                          terms=tuple(grasps.terms[k].items()),
                          candidates_tried=tried, plan_wall_s=time.perf_counter() - t0,
                          selection_wall_s=grasps.plan_s, n_points=grasps.n_points,
                          cloud_G=cloud_in_gripper(grasps.xyz, grasps.normals,
                                                   grasps.X_WG[k]))
            return replace(task, pending=event, events=task.events + 1,
                           drops=tuple(drops)), planned.motion
        if tried and record_no_path:  # untried grasps exist but none can be reached
            event = Event(task.events, "pick", task.source, target, t, t, RobotView.NO_PATH,
                          candidates_tried=tried, n_points=grasps.n_points,
                          plan_wall_s=time.perf_counter() - t0,
                          plan_failures=", ".join(f"{why} {n}"
                                                  for why, n in failures.most_common()))
            task = replace(task, events=task.events + 1, last=event,
                           failures=task.failures + 1)
        return task, None

    def drop_point(self, task: TaskState, target: int) -> tuple[int, np.ndarray]:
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

    # ------------------------------------------------------------ pushes
    def start_push(self, task: TaskState, grasps: GraspSelection, q: np.ndarray, t: float,
                   t0: float, rng: np.random.Generator,
                   opening: float) -> tuple[TaskState, Motion | None]:
        """A push toward the bin centre from beside the cluster on the side away from it
        (an attempt pending, its motion), or the task unchanged and None (also when the
        cloud is too small to be worth a push). opening: m, the fingers' now (a push
        leaves them closed)."""
        if grasps.n_points < self.spec.push_min_points:
            return task, None
        planned = PlannedMotion(None, PlanFailure.NO_PATH, "no push clear of the walls")
        roofs = (grasps.normals, WSG_50.pad_width(self.scenario.grasp.opening))
        for stroke in push_strokes(grasps.xyz, self.bins[task.source],
                                   self.spec.push_distance, rng, count=PUSH_CHOICES,
                                   roofs=roofs):
            planned = self.planner.push(t, q, stroke, rng, opening)
            if planned.ok:
                break
        if not planned.ok:
            return task, None
        event = Event(task.events, "push", task.source, task.source, t, t, RobotView.PUSHED,
                      n_points=grasps.n_points, plan_wall_s=time.perf_counter() - t0,
                      stroke=stroke.kind)
        return replace(task, pending=event, events=task.events + 1, pushes=task.pushes + 1,
                       failures=0, failed=()), planned.motion

    # ------------------------------------------------------------ endings
    @staticmethod
    def finish(task: TaskState, t: float, view: RobotView, phase: str) -> TaskState:
        """End the pending attempt as ``view`` in ``phase``."""
        if task.pending is None:
            return task
        event = replace(task.pending, t_end=t, view=view, phase=phase,
                        width_at_close=task.width_at_close)
        return replace(task, pending=None, last=event, closed_checked=False,
                       width_at_close=float("nan"))

    @staticmethod
    def count_failure(task: TaskState) -> TaskState:
        """After a failed attempt: one more failure in a row; a failed pick's pose is kept
        so the next plans try elsewhere."""
        if task.last is None or task.last.kind != "pick":
            return task
        return replace(task, failures=task.failures + 1, failed=task.failed + (task.last.X_WG,))

    @staticmethod
    def resting_since(view: RobotView, motion: Motion, t: float) -> float:
        """s, since when the piles have been left alone at t, the end of ``motion``: a
        placed pick's since its release, a finished push's since the hand rose clear of
        the pile (what follows, the retreat and the way home, touches no pile, so the next
        perception waits only for what is left of the settle time); anything else's since
        now."""
        phase = LEFT_ALONE_AFTER.get(view)
        if phase is not None and any(name == phase for name, _, _ in motion.phases):
            return min(motion.end_of(phase), t)
        return t

    @staticmethod
    def placed(task: TaskState) -> TaskState:
        """After a placed pick. Failed spots stay: the other objects did not move (a push
        or a switch clears them)."""
        return replace(task, failures=0, pushes=0, stuck=())

    @staticmethod
    def switch(task: TaskState) -> TaskState:
        """Clear the other bin next (the direction reverses)."""
        return replace(task, source=1 - task.source, failures=0, pushes=0, failed=())

    def release_on_contact(self, task: TaskState, motion: Motion, q: np.ndarray,
                           t: float) -> Motion | None:
        """When a pick's place stops short (the tracking error of a guarded move: the
        held object met the target pile), the rest of the pick from here, releasing where
        the arm stopped; None for every other tracking error (the attempt aborts)."""
        placing = (task.pending is not None and task.pending.kind == "pick"
                   and motion.phase_at(t) == "place")
        return self.planner.release_on_contact(motion, t, q) if placing else None

    def go_home(self, t: float, q: np.ndarray, opening: float,
                came_along: Motion | None = None) -> PlannedMotion:
        """A checked move home from q, holding ``opening`` until there; ``came_along``,
        the motion that brought the arm to q, is the way back of last resort."""
        return self.planner.go_home(t, q, opening, came_along)


def held_inside(p_drop_W: np.ndarray, X_WG: np.ndarray, span: np.ndarray, width: float,
                bin_: BinGeometry) -> np.ndarray:
    """(3,) the drop point nearest ``p_drop_W`` where the object grasp X_WG (4, 4) holds,
    as the hand keeps its orientation, lies inside ``bin_`` PLACE_WALL_MARGIN from its
    walls: the object reaches span (2,) m along z_G and width / 2 along x_G from the
    pads (``GraspSelection.held_spans``). A box held near one end hangs far past the
    hand; placed over a cell by the wall, it came to rest across the rim. The bin's
    centre when nothing fits."""
    R_WG = np.asarray(X_WG, float)[:3, :3]
    corners_G = np.array([[x, 0.0, z] for x in (-0.5 * width, 0.5 * width) for z in span])
    R_BW = bin_.X_WB.rotation().inverse().matrix()
    offsets_B = (corners_G @ R_WG.T @ R_BW.T)[:, :2]  # the object's corners from G, in B
    p_B = bin_.to_bin_frame(np.asarray(p_drop_W, float)[None])[0]
    room = bin_.inner_half[:2] - PLACE_WALL_MARGIN
    lo = -room - np.minimum(offsets_B.min(axis=0), 0.0)
    hi = room - np.maximum(offsets_B.max(axis=0), 0.0)
    xy = np.where(lo <= hi, np.clip(p_B[:2], lo, hi), 0.0)
    return bin_.X_WB.multiply(np.r_[xy, p_B[2]])


def _pad_centre(X_WG: np.ndarray) -> np.ndarray:
    """p_W of the pads' centre for grasp pose X_WG (4, 4)."""
    return X_WG[:3, 3] + WSG_50.pad_center_y * X_WG[:3, 1]
