"""Bad data sets, each made from a good common-layout folder by one change (see writers.py).

Each maker takes the folder of ``write_common(root, n=4)`` and returns ``(file, problem)``: the file
the one-sentence error must name and a phrase it must contain. The loader tests
(tests/unit/datasets/test_bad_input.py) and the CLI tests (tests/unit/cli/test_cli_bad_input.py)
both run every maker.
"""

from __future__ import annotations

import json
import os
from pathlib import Path


def _intrinsics(root: Path, **changes) -> Path:
    path = root / "intrinsics.json"
    values = json.loads(path.read_text()) | changes
    path.write_text(json.dumps(values))
    return path


def _camera_yaml(root: Path, text: str) -> Path:
    """Replaces intrinsics.json by a camera.yaml of the same camera plus ``text``'s lines."""
    values = json.loads((root / "intrinsics.json").read_text())
    (root / "intrinsics.json").unlink()
    given = {line.split(":")[0] for line in text.splitlines()}
    lines = [f"{k}: {v}" for k, v in values.items() if k not in given and v is not None]
    path = root / "camera.yaml"
    path.write_text("\n".join(lines) + "\n" + text + "\n")
    return path


def distortion_of_three(root):
    return _intrinsics(root, distortion=[0.1, -0.2, 0.01]), "distortion must be a list of 4, 5, 8, 12 or 14"


def distortion_none_string(root):
    return _intrinsics(root, distortion="none"), "distortion must be a list of 4, 5, 8, 12 or 14 numbers"


def distortion_with_a_word(root):
    return _intrinsics(root, distortion=[0.1, "big", 0.0, 0.0]), "distortion[1] must be a number"


def intrinsics_not_utf8(root):
    path = root / "intrinsics.json"
    path.write_bytes(path.read_bytes().replace(b'"fx"', b'"f\xe9x"'))
    return path, "line 1 is not UTF-8 text (byte 0xe9)"


def camera_yaml_not_utf8(root):
    path = _camera_yaml(root, "# caf\xe9")
    path.write_bytes(path.read_bytes().replace("é".encode(), b"\xe9"))
    return path, "is not UTF-8 text (byte 0xe9)"


def yaml_float_tag_with_comma(root):
    return _camera_yaml(root, "fx: !!float 481,2"), "line 8, column 5: cannot read the !!float value '481,2'"


def yaml_timestamp_tag(root):
    return _camera_yaml(root, "fy: !!timestamp 2001-12-14"), "fy must be a number, got a date (2001-12-14)"


def yaml_bad_timestamp_tag(root):
    return _camera_yaml(root, "fy: !!timestamp soon"), "cannot read the !!timestamp value 'soon'"


def yaml_syntax_error(root):
    return _camera_yaml(root, "fx: [30.0, 30.0"), "YAML error at line"


def yaml_control_character(root):
    return _camera_yaml(root, "# a \x01 b"), "YAML error at character"


def yaml_python_object_tag(root):
    return _camera_yaml(
        root, "fx: !!python/object:os.system 1"
    ), "could not determine a constructor for the tag"


def yaml_width_not_whole(root):
    return _camera_yaml(root, "width: 32.5"), "width must be a whole number of pixels, got 32.5"


def json_width_boolean(root):
    return _intrinsics(root, width=True), "width must be a number, got true"


def json_height_huge(root):
    return _intrinsics(root, height=10**9), "height must be 1..65536 pixels"


def json_focal_too_large(root):
    path = root / "intrinsics.json"
    path.write_text(path.read_text().replace('"fx": 30.0', '"fx": 1' + "0" * 400))
    return path, "fx is too large"


def json_focal_nan(root):
    path = root / "intrinsics.json"
    path.write_text(path.read_text().replace('"fx": 30.0', '"fx": NaN'))
    return path, "fx is NaN or infinite"


def json_depth_scale_word(root):
    return _intrinsics(root, depth_scale="mm"), "depth_scale must be a number, got the string 'mm'"


def json_syntax_error(root):
    path = root / "intrinsics.json"
    path.write_text(path.read_text()[:-1])
    return path, "JSON syntax error at line 1, column"


def associations_bad_second_timestamp(root):
    path = root / "associations.txt"
    path.write_text("0.0 rgb/000000.png 0.0 depth/000000.png\n0.033 rgb/000001.png 0,033 depth/000001.png\n")
    return path, "associations.txt:2: timestamp in column 3 '0,033' is not a number"


def rgb_list_without_depth_list(root):
    (root / "depth.txt").unlink()
    return root / "depth.txt", "depth.txt: not found; a folder with rgb.txt (TUM RGB-D or common layout) also"


def rgb_list_is_a_folder(root):
    (root / "rgb.txt").unlink()
    (root / "rgb.txt").mkdir()
    return root / "rgb.txt", "expected a list file, found a folder"


def rgb_list_symlink_loop(root):
    (root / "rgb.txt").unlink()
    os.symlink("rgb.txt", root / "rgb.txt")
    return root / "rgb.txt", "cannot read the list file (Too many levels of symbolic links)"


def timestamp_overflow(root):
    path = root / "rgb.txt"
    path.write_text(path.read_text().replace("0.033333", "1e400"))
    return path, "rgb.txt:4: timestamp is NaN or infinite"


def manhattan_file_not_utf8(root):
    (root / "scene").mkdir()
    path = root / "scene" / "manhattan.json"
    path.write_bytes(b'{"world_from_manhattan": "\xff"}')
    return path, "line 1 is not UTF-8 text (byte 0xff)"


def groundtruth_is_a_folder(root):
    (root / "groundtruth.txt").unlink()
    (root / "groundtruth.txt").mkdir()
    return root / "groundtruth.txt", "expected a trajectory file, found a folder"


#: Every maker, in the order the tests list them.
BAD_DATASETS = (
    distortion_of_three,
    distortion_none_string,
    distortion_with_a_word,
    intrinsics_not_utf8,
    camera_yaml_not_utf8,
    yaml_float_tag_with_comma,
    yaml_timestamp_tag,
    yaml_bad_timestamp_tag,
    yaml_syntax_error,
    yaml_control_character,
    yaml_python_object_tag,
    yaml_width_not_whole,
    json_width_boolean,
    json_height_huge,
    json_focal_too_large,
    json_focal_nan,
    json_depth_scale_word,
    json_syntax_error,
    associations_bad_second_timestamp,
    rgb_list_without_depth_list,
    rgb_list_is_a_folder,
    rgb_list_symlink_loop,
    timestamp_overflow,
    manhattan_file_not_utf8,
    groundtruth_is_a_folder,
)
