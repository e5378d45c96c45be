// Line segment fusion (MG-SLAM §III-A): merges the fragments a detector leaves along one edge.
#pragma once
#include <cstdint>

namespace mgslam::fusion {

struct Params {
  double cos_max_angle;   // directions differ by less: |u_a . u_b| >= this
  double max_gap_px;      // nearest endpoints closer than this
  double max_perp_px;     // every endpoint within this of the other's line
  double max_overlap_px;  // projections on a's direction overlap by at most this
  int max_rounds;         // rounds of greedy pairwise merges
};

// Fuses n segments (x0, y0, x1, y1) of one image, as mgslam.ops.fusion.fuse_segments_reference
// describes: candidate pairs have an endpoint of one within max_gap_px + max_perp_px of one of
// the other's; per round, the pairs passing every criterion merge greedily (smallest gap first,
// each segment once), each merged pair refitted by length-weighted PCA. Writes the surviving
// segments, in input order, into the first rows of out (n x 4) and returns their number.
int64_t fuse_segments(const float* segments, int64_t n, const Params& params, float* out);

}  // namespace mgslam::fusion
