"""Each bad data set of bad_inputs.py fails to open with one DatasetError sentence naming the file."""

import logging

import pytest
from tests.unit.datasets.bad_inputs import BAD_DATASETS
from tests.unit.datasets.writers import write_common

from mgslam.datasets import open_sequence
from mgslam.datasets.summary import summarize
from mgslam.errors import DatasetError


@pytest.mark.parametrize("make_bad", BAD_DATASETS, ids=lambda f: f.__name__)
def test_bad_dataset_is_one_sentence_naming_the_file(tmp_path, make_bad):
    root = write_common(tmp_path / "seq", n=4)
    bad_file, problem = make_bad(root)
    with pytest.raises(DatasetError) as info:
        summarize(open_sequence(root), sample_frames=1)  # info also reads scene/manhattan.json
    message = str(info.value)
    assert message.startswith(str(bad_file)), message
    assert problem in message, message
    assert "\n" not in message


def test_associations_pairing_far_apart_images_are_warned_about(tmp_path, caplog):
    root = write_common(tmp_path / "seq", n=4)
    rows = [
        f"{i / 30:.6f} rgb/{i:06d}.png {j / 30:.6f} depth/{j:06d}.png" for i, j in enumerate([0, 1, 3, 2])
    ]
    (root / "associations.txt").write_text("\n".join(rows) + "\n")
    with caplog.at_level(logging.WARNING):
        sequence = open_sequence(root)
    assert len(sequence) == 4
    assert (
        "associations.txt: 2 of 4 rows pair images taken more than 0.02 s apart (largest gap 0.033 s"
        in caplog.text
    )


def test_an_associations_folder_is_not_silently_ignored(tmp_path):
    root = write_common(tmp_path / "seq", n=2)
    (root / "associations.txt").mkdir()
    with pytest.raises(DatasetError, match=r"associations\.txt: expected a list file, found a folder"):
        open_sequence(root)


def test_a_looping_dataset_link_is_named_as_such(tmp_path):
    (tmp_path / "seq").symlink_to(tmp_path / "seq")
    with pytest.raises(DatasetError, match=r"seq: dataset folder is a broken or looping symbolic link$"):
        open_sequence(tmp_path / "seq")
