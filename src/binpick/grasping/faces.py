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
    return wide_face_labels(xyz, normals, width) >= 0


def wide_face_labels(xyz: np.ndarray, normals: np.ndarray, width: float) -> np.ndarray:
    """(N,) int: each point's wide face (``wide_faces``), numbered from 0, or -1."""
    n = len(xyz)
    wide = np.full(n, -1)
    if n < FACE_MIN_POINTS:
        return wide
    # An unbalanced tree builds faster and finds the same pairs.
    pairs = cKDTree(xyz, balanced_tree=False, compact_nodes=False).query_pairs(
        FACE_RADIUS, output_type="ndarray")
    i, j = np.ascontiguousarray(pairs[:, 0]), np.ascontiguousarray(pairs[:, 1])
    # One contiguous row per coordinate: gathers of rows of (N, 3) cost twice as much.
    p, nrm = np.ascontiguousarray(xyz.T), np.ascontiguousarray(normals.T)
    cos = np.zeros(len(i))
    off_i = np.zeros(len(i))
    off_j = np.zeros(len(i))
    for k in range(3):  # the three coordinates, each over every pair at once
        ni, nj = nrm[k].take(i), nrm[k].take(j)
        d = p[k].take(j) - p[k].take(i)
        cos += ni * nj
        off_i += ni * d
        off_j += nj * d
    same = ((cos >= math.cos(FACE_ANGLE)) & (np.abs(off_i) <= FACE_OFFSET)
            & (np.abs(off_j) <= FACE_OFFSET))
    i, j = i[same], j[same]
    graph = coo_matrix((np.ones(len(i)), (i, j)), shape=(n, n))
    _, label = connected_components(graph, directed=False)
    sizes = np.bincount(label)
    big = np.flatnonzero(sizes >= FACE_MIN_POINTS)
    if not len(big):
        return wide
    # Each big patch's members, grouped by one sort instead of a scan of the cloud each.
    order = np.argsort(label, kind="stable")
    starts = np.concatenate(([0], np.cumsum(sizes)))
    found = 0
    for patch in big.tolist():
        members = order[starts[patch]:starts[patch + 1]]
        if narrowest_width(xyz[members], above=width) > width:
            wide[members] = found
            found += 1
    return wide


def narrowest_width(points: np.ndarray, above: float = -math.inf) -> float:
    """m, the narrowest width of points (P, 3) projected onto their best-fit plane: the
    least, over the edges of their convex hull there, of the hull's extent normal to the
    edge (rotating calipers).

    above: only whether the width exceeds this matters; a patch whose extent along its
    second principal axis is no more (the width is at most that extent) returns that
    extent without its hull.
    """
    centred = points - points.mean(axis=0)
    _, _, Vt = np.linalg.svd(centred, full_matrices=False)
    p2 = centred @ Vt[:2].T
    minor = float(np.ptp(p2[:, 1]))
    if minor <= above:
        return minor
    try:
        hull = p2[ConvexHull(p2).vertices]
    except QhullError:  # every point on a line: no width
        return 0.0
    edge = np.roll(hull, -1, axis=0) - hull
    normal = np.c_[-edge[:, 1], edge[:, 0]] / np.linalg.norm(edge, axis=1)[:, None]
    extent = hull @ normal.T  # (V, E): each vertex along each edge's normal
    return float(np.min(extent.max(axis=0) - extent.min(axis=0)))
