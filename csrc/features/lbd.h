// LBD line descriptors (Zhang & Koch 2013, "An efficient and robust line segment matching
// approach based on LBD descriptor and pairwise geometric consistency"), 256-bit binary form.
#pragma once
#include <cstdint>

namespace mgslam::lbd {

constexpr int kBands = 9;               // m: bands of the line support region
constexpr int kFloats = 8 * kBands;     // per band: mean and std of the 4 row sums
constexpr int kPairs = 32;              // band pairs compared by the binary descriptor
constexpr int kBytes = kPairs;          // one byte (8 component comparisons) per band pair

// The band pairs (i < j) of the binary descriptor: byte p holds, in bit q (LSB first),
// float[8 i + q] > float[8 j + q] for (i, j) = pairs[p]. The 30 pairs at most 5 bands apart
// (by distance, then by i), then (0, 6) and (2, 8).
void band_pairs(int pairs[kPairs][2]);

// Describes `count` segments (x0, y0, x1, y1 in pixels of `image`, pixel centres at integers)
// on one H x W uint8 image.
//   band_width: w, rows per band (the region has kBands * w rows of 1 px, parallel to the
//     segment, sampled every 1 px along it with bilinear interpolation).
//   min_inside: a segment whose support region has a smaller fraction of gradient samples inside
//     the image is invalid (samples outside the image contribute nothing).
//   n_threads: OpenMP threads over segments (1 = the caller's thread only).
//   floats_out: count x kFloats, the normalised float descriptor (zeros where invalid).
//   bits_out: count x kBytes, the binary descriptor (zeros where invalid).
//   valid_out: count, 1 where the segment was described, 0 where it is shorter than 2 px or
//     longer than twice the image diagonal, its support region lies mostly off the image, or it
//     has no gradient.
// Returns the number of valid segments. The result does not depend on the order of a segment's
// endpoints: the local frame is oriented so that the mean gradient across the line is positive.
int64_t describe(const uint8_t* image, int64_t height, int64_t width, const float* segments,
                 int64_t count, int band_width, float min_inside, int n_threads, float* floats_out,
                 uint8_t* bits_out, uint8_t* valid_out);

}  // namespace mgslam::lbd
