"""Analytic ray casting against library objects (boxes, spheres, cylinders, capsules,
ellipsoids), vectorised over rays.

``first_hit(spec, X_WO, p_W, d_W)`` returns where each ray first enters the
object's collision geometry (the union of its shapes) and the outward
surface normal there, all in W. Misses have t = inf.
"""

from __future__ import annotations

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw

from binpick.errors import ScenarioError
from binpick.models.objects import ObjectSpec, Shape

_EPS = 1e-12


def _sphere(o, d, r):
    b = np.einsum("ij,ij->i", o, d)
    c = np.einsum("ij,ij->i", o, o) - r * r
    disc = b * b - c
    hit = disc >= 0
    t = np.where(hit, -b - np.sqrt(np.maximum(disc, 0.0)), np.inf)
    n = (o + np.where(hit, t, 0.0)[:, None] * d) / r
    return _outside_only(t, hit, n, c <= 0)


def _outside_only(t, hit, n, start_inside):
    """A ray starting inside a shape reports no entry (callers start rays outside)."""
    ok = hit & ~start_inside & (t >= 0)
    return np.where(ok, t, np.inf), n


def _box(o, d, half):
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / np.where(np.abs(d) < _EPS, _EPS, d)
        t1, t2 = (-half - o) * inv, (half - o) * inv
    near, far = np.minimum(t1, t2), np.maximum(t1, t2)
    axis = np.argmax(near, axis=1)
    t_near, t_far = near.max(axis=1), far.min(axis=1)
    hit = t_near <= t_far
    n = np.zeros_like(o)
    rows = np.arange(len(o))
    n[rows, axis] = -np.sign(d[rows, axis])
    inside = np.all(np.abs(o) <= half, axis=1)
    return _outside_only(t_near, hit, n, inside)


def _cylinder(o, d, r, length):
    h = 0.5 * length
    a = d[:, 0] ** 2 + d[:, 1] ** 2
    b = o[:, 0] * d[:, 0] + o[:, 1] * d[:, 1]
    c = o[:, 0] ** 2 + o[:, 1] ** 2 - r * r
    disc = b * b - a * c
    parallel = a < _EPS
    sq = np.sqrt(np.maximum(disc, 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        ts0 = np.where(parallel, np.where(c <= 0, -np.inf, np.inf), (-b - sq) / a)
        ts1 = np.where(parallel, np.where(c <= 0, np.inf, -np.inf), (-b + sq) / a)
        dz = np.where(np.abs(d[:, 2]) < _EPS, _EPS, d[:, 2])
        tz1, tz2 = (-h - o[:, 2]) / dz, (h - o[:, 2]) / dz
    ts0 = np.where(~parallel & (disc < 0), np.inf, ts0)
    tz0, tz_1 = np.minimum(tz1, tz2), np.maximum(tz1, tz2)
    t_near, t_far = np.maximum(ts0, tz0), np.minimum(ts1, tz_1)
    hit = t_near <= t_far
    p = o + np.where(np.isfinite(t_near), t_near, 0.0)[:, None] * d
    side = ts0 >= tz0
    n = np.where(side[:, None], np.column_stack([p[:, 0] / r, p[:, 1] / r, np.zeros(len(p))]),
                 np.column_stack([np.zeros((len(p), 2)), -np.sign(dz)]))
    inside = (c <= 0) & (np.abs(o[:, 2]) <= h)
    return _outside_only(t_near, hit, n, inside)


def _ellipsoid(o, d, abc):
    abc = np.asarray(abc)
    os_, ds = o / abc, d / abc
    a = np.einsum("ij,ij->i", ds, ds)
    b = np.einsum("ij,ij->i", os_, ds)
    c = np.einsum("ij,ij->i", os_, os_) - 1.0
    disc = b * b - a * c
    hit = disc >= 0
    t = np.where(hit, (-b - np.sqrt(np.maximum(disc, 0.0))) / a, np.inf)
    g = (o + np.where(np.isfinite(t), t, 0.0)[:, None] * d) / abc**2
    n = g / np.maximum(np.linalg.norm(g, axis=1, keepdims=True), _EPS)
    return _outside_only(t, hit, n, c <= 0)


def _capsule(o, d, r, length):
    # The union of a finite cylinder and two end spheres; the union's entry is the earliest.
    cands = [_cylinder(o, d, r, length)]
    for z in (-0.5 * length, 0.5 * length):
        t, n = _sphere(o - [0.0, 0.0, z], d, r)
        cands.append((t, n))
    ts = np.stack([c[0] for c in cands])
    k = np.argmin(ts, axis=0)
    ns = np.stack([c[1] for c in cands])
    return ts[k, np.arange(len(o))], ns[k, np.arange(len(o))]


def shape_hit(shape: Shape, o_S: np.ndarray, d_S: np.ndarray):
    """(R,), (R, 3): entry distance and outward unit normal, rays and normals in S."""
    s = shape.size
    if shape.kind == "sphere":
        return _sphere(o_S, d_S, s[0])
    if shape.kind == "box":
        return _box(o_S, d_S, 0.5 * np.asarray(s))
    if shape.kind == "cylinder":
        return _cylinder(o_S, d_S, s[0], s[1])
    if shape.kind == "capsule":
        return _capsule(o_S, d_S, s[0], s[1])
    return _ellipsoid(o_S, d_S, s)


def first_hit(spec: ObjectSpec, X_WO, p_W, d_W):
    """Where rays (origins p_W (R, 3), unit directions d_W (R, 3), in W) enter the object.

    Returns t (R,) m (inf for a miss), the entry points (R, 3) and outward unit
    normals (R, 3) in W (nan for a miss).
    """
    X = np.asarray(X_WO, float)
    if X.shape != (4, 4):
        raise ScenarioError(f"X_WO has shape {X.shape}; expected (4, 4)")
    p_W, d_W = np.atleast_2d(p_W).astype(float), np.atleast_2d(d_W).astype(float)
    if not np.allclose(np.linalg.norm(d_W, axis=1), 1.0, atol=1e-9):
        raise ScenarioError("ray directions must be unit vectors")
    best_t = np.full(len(p_W), np.inf)
    best_n = np.full((len(p_W), 3), np.nan)
    for shape in spec.collision:  # a handful of shapes per object; rays are vectorised
        X_OS = RigidTransform(RollPitchYaw(*shape.rpy_OS), np.array(shape.p_OS)).GetAsMatrix4()
        X_WS = X @ X_OS
        R, p = X_WS[:3, :3], X_WS[:3, 3]
        t, n_S = shape_hit(shape, (p_W - p) @ R, d_W @ R)
        better = t < best_t
        n_S = np.where(better[:, None], n_S, 0.0)
        best_t = np.where(better, t, best_t)
        best_n = np.where(better[:, None], n_S @ R.T, best_n)
    found = np.isfinite(best_t)
    hit_W = np.where(found[:, None], p_W + np.where(found, best_t, 0.0)[:, None] * d_W, np.nan)
    return best_t, hit_W, best_n
