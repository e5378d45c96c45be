import numpy as np
import pytest

from mgslam.errors import DatasetError
from mgslam.geometry import exp_se3
from mgslam.io.trajectory import read_tum_trajectory, write_tum_trajectory


def test_round_trip(tmp_path, rng):
    poses = np.stack([exp_se3(rng.normal(size=6)) for _ in range(7)])
    stamps = np.arange(7) / 30.0
    write_tum_trajectory(tmp_path / "t.txt", stamps, poses, header="test")
    read_stamps, read_poses = read_tum_trajectory(tmp_path / "t.txt")
    np.testing.assert_allclose(read_stamps, stamps, atol=1e-6)
    np.testing.assert_allclose(read_poses, poses, atol=1e-6)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("", "no poses"),
        ("0 1 2 3 0 0 0\n", "expected 8 numbers"),
        ("0 1 2 nan 0 0 0 1\n", "NaN"),
        ("0 1 2 3 0 0 0 0\n", "quaternion is zero"),
        ("0 1 2 x 0 0 0 1\n", "not a number"),
    ],
)
def test_bad_files_name_file_and_problem(tmp_path, text, message):
    path = tmp_path / "groundtruth.txt"
    path.write_text("# header\n" + text)
    with pytest.raises(DatasetError, match=message) as info:
        read_tum_trajectory(path)
    assert str(path) in str(info.value)
