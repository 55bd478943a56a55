"""Synthetic clouds: points on the analytic surfaces with their exact outward normals."""

import numpy as np
import pytest

from _grasp_helpers import pose
from binpick.errors import ScenarioError
from binpick.grasping.synthetic import (
    sample_scene_cloud,
    sample_shapes_cloud,
    sample_surface,
    surface_area,
)
from binpick.loader import load_scenario
from binpick.models.objects import Shape, make_object
from binpick.scene.state import QualityReport, SceneState


@pytest.mark.parametrize("shape", [
    Shape("box", (0.05, 0.03, 0.02)), Shape("sphere", (0.04,)), Shape("cylinder", (0.02, 0.1)),
    Shape("capsule", (0.02, 0.06)), Shape("ellipsoid", (0.05, 0.03, 0.02)),
])
def test_surface_points_and_normals_are_exact(shape):
    p, n = sample_surface(shape, 2000, np.random.default_rng(0))
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0)
    s = shape.size
    if shape.kind == "box":
        h = 0.5 * np.array(s)
        on = np.isclose(np.abs(p), h).any(axis=1)
        assert on.all() and np.all(np.abs(p) <= h + 1e-12)
        np.testing.assert_allclose(np.abs(n).sum(axis=1), 1.0)  # an axis normal
        np.testing.assert_allclose(np.abs(p[n != 0]), np.broadcast_to(h, p.shape)[n != 0])
    elif shape.kind == "sphere":
        np.testing.assert_allclose(np.linalg.norm(p, axis=1), s[0])
        np.testing.assert_allclose(n, p / s[0])
    elif shape.kind == "ellipsoid":
        np.testing.assert_allclose(np.sum((p / np.array(s)) ** 2, axis=1), 1.0)
        grad = p / np.array(s) ** 2
        np.testing.assert_allclose(n, grad / np.linalg.norm(grad, axis=1, keepdims=True))
    elif shape.kind == "cylinder":
        side = np.abs(n[:, 2]) < 0.5
        np.testing.assert_allclose(np.linalg.norm(p[side, :2], axis=1), s[0])
        np.testing.assert_allclose(np.abs(p[~side, 2]), 0.5 * s[1])
        # Side share matches the area ratio L / (L + r).
        assert side.mean() == pytest.approx(s[1] / (s[1] + s[0]), abs=0.04)
    else:
        zc = np.clip(p[:, 2], -0.5 * s[1], 0.5 * s[1])
        axis_pt = np.column_stack([np.zeros((len(p), 2)), zc])
        np.testing.assert_allclose(np.linalg.norm(p - axis_pt, axis=1), s[0])


def test_area():
    assert surface_area(Shape("box", (1.0, 2.0, 3.0))) == pytest.approx(22.0)
    assert surface_area(Shape("sphere", (1.0,))) == pytest.approx(4 * np.pi)
    assert surface_area(Shape("ellipsoid", (1.0, 1.0, 1.0))) == pytest.approx(4 * np.pi, rel=1e-9)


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
