"""The iiwa station in physics: IK over the bins, checked transits, a real pick and place,
determinism, and a planner that never raises."""

import math

import numpy as np
import pytest
from pydrake.math import RigidTransform

from binpick.experiments.clearing import (
    ClearOutcome,
    build_clearing_station,
    planning_station,
    run_clearing,
)
from binpick.grasping.boxes import BoxSet, bin_boxes, rigid_set_overlap
from binpick.loader import load_scenario, replace_path
from binpick.models.gripper import WSG_50
from binpick.models.objects import make_object
from binpick.planning.arm_planner import ArmPlanner
from binpick.planning.ik import ArmIk
from binpick.planning.push import top_down
from binpick.planning.transit import TransitChecker
from binpick.scene.drop import generate
from binpick.scene.state import QualityReport, SceneState

HAND_MARGIN = 0.005  # m, a hand-feasible pose keeps its boxes this far from the bin


@pytest.fixture(scope="module")
def scenario():
    return load_scenario("station")


@pytest.fixture(scope="module")
def ik(scenario):
    return ArmIk(planning_station(scenario), scenario.station.arm.ik_min_distance)


@pytest.fixture(scope="module")
def transit(scenario):
    return TransitChecker(planning_station(scenario), scenario.station.arm.edge_step)


def _hand_feasible(X_WG: np.ndarray, bins) -> np.ndarray:
    """(M,) the open hand's boxes clear every bin box by HAND_MARGIN."""
    centres_G, half = WSG_50.boxes_G(WSG_50.max_separation, HAND_MARGIN)
    c = np.einsum("mij,bj->mbi", X_WG[:, :3, :3], centres_G) + X_WG[:, None, :3, 3]
    hit = rigid_set_overlap(c, X_WG[:, :3, :3], half, BoxSet.of(bin_boxes(bins)))
    return ~hit.any(axis=1)


def _grid(bin_, heights=(0.03, 0.1)):
    poses = []
    for x in np.linspace(-0.15, 0.15, 4):
        for y in np.linspace(-0.22, 0.22, 4):
            for yaw in (0.0, math.pi / 4, math.pi / 2, 3 * math.pi / 4):
                for h in heights:
                    p_W = bin_.X_WB.multiply(np.array([x, y, h + WSG_50.pad_center_y]))
                    poses.append(top_down(p_W, bin_.yaw_WB + yaw).GetAsMatrix4())
    return np.array(poses)


def test_every_hand_feasible_top_down_pose_solves_and_transits_are_checked(
        scenario, ik, transit):
    bins = ik.station.bins
    planner = ArmPlanner(scenario, ik, transit, bins)
    home = np.array(scenario.station.arm.home)
    rng = np.random.default_rng(0)
    for bin_ in bins:
        X = _grid(bin_)
        feasible = X[_hand_feasible(X, bins)]
        assert len(feasible) >= 40  # the grid is not trivially culled
        solved = [ik.solve(RigidTransform(Xk), [home], 0.05, rng) for Xk in feasible]
        failed = [k for k, r in enumerate(solved) if not r.ok]
        assert not failed, f"{bin_.name}: {len(failed)} of {len(feasible)} poses unsolved"
        pregrasp = scenario.grasp.pregrasp_distance
        no_path = []
        for Xk, r in zip(feasible, solved):
            assert ik.clearance_ok(r.q, 0.05)
            # The pick's transit goes to the pre-grasp pose, backed off along -y_G.
            X_pre = Xk.copy()
            X_pre[:3, 3] -= pregrasp * Xk[:3, 1]
            pre = ik.solve(RigidTransform(X_pre), [r.q], 0.05, flips=False)
            if not pre.ok or planner.transit_to(home, pre.q, RigidTransform(X_pre),
                                                0.05) is None:
                no_path.append(Xk[:3, 3].round(3))
        assert not no_path, f"{bin_.name}: no checked transit to {len(no_path)} pre-grasps"
        # Straight between the bins is not always free, but via home always is.
        q_other = solved[0].q
        for r in solved[:8]:
            assert transit.path(r.q, q_other, home, 0.05) is not None


def test_a_pick_enters_its_bin_down_the_approach_axis(scenario, ik, transit):
    # The joint-space transit ends above the rim; a straight line takes the hand down
    # to the pre-grasp, so the transit cannot sweep it through the pile.
    from binpick.planning.arm_planner import ENTRY_CLEARANCE

    bins = ik.station.bins
    planner = ArmPlanner(scenario, ik, transit, bins)
    home = np.array(scenario.station.arm.home)
    rng = np.random.default_rng(0)
    rim_z = bins[0].p_WB[2] + bins[0].rim_height
    X = _grid(bins[0], heights=(0.03,))
    X = X[_hand_feasible(X, bins)][::6]
    for Xk in X:
        planned = planner.pick(0.0, home, RigidTransform(Xk), bins[1], bins[1].p_WB, rng)
        assert planned.ok, planned.detail
        motion = planned.motion
        phases = {name: (t0, t1) for name, t0, t1 in motion.phases}
        assert list(phases)[:3] == ["transit", "enter", "approach"]
        t_enter, t_approach = phases["enter"][0], phases["approach"][0]
        tip_z = [ik.X_WG(motion.q_at(t)).multiply(np.array([0, WSG_50.fingertip_y, 0]))[2]
                 for t in (t_enter, t_approach)]
        assert tip_z[0] == pytest.approx(rim_z + ENTRY_CLEARANCE, abs=2e-3)
        assert tip_z[1] < rim_z  # the pre-grasp is in the bin
        p = [ik.X_WG(motion.q_at(t)).translation()
             for t in np.linspace(t_enter, t_approach, 9)]
        off_axis = np.cross(np.subtract(p, p[0]), Xk[:3, 1])  # the line follows y_G
        assert np.abs(off_axis).max() < 4e-3  # IK holds each pose within 1 mm per axis


def test_a_pile_standing_above_the_rim_raises_the_entry_over_it(scenario, ik, transit):
    # A box standing taller than the rim would meet fingers that enter just over the rim.
    from binpick.planning.arm_planner import ENTRY_CLEARANCE

    bins = ik.station.bins
    planner = ArmPlanner(scenario, ik, transit, bins)
    home = np.array(scenario.station.arm.home)
    rim_z = bins[0].p_WB[2] + bins[0].rim_height
    X = _grid(bins[0], heights=(0.03,))
    Xk = X[_hand_feasible(X, bins)][0]
    for pile_top_z, tip_expected in ((rim_z - 0.05, rim_z), (rim_z + 0.06, rim_z + 0.06)):
        planned = planner.pick(0.0, home, RigidTransform(Xk), bins[1], bins[1].p_WB,
                               np.random.default_rng(0), pile_top_z=pile_top_z)
        assert planned.ok, planned.detail
        t_enter = {name: t0 for name, t0, _ in planned.motion.phases}["enter"]
        tip = ik.X_WG(planned.motion.q_at(t_enter)).multiply(
            np.array([0, WSG_50.fingertip_y, 0]))
        assert tip[2] == pytest.approx(tip_expected + ENTRY_CLEARANCE, abs=2e-3)


def test_a_pick_places_its_object_just_above_the_target_pile(scenario, ik, transit):
    # The hand goes down until the object's lowest possible point (the source floor, as
    # seen from the grasp) is PLACE_CLEARANCE over the pile, opens there, and goes back up.
    from binpick.planning.arm_planner import MIN_PLACE_DROP, PLACE_CLEARANCE

    bins = ik.station.bins
    planner = ArmPlanner(scenario, ik, transit, bins)
    home = np.array(scenario.station.arm.home)
    X = _grid(bins[0], heights=(0.03,))
    X = X[_hand_feasible(X, bins)][::12]
    carry_z = scenario.station.planner.carry_height
    for Xk in X:
        floor_to_G = Xk[2, 3] - bins[0].p_WB[2]
        for surface_z in (bins[1].p_WB[2], bins[1].p_WB[2] + 0.08):
            planned = planner.pick(0.0, home, RigidTransform(Xk), bins[1], bins[1].p_WB,
                                   np.random.default_rng(0), surface_z)
            assert planned.ok, planned.detail
            phases = [name for name, _, _ in planned.motion.phases]
            assert phases[-5:] == ["carry", "place", "release", "retreat", "home"]
            t_release = planned.motion.end_of("place")
            z_release = ik.X_WG(planned.motion.q_at(t_release)).translation()[2]
            assert z_release == pytest.approx(surface_z + floor_to_G + PLACE_CLEARANCE,
                                              abs=2e-3)
            assert z_release < carry_z - MIN_PLACE_DROP
        # No view of the target, or a pile up to the carry: the fingers open at the carry.
        for surface_z in (None, carry_z):
            planned = planner.pick(0.0, home, RigidTransform(Xk), bins[1], bins[1].p_WB,
                                   np.random.default_rng(0), surface_z)
            phases = [name for name, _, _ in planned.motion.phases]
            assert phases[-3:] == ["carry", "release", "home"]


def _low_pick(scenario, ik, transit):
    """(planner, home q, X_WG): the station's arm planner and the first hand-feasible
    top-down grasp of the grid over bin 0, 3 cm above its floor."""
    bins = ik.station.bins
    X = _grid(bins[0], heights=(0.03,))
    return (ArmPlanner(scenario, ik, transit, bins), np.array(scenario.station.arm.home),
            RigidTransform(X[_hand_feasible(X, bins)][0]))


def test_a_place_stopped_short_releases_where_the_arm_is_then_retreats_and_goes_home(
        scenario, ik, transit):
    planner, home, X_WG = _low_pick(scenario, ik, transit)
    bins = ik.station.bins
    planned = planner.pick(0.0, home, X_WG, bins[1], bins[1].p_WB, np.random.default_rng(0),
                           bins[1].p_WB[2])
    motion = planned.motion
    t0, t1 = next((a, b) for name, a, b in motion.phases if name == "place")
    t = 0.5 * (t0 + t1)
    q_stop = motion.q_at(t)  # where the object met the pile, halfway down
    rest = planner.release_on_contact(motion, t, q_stop)
    assert [name for name, _, _ in rest.phases] == ["release", "retreat", "home"]
    assert np.allclose(rest.q_at(t), q_stop)
    assert rest.opening_at(rest.end_of("release")) == pytest.approx(planner.q_open)
    assert np.allclose(rest.q_at(rest.end_of("retreat")), motion.q_at(motion.end_of("carry")),
                       atol=1e-6)
    assert np.allclose(rest.q_at(rest.end_time), home, atol=1e-6)


def test_the_way_back_along_an_aborted_motion_ends_with_a_checked_edge_home(
        scenario, ik, transit):
    # The last resort of go_home: back the way the arm came, to a pose whose edge home
    # is free, then home.
    from binpick.planning.arm_planner import RETRACE_STEP

    planner, home, X_WG = _low_pick(scenario, ik, transit)
    bins = ik.station.bins
    motion = planner.pick(0.0, home, X_WG, bins[1], bins[1].p_WB, np.random.default_rng(0),
                          None).motion
    t = motion.end_of("approach")  # the hand at the grasp, low in the bin
    path = planner._retrace(motion, t, planner.q_open)
    assert path is not None and np.allclose(path[-1], home)
    assert np.allclose(path[0], motion.q_at(t - RETRACE_STEP))
    assert transit.edge_free(path[-2], home, planner.q_open)
    assert not any(transit.edge_free(q, home, planner.q_open) for q in path[:-2])
    assert len(path) - 1 <= (t - motion.start_time) / RETRACE_STEP + 1


def test_a_lift_out_of_reach_falls_back_to_a_lower_one(scenario, ik, transit, monkeypatch):
    import binpick.planning.arm_planner as arm_planner

    planner, home, X_WG = _low_pick(scenario, ik, transit)
    bins = ik.station.bins
    monkeypatch.setattr(arm_planner, "RIM_CLEARANCES", (5.0, 0.05))  # 5 m: no IK
    planned = planner.pick(0.0, home, X_WG, bins[1], bins[1].p_WB, np.random.default_rng(0))
    assert planned.ok, planned.detail
    z_lift = ik.X_WG(planned.motion.q_at(planned.motion.end_of("lift"))).translation()[2]
    expected = max(X_WG.translation()[2] + bins[0].rim_height + 0.05,
                   scenario.station.planner.carry_height)
    assert z_lift == pytest.approx(expected, abs=2e-3)
    monkeypatch.setattr(arm_planner, "RIM_CLEARANCES", (5.0,))
    failed = planner.pick(0.0, home, X_WG, bins[1], bins[1].p_WB, np.random.default_rng(0))
    assert not failed.ok and failed.detail == "lift line"


def test_the_bin_surface_is_the_highest_point_near_a_spot():
    from binpick.planning.grasp_selector import BinSurface

    xyz = np.array([[0.0, 0.0, 0.05], [0.05, 0.0, 0.12], [0.3, 0.0, 0.2]])
    surface = BinSurface(1, xyz, floor_z=0.01)
    assert surface.top_near([0.0, 0.0, 0.3], 0.1) == pytest.approx(0.12)
    assert surface.top_near([0.0, 0.0, 0.3], 0.02) == pytest.approx(0.05)
    assert surface.top_near([-0.5, 0.0, 0.0], 0.1) == pytest.approx(0.01)  # only floor
    assert BinSurface.empty(0, 0.02).top_near([0.0, 0.0, 0.0], 1.0) == pytest.approx(0.02)


def test_carries_between_the_bins_keep_their_clearance(scenario, ik, transit):
    from binpick.planning.arm_planner import CARRY_CLEARANCE

    home = np.array(scenario.station.arm.home)
    rng = np.random.default_rng(0)
    carry_z = scenario.station.planner.carry_height
    above = [[ik.solve(top_down(b.X_WB.multiply(np.array([x, y, 0.0])) + [0, 0, carry_z],
                                b.yaw_WB), [home], 0.0, rng) for x, y in ((-0.1, -0.15),
                                                                          (0.1, 0.15))]
             for b in ik.station.bins]
    for a in above[0]:
        for b in above[1]:
            assert a.ok and b.ok
            path = transit.path(a.q, b.q, home, 0.0, CARRY_CLEARANCE)
            assert path is not None
            transit.checker.SetPaddingAllRobotEnvironmentPairs(CARRY_CLEARANCE)
            try:
                assert all(transit.edge_free(q0, q1, 0.0)
                           for q0, q1 in zip([a.q] + path[:-1], path))
            finally:
                transit.checker.SetPaddingAllRobotEnvironmentPairs(0.0)
    assert transit.checker.MaybeGetUniformRobotEnvironmentPadding() == 0.0  # restored


def test_the_optimised_transit_reaches_the_goal_by_checked_edges(scenario, ik, transit):
    """The fallback after straight and via home: KinematicTrajectoryOptimization."""
    home = np.array(scenario.station.arm.home)
    low = [ik.solve(top_down(b.X_WB.multiply([0.0, 0.0, 0.06 + WSG_50.pad_center_y]),
                             b.yaw_WB), [home], 0.05, np.random.default_rng(0))
           for b in ik.station.bins]
    assert all(r.ok for r in low)
    path = transit.optimised(low[0].q, low[1].q, home, 0.05)
    assert path is not None and len(path) > 2
    np.testing.assert_allclose(path[-1], low[1].q, atol=1e-9)
    edges = zip([low[0].q] + path[:-1], path)
    assert all(transit.edge_free(a, b, 0.05) for a, b in edges)


def test_the_way_home_from_low_in_either_bin_is_checked(scenario, ik, transit):
    """After a drop or a tracking error the hand may stop low beside a wall: the way home
    rises first or takes the optimised path, never an unchecked edge."""
    planner = ArmPlanner(scenario, ik, transit, ik.station.bins)
    home = np.array(scenario.station.arm.home)
    for b in ik.station.bins:
        X = _grid(b, heights=(0.03,))
        X = X[_hand_feasible(X, ik.station.bins)]
        far = np.argsort(-np.linalg.norm(X[:, :2, 3] - b.p_WB[:2], axis=1))[:4]
        for Xk in X[far]:  # the feasible low poses nearest the walls
            low = ik.solve(RigidTransform(Xk), [home], 0.0, np.random.default_rng(1))
            assert low.ok
            planned = planner.go_home(0.0, low.q, 0.0)
            assert planned.ok, (b.name, Xk[:3, 3])
            motion = planned.motion
            assert np.allclose(motion.q_at(motion.end_time), home)


def _one_object_state(scenario, name="004_sugar_box"):
    """A sugar box lying in the middle of bin 0 (placed, not dropped)."""
    obj = make_object(name, np.random.default_rng(0))
    bin0 = load_scenario("station").scene.bin
    from binpick.models.bins import station_bins

    b = station_bins(bin0)[0]
    half_z = 0.5 * obj.collision[0].size[2]
    X = RigidTransform(b.X_WB.rotation(), b.X_WB.multiply(np.array([0.0, 0.05, half_z])))
    return SceneState(scenario, [obj], X.GetAsMatrix4()[None], QualityReport(True, True, 0.0))


@pytest.mark.parametrize("planner", ["fsm", "bt"])
def test_one_box_moves_from_bin_0_to_bin_1(scenario, planner):
    scenario = replace_path(scenario, "station.planner.kind", planner).validate()
    state = _one_object_state(scenario)
    result = run_clearing(scenario, state, 12.0)
    outcomes = [a.outcome for a in result.attempts]
    assert ClearOutcome.SUCCESS in outcomes, [(a.outcome, a.reason) for a in result.attempts]
    first = next(a for a in result.attempts if a.outcome is ClearOutcome.SUCCESS)
    assert first.moved == (0,) and first.event.source == 0 and first.event.target == 1
    assert first.event.plan_wall_s < 5.0  # a sanity bound, not a timing test
    assert result.lost_at_end == 0
    d0, last = result.directions[0], result.directions[-1]
    assert d0.source == 0 and d0.emptied and d0.left == () and not d0.by_clock
    assert last.by_clock == (result.stop == "time")
    if not last.emptied:
        assert last.left == ("004_sugar_box",)


def test_same_seed_same_attempts(scenario):
    short = replace_path(scenario, "station.sim_time", 9.0).validate()
    state = _one_object_state(short)
    runs = [run_clearing(short, state, 9.0) for _ in range(2)]
    keys = [[(a.event.t_start, a.event.t_end, a.event.X_WG, a.outcome, a.moved)
             for a in r.attempts] for r in runs]
    assert keys[0] and keys[0] == keys[1]


@pytest.mark.parametrize("planner", ["fsm", "bt"])
def test_the_planner_never_raises_on_an_empty_scene(scenario, planner):
    scenario = replace_path(scenario, "station.planner.kind", planner).validate()
    empty = SceneState(scenario, [], np.zeros((0, 4, 4)), QualityReport(True, True, 0.0))
    result = run_clearing(scenario, empty, 3.0)
    assert result.stop == "empty" and result.attempts == []


def test_the_cell_has_the_arm_cameras_and_two_grasp_selectors(scenario):
    state = _one_object_state(scenario)
    cell = build_clearing_station(scenario, state)
    names = {s.get_name() for s in cell.station.diagram.GetSystems()}
    assert {"task_planner", "grasp_selector_0", "grasp_selector_1"} <= names
    assert len(cell.station.cameras.sensors[0]) == len(cell.station.cameras.sensors[1]) == 3
    home = np.array(scenario.station.arm.home)
    cell.station.arm.check_q(home, "station.arm.home")
    from binpick.errors import ScenarioError

    with pytest.raises(ScenarioError, match=r"station\.arm\.home\[1\]"):
        cell.station.arm.check_q(home + [0, 3.0, 0, 0, 0, 0, 0], "station.arm.home")
    outside = replace_path(scenario, "station.arm.home", tuple(home + [0, 3.0, 0, 0, 0, 0, 0]))
    with pytest.raises(ScenarioError, match=r"station\.arm\.home\[1\]=.*iiwa_joint_2"):
        run_clearing(outside.validate(), state, 1.0)


@pytest.mark.slow
def test_three_objects_are_cleared_within_a_minute(scenario):
    three = replace_path(scenario, "scene.objects.count", 3)
    three = replace_path(three, "scene.objects.set", "primitives").validate()
    state = generate(three)
    result = run_clearing(three, state, 60.0)
    moved = {i for a in result.attempts for i in a.moved}
    assert len(moved) == 3, [(a.outcome, a.reason) for a in result.attempts]
