"""``mgslam run`` on a ROS 2 bag written from the synthetic room gives the folder's ATE."""

from __future__ import annotations

import json

from tests.unit.datasets.bag_writers import write_sequence_bag

from mgslam.cli import main
from mgslam.datasets import open_sequence


def _ate_m(run) -> float:
    return json.loads((run / "metrics.json").read_text())["evaluation"]["trajectory"]["ate_m"]["rmse"]


def test_ros2_bag_of_the_room_tracks_like_its_folder(small_room, tmp_path, capsys):
    bag = write_sequence_bag(open_sequence(small_room), tmp_path / "room_bag", ros2=True)
    for data, out in ((small_room, tmp_path / "folder_run"), (bag, tmp_path / "bag_run")):
        assert main(["run", str(data), "--no-map", "--out", str(out), "--no-progress"]) == 0
    assert (
        "bag topics: rgb /camera/color/image_raw, depth /camera/depth/image_rect_raw"
        in capsys.readouterr().out
    )
    folder_ate, bag_ate = _ate_m(tmp_path / "folder_run"), _ate_m(tmp_path / "bag_run")
    assert folder_ate < 0.02
    assert abs(bag_ate - folder_ate) < 1e-4, (folder_ate, bag_ate)  # within 0.01 cm
