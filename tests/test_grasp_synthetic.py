"""Synthetic clouds: points on the analytic surfaces with their exact outward normals."""

import numpy as np
import pytest

from _grasp_helpers import pose
from binpick.errors import ScenarioError
from binpick.grasping.synthetic import sample_scene_cloud, sample_shapes_cloud
from binpick.loader import load_scenario
from binpick.models.objects import make_object
from binpick.models.shapes import Shape
from binpick.scene.state import QualityReport, SceneState


def test_points_are_shared_by_area_and_lie_on_their_shapes():
    # Surface sampling itself is tested per kind in test_shapes; here the cloud's split.
    big, small = Shape("box", (0.1, 0.1, 0.1)), Shape("sphere", (0.02,))
    far = pose((1.0, 0.0, 0.0))
    cloud = sample_shapes_cloud([(big, pose()), (small, far)], np.random.default_rng(2), 20_000,
                                hide_downward=False)
    on_small = np.linalg.norm(cloud.xyz - far[:3, 3], axis=1) < 0.03
    share = small.surface_area / (small.surface_area + big.surface_area)
    assert on_small.mean() == pytest.approx(share, abs=0.01)
    np.testing.assert_allclose(np.linalg.norm(cloud.xyz[on_small] - far[:3, 3], axis=1), 0.02)
    assert np.all(np.isclose(np.abs(cloud.xyz[~on_small]), 0.05).any(axis=1))


def test_hidden_points_are_dropped_and_seed_is_reproducible():
    shapes = [(Shape("box", (0.06, 0.06, 0.06)), pose((0, 0, 0.03))),
              (Shape("sphere", (0.03,)), pose((0.055, 0, 0.03)))]  # overlaps the box
    a = sample_shapes_cloud(shapes, np.random.default_rng(1), 3000, floor_z=0.0)
    b = sample_shapes_cloud(shapes, np.random.default_rng(1), 3000, floor_z=0.0)
    np.testing.assert_array_equal(a.xyz, b.xyz)
    assert np.all(a.normals[:, 2] >= -0.3) and np.all(a.xyz[:, 2] >= 0.0)
    inside_box = np.all(np.abs(a.xyz - [0, 0, 0.03]) < 0.03 - 1e-6, axis=1)
    inside_ball = np.linalg.norm(a.xyz - [0.055, 0, 0.03], axis=1) < 0.03 - 1e-6
    assert not inside_box.any() and not inside_ball.any()
    assert np.all((a.curvature >= 0) & (a.curvature <= 1 / 3 + 1e-9))
    with pytest.raises(ScenarioError):
        sample_shapes_cloud(shapes, np.random.default_rng(1), -5)


def test_scene_cloud_follows_object_poses():
    scenario = load_scenario({"seed": 1})
    obj = make_object("foam_brick", np.random.default_rng(0))
    X = pose((0.0, -0.6, 0.025))
    state = SceneState(scenario, [obj], X[None], QualityReport(True, True, 0.0))
    cloud = sample_scene_cloud(state, np.random.default_rng(0), 1000)
    p_O = cloud.xyz - X[:3, 3]
    h = 0.5 * np.array(obj.collision[0].size)
    assert np.all(np.abs(p_O) <= h + 1e-9) and np.isclose(np.abs(p_O), h).any(axis=1).all()
    assert len(cloud) < 1000  # the bottom face is hidden
