"""Pushing with the floating gripper: a box pressed into a corner, ungraspable as it lies,
is pushed toward the bin centre, and then a grasp passes every check; every cluster of a
cloud is a push target."""

import numpy as np
from pydrake.math import RigidTransform

from binpick.experiments.clutter import _bins, after_push_state, camera_obstacles
from binpick.experiments.push_trial import PushStatus, run_push_trial
from binpick.grasping.scoring import plan_grasp
from binpick.loader import load_scenario
from binpick.models.objects import ObjectSpec, Shape, solid_inertia
from binpick.perception.pipeline import perceive
from binpick.planning.push import push_stroke, push_targets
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
