"""lines.txt: round trip, lengths, bad files."""

from __future__ import annotations

import numpy as np
import pytest

from mgslam.errors import DatasetError
from mgslam.io.line_landmarks import LineLandmarks, read_line_landmarks, write_line_landmarks


def test_round_trip_keeps_endpoints_and_counts(tmp_path):
    rng = np.random.default_rng(0)
    lines = LineLandmarks(rng.uniform(-3, 3, (5, 2, 3)), np.array([1, 2, 3, 4, 5]))
    write_line_landmarks(tmp_path / "lines.txt", lines)
    back = read_line_landmarks(tmp_path / "lines.txt")
    np.testing.assert_allclose(back.endpoints_in_world, lines.endpoints_in_world, atol=1e-6)
    np.testing.assert_array_equal(back.n_obs, lines.n_obs)


def test_empty_file_reads_as_no_lines(tmp_path):
    write_line_landmarks(tmp_path / "lines.txt", LineLandmarks(np.zeros((0, 2, 3)), np.zeros(0, np.int64)))
    assert len(read_line_landmarks(tmp_path / "lines.txt")) == 0


def test_lengths_and_from_rows():
    lines = LineLandmarks.from_rows(np.array([[0, 0, 0, 3, 4, 0], [1, 1, 1, 1, 1, 2]]), np.array([2, 1]))
    np.testing.assert_allclose(lines.lengths_m, [5.0, 1.0])
    assert lines.endpoints_in_world.shape == (2, 2, 3)


@pytest.mark.parametrize(
    "text", ["1 2 3 4 5 6\n", "1 2 3 4 5 6 x\n", "1 2 3 nan 5 6 1\n", "1 2 3 4 5 6 -1\n"]
)
def test_malformed_rows_name_file_and_line(tmp_path, text):
    path = tmp_path / "lines.txt"
    path.write_text("# header\n" + text)
    with pytest.raises(DatasetError, match=r"lines\.txt:2"):
        read_line_landmarks(path)


def test_missing_file(tmp_path):
    with pytest.raises(DatasetError, match="no line landmarks"):
        read_line_landmarks(tmp_path / "lines.txt")
