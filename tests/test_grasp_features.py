"""The learned ranker's features: one row per candidate, from the cloud around it."""

import dataclasses
import functools

import numpy as np
import pytest

from _grasp_helpers import CFG, box_grid_cloud, top_down
from binpick.grasping.cost import GraspScene
from binpick.grasping.features import FEATURES, grasp_features
from binpick.grasping.hand_geometry import (
    HandPairs,
    column_profile,
    contact_alignment,
    pairs_in_box,
    torque_arm,
)
from binpick.grasping.scoring import score_candidates
from binpick.models.gripper import WSG_50

BOX = (0.05, 0.12, 0.06)  # m, closing across x


def _scored(poses):
    cloud = box_grid_cloud(BOX, center=(0.0, 0.0, 0.5 * BOX[2]))
    scene = GraspScene.build(cloud)
    return score_candidates(np.stack(poses), scene, CFG), scene


def test_a_square_grasp_of_a_box_reads_as_one():
    costs, scene = _scored([top_down((0.0, 0.0, 0.04)), top_down((0.0, 0.05, 0.04))])
    F = dict(zip(FEATURES, grasp_features(costs, scene, CFG).T))
    np.testing.assert_array_equal(F["n_between"], costs.n_between)
    np.testing.assert_allclose(F["width"], costs.width)
    np.testing.assert_allclose(F["hand_tilt_cos"], 1.0)
    np.testing.assert_allclose(F["closing_axis_z"], 0.0, atol=1e-12)
    assert F["mean_alignment"][0] == pytest.approx(1.0)  # box sides: n_x = +-1
    assert F["mean_alignment"][1] < 0.9  # the end face (n along y) is between the pads too
    np.testing.assert_allclose(F["clearance"], WSG_50.pad_width(CFG.opening) - costs.width)
    assert np.all(F["contact_alignment"] == 1.0) and np.all(F["valley"] == 0.0)
    # Held at the middle of the 12 cm side, then 5 cm off it: the arm grows by about 5 cm.
    assert F["torque_arm"][0] < 0.005 and F["torque_arm"][1] == pytest.approx(0.05, abs=0.006)
    assert F["half_length"][0] == pytest.approx(0.06, abs=0.006)
    assert np.all(F["n_beside"] > 0)  # the box goes on past the pads


def test_the_shared_pairs_give_the_checks_their_own_values():
    rng = np.random.default_rng(4)
    poses = [top_down((x, y, 0.04), yaw=a) for x, y, a in rng.uniform(-0.03, 0.03, (12, 3))]
    costs, scene = _scored(poses)
    X = costs.X_WG
    pairs = HandPairs.find(X, scene, [-0.06, 0.0, -0.17], [0.06, 0.16, 0.17])
    lo, hi = WSG_50.region_G(CFG.opening)
    # The shared pairs are transformed per candidate, the checks' per pair: the same
    # pairs in the same order, their coordinates equal to rounding.
    own, shared = pairs_in_box(X, scene, lo, hi), pairs_in_box(X, scene, lo, hi, pairs)
    for a, b in zip(own[:2], shared[:2]):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_allclose(own[2], shared[2], rtol=0, atol=1e-12)
    close = functools.partial(np.testing.assert_allclose, rtol=1e-9, atol=1e-12)
    close(contact_alignment(X, scene, CFG), contact_alignment(X, scene, CFG, pairs=pairs))
    for a, b in zip(column_profile(X, scene, CFG), column_profile(X, scene, CFG, pairs=pairs)):
        close(a, b)
    for a, b in zip(torque_arm(X, costs.width, scene, CFG),
                    torque_arm(X, costs.width, scene, CFG, pairs=pairs)):
        close(a, b)
    with pytest.raises(ValueError, match="outside"):
        pairs.inside(np.array([-1.0, 0, 0]), np.array([0.0, 0.1, 0.1]))


def test_features_do_not_depend_on_the_config_of_the_checks():
    # Raw values, not verdicts: turning a check off changes no feature.
    costs, scene = _scored([top_down((0.0, 0.0, 0.04))])
    off = dataclasses.replace(CFG, contact_check=False, torque_check=False,
                              double_pick_guard=False)
    np.testing.assert_array_equal(grasp_features(costs, scene, CFG),
                                  grasp_features(costs, scene, off))
    assert grasp_features(costs.take(np.zeros(0, int)), scene, CFG).shape == (0, len(FEATURES))


def test_pairs_in_box_finds_exactly_the_points_a_brute_force_transform_finds():
    rng = np.random.default_rng(9)
    cloud = box_grid_cloud(BOX, center=(0.0, 0.0, 0.5 * BOX[2]))
    scene = GraspScene.build(cloud)
    X = np.stack([top_down((x, y, z), yaw=a) for x, y, z, a in
                  rng.uniform([-0.05, -0.08, 0.0, -np.pi], [0.05, 0.08, 0.08, np.pi], (30, 4))])
    for lo, hi in ([[-0.06, 0.0, -0.17], [0.06, 0.16, 0.17]],
                   [[-0.02, 0.02, -0.01], [0.02, 0.05, 0.01]]):
        lo, hi = np.array(lo), np.array(hi)
        p_G_all = np.einsum("kji,nkj->nki", X[:, :3, :3],
                            scene.xyz[:, None, :] - X[None, :, :3, 3])  # (N, K, 3)
        pi, ci = np.nonzero(np.all((p_G_all >= lo) & (p_G_all <= hi), axis=2))
        order = np.lexsort((pi, ci))
        got_ci, got_pi, got_p = pairs_in_box(X, scene, lo, hi)
        assert len(got_ci) > 0
        assert np.all(np.diff(got_ci) >= 0)  # grouped by candidate, points in cell order
        mine = np.lexsort((got_pi, got_ci))
        np.testing.assert_array_equal(got_ci[mine], ci[order])
        np.testing.assert_array_equal(got_pi[mine], pi[order])
        np.testing.assert_allclose(got_p[mine], p_G_all[pi[order], ci[order]], atol=1e-15)
