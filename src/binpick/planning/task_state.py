"""What a station task planner knows and reports, whichever planner it is.

``TaskState`` is held as abstract state in the Context (pydrake deep-copies
Python values on every update, so it is a small frozen dataclass). ``Event``
is one attempt, a pick or a push, as the planner saw it through the robot's
own sensors; the clearing run's ground-truth judge classifies it.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

import numpy as np


class Mode(enum.StrEnum):
    """What the arm is doing (the state machine's modes; the tree reports the same)."""

    SETTLE = "settle"
    PERCEIVE = "perceive"
    PICK = "pick"
    PUSH = "push"
    HOME = "home"
    DONE = "done"


class Done(enum.StrEnum):
    """Why the planner stopped."""

    EMPTY = "empty"  # both bins empty
    STUCK = "stuck"  # no grasp after the allowed pushes, in both bins (the state machine)
    NEEDS_HELP = "needs_help"  # the same, where the behaviour tree asks a person for help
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
    stroke: str = ""  # a push's stroke kind ("beside", "top", "rolled ...": planning.push)
    plan_failures: str = ""  # no_path: why the candidates failed, e.g. "grasp pose 7, transit 3"
    cloud_G: np.ndarray = field(default_factory=lambda: np.zeros((0, 6), np.float32),
                                compare=False)


@dataclass(frozen=True)
class TaskState:
    """Everything a planner decides from (held as abstract state)."""

    mode: Mode = Mode.SETTLE
    t_mode: float = 0.0  # s, when the current mode began
    source: int = 0
    events: int = 0  # attempts (picks and pushes) started
    failures: int = 0  # failed picks in a row on the source
    pushes: int = 0  # pushes on the source since its last success
    stuck: tuple[int, ...] = ()  # bins with no grasp after the allowed pushes
    failed: tuple = ()  # (16,) X_WG of picks that failed on the source since a push or switch
    drops: tuple = ((), ())  # per bin: drop-grid cell counts
    closed_checked: bool = False  # the grip was measured after the close
    width_at_close: float = float("nan")
    pending: Event | None = None  # the attempt in progress
    last: Event | None = None  # the last finished attempt
    done: str = ""
    note: str = ""  # why the planner stopped, in words


class EventLog:
    """Collects a planner's finished events from a running simulation, in order."""

    def __init__(self, planner):
        self.planner = planner
        self.events: list[Event] = []

    def poll(self, planner_context) -> list[Event]:
        """New events since the last poll."""
        task = self.planner.task_state(planner_context)
        new = []
        if task.last is not None and (not self.events
                                      or task.last.index > self.events[-1].index):
            new.append(task.last)
        self.events += new
        return new
