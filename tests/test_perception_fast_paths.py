"""The fast paths of the pipeline against plain references: the closed-form eigen-solve,
shifted-add window sums, depth-image normals against a per-pixel loop, the image-space
crop, the per-camera voxel sums, and the on-demand intermediate stages."""

import numpy as np
import pytest

from binpick.errors import ScenarioError
from binpick.perception.cloud import ProcessedCloud
from binpick.perception.crop import crop_mask, crop_mask_image
from binpick.perception.depth import back_project, back_project_image, ray_directions_W
from binpick.perception.downsample import merge, voxel_downsample, voxel_downsample_clouds
from binpick.perception.eigen3 import sym3_eigen_smallest, sym3_smallest
from binpick.perception.image_normals import _window_sums, depth_image_normals, image_normals
from binpick.perception.pipeline import process_images
from binpick.perception.scratch import release, scratch
from binpick.perception.synthetic import Box, Plane, Sphere, intrinsics_for, look_at, render
from binpick.spec.perception import PerceptionSpec


def _spd_cases(rng):
    """Random SPD matrices plus near-degenerate ones, with eigh's answers."""
    Q, _ = np.linalg.qr(rng.normal(size=(4000, 3, 3)))
    lam = np.sort(rng.uniform(0.1, 1.0, (4000, 3)), axis=1)
    lam[:800, 1] = lam[:800, 0] * (1 + 1e-9)  # smallest nearly repeated
    lam[800:1600, 2] = lam[800:1600, 1] * (1 + 1e-9)  # largest nearly repeated (a disc)
    lam[1600:2400, 0] = 1e-12  # a plane
    lam[2400:2800, :2] = 1e-10  # a line
    lam[2800:3200] *= 1e-6  # covariances of millimetre patches (m^2)
    C = np.einsum("nij,nj,nkj->nik", Q, lam, Q)
    A = rng.normal(size=(1000, 3, 3))
    C = np.concatenate([C, A @ A.transpose(0, 2, 1), np.tile(np.eye(3), (3, 1, 1)),
                        np.tile(np.diag([1.0, 0.0, 0.0]), (3, 1, 1)), np.zeros((2, 3, 3))])
    return C, *np.linalg.eigh(C)


def test_eigen_solve_matches_eigh_including_near_degenerate():
    C, ref_eig, ref_vec = _spd_cases(np.random.default_rng(11))
    eig, v = sym3_eigen_smallest(C)
    scale = np.maximum(np.abs(ref_eig).max(axis=1), 1e-300)
    err = np.abs(eig - ref_eig).max(axis=1) / scale
    gaps = np.diff(ref_eig, axis=1).min(axis=1) / scale
    distinct = gaps > 1e-6
    assert distinct.sum() > 2500
    # The trigonometric solution loses ~sqrt(eps) where two eigenvalues (nearly) coincide.
    assert err[distinct].max() < 1e-11 and err.max() < 2e-8
    np.testing.assert_allclose(np.linalg.norm(v, axis=1), 1.0, atol=1e-12)
    residual = np.linalg.norm(np.einsum("nij,nj->ni", C, v) - eig[:, :1] * v, axis=1) / scale
    assert residual[distinct].max() < 1e-9 and residual.max() < 1e-6
    # Where the smallest eigenvalue is well separated, the vector is eigh's (up to sign).
    sep = (ref_eig[:, 1] - ref_eig[:, 0]) / scale > 1e-6
    cos = np.abs(np.einsum("ni,ni->n", v, ref_vec[:, :, 0]))
    assert sep.sum() > 3000 and np.all(cos[sep] > 1 - 1e-10)


def test_eigen_solve_signs_toward_a_direction():
    rng = np.random.default_rng(12)
    C, ref_eig, ref_vec = _spd_cases(rng)
    toward = rng.normal(size=(3, len(C)))
    toward[:, :50] = np.cross(ref_vec[:50, :, 0], rng.normal(size=(50, 3))).T  # perpendicular
    comps = [C[:, 0, 0], C[:, 0, 1], C[:, 0, 2], C[:, 1, 1], C[:, 1, 2], C[:, 2, 2]]
    l_min, l_mid, l_max, v = sym3_smallest(*comps, toward=toward)
    _, v_plain = sym3_eigen_smallest(C)
    assert np.all(np.einsum("ij,ij->j", v, toward) >= 0)
    np.testing.assert_allclose(np.linalg.norm(v, axis=0), 1.0, atol=1e-12)
    np.testing.assert_allclose(l_min + l_mid + l_max, np.trace(C, axis1=1, axis2=2),
                               rtol=1e-12, atol=1e-300)
    # Same vector as without ``toward``, once signed (where it is well defined).
    scale = np.maximum(np.abs(ref_eig).max(axis=1), 1e-300)
    sep = ((ref_eig[:, 1] - ref_eig[:, 0]) / scale > 1e-6) & \
        (np.abs(np.einsum("ni,in->n", v_plain, toward)) > 1e-6)
    signed = v_plain * np.sign(np.einsum("ni,in->n", v_plain, toward))[:, None]
    np.testing.assert_allclose(v.T[sep], signed[sep], atol=1e-8)


@pytest.mark.parametrize("op", [np.add, np.maximum])
@pytest.mark.parametrize("n", [1, 2, 3, 5, 7, 8, 10, 15])
def test_window_sums_match_a_direct_sum(op, n):
    rng = np.random.default_rng(n)
    for step in (1, 6):
        a = rng.normal(size=(3, 240))
        out, tmp = np.full_like(a, np.nan), (np.empty_like(a), np.empty_like(a))
        m = _window_sums(a, n, step, out, tmp, op)
        assert m == a.shape[1] - (n - 1) * step
        ref = op.reduce([a[:, k * step:k * step + m] for k in range(n)])
        np.testing.assert_allclose(out[:, :m], ref, rtol=1e-12)


def _loop_normals(view, window=3, depth_jump=5.0, neighbours=None, ball=None):
    """Per-pixel plane fits by explicit loops: the definition image_normals implements.

    Normals at every pixel of ``neighbours`` (default: every valid pixel), from
    neighbours among them; NaN where a ball leaves a line (no plane)."""
    image = view.image
    pts = back_project(image)
    k = image.intrinsics
    H, W = pts.valid.shape
    P = np.zeros((H, W, 3))
    P.reshape(-1, 3)[pts.pixels] = pts.p_W
    z = pts.depth
    usable = pts.valid if neighbours is None else pts.valid & neighbours
    normals, curvature = [], []
    for pix in np.flatnonzero(usable):
        r, c = divmod(int(pix), W)
        r0, r1, c0, c1 = max(r - window, 0), min(r + window + 1, H), max(c - window, 0), \
            min(c + window + 1, W)
        dr, dc = np.mgrid[r0 - r:r1 - r, c0 - c:c1 - c]
        ok = usable[r0:r1, c0:c1].copy()
        dz = np.where(ok, z[r0:r1, c0:c1] - z[r, c], 0.0)
        px = z[r, c] / k.fy  # metres per pixel at the centre's depth
        if np.abs(dz[ok]).max() > depth_jump * px * window:  # across a jump: gate each one
            ok &= np.abs(dz) <= depth_jump * px * np.maximum(1.0, np.hypot(dr, dc))
        if ball is not None:
            ok &= dr ** 2 + dc ** 2 + (dz / px) ** 2 <= ball ** 2
        q = P[r0:r1, c0:c1][ok]
        w, vec = np.linalg.eigh(np.cov(q.T, bias=True))
        n = vec[:, 0] * np.sign(vec[:, 0] @ (image.p_WC - P[r, c]))
        if ball is not None and w[1] < 0.02 * w[2]:
            n = np.full(3, np.nan)
        normals.append(n)
        curvature.append(max(w[0], 0.0) / w.sum())
    return pts, np.array(normals), np.array(curvature)


def _scene_view():
    K = intrinsics_for(64, 48)
    X_WC = look_at((0.25, -0.3, 0.45), (0.0, 0.0, 0.05))
    return render([Sphere((0.0, 0.0, 0.06), 0.06), Box((0.03, 0.02, 0.0), (0.09, 0.07, 0.1)),
                   Plane((0, 0, 1), 0.0)], X_WC, K)


def test_image_normals_match_per_pixel_plane_fits_across_depth_jumps():
    view = _scene_view()
    K = view.image.intrinsics
    pts, ref_n, ref_c = _loop_normals(view)
    img = back_project_image(view.image).points
    est = image_normals(img, img.valid)
    assert est.ok.all() and len(est.normals) == len(pts.pixels)
    cos = np.einsum("ij,ij->i", est.normals, ref_n)
    assert np.all(cos > np.cos(np.radians(1e-3)))
    np.testing.assert_allclose(est.curvature, ref_c, atol=1e-6)
    # The same in the camera frame, with pixels asked for in any order.
    order = np.random.default_rng(0).permutation(len(pts.pixels))
    est_C = depth_image_normals(pts.depth, pts.valid, pts.pixels[order], K)
    n_W = est_C.normals @ view.image.X_WC[:3, :3].T
    assert np.all(np.einsum("ij,ij->i", n_W, ref_n[order]) > np.cos(np.radians(1e-3)))


def test_image_normals_use_only_the_given_neighbours():
    # The sphere alone (as a crop would leave it): the floor under it must not count.
    view = _scene_view()
    sphere = view.shape == 0
    _, ref_n, _ = _loop_normals(view, neighbours=sphere)
    img = back_project_image(view.image).points
    est = image_normals(img, sphere & img.valid, neighbours=sphere)
    assert np.all(np.einsum("ij,ij->i", est.normals, ref_n) > np.cos(np.radians(1e-3)))
    everything = image_normals(img, sphere & img.valid)  # the floor as neighbours too
    assert not np.allclose(everything.normals, est.normals)


def test_ball_normals_match_per_pixel_ball_fits():
    view = _scene_view()
    _, ref_n, ref_c = _loop_normals(view, ball=4.2)
    img = back_project_image(view.image).points
    est = image_normals(img, img.valid, ball=4.2)
    has = np.isfinite(ref_n[:, 0])
    np.testing.assert_array_equal(est.ok, has)
    cos = np.einsum("ij,ij->i", est.normals[has], ref_n[has])
    assert np.all(cos > np.cos(np.radians(1e-3)))
    np.testing.assert_allclose(est.curvature[has], ref_c[has], atol=1e-6)


def test_a_ball_that_keeps_only_a_line_gives_no_normal():
    # A plane seen at 87 degrees: pixels along its slope are far apart in 3D, so a ball
    # keeps little more than the row across it, which spans no plane.
    K = intrinsics_for(64, 48)
    eye, target = np.array([0.3, -0.4, 0.6]), np.array([0.0, 0.0, 0.05])
    v = (target - eye) / np.linalg.norm(target - eye)
    u = np.cross(v, [1.0, 0.0, 0.0])
    u /= np.linalg.norm(u)
    n = np.cos(np.radians(87.0)) * -v + np.sin(np.radians(87.0)) * u
    view = render([Plane(tuple(n), float(n @ target))], look_at(eye, target), K)
    img = back_project_image(view.image).points
    assert image_normals(img, img.valid).ok.mean() > 0.99  # the whole window spans the plane
    est = image_normals(img, img.valid, ball=4.2)
    assert est.ok.mean() < 0.9
    gt = view.normals_W.reshape(-1, 3)[img.valid.reshape(-1)][est.ok]
    assert np.all(np.einsum("ij,ij->i", est.normals[est.ok], gt) > np.cos(np.radians(0.1)))


def test_ball_radius_must_be_positive():
    view = _scene_view()
    img = back_project_image(view.image).points
    with pytest.raises(ScenarioError, match="ball"):
        image_normals(img, img.valid, ball=0.0)


def test_image_space_crop_equals_the_point_crop():
    K = intrinsics_for(160, 120)
    view = render([Sphere((0.0, 0.0, 0.06), 0.06), Plane((0, 0, 1), 0.0)],
                  look_at((0.3, -0.4, 0.6), (0, 0, 0.05)), K)
    lo, hi = np.array([-0.05, -0.08, 0.001]), np.array([0.06, 0.04, 0.2])
    img = back_project_image(view.image)
    keep = crop_mask_image(img.points.P_F, img.points.valid, lo, hi)
    pts = back_project(view.image)
    inside = crop_mask(pts.p_W, lo, hi)
    np.testing.assert_array_equal(np.flatnonzero(keep), pts.pixels[inside])
    xyz, pixels = img.select(keep)
    np.testing.assert_array_equal(xyz, pts.p_W[inside])
    assert 0 < keep.sum() < img.points.valid.sum()


def test_rays_are_cached_per_intrinsics_and_pose():
    K = intrinsics_for(32, 24)
    X1, X2 = look_at((0.3, -0.4, 0.6), (0, 0, 0)), look_at((0.3, 0.4, 0.6), (0, 0, 0))
    a, b, c = ray_directions_W(K, X1), ray_directions_W(K, X1.copy()), ray_directions_W(K, X2)
    assert a is b and a is not c and not a.flags.writeable
    np.testing.assert_allclose(a[:, 0, 0], X1[:3, :3] @ [(0 - K.cx) / K.fx, (0 - K.cy) / K.fy, 1])


def _cloud(n, rng, camera):
    normals = rng.normal(size=(n, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    return ProcessedCloud(rng.uniform(-0.05, 0.05, (n, 3)), normals, rng.uniform(0, 0.3, n),
                          np.full(n, camera))


def test_per_camera_voxel_sums_equal_merge_then_downsample():
    rng = np.random.default_rng(5)
    clouds = [_cloud(3000, rng, 0), _cloud(0, rng, 1), _cloud(2000, rng, 2)]
    # A voxel whose two normals cancel: the first point's normal is kept.
    wall = ProcessedCloud([[0.2, 0.2, 0.2], [0.2001, 0.2, 0.2]], [[0, 0, 1.0], [0, 0, -1.0]],
                          camera=[3, 3])
    clouds.append(wall)
    a = voxel_downsample(merge(clouds), 0.01)
    b = voxel_downsample_clouds(clouds, 0.01)
    np.testing.assert_allclose(b.xyz, a.xyz, atol=1e-15)
    np.testing.assert_allclose(b.normals, a.normals, atol=1e-12)
    np.testing.assert_allclose(b.curvature, a.curvature, atol=1e-15)
    np.testing.assert_array_equal(b.camera, a.camera)
    last = np.argmin(np.linalg.norm(b.xyz - [0.20005, 0.2, 0.2], axis=1))
    np.testing.assert_allclose(b.normals[last], [0, 0, 1.0])
    assert voxel_downsample_clouds([clouds[1]], 0.01, "empty_crop").status == "empty_crop"


def test_stages_made_on_demand_equal_their_definitions():
    K = intrinsics_for(80, 60)
    views = [render([Sphere((0.0, 0.0, 0.06), 0.06), Plane((0, 0, 1), 0.0)],
                    look_at(p, (0, 0, 0.05)), K, camera=i)
             for i, p in enumerate([(0.3, -0.4, 0.6), (-0.4, 0.1, 0.5)])]
    box = (np.array([-0.1, -0.1, -0.01]), np.array([0.1, 0.1, 0.2]))
    result = process_images([v.image for v in views], PerceptionSpec(), box)
    for stage, view in zip(result.cameras, views):
        np.testing.assert_array_equal(stage.raw, back_project(view.image).p_W)
        assert stage.n_raw == len(stage.raw)
    merged = merge([s.cloud for s in result.cameras], result.status)
    np.testing.assert_array_equal(result.merged.xyz, merged.xyz)
    np.testing.assert_array_equal(result.merged.camera, merged.camera)
    np.testing.assert_allclose(voxel_downsample(result.merged, 0.005).xyz, result.cloud.xyz,
                               atol=1e-15)


def test_scratch_arrays_are_reused_per_name_and_released():
    a = scratch("test", (4, 5))
    b = scratch("test", (2, 3))
    assert a.shape == (4, 5) and b.shape == (2, 3) and np.shares_memory(a, b)
    assert not np.shares_memory(a, scratch("test", (4, 5), np.float32))
    release()
    assert not np.shares_memory(a, scratch("test", (4, 5)))


def test_pixel_stride_keeps_full_windows_and_invalid_wanted_pixels_get_no_normal():
    K = intrinsics_for(80, 60)
    view = render([Sphere((0.0, 0.0, 0.06), 0.06), Plane((0, 0, 1), 0.0)],
                  look_at((0.3, -0.4, 0.6), (0, 0, 0.05)), K)
    box = (np.array([-0.1, -0.1, -0.01]), np.array([0.1, 0.1, 0.2]))
    full = process_images([view.image], PerceptionSpec(), box).cameras[0]
    half = process_images([view.image], PerceptionSpec(pixel_stride=2), box).cameras[0]
    # The strided points are a subset, with the same normals (same full-resolution windows).
    index = {tuple(p): i for i, p in enumerate(full.cloud.xyz)}
    rows = [index[tuple(p)] for p in half.cloud.xyz]
    assert 0 < len(rows) < len(full.cloud)
    np.testing.assert_allclose(half.cloud.normals, full.cloud.normals[rows], atol=1e-12)
    # A wanted pixel without a valid depth has no neighbourhood of its own: no normal.
    img = back_project_image(view.image).points
    want = img.valid.copy()
    want[0, :] = True
    img.valid[0, :] = False
    est = image_normals(img, want)
    assert np.all(np.flatnonzero(want)[:80] < 80)  # the first 80 results are row 0
    assert not est.ok[:80].any() and est.ok[80:].all()
    assert np.isnan(est.normals[:80]).all()
