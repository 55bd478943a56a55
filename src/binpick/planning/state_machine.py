"""The task planner as a state machine: it clears one bin into the other and back,
pushing when nothing can be grasped.

The Drake plumbing (ports, Context state, senses) is ``task_system``; what each
step does is ``task_skills``. This module is the transitions only. Modes::

    SETTLE --(settle_time)--> PERCEIVE --grasp planned (a passing one; when all are out
       ^                          |        of reach, a tier-1 one)--> PICK --done--> SETTLE
       |                          |  \\--no passing grasp / K failures--> PUSH --done--> SETTLE
       |                          |--no push left--> a demoted grasp (planning.fallback)
       |                          |--source empty, or nothing left to try--> switch source
       |                          |--both empty--> DONE(empty)
       |                          |--nothing to try in one bin, the other empty or also
       |                          |  stuck--> PUSH again (up to stuck_pushes), then DONE(stuck)
       +---- HOME <-- miss, drop, tracking error (a checked move home; during the
                      place, the object met the pile: it is released there instead)
"""

from __future__ import annotations

import time
from dataclasses import replace

from binpick.models.bins import BinGeometry
from binpick.planning.arm_planner import ArmPlanner
from binpick.planning.fallback import fallback_tiers
from binpick.planning.motion import Motion
from binpick.planning.task_state import Done, Mode, RobotView, TaskState
from binpick.planning.task_system import StationTaskSystem
from binpick.seeds import Stream, generator
from binpick.spec import Scenario


class TaskPlanner(StationTaskSystem):
    """The state-machine planner (``station.planner.kind: fsm``)."""

    def __init__(self, scenario: Scenario, planner: ArmPlanner,
                 bins: tuple[BinGeometry, BinGeometry], source: int = 0):
        super().__init__(scenario, planner, bins, self.initial_state(scenario, source))

    def decide(self, context, state, task: TaskState, t: float) -> None:
        if task.mode in (Mode.PICK, Mode.PUSH, Mode.HOME):
            # An attempt that ends here is recorded in its own tick, before the next starts.
            self._follow(context, state, task, t)
            return
        if task.mode is Mode.SETTLE:
            if t - task.t_mode < self.spec.settle_time - 1e-9:
                return
            # Settled: perceive in this tick rather than idle a period.
            task = replace(task, mode=Mode.PERCEIVE, t_mode=t)
            self.set_state(state, task)
        if task.mode is Mode.PERCEIVE:
            self._perceive(context, state, task, t)

    # ------------------------------------------------------------ following
    def _follow(self, context, state, task: TaskState, t: float) -> None:
        skills, motion = self.skills, self.motion(context)
        phase = motion.phase_at(t)
        q = self.arm_q(context)
        if task.mode is not Mode.HOME and not skills.tracking_ok(task, motion, q, t):
            rest = skills.release_on_contact(task, motion, q, t)
            if rest is not None:  # the place met the pile: release there, go on
                self.set_state(state, task, rest)
                return
            self._abort(context, state, task, t, RobotView.TRACKING, phase)
            return
        if task.mode is Mode.PICK:
            width = self.width(context)
            closed = skills.grip_closed(width)
            if not task.closed_checked and t >= motion.end_of("close") - 1e-9:
                task = replace(task, closed_checked=True, width_at_close=width)
                if closed:
                    self._abort(context, state, task, t, RobotView.MISS, "close")
                    return
                self.set_state(state, task)
            if task.closed_checked and phase in ("lift", "carry") and closed:
                self._abort(context, state, task, t, RobotView.DROP, phase)
                return
        if t < motion.end_time - 1e-9:
            return
        view = {Mode.PICK: RobotView.PLACED, Mode.PUSH: RobotView.PUSHED}.get(task.mode)
        if view is None:  # home after an abort
            self.set_state(state, replace(task, mode=Mode.SETTLE, t_mode=t))
            return
        task = skills.finish(task, t, view, motion.phases[-1][0])
        if view is RobotView.PLACED:
            task = skills.placed(task)
        self.set_state(state, replace(task, mode=Mode.SETTLE,
                                      t_mode=skills.resting_since(view, motion, t)))

    def _abort(self, context, state, task: TaskState, t: float, view: RobotView,
               phase: str) -> None:
        """End the attempt as ``view`` and go home by a checked move."""
        skills = self.skills
        task = skills.count_failure(skills.finish(task, t, view, phase))
        q = self.arm_q(context)
        motion = self.motion(context)
        home = skills.go_home(t, q, motion.opening_at(t), motion)
        if not home.ok:
            self.set_state(state, replace(task, mode=Mode.DONE, t_mode=t,
                                          done=Done.NO_PATH_HOME,
                                          note="no checked move home from where the arm "
                                               f"stopped ({view} during {phase})"),
                           Motion.hold(t, q, self.opening(context), 1e6))
            return
        self.set_state(state, replace(task, mode=Mode.HOME, t_mode=t), home.motion)

    # ------------------------------------------------------------ perceiving
    def _perceive(self, context, state, task: TaskState, t: float) -> None:
        t0 = time.perf_counter()
        skills = self.skills
        source, target = task.source, 1 - task.source
        grasps = self.grasps(context, source)
        if skills.is_empty(grasps):
            if skills.is_empty(self.grasps(context, target)):
                self.set_state(state, replace(task, mode=Mode.DONE, t_mode=t, done=Done.EMPTY))
                return
            self._switch(state, task, t)
            return
        rng = generator(self.scenario.seed, Stream.STATION_PLAN, task.events)
        q = self.arm_q(context)

        def pick(task: TaskState, tier: int, record_no_path: bool = True) -> TaskState | None:
            task, motion = skills.start_pick(task, grasps, q, t, t0, rng, tier, record_no_path,
                                             lambda: self.surface(context, target))
            if motion is None:
                return task
            self.set_state(state, replace(task, mode=Mode.PICK, t_mode=t), motion)
            return None

        # Grasps that pass the post-checks first, then a push, then demoted grasps
        # (planning.fallback).
        if task.failures < self.spec.max_failures:
            task = pick(task, 0)
            if task is None:
                return
        if task.pushes < self.spec.max_pushes:
            pushed, motion = skills.start_push(task, grasps, q, t, t0, rng,
                                                self.opening(context))
            if motion is not None:
                self.set_state(state, replace(pushed, mode=Mode.PUSH, t_mode=t), motion)
                return
        for tier in fallback_tiers(task.failures, self.spec.max_failures):
            task = pick(task, tier, record_no_path=False)
            if task is None:
                return
        nowhere_else = target in task.stuck or skills.is_empty(self.grasps(context, target))
        if nowhere_else and task.pushes < self.spec.stuck_pushes:
            # A switch would only come back here: push again rather than stop.
            pushed, motion = skills.start_push(task, grasps, q, t, t0, rng,
                                                self.opening(context))
            if motion is not None:
                self.set_state(state, replace(pushed, mode=Mode.PUSH, t_mode=t), motion)
                return
        stuck = tuple(sorted(set(task.stuck) | {source}))
        if nowhere_else:
            # Nothing left to try in either bin.
            self.set_state(state, replace(task, mode=Mode.DONE, t_mode=t, stuck=stuck,
                                          done=Done.STUCK,
                                          note=f"no grasp in bin {source} after "
                                               f"{task.pushes} pushes; the other bin is "
                                               f"{'stuck too' if target in stuck else 'empty'}"))
            return
        self._switch(state, replace(task, stuck=stuck), t)

    def _switch(self, state, task: TaskState, t: float) -> None:
        self.set_state(state, replace(self.skills.switch(task), mode=Mode.PERCEIVE, t_mode=t))
