"""Meshcat drawing for contact mechanics: friction cones, wrench-cone projections
and contact forces."""

from __future__ import annotations

import numpy as np
from pydrake.geometry import Rgba


def draw_cone(meshcat, path: str, apex, directions, length: float = 0.05,
              rgba=(0.2, 0.6, 1.0, 0.5)) -> None:
    """A polyhedral cone as a triangle fan from ``apex`` (3,) along ``directions`` (m, 3)."""
    d = np.asarray(directions, float)
    d = length * d / np.linalg.norm(d, axis=1, keepdims=True)
    m = len(d)
    vertices = np.vstack([np.asarray(apex, float)[None], apex + d])
    faces = np.array([[0, 1 + k, 1 + (k + 1) % m] for k in range(m)])
    meshcat.SetTriangleMesh(path, vertices.T, faces.T, Rgba(*rgba))


def draw_arrows(meshcat, path: str, starts, vectors, scale: float = 1.0,
                rgba=(1.0, 0.2, 0.2, 1.0), width: float = 3.0) -> None:
    """Line segments from ``starts`` (k, 3) along ``scale * vectors`` (k, 3)."""
    s = np.atleast_2d(np.asarray(starts, float))
    e = s + scale * np.atleast_2d(np.asarray(vectors, float))
    meshcat.SetLineSegments(path, s.T, e.T, width, Rgba(*rgba))
