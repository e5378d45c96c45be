// Projection-guided descriptor search: 3D landmarks against the keypoints of one frame.
#pragma once
#include <cstdint>

namespace mgslam::optim {

struct ProjectionSearchParams {
  double fx, fy, cx, cy;
  int width, height;
  double radius_px;      // times scale_factors[landmark octave] when octaves are given
  int octave_window;     // |keypoint octave - landmark octave| <= window (landmark octave >= 0)
  int max_hamming;       // accepted descriptor distance (of 256)
  double ratio;          // best < ratio * second best (second best over other keypoints)
};

// For each of n landmarks (world points, 32-byte descriptors, predicted octave or -1 for any),
// finds the keypoint near its projection through cam_from_world (4x4 row-major) with the
// smallest Hamming distance; a keypoint keeps only its closest-in-descriptor landmark.
// Writes match[n] (keypoint index or -1) and distance[n]; returns the number of matches.
int64_t search_by_projection(const ProjectionSearchParams& p, const double* cam_from_world, int64_t n,
                             const double* points_in_world, const uint8_t* landmark_desc,
                             const int32_t* landmark_octave, int64_t k, const float* keypoints_px,
                             const int32_t* keypoint_octave, const uint8_t* keypoint_desc, int n_scales,
                             const float* scale_factors, int32_t* match, int32_t* distance);

}  // namespace mgslam::optim
