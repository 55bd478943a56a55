"""The task planner's state machine, driven by scripted grasps and a scripted arm.

No physics: the planner runs alone in a Simulator with its inputs fixed, and a
fake ArmPlanner returns short motions, so each transition can be checked.
"""

import dataclasses
import functools

import numpy as np
import pytest

from _station_fakes import HOME, Q_OPEN, FakeArm, make_planner
from _station_fakes import grasps as _grasps
from binpick.loader import load_scenario, replace_path
from binpick.models.gripper import WSG_50
from binpick.planning.clearing_tree import TreePlanner
from binpick.planning.state_machine import TaskPlanner
from binpick.planning.task_state import Done, Mode, RobotView

_planner = functools.partial(make_planner, TaskPlanner)


def _state(planner, context):
    return planner.task_state(context)



@pytest.mark.parametrize("n_points", [5000, 100])  # a pile, a lone 3 cm sphere
def test_points_but_no_grasp_pushes(n_points):
    arm = FakeArm()
    planner, sim, context = _planner(arm, selections=(_grasps(0, n_points, 0),
                                                      _grasps(1, 0, 0)))
    sim.AdvanceTo(0.25)
    task = _state(planner, context)
    assert task.mode is Mode.PUSH and task.pending.kind == "push" and task.pushes == 1
    assert arm.calls == ["push"]


def test_only_demoted_grasps_push_first():
    arm = FakeArm()
    grasps = _grasps(0, 5000, 3, tier=[2, 1, 2])
    planner, sim, context = _planner(arm, selections=(grasps, _grasps(1, 0, 0)))
    sim.AdvanceTo(0.25)
    task = _state(planner, context)
    assert task.mode is Mode.PUSH and arm.calls == ["push"]


def test_with_no_push_left_a_pose_demoted_grasp_goes_before_a_cloud_demoted_one():
    arm = FakeArm()
    scenario = replace_path(load_scenario("station"), "station.planner.max_pushes", 0)
    grasps = _grasps(0, 5000, 3, tier=[2, 2, 1])
    planner, sim, context = _planner(arm, scenario, selections=(grasps, _grasps(1, 0, 0)))
    sim.AdvanceTo(0.15)
    task = _state(planner, context)
    assert task.mode is Mode.PICK and dict(task.pending.terms)["demoted"] == 1.0
    assert np.allclose(np.reshape(task.pending.X_WG, (4, 4)), grasps.X_WG[2])


def test_a_failed_cloud_demoted_grasp_is_not_retried_and_a_stuck_bin_beside_an_empty_one_is_done():
    arm = FakeArm()
    scenario = replace_path(replace_path(load_scenario("station"), "station.planner.max_pushes",
                                         0), "station.planner.stuck_pushes", 0)
    grasps = _grasps(0, 5000, 3, tier=[2, 2, 2])
    planner, sim, context = _planner(arm, scenario, selections=(grasps, _grasps(1, 0, 0)),
                                     width_open=False)
    sim.AdvanceTo(0.15)
    assert dict(_state(planner, context).pending.terms)["demoted"] == 2.0
    sim.AdvanceTo(3.0)  # a miss, the way home, a new perception: nothing left worth a try
    task = _state(planner, context)
    assert task.last.view is RobotView.MISS and arm.calls.count("pick") == 1
    assert task.mode is Mode.DONE and task.done == Done.STUCK and task.stuck == (0,)


def test_empty_source_switches_bin_and_both_empty_is_done():
    arm = FakeArm()
    planner, sim, context = _planner(arm, selections=(_grasps(0, 10, 0), _grasps(1, 5000)))
    sim.AdvanceTo(0.15)
    task = _state(planner, context)
    assert task.source == 1 and task.mode in (Mode.PERCEIVE, Mode.PICK)
    planner, sim, context = _planner(FakeArm(), selections=(_grasps(0, 10, 0), _grasps(1, 20, 0)))
    sim.AdvanceTo(0.5)
    task = _state(planner, context)
    assert task.mode is Mode.DONE and task.done == Done.EMPTY


@pytest.mark.parametrize("kind", [TaskPlanner, TreePlanner])
def test_a_small_object_is_not_an_empty_bin_and_too_few_points_do_not_push(kind):
    # A 3 cm sphere alone shows about 100 points, a sliver of one 40: more than an empty
    # bin (30), and fewer than a push needs (50).
    arm = FakeArm()
    planner, sim, context = make_planner(kind, arm, selections=(_grasps(0, 40),
                                                                _grasps(1, 5000)))
    sim.AdvanceTo(0.15)
    task = _state(planner, context)
    assert task.source == 0 and task.mode is Mode.PICK and arm.calls == ["pick"]
    arm = FakeArm()
    planner, sim, context = make_planner(kind, arm, selections=(_grasps(0, 40, 0),
                                                                _grasps(1, 5000)))
    sim.AdvanceTo(0.15)
    task = _state(planner, context)
    assert "push" not in arm.calls and task.source == 1 and task.stuck == (0,)


def test_no_grasp_after_the_pushes_in_both_bins_is_stuck_without_raising():
    arm = FakeArm(pushable=False)
    planner, sim, context = _planner(arm, selections=(_grasps(0, 5000, 0), _grasps(1, 5000, 0)))
    sim.AdvanceTo(1.0)
    task = _state(planner, context)
    assert task.mode is Mode.DONE and task.done == Done.STUCK and set(task.stuck) == {0, 1}


def test_unreachable_grasps_are_a_no_path_attempt_then_a_push():
    arm = FakeArm(reachable=False)
    planner, sim, context = _planner(arm, selections=(_grasps(0, 5000), _grasps(1, 0, 0)))
    sim.AdvanceTo(0.15)
    task = _state(planner, context)
    assert task.last.view is RobotView.NO_PATH and task.last.candidates_tried == 3
    assert task.last.plan_failures == "scripted 3"  # why each candidate failed, tallied
    assert task.mode is Mode.PUSH and task.failures == 0


@pytest.mark.parametrize("kind", [TaskPlanner, TreePlanner])
def test_passing_grasps_out_of_reach_give_way_to_a_reachable_demoted_one(kind):
    # The two grasps that pass every check lie out of the arm's reach, a tier-1 grasp
    # does not: the planner picks it in the same decision, with no no_path attempt.
    class ReachesTheDemoted(FakeArm):
        def pick(self, t, q, X_WG, *args, **kwargs):
            self.reachable = X_WG.translation()[0] > 0.15
            return super().pick(t, q, X_WG, *args, **kwargs)

    arm = ReachesTheDemoted()
    grasps = _grasps(0, 5000, 3, tier=[0, 0, 1])
    planner, sim, context = make_planner(kind, arm, selections=(grasps, _grasps(1, 0, 0)))
    sim.AdvanceTo(0.15)
    task = _state(planner, context)
    assert task.mode is Mode.PICK and dict(task.pending.terms)["demoted"] == 1.0
    assert task.pending.candidates_tried == 3 and task.failures == 0 and task.last is None
    assert arm.calls == ["pick"] * 3


@pytest.mark.parametrize("kind", [TaskPlanner, TreePlanner])
def test_a_push_the_arm_cannot_reach_gives_way_to_the_next_best(kind):
    # The arm cannot plan the two best strokes (a rolled hand may be out of the wrist's
    # reach): the planner pushes along the third rather than give the bin up.
    from binpick.planning.arm_planner import PlanFailure, PlannedMotion

    class ReachesTheThird(FakeArm):
        def __init__(self):
            super().__init__()
            self.strokes = []

        def push(self, t, q, stroke, rng, opening=None):
            self.strokes.append(stroke)
            if len(self.strokes) < 3:
                self.calls.append("push")
                return PlannedMotion(None, PlanFailure.IK, "scripted")
            return super().push(t, q, stroke, rng, opening)

    arm = ReachesTheThird()
    planner, sim, context = make_planner(kind, arm, selections=(_grasps(0, 5000, 0),
                                                                _grasps(1, 0, 0)))
    sim.AdvanceTo(0.15)
    task = _state(planner, context)
    assert task.mode is Mode.PUSH and task.pushes == 1 and len(arm.strokes) == 3
    keys = {(s.kind, s.roll, *np.round(s.direction_W, 3)) for s in arm.strokes}
    assert len(keys) == 3  # three different strokes, not the same one thrice


@pytest.mark.parametrize("kind", [TaskPlanner, TreePlanner])
@pytest.mark.parametrize("n_grasps", [10, 20])  # the default top-K, and a longer selection
def test_every_ranked_grasp_is_planned_before_the_bin_has_no_reachable_one(kind, n_grasps):
    # Only the last of the ranked grasps can be reached: the planner picks it.
    x_last = 0.1 * (n_grasps - 1)

    class OnlyTheLast(FakeArm):
        def pick(self, t, q, X_WG, *args, **kwargs):
            self.reachable = X_WG.translation()[0] > x_last - 0.05
            return super().pick(t, q, X_WG, *args, **kwargs)

    arm = OnlyTheLast()
    planner, sim, context = make_planner(kind, arm, selections=(_grasps(0, 5000, n_grasps),
                                                                _grasps(1, 0, 0)))
    sim.AdvanceTo(0.15)
    task = _state(planner, context)
    assert task.mode is Mode.PICK and arm.calls.count("pick") == n_grasps
    assert task.pending.candidates_tried == n_grasps
    assert task.pending.X_WG[3] == pytest.approx(x_last)


def test_closed_width_after_the_close_is_a_miss_then_a_new_plan_skips_that_grasp():
    arm = FakeArm()
    planner, sim, context = _planner(arm, selections=(_grasps(0, 5000), _grasps(1, 0, 0)),
                                     width_open=False)
    sim.AdvanceTo(0.15)
    first = _state(planner, context).pending
    assert first is not None and first.kind == "pick"
    sim.AdvanceTo(0.9)  # the close ends at 0.1 + 0.05 + 0.2 + 0.22 + 0.2 s
    task = _state(planner, context)
    assert task.last.view is RobotView.MISS and task.last.phase == "close"
    assert task.failures == 1 and len(task.failed) == 1 and "home" in arm.calls
    assert task.last.width_at_close == pytest.approx(WSG_50.min_pad_width, abs=1e-6)
    # Re-planned after the way home (0.5 s): the next pick is another grasp.
    sim.AdvanceTo(1.6)
    second = _state(planner, context).pending
    assert second is not None and second.X_WG != first.X_WG


def test_tracking_error_sends_the_arm_home():
    arm = FakeArm()
    far = HOME + 0.2  # the arm is 0.2 rad from every command
    planner, sim, context = _planner(arm, selections=(_grasps(0, 5000), _grasps(1, 0, 0)), q=far)
    sim.AdvanceTo(0.35)
    task = _state(planner, context)
    assert task.last.view is RobotView.TRACKING and task.mode is Mode.HOME


@pytest.mark.parametrize("kind", [TaskPlanner, TreePlanner])
def test_a_place_that_meets_the_pile_releases_there_and_counts_as_placed(kind):
    # The arm stays at HOME: on the way down to its place pose it falls behind, as when
    # the held object lands on the target pile early (a guarded move's contact).
    arm = FakeArm(place=True)
    planner, sim, context = make_planner(kind, arm, selections=(_grasps(0, 5000),
                                                                _grasps(1, 0, 0)))
    sim.AdvanceTo(3.0)
    task = _state(planner, context)
    assert "release_on_contact" in arm.calls and "home" not in arm.calls
    assert task.last.view is RobotView.PLACED and task.failures == 0


@pytest.mark.parametrize("kind", [TaskPlanner, TreePlanner])
def test_after_a_place_the_settle_time_counts_from_the_release(kind):
    # The scripted way home after the release takes 0.2 s of a 0.25 s settle time, so the
    # next pick comes one period after the place's end (the rest of the settle time; the
    # perception and the plan follow in the same tick); after a miss the whole settle
    # time is waited from the arm's stop at home.
    gaps = []
    for width_open in (True, False):
        arm = FakeArm()
        planner, sim, context = make_planner(kind, arm, selections=(_grasps(0, 5000),
                                                                    _grasps(1, 0, 0)),
                                             width_open=width_open, settle_time=0.25)
        t = 0.0
        while (task := _state(planner, context)).pending is None:
            t += 0.1
            sim.AdvanceTo(t)
        first = task.pending.index
        while (task := _state(planner, context)).pending is None or \
                task.pending.index == first:
            t += 0.1
            sim.AdvanceTo(t)
        gaps.append((task.last.view, task.pending.t_start - task.last.t_end))
    (placed, after_place), (missed, after_miss) = gaps
    assert placed is RobotView.PLACED and missed is RobotView.MISS
    assert after_place <= 0.1 + 1e-6
    assert after_miss >= 0.5 + 0.25 - 1e-6  # the way home, then the settle time


def test_a_placed_pick_resets_the_failure_count():
    arm = FakeArm()
    planner, sim, context = _planner(arm, selections=(_grasps(0, 5000), _grasps(1, 0, 0)))
    sim.AdvanceTo(2.0)
    task = _state(planner, context)
    assert task.last.view is RobotView.PLACED and task.failures == 0
    assert sum(task.drops[1]) >= 1  # a drop cell of the target bin was used


def test_bad_planner_fields_name_the_field():
    from binpick.errors import ScenarioError

    base = load_scenario("station")
    for path, value in [("station.planner.period", 0.0), ("station.planner.max_failures", 0),
                        ("station.arm.speed_fraction", 1.5),
                        ("station.arm.tracking_tolerance", -1.0),
                        ("station.sim_time", float("nan"))]:
        with pytest.raises(ScenarioError, match=path.replace(".", r"\.")):
            replace_path(base, path, value).validate()
    with pytest.raises(ScenarioError, match="station.planner.kind"):
        load_scenario({"station": {"planner": {"kind": "behaviour_tree_v0"}}})


def test_task_state_is_a_small_frozen_value():
    arm = FakeArm()
    planner, sim, context = _planner(arm, selections=(_grasps(0, 5000), _grasps(1, 0, 0)))
    sim.AdvanceTo(0.15)
    task = _state(planner, context)
    with pytest.raises(dataclasses.FrozenInstanceError):
        task.mode = Mode.DONE
    # The context can be cloned and the clone goes on alone.
    clone = context.Clone()
    assert planner.task_state(clone) == task


def test_after_a_failure_the_same_spot_waits_and_another_object_is_tried():
    arm = FakeArm()
    grasps = _grasps(0, 5000, 3)
    X = grasps.X_WG.copy()
    X[1] = X[0] @ np.diag([-1.0, 1.0, -1.0, 1.0])  # the same spot, the hand turned
    X[1, 0, 3] = X[0, 0, 3] + 0.02
    X[2, 0, 3] = X[0, 0, 3] + 0.3  # another object
    grasps = dataclasses.replace(grasps, X_WG=X)
    planner, sim, context = _planner(arm, selections=(grasps, _grasps(1, 0, 0)), width_open=False)
    sim.AdvanceTo(1.6)  # a miss on grasp 0, the way home, a new plan
    second = _state(planner, context).pending
    assert second is not None and np.allclose(np.reshape(second.X_WG, (4, 4)), X[2])


def test_a_cartesian_line_slows_down_to_keep_the_joints_within_their_limit():
    from binpick.planning.motion import MotionBuilder

    q0 = np.zeros(7)
    tau = np.linspace(0.0, 1.0, 9)  # IK points spaced by the time law, as solve_line does
    qs = [q0 + np.r_[0.5 * s, np.zeros(6)] for s in 3 * tau**2 - 2 * tau**3]  # 0.5 rad
    fast = MotionBuilder(0.0, q0, 0.0, v_limit=np.full(7, 10.0), cartesian_speed=0.25)
    slow = MotionBuilder(0.0, q0, 0.0, v_limit=np.full(7, 0.2), cartesian_speed=0.25)
    for b in (fast, slow):
        b.line("lift", qs, 0.1)
    fast, slow = fast.build(), slow.build()
    assert fast.end_time == pytest.approx(1.5 * 0.1 / 0.25)  # the Cartesian time law
    t = np.linspace(0.0, slow.end_time, 400)
    speed = np.array([np.abs(slow.v_at(ti)).max() for ti in t])
    assert slow.end_time > fast.end_time and speed.max() <= 0.2 * 1.05


def test_a_short_joint_move_keeps_within_the_acceleration_limit():
    # Timed by speed alone, a 0.2 rad move of a 2.5 rad/s joint takes 0.12 s and peaks
    # at 6 dq / T^2 = 83 rad/s^2: the wrist's PD lagged past the tracking tolerance.
    from binpick.planning.motion import MotionBuilder

    q0 = np.zeros(7)
    q1 = np.r_[np.zeros(5), 0.2, 0.0]
    for a_limit in (np.inf, 12.0):
        b = MotionBuilder(0.0, q0, 0.0, v_limit=np.full(7, 2.5), a_limit=a_limit)
        b.joint_move("transit", [q1])
        motion = b.build()
        t = np.linspace(motion.start_time, motion.end_time, 2001)
        v = np.array([motion.v_at(x) for x in t])
        a = np.abs(np.gradient(v, t, axis=0)).max()
        assert (a > 50.0) if a_limit == np.inf else (a <= 1.02 * a_limit)



@pytest.mark.parametrize("q1", [np.r_[1.0, -0.5, 0.3, 0.0, 0.0, 0.2, 0.0],  # cruises
                                np.r_[np.zeros(5), 0.2, 0.0]])  # a triangle: no cruise
def test_a_cruising_joint_move_stays_on_its_edge_within_the_limits_and_is_shorter(q1):
    # The moves away from the piles cruise: the path must stay the straight joint-space
    # edge the collision checker passed, within the same speed and acceleration limits.
    from binpick.planning.motion import MotionBuilder

    q0 = np.zeros(7)
    v_limit, a_limit = np.r_[1.0, 1.0, 1.2, 1.2, 1.5, 2.0, 2.0], 12.0
    moves = {}
    for cruise in (False, True):
        b = MotionBuilder(0.0, q0, 0.0, v_limit=v_limit, a_limit=a_limit)
        b.joint_move("home", [q1], cruise=cruise)
        moves[cruise] = b.build()
    motion = moves[True]
    t = np.linspace(motion.start_time, motion.end_time, 4001)
    q = np.array([motion.q_at(x) for x in t])
    v = np.array([motion.v_at(x) for x in t])
    s = (q - q0) @ q1 / (q1 @ q1)  # how far along the edge
    np.testing.assert_allclose(q, q0 + s[:, None] * q1, atol=1e-9)  # on the edge
    assert np.all(np.diff(s) >= -1e-12) and s[-1] == pytest.approx(1.0)
    assert np.all(np.abs(v) <= v_limit * (1 + 1e-6))
    assert np.abs(np.gradient(v, t, axis=0)).max() <= 1.02 * a_limit
    np.testing.assert_allclose(motion.v_at(motion.end_time - 1e-9), 0.0, atol=1e-6)
    assert motion.end_time < 0.9 * moves[False].end_time
def test_the_summary_names_what_was_left_when_a_direction_was_given_up():
    from binpick.experiments.clearing import summarize_clearing

    def d(emptied, left=(), by_clock=False):
        return {"source": 0, "t_start": 0.0, "t_end": 1.0, "attempts": 3,
                "emptied": emptied, "left": list(left), "by_clock": by_clock}

    rounds = [{"directions": [d(True), d(False, ["003_cracker_box", "sphere"]),
                              d(False, ["003_cracker_box"]), d(False, ["box"], by_clock=True)]},
              {"directions": [{"source": 1, "t_start": 0.0, "t_end": 1.0, "attempts": 2,
                               "emptied": False}]}]  # a round written before the fields
    s = summarize_clearing(rounds)
    assert s["directions"] == 5 and s["directions_emptied"] == 1
    assert s["directions_given_up"] == 2
    assert s["left_when_given_up"] == {"003_cracker_box": 2, "sphere": 1}
    # Whole piles: the first direction of each round and the one after an emptied bin.
    assert (s["piles"], s["piles_emptied"], s["piles_cut_by_clock"]) == (2, 1, 1)
    assert s["attempts_to_empty_pile"] == [3]


def test_carrying_back_what_was_just_moved_is_not_a_pile_emptied():
    # Bin 0 is given up; the planner empties bin 1 (the two objects it just moved) back
    # into it, gives up again, and so on: two directions emptied, no whole pile (each
    # return brings the whole pile back into bin 0, so bin 0 starts two piles).
    from binpick.experiments.clearing import summarize_clearing

    def d(emptied, attempts, left=()):
        return {"source": 0, "t_start": 0.0, "t_end": 1.0, "attempts": attempts,
                "emptied": emptied, "left": list(left), "by_clock": False,
                "too_wide": list(left[:1])}  # one of them lies flat, too wide to grasp

    pingpong = [d(False, 5, ["003_cracker_box"] * 8), d(True, 2),
                d(False, 2, ["003_cracker_box"] * 8), d(True, 2)]
    s = summarize_clearing([{"directions": pingpong}])
    assert s["directions_emptied"] == 2 and s["attempts_to_empty"] == [2, 2]
    assert (s["piles"], s["piles_emptied"], s["attempts_to_empty_pile"]) == (2, 0, [])
    assert s["piles_given_up_too_wide"] == 2
    assert s["too_wide_when_given_up"] == {"003_cracker_box": 2}


@pytest.mark.parametrize("kind", [TaskPlanner, TreePlanner])
def test_with_nowhere_else_to_go_the_planner_pushes_up_to_stuck_pushes_before_stopping(kind):
    # Bin 1 is empty and bin 0 has points but never a grasp: a switch would only come
    # back, so the planner pushes stuck_pushes times in a row, then stops.
    arm = FakeArm()
    scenario = replace_path(load_scenario("station"), "station.planner.stuck_pushes", 4)
    planner, sim, context = make_planner(kind, arm, scenario,
                                         selections=(_grasps(0, 5000, 0), _grasps(1, 0, 0)))
    sim.AdvanceTo(6.0)
    task = _state(planner, context)
    assert arm.calls == ["push"] * 4
    assert task.mode is Mode.DONE and task.done in (Done.STUCK, Done.NEEDS_HELP)


def test_the_piles_rest_from_a_release_or_a_push_raise_and_otherwise_from_the_end():
    # The settle before the next perception counts from the last touch of a pile: the
    # release of a placed pick, the rise of a push out of the pile; after a miss, a drop
    # or a tracking error the whole settle time is waited from the arm's stop.
    from binpick.planning.motion import MotionBuilder
    from binpick.planning.task_skills import TaskSkills

    b = MotionBuilder(0.0, HOME, Q_OPEN, v_limit=np.ones(7))
    for name in ("lower", "sweep", "raise", "home"):
        b.hold(name, 0.5)
    push = b.build()
    rest = TaskSkills.resting_since
    assert rest(RobotView.PUSHED, push, push.end_time) == pytest.approx(push.end_of("raise"))
    assert push.end_of("raise") < push.end_time - 0.4
    for view in (RobotView.MISS, RobotView.DROP, RobotView.TRACKING, RobotView.PLACED):
        assert rest(view, push, push.end_time) == push.end_time  # no release in a push


def test_a_finger_ramp_along_a_move_runs_with_it_and_the_next_line_waits_for_it():
    # A push closes the hand on its way out: the ramp runs with the transit, and the
    # lowering line does not start until the fingers are closed.
    from binpick.planning.motion import MotionBuilder

    q0, q1 = np.zeros(7), np.r_[0.02, np.zeros(6)]  # a transit shorter than the ramp
    b = MotionBuilder(0.0, q0, 0.05, v_limit=np.ones(7), a_limit=12.0)
    b.fingers("close", -0.02, speed=0.1, along=True)  # 0.7 s
    b.joint_move("transit", [q1])
    t_transit = b.t
    b.line("lower", [q1, q1 + np.r_[0.0, 0.01, np.zeros(5)]], 0.01)
    motion = b.build()
    assert t_transit < 0.7 and motion.opening_at(t_transit) > 0.0  # still closing
    t_lower = next(t0 for name, t0, _ in motion.phases if name == "lower")
    assert t_lower == pytest.approx(0.7) and motion.opening_at(t_lower) == pytest.approx(-0.02)
    assert [name for name, _, _ in motion.phases] == ["transit", "lower"]


def test_a_drop_point_keeps_the_whole_held_object_inside_the_target_bin():
    # A box held 2 cm from one end reaches 17 cm past the hand along z_G: over a cell by
    # the wall it would rest across the rim, so the drop point moves in until the box's
    # far end is PLACE_WALL_MARGIN inside; a small object held in its middle stays put.
    from binpick.models.bins import station_bins
    from binpick.planning.task_skills import PLACE_WALL_MARGIN, held_inside

    scenario = load_scenario("station").validate()
    bin_ = station_bins(scenario.scene.bin)[1]
    X_WG = np.eye(4)
    X_WG[:3, :3] = np.column_stack([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])  # z_G = +y_W
    wall_y = bin_.p_WB[1] + bin_.inner_half[1]
    p_drop = np.r_[bin_.p_WB[0], wall_y - 0.05, 0.4]
    p = held_inside(p_drop, X_WG, np.array([-0.02, 0.17]), 0.06, bin_)
    assert p[1] + 0.17 == pytest.approx(wall_y - PLACE_WALL_MARGIN)
    assert p[0] == pytest.approx(p_drop[0]) and p[2] == pytest.approx(p_drop[2])
    small = held_inside(p_drop, X_WG, np.array([-0.02, 0.02]), 0.04, bin_)
    np.testing.assert_allclose(small, p_drop)
