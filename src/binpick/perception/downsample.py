"""Merging per-camera clouds and voxel down-sampling to one centroid per voxel."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from binpick.errors import ScenarioError
from binpick.perception.cloud import CloudStatus, ProcessedCloud


def merge(clouds: Sequence[ProcessedCloud],
          status: CloudStatus = CloudStatus.OK) -> ProcessedCloud:
    """Concatenate clouds; every point keeps its normal, curvature and camera index.

    xyz and normals are transposed (3, N) arrays: each coordinate is contiguous,
    which is what ``voxel_downsample`` reads. No clouds (no camera): NO_DEPTH.
    """
    if not clouds:
        return ProcessedCloud.empty_cloud(CloudStatus.NO_DEPTH)
    return ProcessedCloud(
        np.concatenate([c.xyz.T for c in clouds], axis=1).T,
        np.concatenate([c.normals.T for c in clouds], axis=1).T,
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
    ids, n_vox = _voxel_ids([np.asarray(xyz, float).reshape(-1, 3)], voxel_size)
    return ids[0], n_vox


def _voxel_ids(xyzs: Sequence[np.ndarray], voxel_size: float) -> tuple[list[np.ndarray], int]:
    """Voxel ids, as in ``voxel_index``, of the points of several (N_i, 3) clouds at once."""
    if not (np.isfinite(voxel_size) and voxel_size > 0):
        raise ScenarioError(f"voxel_size={voxel_size}; expected a size > 0 (m)")
    # Column by column: numpy's (N, 3).min(axis=0) is ~15x slower than three 1-D reductions.
    lo = np.floor(np.array([min(p[:, i].min() for p in xyzs) for i in range(3)]) / voxel_size)
    hi = np.floor(np.array([max(p[:, i].max() for p in xyzs) for i in range(3)]) / voxel_size)
    extent = hi - lo + 1
    if np.prod(extent) >= 2.0 ** 62:
        raise ScenarioError(f"voxel_size={voxel_size} gives {extent} cells; expected a coarser "
                            "voxel or a smaller cloud")
    ex = extent.astype(np.int64)
    keys = []
    for p in xyzs:
        # Keys as whole numbers in float64 (exact below 2^53 > the cell count), one column
        # at a time (no (N, 3) temporaries). floor(p / v) lies in [lo, hi] with no clamp:
        # division rounds monotonically, and lo, hi came from the same division.
        key = np.zeros(len(p))
        f = np.empty(len(p))
        for i in range(3):
            np.divide(p[:, i], voxel_size, out=f)
            np.floor(f, out=f)
            f -= lo[i]
            key *= ex[i]
            key += f
        keys.append(key.astype(np.int64))
    n_cells = int(np.prod(ex))
    n_pts = sum(len(k) for k in keys)
    if n_cells <= _DENSE_CELLS_PER_POINT * n_pts + 1024:
        occupied = np.zeros(n_cells, bool)
        for key in keys:
            occupied[key] = True
        cells = np.flatnonzero(occupied)  # ascending: ids keep the keys' order
        lut = np.empty(n_cells, np.intp)  # read at occupied cells only (np.cumsum is ~10x slower)
        lut[cells] = np.arange(cells.size)
        return [lut.take(key) for key in keys], int(cells.size)
    _, inverse = np.unique(np.concatenate(keys), return_inverse=True)
    inverse = inverse.reshape(-1)
    splits = np.cumsum([len(k) for k in keys])[:-1]
    return np.split(inverse, splits), int(inverse.max()) + 1


def voxel_downsample(cloud: ProcessedCloud, voxel_size: float) -> ProcessedCloud:
    """One point per occupied voxel: the centroid of its points.

    The normal is the re-normalised mean of the voxel's normals, the curvature
    their mean, and the camera the one that contributed most points.
    """
    return voxel_downsample_clouds([cloud], voxel_size, cloud.status)


def voxel_downsample_clouds(clouds: Sequence[ProcessedCloud], voxel_size: float,
                            status: CloudStatus = CloudStatus.OK) -> ProcessedCloud:
    """``voxel_downsample(merge(clouds, status), voxel_size)`` without making the merged cloud.

    Per-voxel sums are accumulated cloud by cloud with ``bincount`` (no sort, no
    whole-cloud concatenation). When every cloud is empty the result keeps ``status``,
    or is EMPTY if ``status`` says OK.
    """
    clouds = [c for c in clouds if not c.empty]
    if not clouds:
        return ProcessedCloud.empty_cloud(CloudStatus.EMPTY if status == CloudStatus.OK
                                          else status)
    ids, n_vox = _voxel_ids([c.xyz for c in clouds], voxel_size)
    counts = np.zeros(n_vox)
    sums = np.zeros((7, n_vox))  # xyz, normals, curvature
    n_cam = max(int(c.camera.max()) for c in clouds) + 2  # camera -1 (unknown): column 0
    votes = np.zeros(n_vox * n_cam, np.int64)
    for c, inv in zip(clouds, ids):
        n_c = np.bincount(inv, minlength=n_vox)
        counts += n_c
        for j in range(3):
            sums[j] += np.bincount(inv, weights=c.xyz[:, j], minlength=n_vox)
            sums[3 + j] += np.bincount(inv, weights=c.normals[:, j], minlength=n_vox)
        sums[6] += np.bincount(inv, weights=c.curvature, minlength=n_vox)
        cam = int(c.camera[0])
        if np.all(c.camera == cam):  # one camera's cloud (the pipeline's): votes are counts
            votes.reshape(n_vox, n_cam)[:, cam + 1] += n_c
        else:
            votes += np.bincount(inv * n_cam + (c.camera + 1), minlength=n_vox * n_cam)
    xyz = (sums[0:3] / counts).T.copy()
    normals = sums[3:6].T.copy()
    norm = np.sqrt(np.einsum("ij,ij->i", normals, normals))
    # Opposite normals in one voxel (a thin wall seen from both sides) cancel: keep the first.
    cancelled = norm < 1e-6 * counts
    if np.any(cancelled):
        normals[cancelled] = _first_normals(clouds, ids, n_vox)[cancelled]
        norm[cancelled] = 1.0
    normals /= norm[:, None]
    curvature = sums[6] / counts
    camera = votes.reshape(n_vox, n_cam).argmax(axis=1) - 1
    return ProcessedCloud(xyz, normals, curvature, camera, status=status)


def _first_normals(clouds, ids, n_vox) -> np.ndarray:
    """(n_vox, 3) the normal of each voxel's first point (clouds in order, then points)."""
    out = np.zeros((n_vox, 3))
    for c, inv in zip(reversed(clouds), reversed(ids)):  # earlier clouds overwrite later
        first = np.full(n_vox, -1, dtype=np.int64)
        first[inv[::-1]] = np.arange(len(inv))[::-1]
        has = first >= 0
        out[has] = c.normals[first[has]]
    return out
