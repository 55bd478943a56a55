"""The task planner as a behaviour tree: find an object, pick it up, place it in the
other bin; push when nothing can be grasped; ask for help when nothing works.

The tree drives the same station and the same skills (``task_skills``) as the
state machine, ticked by the same periodic update (``task_system``); its
memory lives in the task state, so the Context can be cloned. The reactive
sequences check their conditions again on every tick: a drop during the carry
fails "object grasped?", which halts the carry, and the tree records the
failure, goes home and re-plans, without a state of its own for it.

    clear the bins                      sequence (memory), started again when it ends
      wait for the piles to settle
      one step                          fallback (memory)
        both bins empty -> stop "empty"
        source bin empty -> switch bin
        move an object, or push         sequence (memory)
          plan a pick or a push         a grasp that passes the checks (while failures
                                        are left), else a push (while pushes are left)
          carry it out, or recover      pick (approach, close, lift), transport, place
                                        (released where it meets the pile);
                                        or push; on a failure record it and go home
        move an object by a demoted grasp    pose-demoted, else cloud-demoted, as
                                             planning.fallback orders them; carry it out
        give up on this bin -> switch bin        (the other one holds objects, untried)
        push again before asking for help        (up to stuck_pushes in a row)
        ask for help                             (the run stops "needs_help")
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np

from binpick.models.bins import BinGeometry
from binpick.planning.arm_planner import ArmPlanner
from binpick.planning.behaviour_tree import (
    Action,
    Condition,
    Fallback,
    Invert,
    Node,
    Sequence,
    Status,
    Tree,
    TreeMemory,
)
from binpick.planning.fallback import fallback_tiers
from binpick.planning.motion import Motion
from binpick.planning.task_state import Done, Mode, RobotView, TaskState
from binpick.planning.task_system import StationTaskSystem
from binpick.seeds import Stream, generator
from binpick.spec import Scenario

SUCCESS, FAILURE, RUNNING = Status.SUCCESS, Status.FAILURE, Status.RUNNING


@dataclass(frozen=True)
class TreeTaskState(TaskState):
    """The task state with the tree's memory; t_rest: s, since when the arm has left the
    piles alone."""

    tree: TreeMemory | None = None
    t_rest: float = 0.0


class Board:
    """What the tree's nodes read and write during one tick. The cameras render only
    when a node asks for a bin's grasps."""

    def __init__(self, system: TreePlanner, context, task: TreeTaskState, t: float):
        self.system, self.skills, self.spec = system, system.skills, system.spec
        self.context, self.t, self.task = context, t, task
        self.motion: Motion = system.motion(context)
        self.new_motion: Motion | None = None
        self.t0 = time.perf_counter()
        self._grasps: dict = {}
        self._rng: np.random.Generator | None = None
        self._q: np.ndarray | None = None

    @property
    def q(self) -> np.ndarray:
        if self._q is None:
            self._q = self.system.arm_q(self.context)
        return self._q

    @property
    def width(self) -> float:
        return self.system.width(self.context)

    @property
    def rng(self) -> np.random.Generator:
        """The planning draws of this decision (seeded like the state machine's)."""
        if self._rng is None:
            self._rng = generator(self.system.scenario.seed, Stream.STATION_PLAN,
                                  self.task.events)
        return self._rng

    def grasps(self, bin_index: int):
        if bin_index not in self._grasps:
            self._grasps[bin_index] = self.system.grasps(self.context, bin_index)
        return self._grasps[bin_index]

    @property
    def source(self) -> int:
        return self.task.source

    def update(self, **fields) -> Status:
        self.task = replace(self.task, **fields)
        return SUCCESS

    def run(self, motion: Motion, mode: Mode) -> None:
        self.motion = self.new_motion = motion
        self.task = replace(self.task, mode=mode, t_mode=self.t)


# ------------------------------------------------------------------ conditions


def source_empty(b: Board) -> bool:
    return b.skills.is_empty(b.grasps(b.source))


def other_empty(b: Board) -> bool:
    return b.skills.is_empty(b.grasps(1 - b.source))


def tracking_ok(b: Board) -> bool:
    return b.skills.tracking_ok(b.task, b.motion, b.q, b.t)


def object_grasped(b: Board) -> bool:
    return not b.skills.grip_closed(b.width)


def tier_worth_a_try(tier: int):
    """Tier 0 while failures are left; the demoted tiers as ``planning.fallback`` says."""
    def check(b: Board) -> bool:
        if tier == 0:
            return b.task.failures < b.spec.max_failures
        return tier in fallback_tiers(b.task.failures, b.spec.max_failures)
    return check


def grasp_available(tier: int):
    def check(b: Board) -> bool:
        return len(b.skills.untried(b.task, b.grasps(b.source), tier)) > 0
    return check


def pushes_left(b: Board) -> bool:
    return b.task.pushes < b.spec.max_pushes


def stuck_pushes_left(b: Board) -> bool:
    return b.task.pushes < b.spec.stuck_pushes


def other_bin_untried(b: Board) -> bool:
    return (1 - b.source) not in b.task.stuck


# --------------------------------------------------------------------- actions


def settle(b: Board) -> Status:
    """Wait until the piles have rested ``settle_time`` since the arm last touched them
    (its stop, or a placed pick's release)."""
    if b.t - b.task.t_rest >= b.spec.settle_time - 1e-9:
        return b.update(mode=Mode.PERCEIVE, t_mode=b.t)
    if b.task.mode is not Mode.SETTLE:
        b.update(mode=Mode.SETTLE, t_mode=b.t)
    return RUNNING


def select_grasp(tier: int):
    """Plan the pick of the best untried reachable grasp of ``tier`` (a miss of every
    candidate of tier 0 is a no_path attempt)."""
    def step(b: Board) -> Status:
        task, motion = b.skills.start_pick(
            b.task, b.grasps(b.source), b.q, b.t, b.t0, b.rng, tier, record_no_path=tier == 0,
            target_surface=lambda: b.system.surface(b.context, 1 - b.source))
        b.task = task
        if motion is None:
            return FAILURE
        b.run(motion, Mode.PICK)
        return SUCCESS
    return step


def follow(phase: str | None):
    """Running until the motion has passed ``phase`` (None: its end, where the arm rests)."""
    def step(b: Board) -> Status:
        t_end = b.motion.end_time if phase is None else b.motion.end_of(phase)
        if b.t < t_end - 1e-9:
            return RUNNING
        if phase is None:
            b.update(t_rest=b.t)
        return SUCCESS
    return step


def measure_grip(b: Board) -> Status:
    return b.update(closed_checked=True, width_at_close=b.width)


def record(view: RobotView):
    """End the attempt as ``view`` (a placed pick or a finished push)."""
    def step(b: Board) -> Status:
        task = b.skills.finish(b.task, b.t, view, b.motion.phases[-1][0])
        if view is RobotView.PLACED:
            task = b.skills.placed(task)
        b.task = replace(task, mode=Mode.SETTLE, t_mode=b.t,
                         t_rest=b.skills.resting_since(view, b.motion, b.t))
        return SUCCESS
    return step


def release_on_contact(b: Board) -> Status:
    """The place met the pile (a tracking error on the way down): release there and go
    on with the pick's retreat and way home; FAILURE for any other tracking error."""
    rest = b.skills.release_on_contact(b.task, b.motion, b.q, b.t)
    if rest is None:
        return FAILURE
    b.motion = b.new_motion = rest
    return SUCCESS


def record_failure(b: Board) -> Status:
    """End the attempt as the sensors tell it: a tracking error; a miss if the grip was
    closed when measured after the close; else a drop (it closed since)."""
    skills, task = b.skills, b.task
    phase = b.motion.phase_at(b.t)
    if not skills.tracking_ok(task, b.motion, b.q, b.t):
        view = RobotView.TRACKING
    elif np.isnan(task.width_at_close) or skills.grip_closed(task.width_at_close):
        view, phase = RobotView.MISS, "close"
    else:
        view = RobotView.DROP
    b.task = skills.count_failure(skills.finish(task, b.t, view, phase))
    return SUCCESS


def plan_home(b: Board) -> Status:
    home = b.skills.go_home(b.t, b.q, b.motion.opening_at(b.t), b.motion)
    if not home.ok:
        return FAILURE
    b.run(home.motion, Mode.HOME)
    return SUCCESS


def plan_push(b: Board) -> Status:
    task, motion = b.skills.start_push(b.task, b.grasps(b.source), b.q, b.t, b.t0, b.rng,
                                       b.system.opening(b.context))
    if motion is None:
        return FAILURE
    b.task = task
    b.run(motion, Mode.PUSH)
    return SUCCESS


def switch_bin(b: Board) -> Status:
    b.task = replace(b.skills.switch(b.task), mode=Mode.PERCEIVE, t_mode=b.t)
    return SUCCESS


def give_up_on_source(b: Board) -> Status:
    b.task = replace(b.task, stuck=tuple(sorted(set(b.task.stuck) | {b.source})))
    return switch_bin(b)


def stop(done: Done):
    def step(b: Board) -> Status:
        note = ""
        if done is Done.NEEDS_HELP:
            note = ask_for_help_note(b)
        elif done is Done.NO_PATH_HOME:
            b.run(Motion.hold(b.t, b.q, b.system.opening(b.context), 1e6), Mode.DONE)
            note = f"no checked move home from where the arm stopped ({b.task.last.view} " \
                   f"during {b.task.last.phase})" if b.task.last else "no checked move home"
        return b.update(mode=Mode.DONE, t_mode=b.t, done=done, note=note)
    return step


def ask_for_help_note(b: Board) -> str:
    """What the robot tried, for the person it asks."""
    s, task = b.source, b.task
    other = "is empty" if other_empty(b) else "had no grasp either"
    return (f"help: bin {s} still holds {b.grasps(s).n_points} points, but no grasp could be "
            f"picked after {task.pushes} pushes ({task.failures} failed picks in a row, "
            f"{len(task.failed)} spots tried); bin {1 - s} {other}")


# ------------------------------------------------------------------------ tree


def _guarded(name: str, action: Node, *guards: Node) -> Node:
    """A reactive sequence: the guards are checked again on every tick of the action."""
    return Sequence(name, *guards, action)


def _tracking() -> Node:
    return Condition("tracking ok?", tracking_ok)


def _grasped() -> Node:
    return Condition("object grasped?", object_grasped)


def _select(name: str, tier: int) -> Node:
    return Sequence(name, Condition("worth a try?", tier_worth_a_try(tier)),
                    Condition("grasp available?", grasp_available(tier)),
                    Action("select grasp", select_grasp(tier)))


def _carry_out() -> Node:
    """Run the planned attempt; on any failure, record it and go home."""
    pick = Sequence(
        "pick, transport, place",
        Condition("picking?", lambda b: b.task.pending.kind == "pick"),
        Sequence("pick (approach, close, lift)",
                 _guarded("approach and close",
                          Action("approach and close", follow("close")), _tracking()),
                 Action("measure the grip", measure_grip),
                 _grasped(),
                 _guarded("lift", Action("lift", follow("lift")), _tracking(), _grasped()),
                 memory=True),
        _guarded("transport", Action("carry to the other bin", follow("carry")),
                 _tracking(), _grasped()),
        _guarded("place", Action("release", follow("release")),
                 Fallback("tracking ok, or the object met the pile", _tracking(),
                          Action("release on contact", release_on_contact))),
        _guarded("return", Action("move home", follow(None)), _tracking()),
        Action("record: placed", record(RobotView.PLACED)),
        memory=True)
    push = Sequence(
        "push and return",
        Condition("pushing?", lambda b: b.task.pending.kind == "push"),
        _guarded("sweep", Action("lower, sweep, return", follow(None)), _tracking()),
        Action("record: pushed", record(RobotView.PUSHED)),
        memory=True)
    recover = Sequence(
        "recover",
        Action("record the failure", record_failure),
        Fallback("go home, or stop",
                 Sequence("go home", Action("plan a checked move home", plan_home),
                          Action("move home", follow(None)), memory=True),
                 Action("stop: no path home", stop(Done.NO_PATH_HOME)),
                 memory=True),
        memory=True)
    return Fallback("carry it out, or recover", pick, push, recover, memory=True)


def clearing_tree() -> Tree:
    """The clutter-clearing tree (see the module docstring)."""
    return Tree(Sequence(
        "clear the bins",
        Action("wait for the piles to settle", settle),
        Fallback(
            "one step",
            Sequence("both bins empty", Condition("source bin empty?", source_empty),
                     Condition("other bin empty?", other_empty),
                     Action("stop: empty", stop(Done.EMPTY))),
            Sequence("source bin empty", Condition("source bin empty?", source_empty),
                     Action("switch bin", switch_bin)),
            # The order of planning.fallback: passing grasps, a push, demoted grasps.
            Sequence("move an object, or push",
                     Fallback("plan a pick or a push",
                              _select("a grasp that passes the checks", 0),
                              Sequence("a push", Condition("pushes left?", pushes_left),
                                       Action("plan a push", plan_push))),
                     _carry_out(),
                     memory=True),
            Sequence("move an object by a demoted grasp",
                     Fallback("plan a demoted pick", _select("a pose-demoted grasp", 1),
                              _select("a cloud-demoted grasp", 2)),
                     _carry_out(),
                     memory=True),
            Sequence("give up on this bin", Condition("other bin untried?", other_bin_untried),
                     Invert("other bin holds objects?",
                            Condition("other bin empty?", other_empty)),
                     Action("switch bin", give_up_on_source)),
            # Nowhere else to go: each push changes the pile, so push again before asking.
            Sequence("push again before asking for help",
                     Condition("last-resort pushes left?", stuck_pushes_left),
                     Action("plan a push", plan_push),
                     _carry_out(),
                     memory=True),
            Action("ask for help", stop(Done.NEEDS_HELP)),
            memory=True),
        memory=True))


class TreePlanner(StationTaskSystem):
    """The behaviour-tree planner (``station.planner.kind: bt``)."""

    def __init__(self, scenario: Scenario, planner: ArmPlanner,
                 bins: tuple[BinGeometry, BinGeometry], source: int = 0):
        self.tree = clearing_tree()
        super().__init__(scenario, planner, bins, self.initial_state(
            scenario, source, TreeTaskState, tree=self.tree.initial_memory()))

    def decide(self, context, state, task: TreeTaskState, t: float) -> None:
        board = Board(self, context, task, t)
        _, memory = self.tree.tick(board, task.tree)
        self.set_state(state, replace(board.task, tree=memory), board.new_motion)

    def render(self, context) -> str:
        """The tree with each node's last status (``binpick clear --show-tree``)."""
        return self.tree.render(self.task_state(context).tree)
