"""``mgslam vocab train`` on a folder of textured images; bad folders exit 2 with one sentence."""

from __future__ import annotations

import cv2
import numpy as np

from mgslam.cli import main
from mgslam.features.vocabulary_file import load_vocabulary


def _textured_images(folder, rng, n=4):
    (folder / "rgb").mkdir(parents=True)
    for i in range(n):
        img = cv2.resize(
            rng.integers(0, 256, (30, 40), dtype=np.uint8), (320, 240), interpolation=cv2.INTER_NEAREST
        )
        cv2.imwrite(str(folder / "rgb" / f"{i:03d}.png"), np.repeat(img[..., None], 3, axis=2))


def test_vocab_train_writes_a_loadable_vocabulary(tmp_path, rng, capsys):
    _textured_images(tmp_path / "seq", rng)
    out = tmp_path / "v.bin"
    code = main(
        ["vocab", "train", str(tmp_path / "seq"), "--out", str(out), "--branching", "4", "--depth", "2"]
    )
    assert code == 0
    v = load_vocabulary(out)
    assert (v.branching, v.depth, v.n_training_images) == (4, 2, 4)
    assert 4 < v.n_words <= 16
    assert f"wrote {out}" in capsys.readouterr().out


def test_vocab_train_refuses_a_missing_or_empty_folder(tmp_path, capsys):
    assert main(["vocab", "train", str(tmp_path / "nope"), "--out", str(tmp_path / "v.bin")]) == 2
    assert "not a folder of images" in capsys.readouterr().err
    (tmp_path / "empty").mkdir()
    assert main(["vocab", "train", str(tmp_path / "empty"), "--out", str(tmp_path / "v.bin")]) == 2
    assert "no images" in capsys.readouterr().err
    assert not (tmp_path / "v.bin").exists()
