"""Meshes made in the tests (trimesh): closed parts, an L-shaped prism, an open box."""

import numpy as np


def prism(polygon, height: float):
    """A closed prism over a simple polygon (K, 2), triangulated as a fan from vertex 0
    (the polygon must be star-shaped from it)."""
    import trimesh

    P = np.asarray(polygon, float)
    n = len(P)
    V = np.r_[np.c_[P, np.zeros(n)], np.c_[P, np.full(n, height)]]
    faces = []
    for i in range(1, n - 1):
        faces += [(0, i + 1, i), (n, n + i, n + i + 1)]
    for i in range(n):
        j = (i + 1) % n
        faces += [(i, j, j + n), (i, j + n, i + n)]
    mesh = trimesh.Trimesh(V, np.array(faces), process=True)
    mesh.fix_normals()
    return mesh


def l_prism(arm: float = 0.1, width: float = 0.03, height: float = 0.04):
    """An L: two arms ``arm`` long and ``width`` wide, from the reflex corner's fan."""
    a, w = arm, width
    return prism([(w, w), (w, a), (0, a), (0, 0), (a, 0), (a, w)], height)
