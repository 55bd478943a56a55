"""Candidate samplers: determinism by seed and the geometry each one promises."""

import dataclasses

import numpy as np
import pytest

from _grasp_helpers import CFG, Y_MID, box_grid_cloud, pose, shapes_cloud
from binpick.grasping import samplers as S
from binpick.grasping.cost import GraspScene
from binpick.models.gripper import WSG_50
from binpick.models.objects import Shape

CUBE = box_grid_cloud((0.06, 0.06, 0.06), spacing=0.003)
SCENE = GraspScene.build(CUBE)


@pytest.mark.parametrize("name", list(S.SAMPLER_FUNCTIONS))
def test_samplers_are_deterministic_by_seed(name):
    f = S.SAMPLER_FUNCTIONS[name]
    a = f(SCENE, CFG, np.random.default_rng(5))
    b = f(SCENE, CFG, np.random.default_rng(5))
    c = f(SCENE, CFG, np.random.default_rng(6))
    assert a.shape[1:] == (4, 4) and len(a) > 0
    np.testing.assert_array_equal(a, b)
    assert a.shape != c.shape or not np.array_equal(a, c)
    R = a[:, :3, :3]
    np.testing.assert_allclose(np.einsum("mji,mjk->mik", R, R), np.tile(np.eye(3), (len(a), 1, 1)),
                               atol=1e-9)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-9)


def test_roll_sweep_starts_most_vertical_and_alternates():
    np.testing.assert_allclose(S.roll_sweep(5, 1.0), [0.0, 0.5, -0.5, 1.0, -1.0])
    np.testing.assert_allclose(S.roll_sweep(1, 1.0), [0.0])


def test_antipodal_sampler_puts_the_seed_on_the_finger_pad_along_its_normal():
    cfg = dataclasses.replace(CFG, antipodal_samples=30, antipodal_rotations=3)
    X = S.antipodal(SCENE, cfg, np.random.default_rng(1))
    n_rot = cfg.antipodal_rotations
    lo, hi = WSG_50.region_G(cfg.opening)
    p_GS = np.array([0.5 * WSG_50.pad_width(cfg.opening) - cfg.contact_inset,
                     hi[1] - S.SEED_PAD_EDGE, 0.0])
    # Each candidate's x axis is some cloud normal and the seed sits at p_GS in G, near the
    # pad's lower edge (the fingertips barely pass it: less to collide with below).
    seeds_W = X[:, :3, 3] + np.einsum("mij,j->mi", X[:, :3, :3], p_GS)
    d = np.linalg.norm(seeds_W[:, None] - CUBE.xyz[None], axis=2)
    nearest = d.argmin(axis=1)
    assert d.min(axis=1).max() < 1e-12
    np.testing.assert_allclose(X[:, :3, 0], CUBE.normals[nearest], atol=1e-12)
    # The first hand of each sweep is the most vertical one about that axis.
    first = X[::n_rot]
    others = X.reshape(-1, n_rot, 4, 4)[:, 1:]
    assert np.all(first[:, 2, 1, None] <= others[:, :, 2, 1] + 1e-12)
    # Seeds are drawn only where a pad can press: normals near horizontal.
    assert np.all(np.abs(X[:, 2, 0]) <= np.sin(S.SEED_MAX_TILT) + 1e-12)


def test_raycast_pairs_on_a_box_are_antipodal():
    cfg = dataclasses.replace(CFG, raycast_samples=400)
    i, j = S.raycast_pairs(SCENE, cfg, np.random.default_rng(2))
    assert len(i) > 50
    n_i, n_j = CUBE.normals[i], CUBE.normals[j]
    np.testing.assert_allclose(np.einsum("ki,ki->k", n_i, n_j), -1.0)  # opposite faces
    # The pair spans the cube along the normal: 6 cm between the faces.
    np.testing.assert_allclose(np.einsum("ki,ki->k", CUBE.xyz[i] - CUBE.xyz[j], n_i), 0.06,
                               atol=1e-12)
    # And the grasp line lies within the friction cone at both ends.
    d = CUBE.xyz[j] - CUBE.xyz[i]
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    cos = np.cos(cfg.friction_cone_angle)
    assert np.all(np.einsum("ki,ki->k", -n_i, d) >= cos - 1e-12)
    assert np.all(np.einsum("ki,ki->k", n_j, d) >= cos - 1e-12)


def test_raycast_hands_are_centred_on_their_pair():
    cfg = dataclasses.replace(CFG, raycast_samples=200, raycast_rotations=1)
    rng = np.random.default_rng(3)
    i, j = S.raycast_pairs(SCENE, cfg, np.random.default_rng(3))
    X = S.raycast(SCENE, cfg, rng)
    mid = 0.5 * (CUBE.xyz[i] + CUBE.xyz[j])
    x = CUBE.xyz[i] - CUBE.xyz[j]
    _, keep = S.vertical_frames(x / np.linalg.norm(x, axis=1, keepdims=True))
    assert keep.sum() == len(X) > 20
    p_G = np.einsum("mji,mj->mi", X[:, :3, :3], mid[keep] - X[:, :3, 3])
    np.testing.assert_allclose(p_G, np.tile([0.0, Y_MID, 0.0], (len(X), 1)), atol=1e-12)


def test_raycast_rejects_pairs_wider_than_the_opening():
    wide = GraspScene.build(box_grid_cloud((0.13, 0.04, 0.04), spacing=0.003))
    cfg = dataclasses.replace(CFG, raycast_samples=400)
    i, j = S.raycast_pairs(wide, cfg, np.random.default_rng(0))
    span = np.abs(np.einsum("ki,ki->k", wide.xyz[i] - wide.xyz[j], wide.normals[i]))
    assert len(i) > 0 and np.all(span <= WSG_50.pad_width(cfg.opening))
    # No pair across the 13 cm length (x faces).
    assert not np.any(np.abs(wide.normals[i, 0]) == 1.0)


def test_curvature_frames_on_a_cylinder_close_across_the_axis():
    # A cylinder lying along y_W: its curvature axis is y_W everywhere on the side.
    R = np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])  # S's z axis -> W's y axis
    cloud = shapes_cloud([(Shape("cylinder", (0.03, 0.2)), pose((0, 0, 0), R))], n=3000,
                         hide_downward=False)
    scene = GraspScene.build(cloud)
    on_side = np.flatnonzero(np.abs(cloud.xyz[:, 1]) < 0.06)
    normal, major, axis = S.darboux_frames(scene, on_side[:50], 24)
    np.testing.assert_allclose(np.abs(axis[:, 1]), 1.0, atol=1e-6)
    assert np.all(np.abs(major[:, 1]) < 1e-6)
    assert np.all(np.einsum("si,si->s", normal, cloud.normals[on_side[:50]]) > 0.9)
    cfg = dataclasses.replace(CFG, curvature_samples=40, max_approach_angle=np.pi)
    X = S.curvature(scene, cfg, np.random.default_rng(4))
    per_seed = cfg.curvature_rotations * cfg.curvature_depths
    assert len(X) == 40 * per_seed
    side = np.abs(X[:, 1, 2]) > 0.999  # hands whose z axis is the cylinder axis
    assert side.mean() > 0.5
    assert np.all(np.abs(X[side, 1, 0]) < 1e-6)  # closing across the cylinder


def test_samplers_on_an_empty_scene_return_nothing():
    from binpick.perception.cloud import CloudStatus, ProcessedCloud

    empty = GraspScene.build(ProcessedCloud.empty_cloud(CloudStatus.NO_DEPTH))
    for f in S.SAMPLER_FUNCTIONS.values():
        assert f(empty, CFG, np.random.default_rng(0)).shape == (0, 4, 4)


@pytest.mark.parametrize("name", [n for n in S.SAMPLER_FUNCTIONS if n != "extent"])
def test_samplers_respect_the_approach_cone(name):
    sphere = GraspScene.build(shapes_cloud([(Shape("sphere", (0.04,)), pose())], n=2000,
                                           hide_downward=False))
    f = S.SAMPLER_FUNCTIONS[name]
    wide = dataclasses.replace(CFG, max_approach_angle=np.pi)
    narrow = dataclasses.replace(CFG, max_approach_angle=np.radians(40.0))
    all_hands = f(sphere, wide, np.random.default_rng(0))
    kept = f(sphere, narrow, np.random.default_rng(0))
    assert 0 < len(kept) < len(all_hands)
    assert np.all(-kept[:, 2, 1] >= np.cos(np.radians(40.0)) - 1e-12)
    # Filtering is the only difference: the kept hands are exactly the wide set's survivors.
    np.testing.assert_array_equal(kept, all_hands[S.approach_ok(all_hands, narrow)])


def test_extent_hands_point_straight_down_and_close_along_the_principal_axes():
    # A 12 x 4 cm bar, yawed 30 deg: the major axis is the bar's length.
    yaw = np.radians(30.0)
    bar = GraspScene.build(box_grid_cloud((0.12, 0.04, 0.03), center=(0, 0, 0.015),
                                          spacing=0.004, yaw=yaw))
    cfg = dataclasses.replace(CFG, extent_samples=20, extent_radius=0.2,
                              extent_neighbours=1000)
    X = S.extent(bar, cfg, np.random.default_rng(0))
    assert len(X) == 20 * 2 * cfg.extent_depths
    np.testing.assert_allclose(X[:, :3, 1], np.tile([0.0, 0.0, -1.0], (len(X), 1)), atol=1e-12)
    along = np.abs(X[:, 0, 0] * np.cos(yaw) + X[:, 1, 0] * np.sin(yaw))
    assert np.all((along > 0.999) | (along < 1e-3))  # the bar's length or its width
    assert 0.3 < np.mean(along > 0.999) < 0.7


def _ellipsoid_by_a_wall(hide_ends: bool = False):
    """As in a station round: a 7.4 x 3.8 cm ellipsoid lying 2.8 cm from a wall of bin 0,
    along it; the scene and the wall's inward normal in W. hide_ends drops the points
    whose normals run along the length, as the rendered cloud of that round showed
    little of the ends."""
    from binpick.models.bins import station_bins
    from binpick.spec import BinSpec

    bins = station_bins(BinSpec())
    X_WB = bins[0].X_WB.GetAsMatrix4()
    p_B = np.array([bins[0].inner_half[0] - 0.047, 0.0, 0.019])
    R_BO = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])  # length on B's y
    X_WO = X_WB @ pose(p_B, R_BO)
    cloud = shapes_cloud([(Shape("ellipsoid", (0.037, 0.019, 0.019)), X_WO)], n=3000,
                         floor_z=0.0)
    if hide_ends:
        from binpick.perception.cloud import ProcessedCloud

        keep = np.abs(cloud.normals @ X_WB[:3, 1]) < 0.5
        cloud = ProcessedCloud(cloud.xyz[keep], cloud.normals[keep])
    return GraspScene.build(cloud, bins=bins), cloud, bins, X_WB[:3, 0]


def test_the_extent_sampler_reaches_an_ellipsoid_lying_along_a_wall():
    # Open fingers across the ellipsoid meet the wall; along its length they fit.
    from binpick.grasping.scoring import score_candidates

    scene, _, _, wall_normal_W = _ellipsoid_by_a_wall()
    feasible = {}
    for name, f in S.SAMPLER_FUNCTIONS.items():
        costs = score_candidates(f(scene, CFG, np.random.default_rng(0)), scene, CFG)
        closing = costs.X_WG[costs.finite, :3, 0]
        assert np.all(np.abs(closing @ wall_normal_W) < 0.5), name  # across it: the wall
        feasible[name] = costs.finite.mean()
    # The others align the closing axis with the normals, mostly across the ellipsoid.
    assert feasible["extent"] > 0.05
    assert feasible["extent"] > 3 * max(v for k, v in feasible.items() if k != "extent")


def test_plan_grasp_falls_back_to_the_extent_sampler_when_the_others_find_nothing():
    from binpick.grasping.scoring import plan_grasp

    _, cloud, bins, wall_normal_W = _ellipsoid_by_a_wall(hide_ends=True)
    plan = plan_grasp(cloud, CFG, np.random.default_rng(0), bins=bins)
    assert plan.ok and set(plan.counts) == {"antipodal", "raycast", "curvature", "extent"}
    assert all(plan.counts[name][1] == 0 for name in ("antipodal", "raycast", "curvature"))
    assert set(plan.top_sampler) == {"extent"}
    assert np.all(np.abs(plan.top.X_WG[:, :3, 0] @ wall_normal_W) < 0.5)
    alone = plan_grasp(cloud, dataclasses.replace(CFG, fallback_samplers=()),
                       np.random.default_rng(0), bins=bins)
    assert not alone.ok and set(alone.counts) == {"antipodal", "raycast", "curvature"}


def test_the_spec_names_every_sampler_and_no_other():
    from binpick.spec.grasp import PRIMARY_SAMPLERS, SAMPLERS, GraspConfig

    assert tuple(S.SAMPLER_FUNCTIONS) == SAMPLERS  # the spec cannot import grasping
    assert set(PRIMARY_SAMPLERS) | set(GraspConfig().fallback_samplers) <= set(SAMPLERS)
