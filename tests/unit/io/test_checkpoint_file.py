"""The checkpoint file: plain arrays and a JSON header, exact round trips, no pickle ever loaded."""

from __future__ import annotations

import io
import json
import pickle
import zipfile

import numpy as np
import pytest
import torch

from mgslam.io.checkpoint_file import (
    CHECKPOINT_VERSION,
    CheckpointError,
    read_checkpoint,
    refuse_legacy_checkpoint,
    rewrite_checkpoint_meta,
    write_checkpoint,
)


def _tree():
    rng = np.random.default_rng(0)
    return {
        "params": {"means": torch.randn(5, 3), "ids": torch.arange(5)},
        "generator": torch.Generator().manual_seed(7).get_state(),
        "keyframes": [
            {"kf_id": 3, "rgb": rng.integers(0, 255, (4, 6, 3), dtype=np.uint8), "semantics": None},
            {"kf_id": 4, "rgb": rng.integers(0, 255, (4, 6, 3), dtype=np.uint8), "semantics": None},
        ],
        "step": torch.tensor(12.0),
        "extent": 1.0 / 3.0,
        "name": "map",
        "pair": (1, 2),
        "flag": True,
    }


def test_round_trip_is_exact_and_keeps_tensors_apart_from_arrays(tmp_path):
    path = tmp_path / "c.npz"
    tree = _tree()
    write_checkpoint(path, {"n_messages": 9, "nan": float("nan")}, tree)
    data = read_checkpoint(path, tensor_from_array=lambda a: torch.from_numpy(a.copy()))
    assert data.meta["n_messages"] == 9 and np.isnan(data.meta["nan"])
    back = data.tree
    assert torch.equal(back["params"]["means"], tree["params"]["means"])
    assert back["params"]["ids"].dtype == torch.int64
    assert torch.equal(back["generator"], tree["generator"]) and back["generator"].dtype == torch.uint8
    assert back["step"].shape == () and back["step"].item() == 12.0
    for got, want in zip(back["keyframes"], tree["keyframes"], strict=True):
        assert isinstance(got["rgb"], np.ndarray) and got["rgb"].dtype == np.uint8
        np.testing.assert_array_equal(got["rgb"], want["rgb"])
        assert got["kf_id"] == want["kf_id"] and got["semantics"] is None
    assert back["extent"] == 1.0 / 3.0 and back["name"] == "map" and back["pair"] == [1, 2]
    assert back["flag"] is True
    assert read_checkpoint(path, meta_only=True).tree is None


def test_rewriting_the_meta_keeps_the_arrays(tmp_path):
    path = tmp_path / "c.npz"
    tree = _tree()
    write_checkpoint(path, {"stages_done": []}, tree)
    rewrite_checkpoint_meta(path, {"stages_done": ["mapping"]})
    data = read_checkpoint(path, tensor_from_array=torch.from_numpy)
    assert data.meta == {"stages_done": ["mapping"]}
    assert torch.equal(data.tree["params"]["means"], tree["params"]["means"])


def test_object_arrays_and_foreign_values_are_not_written(tmp_path):
    with pytest.raises(TypeError, match="numbers"):
        write_checkpoint(tmp_path / "c.npz", {}, {"x": np.array([object()], dtype=object)})
    with pytest.raises(TypeError, match="arrays, numbers"):
        write_checkpoint(tmp_path / "c.npz", {}, {"x": {1, 2}})
    assert not (tmp_path / "c.npz").exists()


class _Boom:
    def __reduce__(self):
        return (exec, ("import pathlib; pathlib.Path('PWNED').write_text('x')",))


def test_a_pickle_inside_the_archive_is_never_loaded(tmp_path, monkeypatch):
    """An archive whose member is a pickled object (dtype object) is refused, not executed."""
    monkeypatch.chdir(tmp_path)
    valid = tmp_path / "valid.npz"
    write_checkpoint(valid, {}, {"x": np.zeros(3)})
    buffer = io.BytesIO()
    np.save(buffer, np.array([_Boom()], dtype=object), allow_pickle=True)
    path = tmp_path / "c.npz"
    with zipfile.ZipFile(valid) as source, zipfile.ZipFile(path, "w") as archive:
        archive.writestr("__header__.npy", source.read("__header__.npy"))
        archive.writestr("a0.npy", buffer.getvalue())  # the array is now a pickle
    with pytest.raises(CheckpointError, match="unreadable"):
        read_checkpoint(path)
    assert not (tmp_path / "PWNED").exists()


def test_corrupt_truncated_foreign_and_future_files_are_refused(tmp_path):
    path = tmp_path / "c.npz"
    write_checkpoint(path, {"a": 1}, {"x": np.arange(1000.0)})
    data = path.read_bytes()
    truncated = tmp_path / "t.npz"
    truncated.write_bytes(data[: len(data) // 2])
    with pytest.raises(CheckpointError, match="unreadable or truncated"):
        read_checkpoint(truncated)
    foreign = tmp_path / "f.npz"
    np.savez(foreign, x=np.zeros(2))
    with pytest.raises(CheckpointError, match="not an mgslam checkpoint"):
        read_checkpoint(foreign)
    with pytest.raises(CheckpointError, match="not found"):
        read_checkpoint(tmp_path / "missing.npz")
    future = tmp_path / "v.npz"
    header = {"format": "mgslam-checkpoint", "version": CHECKPOINT_VERSION + 1, "meta": {}, "tree": None}
    header = np.frombuffer(json.dumps(header).encode(), dtype=np.uint8)
    np.savez(future, __header__=header)
    with pytest.raises(CheckpointError, match=f"version {CHECKPOINT_VERSION + 1}"):
        read_checkpoint(future)


def test_the_old_pickle_checkpoint_is_refused_with_one_sentence(tmp_path):
    (tmp_path / "mapper.pt").write_bytes(pickle.dumps(_Boom()))
    with pytest.raises(CheckpointError) as error:
        refuse_legacy_checkpoint(tmp_path)
    message = str(error.value)
    assert "mapper.pt" in message and "older mgslam" in message and "--overwrite" in message
    assert message.count(". ") == 0 and "\n" not in message
