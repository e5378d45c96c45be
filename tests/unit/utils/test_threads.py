"""torch_threads sets torch's (and the native core's shared OpenMP) thread count and restores it."""

import torch

from mgslam.ops.native import core
from mgslam.utils.threads import torch_threads


def test_torch_threads_sets_the_count_for_torch_and_the_native_core_then_restores_it():
    before = torch.get_num_threads()
    with torch_threads(1):
        assert torch.get_num_threads() == 1
        assert core().get_num_threads() == 1
    assert torch.get_num_threads() == before


def test_zero_threads_leaves_the_count_and_an_error_still_restores_it():
    before = torch.get_num_threads()
    with torch_threads(0):
        assert torch.get_num_threads() == before
    try:
        with torch_threads(1):
            raise ValueError("inside")
    except ValueError:
        pass
    assert torch.get_num_threads() == before
