"""Grasp candidate samplers. Each returns candidate poses X_WG (M, 4, 4) for batch scoring.

- ``antipodal``: the heuristic of the manipulation course: put a random cloud
  point on the right finger pad with G's x along its normal, and sweep hand
  rotations about that axis, starting from the most vertical hand.
- ``raycast``: from a random point, march against its normal through a voxel
  occupancy grid of the cloud; a hit whose normal is antipodal within the
  friction cone, at a distance that fits the opening, makes a pair, and the
  hand is centred on it.
- ``curvature``: a local Darboux frame from the neighbourhood's normals (as in
  grasp pose detection): approach against the mean normal, close across the
  direction of largest curvature, and search rotations about the curvature
  axis and approach depths.
- ``extent``: the horizontal principal axes of the cloud around a seed (its
  points within a radius in xy): top-down hands centred on them, closing
  along the major axis and along the minor one. The others align the closing
  axis with surface normals, which rarely runs along an elongated object's
  length; for one lying against a wall that is the only way in (open fingers
  across it meet the wall).

Every sampler drops hands whose approach is more than ``max_approach_angle``
from straight down (a hand cannot come up from under the bin floor), as grasp
pose detection filters approach directions. All randomness comes from the
Generator passed in. Clouds are validated by
``cost.validate_cloud`` (the samplers take the validated arrays via GraspScene).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from binpick.errors import ScenarioError
from binpick.grasping.cost import GraspScene
from binpick.models.gripper import WSG_50, WsgGeometry
from binpick.spec.grasp import GraspConfig

# A seed whose closing axis is this close to vertical has no "most vertical" hand (|sin|).
MIN_HORIZONTAL = 1e-3
# Ray marching, in voxels: half-voxel steps miss no occupied voxel along the ray, and the
# march starts two voxels in so that the seed's own surface voxels are not a "hit".
RAY_STEP_VOXELS = 0.5
RAY_START_VOXELS = 2.0
DOWN_W = np.array([0.0, 0.0, -1.0])
# rad: antipodal seeds have normals at most this far from horizontal (|n_z| <= sin).
SEED_MAX_TILT = np.radians(50.0)
# m: the antipodal seed sits this far above the pad's lower edge (the fingertips' end),
# so the fingers reach little past the point they grasp.
SEED_PAD_EDGE = 0.003


def roll_sweep(n: int, max_roll: float) -> np.ndarray:
    """(n,) rad: 0, +d, -d, +2d, -2d, ... spanning [-max_roll, max_roll], most vertical first."""
    if n <= 1:
        return np.zeros(max(n, 0))
    k = np.arange(1, n)
    steps = (k + 1) // 2
    signs = np.where(k % 2 == 1, 1.0, -1.0)
    return np.r_[0.0, signs * steps * (max_roll / steps.max())]


def vertical_frames(x_W: np.ndarray):
    """Rotations R_WG (S, 3, 3) with x = x_W (S, 3) and y the most downward, and a valid mask.

    y is world down projected onto the plane normal to x; invalid where x is vertical.
    """
    y = DOWN_W - np.outer(x_W @ DOWN_W, np.ones(3)) * x_W
    norm = np.linalg.norm(y, axis=1)
    valid = norm > MIN_HORIZONTAL
    y = y / np.where(valid, norm, 1.0)[:, None]
    z = np.cross(x_W, y)
    return np.stack([x_W, y, z], axis=2), valid


def _axis_rotations(angles: np.ndarray, axis: int) -> np.ndarray:
    """(A, 3, 3) rotations by ``angles`` about coordinate ``axis``."""
    c, s = np.cos(angles), np.sin(angles)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    R = np.tile(np.eye(3), (len(angles), 1, 1))
    R[:, i, i], R[:, i, j], R[:, j, i], R[:, j, j] = c, -s, s, c
    return R


def poses(R_WG: np.ndarray, p_WG: np.ndarray) -> np.ndarray:
    """(M, 4, 4) homogeneous transforms from rotations (M, 3, 3) and positions (M, 3)."""
    X = np.tile(np.eye(4), (len(R_WG), 1, 1))
    X[:, :3, :3] = R_WG
    X[:, :3, 3] = p_WG
    return X


def _place(R_base: np.ndarray, p_W: np.ndarray, p_G: np.ndarray, spin: np.ndarray) -> np.ndarray:
    """Candidates R = R_base @ spin[k] with the point p_W (S, 3) at p_G (3,) or (S, K, 3) in G."""
    R = np.einsum("sij,kjl->skil", R_base, spin)  # (S, K, 3, 3)
    p_G = np.broadcast_to(p_G, R.shape[:2] + (3,))
    p = p_W[:, None, :] - np.einsum("skij,skj->ski", R, p_G)
    return poses(R.reshape(-1, 3, 3), p.reshape(-1, 3))


def approach_ok(X_WG: np.ndarray, config: GraspConfig) -> np.ndarray:
    """(M,) bool: is each hand's approach (G's y) within max_approach_angle of straight down?"""
    return -X_WG[:, 2, 1] >= np.cos(config.max_approach_angle) - 1e-12


def _keep_approach(X_WG: np.ndarray, config: GraspConfig) -> np.ndarray:
    return X_WG[approach_ok(X_WG, config)]


def _seeds(scene: GraspScene, count: int, rng: np.random.Generator) -> np.ndarray:
    return _seeds_of(len(scene.xyz), count, rng)


def _seeds_of(n: int, count: int, rng: np.random.Generator) -> np.ndarray:
    """``count`` indices drawn uniformly from range(n) (with replacement if count > n)."""
    if n == 0 or count == 0:
        return np.zeros(0, dtype=int)
    return rng.choice(n, size=count, replace=count > n)


def antipodal(scene: GraspScene, config: GraspConfig, rng: np.random.Generator,
              gripper: WsgGeometry = WSG_50) -> np.ndarray:
    """Seed point on the +x finger pad, G's x along its normal, rolls about x; (M, 4, 4).

    Seeds are drawn from the points a pad can press on: normals within
    SEED_MAX_TILT of horizontal (the cameras see mostly tops, whose vertical normals
    would put the closing axis upright and the hand on its side).
    """
    eligible = np.flatnonzero(np.abs(scene.normals[:, 2]) <= np.sin(SEED_MAX_TILT))
    if len(eligible) == 0:
        return np.zeros((0, 4, 4))
    idx = eligible[_seeds_of(len(eligible), config.antipodal_samples, rng)]
    R0, valid = vertical_frames(scene.normals[idx])
    idx, R0 = idx[valid], R0[valid]
    lo, hi = gripper.region_G(config.opening)
    p_GS = np.array([0.5 * gripper.pad_width(config.opening) - config.contact_inset,
                     hi[1] - SEED_PAD_EDGE, 0.0])
    spin = _axis_rotations(roll_sweep(config.antipodal_rotations, config.max_roll), 0)
    return _keep_approach(_place(R0, scene.xyz[idx], p_GS, spin), config)


class VoxelGrid:
    """Occupied voxels of a cloud as sorted integer keys, each with one representative point."""

    def __init__(self, xyz: np.ndarray, voxel: float):
        self.voxel = voxel
        self.origin = xyz.min(axis=0) - voxel
        ijk = np.floor((xyz - self.origin) / voxel).astype(np.int64)
        self.dims = ijk.max(axis=0) + 3
        _check_key_range(self.dims, voxel)
        keys = self._key(ijk)
        self.keys, self.rep = np.unique(keys, return_index=True)

    def _key(self, ijk: np.ndarray) -> np.ndarray:
        return (ijk[..., 0] * self.dims[1] + ijk[..., 1]) * self.dims[2] + ijk[..., 2]

    def lookup(self, p: np.ndarray) -> np.ndarray:
        """Representative point index of the voxel holding each point of p (..., 3), or -1."""
        ijk = np.floor((p - self.origin) / self.voxel).astype(np.int64)
        inside = np.all((ijk >= 0) & (ijk < self.dims), axis=-1)
        keys = self._key(np.where(inside[..., None], ijk, 0))
        pos = np.clip(np.searchsorted(self.keys, keys), 0, len(self.keys) - 1)
        hit = inside & (self.keys[pos] == keys)
        return np.where(hit, self.rep[pos], -1)


def _check_key_range(dims: np.ndarray, voxel: float) -> None:
    if float(np.prod(dims.astype(float))) >= 2.0**62:
        raise ScenarioError(f"the cloud spans {dims.tolist()} voxels of {voxel} m; expected a "
                            "cloud of one workspace (metres, not kilometres)")


def raycast_pairs(scene: GraspScene, config: GraspConfig, rng: np.random.Generator,
                  gripper: WsgGeometry = WSG_50):
    """Antipodal point pairs (i, j) found by marching from i against its normal.

    Returns (i, j) index arrays into the cloud; each pair is within the friction
    cone at both ends and no wider than the tip gap. The hit j is the representative
    point of the first occupied voxel along the ray (not an exact surface intersection);
    the cone test uses the real points i and j, so the voxel only proposes.
    """
    idx = _seeds(scene, config.raycast_samples, rng)
    if idx.size == 0:
        return idx, idx
    grid = VoxelGrid(scene.xyz, config.voxel_size)
    step = RAY_STEP_VOXELS * config.voxel_size
    start = RAY_START_VOXELS * config.voxel_size
    max_width = gripper.pad_width(config.opening)
    s = start + step * np.arange(int(np.ceil((max_width - start) / step)) + 1)
    p, n = scene.xyz[idx], scene.normals[idx]
    rays = p[:, None, :] - s[None, :, None] * n[:, None, :]  # (S, K, 3)
    hit = grid.lookup(rays)
    first = np.argmax(hit >= 0, axis=1)
    j = hit[np.arange(len(idx)), first]
    ok = j >= 0
    i, j = idx[ok], j[ok]
    d = scene.xyz[j] - scene.xyz[i]
    width = np.linalg.norm(d, axis=1)
    d = d / np.maximum(width, 1e-12)[:, None]
    cos_cone = np.cos(config.friction_cone_angle)
    good = ((width <= max_width) & (width > 0)
            & (np.einsum("ki,ki->k", -scene.normals[i], d) >= cos_cone)
            & (np.einsum("ki,ki->k", scene.normals[j], d) >= cos_cone))
    return i[good], j[good]


def raycast(scene: GraspScene, config: GraspConfig, rng: np.random.Generator,
            gripper: WsgGeometry = WSG_50) -> np.ndarray:
    """Hands centred on ray-cast antipodal pairs, x from the hit toward the seed; (M, 4, 4)."""
    i, j = raycast_pairs(scene, config, rng, gripper)
    x = scene.xyz[i] - scene.xyz[j]
    x /= np.maximum(np.linalg.norm(x, axis=1), 1e-12)[:, None]
    R0, valid = vertical_frames(x)
    mid = 0.5 * (scene.xyz[i] + scene.xyz[j])[valid]
    lo, hi = gripper.region_G(config.opening)
    p_GC = np.array([0.0, 0.5 * (lo[1] + hi[1]), 0.0])
    spin = _axis_rotations(roll_sweep(config.raycast_rotations, config.max_roll), 0)
    return _keep_approach(_place(R0[valid], mid, p_GC, spin), config)


def darboux_frames(scene: GraspScene, idx: np.ndarray, k: int):
    """Local frames at cloud points ``idx`` from their k neighbours' normals.

    Returns (normal, major, axis), each (S, 3): the dominant normal (signed like
    the point's own), the direction of largest normal variation (principal
    curvature) and the curvature axis (least variation), from the eigenvectors
    of sum n n^T.
    """
    k = min(k, len(scene.xyz))
    _, nb = cKDTree(scene.xyz).query(scene.xyz[idx], k=k)
    nb = nb.reshape(len(idx), k)
    N = scene.normals[nb]  # (S, k, 3)
    _, vec = np.linalg.eigh(np.einsum("ski,skj->sij", N, N))  # ascending eigenvalues
    normal, major, axis = vec[:, :, 2], vec[:, :, 1], vec[:, :, 0]
    flip = np.einsum("si,si->s", normal, scene.normals[idx]) < 0
    normal[flip] *= -1.0
    return normal, major, axis


def curvature(scene: GraspScene, config: GraspConfig, rng: np.random.Generator,
              gripper: WsgGeometry = WSG_50) -> np.ndarray:
    """Hands approaching against the Darboux normal, closing across the major curvature.

    Per seed: ``curvature_rotations`` rolls about the curvature axis (G's z) times
    ``curvature_depths`` approach depths; (M, 4, 4).
    """
    idx = _seeds(scene, config.curvature_samples, rng)
    if idx.size == 0:
        return np.zeros((0, 4, 4))
    normal, major, _ = darboux_frames(scene, idx, config.curvature_neighbours)
    y = -normal
    x = major - np.einsum("si,si->s", major, y)[:, None] * y
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    R0 = np.stack([x, y, np.cross(x, y)], axis=2)
    rolls = roll_sweep(config.curvature_rotations, config.max_roll)
    depths = np.linspace(config.curvature_depth_min, config.curvature_depth_max,
                         config.curvature_depths)
    spin = np.repeat(_axis_rotations(rolls, 2), len(depths), axis=0)
    p_G = np.zeros((len(idx), len(spin), 3))
    p_G[:, :, 1] = np.tile(gripper.fingertip_y - depths, len(rolls))
    return _keep_approach(_place(R0, scene.xyz[idx], p_G, spin), config)


def extent(scene: GraspScene, config: GraspConfig, rng: np.random.Generator,
           gripper: WsgGeometry = WSG_50) -> np.ndarray:
    """Top-down hands closing along the horizontal principal axes of each seed's
    neighbourhood (at most ``extent_neighbours`` points within ``extent_radius`` in xy),
    centred on its mean, fingertips ``extent_depths`` below its top; (M, 4, 4).

    Per seed: two axes (major, then minor) times the depths.
    """
    idx = _seeds(scene, config.extent_samples, rng)
    if idx.size == 0:
        return np.zeros((0, 4, 4))
    xy = scene.xyz[:, :2]
    k = min(config.extent_neighbours, len(xy))
    dist, nb = cKDTree(xy).query(xy[idx], k=k, distance_upper_bound=config.extent_radius)
    dist, nb = dist.reshape(len(idx), k), nb.reshape(len(idx), k)
    w = np.isfinite(dist).astype(float)  # missing neighbours come back at distance inf
    P = scene.xyz[np.where(w > 0, nb, 0)]  # (S, k, 3); the seed itself is always there
    count = w.sum(axis=1)
    mean = np.einsum("sk,ski->si", w, P[..., :2]) / count[:, None]
    d = (P[..., :2] - mean[:, None]) * w[..., None]
    _, vec = np.linalg.eigh(np.einsum("ski,skj->sij", d, d))  # ascending: minor, major
    top = np.where(w > 0, P[..., 2], -np.inf).max(axis=1)
    axes = np.concatenate([vec[:, :, 1], vec[:, :, 0]])  # (2S, 2)
    x = np.c_[axes, np.zeros(len(axes))]
    y = np.broadcast_to(DOWN_W, x.shape)
    R0 = np.stack([x, y, np.cross(x, y)], axis=2)
    depths = np.linspace(config.extent_depth_min, config.extent_depth_max,
                         config.extent_depths)
    p_G = np.zeros((len(depths), 3))
    p_G[:, 1] = gripper.fingertip_y - depths
    spin = np.tile(np.eye(3), (len(depths), 1, 1))
    p_top = np.tile(np.c_[mean, top], (2, 1))
    return _place(R0, p_top, np.broadcast_to(p_G, (len(R0),) + p_G.shape), spin)


SAMPLER_FUNCTIONS = {"antipodal": antipodal, "raycast": raycast, "curvature": curvature,
                     "extent": extent}
