"""Analytic depth images: any library shape, posed anywhere, renders onto its true surface."""

import numpy as np
import pytest
from pydrake.math import RollPitchYaw

from binpick.errors import ScenarioError
from binpick.models.shapes import Shape
from binpick.perception.depth import back_project
from binpick.perception.synthetic import (
    Box,
    Cylinder,
    Plane,
    PosedShape,
    Sphere,
    intrinsics_for,
    look_at,
    render,
)

K = intrinsics_for(160, 120)
X_WC = look_at((0.25, -0.3, 0.45), (0.0, 0.0, 0.03))


def _pose(rpy, p) -> np.ndarray:
    X = np.eye(4)
    X[:3, :3] = RollPitchYaw(*rpy).ToRotationMatrix().matrix()
    X[:3, 3] = p
    return X


@pytest.mark.parametrize("shape", [Shape("capsule", (0.03, 0.06)),
                                   Shape("ellipsoid", (0.06, 0.04, 0.03)),
                                   Shape("box", (0.08, 0.05, 0.04))], ids=lambda s: s.kind)
def test_posed_shapes_render_onto_their_surface_with_outward_normals(shape):
    X_WS = _pose((0.4, -0.3, 0.9), (0.01, -0.02, 0.05))
    view = render([PosedShape(shape, X_WS), Plane((0, 0, 1), 0.0)], X_WC, K)
    pts = back_project(view.image)
    on = view.shape.reshape(-1)[pts.pixels] == 0
    assert on.sum() > 200
    p_S = (pts.p_W[on] - X_WS[:3, 3]) @ X_WS[:3, :3]
    # Depth is float32: points lie within its rounding (~3e-8 m at 0.5 m) of the surface.
    assert shape.contains(p_S, shrink=-1e-6).all() and not shape.contains(p_S, 1e-6).any()
    n_W = view.normals_W.reshape(-1, 3)[pts.pixels[on]]
    np.testing.assert_allclose(np.linalg.norm(n_W, axis=1), 1.0)
    to_camera = X_WC[:3, 3] - pts.p_W[on]
    assert np.all(np.einsum("ij,ij->i", n_W, to_camera) > 0)  # seen faces face the camera


def test_conveniences_are_the_posed_shapes_they_describe():
    box, cyl = Box((-0.05, -0.04, 0.0), (0.05, 0.04, 0.08)), Cylinder((0.02, 0.0), 0.04, 0.0, 0.12)
    assert box.posed().shape == Shape("box", (0.1, 0.08, 0.08))
    np.testing.assert_allclose(box.posed().X_WS[:3, 3], [0.0, 0.0, 0.04])
    assert cyl.posed().shape == Shape("cylinder", (0.04, 0.12))
    np.testing.assert_allclose(cyl.posed().X_WS[:3, 3], [0.02, 0.0, 0.06])
    for item in (box, cyl, Sphere((0.0, 0.0, 0.06), 0.06)):
        a, b = render([item], X_WC, K), render([item.posed()], X_WC, K)
        np.testing.assert_array_equal(a.image.depth, b.image.depth)


def test_the_nearest_shape_wins_and_depth_is_camera_z():
    near, far = Sphere((0.0, 0.0, 0.1), 0.03), Sphere((0.0, 0.0, 0.0), 0.03)
    X = look_at((0.0, 0.0, 0.5), (0.0, 0.0, 0.0))
    view = render([far, near], X, K)
    centre = view.image.depth[K.height // 2, K.width // 2]
    assert view.shape[K.height // 2, K.width // 2] == 1
    assert centre == pytest.approx(0.5 - 0.13, abs=1e-3)  # a pixel off the axis at most


def test_unknown_items_are_refused_by_name():
    with pytest.raises(ScenarioError, match="Shape; expected a Plane, PosedShape"):
        render([Shape("sphere", (0.03,))], X_WC, K)
    with pytest.raises(ScenarioError, match="empty"):
        render([], X_WC, K)
