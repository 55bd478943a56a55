"""Initial poses for a drop: uniform in the bin's xy, staggered in height.

Each object is bounded by a sphere about its origin. Objects are placed one
after another, each at the lowest height where its sphere clears the floor,
the walls and every sphere placed before it, so that no two start in
penetration while the pile starts as low (and falls as briefly) as possible.
"""

from __future__ import annotations

import numpy as np
from pydrake.common import RandomGenerator
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.math import UniformlyRandomRotationMatrix as _UniformRotation

from binpick.models.bins import BinGeometry


def staggered_positions_B(radii: np.ndarray, bin_: BinGeometry, rng: np.random.Generator,
                          gap: float, planar: bool = False) -> np.ndarray:
    """(N, 3) start positions in B for spheres of ``radii`` (m).

    xy is uniform inside the walls, shrunk by each radius (y = 0 when planar);
    z is the lowest height clearing the floor and all earlier spheres by ``gap``.
    An object too wide to fit between the walls starts above the rim instead.
    """
    half = bin_.inner_half[:2]
    n = len(radii)
    p_B = np.zeros((n, 3))
    for i, r in enumerate(radii):  # sequential by nature: each placement depends on the last
        room = np.maximum(half - r - gap, 0.0)
        xy = rng.uniform(-room, room)
        if planar:
            xy[1] = 0.0
        fits = bool(np.all(half - r - gap > 0))
        z = r + gap if fits else bin_.rim_height + r + gap
        if i:
            d_xy = np.linalg.norm(p_B[:i, :2] - xy, axis=1)
            reach = radii[:i] + r + gap
            overlap = d_xy < reach
            if np.any(overlap):
                z_clear = p_B[:i, 2][overlap] + np.sqrt(reach[overlap] ** 2 - d_xy[overlap] ** 2)
                z = max(z, float(z_clear.max()))
        p_B[i] = (xy[0], xy[1], z)
    return p_B


def random_rotations(count: int, rng: np.random.Generator) -> list[RotationMatrix]:
    """``count`` uniformly random rotations from Drake, seeded from ``rng``."""
    generator = RandomGenerator(int(rng.integers(0, 2**31 - 1)))
    return [_UniformRotation(generator) for _ in range(count)]


def drop_poses_W(radii: np.ndarray, bin_: BinGeometry, rng: np.random.Generator,
                 gap: float) -> list[RigidTransform]:
    """Random start poses X_WO for a 3D drop into ``bin_``."""
    p_B = staggered_positions_B(radii, bin_, rng, gap)
    X_WB = bin_.X_WB
    return [X_WB.multiply(RigidTransform(R, p)) for R, p in
            zip(random_rotations(len(radii), rng), p_B)]


def redrop_positions_B(radii: np.ndarray, occupied_B: np.ndarray, occupied_radii: np.ndarray,
                       bin_: BinGeometry, rng: np.random.Generator, gap: float,
                       planar: bool = False, grid: int = 9) -> np.ndarray:
    """(N, 3) start positions in B for re-dropping spheres of ``radii`` (m) over the
    freest part of a bin already holding spheres at ``occupied_B`` (M, 3).

    xy is the point of a grid over the floor (shrunk by each radius) farthest from every
    occupied and already chosen xy, jittered by a few millimetres; z clears the highest
    sphere and the rim by ``gap``, and each later sphere starts above the earlier ones.
    """
    half = bin_.inner_half[:2]
    occupied = np.asarray(occupied_B, float).reshape(-1, 3)
    r_occ = np.asarray(occupied_radii, float).reshape(-1)
    top = float(np.max(occupied[:, 2] + r_occ)) if len(occupied) else 0.0
    z = max(top, bin_.rim_height) + gap
    p_B = np.zeros((len(radii), 3))
    for i, r in enumerate(radii):  # sequential: each choice avoids the earlier ones
        room = np.maximum(half - r - gap, 0.0)
        u = np.linspace(-1.0, 1.0, grid)
        xs, ys = np.meshgrid(u * room[0], (u * room[1]) if not planar else [0.0])
        candidates = np.c_[xs.ravel(), ys.ravel()]
        if len(occupied):
            d = np.linalg.norm(candidates[:, None, :] - occupied[None, :, :2], axis=2)
            clearance = np.min(d - r_occ[None, :], axis=1)
            xy = candidates[int(np.argmax(clearance))]
        else:
            xy = np.zeros(2)
        xy = np.clip(xy + rng.uniform(-0.005, 0.005, 2) * [1.0, 0.0 if planar else 1.0],
                     -room, room)
        p_B[i] = [xy[0], xy[1], z + r]
        z += 2.0 * r + gap
        occupied = np.vstack([occupied, p_B[i]])
        r_occ = np.append(r_occ, r)
    return p_B
