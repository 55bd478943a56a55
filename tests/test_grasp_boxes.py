"""Exact oriented-box overlap (separating axes) against analytic cases and Drake's FCL."""

import numpy as np
import pytest
from pydrake.geometry import Box, ProximityProperties
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.multibody.tree import SpatialInertia
from pydrake.systems.framework import DiagramBuilder

from binpick.errors import ScenarioError
from binpick.grasping.boxes import (
    BoxSet,
    OrientedBox,
    bin_boxes,
    obb_overlap,
    rigid_set_overlap,
)
from binpick.models.bins import station_bins
from binpick.spec import BinSpec


def _one(cA, RA, hA, cB, RB, hB) -> bool:
    return bool(obb_overlap(*(np.asarray(v, float)[None] for v in (cA, RA, hA, cB, RB, hB)))[0])


def _rz(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def test_axis_aligned_boxes_overlap_iff_intervals_do():
    I, h = np.eye(3), np.array([0.5, 0.5, 0.5])
    assert _one([0, 0, 0], I, h, [0.99, 0, 0], I, h)
    assert not _one([0, 0, 0], I, h, [1.01, 0, 0], I, h)
    assert not _one([0, 0, 0], I, h, [0.5, 0.5, 1.01], I, h)


def test_rotated_box_corner_gap():
    # A unit cube turned 45 degrees about z reaches sqrt(2)/2 along x.
    I, h = np.eye(3), np.array([0.5, 0.5, 0.5])
    reach = 0.5 + np.sqrt(0.5)
    assert _one([0, 0, 0], I, h, [reach - 0.01, 0, 0], _rz(np.pi / 4), h)
    assert not _one([0, 0, 0], I, h, [reach + 0.01, 0, 0], _rz(np.pi / 4), h)


def test_edge_edge_case_needs_a_cross_axis():
    # Two square bars crossing at right angles, each turned 45 degrees about its own long
    # axis (diamond sections of half-height 0.02 * sqrt(2)). No face axis separates them;
    # only the cross axis x_A x y_B = z does, once the gap exceeds 2 * 0.02 * sqrt(2).
    h = np.array([0.3, 0.02, 0.02])
    Ra = RotationMatrix.MakeXRotation(np.pi / 4).matrix()
    Rb = _rz(np.pi / 2) @ RotationMatrix.MakeXRotation(np.pi / 4).matrix()
    limit = 2 * 0.02 * np.sqrt(2)
    for dz, expected in ((limit - 0.002, True), (limit + 0.002, False)):
        assert _one([0, 0, 0], Ra, h, [0, 0, dz], Rb, h) is expected
        assert _drake_overlap([0, 0, 0], Ra, h, [0, 0, dz], Rb, h) is expected


def _drake_overlap(cA, RA, hA, cB, RB, hB) -> bool:
    """Drake's answer for one pair: a fresh plant with two free boxes (slow, test only)."""
    builder = DiagramBuilder()
    plant, sg = AddMultibodyPlantSceneGraph(builder, 0.0)
    bodies = []
    for i, h in enumerate((hA, hB)):
        b = plant.AddRigidBody(f"b{i}", SpatialInertia.SolidBoxWithMass(1, 1, 1, 1))
        plant.RegisterCollisionGeometry(b, RigidTransform(), Box(*(2 * np.asarray(h))), f"g{i}",
                                        ProximityProperties())
        bodies.append(b)
    plant.Finalize()
    diagram = builder.Build()
    ctx = diagram.CreateDefaultContext()
    pctx = plant.GetMyMutableContextFromRoot(ctx)
    for b, c, R in zip(bodies, (cA, cB), (RA, RB)):
        plant.SetFreeBodyPose(pctx, b, RigidTransform(RotationMatrix(np.asarray(R)), c))
    return sg.get_query_output_port().Eval(sg.GetMyContextFromRoot(ctx)).HasCollisions()


def _random_rotation(rng):
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    from pydrake.common.eigen_geometry import Quaternion

    return RotationMatrix(Quaternion(q)).matrix()


def test_random_pairs_match_drake():
    rng = np.random.default_rng(7)
    K = 120
    cA = rng.uniform(-0.1, 0.1, (K, 3))
    cB = rng.uniform(-0.1, 0.1, (K, 3))
    hA = rng.uniform(0.005, 0.08, (K, 3))
    hB = rng.uniform(0.005, 0.08, (K, 3))
    RA = np.array([_random_rotation(rng) for _ in range(K)])
    RB = np.array([_random_rotation(rng) for _ in range(K)])
    ours = obb_overlap(cA, RA, hA, cB, RB, hB)
    # One plant, reposed per pair: geometry sizes differ, so build per pair in batches.
    theirs = np.array([_drake_overlap(cA[k], RA[k], hA[k], cB[k], RB[k], hB[k])
                       for k in range(K)])
    assert 0.2 < ours.mean() < 0.8  # both outcomes are exercised
    np.testing.assert_array_equal(ours, theirs)


def test_rigid_set_overlap_against_bins():
    bins = station_bins(BinSpec())
    env = BoxSet.of(bin_boxes(bins))
    assert len(env) == 10 and len(env.rotation_groups()) == 2
    floor_top = bins[0].p_WB[2]
    c = np.array([bins[0].p_WB, bins[0].p_WB, bins[1].p_WB], float)
    c[0, 2] = floor_top + 0.011  # 1 mm above the floor: free
    c[1, 2] = floor_top + 0.009  # 1 mm into the floor
    c[2, 2] = floor_top + 0.5  # high above bin 1
    h = np.array([[0.01, 0.01, 0.01]])
    hit = rigid_set_overlap(c[:, None], np.tile(np.eye(3), (3, 1, 1)), h, env)
    np.testing.assert_array_equal(hit[:, 0], [False, True, False])


def test_rigid_set_overlap_matches_pairwise_test():
    # Random rigid sets of 3 boxes against random obstacles (two sharing a rotation).
    rng = np.random.default_rng(3)
    Rs = [_random_rotation(rng) for _ in range(3)]
    env = BoxSet.of([OrientedBox("a", rng.uniform(-0.1, 0.1, 3), Rs[0], rng.uniform(0.02, 0.1, 3)),
                     OrientedBox("b", rng.uniform(-0.1, 0.1, 3), Rs[0], rng.uniform(0.02, 0.1, 3)),
                     OrientedBox("c", rng.uniform(-0.1, 0.1, 3), Rs[1], rng.uniform(0.02, 0.1, 3))])
    M, B = 200, 3
    R = np.array([_random_rotation(rng) for _ in range(M)])
    half = rng.uniform(0.005, 0.05, (B, 3))
    c = rng.uniform(-0.25, 0.25, (M, B, 3))
    ours = rigid_set_overlap(c, R, half, env)
    ref = np.zeros((M, B), dtype=bool)
    for e in range(len(env)):  # the pairwise test, one obstacle at a time
        ref |= obb_overlap(c.reshape(-1, 3), np.repeat(R, B, axis=0), np.tile(half, (M, 1)),
                           np.tile(env.centers[e], (M * B, 1)),
                           np.tile(env.rotations[e], (M * B, 1, 1)),
                           np.tile(env.half[e], (M * B, 1))).reshape(M, B)
    assert 0.1 < ref.mean() < 0.9
    np.testing.assert_array_equal(ours, ref)


def test_oriented_box_validation():
    with pytest.raises(ScenarioError, match="size"):
        OrientedBox.from_pose("cam", np.eye(4), (0.1, -0.1, 0.1))
    bad = np.eye(4)
    bad[0, 0] = 2.0
    with pytest.raises(ScenarioError, match="rotation"):
        OrientedBox.from_pose("cam", bad, (0.1, 0.1, 0.1))
    with pytest.raises(ScenarioError, match="4x4"):
        OrientedBox.from_pose("cam", np.full((4, 4), np.nan), (0.1, 0.1, 0.1))
    box = OrientedBox.from_pose("cam", RigidTransform([0.1, 0.2, 0.3]), (0.1, 0.2, 0.3))
    np.testing.assert_allclose(box.center, [0.1, 0.2, 0.3])
    np.testing.assert_allclose(box.half, [0.05, 0.1, 0.15])
