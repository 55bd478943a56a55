"""Crop, merge and voxel down-sampling."""

import numpy as np
import pytest

from binpick.errors import ScenarioError
from binpick.perception.cloud import ProcessedCloud
from binpick.perception.crop import crop_mask
from binpick.perception.downsample import merge, voxel_downsample, voxel_index


def _cloud(n, rng, camera=0, scale=0.1):
    xyz = rng.uniform(-scale, scale, (n, 3))
    normals = rng.normal(size=(n, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    return ProcessedCloud(xyz, normals, rng.uniform(0, 0.3, n), np.full(n, camera))


def test_crop_keeps_only_points_inside_the_box():
    rng = np.random.default_rng(0)
    p = rng.uniform(-1, 1, (5000, 3))
    lo, hi = np.array([-0.2, -0.5, 0.0]), np.array([0.3, 0.1, 0.4])
    keep = crop_mask(p, lo, hi)
    inside = np.all((p >= lo) & (p <= hi), axis=1)
    np.testing.assert_array_equal(keep, inside)
    assert 0 < keep.sum() < len(p)
    assert crop_mask(np.zeros((0, 3)), lo, hi).shape == (0,)
    with pytest.raises(ScenarioError, match="lower <= upper"):
        crop_mask(p, hi, lo)


def test_merge_preserves_point_count_and_cameras():
    rng = np.random.default_rng(1)
    clouds = [_cloud(n, rng, camera=i) for i, n in enumerate((10, 0, 37, 5))]
    merged = merge(clouds)
    assert len(merged) == 52
    np.testing.assert_array_equal(np.bincount(merged.camera), [10, 0, 37, 5])
    assert merge([]).status == "no_depth" and merge([]).empty


@pytest.mark.parametrize("voxel", [0.005, 0.02])
def test_downsample_one_point_per_voxel_at_the_centroid(voxel):
    rng = np.random.default_rng(2)
    cloud = merge([_cloud(4000, rng, 0), _cloud(3000, rng, 1)])
    out = voxel_downsample(cloud, voxel)
    cells_in = np.floor(cloud.xyz / voxel).astype(int)
    cells_out = np.floor(out.xyz / voxel).astype(int)
    # Each output point lies in a distinct occupied voxel; every occupied voxel has one.
    assert len(np.unique(cells_out, axis=0)) == len(out) == len(np.unique(cells_in, axis=0))
    # ... and it is the centroid of that voxel's points.
    _, inv = np.unique(cells_in, axis=0, return_inverse=True)
    _, inv_out = np.unique(cells_out, axis=0, return_inverse=True)
    inv, inv_out = inv.reshape(-1), inv_out.reshape(-1)
    for cell in rng.choice(len(out), 20, replace=False):
        members = cloud.xyz[inv == cell]
        np.testing.assert_allclose(out.xyz[np.flatnonzero(inv_out == cell)[0]],
                                   members.mean(axis=0), atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(out.normals, axis=1), 1.0)
    assert set(np.unique(out.camera)) <= {0, 1}


def test_dense_and_sorted_voxel_paths_agree():
    rng = np.random.default_rng(3)
    near = rng.uniform(0, 0.05, (500, 3))
    far = np.vstack([near, [[100.0, 100.0, 100.0]]])  # forces the sparse (sort) path
    ids_near, m_near = voxel_index(near, 0.005)
    ids_far, m_far = voxel_index(far, 0.005)
    assert m_far == m_near + 1
    # Same grouping of the shared points.
    pairs = set(zip(ids_near.tolist(), ids_far[:-1].tolist()))
    assert len(pairs) == m_near
    with pytest.raises(ScenarioError, match="voxel_size"):
        voxel_index(near, 0.0)


def test_downsample_of_an_empty_cloud_is_empty():
    out = voxel_downsample(ProcessedCloud.empty_cloud("empty_crop"), 0.005)
    assert out.empty and out.status == "empty_crop"
