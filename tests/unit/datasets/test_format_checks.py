"""Format checks at open and at read: one DatasetError sentence naming the file and the problem."""

import json

import numpy as np
import pytest
from tests.unit.datasets.writers import (
    CAMERA,
    HEIGHT,
    WIDTH,
    corrupt_png_data,
    write_common,
    write_replica,
    write_scannet,
)

from mgslam.datasets import detect_format, open_sequence
from mgslam.datasets.imagefiles import check_image_file
from mgslam.errors import ConfigError, DatasetError
from mgslam.io.images import write_depth_png
from mgslam.types import Camera


def test_missing_folder(tmp_path):
    with pytest.raises(DatasetError, match=r"nothere: dataset folder not found"):
        open_sequence(tmp_path / "nothere")


def test_unknown_layout_lists_what_was_looked_for(tmp_path):
    (tmp_path / "x").mkdir()
    with pytest.raises(DatasetError) as info:
        detect_format(tmp_path / "x")
    message = str(info.value)
    assert message.startswith(f"{tmp_path / 'x'}: unknown dataset layout; looked for")
    for clue in ("rgb.txt", "intrinsics.json", "associations.txt", "traj.txt", "intrinsic/"):
        assert clue in message


def test_empty_rgb_list(tmp_path):
    root = write_common(tmp_path / "s", n=2)
    (root / "rgb.txt").write_text("# color images\n# timestamp filename\n")
    with pytest.raises(DatasetError, match=r"rgb\.txt: lists no frames"):
        open_sequence(root)


def test_missing_listed_files_are_named(tmp_path):
    root = write_common(tmp_path / "s", n=4)
    (root / "rgb" / "000002.png").unlink()
    (root / "rgb" / "000003.png").unlink()
    with pytest.raises(
        DatasetError, match=r"rgb\.txt: 2 of 4 listed files are missing: .*000002\.png, .*000003\.png"
    ):
        open_sequence(root)


def test_a_listed_name_the_os_refuses_is_reported_as_missing(tmp_path):
    root = write_common(tmp_path / "s", n=2)
    too_long = "9" * 400 + ".png"  # over NAME_MAX: stat() raises ENAMETOOLONG
    rows = (root / "rgb.txt").read_text().splitlines()
    rows[-1] = rows[-1].split()[0] + f" rgb/{too_long}"
    (root / "rgb.txt").write_text("\n".join(rows) + "\n")
    with pytest.raises(DatasetError, match=r"rgb\.txt: 1 of 2 listed files are missing: .*9999\.png"):
        open_sequence(root)


def test_depth_of_another_size_is_caught_at_open_and_at_read(tmp_path):
    root = write_common(tmp_path / "s", n=3)
    write_depth_png(root / "depth" / "000002.png", np.ones((HEIGHT // 2, WIDTH // 2), np.float32), 5000.0)
    seq = open_sequence(root)  # the first frame is fine
    with pytest.raises(
        DatasetError, match=r"000002\.png: depth image is 16x12 but the colour image .* is 32x24"
    ):
        seq[2]
    write_depth_png(root / "depth" / "000000.png", np.ones((HEIGHT // 2, WIDTH // 2), np.float32), 5000.0)
    with pytest.raises(DatasetError, match=r"depth/000000\.png: depth image is 16x12"):
        open_sequence(root)


def test_corrupt_png_names_the_file(tmp_path):
    root = write_common(tmp_path / "s", n=2)
    corrupt_png_data(root / "depth" / "000000.png")
    with pytest.raises(
        DatasetError, match=r"depth/000000\.png: corrupt PNG \(checksum mismatch in the IDAT chunk\)"
    ):
        open_sequence(root)


@pytest.mark.parametrize(
    ("content", "problem"),
    [
        (b"", "image file is empty"),
        (b"\x89PNG\r\n\x1a\n\x00\x00\x00\x0dIHDR\x00\x00", "truncated inside the IHDR chunk"),
        (b"GIF89a....", "does not start with the PNG signature"),
    ],
)
def test_png_container_problems(tmp_path, content, problem):
    path = tmp_path / "x.png"
    path.write_bytes(content)
    with pytest.raises(DatasetError, match=problem):
        check_image_file(path)


def test_truncated_png_and_jpeg(tmp_path):
    root = write_replica(tmp_path / "Replica" / "room0", n=2)
    for name, problem in (
        ("depth000001.png", "no IEND chunk"),
        ("frame000001.jpg", "no end-of-image marker"),
    ):
        path = root / "results" / name
        data = path.read_bytes()
        cut = data.index(b"IEND") - 4 if name.endswith(".png") else len(data) - 2
        path.write_bytes(data[:cut])
        with pytest.raises(DatasetError, match=problem):
            check_image_file(path)


def test_nan_in_groundtruth(tmp_path):
    root = write_common(tmp_path / "s", n=3)
    lines = (root / "groundtruth.txt").read_text().splitlines()
    lines[-1] = "0.066667 nan 0 0 0 0 0 1"
    (root / "groundtruth.txt").write_text("\n".join(lines) + "\n")
    with pytest.raises(DatasetError, match=r"groundtruth\.txt:\d+: contains NaN"):
        open_sequence(root)


def test_intrinsics_of_another_size(tmp_path):
    root = write_common(tmp_path / "s", n=2)
    intrinsics = json.loads((root / "intrinsics.json").read_text())
    intrinsics.update(width=640, height=480)
    (root / "intrinsics.json").write_text(json.dumps(intrinsics))
    with pytest.raises(
        DatasetError, match=r"intrinsics\.json: intrinsics are for 640x480 images but .* is 32x24"
    ):
        open_sequence(root)
    wrong_centre = Camera(30.0, 30.0, 31.0, 23.0, WIDTH, HEIGHT)
    with pytest.raises(DatasetError, match=r"camera override: principal point .* far from the centre"):
        open_sequence(root, camera=wrong_centre)


def test_scannet_colour_intrinsics_on_depth_sized_frames_are_rejected(tmp_path):
    root = write_scannet(tmp_path / "scene", n=2)
    colour_k = (root / "intrinsic" / "intrinsic_color.txt").read_text()
    (root / "intrinsic" / "intrinsic_depth.txt").write_text(
        colour_k.replace("3.150000000000000000e+01", "6e+01")
    )
    with pytest.raises(DatasetError, match=r"intrinsic_depth\.txt: principal point"):
        open_sequence(root)


def test_wrong_depth_scale_is_caught(tmp_path):
    root = write_common(tmp_path / "s", n=2, depth_scale=5000.0)
    with pytest.raises(DatasetError, match=r"median depth is .* with depth scale 1 units per metre"):
        open_sequence(root, depth_scale=1.0)
    with pytest.raises(ConfigError, match="depth scale override must be a positive number"):
        open_sequence(root, depth_scale=-3.0)


def test_replica_trajectory_shorter_than_the_frames(tmp_path):
    root = write_replica(tmp_path / "Replica" / "room0", n=3)
    lines = (root / "traj.txt").read_text().splitlines()
    (root / "traj.txt").write_text("\n".join(lines[:2]))
    with pytest.raises(DatasetError, match=r"traj\.txt: has 2 poses but .* holds frame 2"):
        open_sequence(root)


def test_label_ids_are_checked(tmp_path):
    import cv2

    root = write_common(tmp_path / "s", n=2, semantics=True)
    cv2.imwrite(str(root / "semantic" / "000001.png"), np.full((HEIGHT, WIDTH), 9, np.uint8))
    seq = open_sequence(root)
    with pytest.raises(DatasetError, match=r"semantic/000001\.png: label image has class id 9"):
        seq[1]


def test_errors_are_one_sentence_without_newlines(tmp_path):
    root = write_common(tmp_path / "s", n=2)
    (root / "depth.txt").write_text("0.0\n")
    with pytest.raises(DatasetError) as info:
        open_sequence(root, camera=CAMERA)
    assert "\n" not in str(info.value) and "depth.txt:1: expected at least 2 columns" in str(info.value)
