"""The face check: a flat face wider than the open hand is only ever pinched."""

import dataclasses

import numpy as np
import pytest

from _grasp_helpers import CFG, box_grid_cloud, top_down
from binpick.grasping.cost import CostReason, GraspScene
from binpick.grasping.faces import narrowest_width, wide_faces
from binpick.grasping.scoring import _post_check, plan_grasp, score_candidates
from binpick.grasping.synthetic import sample_shapes_cloud
from binpick.models.gripper import WSG_50
from binpick.models.objects import Shape

OPEN = WSG_50.pad_width(CFG.opening)  # m, the open pads' width
CRACKER = (0.158, 0.207, 0.066)  # lying flat: its top is wider than the hand every way
SUGAR = (0.087, 0.170, 0.039)  # lying flat: 87 mm across fits


def test_a_rectangles_narrowest_width_is_its_short_side():
    rng = np.random.default_rng(0)
    p = np.c_[rng.uniform(0, 0.2, 500), rng.uniform(0, 0.05, 500), np.zeros(500)]
    R = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    assert narrowest_width(p @ R.T) == pytest.approx(0.05, abs=0.002)
    assert narrowest_width(np.c_[np.linspace(0, 1, 20), np.zeros(20), np.zeros(20)]) == 0.0


@pytest.mark.parametrize("size, wide", [(CRACKER, True), (SUGAR, False)])
def test_only_a_top_wider_than_the_hand_is_a_wide_face(size, wide):
    cloud = box_grid_cloud(size, center=(0.0, 0.0, 0.5 * size[2]))
    top = cloud.normals[:, 2] > 0.9
    flags = wide_faces(cloud.xyz, cloud.normals, OPEN)
    assert flags[top].all() == wide and flags[top].any() == wide
    assert not flags[~top].any()  # the sides are 66 and 39 mm tall


def test_a_can_lying_down_is_no_wide_face():
    can = Shape("cylinder", (0.032, 0.2), rpy_OS=(np.pi / 2, 0.0, 0.0))
    cloud = sample_shapes_cloud([(can, np.eye(4))], np.random.default_rng(0), 4000)
    assert not wide_faces(cloud.xyz, cloud.normals, OPEN).any()


def _corner_pinch(size):
    """A top-down hand closing across a box's corner, 6 cm of it between the pads."""
    cloud = box_grid_cloud(size, center=(0.0, 0.0, 0.5 * size[2]))
    corner = np.array([0.5 * size[0], 0.5 * size[1], 0.0])
    p = corner - 0.03 * np.array([1.0, 1.0, 0.0]) / np.sqrt(2.0) + [0.0, 0.0, 0.8 * size[2]]
    config = dataclasses.replace(CFG, contact_check=False, double_pick_guard=False,
                                 torque_check=False, pad_clearance=0.0)
    scene = GraspScene.build(cloud)
    return score_candidates(top_down(p, yaw=-np.pi / 4)[None], scene, config), scene, config


@pytest.mark.parametrize("size, wide", [(CRACKER, True), (SUGAR, False)])
def test_a_pinch_across_the_corner_of_a_face_wider_than_the_hand_is_rejected(size, wide):
    costs, scene, config = _corner_pinch(size)
    assert costs.reason[0] is CostReason.OK and costs.width[0] < OPEN
    checked = _post_check(costs, np.arange(1), scene, config, WSG_50)
    assert (checked.reason[0] is CostReason.WIDE_FACE) == wide
    assert np.isfinite(checked.total[0]) != wide
    off = _post_check(costs, np.arange(1), scene,
                      dataclasses.replace(config, face_check=False), WSG_50)
    assert off.reason[0] is CostReason.OK


def test_a_box_that_fits_the_hand_keeps_its_grasps():
    cloud = box_grid_cloud(SUGAR, center=(0.0, 0.0, 0.5 * SUGAR[2]))
    plan = plan_grasp(cloud, CFG, np.random.default_rng(0))
    assert plan.ok and (plan.top.tier == 0).any()
    assert plan.candidates.reason_counts().get(CostReason.WIDE_FACE, 0) == 0
