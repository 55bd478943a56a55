"""Execute one push with the floating WSG 50 in physics.

``run_push_trial(state, stroke)`` builds the station of ``state`` with the
floating gripper, lowers the closed hand at the stroke's start, sweeps it
along the stroke and raises it, every move driven by the rig's PD-controlled
actuators. A push meets the pile by design, so a blocked hand is no abort: it
stops where the objects hold it, and the sweep goes on from there. Touching a
bin ends the push early (the pile is left as it is then). The outcome holds
the objects' poses after the push, for the next perception.
"""

from __future__ import annotations

import enum
import logging
import math
import time
from dataclasses import dataclass

import numpy as np

from binpick.experiments.grasp_trial import TrialTimings, build_rig_simulation
from binpick.planning.floating_motion import pile_top, plan_push_motion
from binpick.planning.push import PushStroke
from binpick.scene.state import SceneState
from binpick.spec import ExecutionSpec, Scenario
from binpick.station.meshcat import save_recording

log = logging.getLogger(__name__)


class PushStatus(enum.StrEnum):
    DONE = "done"  # the stroke ran to the end
    TOUCHED_BIN = "touched_bin"  # stopped early: the hand touched a bin wall
    BLEW_UP = "blew_up"  # the simulation failed or went non-finite


@dataclass(frozen=True)
class PushOutcome:
    """status, why, the objects' poses (N, 4, 4) at the end, indices of objects no longer
    inside the bin, the fastest object's speed (m/s) at the end, and the timings."""

    status: PushStatus
    reason: str
    X_WO_final: np.ndarray
    outside: tuple[int, ...]
    final_max_speed: float
    timings: TrialTimings


def run_push_trial(state: SceneState, stroke: PushStroke, *, scenario: Scenario | None = None,
                   execution: ExecutionSpec | None = None, meshcat=None,
                   record: str | None = None) -> PushOutcome:
    """Push the pile of ``state`` along ``stroke``; a blow-up is a status, not an exception.
    meshcat shows the push live, ``record`` (an HTML path) also saves a replay."""
    t_build = time.perf_counter()
    scenario = (scenario or state.scenario).validate()
    execution = execution or scenario.execution
    execution.validate()

    def plan(rig, rim_z):
        X_low = stroke.X_WG(stroke.p_start_W)
        clear = max(rim_z, pile_top(state, X_low, 0.0), pile_top(state, stroke.X_WG(
            stroke.p_end_W), 0.0)) + execution.start_clearance
        return plan_push_motion(stroke, execution, clear, rig)

    sim = build_rig_simulation(state, scenario, execution, plan, meshcat)
    build_wall = time.perf_counter() - t_build
    t_sim = time.perf_counter()
    status, reason, t = PushStatus.DONE, "", 0.0
    for t in sim.check_times(execution.check_period):
        problem = sim.advance(t)
        if problem:
            status, reason = PushStatus.BLEW_UP, problem
            break
        if sim.judge.gripper_touches_bin(sim.plant_context):
            status = PushStatus.TOUCHED_BIN
            reason = f"the hand touched a bin during {sim.motion.phase_at(t - 1e-9)}"
            break
    if meshcat is not None and record:
        save_recording(sim.diagram, meshcat, record)
    X_WO = sim.judge.object_poses(sim.plant_context)
    if status is PushStatus.BLEW_UP:
        outside, speed = tuple(range(len(X_WO))), math.inf
    else:
        outside, speed = sim.judge.outside(X_WO), sim.judge.max_speed(sim.plant_context)
    timings = TrialTimings(build_wall, time.perf_counter() - t_sim, float(t))
    log.info("push: %s %s in %.2f s wall (%.2f s simulated)", status.value, reason,
             timings.total_wall, t)
    return PushOutcome(status, reason, X_WO, outside, speed, timings)
