// Vocabulary tree lookup: one descent per descriptor, popcount Hamming distances.
#include "features/vocabulary.h"

#include "features/hamming.h"

namespace mgslam::vocabulary {

void lookup(const Tree& tree, const uint8_t* desc, int64_t n, int level, int n_threads, int32_t* words,
            int32_t* node_at_level) {
#pragma omp parallel for schedule(static) num_threads(n_threads) if (n > 256 && n_threads > 1)
  for (int64_t i = 0; i < n; ++i) {
    const uint8_t* d = desc + 32 * i;
    int32_t node = 0;
    int depth = 0;
    int32_t at_level = 0;
    while (tree.first_child[node] >= 0) {
      const int32_t first = tree.first_child[node];
      const int32_t count = tree.n_children[node];
      int32_t best = first;
      int best_dist = 257;
      for (int32_t c = first; c < first + count; ++c) {
        const int dist = hamming256(d, tree.node_desc + 32 * static_cast<int64_t>(c));
        if (dist < best_dist) {
          best_dist = dist;
          best = c;
        }
      }
      node = best;
      ++depth;
      if (depth <= level) at_level = node;
    }
    words[i] = tree.node_word[node];
    if (node_at_level) node_at_level[i] = at_level;
  }
}

void accumulate_scores(const int64_t* start, int64_t n_words, const int32_t* post_slot, const double* post_weight,
                       const int32_t* words, const double* weights, int64_t k, int64_t n_slots, double* scores,
                       int32_t* common) {
  for (int64_t i = 0; i < k; ++i) {
    const int32_t w = words[i];
    if (w < 0 || w >= n_words) continue;
    const double q = weights[i];
    for (int64_t p = start[w]; p < start[w + 1]; ++p) {
      const int32_t s = post_slot[p];
      if (s < 0 || s >= n_slots) continue;
      const double v = post_weight[p];
      scores[s] += v < q ? v : q;
      common[s] += 1;
    }
  }
}

}  // namespace mgslam::vocabulary
