"""The cloud's spatial hash: cells hold every point once, bound their points, and the
near/pairs queries return exactly what a brute-force search over every point does."""

import numpy as np
import pytest

from binpick.errors import ScenarioError
from binpick.grasping.cells import CellIndex

SIZE = 0.01


@pytest.fixture(scope="module")
def cloud():
    rng = np.random.default_rng(3)
    xyz = rng.uniform([-0.1, -0.05, 0.0], [0.1, 0.05, 0.04], (2000, 3))
    normals = rng.normal(size=xyz.shape)
    return xyz, normals / np.linalg.norm(normals, axis=1, keepdims=True)


def test_every_point_is_in_one_cell_that_bounds_it(cloud):
    xyz, normals = cloud
    cells = CellIndex.build(xyz, normals, SIZE)
    assert np.array_equal(np.sort(cells.order), np.arange(len(xyz)))
    assert cells.count.sum() == len(xyz) and np.all(cells.count > 0)
    np.testing.assert_array_equal(cells.xyz, xyz[cells.order])
    np.testing.assert_array_equal(cells.normals, normals[cells.order])
    cell_of = np.repeat(np.arange(len(cells)), cells.count)
    # One voxel per cell: every point of a cell has the same integer voxel.
    ijk = np.floor((cells.xyz - xyz.min(axis=0)) / SIZE).astype(int)
    for axis in range(3):
        assert np.all(np.diff(ijk[:, axis])[np.diff(cell_of) == 0] == 0)
    # The centroid is the mean, and the radius bounds each point (float32 round-off only).
    mean = np.add.reduceat(cells.xyz, cells.start, axis=0) / cells.count[:, None]
    np.testing.assert_allclose(cells.p_WK.T, mean, atol=1e-7)
    dist = np.linalg.norm(cells.xyz - cells.p_WK.T[cell_of].astype(float), axis=1)
    assert np.all(dist <= cells.radii[cell_of] + 1e-6)
    assert cells.radius == pytest.approx(float(cells.radii.max()))
    assert cells.radius <= np.sqrt(3) * SIZE


def test_near_keeps_the_cells_whose_centroid_is_in_the_grown_box(cloud):
    cells = CellIndex.build(*cloud, SIZE)
    p_W = np.array([[0.02, 0.0, 0.01], [0.05, 0.01, 0.02]])
    reach = 0.015
    got = cells.near(p_W, reach)
    c = cells.p_WK.T
    inside = np.all((c >= p_W.min(axis=0) - reach - 1e-6) & (c <= p_W.max(axis=0) + reach + 1e-6),
                    axis=1)
    strictly = np.all((c >= p_W.min(axis=0) - reach + 1e-6)
                      & (c <= p_W.max(axis=0) + reach - 1e-6), axis=1)
    assert set(np.flatnonzero(strictly)) <= set(got) <= set(np.flatnonzero(inside))
    assert 0 < len(got) < len(cells)


def test_pairs_expand_selected_cells_into_their_points(cloud):
    cells = CellIndex.build(*cloud, SIZE)
    cols = np.arange(0, len(cells), 3)  # a subset of the cells
    rows = np.array([4, 7, 9])  # query ids, not 0..R-1
    mask = np.random.default_rng(0).random((len(rows), len(cols))) < 0.3
    qi, pi = cells.pairs(mask, rows, cols)
    assert np.all(np.diff(qi) >= 0)  # sorted by query
    expected = set()
    for r, q in enumerate(rows):
        for cell in cols[mask[r]]:
            start = cells.start[cell]
            expected |= {(q, p) for p in range(start, start + cells.count[cell])}
    assert set(zip(qi.tolist(), pi.tolist())) == expected and len(qi) == len(expected)


def test_empty_and_kilometre_clouds():
    empty = CellIndex.build(np.zeros((0, 3)), np.zeros((0, 3)), SIZE)
    assert len(empty) == 0 and empty.radius == 0.0
    assert empty.near(np.zeros((1, 3)), 1.0).size == 0
    qi, pi = empty.pairs(np.zeros((2, 0), bool), np.arange(2), np.zeros(0, int))
    assert qi.size == pi.size == 0
    far = np.array([[0.0, 0.0, 0.0], [1e9, 1e9, 1e9]])
    with pytest.raises(ScenarioError, match="workspace"):
        CellIndex.build(far, np.tile([0.0, 0.0, 1.0], (2, 1)), SIZE)
