"""Training a :class:`~mgslam.features.vocabulary.Vocabulary`: hierarchical k-majority (DBoW2).

The descriptors of all training images are clustered into ``k`` groups by k-majority — k-means
with Hamming distance, each centre the bitwise majority of its members (a bit is set when more
than half of the members have it), seeded by k-means++ — and every group is clustered again,
``L`` levels deep. A group with at most ``k`` distinct descriptors gets one child per distinct
descriptor; a group of one is a leaf before level ``L``. The leaves are the words, numbered in
breadth-first order; each word's idf is ``log(N / N_w)`` over the ``N`` training images.
Deterministic for a seed.
"""

from __future__ import annotations

import dataclasses
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from mgslam.config.features import OrbConfig
from mgslam.features.orb import OrbExtractor
from mgslam.features.types import FeatureInputError
from mgslam.features.vocabulary import Vocabulary
from mgslam.io.images import read_rgb
from mgslam.ops.vocabulary import vocabulary_lookup


@dataclass(frozen=True)
class TrainingSettings:
    """Settings of :func:`train_vocabulary`.

    Attributes:
        branching: k, clusters per node (>= 2); depth: L, levels below the root (>= 1).
        iterations: the most k-majority iterations per node (it stops earlier when no
            assignment changes).
        seed: seed of the k-means++ draws.
    """

    branching: int = 10
    depth: int = 4
    iterations: int = 10
    seed: int = 0

    def __post_init__(self) -> None:
        if self.branching < 2 or self.depth < 1 or self.iterations < 1:
            raise FeatureInputError(
                f"vocabulary training: need branching >= 2, depth >= 1, iterations >= 1, got "
                f"{self.branching}, {self.depth}, {self.iterations}"
            )
        if self.branching**self.depth > 2**24:
            raise FeatureInputError(
                f"vocabulary training: branching {self.branching} ^ depth {self.depth} words is too many"
            )


def _hamming_to(bits64: np.ndarray, centres64: np.ndarray) -> np.ndarray:
    """N×K Hamming distances of N and K descriptors given as uint64 views (N×4, K×4)."""
    return np.bitwise_count(bits64[:, None, :] ^ centres64[None, :, :]).sum(axis=2, dtype=np.int32)


def _kmeanspp(bits64: np.ndarray, k: int, rng: np.random.Generator) -> np.ndarray:
    """Indices of up to ``k`` distinct seeds by greedy k-means++: each step draws ``2 + ln k``
    candidates with probability ∝ squared distance to the nearest seed and keeps the one that
    lowers the total squared distance most (fewer seeds when all descriptors are covered)."""
    n = bits64.shape[0]
    trials = 2 + int(np.log(k))
    chosen = [int(rng.integers(n))]
    nearest = _hamming_to(bits64, bits64[chosen[-1]][None])[:, 0].astype(np.float64)
    while len(chosen) < k:
        weight = nearest**2
        total = weight.sum()
        if total <= 0:
            break
        candidates = rng.choice(n, trials, p=weight / total)
        dist = _hamming_to(bits64, bits64[candidates]).astype(np.float64)  # N×trials
        pooled = np.minimum(nearest[:, None], dist)
        best = int(np.argmin((pooled**2).sum(axis=0)))
        chosen.append(int(candidates[best]))
        nearest = pooled[:, best]
    return np.array(chosen, np.int64)


def _majority(unpacked: np.ndarray, labels: np.ndarray, k: int) -> np.ndarray:
    """K×32 uint8 bitwise majority of the members (N×256 unpacked bits) of each label 0..k-1."""
    order = np.argsort(labels, kind="stable")
    counts = np.bincount(labels, minlength=k)
    starts = np.r_[0, np.cumsum(counts)[:-1]]
    sums = np.add.reduceat(unpacked[order], starts, axis=0, dtype=np.int32)
    sums[counts == 0] = 0  # reduceat repeats a row for an empty group
    return np.packbits((2 * sums > counts[:, None]).astype(np.uint8), axis=1)


def k_majority(
    descriptors: np.ndarray, k: int, iterations: int, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """Clusters N×32 uint8 descriptors (N > k) into at most ``k`` groups.

    Returns:
        ``(centres, labels)``: C×32 uint8 majority centres (C <= k, empty groups dropped) and the
        N int64 group of each descriptor (the nearest centre, ties to the lower index).
    """
    bits64 = descriptors.view(np.uint64)
    unpacked = np.unpackbits(descriptors, axis=1)
    centres = descriptors[_kmeanspp(bits64, k, rng)]
    labels = np.argmin(_hamming_to(bits64, centres.view(np.uint64)), axis=1)
    for _ in range(iterations):
        used = np.unique(labels)
        labels = np.searchsorted(used, labels)
        centres = _majority(unpacked, labels, used.size)
        new_labels = np.argmin(_hamming_to(bits64, centres.view(np.uint64)), axis=1)
        converged = np.array_equal(new_labels, labels)
        labels = new_labels
        if converged:
            break
    used = np.unique(labels)
    return centres[used], np.searchsorted(used, labels)


def train_vocabulary(
    descriptors_per_image: Sequence[np.ndarray],
    settings: TrainingSettings = TrainingSettings(),
    *,
    progress: Callable[[int, int], None] | None = None,
) -> Vocabulary:
    """Trains a vocabulary on the ORB descriptors of N images.

    Args:
        descriptors_per_image: N arrays, each D_i×32 uint8 (one image's descriptors).
        settings: branching factor, depth, iterations, seed.
        progress: called as ``progress(descriptors_placed, total)`` while the tree grows.

    Raises:
        FeatureInputError: no descriptors, or an array that is not D×32 uint8.
    """
    for i, d in enumerate(descriptors_per_image):
        d = np.asarray(d)
        if d.ndim != 2 or d.shape[1] != 32 or d.dtype != np.uint8:
            raise FeatureInputError(
                f"vocabulary training: image {i} descriptors are {d.dtype} {d.shape}, not D×32 uint8"
            )
    all_desc = np.ascontiguousarray(
        np.concatenate([np.asarray(d) for d in descriptors_per_image] or [np.zeros((0, 32), np.uint8)])
    )
    if all_desc.shape[0] < 2:
        raise FeatureInputError(f"vocabulary training: need at least 2 descriptors, got {all_desc.shape[0]}")
    rng = np.random.default_rng(settings.seed)
    k, depth = settings.branching, settings.depth
    node_desc = [np.zeros(32, np.uint8)]
    first_child = [-1]
    n_children = [0]
    queue = deque([(0, np.arange(all_desc.shape[0]), 0)])
    placed, total = 0, all_desc.shape[0] * depth
    while queue:
        node, members, level = queue.popleft()
        if level == depth or members.size <= 1:
            placed += members.size * (depth - level)
            continue
        desc = all_desc[members]
        unique, inverse = np.unique(desc, axis=0, return_inverse=True)
        inverse = inverse.reshape(-1)
        if unique.shape[0] == 1:
            placed += members.size * (depth - level)
            continue
        if unique.shape[0] <= k:
            centres, labels = unique, inverse
        else:
            centres, labels = k_majority(desc, k, settings.iterations, rng)
        first_child[node] = len(node_desc)
        n_children[node] = centres.shape[0]
        for c in range(centres.shape[0]):
            node_desc.append(centres[c])
            first_child.append(-1)
            n_children.append(0)
            queue.append((len(node_desc) - 1, members[labels == c], level + 1))
        placed += members.size
        if progress is not None:
            progress(min(placed, total), total)
    first = np.array(first_child, np.int32)
    node_word = np.full(first.shape[0], -1, np.int32)
    leaves = np.flatnonzero(first < 0)
    node_word[leaves] = np.arange(leaves.size, dtype=np.int32)
    vocabulary = Vocabulary(
        branching=k,
        depth=depth,
        node_desc=np.stack(node_desc).astype(np.uint8),
        first_child=first,
        n_children=np.array(n_children, np.int32),
        node_word=node_word,
        word_idf=np.zeros(leaves.size, np.float32),
        n_training_images=len(descriptors_per_image),
    )
    return _with_idf(vocabulary, descriptors_per_image)


def _with_idf(vocabulary: Vocabulary, descriptors_per_image: Sequence[np.ndarray]) -> Vocabulary:
    """The vocabulary with ``word_idf = log(N / N_w)`` counted by looking each image's words up."""
    v = vocabulary
    images_with = np.zeros(v.n_words, np.int64)
    for desc in descriptors_per_image:
        if len(desc) == 0:
            continue
        words, _ = vocabulary_lookup(v.node_desc, v.first_child, v.n_children, v.node_word, desc)
        images_with[np.unique(words)] += 1
    n = max(len(descriptors_per_image), 1)
    idf = np.log(n / np.maximum(images_with, 1)).astype(np.float32)
    return dataclasses.replace(v, word_idf=idf, n_training_images=len(descriptors_per_image))


#: Image suffixes :func:`collect_training_images` reads.
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".ppm", ".bmp")


def collect_training_images(image_dirs: Sequence[str | Path], every: int = 1) -> list[Path]:
    """Every ``every``-th image (sorted by name) of each folder; a data set folder's ``rgb/`` is used.

    Raises:
        FeatureInputError: a folder is missing or holds no image.
    """
    paths: list[Path] = []
    for d in image_dirs:
        folder = Path(d)
        if (folder / "rgb").is_dir():
            folder = folder / "rgb"
        if not folder.is_dir():
            raise FeatureInputError(f"{folder}: not a folder of images")
        images = sorted(p for p in folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
        if not images:
            raise FeatureInputError(f"{folder}: no images ({', '.join(IMAGE_SUFFIXES)}) in this folder")
        paths.extend(images[:: max(int(every), 1)])
    return paths


def image_descriptors(
    paths: Sequence[Path], orb: OrbConfig, *, progress: Callable[[int, int], None] | None = None
):
    """ORB descriptors (D_i×32 uint8) of each image, as tracking extracts them."""
    extractor = OrbExtractor(orb)
    out = []
    for i, path in enumerate(paths):
        gray = cv2.cvtColor(read_rgb(path), cv2.COLOR_RGB2GRAY)
        out.append(extractor.extract(gray).descriptors)
        if progress is not None:
            progress(i + 1, len(paths))
    return out
