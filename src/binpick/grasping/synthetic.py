"""Synthetic clouds with analytic normals, sampled from object geometry.

``sample_scene_cloud(state, rng, n)`` stands in for the camera pipeline
(binpick.perception) in ``binpick grasp`` until that lands: the lead will switch
the command to the rendered, processed cloud. Points are drawn on the
collision shapes' surfaces (posed by the SceneState's X_WO), with outward unit
normals from the analytic surface; points facing down (which no camera above
the bin sees), below the bin floor, or inside another shape are dropped.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.spatial import cKDTree

from binpick.errors import ScenarioError
from binpick.models.bins import station_bins
from binpick.models.shapes import Shape
from binpick.perception.cloud import CloudStatus, ProcessedCloud

# Points whose outward normal has n_z below this face the bin floor: no camera sees them.
HIDDEN_NORMAL_Z = -0.3
# Neighbours used for the surface-variation curvature (perception's definition).
CURVATURE_NEIGHBOURS = 16
# m: a point counts as inside another shape only this far in, so touching shapes keep theirs.
INSIDE_MARGIN = 1e-6


def _rotation_rpy(rpy) -> np.ndarray:
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def shape_pose(shape: Shape, X_WO: np.ndarray) -> np.ndarray:
    """(4, 4) X_WS of ``shape`` on an object posed at X_WO (4, 4)."""
    X_OS = np.eye(4)
    X_OS[:3, :3] = _rotation_rpy(shape.rpy_OS)
    X_OS[:3, 3] = shape.p_OS
    return np.asarray(X_WO, float) @ X_OS


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def surface_variation(xyz: np.ndarray, k: int = CURVATURE_NEIGHBOURS) -> np.ndarray:
    """(N,) lambda_min / sum(lambda) of each point's k-neighbour covariance (0 = flat)."""
    if len(xyz) < 3:
        return np.zeros(len(xyz))
    k = min(k, len(xyz))
    _, idx = cKDTree(xyz).query(xyz, k=k)
    nb = xyz[idx] - xyz[idx].mean(axis=1, keepdims=True)
    lam = np.maximum(np.linalg.eigvalsh(np.einsum("nki,nkj->nij", nb, nb)), 0.0)  # round-off
    return lam[:, 0] / np.maximum(lam.sum(axis=1), 1e-30)


def sample_shapes_cloud(shapes_W: Sequence[tuple[Shape, np.ndarray]], rng: np.random.Generator,
                        n: int, *, floor_z: float | None = None,
                        hide_downward: bool = True) -> ProcessedCloud:
    """A ProcessedCloud of about ``n`` points on shapes posed in W.

    shapes_W: (shape, X_WS (4, 4)) pairs. Points are allotted by surface area;
    hidden points (facing down when ``hide_downward``, below ``floor_z`` m, or
    inside another shape) are dropped, so the cloud may hold fewer than n.
    """
    if n < 0:
        raise ScenarioError(f"n={n}; expected a number of points >= 0")
    if not shapes_W or n == 0:
        return ProcessedCloud.empty_cloud(CloudStatus.EMPTY)
    areas = np.array([s.surface_area for s, _ in shapes_W])
    counts = rng.multinomial(n, areas / areas.sum())
    pts, nrm, owner = [], [], []
    for i, ((shape, X_WS), c) in enumerate(zip(shapes_W, counts)):  # loop over shapes
        p_S, n_S = shape.sample_surface(int(c), rng)
        X = np.asarray(X_WS, float)
        pts.append(p_S @ X[:3, :3].T + X[:3, 3])
        nrm.append(n_S @ X[:3, :3].T)
        owner.append(np.full(len(p_S), i))
    xyz, normals, owner = np.concatenate(pts), np.concatenate(nrm), np.concatenate(owner)
    keep = np.ones(len(xyz), dtype=bool)
    if hide_downward:
        keep &= normals[:, 2] >= HIDDEN_NORMAL_Z
    if floor_z is not None:
        keep &= xyz[:, 2] >= floor_z
    for i, (shape, X_WS) in enumerate(shapes_W):
        X = np.asarray(X_WS, float)
        p_S = (xyz - X[:3, 3]) @ X[:3, :3]
        keep &= ~(shape.contains(p_S, INSIDE_MARGIN, strict=True) & (owner != i))
    xyz, normals = xyz[keep], _unit(normals[keep])
    if len(xyz) == 0:
        return ProcessedCloud.empty_cloud(CloudStatus.EMPTY)
    return ProcessedCloud(xyz, normals, surface_variation(xyz))


def scene_shapes(state) -> list[tuple[Shape, np.ndarray]]:
    """(shape, X_WS) of every collision shape of a SceneState's objects."""
    return [(shape, shape_pose(shape, X_WO))
            for spec, X_WO in zip(state.objects, state.X_WO) for shape in spec.collision]


def sample_scene_cloud(state, rng: np.random.Generator, n: int = 5000) -> ProcessedCloud:
    """A synthetic cloud of a SceneState's objects: a stand-in for the camera pipeline.

    Uses the receiving bin's floor (scene.bin_index) to drop points below it.
    """
    bin_ = station_bins(state.scenario.scene.bin)[state.scenario.scene.bin_index]
    return sample_shapes_cloud(scene_shapes(state), rng, n, floor_z=bin_.p_WB[2])


def _pose(yaw: float, p, tilt_x: float = 0.0) -> np.ndarray:
    X = np.eye(4)
    X[:3, :3] = _rotation_rpy((0.0, 0.0, yaw)) @ _rotation_rpy((tilt_x, 0.0, 0.0))
    X[:3, 3] = p
    return X


def demo_pile(bin_, rng: np.random.Generator) -> list[tuple[Shape, np.ndarray]]:
    """Five objects resting apart on ``bin_``'s floor (a BinGeometry): (shape, X_WS) pairs.

    A 3 x 2 grid of cells inside the bin holds a foam-brick box, a soup can on
    its side, a sphere, a flat cracker-style box, an upright can and a gelatin
    box, each jittered and turned at random. Used by tests and the benchmark
    when no physics scene is at hand.
    """
    ix, iy, _ = bin_.spec.inner_size
    shapes = [
        (Shape("box", (0.075, 0.05, 0.05)), 0.0),
        (Shape("cylinder", (0.032, 0.10)), np.pi / 2),  # lying on its side
        (Shape("sphere", (0.035,)), 0.0),
        (Shape("box", (0.158, 0.0658, 0.04)), 0.0),
        (Shape("cylinder", (0.03, 0.09)), 0.0),
        (Shape("box", (0.083, 0.067, 0.024)), 0.0),
    ]
    cells = [(cx, cy) for cx in (-1, 1) for cy in (-1, 0, 1)]
    X_WB = bin_.X_WB.GetAsMatrix4()
    out = []
    for (shape, tilt), (cx, cy) in zip(shapes, cells):
        half_h = shape.half_extents[1 if tilt else 2]  # the tilt turns S's y axis up
        jitter = rng.uniform(-0.01, 0.01, 2)
        p_B = (cx * ix / 4 + jitter[0], cy * iy / 3.2 + jitter[1], half_h)
        yaw = rng.uniform(-np.pi, np.pi)
        out.append((shape, X_WB @ _pose(yaw, p_B, tilt)))
    return out
