"""The Drake side of a station task planner: ports, Context state, the robot's senses.

Both planners (the state machine and the behaviour tree) are LeafSystems of
this shape. All task state lives in the Context (abstract state), changed by
a periodic unrestricted update and an initialization event, so a simulation
can be saved, cloned and replayed; the current ``Motion`` is its own abstract
value. A subclass decides in ``decide``.

The planner knows only the robot's own sensors: the arm's joint positions
(tracking) and the finger opening. It never reads object poses; the
ground-truth judge of the clearing run does that.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, LeafSystem

from binpick.models.bins import BinGeometry
from binpick.models.gripper import WSG_50
from binpick.planning.arm_planner import ArmPlanner
from binpick.planning.grasp_selector import BinSurface, GraspSelection
from binpick.planning.motion import Motion
from binpick.planning.task_skills import TaskSkills
from binpick.planning.task_state import Mode, TaskState
from binpick.spec import Scenario


class StationTaskSystem(LeafSystem):
    """Inputs: ``iiwa_state`` (14,), ``wsg_state`` (4,), ``grasps_<b>`` (GraspSelection)
    and ``surface_<b>`` (BinSurface) for each bin. Outputs: ``iiwa_desired_state`` (14,),
    ``wsg_desired_state`` (4,), ``attempt`` (1,): the next attempt's number, which seeds
    the grasp selectors."""

    def __init__(self, scenario: Scenario, planner: ArmPlanner,
                 bins: tuple[BinGeometry, BinGeometry], initial: TaskState):
        super().__init__()
        self.scenario, self.planner, self.bins = scenario, planner, bins
        self.skills = TaskSkills(scenario, planner, bins)
        self.spec = scenario.station.planner
        self.home = planner.home
        self.q_open = planner.q_open
        self._iiwa = self.DeclareVectorInputPort("iiwa_state", BasicVector(14))
        self._wsg = self.DeclareVectorInputPort("wsg_state", BasicVector(4))
        self._grasps = [self.DeclareAbstractInputPort(
            f"grasps_{b}", AbstractValue.Make(GraspSelection.empty(b))) for b in (0, 1)]
        self._surfaces = [self.DeclareAbstractInputPort(
            f"surface_{b}", AbstractValue.Make(BinSurface.empty(b))) for b in (0, 1)]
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

    @staticmethod
    def initial_state(scenario: Scenario, source: int, state_type: type = TaskState,
                      **fields) -> TaskState:
        """The task state at the start: clearing ``source``, no drop point used yet."""
        nx, ny = scenario.station.planner.drop_grid
        return state_type(source=source, drops=(tuple([0] * nx * ny),) * 2, **fields)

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

    # ---------------------------------------------------------------- senses
    def arm_q(self, context) -> np.ndarray:
        """(7,) rad, the arm's measured joint positions."""
        return self._iiwa.Eval(context)[:7]

    def opening(self, context) -> float:
        """m, the measured opening of one finger."""
        x = self._wsg.Eval(context)
        return 0.5 * float(x[1] - x[0])

    def width(self, context) -> float:
        """m, the measured pad-to-pad width."""
        return float(WSG_50.pad_width(2.0 * self.opening(context)))

    def grasps(self, context, bin_index: int) -> GraspSelection:
        """Bin ``bin_index``'s ranked grasps (the cameras render and the selector runs)."""
        return self._grasps[bin_index].Eval(context)

    def surface(self, context, bin_index: int) -> BinSurface:
        """What bin ``bin_index``'s cameras see of its pile (they render; no grasps)."""
        return self._surfaces[bin_index].Eval(context)

    # ---------------------------------------------------------------- events
    def _initialize(self, context, state) -> None:
        t = context.get_time()
        task = replace(self.task_state(context), t_mode=t)
        self.set_state(state, task, Motion.hold(t, self.arm_q(context), self.opening(context),
                                                1e6))

    def set_state(self, state, task: TaskState, motion: Motion | None = None) -> None:
        state.get_mutable_abstract_state(int(self._task)).set_value(task)
        if motion is not None:
            state.get_mutable_abstract_state(int(self._motion)).set_value(motion)

    def _update(self, context, state) -> None:
        task = self.task_state(context)
        if task.mode is Mode.DONE:
            return
        self.decide(context, state, task, context.get_time())

    def decide(self, context, state, task: TaskState, t: float) -> None:
        """One decision of the planner (every period until done)."""
        raise NotImplementedError
