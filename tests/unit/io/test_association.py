import numpy as np
import pytest

from mgslam.errors import DatasetError
from mgslam.io.association import associate_timestamps


def _brute_force_greedy(first, second, max_dt):
    """All pairs, sorted by |dt| (ties by i, j), accepted while both ends are unused."""
    pairs = sorted(
        (abs(a - b), i, j) for i, a in enumerate(first) for j, b in enumerate(second) if abs(a - b) <= max_dt
    )
    used_i, used_j, out = set(), set(), []
    for _, i, j in pairs:
        if i not in used_i and j not in used_j:
            used_i.add(i)
            used_j.add(j)
            out.append((i, j))
    return sorted(out)


def test_jittered_camera_stamps_match_nearest_ground_truth(rng):
    gt = 1305031102.0 + np.arange(600) * 0.01  # 100 Hz mocap
    frame_times = 1305031102.05 + np.arange(150) / 30.0
    est = frame_times + rng.uniform(-0.004, 0.004, size=150)
    i, j = associate_timestamps(est, gt)
    assert len(i) == 150 and np.array_equal(i, np.arange(150))
    np.testing.assert_array_equal(j, np.argmin(np.abs(gt[None, :] - est[:, None]), axis=1))
    assert np.all(np.abs(est[i] - gt[j]) <= 0.005 + 1e-9)


def test_matches_the_greedy_rule_on_random_unsorted_lists(rng):
    for _ in range(20):
        first = rng.uniform(0, 2, size=40)
        second = rng.uniform(0, 2, size=35)
        i, j = associate_timestamps(first, second, max_dt_s=0.03)
        assert list(zip(i.tolist(), j.tolist(), strict=True)) == _brute_force_greedy(first, second, 0.03)


def test_each_stamp_used_once_and_far_stamps_dropped():
    i, j = associate_timestamps([1.000, 1.004, 5.0], [1.003, 1.010])
    # 1.004 is closest to 1.003 (1 ms); 1.000 then takes 1.010 (10 ms); 5.0 has no partner.
    assert i.tolist() == [0, 1] and j.tolist() == [1, 0]


def test_offset_shifts_the_second_clock():
    i, j = associate_timestamps([10.0, 11.0], [0.0, 1.0], offset_s=10.0)
    assert i.tolist() == [0, 1] and j.tolist() == [0, 1]
    i, j = associate_timestamps([10.0, 11.0], [0.0, 1.0])
    assert len(i) == len(j) == 0


@pytest.mark.parametrize(("first", "max_dt"), [([0.0, np.nan], 0.02), ([0.0], -1.0), ([0.0], np.inf)])
def test_bad_input_raises(first, max_dt):
    with pytest.raises(DatasetError):
        associate_timestamps(first, [0.0], max_dt_s=max_dt)
