"""The grasp planner's samplers checked against the true object model."""

import numpy as np
import pytest

from binpick.contact.model_grasp import FingerModel
from binpick.errors import ScenarioError
from binpick.experiments.grasp_check import (
    PosedObject,
    check_planned_grasps,
    contact_frame,
    lowest_z,
    nearest_pair,
    random_grasps,
    rest_in_bin,
    rest_pose,
    summarise_checks,
    tilt_normals,
)
from binpick.grasping.synthetic import shape_pose
from binpick.models.bins import station_bins
from binpick.models.gripper import WSG_50
from binpick.models.objects import ObjectSpec, Shape, solid_inertia
from binpick.spec import Scenario
from binpick.spec.grasp import GraspConfig

BIN0 = station_bins(Scenario().scene.bin)[0]


def _spec(kind, size):
    shape = Shape(kind, size)
    return ObjectSpec(kind, 0.2, solid_inertia(shape, 0.2), (shape,))


BOX = _spec("box", (0.06, 0.045, 0.08))


def test_rest_pose_puts_the_lowest_point_on_the_floor():
    can = _spec("cylinder", (0.03, 0.1))
    upright = rest_pose(can, 0, 0.3, (0.1, 0.2), 0.05)
    assert np.isclose(upright[2, 3], 0.05 + 0.05)  # half the length
    side = rest_pose(can, 1, 0.3, (0.1, 0.2), 0.05)
    assert np.isclose(side[2, 3], 0.05 + 0.03)  # the radius
    box = rest_pose(BOX, 2, 1.0, (0.0, 0.0), 0.0)  # O's x up
    assert np.isclose(box[2, 3], 0.03)
    tilted = np.eye(4)
    tilted[:3, :3] = np.array([[1, 0, 0], [0, np.cos(0.5), -np.sin(0.5)],
                               [0, np.sin(0.5), np.cos(0.5)]])
    # A tilted box's lowest point is its lowest corner.
    corners = np.array(np.meshgrid(*[[-h, h] for h in (0.03, 0.0225, 0.04)])).reshape(3, -1).T
    assert np.isclose(lowest_z(BOX.collision[0], tilted), (corners @ tilted[:3, :3].T)[:, 2].min())
    with pytest.raises(ScenarioError, match="face"):
        rest_pose(BOX, 3, 0.0, (0, 0), 0.0)


def _box_checks(mu):
    checks, randoms = [], []
    fingers = FingerModel(mu=mu)
    for seed in range(2):
        rng = np.random.default_rng(seed)
        obj = rest_in_bin("box", BOX, BIN0, rng)
        checks += check_planned_grasps(obj, GraspConfig(), rng, fingers, bins=(BIN0,))
        randoms.append(random_grasps(obj, 20, rng, fingers))
    return checks, randoms


def test_sampled_box_grasps_are_in_force_closure_and_random_ones_are_not():
    checks, randoms = _box_checks(0.5)
    assert all(c.plan_status == "ok" for c in checks)
    grasps = [g for c in checks for g in c.grasps]
    assert len(grasps) >= 40
    # Every contact is on the box surface, and the width fits between the fingers.
    for g in grasps:
        assert g.analysis.status == "ok" and g.analysis.width <= WSG_50.pad_width(0.107) + 1e-9
    summary = {s.sampler: s for s in summarise_checks(checks + randoms)}
    # Measured (seeds 0, 1): antipodal 20/20, raycast 20/20, curvature 10/19 (pooled 50/59),
    # random closing lines through the box 10/40. A threshold of 0.75 on the pooled rate
    # passes with margin and fails for random poses (whose whole interval lies below it).
    assert summary["antipodal"].closure.value >= 0.9
    assert summary["raycast"].closure.value >= 0.9
    assert summary["curvature"].closure.value > summary["random"].closure.value
    pooled = np.mean([g.analysis.force_closure for g in grasps])
    assert pooled >= 0.75
    assert summary["random"].closure.high < 0.75
    # Closure holds the box's weight with a modest squeeze.
    assert summary["antipodal"].holds.value >= 0.9 and summary["antipodal"].median_epsilon > 0


def test_contact_frame_is_the_pad_centre_and_nearest_pair_measures_the_offset():
    X = contact_frame(np.eye(4)[None])
    lo, hi = WSG_50.region_G(0.107)
    np.testing.assert_allclose(X[0, :3, 3], [0, 0.5 * (lo[1] + hi[1]), 0])
    pairs = np.array([[[0.05, 0, 0], [-0.05, 0, 0]], [[0, 0.03, 0], [0, -0.03, 0]]])
    grasp = np.array([[[-0.05, 0.0, 0.01], [0.05, 0.0, 0.01]]])  # reversed and 1 cm up
    d, angle, k = nearest_pair(grasp, pairs)
    assert k[0] == 0 and np.isclose(d[0], 0.01) and np.isclose(angle[0], 0.0)
    with pytest.raises(ScenarioError, match="pairs_W"):
        nearest_pair(grasp, np.zeros((0, 2, 3)))


def test_bad_input_is_rejected():
    obj = PosedObject("box", BOX, shape_pose(BOX.collision[0], np.eye(4)))
    rng = np.random.default_rng(0)
    with pytest.raises(ScenarioError, match="samplers"):
        check_planned_grasps(obj, GraspConfig(), rng, FingerModel(), samplers=("magic",))
    with pytest.raises(ScenarioError, match="rng"):
        check_planned_grasps(obj, GraspConfig(), 0, FingerModel())
    with pytest.raises(ScenarioError, match="count"):
        random_grasps(obj, -1, rng, FingerModel())


def test_tilted_normals_stay_unit_and_tilt_by_about_sigma():
    rng = np.random.default_rng(0)
    n = np.tile([0.0, 0.0, 1.0], (4000, 1))
    t = tilt_normals(n, 0.05, rng)
    np.testing.assert_allclose(np.linalg.norm(t, axis=1), 1.0)
    tilt = np.arccos(np.clip(t[:, 2], -1, 1))
    assert np.isclose(tilt.mean(), 0.05 * np.sqrt(np.pi / 2), rtol=0.05)  # Rayleigh mean
    np.testing.assert_array_equal(tilt_normals(n, 0.0, rng), n)
    with pytest.raises(ScenarioError, match="normal_noise"):
        tilt_normals(n, -0.1, rng)
