"""The behaviour-tree planner, driven by scripted grasps and a scripted arm (no physics):
the same cases as the state machine's, and reactivity to a drop in transport."""

import dataclasses
import functools

import numpy as np
from pydrake.systems.analysis import InitializeParams, Simulator

from _station_fakes import FakeArm, make_planner
from _station_fakes import grasps as _grasps
from binpick.loader import load_scenario, replace_path
from binpick.planning.clearing_tree import TreePlanner
from binpick.planning.task_state import Done, Mode, RobotView

_planner = functools.partial(make_planner, TreePlanner)


def _timeless(task):
    """The task state without the wall times (which differ between any two runs)."""
    wall = {"plan_wall_s": 0.0}
    return dataclasses.replace(
        task, last=task.last and dataclasses.replace(task.last, **wall),
        pending=task.pending and dataclasses.replace(task.pending, **wall))


def _closed(planner, context):
    planner.GetInputPort("wsg_state").FixValue(context, [0.0, 0.0, 0.0, 0.0])


def test_points_but_no_grasp_pushes():
    arm = FakeArm()
    planner, sim, context = _planner(arm, selections=(_grasps(0, 5000, 0), _grasps(1, 0, 0)))
    sim.AdvanceTo(0.15)
    task = planner.task_state(context)
    assert task.mode is Mode.PUSH and task.pending.kind == "push" and task.pushes == 1
    assert arm.calls == ["push"]
    sim.AdvanceTo(0.8)  # the push ends and is recorded
    assert planner.task_state(context).last.view is RobotView.PUSHED


def test_empty_source_switches_bin_and_both_empty_stops_empty():
    planner, sim, context = _planner(FakeArm(), selections=(_grasps(0, 10, 0),
                                                            _grasps(1, 5000)))
    sim.AdvanceTo(0.15)
    task = planner.task_state(context)
    assert task.source == 1 and task.pending is not None and task.pending.source == 1
    planner, sim, context = _planner(FakeArm(), selections=(_grasps(0, 10, 0),
                                                            _grasps(1, 20, 0)))
    sim.AdvanceTo(0.5)
    task = planner.task_state(context)
    assert task.mode is Mode.DONE and task.done == Done.EMPTY


def test_no_grasp_after_the_pushes_in_both_bins_asks_for_help_without_raising():
    arm = FakeArm(pushable=False)
    planner, sim, context = _planner(arm, selections=(_grasps(0, 5000, 0),
                                                      _grasps(1, 5000, 0)))
    sim.AdvanceTo(1.0)
    task = planner.task_state(context)
    assert task.mode is Mode.DONE and task.done == Done.NEEDS_HELP and task.stuck == (0,)
    assert "bin 1 still holds 5000 points" in task.note and "bin 0 had no grasp" in task.note
    assert "+ ask for help" in planner.render(context)


def test_a_miss_records_the_width_then_the_tree_replans_another_grasp():
    arm = FakeArm()
    planner, sim, context = _planner(arm, selections=(_grasps(0, 5000), _grasps(1, 0, 0)),
                                     width_open=False)
    sim.AdvanceTo(0.05)
    first = planner.task_state(context).pending
    assert first is not None and first.kind == "pick"
    sim.AdvanceTo(planner.motion(context).end_of("close") + 0.15)
    task = planner.task_state(context)
    assert task.last.view is RobotView.MISS and task.last.phase == "close"
    assert task.failures == 1 and task.mode is Mode.HOME and arm.calls[-1] == "home"
    sim.AdvanceTo(sim.get_context().get_time() + 0.7)  # home (0.5 s), then a new plan
    second = planner.task_state(context).pending
    assert second is not None and second.X_WG != first.X_WG


def test_a_drop_in_transport_is_noticed_at_the_next_tick_and_the_tree_replans():
    arm = FakeArm()
    planner, sim, context = _planner(arm, selections=(_grasps(0, 5000), _grasps(1, 0, 0)))
    sim.AdvanceTo(0.05)
    motion = planner.motion(context)
    t_carry = 0.5 * (motion.end_of("lift") + motion.end_of("carry"))
    sim.AdvanceTo(t_carry)
    assert planner.task_state(context).pending is not None
    assert "> carry to the other bin" in planner.render(context)
    _closed(planner, context)  # the object slips out of the hand
    sim.AdvanceTo(t_carry + planner.spec.period + 1e-6)
    task = planner.task_state(context)
    assert task.last.view is RobotView.DROP and task.last.phase == "carry"
    assert task.mode is Mode.HOME and task.failures == 1
    assert "- carry to the other bin" in planner.render(context)  # halted
    planner.GetInputPort("wsg_state").FixValue(context, [-0.03, 0.03, 0.0, 0.0])
    sim.AdvanceTo(t_carry + 1.0)
    assert planner.task_state(context).pending is not None  # a new pick


def test_tracking_error_sends_the_arm_home():
    from _station_fakes import HOME
    planner, sim, context = _planner(FakeArm(), selections=(_grasps(0, 5000), _grasps(1, 0, 0)),
                                     q=HOME + 0.2)
    sim.AdvanceTo(0.35)
    task = planner.task_state(context)
    assert task.last.view is RobotView.TRACKING and task.mode is Mode.HOME


def test_a_placed_pick_resets_the_failures_and_the_tree_starts_again():
    planner, sim, context = _planner(FakeArm(), selections=(_grasps(0, 5000), _grasps(1, 0, 0)))
    sim.AdvanceTo(2.0)
    task = planner.task_state(context)
    assert task.last.view is RobotView.PLACED and task.failures == 0
    assert sum(task.drops[1]) >= 1


def test_with_no_push_left_the_demoted_tiers_follow_the_fallback_order():
    scenario = replace_path(load_scenario("station"), "station.planner.max_pushes", 0)
    grasps = _grasps(0, 5000, 3, tier=[2, 2, 1])
    planner, sim, context = _planner(FakeArm(), scenario,
                                     selections=(grasps, _grasps(1, 0, 0)))
    sim.AdvanceTo(0.05)
    task = planner.task_state(context)
    assert dict(task.pending.terms)["demoted"] == 1.0


def test_a_clone_of_the_context_goes_on_exactly_like_the_original():
    arm = FakeArm()
    planner, sim, context = _planner(arm, selections=(_grasps(0, 5000), _grasps(1, 0, 0)),
                                     width_open=False)
    sim.AdvanceTo(0.3)
    clone = Simulator(planner, context.Clone())
    clone.Initialize(InitializeParams(suppress_initialization_events=True))
    sim.AdvanceTo(2.5)
    clone.AdvanceTo(2.5)
    a, b = (_timeless(planner.task_state(c)) for c in (context, clone.get_context()))
    assert repr(a) == repr(b) and a.tree == b.tree and a.last is not None
    assert np.allclose(planner.motion(context).q_at(2.5),
                       planner.motion(clone.get_context()).q_at(2.5))
