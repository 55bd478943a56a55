"""Per-thread work arrays reused across calls of the perception hot path.

Fresh multi-megabyte numpy arrays are new pages on every call, and on a VM the
page faults cost more than the arithmetic on them (3-10x measured). These stay
mapped: some tens of MB per thread for 640x480 images, freed by ``release``.
"""

from __future__ import annotations

import threading

import numpy as np

_LOCAL = threading.local()

# Points per block in per-point arithmetic. Blocks this small keep numpy's temporaries
# in reused heap memory; whole-cloud temporaries (0.1-4 MB) are fresh pages every time,
# and on a VM the page faults cost more than the arithmetic (3-10x measured).
CHUNK = 8192


def chunks(n: int, size: int = CHUNK):
    """Slices of ``range(n)`` of at most ``size``."""
    return (slice(i, min(i + size, n)) for i in range(0, n, size))


def scratch(name: str, shape, dtype=np.float64) -> np.ndarray:
    """A work array ``name`` of ``shape``, this thread's own; its contents are undefined."""
    pool = getattr(_LOCAL, "pool", None)
    if pool is None:
        pool = _LOCAL.pool = {}
    size = int(np.prod(shape))
    key = (name, np.dtype(dtype))
    buf = pool.get(key)
    if buf is None or buf.size < size:
        buf = pool[key] = np.empty(size, dtype)
    return buf[:size].reshape(shape)


def release() -> None:
    """Free this thread's work arrays."""
    _LOCAL.pool = {}
