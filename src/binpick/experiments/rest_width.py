"""How wide an object lies: the ground truth behind "no grasp can hold it as it is".

A parallel-jaw hand grasping from above closes across a horizontal line, so an
object whose narrowest horizontal width exceeds the open pads' width cannot be
held as it lies, whatever the planner does (a flat cracker box, 158 x 207 mm
on the floor, against the WSG 50's 110 mm). The benchmarks name such objects
among those left when a bin was given up, so that failure class is counted,
not guessed. Only the judge reads this: planners never see object poses.
"""

from __future__ import annotations

import numpy as np

from binpick.grasping.synthetic import shape_pose
from binpick.models.objects import ObjectSpec

# Horizontal directions the width is taken along: every 1 deg over a half turn, and
# the horizontal part of each shape's own axes, along which a box lying on a face is
# narrowest (exact there; elsewhere at most sin(0.5 deg), 0.9%, of the object's length
# over).
WIDTH_DIRECTIONS = 180


def narrowest_width(spec: ObjectSpec, X_WO: np.ndarray) -> float:
    """m, the object's narrowest width over horizontal directions of W, posed at X_WO
    (4, 4): the least, over directions u, of its support along u plus along -u."""
    yaw = np.linspace(0.0, np.pi, WIDTH_DIRECTIONS, endpoint=False)
    u_W = np.c_[np.cos(yaw), np.sin(yaw), np.zeros_like(yaw)]
    X_WS = [shape_pose(s, X_WO) for s in spec.collision]
    axes = np.concatenate([X[:3, :3].T for X in X_WS])
    axes[:, 2] = 0.0
    norm = np.linalg.norm(axes, axis=1)
    u_W = np.vstack([u_W, axes[norm > 1e-6] / norm[norm > 1e-6, None]])
    reach = np.full((2, len(u_W)), -np.inf)  # along +u and along -u
    for shape, X in zip(spec.collision, X_WS):
        along = u_W @ X[:3, 3]
        u_S = u_W @ X[:3, :3]  # rows: each direction in S
        plus = np.array([shape.support(u) for u in u_S])
        minus = np.array([shape.support(-u) for u in u_S])
        reach = np.maximum(reach, np.stack([along + plus, -along + minus]))
    return float(np.min(reach.sum(axis=0)))


def too_wide(objects: list[ObjectSpec], X_WO: np.ndarray, opening: float) -> tuple[int, ...]:
    """The indices of ``objects`` (posed at X_WO (N, 4, 4)) wider than ``opening`` m across
    every horizontal direction: no top-down grasp of a hand that opens so far can hold
    them as they lie."""
    return tuple(i for i, (spec, X) in enumerate(zip(objects, np.asarray(X_WO, float)))
                 if narrowest_width(spec, X) > opening)
