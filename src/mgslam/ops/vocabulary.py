"""Vocabulary-tree lookup of binary descriptors: the native op and its numpy twin.

The tree is stored breadth-first, node 0 the root (it has no descriptor of its own; its row is
ignored): node ``i``'s children are ``first_child[i] .. first_child[i] + n_children[i] - 1``,
``first_child[i] = -1`` marks a leaf, and a leaf's word id is ``node_word[i]``. A descriptor
descends from the root to the child at the smallest Hamming distance (ties: the lower node index)
until it reaches a leaf.
"""

from __future__ import annotations

import numpy as np

from mgslam.ops.native import core


def _arrays(node_desc, first_child, n_children, node_word, descriptors):
    tree = (
        np.ascontiguousarray(node_desc, np.uint8),
        np.ascontiguousarray(first_child, np.int32),
        np.ascontiguousarray(n_children, np.int32),
        np.ascontiguousarray(node_word, np.int32),
    )
    desc = np.ascontiguousarray(descriptors, np.uint8)
    if desc.ndim != 2 or desc.shape[1] != 32:
        raise ValueError(f"vocabulary lookup: descriptors must be N×32 uint8, got shape {desc.shape}")
    return tree, desc


def vocabulary_lookup(
    node_desc: np.ndarray,
    first_child: np.ndarray,
    n_children: np.ndarray,
    node_word: np.ndarray,
    descriptors: np.ndarray,
    *,
    level: int = 0,
    n_threads: int = 1,
) -> tuple[np.ndarray, np.ndarray]:
    """Words of N descriptors (native, GIL released, OpenMP over descriptors).

    Args:
        node_desc: M×32 uint8 node descriptors; first_child, n_children, node_word: M int32.
        descriptors: N×32 uint8 (ORB) descriptors.
        level: also report the node each descriptor passed at this tree level (1 = a child of the
            root; the leaf when the leaf lies higher; 0 = the root).
        n_threads: OpenMP threads.

    Returns:
        ``(words, node_at_level)``, two N int32 arrays.
    """
    tree, desc = _arrays(node_desc, first_child, n_children, node_word, descriptors)
    words = np.empty(desc.shape[0], np.int32)
    nodes = np.empty(desc.shape[0], np.int32)
    core().vocabulary_lookup(*tree, desc, int(level), int(n_threads), words, nodes)
    return words, nodes


def vocabulary_lookup_reference(
    node_desc: np.ndarray,
    first_child: np.ndarray,
    n_children: np.ndarray,
    node_word: np.ndarray,
    descriptors: np.ndarray,
    *,
    level: int = 0,
) -> tuple[np.ndarray, np.ndarray]:
    """Numpy twin of :func:`vocabulary_lookup` (one vectorised step per tree level)."""
    (nd, fc, nc, nw), desc = _arrays(node_desc, first_child, n_children, node_word, descriptors)
    n = desc.shape[0]
    node = np.zeros(n, np.int64)
    at_level = np.zeros(n, np.int64)
    x = desc.view(np.uint64)
    node_bits = nd.view(np.uint64)
    max_children = int(nc.max(initial=1))
    depth = 0
    while True:
        active = np.flatnonzero(fc[node] >= 0)
        if active.size == 0:
            break
        first = fc[node[active]].astype(np.int64)
        offsets = np.arange(max_children)
        valid = offsets[None, :] < nc[node[active]][:, None]
        cand = np.where(valid, first[:, None] + offsets[None, :], 0)
        dist = np.bitwise_count(x[active][:, None, :] ^ node_bits[cand]).sum(axis=2, dtype=np.int32)
        dist[~valid] = 1 << 20
        node[active] = first + np.argmin(dist, axis=1)
        depth += 1
        if depth <= level:
            at_level[active] = node[active]
    return nw[node].astype(np.int32), at_level.astype(np.int32)


def bow_index_scores(
    start: np.ndarray,
    post_slot: np.ndarray,
    post_weight: np.ndarray,
    words: np.ndarray,
    weights: np.ndarray,
    n_slots: int,
) -> tuple[np.ndarray, np.ndarray]:
    """L1 scores of a query against every document of an inverted index (native, GIL released).

    Args:
        start: W+1 int64: the postings of word ``w`` are ``start[w] .. start[w+1]-1``.
        post_slot: P int32 document (keyframe slot) of each posting; post_weight: P float64 weight.
        words, weights: the query's K int32 word ids and K float64 weights.
        n_slots: the number of documents.

    Returns:
        ``(scores, common)``: per document, ``sum min(q_w, v_w)`` over shared words (n_slots
        float64) and the number of shared words (n_slots int32).
    """
    scores = np.zeros(int(n_slots), np.float64)
    common = np.zeros(int(n_slots), np.int32)
    core().bow_index_scores(
        np.ascontiguousarray(start, np.int64),
        np.ascontiguousarray(post_slot, np.int32),
        np.ascontiguousarray(post_weight, np.float64),
        np.ascontiguousarray(words, np.int32),
        np.ascontiguousarray(weights, np.float64),
        scores,
        common,
    )
    return scores, common


def bow_index_scores_reference(start, post_slot, post_weight, words, weights, n_slots):
    """Numpy twin of :func:`bow_index_scores` (vectorised gather of the postings)."""
    start = np.asarray(start, np.int64)
    words = np.asarray(words, np.int64)
    known = (words >= 0) & (words < start.size - 1)
    words, q = words[known], np.asarray(weights, np.float64)[known]
    lo, hi = start[words], start[words + 1]
    lens = hi - lo
    idx = np.arange(int(lens.sum()), dtype=np.int64) + np.repeat(lo - np.r_[0, np.cumsum(lens)[:-1]], lens)
    slots = np.asarray(post_slot, np.int64)[idx]
    contrib = np.minimum(np.asarray(post_weight, np.float64)[idx], np.repeat(q, lens))
    scores = np.bincount(slots, contrib, minlength=int(n_slots)).astype(np.float64)  # int64 when empty
    common = np.bincount(slots, minlength=int(n_slots)).astype(np.int32)
    return scores, common
