"""Normals and curvature, two ways, both vectorised: the shared result type.

(a) ``pca_normals``: the least-squares plane through each point's k nearest
    neighbours in 3D (scipy cKDTree), one batched closed-form 3x3
    eigen-decomposition for all points.
(b) ``image_normals`` (and its camera-frame form ``depth_image_normals``): the
    same plane fit over a window of neighbouring pixels of an organised point
    image, with no neighbour search. The ten window sums (count, first and
    second moments) come from separable box filters computed by shifted adds
    in row blocks that stay in cache; the few windows that straddle a depth
    discontinuity are redone with neighbours across the jump left out. With a
    ``ball``, only the window's pixels within that 3D distance of the centre
    count (a radius search's neighbours, without the search), and windows
    that may reach outside it are redone pixel by pixel too.

Both return unit normals pointing toward the camera and the curvature
lambda_min / (lambda_0 + lambda_1 + lambda_2) of the local covariance
(0 for a plane, 1/3 for an isotropic blob), from one eigen-solve per point.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# Fewer neighbours than this cannot define a plane.
MIN_NEIGHBOURS = 3


@dataclass(frozen=True)
class NormalEstimate:
    """normals: (N, 3) unit, toward the camera; curvature: (N,); ok: (N,) bool, enough
    neighbours for a plane (normals and curvature are NaN where not ok).
    eigenvalues: (N, 3) ascending, m^2, of the neighbourhood covariance."""

    normals: np.ndarray
    curvature: np.ndarray
    ok: np.ndarray
    eigenvalues: np.ndarray

    @classmethod
    def empty(cls) -> NormalEstimate:
        return cls(np.zeros((0, 3)), np.zeros(0), np.zeros(0, bool), np.zeros((0, 3)))


def oriented_estimate(eig: np.ndarray, n: np.ndarray, ok: np.ndarray,
                      toward: np.ndarray) -> NormalEstimate:
    """Flip each normal to face ``toward`` (N, 3) (the camera, from the point) and mask."""
    flip = np.einsum("ij,ij->i", n, toward) < 0
    n = np.where(flip[:, None], -n, n)
    total = eig.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        curvature = np.where(total > 0, np.maximum(eig[:, 0], 0.0) / total, 0.0)
    n[~ok] = np.nan
    curvature[~ok] = np.nan
    return NormalEstimate(n, curvature, ok, eig)
