"""Vocabulary-tree lookup: native against its numpy twin and against brute-force descents."""

from __future__ import annotations

import numpy as np
import pytest

from mgslam.features.vocabulary_training import TrainingSettings, train_vocabulary
from mgslam.ops.vocabulary import vocabulary_lookup, vocabulary_lookup_reference


def _tree(rng):
    images = [rng.integers(0, 256, (300, 32), dtype=np.uint8) for _ in range(4)]
    return train_vocabulary(images, TrainingSettings(branching=4, depth=3, iterations=4, seed=1))


def _descend(v, d):
    """One descriptor's path, written plainly (node by node)."""
    node, path = 0, []
    while v.first_child[node] >= 0:
        kids = range(v.first_child[node], v.first_child[node] + v.n_children[node])
        dist = [int(np.unpackbits(np.bitwise_xor(d, v.node_desc[c])).sum()) for c in kids]
        node = v.first_child[node] + int(np.argmin(dist))
        path.append(node)
    return v.node_word[node], path


def test_native_lookup_matches_twin_and_plain_descent(rng):
    v = _tree(rng)
    desc = rng.integers(0, 256, (500, 32), dtype=np.uint8)
    desc[:50] = v.node_desc[v.first_child[0]]  # exact ties with level-1 centres
    for level in (0, 1, 2, 5):
        w, nodes = vocabulary_lookup(
            v.node_desc, v.first_child, v.n_children, v.node_word, desc, level=level, n_threads=2
        )
        w_ref, nodes_ref = vocabulary_lookup_reference(
            v.node_desc, v.first_child, v.n_children, v.node_word, desc, level=level
        )
        np.testing.assert_array_equal(w, w_ref)
        np.testing.assert_array_equal(nodes, nodes_ref)
    for i in range(0, 500, 25):
        word, path = _descend(v, desc[i])
        assert w[i] == word
        assert nodes[i] == path[-1]  # level 5 is below every leaf: the node is the leaf
    _, n1 = vocabulary_lookup(v.node_desc, v.first_child, v.n_children, v.node_word, desc, level=1)
    for i in range(0, 500, 25):
        assert n1[i] == _descend(v, desc[i])[1][0]
    assert w.min() >= 0 and w.max() < v.n_words


def test_index_scores_native_matches_twin_and_brute_force(rng):
    from mgslam.ops.vocabulary import bow_index_scores, bow_index_scores_reference

    n_words, n_docs = 50, 12
    docs = [np.unique(rng.integers(0, n_words, 15)) for _ in range(n_docs)]
    weights = [rng.random(d.size) for d in docs]
    words = np.concatenate(docs)
    order = np.argsort(words, kind="stable")
    start = np.searchsorted(words[order], np.arange(n_words + 1))
    slots = np.repeat(np.arange(n_docs), [d.size for d in docs])[order]
    post_w = np.concatenate(weights)[order]
    q_words = np.r_[np.unique(rng.integers(0, n_words, 20)), n_words + 3]  # an unknown word is skipped
    q_w = rng.random(q_words.size)
    s, c = bow_index_scores(start, slots, post_w, q_words, q_w, n_docs)
    s_ref, c_ref = bow_index_scores_reference(start, slots, post_w, q_words, q_w, n_docs)
    np.testing.assert_allclose(s, s_ref, rtol=1e-12)
    np.testing.assert_array_equal(c, c_ref)
    for d in range(n_docs):
        _, i_d, i_q = np.intersect1d(docs[d], q_words, return_indices=True)
        assert s[d] == pytest.approx(np.minimum(weights[d][i_d], q_w[i_q]).sum())
        assert c[d] == i_d.size
