"""Frames listed out of timestamp order are sorted (a warning counts the moved rows); repeated
timestamps are dropped (a warning counts them); strict mode refuses both."""

import logging

import numpy as np
import pytest
from tests.unit.datasets.writers import write_common

from mgslam.cli import main
from mgslam.datasets import open_sequence
from mgslam.datasets.frame_order import timestamp_order
from mgslam.errors import DatasetError


def test_sorted_unique_timestamps_are_kept_as_they_are(caplog):
    with caplog.at_level(logging.WARNING):
        assert timestamp_order(np.arange(5) / 30.0, "x").tolist() == [0, 1, 2, 3, 4]
    assert caplog.records == []


def test_out_of_order_rows_are_sorted_and_counted(caplog):
    stamps = np.array([0.0, 0.2, 0.1, 0.3, 0.5, 0.4])
    with caplog.at_level(logging.WARNING):
        order = timestamp_order(stamps, "list.txt")
    assert order.tolist() == [0, 2, 1, 3, 5, 4]
    assert np.all(np.diff(stamps[order]) > 0)
    (record,) = caplog.records
    assert record.getMessage() == (
        "list.txt: timestamps go backwards at frame 2 (0.100000 s after 0.200000 s); "
        "4 of 6 frames are out of order; sorted them by timestamp"
    )
    with pytest.raises(
        DatasetError, match=r"^list\.txt: timestamps go backwards at frame 2 .*strict mode\)$"
    ):
        timestamp_order(stamps, "list.txt", strict=True)


def test_repeated_timestamps_keep_the_first_listed(caplog):
    stamps = np.array([0.0, 0.1, 0.1, 0.2, 0.0])
    with caplog.at_level(logging.WARNING):
        order = timestamp_order(stamps, "list.txt")
    assert order.tolist() == [0, 1, 3]
    assert "2 of 5 frames repeat an earlier frame's timestamp (first: 0.000000 s)" in caplog.text
    with pytest.raises(DatasetError, match=r"repeat an earlier frame's timestamp"):
        timestamp_order(np.array([0.0, 0.1, 0.1]), "list.txt", strict=True)


def _shuffle_lists(root, permutation):
    for name in ("rgb.txt", "depth.txt"):
        lines = (root / name).read_text().splitlines()
        header, rows = lines[:2], lines[2:]
        (root / name).write_text("\n".join(header + [rows[i] for i in permutation]) + "\n")


def test_a_shuffled_sequence_is_delivered_as_the_ordered_one(tmp_path, caplog):
    ordered = open_sequence(write_common(tmp_path / "a", n=8))
    root = write_common(tmp_path / "b", n=8)
    _shuffle_lists(root, [3, 0, 7, 1, 2, 6, 5, 4])
    with caplog.at_level(logging.WARNING):
        shuffled = open_sequence(root)
    assert "8 of 8 frames are out of order; sorted them by timestamp" in caplog.text
    np.testing.assert_array_equal(shuffled.timestamps, ordered.timestamps)
    assert [f.rgb.name for f in shuffled.files] == [f.rgb.name for f in ordered.files]
    for i in (0, 5, 7):  # ground truth follows its frame
        np.testing.assert_array_equal(shuffled[i].world_from_cam, ordered[i].world_from_cam)
        np.testing.assert_array_equal(shuffled[i].depth, ordered[i].depth)
    with pytest.raises(DatasetError, match=r"\(rgb\.txt\): timestamps go backwards at frame 1"):
        open_sequence(root, strict=True)


def test_info_reports_the_true_rate_of_a_shuffled_30_hz_sequence(tmp_path, capsys):
    root = write_common(tmp_path / "s", n=6)
    _shuffle_lists(root, [5, 1, 0, 3, 2, 4])
    assert main(["info", str(root)]) == 0
    assert "0.17 s, 30.0 Hz" in capsys.readouterr().out
    assert main(["info", str(root), "--strict"]) == 2
    assert "timestamps go backwards at frame 1 (0.033333 s after 0.166667 s)" in capsys.readouterr().err


def test_a_repeated_row_is_dropped(tmp_path, caplog):
    root = write_common(tmp_path / "s", n=4)
    for name in ("rgb.txt", "depth.txt"):
        lines = (root / name).read_text().splitlines()
        (root / name).write_text("\n".join([*lines, lines[3]]) + "\n")
    with caplog.at_level(logging.WARNING):
        sequence = open_sequence(root)
    assert len(sequence) == 4 and np.all(np.diff(sequence.timestamps) > 0)
    assert "1 of 5 frames repeat an earlier frame's timestamp" in caplog.text
