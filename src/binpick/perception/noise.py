"""Seeded depth-sensor realism: range-dependent Gaussian noise along each ray, and dropout."""

from __future__ import annotations

import numpy as np

from binpick.spec.perception import NoiseSpec


def add_depth_noise(depth: np.ndarray, spec: NoiseSpec, rng: np.random.Generator) -> np.ndarray:
    """A noisy copy of ``depth`` (H, W) m; dropped pixels become inf (no return).

    sigma(z) = sigma_base + sigma_scale * z^2 (m). Pixels already without a
    finite return stay as they are. With ``spec.enabled`` false, returns ``depth``.
    """
    if not spec.enabled:
        return depth
    depth = np.asarray(depth, dtype=np.float32)
    finite = np.isfinite(depth) & (depth > 0)
    z = np.where(finite, depth, 0.0).astype(np.float64)
    sigma = spec.sigma_base + spec.sigma_scale * z * z
    noisy = z + sigma * rng.standard_normal(depth.shape)
    drop = rng.random(depth.shape) < spec.dropout
    out = np.where(finite, noisy, depth).astype(np.float32)
    out[finite & drop] = np.inf
    return out
