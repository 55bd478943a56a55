"""A spatial hash of a cloud: points grouped by voxel cell, each cell a centroid and a radius.

A query that would pair Q query frames with every point instead tests the
cells first: a cell whose centroid K is farther than its radius from a region
holds no point in it. ``near`` keeps the cells around a set of query points;
``pairs`` expands the (query, cell) hits of a mask into (query, point) pairs,
whose exact tests then run on those points only. Point K of a frame name
(p_WK) is a cell's centroid.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from binpick.errors import ScenarioError


@dataclass(frozen=True)
class CellIndex:
    """A cloud's points grouped by voxel cell.

    order: (N,) point indices sorted by cell; start, count: (C,) each cell's slice of
    ``order``; p_WK: (3, C) float32 cell centroids in W, one column per cell; radius: m,
    the largest distance of a point from its cell's centroid; radii: (C,) float32, that
    distance per cell; xyz_T, normals_T: (3, N) the points (m, in W) and normals in
    ``order``, one contiguous row per coordinate (the pair queries gather from these: a
    row gather reads and writes contiguous memory); ``xyz`` and ``normals`` are their
    (N, 3) views.
    """

    order: np.ndarray
    start: np.ndarray
    count: np.ndarray
    p_WK: np.ndarray
    radius: float
    radii: np.ndarray
    xyz_T: np.ndarray
    normals_T: np.ndarray

    @classmethod
    def build(cls, xyz: np.ndarray, normals: np.ndarray, size: float) -> CellIndex:
        """Group points xyz (N, 3) (m, in W) and their normals into cells of edge ``size`` m.

        Raises ScenarioError when the cloud spans too many cells for an int64 key.
        """
        if len(xyz) == 0:
            z = np.zeros(0, dtype=np.int64)
            return cls(z, z, z, np.zeros((3, 0), np.float32), 0.0, np.zeros(0, np.float32),
                       np.zeros((3, 0)), np.zeros((3, 0)))
        ijk = np.floor((xyz - xyz.min(axis=0)) / size).astype(np.int64)
        dims = ijk.max(axis=0) + 1
        if float(np.prod(dims.astype(float))) >= 2.0**62:
            raise ScenarioError(f"the cloud spans {dims.tolist()} cells of {size} m; expected a "
                                "cloud of one workspace (metres, not kilometres)")
        key = (ijk[:, 0] * dims[1] + ijk[:, 1]) * dims[2] + ijk[:, 2]
        order = np.argsort(key, kind="stable")
        _, start, count = np.unique(key[order], return_index=True, return_counts=True)
        p_WK = np.add.reduceat(xyz[order], start, axis=0) / count[:, None]
        cell_of = np.repeat(np.arange(len(start)), count)
        dist = np.linalg.norm(xyz[order] - p_WK[cell_of], axis=1)
        radii = np.maximum.reduceat(dist, start)
        return cls(order, start, count, np.ascontiguousarray(p_WK.T, dtype=np.float32),
                   float(radii.max()), radii.astype(np.float32),
                   np.ascontiguousarray(xyz[order].T), np.ascontiguousarray(normals[order].T))

    @property
    def xyz(self) -> np.ndarray:
        """(N, 3) the points in ``order`` (a view of ``xyz_T``)."""
        return self.xyz_T.T

    @property
    def normals(self) -> np.ndarray:
        """(N, 3) the normals in ``order`` (a view of ``normals_T``)."""
        return self.normals_T.T

    def __len__(self) -> int:
        return len(self.start)

    def near(self, p_W: np.ndarray, reach: float) -> np.ndarray:
        """Indices of the cells whose centroid lies in the axis-aligned box around points
        p_W (Q, 3) (m, in W), grown by ``reach`` m."""
        lo = (p_W.min(axis=0) - reach).astype(np.float32)[:, None]
        hi = (p_W.max(axis=0) + reach).astype(np.float32)[:, None]
        return np.flatnonzero(np.all((self.p_WK >= lo) & (self.p_WK <= hi), axis=0))

    def pairs(self, mask: np.ndarray, rows: np.ndarray, cols: np.ndarray):
        """(query, point) index pairs for the cells selected in ``mask`` (R, S).

        rows: (R,) the query index of each mask row; cols: (S,) the cell of each column.
        Pairs come sorted by query; point indices index the cell-sorted ``xyz``, so
        gathers read contiguous runs.
        """
        r, col = np.nonzero(mask)
        cell = cols[col]
        n_per = self.count[cell]
        qi = np.repeat(rows[r], n_per)
        pi = np.repeat(self.start[cell] - np.cumsum(n_per) + n_per, n_per) + np.arange(len(qi))
        return qi, pi

    def gather_xyz(self, pi: np.ndarray) -> np.ndarray:
        """(3, P) the points ``pi`` (indices of the cell-sorted ``xyz``), one row per
        coordinate."""
        return np.take(self.xyz_T, pi, axis=1)

    def gather_normals(self, pi: np.ndarray) -> np.ndarray:
        """(3, P) the normals of the points ``pi``, one row per coordinate."""
        return np.take(self.normals_T, pi, axis=1)
