"""Analytic ray casting against library objects, vectorised over rays.

``first_hit(spec, X_WO, p_W, d_W)`` returns where each ray first enters the
object's collision geometry (the union of its shapes, each cast by its kind's
``Shape.ray_cast``) and the outward surface normal there, all in W. Misses
have t = inf.
"""

from __future__ import annotations

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw

from binpick.errors import ScenarioError
from binpick.models.objects import ObjectSpec


def first_hit(spec: ObjectSpec, X_WO, p_W, d_W):
    """Where rays (origins p_W (R, 3), unit directions d_W (R, 3), in W) enter the object.

    Returns t (R,) m (inf for a miss), the entry points (R, 3) and outward unit
    normals (R, 3) in W (nan for a miss).
    """
    X = np.asarray(X_WO, float)
    if X.shape != (4, 4):
        raise ScenarioError(f"X_WO has shape {X.shape}; expected (4, 4)")
    p_W, d_W = np.atleast_2d(p_W).astype(float), np.atleast_2d(d_W).astype(float)
    norms = np.linalg.norm(d_W, axis=1)
    if not np.allclose(norms, 1.0, atol=1e-9):
        worst = norms[np.argmax(np.abs(norms - 1.0))]
        raise ScenarioError(f"ray direction of length {worst:.6g}; expected unit vectors in d_W")
    best_t = np.full(len(p_W), np.inf)
    best_n = np.full((len(p_W), 3), np.nan)
    for shape in spec.collision:  # a handful of shapes per object; rays are vectorised
        X_OS = RigidTransform(RollPitchYaw(*shape.rpy_OS), np.array(shape.p_OS)).GetAsMatrix4()
        X_WS = X @ X_OS
        R, p = X_WS[:3, :3], X_WS[:3, 3]
        t, n_S = shape.ray_cast((p_W - p) @ R, d_W @ R)
        better = t < best_t
        n_S = np.where(better[:, None], n_S, 0.0)
        best_t = np.where(better, t, best_t)
        best_n = np.where(better[:, None], n_S @ R.T, best_n)
    found = np.isfinite(best_t)
    hit_W = np.where(found[:, None], p_W + np.where(found, best_t, 0.0)[:, None] * d_W, np.nan)
    return best_t, hit_W, best_n
