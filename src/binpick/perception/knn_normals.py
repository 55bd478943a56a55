"""Normals from the k nearest neighbours in 3D: a least-squares plane per point
(scipy cKDTree, then one batched 3x3 eigen-solve for all points)."""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from binpick.errors import ScenarioError
from binpick.perception.eigen3 import sym3_eigen_smallest
from binpick.perception.normals import MIN_NEIGHBOURS, NormalEstimate, oriented_estimate
from binpick.perception.scratch import CHUNK, chunks


def pca_normals(p: np.ndarray, p_camera: np.ndarray, k: int = 30,
                radius: float = np.inf, workers: int = -1) -> NormalEstimate:
    """Normals of points ``p`` (N, 3) from their ``k`` nearest neighbours within ``radius``.

    p_camera: (3,) the camera position in the same frame; normals face it.
    The neighbourhood includes the point itself.
    """
    p = np.asarray(p, dtype=np.float64).reshape(-1, 3)
    n_pts = len(p)
    if k < MIN_NEIGHBOURS:
        raise ScenarioError(f"k={k}; expected at least {MIN_NEIGHBOURS} neighbours")
    if n_pts == 0:
        return NormalEstimate.empty()
    origin = p.mean(axis=0)
    q = p - origin  # centred, so the covariance sums lose no precision
    k_eff = min(k, n_pts)
    tree = cKDTree(q, balanced_tree=False, compact_nodes=False)
    dist, idx = tree.query(q, k=k_eff, distance_upper_bound=radius, workers=workers)
    dist, idx = dist.reshape(n_pts, k_eff), idx.reshape(n_pts, k_eff)
    cov = np.empty((n_pts, 6))
    count = np.empty(n_pts)
    qx, qy, qz = (np.append(q[:, i], 0.0) for i in range(3))  # index n_pts: "no neighbour"
    for sl in chunks(n_pts, max(CHUNK // k_eff, 64)):
        w = np.isfinite(dist[sl])
        nb = idx[sl]
        c = w.sum(axis=1)
        x, y, z = qx[nb], qy[nb], qz[nb]
        mx, my, mz = (v.sum(axis=1) / np.maximum(c, 1) for v in (x, y, z))
        x, y, z = (x - mx[:, None]) * w, (y - my[:, None]) * w, (z - mz[:, None]) * w
        cov[sl] = np.stack([(x * x).sum(1), (x * y).sum(1), (x * z).sum(1), (y * y).sum(1),
                            (y * z).sum(1), (z * z).sum(1)], axis=1) / np.maximum(c, 1)[:, None]
        count[sl] = c
    eig, n = sym3_eigen_smallest(cov)
    toward = np.asarray(p_camera, float) - p
    return oriented_estimate(eig, n, count >= MIN_NEIGHBOURS, toward)
