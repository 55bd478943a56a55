"""Flat faces wider than the open hand: what a parallel-jaw hand can only pinch.

A cracker box lying flat shows a 158 x 207 mm face to the cameras; the WSG 50's pads
open to 101 mm. A hand looking down onto such a face can close only across its corner
or its edge, and such grasps held 3 times in 45 on the clutter benchmark's 10-object
piles of ycb and all (scenario seeds 0 and 1, at 7e2799c and 30e2803). The cloud is cut
into smooth planar patches: neighbours within FACE_RADIUS whose normals agree within
FACE_ANGLE and that lie within FACE_OFFSET of each other's tangent plane. A patch is
wide when its narrowest width, in its own plane, exceeds the hand's opening.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import ConvexHull, QhullError, cKDTree

# m: points this close are neighbours on a face (the cloud's voxels are 4-5 mm).
FACE_RADIUS = 0.008
# Neighbours on one face have normals within this angle of each other.
FACE_ANGLE = math.radians(10.0)
# m: and each lies within this of the other's tangent plane (a 3 cm radius bends 1 mm
# over FACE_RADIUS, so a can's side is one patch too, and stays narrow).
FACE_OFFSET = 0.002
# A patch with fewer points is too small to be wider than a hand (a 10 x 10 cm face at
# 5 mm holds about 400).
FACE_MIN_POINTS = 100


def wide_faces(xyz: np.ndarray, normals: np.ndarray, width: float) -> np.ndarray:
    """(N,) bool: which points of the cloud xyz (N, 3) m, unit normals (N, 3), lie on a
    smooth planar patch whose narrowest width in its own plane exceeds ``width`` m."""
    n = len(xyz)
    wide = np.zeros(n, dtype=bool)
    if n < FACE_MIN_POINTS:
        return wide
    i, j = cKDTree(xyz).query_pairs(FACE_RADIUS, output_type="ndarray").T
    d = xyz[j] - xyz[i]
    same = ((np.einsum("ij,ij->i", normals[i], normals[j]) >= math.cos(FACE_ANGLE))
            & (np.abs(np.einsum("ij,ij->i", normals[i], d)) <= FACE_OFFSET)
            & (np.abs(np.einsum("ij,ij->i", normals[j], d)) <= FACE_OFFSET))
    i, j = i[same], j[same]
    graph = coo_matrix((np.ones(len(i)), (i, j)), shape=(n, n))
    _, label = connected_components(graph, directed=False)
    sizes = np.bincount(label)
    for patch in np.flatnonzero(sizes >= FACE_MIN_POINTS):
        members = np.flatnonzero(label == patch)
        if narrowest_width(xyz[members]) > width:
            wide[members] = True
    return wide


def narrowest_width(points: np.ndarray) -> float:
    """m, the narrowest width of points (P, 3) projected onto their best-fit plane: the
    least, over the edges of their convex hull there, of the hull's extent normal to the
    edge (rotating calipers)."""
    centred = points - points.mean(axis=0)
    _, _, Vt = np.linalg.svd(centred, full_matrices=False)
    p2 = centred @ Vt[:2].T
    try:
        hull = p2[ConvexHull(p2).vertices]
    except QhullError:  # every point on a line: no width
        return 0.0
    edge = np.roll(hull, -1, axis=0) - hull
    normal = np.c_[-edge[:, 1], edge[:, 0]] / np.linalg.norm(edge, axis=1)[:, None]
    extent = hull @ normal.T  # (V, E): each vertex along each edge's normal
    return float(np.min(extent.max(axis=0) - extent.min(axis=0)))
