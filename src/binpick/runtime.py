"""Process-wide tuning for the processes binpick runs itself (the CLI, benchmark workers).

glibc's malloc hands large freed blocks back to the kernel and maps fresh pages
for the next allocation. The first touch of each fresh 4 KiB page is a page
fault, and on a virtual machine one costs about 2 us: filling 12 MB of fresh
memory took 6.5 ms here against 0.45 ms for memory already mapped. The
perception pipeline makes a few MB of new arrays per call, so those faults were
up to a tenth of its time, and varied from run to run with malloc's adaptive
thresholds. ``keep_freed_memory`` fixes the thresholds so freed memory is kept
and reused. Library users can call it too; it only changes when memory goes
back to the kernel.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import logging

log = logging.getLogger(__name__)

# mallopt parameters (glibc's malloc.h).
_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3
# Blocks up to this size come from the heap, not from their own mapping (glibc's cap).
MMAP_THRESHOLD = 32 << 20
# Free memory at the top of the heap is returned to the kernel beyond this much.
TRIM_THRESHOLD = 1 << 30

_done = False


def keep_freed_memory() -> bool:
    """Make glibc's malloc keep freed memory for reuse. Returns whether it applies
    (False where the C library has no ``mallopt``, e.g. macOS). Idempotent."""
    global _done
    if _done:
        return True
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c"))
        mallopt = libc.mallopt
    except (OSError, AttributeError, TypeError):
        return False
    ok = mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD) == 1
    ok &= mallopt(_M_TRIM_THRESHOLD, TRIM_THRESHOLD) == 1
    if not ok:
        log.info("mallopt refused the thresholds; malloc keeps its defaults")
    _done = ok
    return ok
