"""Meshcat layers for each pipeline stage, toggled in Meshcat's scene tree.

Paths: /perception/raw/<camera>, /perception/cropped/<camera>, /perception/merged,
/perception/downsampled, /perception/normals. Raw and merged start hidden.
"""

from __future__ import annotations

import numpy as np
from pydrake.geometry import Meshcat, Rgba
from pydrake.perception import BaseField, Fields, PointCloud

from binpick.perception.pipeline import PipelineResult

ROOT = "/perception"
CAMERA_COLORS = np.array([[0.9, 0.3, 0.2], [0.2, 0.7, 0.3], [0.2, 0.4, 0.9],
                          [0.9, 0.8, 0.2], [0.7, 0.3, 0.8], [0.3, 0.8, 0.8]])
# Layers with more points than this are thinned (evenly) so the browser stays responsive.
MAX_DRAWN_POINTS = 150_000


def _thin(n: int, limit: int = MAX_DRAWN_POINTS) -> np.ndarray:
    return np.arange(n) if n <= limit else np.linspace(0, n - 1, limit).astype(int)


def _cloud(xyz: np.ndarray, rgb: np.ndarray) -> PointCloud:
    keep = _thin(len(xyz))
    pc = PointCloud(len(keep), Fields(BaseField.kXYZs | BaseField.kRGBs))
    pc.mutable_xyzs()[:] = xyz[keep].T
    pc.mutable_rgbs()[:] = (255 * np.broadcast_to(rgb, (len(xyz), 3))[keep]).astype(np.uint8).T
    return pc


def _camera_rgb(camera: np.ndarray) -> np.ndarray:
    return CAMERA_COLORS[np.mod(camera, len(CAMERA_COLORS))]


def draw_stages(meshcat: Meshcat, result: PipelineResult, point_size: float = 0.003,
                normal_length: float = 0.01) -> list[str]:
    """Draw every stage of ``result`` under /perception; returns the layer paths."""
    meshcat.Delete(ROOT)
    paths = []
    for stage in result.cameras:
        rgb = CAMERA_COLORS[stage.camera % len(CAMERA_COLORS)]
        for layer, xyz in (("raw", stage.raw), ("cropped", stage.cropped)):
            path = f"{ROOT}/{layer}/{stage.name}"
            meshcat.SetObject(path, _cloud(xyz, rgb), point_size)
            paths.append(path)
    merged, final = result.merged, result.cloud
    meshcat.SetObject(f"{ROOT}/merged", _cloud(merged.xyz, _camera_rgb(merged.camera)),
                      point_size)
    shade = 0.5 + 0.5 * np.abs(final.normals)  # colour by normal direction
    meshcat.SetObject(f"{ROOT}/downsampled", _cloud(final.xyz, shade), 1.5 * point_size)
    if len(final):
        keep = _thin(len(final), 20_000)
        start = final.xyz[keep]
        meshcat.SetLineSegments(f"{ROOT}/normals", start.T,
                                (start + normal_length * final.normals[keep]).T, 1.0,
                                Rgba(0.1, 0.1, 0.1, 1.0))
    paths += [f"{ROOT}/merged", f"{ROOT}/downsampled", f"{ROOT}/normals"]
    meshcat.SetProperty(f"{ROOT}/raw", "visible", False)
    meshcat.SetProperty(f"{ROOT}/merged", "visible", False)
    return paths
