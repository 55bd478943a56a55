"""The torque check: a long object is held near its middle, not near an end."""

import dataclasses

import numpy as np

from _grasp_helpers import CFG, box_grid_cloud, merge, top_down
from binpick.grasping.cost import CostReason, GraspScene
from binpick.grasping.hand_geometry import SPAN_BELOW_TIPS, held_span, torque_arm
from binpick.grasping.scoring import _post_check, score_candidates
from binpick.models.gripper import WSG_50

BAR = (0.04, 0.17, 0.04)  # m: 4 cm across the fingers (x), 17 cm along the pads' width axis


def _arm(y):
    """The torque arm of a top-down grasp closing along x at y along the bar."""
    scene = GraspScene.build(box_grid_cloud(BAR))
    X = top_down((0.0, y, 0.0))[None]
    c = score_candidates(X, scene, CFG)
    return torque_arm(c.X_WG, c.width, scene, CFG), c, scene


def test_the_arm_is_the_distance_from_the_bars_middle():
    for y in (0.0, 0.03, 0.06):  # ends within ARM_REACH of the pads
        (arm, half), c, _ = _arm(y)
        assert c.reason[0] is CostReason.OK
        assert abs(arm[0] - y) < 0.006 and abs(half[0] - 0.5 * BAR[1]) < 0.006


def test_a_grasp_near_an_end_is_rejected_and_one_near_the_middle_kept():
    config = dataclasses.replace(CFG, contact_check=False, double_pick_guard=False)
    scene = GraspScene.build(box_grid_cloud(BAR))
    X = np.stack([top_down((0.0, 0.0, 0.0)), top_down((0.0, 0.065, 0.0))])
    costs = score_candidates(X, scene, config)
    assert list(costs.reason) == [CostReason.OK, CostReason.OK]
    checked = _post_check(costs, np.arange(2), scene, config, WSG_50)
    assert list(checked.reason) == [CostReason.OK, CostReason.OFF_CENTRE]


def test_the_record_of_a_demoted_grasp_names_its_tier_and_check():
    config = dataclasses.replace(CFG, contact_check=False, double_pick_guard=False)
    scene = GraspScene.build(box_grid_cloud(BAR))
    X = np.stack([top_down((0.0, 0.0, 0.0)), top_down((0.0, 0.065, 0.0))])
    checked = _post_check(score_candidates(X, scene, config), np.arange(2), scene, config,
                          WSG_50)
    kept, demoted = checked.record(0), checked.record(1)
    assert kept["demoted"] == 0.0 and not [k for k in kept if k.startswith("demoted_")]
    assert demoted["demoted"] == 2.0 and demoted["demoted_off_centre"] == 1.0
    assert kept["n_between"] == checked.n_between[0]


def _tilted(cloud, angle):
    """The cloud turned by ``angle`` about x_W (its +y end up for angle > 0)."""
    c, s = np.cos(angle), np.sin(angle)
    R = np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])
    return type(cloud)(cloud.xyz @ R.T, cloud.normals @ R.T)


def test_a_bar_lying_tilted_is_followed_below_the_fingertips():
    # A 19 cm bar tilted 20 deg, held 5 cm from its middle toward the raised end: its low
    # end lies 3 cm below the fingertips. Cut off there, it looked held near its middle.
    angle, along = np.radians(20.0), 0.05
    scene = GraspScene.build(_tilted(box_grid_cloud((0.04, 0.19, 0.04)), angle))
    p = along * np.array([0.0, np.cos(angle), np.sin(angle)])
    config = dataclasses.replace(CFG, contact_check=False, double_pick_guard=False)
    costs = score_candidates(top_down(p)[None], scene, config)
    assert costs.reason[0] is CostReason.OK
    band = held_span(costs.X_WG, costs.width, scene, config)
    surface = held_span(costs.X_WG, costs.width, scene, config, below_tips=SPAN_BELOW_TIPS)
    low_end = -(0.095 + along) * np.cos(angle)  # along z_G (= y_W), from the pads
    assert abs(surface[0][0] - low_end) < 0.008 and band[0][0] > low_end + 0.03
    assert abs(surface[1][0] - (0.095 - along) * np.cos(angle)) < 0.008  # the raised end
    checked = _post_check(costs, np.arange(1), scene, config, WSG_50)
    assert checked.reason[0] is CostReason.OFF_CENTRE


def test_a_lower_object_at_the_bars_end_is_another_surface():
    # A 2 cm box against the end of a 4 cm bar, both on the floor: its top is within the
    # fingers' height, so the band takes it for more of the bar; the surface steps down.
    bar = box_grid_cloud((0.04, 0.12, 0.04))
    low = box_grid_cloud((0.04, 0.06, 0.02), center=(0.0, 0.09, -0.01))
    scene = GraspScene.build(merge(bar, low))
    costs = score_candidates(top_down((0.0, 0.0, 0.0))[None], scene, CFG)
    assert costs.reason[0] is CostReason.OK
    band = held_span(costs.X_WG, costs.width, scene, CFG)
    surface = held_span(costs.X_WG, costs.width, scene, CFG, below_tips=SPAN_BELOW_TIPS)
    assert abs(band[1][0] - 0.12) < 0.008
    assert abs(surface[1][0] - 0.06) < 0.008
    assert abs(surface[0][0] - band[0][0]) < 1e-12 and abs(band[0][0] + 0.06) < 0.008
