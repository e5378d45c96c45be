// Bag-of-words vocabulary tree lookup over 256-bit binary descriptors (ORB).
#pragma once

#include <cstdint>

namespace mgslam::vocabulary {

// The tree in breadth-first order, node 0 the root: node i's children are the nodes
// first_child[i] .. first_child[i] + n_children[i] - 1 (first_child[i] = -1 for a leaf), each with
// a 32-byte descriptor in node_desc; a leaf's word is node_word[i].
struct Tree {
  const uint8_t* node_desc;
  const int32_t* first_child;
  const int32_t* n_children;
  const int32_t* node_word;
  int64_t n_nodes;
};

// For each of the n descriptors (n x 32 bytes), descends from the root to the child with the
// smallest Hamming distance (ties: the lower node index) and writes the leaf's word; also writes
// the node it passed at tree level `level` (1 = the root's children) into node_at_level when it is
// not null (the leaf when the leaf is shallower). Parallel over descriptors with n_threads threads.
void lookup(const Tree& tree, const uint8_t* desc, int64_t n, int level, int n_threads, int32_t* words,
            int32_t* node_at_level);

// Inverted-index scoring: postings of word w are entries start[w] .. start[w + 1] - 1 of
// (post_slot, post_weight). For each of the k query words (weights q) adds min(q, weight) to
// scores[slot] and 1 to common[slot] of every posting (DBoW2's L1 score for L1-normalised vectors).
// scores and common (n_slots entries) are accumulated into, not cleared.
void accumulate_scores(const int64_t* start, int64_t n_words, const int32_t* post_slot, const double* post_weight,
                       const int32_t* words, const double* weights, int64_t k, int64_t n_slots, double* scores,
                       int32_t* common);

}  // namespace mgslam::vocabulary
