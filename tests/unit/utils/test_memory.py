"""resident_bytes follows an allocation; the peak is never below the current size."""

from __future__ import annotations

import numpy as np

from mgslam.utils.memory import peak_resident_bytes, resident_bytes


def test_resident_memory_grows_with_a_touched_allocation_and_the_peak_bounds_it():
    before = resident_bytes()
    block = np.ones(64 * 2**20, np.uint8)  # 64 MiB, every page touched
    grown = resident_bytes() - before
    assert 48 * 2**20 < grown < 128 * 2**20
    assert peak_resident_bytes() >= resident_bytes() > 0
    del block
