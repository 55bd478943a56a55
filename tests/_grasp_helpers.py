"""Shared set-up for the grasp tests: analytic clouds and hand poses."""

import numpy as np

from binpick.models.gripper import WSG_50
from binpick.models.objects import Shape
from binpick.perception.cloud import ProcessedCloud
from binpick.spec.grasp import GraspConfig

CFG = GraspConfig()
LO, HI = WSG_50.region_G(CFG.opening)
Y_MID = 0.5 * (LO[1] + HI[1])  # y in G of the region's centre


def rot_z(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def top_down(center, yaw: float = 0.0) -> np.ndarray:
    """X_WG (4, 4): hand pointing down (y_G = -z_W), closing along yaw-rotated x_W,
    with the region between the fingers centred on ``center``."""
    R = rot_z(yaw) @ np.column_stack([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])
    X = np.eye(4)
    X[:3, :3] = R
    X[:3, 3] = np.asarray(center, float) - R @ np.array([0.0, Y_MID, 0.0])
    return X


def box_grid_cloud(size, center=(0.0, 0.0, 0.0), spacing=0.004, yaw=0.0, bottom=False):
    """Points on a regular grid over an axis-aligned (then yawed) box's faces, exact normals."""
    h = 0.5 * np.asarray(size, float)
    pts, nrm = [], []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            if axis == 2 and sign < 0 and not bottom:
                continue
            u, v = [a for a in range(3) if a != axis]
            gu = np.arange(-h[u] + spacing / 2, h[u], spacing)
            gv = np.arange(-h[v] + spacing / 2, h[v], spacing)
            U, V = np.meshgrid(gu, gv, indexing="ij")
            p = np.zeros((U.size, 3))
            p[:, u], p[:, v], p[:, axis] = U.ravel(), V.ravel(), sign * h[axis]
            n = np.zeros_like(p)
            n[:, axis] = sign
            pts.append(p)
            nrm.append(n)
    R = rot_z(yaw)
    p = np.concatenate(pts) @ R.T + np.asarray(center, float)
    return ProcessedCloud(p, np.concatenate(nrm) @ R.T)


def merge(*clouds) -> ProcessedCloud:
    return ProcessedCloud(np.concatenate([c.xyz for c in clouds]),
                          np.concatenate([c.normals for c in clouds]))


def shapes_cloud(shapes, seed=0, n=2000, **kw):
    from binpick.grasping.synthetic import sample_shapes_cloud

    return sample_shapes_cloud(shapes, np.random.default_rng(seed), n, **kw)


def pose(p=(0.0, 0.0, 0.0), R=None) -> np.ndarray:
    X = np.eye(4)
    X[:3, :3] = np.eye(3) if R is None else R
    X[:3, 3] = p
    return X


BOX6 = Shape("box", (0.06, 0.06, 0.06))
