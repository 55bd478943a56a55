"""Cropping to the bin's region of interest, an axis-aligned box in W."""

from __future__ import annotations

import numpy as np

from binpick.errors import ScenarioError
from binpick.models.bins import BinGeometry
from binpick.spec.perception import CropSpec


def crop_box_W(bin_: BinGeometry, spec: CropSpec) -> tuple[np.ndarray, np.ndarray]:
    """(lower, upper) corners in W, m: the bin's inside up to ``height_above_rim``."""
    lo, hi = bin_.inner_box_W(spec.height_above_rim, spec.wall_margin)
    lo = lo.copy()
    lo[2] += spec.floor_margin
    return lo, hi


def _box(lower, upper) -> tuple[np.ndarray, np.ndarray]:
    lower, upper = np.asarray(lower, float), np.asarray(upper, float)
    if lower.shape != (3,) or upper.shape != (3,) or np.any(lower > upper):
        raise ScenarioError(f"crop box lower={lower}, upper={upper}; "
                            "expected two 3-vectors with lower <= upper")
    return lower, upper


def crop_mask(p_W: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """(N,) bool: is each point of ``p_W`` (N, 3) inside the box [lower, upper] (inclusive)?"""
    lower, upper = _box(lower, upper)
    p = np.asarray(p_W, float).reshape(-1, 3)
    keep = (p[:, 0] >= lower[0]) & (p[:, 0] <= upper[0])
    for i in (1, 2):  # column by column: no (N, 3) temporaries
        keep &= (p[:, i] >= lower[i]) & (p[:, i] <= upper[i])
    return keep


def crop_mask_image(P_W: np.ndarray, valid: np.ndarray, lower: np.ndarray,
                    upper: np.ndarray) -> np.ndarray:
    """(H, W) bool: the ``valid`` pixels whose point in ``P_W`` (3, H, W) is inside the box.

    The crop in image space: the same test as ``crop_mask``, with no point list made.
    """
    lower, upper = _box(lower, upper)
    keep = np.array(valid, dtype=bool, copy=True)
    for i in range(3):
        keep &= P_W[i] >= lower[i]
        keep &= P_W[i] <= upper[i]
    return keep
