"""Process tuning: malloc keeps freed memory, so hot loops stop paying page faults."""

import resource
import sys

import numpy as np
import pytest

from binpick.runtime import keep_freed_memory


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's mallopt")
def test_freed_memory_is_reused_without_new_page_faults():
    assert keep_freed_memory() and keep_freed_memory()  # applies, and again is harmless
    size = 4_000_000 // 8  # 4 MB: past malloc's default 128 KiB mapping threshold
    np.ones(size)  # first use may map the pages
    faults = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    for _ in range(5):
        np.ones(size)  # freed at once; the next one reuses its pages
    assert resource.getrusage(resource.RUSAGE_SELF).ru_minflt - faults < 100
