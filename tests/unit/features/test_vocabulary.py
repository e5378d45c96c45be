"""Vocabulary: k-majority training on known clusters, tf-idf, L1 scoring, the file format."""

from __future__ import annotations

import struct
import zlib

import numpy as np
import pytest

from mgslam.features.types import FeatureInputError
from mgslam.features.vocabulary import BowVector, Vocabulary, bow_score
from mgslam.features.vocabulary_file import (
    VocabularyFileError,
    default_vocabulary,
    load_vocabulary,
    save_vocabulary,
    tree_problem,
    vocabulary_bytes,
)
from mgslam.features.vocabulary_training import TrainingSettings, k_majority, train_vocabulary


def _noisy_copies(rng, prototype, n, flips):
    bits = np.unpackbits(np.repeat(prototype[None], n, 0), axis=1)
    for row in bits:
        row[rng.choice(256, flips, replace=False)] ^= 1
    return np.packbits(bits, axis=1)


def _clustered(rng, k=6, per=60, flips=12):
    prototypes = rng.integers(0, 256, (k, 32), dtype=np.uint8)
    desc = np.concatenate([_noisy_copies(rng, p, per, flips) for p in prototypes])
    return prototypes, desc, np.repeat(np.arange(k), per)


def test_k_majority_recovers_well_separated_clusters(rng):
    prototypes, desc, truth = _clustered(rng)
    centres, labels = k_majority(desc, 6, 10, np.random.default_rng(0))
    assert centres.shape == (6, 32)
    # each found cluster is exactly one true cluster, and its majority centre is the prototype
    for c in range(6):
        members = truth[labels == c]
        assert np.all(members == members[0])
        np.testing.assert_array_equal(centres[c], prototypes[members[0]])


def test_words_and_tf_idf_follow_the_closed_form(rng):
    prototypes, desc, truth = _clustered(rng, k=4, per=30)
    # image 0 sees clusters 0,1; image 1 sees 0,2; image 2 sees 0,3: cluster 0 is in every image
    images = [np.concatenate([desc[truth == 0][:10], desc[truth == j]]) for j in (1, 2, 3)]
    v = train_vocabulary(images, TrainingSettings(branching=4, depth=1, seed=2))
    assert v.n_words == 4 and v.n_training_images == 3
    word_of = {j: int(v.words(prototypes[j : j + 1])[0]) for j in range(4)}
    assert len(set(word_of.values())) == 4
    words, nodes = v.words_and_nodes(prototypes, 1)
    np.testing.assert_array_equal(words, [word_of[j] for j in range(4)])
    np.testing.assert_array_equal(v.node_word[nodes], words)  # depth 1: the level-1 node is the leaf
    assert v.word_idf[word_of[0]] == pytest.approx(0.0)
    for j in (1, 2, 3):
        assert v.word_idf[word_of[j]] == pytest.approx(np.log(3.0))
    # bow of image 0: word 0 has idf 0 (dropped), word 1 carries all the weight
    b = v.bow(images[0])
    np.testing.assert_array_equal(b.word_ids, [word_of[1]])
    np.testing.assert_allclose(b.weights, [1.0])
    # a mixed image: tf 2/3 and 1/3 of words 2 and 3 with equal idf -> weights 2/3, 1/3
    mixed = np.concatenate([desc[truth == 2][:20], desc[truth == 3][:10]])
    b = v.bow(mixed)
    expected = {word_of[2]: 2 / 3, word_of[3]: 1 / 3}
    np.testing.assert_allclose(b.weights, [expected[w] for w in b.word_ids])


def _bow(d: dict[int, float]) -> BowVector:
    ids = np.array(sorted(d), np.int32)
    return BowVector(ids, np.array([d[i] for i in ids]))


def test_l1_score_closed_form(rng):
    a = _bow({0: 0.5, 1: 0.5})
    b = _bow({1: 0.25, 2: 0.75})
    assert bow_score(a, b) == pytest.approx(0.25)
    assert bow_score(a, a) == pytest.approx(1.0)
    assert bow_score(a, _bow({5: 1.0})) == 0.0
    for _ in range(20):  # equals DBoW2's 1 - |a - b|_1 / 2 on dense vectors
        x, y = rng.random(30) * (rng.random(30) < 0.4), rng.random(30) * (rng.random(30) < 0.4)
        x, y = x / x.sum(), y / y.sum()
        bx = BowVector(np.flatnonzero(x).astype(np.int32), x[x > 0])
        by = BowVector(np.flatnonzero(y).astype(np.int32), y[y > 0])
        assert bow_score(bx, by) == pytest.approx(1 - 0.5 * np.abs(x - y).sum())


def test_training_is_deterministic_and_refuses_bad_input(rng):
    images = [rng.integers(0, 256, (200, 32), dtype=np.uint8) for _ in range(3)]
    s = TrainingSettings(branching=5, depth=2, seed=4)
    a, b = train_vocabulary(images, s), train_vocabulary(images, s)
    assert vocabulary_bytes(a) == vocabulary_bytes(b)
    assert 5 < a.n_words <= 25 and tree_problem(a) == ""
    with pytest.raises(FeatureInputError, match="D×32 uint8"):
        train_vocabulary([np.zeros((5, 16), np.uint8)])
    with pytest.raises(FeatureInputError, match="at least 2"):
        train_vocabulary([np.zeros((1, 32), np.uint8)])
    with pytest.raises(FeatureInputError, match="N×32 uint8"):
        a.bow(np.zeros((3, 32), np.float32))


@pytest.fixture
def small_vocabulary(rng) -> Vocabulary:
    images = [rng.integers(0, 256, (150, 32), dtype=np.uint8) for _ in range(3)]
    return train_vocabulary(images, TrainingSettings(branching=4, depth=2, seed=0))


def test_file_round_trip(tmp_path, small_vocabulary, rng):
    path = tmp_path / "v.bin"
    size = save_vocabulary(small_vocabulary, path)
    assert size == path.stat().st_size
    loaded = load_vocabulary(path)
    desc = rng.integers(0, 256, (100, 32), dtype=np.uint8)
    np.testing.assert_array_equal(loaded.words(desc), small_vocabulary.words(desc))
    np.testing.assert_array_equal(loaded.word_idf, small_vocabulary.word_idf)
    assert (loaded.branching, loaded.depth, loaded.n_training_images) == (4, 2, 3)
    assert not list(tmp_path.glob(".*.tmp"))  # atomic write leaves no temporary file


def _with_crc(body: bytes) -> bytes:
    return body + struct.pack("<I", zlib.crc32(body))


def test_corrupt_and_foreign_files_are_refused(tmp_path, small_vocabulary):
    data = vocabulary_bytes(small_vocabulary)
    cases = {
        "corrupt.bin": (data[:100] + bytes([data[100] ^ 1]) + data[101:], "checksum"),
        "short.bin": (data[:-10], "truncated"),
        "foreign.bin": (b"\x89PNG\r\n\x1a\n" + data[8:], "not an mgslam vocabulary"),
        "version.bin": (_with_crc(data[:10] + struct.pack("<H", 99) + data[12:-4]), "version 99"),
    }
    # a valid checksum over a broken tree: the root's first child points at itself
    broken = bytearray(data[:-4])
    m = small_vocabulary.n_nodes
    struct.pack_into("<i", broken, 48 + 32 * m, 0)
    cases["tree.bin"] = (_with_crc(bytes(broken)), "inconsistent vocabulary tree")
    for name, (content, message) in cases.items():
        (tmp_path / name).write_bytes(content)
        with pytest.raises(VocabularyFileError, match=message) as info:
            load_vocabulary(tmp_path / name)
        assert name in str(info.value)
    with pytest.raises(VocabularyFileError, match="not found"):
        load_vocabulary(tmp_path / "missing.bin")


def test_default_vocabulary_is_shipped_and_small():
    from importlib import resources

    v = default_vocabulary()
    ref = resources.files("mgslam.features").joinpath("data", "orb_vocabulary.bin")
    assert len(ref.read_bytes()) < 1_000_000
    assert v.branching == 10 and v.depth == 4
    assert v.n_words > 3000 and v.n_training_images >= 100
    assert np.all(v.word_idf >= 0)
