"""Merging per-camera clouds and voxel down-sampling to one centroid per voxel."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from binpick.errors import ScenarioError
from binpick.perception.cloud import ProcessedCloud


def merge(clouds: Sequence[ProcessedCloud], status: str = "ok") -> ProcessedCloud:
    """Concatenate clouds; every point keeps its normal, curvature and camera index."""
    if not clouds:
        return ProcessedCloud.empty_cloud("no_points")
    return ProcessedCloud(
        np.concatenate([c.xyz for c in clouds]),
        np.concatenate([c.normals for c in clouds]),
        np.concatenate([c.curvature for c in clouds]),
        np.concatenate([c.camera for c in clouds]),
        status=status,
    )


# A dense voxel grid (no sort) is used while it has at most this many cells per point.
_DENSE_CELLS_PER_POINT = 16


def voxel_index(xyz: np.ndarray, voxel_size: float) -> tuple[np.ndarray, int]:
    """(N,) voxel id in [0, M) of each point and the number M of occupied voxels.

    Cells have edge ``voxel_size`` m, aligned to W's origin. A cloud inside a
    bin spans few cells, so ids come from a dense grid with ``bincount`` (no
    sort); a sparse, far-flung cloud falls back to a sort (``np.unique``).
    """
    if not (np.isfinite(voxel_size) and voxel_size > 0):
        raise ScenarioError(f"voxel_size={voxel_size}; expected a size > 0 (m)")
    xyz = np.asarray(xyz, float)
    # Column by column: numpy's (N, 3).min(axis=0) is ~15x slower than three 1-D reductions.
    lo = np.floor(np.array([xyz[:, i].min() for i in range(3)]) / voxel_size)
    extent = np.floor(np.array([xyz[:, i].max() for i in range(3)]) / voxel_size) - lo + 1
    if np.prod(extent) >= 2.0 ** 62:
        raise ScenarioError(f"voxel_size={voxel_size} gives {extent} cells; expected a coarser "
                            "voxel or a smaller cloud")
    ex = extent.astype(np.int64)
    key = np.zeros(len(xyz), dtype=np.int64)
    f = np.empty(len(xyz))
    for i in range(3):  # whole-cloud ops, one column at a time: no (N, 3) temporaries
        np.divide(xyz[:, i], voxel_size, out=f)
        f -= lo[i]
        np.floor(f, out=f)
        np.clip(f, 0, ex[i] - 1, out=f)  # guards the floor() of values on a cell boundary
        key *= ex[i]
        key += f.astype(np.int64)
    n_cells = int(np.prod(ex))
    if n_cells <= _DENSE_CELLS_PER_POINT * len(xyz) + 1024:
        occupied = np.bincount(key, minlength=n_cells) > 0
        lut = np.cumsum(occupied) - 1
        return lut.take(key), int(lut[-1]) + 1
    _, inverse = np.unique(key, return_inverse=True)
    return inverse.reshape(-1), int(inverse.max()) + 1


def voxel_downsample(cloud: ProcessedCloud, voxel_size: float) -> ProcessedCloud:
    """One point per occupied voxel: the centroid of its points.

    The normal is the re-normalised mean of the voxel's normals, the curvature
    their mean, and the camera the one that contributed most points.
    """
    if cloud.empty:
        return ProcessedCloud.empty_cloud(cloud.status if cloud.status != "ok" else "no_points")
    inverse, n_vox = voxel_index(cloud.xyz, voxel_size)
    counts = np.bincount(inverse, minlength=n_vox).astype(float)
    xyz, normals = np.empty((n_vox, 3)), np.empty((n_vox, 3))
    for i in range(3):  # per-voxel sums by bincount: no sort
        xyz[:, i] = np.bincount(inverse, weights=cloud.xyz[:, i], minlength=n_vox)
        normals[:, i] = np.bincount(inverse, weights=cloud.normals[:, i], minlength=n_vox)
    xyz /= counts[:, None]
    curvature = np.bincount(inverse, weights=cloud.curvature, minlength=n_vox) / counts
    norm = np.sqrt(np.einsum("ij,ij->i", normals, normals))
    # Opposite normals in one voxel (a thin wall seen from both sides) cancel: keep the first.
    cancelled = norm < 1e-6 * counts
    if np.any(cancelled):
        first = np.zeros(n_vox, dtype=np.int64)
        first[inverse[::-1]] = np.arange(len(inverse))[::-1]
        normals[cancelled] = cloud.normals[first[cancelled]]
        norm[cancelled] = 1.0
    normals /= norm[:, None]
    n_cam = int(cloud.camera.max()) + 2  # camera -1 (unknown) maps to column 0
    votes = np.bincount(inverse * n_cam + (cloud.camera + 1), minlength=n_vox * n_cam)
    camera = votes.reshape(n_vox, n_cam).argmax(axis=1) - 1
    return ProcessedCloud(xyz, normals, curvature, camera, status=cloud.status)
