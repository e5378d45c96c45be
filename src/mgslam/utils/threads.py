"""The CPU thread count of torch (and of the native core, which shares its OpenMP runtime)."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import torch


@contextmanager
def torch_threads(n: int) -> Iterator[None]:
    """Runs the block with ``n`` intra-op threads (0 = leave the current count), then restores it.

    torch and ``mgslam._core`` load the same ``libgomp``, so this also sets the OpenMP threads of the
    native rasteriser.
    """
    before = torch.get_num_threads()
    if n > 0:
        torch.set_num_threads(n)
    try:
        yield
    finally:
        torch.set_num_threads(before)
