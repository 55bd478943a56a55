"""The antipodal cost on analytic clouds: terms, centering and every infinite-cost case."""

import dataclasses

import numpy as np
import pytest

from _grasp_helpers import CFG, HI, LO, Y_MID, box_grid_cloud, merge, pose, top_down
from binpick.grasping.boxes import OrientedBox
from binpick.grasping.cost import CostReason, GraspScene
from binpick.grasping.scoring import score_candidates
from binpick.models.bins import station_bins
from binpick.models.gripper import WSG_50
from binpick.spec import BinSpec

BIN = station_bins(BinSpec())[0]


def score(X, cloud, bins=(), obstacles=(), config=CFG):
    scene = GraspScene.build(cloud, bins, obstacles)
    return score_candidates(np.asarray(X)[None] if np.ndim(X) == 2 else X, scene, config)


def between_count_by_hand(cloud, X):
    """Points inside the region, computed directly in W for the axis-aligned top-down hand."""
    p_G = (cloud.xyz - X[:3, 3]) @ X[:3, :3]
    return np.all((p_G >= LO) & (p_G <= HI), axis=1)


def test_faces_normal_to_closing_axis_give_strongly_negative_antipodal_term():
    cloud = box_grid_cloud((0.06, 0.06, 0.06))
    X = top_down((0.0, 0.0, 0.0))
    c = score(X, cloud)
    inside = between_count_by_hand(cloud, X)
    # Only the two x faces reach the region, and each of their normals is +-x_G: n_Gx^2 = 1.
    assert np.all(np.abs(cloud.normals[inside, 0]) == 1.0)
    assert c.reason[0] is CostReason.OK
    assert c.n_between[0] == inside.sum() > 20
    assert c.antipodal[0] == pytest.approx(-inside.sum())
    assert c.total[0] == pytest.approx(c.antipodal[0] + c.vertical[0])
    assert c.width[0] == pytest.approx(0.06)


def test_same_box_turned_45_degrees_scores_worse():
    cloud = box_grid_cloud((0.06, 0.06, 0.06))
    straight = score(top_down((0, 0, 0)), cloud)
    turned = score(top_down((0, 0, 0), yaw=np.pi / 4), cloud)
    assert np.isfinite(turned.total[0])
    assert turned.antipodal[0] > straight.antipodal[0] + 5
    # Each face normal is 45 degrees off the closing axis: n_Gx^2 = 1/2 per point.
    assert turned.antipodal[0] == pytest.approx(-0.5 * turned.n_between[0])


def test_vertical_term_sign():
    cloud = box_grid_cloud((0.06, 0.06, 0.06))
    down = score(top_down((0, 0, 0)), cloud)
    assert down.vertical[0] == pytest.approx(-CFG.alpha)  # y_G = -z_W is rewarded
    X_up = top_down((0, 0, 0))
    X_up[:3, :3] = X_up[:3, :3] @ np.diag([1.0, -1.0, -1.0])  # y_G = +z_W
    up = score(X_up, cloud)
    assert up.vertical[0] == pytest.approx(CFG.alpha)
    tilted = top_down((0, 0, 0))
    c, s = np.cos(0.3), np.sin(0.3)
    tilted[:3, :3] = tilted[:3, :3] @ np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    t = score(tilted, cloud)
    assert -CFG.alpha < t.vertical[0] < 0


def test_centering_moves_an_off_centre_object_to_the_middle():
    cloud = box_grid_cloud((0.06, 0.06, 0.06))
    centred = score(top_down((0, 0, 0)), cloud)
    off = score(top_down((-0.02, 0, 0)), cloud)  # hand 2 cm to -x of the box
    assert off.shift[0] == pytest.approx(0.02)
    np.testing.assert_allclose(off.X_WG[0, :3, 3], centred.X_WG[0, :3, 3], atol=1e-12)
    assert off.total[0] == pytest.approx(centred.total[0])
    # In the centred hand the points span the gap symmetrically.
    X = off.X_WG[0]
    p_G = (cloud.xyz - X[:3, 3]) @ X[:3, :3]
    inside = np.all((p_G >= LO) & (p_G <= HI), axis=1)
    assert p_G[inside, 0].min() == pytest.approx(-p_G[inside, 0].max())


def test_nothing_between_the_fingers_is_infinite():
    cloud = box_grid_cloud((0.06, 0.06, 0.06))
    c = score(top_down((0.0, 0.0, 0.3)), cloud)  # hand 30 cm above the box
    assert np.isinf(c.total[0]) and c.reason[0] is CostReason.NO_POINTS_BETWEEN


def test_object_wider_than_the_opening_is_infinite():
    pad_width = WSG_50.pad_width(CFG.opening)
    # Wider than the tip gap but inside the finger boxes' inner faces: "too wide".
    wide = box_grid_cloud((pad_width + 0.003, 0.04, 0.06))
    c = score(top_down((0, 0, 0)), wide)
    assert np.isinf(c.total[0]) and c.reason[0] is CostReason.TOO_WIDE
    # Wider than the fingers' spread: its x faces lie inside the finger boxes, and the
    # region between the pads sees only the (empty) inside of the object.
    wider = box_grid_cloud((0.13, 0.04, 0.06))
    c = score(top_down((0, 0, 0)), wider)
    assert np.isinf(c.total[0]) and c.reason[0] is CostReason.NO_POINTS_BETWEEN
    # Lower the hand so the top face is between the pads: its points span the whole gap.
    c = score(top_down((0, 0, 0.03)), wider)
    assert np.isinf(c.total[0]) and c.reason[0] is CostReason.TOO_WIDE
    # Just under the tip gap still fits.
    fits = box_grid_cloud((pad_width - 0.004, 0.04, 0.06))
    assert np.isfinite(score(top_down((0, 0, 0)), fits).total[0])


def test_finger_through_cloud_points_is_infinite():
    target = box_grid_cloud((0.06, 0.06, 0.06))
    # A neighbour 5 mm beside the +x face: the 12 mm finger must pass through it.
    neighbour = box_grid_cloud((0.06, 0.06, 0.06), center=(0.095, 0.0, 0.0))
    c = score(top_down((0, 0, 0)), merge(target, neighbour))
    assert np.isinf(c.total[0]) and c.reason[0] is CostReason.CLOUD_COLLISION
    # Closing along y instead, both fingers stay clear of the neighbour.
    ok = score(top_down((0, 0, 0), yaw=np.pi / 2), merge(target, neighbour))
    assert np.isfinite(ok.total[0])


def test_finger_through_a_bin_wall_is_infinite():
    ix, iy, _ = BIN.spec.inner_size
    # A cube 1 cm from the wall at +x of B, on the floor; W and B differ by a yaw.
    X_WB = BIN.X_WB.GetAsMatrix4()
    centre_B = np.array([0.5 * ix - 0.04, 0.0, 0.03])
    centre_W = X_WB[:3, :3] @ centre_B + X_WB[:3, 3]
    yaw_B = BIN.yaw_WB
    cloud = box_grid_cloud((0.06, 0.06, 0.06), center=centre_W, yaw=yaw_B)
    lift = np.array([0.0, 0.0, 0.015])  # region centre 4.5 cm above the floor, fingertips clear
    into_wall = score(top_down(centre_W + lift, yaw=yaw_B), cloud, bins=[BIN])
    assert np.isinf(into_wall.total[0]) and into_wall.reason[0] is CostReason.ENV_COLLISION
    along_wall = score(top_down(centre_W + lift, yaw=yaw_B + np.pi / 2), cloud, bins=[BIN])
    assert np.isfinite(along_wall.total[0])
    # Without the bin, the same hand is fine: the wall caused it.
    assert np.isfinite(score(top_down(centre_W + lift, yaw=yaw_B), cloud).total[0])


def test_fingertips_below_the_floor_are_infinite():
    X_WB = BIN.X_WB.GetAsMatrix4()
    centre_W = X_WB[:3, 3] + np.array([0.0, 0.0, 0.01])
    cloud = box_grid_cloud((0.06, 0.06, 0.02), center=centre_W)
    c = score(top_down(centre_W), cloud, bins=[BIN])  # fingertips 1 cm below the floor top
    assert c.reason[0] is CostReason.ENV_COLLISION


def test_pregrasp_collisions_are_infinite():
    cloud = box_grid_cloud((0.06, 0.06, 0.06))
    X = top_down((0, 0, 0))
    body_top_z = X[2, 3] + 0.5 * WSG_50.body_size[1]
    # A camera-body-sized box just above the grasp pose's body, in the back-off path.
    cam = OrientedBox.from_pose("camera", pose((0, 0, body_top_z + 0.03)), (0.1, 0.1, 0.04))
    c = score(X, cloud, obstacles=[cam])
    assert c.reason[0] is CostReason.PREGRASP_ENV_COLLISION
    # Points (an overhanging object) in the same place.
    shelf = box_grid_cloud((0.1, 0.1, 0.01), center=(0, 0, body_top_z + 0.03), bottom=True)
    c = score(X, merge(cloud, shelf))
    assert c.reason[0] is CostReason.PREGRASP_CLOUD_COLLISION
    # With no pre-grasp back-off the grasp pose alone is free.
    free = score(X, merge(cloud, shelf), config=dataclasses.replace(CFG, pregrasp_distance=0.0))
    assert np.isfinite(free.total[0])


def test_collision_margin_inflates_the_boxes():
    target = box_grid_cloud((0.06, 0.06, 0.06))
    # Neighbour 2 mm beyond the right finger's outer face at the centred pose.
    outer = WSG_50.finger_inner_x(CFG.opening) + WSG_50.finger_size[0]
    neighbour = box_grid_cloud((0.02, 0.06, 0.06), center=(outer + 0.002 + 0.01, 0.0, 0.0))
    both = merge(target, neighbour)
    thin = dataclasses.replace(CFG, collision_margin=0.0)
    assert np.isfinite(score(top_down((0, 0, 0)), both, config=thin).total[0])
    fat = dataclasses.replace(CFG, collision_margin=0.004)
    assert score(top_down((0, 0, 0)), both, config=fat).reason[0] is CostReason.CLOUD_COLLISION


def test_min_points():
    cloud = box_grid_cloud((0.06, 0.06, 0.06))
    c = score(top_down((0, 0, 0)), cloud)
    many = dataclasses.replace(CFG, min_points=int(c.n_between[0]) + 1)
    assert score(top_down((0, 0, 0)), cloud, config=many).reason[0] is CostReason.NO_POINTS_BETWEEN


def test_a_few_stray_returns_between_the_pads_are_no_grasp_by_default():
    from binpick.perception.cloud import ProcessedCloud

    # A noisy return or two off a wall: five points in a 1 mm sheet, normals on the
    # closing axis, scored perfectly by the antipodal term, but nothing to hold.
    X = top_down((0.0, 0.0, 0.0))
    p_G = np.c_[np.linspace(-0.0005, 0.0005, 5), np.full(5, Y_MID), np.linspace(-0.01, 0.01, 5)]
    xyz = p_G @ X[:3, :3].T + X[:3, 3]
    sheet = ProcessedCloud(xyz, np.tile(X[:3, 0], (5, 1)))
    assert score(X, sheet).reason[0] is CostReason.NO_POINTS_BETWEEN
    one = dataclasses.replace(CFG, min_points=1)
    assert score(X, sheet, config=one).reason[0] is CostReason.OK


def test_region_is_where_the_pads_are():
    lo, hi = WSG_50.region_G(CFG.opening)
    assert hi[1] == pytest.approx(WSG_50.fingertip_y)
    assert hi[0] == pytest.approx(WSG_50.finger_inner_x(CFG.opening))
    assert lo[1] < Y_MID < hi[1]
