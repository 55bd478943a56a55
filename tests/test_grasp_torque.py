"""The torque check: a long object is held near its middle, not near an end."""

import dataclasses

import numpy as np

from _grasp_helpers import CFG, box_grid_cloud, top_down
from binpick.grasping.cost import CostReason, GraspScene
from binpick.grasping.hand_geometry import torque_arm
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
