"""Meshcat drawing for grasp selection, as named layers a viewer can toggle in Meshcat's
scene tree: ``grasp/cloud``, ``grasp/normals``, ``grasp/candidates`` (the top-K
outlines coloured by cost), ``grasp/chosen`` (the best grasp and the points between its
pads), and ``grasp/bins`` when the scene's own geometry is not drawn."""

from __future__ import annotations

import numpy as np
from pydrake.geometry import Box, Rgba
from pydrake.math import RigidTransform
from pydrake.perception import PointCloud

from binpick.models.gripper import WSG_50, WsgGeometry

PREFIX = "grasp"
CLOUD_RGBA = Rgba(0.3, 0.5, 0.9, 1.0)
BETWEEN_RGBA = Rgba(1.0, 0.1, 0.1, 1.0)
BIN_RGBA = Rgba(0.55, 0.6, 0.65, 0.3)
POINT_SIZE = 0.0015  # m: small enough that the objects show between the points
BETWEEN_POINT_SIZE = 0.006  # m
LINE_WIDTH = 2.0  # pixels
CHOSEN_LINE_WIDTH = 4.0  # pixels
CHOSEN_RGBA = Rgba(0.1, 0.3, 1.0, 1.0)
NORMAL_RGBA = Rgba(0.2, 0.2, 0.2, 0.8)
NORMAL_LENGTH = 0.01  # m
MAX_NORMALS = 1500  # drawn at most (evenly thinned beyond)
# The layers, in drawing order, with what each shows (for legends and the terminal).
LAYERS = {
    "cloud": "the processed point cloud",
    "normals": "a short line along each point's normal (thinned; hidden at first)",
    "candidates": "the top-K grasps: green the lowest cost (best) to red the highest",
    "chosen": "the best grasp (blue, thick) and the points between its pads (red)",
}

# The 12 edges of a box as pairs of corner indices (corners ordered by sign bits x, y, z).
_EDGES = np.array([(a, b) for a in range(8) for b in range(a + 1, 8)
                   if bin(a ^ b).count("1") == 1])
_SIGNS = np.array([[(i >> 2) & 1, (i >> 1) & 1, i & 1] for i in range(8)]) * 2.0 - 1.0


def draw_cloud(meshcat, path: str, xyz: np.ndarray, rgba: Rgba = CLOUD_RGBA,
               point_size: float = POINT_SIZE) -> None:
    """Points (N, 3) in W as one Meshcat point cloud at ``path``."""
    cloud = PointCloud(len(xyz))
    cloud.mutable_xyzs()[:] = np.asarray(xyz, float).T
    meshcat.SetObject(path, cloud, point_size=point_size, rgba=rgba)


def gripper_edges_W(X_WG: np.ndarray, gripper: WsgGeometry, opening: float):
    """(3, 36) start and end points in W of the body's and fingers' box edges, with the
    fingers at separation ``opening`` (m)."""
    centres, half = gripper.boxes_G(opening)
    corners_G = centres[:, None, :] + _SIGNS[None] * half[:, None, :]  # (3, 8, 3)
    corners_W = corners_G @ X_WG[:3, :3].T + X_WG[:3, 3]
    start = corners_W[:, _EDGES[:, 0]].reshape(-1, 3)
    end = corners_W[:, _EDGES[:, 1]].reshape(-1, 3)
    return start.T, end.T


def cost_colors(total: np.ndarray) -> list[Rgba]:
    """Green for the lowest cost to red for the highest, linearly."""
    lo, hi = float(np.min(total)), float(np.max(total))
    u = (total - lo) / (hi - lo) if hi > lo else np.zeros(len(total))
    return [Rgba(float(v), float(1.0 - v), 0.1, 1.0) for v in u]


def draw_bins(meshcat, bins) -> None:
    for b in bins:
        for piece in b.pieces():
            path = f"{PREFIX}/bins/{b.name}/{piece.name}"
            meshcat.SetObject(path, Box(*piece.size), BIN_RGBA)
            meshcat.SetTransform(path, b.X_WB.multiply(RigidTransform(np.array(piece.p_BP))))


def draw_normals(meshcat, path: str, xyz: np.ndarray, normals: np.ndarray) -> None:
    """A short segment along each normal, for at most MAX_NORMALS points."""
    keep = np.linspace(0, len(xyz) - 1, min(len(xyz), MAX_NORMALS)).astype(int)
    start = np.asarray(xyz, float)[keep]
    end = start + NORMAL_LENGTH * np.asarray(normals, float)[keep]
    meshcat.SetLineSegments(path, start.T, end.T, 1.0, NORMAL_RGBA)


def show_result(meshcat, cloud, result, config, bins=(), gripper: WsgGeometry = WSG_50) -> dict:
    """Draw the layers (``LAYERS``) under ``grasp/``; ``bins`` are drawn as boxes only when
    given (pass none when the scene's own geometry is shown). Returns the legend: the
    layers and the cost range of the colours."""
    meshcat.Delete(PREFIX)
    draw_bins(meshcat, bins)
    draw_cloud(meshcat, f"{PREFIX}/cloud", cloud.xyz)
    if len(cloud):
        draw_normals(meshcat, f"{PREFIX}/normals", cloud.xyz, cloud.normals)
        meshcat.SetProperty(f"{PREFIX}/normals", "visible", False)  # they hide the objects
    top = result.top
    for k, (X, rgba) in enumerate(zip(top.X_WG, cost_colors(top.total) if len(top) else [])):
        start, end = gripper_edges_W(X, gripper, config.opening)
        meshcat.SetLineSegments(f"{PREFIX}/candidates/{k:02d}", start, end, LINE_WIDTH, rgba)
    legend = {"layers": dict(LAYERS), "cost_range": None}
    if len(top):
        X = top.X_WG[0]
        start, end = gripper_edges_W(X, gripper, config.opening)
        meshcat.SetLineSegments(f"{PREFIX}/chosen/gripper", start, end, CHOSEN_LINE_WIDTH,
                                CHOSEN_RGBA)
        p_G = (cloud.xyz - X[:3, 3]) @ X[:3, :3]
        lo, hi = gripper.region_G(config.opening)
        between = np.all((p_G >= lo) & (p_G <= hi), axis=1)
        draw_cloud(meshcat, f"{PREFIX}/chosen/between", cloud.xyz[between], BETWEEN_RGBA,
                   BETWEEN_POINT_SIZE)
        legend["cost_range"] = (float(np.min(top.total)), float(np.max(top.total)))
    return legend
