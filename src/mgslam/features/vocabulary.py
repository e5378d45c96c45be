"""Bag-of-words place recognition over ORB descriptors (DBoW2 style: tree, tf-idf, L1 score).

A :class:`Vocabulary` is a tree of binary descriptors with branching factor ``k`` and depth
``L`` (trained by hierarchical k-majority in :mod:`mgslam.features.vocabulary_training`); its
leaves are the words. An image's descriptors become a :class:`BowVector`: each word weighted by
tf-idf, ``(n_w / n) * log(N / N_w)`` with ``n_w`` of the image's ``n`` descriptors falling in word
``w`` and ``N_w`` of the ``N`` training images containing it, then L1-normalised. Two vectors
score ``s(a, b) = 1 - |a - b|_1 / 2 = sum_w min(a_w, b_w)`` in [0, 1] (DBoW2's L1 score;
1 = the same words in the same proportions, 0 = no word in common).

Files: :func:`mgslam.features.vocabulary_file.save_vocabulary` / ``load_vocabulary``;
:func:`~mgslam.features.vocabulary_file.default_vocabulary` loads the one shipped in the package.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mgslam.features.types import FeatureInputError
from mgslam.ops.vocabulary import vocabulary_lookup


@dataclass(frozen=True)
class BowVector:
    """A sparse, L1-normalised bag-of-words vector.

    Attributes:
        word_ids: K int32 word ids, sorted, unique.
        weights: K float64 tf-idf weights, positive, summing to 1 (empty: no word carries weight).
    """

    word_ids: np.ndarray
    weights: np.ndarray

    def __len__(self) -> int:
        return int(self.word_ids.shape[0])


@dataclass(frozen=True)
class Vocabulary:
    """A vocabulary tree over 256-bit descriptors (see :mod:`mgslam.ops.vocabulary` for the layout).

    Attributes:
        branching: k, the most children a node has; depth: L, the most levels below the root.
        node_desc: M×32 uint8 node descriptors (row 0, the root, is unused).
        first_child: M int32 first child of each node, -1 for a leaf.
        n_children: M int32 child count (0 for a leaf).
        node_word: M int32 word id of each leaf, -1 for inner nodes; words are 0 .. W-1.
        word_idf: W float32 inverse document frequency ``log(N / N_w)`` of each word.
        n_training_images: N, the images the idf was counted on.
    """

    branching: int
    depth: int
    node_desc: np.ndarray
    first_child: np.ndarray
    n_children: np.ndarray
    node_word: np.ndarray
    word_idf: np.ndarray
    n_training_images: int

    @property
    def n_words(self) -> int:
        return int(self.word_idf.shape[0])

    @property
    def n_nodes(self) -> int:
        return int(self.node_desc.shape[0])

    def words(self, descriptors: np.ndarray, *, n_threads: int = 1) -> np.ndarray:
        """Word id (N int32) of each of N×32 uint8 descriptors."""
        return self.words_and_nodes(descriptors, 0, n_threads=n_threads)[0]

    def words_and_nodes(
        self, descriptors: np.ndarray, level: int, *, n_threads: int = 1
    ) -> tuple[np.ndarray, np.ndarray]:
        """Word ids and the node each descriptor passed at tree ``level`` (N int32 each; 1 = a child
        of the root, the leaf where the leaf is higher): groups features as DBoW2's direct index."""
        desc = _check_descriptors(descriptors)
        return vocabulary_lookup(
            self.node_desc, self.first_child, self.n_children, self.node_word, desc,
            level=level, n_threads=n_threads,
        )  # fmt: skip

    def bow(self, descriptors: np.ndarray, *, n_threads: int = 1) -> BowVector:
        """The tf-idf :class:`BowVector` of one image's N×32 uint8 descriptors."""
        words = self.words(descriptors, n_threads=n_threads)
        return self.bow_from_words(words)

    def bow_from_words(self, words: np.ndarray) -> BowVector:
        """The :class:`BowVector` of one image's word ids (N int32, as :meth:`words` returns)."""
        return bow_vector(words, self.word_idf)


def bow_vector(words: np.ndarray, word_idf: np.ndarray) -> BowVector:
    """The L1-normalised tf-idf vector of one image's N word ids given every word's idf (W)."""
    words = np.asarray(words, np.int64)
    if words.size == 0:
        return BowVector(np.zeros(0, np.int32), np.zeros(0, np.float64))
    ids, counts = np.unique(words, return_counts=True)
    weights = counts / words.size * np.asarray(word_idf, np.float64)[ids]
    keep = weights > 0
    ids, weights = ids[keep], weights[keep]
    total = weights.sum()
    if total <= 0:
        return BowVector(np.zeros(0, np.int32), np.zeros(0, np.float64))
    return BowVector(ids.astype(np.int32), weights / total)


def bow_score(a: BowVector, b: BowVector) -> float:
    """DBoW2's L1 score of two L1-normalised vectors: ``1 - |a - b|_1 / 2`` in [0, 1]."""
    _, ia, ib = np.intersect1d(a.word_ids, b.word_ids, assume_unique=True, return_indices=True)
    return float(np.minimum(a.weights[ia], b.weights[ib]).sum())


def _check_descriptors(descriptors: np.ndarray) -> np.ndarray:
    desc = np.asarray(descriptors)
    if desc.ndim != 2 or desc.shape[1] != 32 or desc.dtype != np.uint8:
        raise FeatureInputError(
            f"vocabulary: descriptors must be N×32 uint8 (256-bit ORB), got {desc.dtype} {desc.shape}"
        )
    return desc
