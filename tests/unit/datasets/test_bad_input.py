"""Each bad data set of bad_inputs.py fails to open with one DatasetError sentence naming the file."""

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
