"""Pushing with the floating gripper: a box pressed into a corner, ungraspable as it lies,
is pushed toward the bin centre, and then a grasp passes every check; a can lying by a
wall, with no room behind it for the hand, is rolled out from the top; a small spheroid
in a corner, where no upright palm fits beside it, is freed by rolled strokes; every
cluster of a cloud is a push target."""

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw

from binpick.experiments.clutter import _bins, after_push_state, camera_obstacles
from binpick.experiments.push_trial import PushStatus, run_push_trial
from binpick.grasping.scoring import plan_grasp
from binpick.loader import load_scenario
from binpick.models.objects import ObjectSpec, Shape, primitive_object, solid_inertia
from binpick.perception.pipeline import perceive
from binpick.planning.push import (
    PUSH_ROLL,
    TOP_PRESS,
    hand_rotations,
    push_stroke,
    push_strokes,
    push_targets,
)
from binpick.scene.state import QualityReport, SceneState

SCENARIO = load_scenario("clutter_bench")
BIN = _bins(SCENARIO)[SCENARIO.scene.bin_index]
SIZE = (0.06, 0.06, 0.04)  # m
GAP = 0.05  # m


def _corner_state():
    """One box in the bin's corner, GAP from each wall: no room for an open finger."""
    shape = Shape("box", SIZE)
    box = ObjectSpec("box", 0.15, solid_inertia(shape, 0.15), (shape,))
    half = BIN.inner_half[:2] - 0.5 * np.array(SIZE[:2]) - GAP
    p_W = BIN.X_WB.multiply(np.r_[half, 0.5 * SIZE[2]])
    X_WO = RigidTransform(BIN.X_WB.rotation(), p_W).GetAsMatrix4()[None]
    return SceneState(SCENARIO, [box], X_WO, QualityReport(True, True, 0.0))


def _plan(state):
    cloud = perceive(state, scenario=SCENARIO).cloud
    return cloud, plan_grasp(cloud, SCENARIO.grasp, np.random.default_rng(0), bins=_bins(SCENARIO),
                             obstacles=camera_obstacles(SCENARIO))


def test_a_box_in_a_corner_is_pushed_out_and_then_grasped():
    state = _corner_state()
    cloud, plan = _plan(state)
    # The walls leave no room for an open finger beside the box: no grasp passes the checks.
    assert not (plan.ok and plan.top.passing.any())
    stroke = push_stroke(cloud.xyz, BIN, SCENARIO.benchmark.push_distance,
                         np.random.default_rng(0))
    # The push starts behind the box and sweeps toward the bin centre.
    to_centre = np.asarray(BIN.p_WB)[:2] - stroke.p_start_W[:2]
    assert np.dot(stroke.direction_W[:2], to_centre) > 0.5 * np.linalg.norm(to_centre)
    pushed = run_push_trial(state, stroke)
    assert pushed.status is PushStatus.DONE, pushed.reason
    after = after_push_state(state, pushed)
    moved = np.linalg.norm(after.X_WO[0, :2, 3] - state.X_WO[0, :2, 3])
    assert moved > 0.03 and len(after) == 1
    _, plan = _plan(after)
    assert plan.ok and plan.top.passing[0], plan.reason_counts()


def _can_by_the_wall(gap):
    """A can (3.3 cm radius) lying along the bin's +x wall, ``gap`` (m) from it, its end
    1 cm from the +y wall."""
    radius, length = 0.033, 0.10
    shape = Shape("cylinder", (radius, length))
    can = ObjectSpec("can", 0.35, solid_inertia(shape, 0.35), (shape,))
    x = BIN.inner_half[0] - radius - gap
    y = BIN.inner_half[1] - 0.5 * length - 0.01
    # Axis S_z along the wall (the bin's y): roll the can about the bin's x by 90 deg.
    X_BO = RigidTransform(RollPitchYaw(np.pi / 2, 0.0, 0.0), [x, y, radius])
    X_WO = BIN.X_WB.multiply(X_BO).GetAsMatrix4()[None]
    return SceneState(SCENARIO, [can], X_WO, QualityReport(True, True, 0.0))


def test_a_can_lying_by_a_wall_is_rolled_out_from_the_top():
    state = _can_by_the_wall(0.01)
    cloud = perceive(state, scenario=SCENARIO).cloud
    stroke = push_stroke(cloud.xyz, BIN, SCENARIO.benchmark.push_distance,
                         np.random.default_rng(0))
    # No room behind the can for the palm: the fingertips press on its top and sweep
    # away from the wall (the hand rolled, its palm clear of the wall by the can's end).
    assert stroke is not None and stroke.on_top and stroke.kind.endswith("top")
    p_B = BIN.to_bin_frame(stroke.p_start_W[None])[0]
    top_B = BIN.to_bin_frame(cloud.xyz)[:, 2].max()
    assert abs(p_B[2] - (top_B - TOP_PRESS)) < 0.01
    d_B = BIN.X_WB.rotation().inverse().multiply(stroke.direction_W)
    assert d_B[0] < -0.5
    pushed = run_push_trial(state, stroke)
    assert pushed.status is PushStatus.DONE, pushed.reason
    after = after_push_state(state, pushed)
    x_before, x_after = (BIN.to_bin_frame(s.X_WO[:, :3, 3])[0, 0] for s in (state, after))
    assert len(after) == 1 and x_before - x_after > 0.03


def test_a_pile_with_room_beside_it_is_pushed_from_beside():
    stroke = push_stroke(perceive(_can_by_the_wall(0.09), scenario=SCENARIO).cloud.xyz, BIN,
                         SCENARIO.benchmark.push_distance, np.random.default_rng(0))
    assert stroke is not None and not stroke.on_top


def test_every_cluster_of_the_cloud_gets_a_push_target_whatever_the_draw():
    # A big pile in the middle and two small objects in far corners: random targets
    # would mostly fall on the pile.
    rng = np.random.default_rng(5)
    pile = rng.normal([0.0, 0.0], 0.03, size=(2000, 2))
    small = [np.array([-0.17, -0.24]), np.array([0.17, 0.24])]
    p_B = np.vstack([pile] + [c + rng.normal(0.0, 0.005, size=(30, 2)) for c in small])
    for seed in range(5):
        targets = push_targets(p_B, np.random.default_rng(seed))
        for c in small:
            assert np.linalg.norm(targets - c, axis=1).min() < 0.02


def test_a_rolled_hand_turns_about_the_sweep():
    d = np.array([[0.6, 0.8, 0.0], [1.0, 0.0, 0.0]])
    upright, rolled = hand_rotations(d), hand_rotations(d, np.array([PUSH_ROLL, -PUSH_ROLL]))
    for R in rolled:
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
        assert np.linalg.det(R) > 0
    np.testing.assert_allclose(rolled[:, :, 2], -d, atol=1e-12)  # z_G still against d
    tilt = np.degrees(np.arccos(-rolled[:, 2, 1]))  # y_G from straight down
    np.testing.assert_allclose(tilt, np.degrees(PUSH_ROLL))
    np.testing.assert_allclose(upright[:, :, 1], [[0, 0, -1]] * 2, atol=1e-12)


def test_a_small_spheroid_in_a_corner_is_freed_by_rolled_strokes():
    # A spheroid (3.2 cm across, 7.8 cm long) along the +y wall, 4 mm from it and 2.7 cm
    # from the -x wall, as a station round left one: no grasp can reach it, and an
    # upright palm, 15 cm across, keeps any stroke's fingers 7.8 cm from the wall beside
    # it. Rolled strokes take it out of the corner in a few pushes.
    spheroid = primitive_object("ellipsoid", "ellipsoid", (0.016, 0.039, 0.016), 0.05)
    half = BIN.inner_half
    p_B = np.array([-half[0] + 0.027 + 0.016, half[1] - 0.004 - 0.039, 0.016])
    X_WO = BIN.X_WB.multiply(RigidTransform(p_B)).GetAsMatrix4()[None]
    state = SceneState(SCENARIO, [spheroid], X_WO, QualityReport(True, True, 0.0))
    cloud, plan = _plan(state)
    assert not (plan.ok and plan.top.passing.any())
    rng, kinds = np.random.default_rng(0), []
    for _ in range(3):
        stroke = push_stroke(cloud.xyz, BIN, SCENARIO.benchmark.push_distance, rng)
        kinds.append(stroke.kind)
        pushed = run_push_trial(state, stroke)
        assert pushed.status is PushStatus.DONE, pushed.reason
        state = after_push_state(state, pushed)
        assert len(state) == 1
        cloud, plan = _plan(state)
        if plan.ok and plan.top.passing.any():
            break
    assert plan.ok and plan.top.passing.any(), (kinds, plan.reason_counts())
    assert kinds[0].startswith("rolled")


def _roof(height=0.03):
    """A cracker-box-sized box (16 x 21 x 6 cm) lying flat on two low boxes (7 x 9 x
    ``height`` m) that it covers, near the bin's -x wall."""
    def box(name, size, mass):
        shape = Shape("box", size)
        return ObjectSpec(name, mass, solid_inertia(shape, mass), (shape,))

    roof = box("roof", (0.16, 0.21, 0.06), 0.41)
    under = [box(f"under{i}", (0.07, 0.09, height), 0.1) for i in range(2)]
    x = -BIN.inner_half[0] + 0.10
    X_BO = [[x, 0.0, height + 0.03]] + [[x, y, 0.5 * height] for y in (-0.05, 0.05)]
    X_WO = np.array([BIN.X_WB.multiply(RigidTransform(p)).GetAsMatrix4() for p in X_BO])
    return SceneState(SCENARIO, [roof, *under], X_WO, QualityReport(True, True, 0.0))


def test_a_wide_box_lying_on_what_it_hides_is_pushed_off_it():
    from binpick.models.gripper import WSG_50

    state = _roof()
    cloud, plan = _plan(state)
    assert not (plan.ok and plan.top.passing.any())  # only the roof shows, too wide
    roofs = (cloud.normals, WSG_50.pad_width(SCENARIO.grasp.opening))
    rng = np.random.default_rng(0)
    stroke = push_stroke(cloud.xyz, BIN, SCENARIO.benchmark.push_distance, rng, roofs=roofs)
    assert stroke is not None and stroke.kind == "roof"
    # The best push is the roof's: no floor stroke was searched, so the round's push
    # stream is as it was (its next push draws what it would have drawn).
    assert rng.bit_generator.state == np.random.default_rng(0).bit_generator.state
    # A robot that reaches no roof stroke still has the others, after them.
    strokes = push_strokes(cloud.xyz, BIN, SCENARIO.benchmark.push_distance,
                           np.random.default_rng(0), count=2, roofs=roofs)
    assert strokes[0].kind == "roof" and strokes[-1].kind != "roof"
    assert np.array_equal(strokes[0].p_start_W, stroke.p_start_W)
    assert np.array_equal(strokes[0].direction_W, stroke.direction_W)
    p_B = BIN.to_bin_frame(stroke.p_start_W[None])[0]
    assert 0.03 < p_B[2] < 0.09  # at the roof's side, above what it covers
    pushed = run_push_trial(state, stroke)
    assert pushed.status is PushStatus.DONE, pushed.reason
    after = after_push_state(state, pushed)
    _, plan = _plan(after)
    assert plan.ok and plan.top.passing.any(), plan.reason_counts()
    # A passing grasp closes on one of the low boxes, now uncovered.
    p_G = BIN.to_bin_frame(plan.top.X_WG[plan.top.passing][:, :3, 3])
    under_B = BIN.to_bin_frame(after.X_WO[1:, :3, 3])
    assert np.min(np.linalg.norm(p_G[:, None, :2] - under_B[None, :, :2], axis=2)) < 0.04
