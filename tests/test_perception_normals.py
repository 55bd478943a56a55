"""Normals and curvature against analytic ground truth, for both methods."""

import numpy as np
import pytest

from binpick.errors import ScenarioError
from binpick.perception.depth import back_project, rotate_vectors
from binpick.perception.eigen3 import sym3_eigen_smallest
from binpick.perception.image_normals import depth_image_normals
from binpick.perception.knn_normals import pca_normals
from binpick.perception.synthetic import (
    Plane,
    Sphere,
    angle_error_deg,
    intrinsics_for,
    look_at,
    render,
)

K = intrinsics_for(320, 240)
X_WC = look_at((0.25, -0.3, 0.45), (0.0, 0.0, 0.05))
SPHERE = Sphere((0.0, 0.0, 0.06), 0.06)


def _estimate(view, method, shape_index=0):
    pts = back_project(view.image)
    sel = view.shape.reshape(-1)[pts.pixels] == shape_index
    gt = view.normals_W.reshape(-1, 3)[pts.pixels[sel]]
    if method == "pca":
        est = pca_normals(pts.p_W[sel], view.image.p_WC, k=30, radius=0.02)
        n = est.normals
    else:
        est = depth_image_normals(pts.depth, pts.valid, pts.pixels[sel], view.image.intrinsics)
        n = rotate_vectors(view.image.X_WC[:3, :3], est.normals)
    return pts.p_W[sel], n, est, gt


@pytest.mark.parametrize("method", ["pca", "depth_image"])
def test_sphere_normals_point_outward_and_match_analytic(method):
    view = render([SPHERE, Plane((0, 0, 1), 0.0)], X_WC, K)
    p, n, est, gt = _estimate(view, method)
    assert len(p) > 1500 and est.ok.all()
    outward = (p - SPHERE.center) / SPHERE.radius
    assert np.all(np.einsum("ij,ij->i", n, outward) > 0)
    err = angle_error_deg(n, gt)
    assert np.median(err) <= 2.0
    assert np.percentile(err, 90) <= 5.0
    # Curvature of a sphere at this scale is small but clearly non-zero.
    assert 1e-4 < np.median(est.curvature) < 0.05


@pytest.mark.parametrize("method", ["pca", "depth_image"])
def test_normals_face_the_camera(method):
    # A tilted plane seen from below its normal's side: normals must still face the camera.
    view = render([Plane((0.2, -0.1, -1.0), -0.02)], X_WC, K)
    p, n, _, _ = _estimate(view, method)
    to_camera = view.image.p_WC - p
    assert np.all(np.einsum("ij,ij->i", n, to_camera) > 0)


def test_depth_image_normals_agree_with_pca_on_a_plane():
    view = render([Plane((0.1, 0.05, 1.0), 0.01)], X_WC, K)
    _, n_pca, est_pca, gt = _estimate(view, "pca")
    _, n_img, est_img, _ = _estimate(view, "depth_image")
    assert np.percentile(angle_error_deg(n_pca, n_img), 99) < 0.01
    assert np.percentile(angle_error_deg(n_img, gt), 99) < 0.01
    assert np.max(est_img.curvature) < 1e-6 and np.max(est_pca.curvature) < 1e-6


def test_depth_jump_neighbours_are_left_out():
    # A sphere in front of a far wall: pixels at the silhouette must not tilt toward the wall.
    view = render([SPHERE, Plane((0.25, -0.3, 0.4), -0.3)], X_WC, K)
    _, n, _, gt = _estimate(view, "depth_image", shape_index=1)
    assert np.percentile(angle_error_deg(n, gt), 99) < 0.5


def test_closed_form_eigen_matches_numpy():
    rng = np.random.default_rng(4)
    A = rng.normal(size=(2000, 3, 3))
    C = A @ A.transpose(0, 2, 1)
    flat = rng.normal(size=(200, 20, 3)) * [1.0, 1.0, 1e-4]
    C = np.concatenate([C, np.einsum("nki,nkj->nij", flat, flat), np.tile(np.eye(3), (3, 1, 1)),
                        np.tile(np.diag([1.0, 0.0, 0.0]), (3, 1, 1))])
    eig, v = sym3_eigen_smallest(C)
    ref_eig, ref_v = np.linalg.eigh(C)
    np.testing.assert_allclose(eig, ref_eig, atol=1e-9 * np.abs(ref_eig).max())
    np.testing.assert_allclose(np.linalg.norm(v, axis=1), 1.0, atol=1e-12)
    residual = np.einsum("nij,nj->ni", C, v) - eig[:, :1] * v
    assert np.abs(residual).max() < 1e-7


def test_few_points_and_bad_arguments():
    est = pca_normals(np.zeros((0, 3)), np.zeros(3))
    assert len(est.normals) == 0
    est = pca_normals(np.array([[0.0, 0, 0], [1, 0, 0]]), np.array([0.0, 0, 1]), k=5)
    assert not est.ok.any() and np.isnan(est.normals).all()
    with pytest.raises(ScenarioError, match="k=2"):
        pca_normals(np.zeros((5, 3)), np.zeros(3), k=2)
    with pytest.raises(ScenarioError, match="window=0"):
        depth_image_normals(np.ones((4, 4)), np.ones((4, 4), bool), np.array([5]), K, window=0)
