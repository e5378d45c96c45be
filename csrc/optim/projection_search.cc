// Grid-bucketed projection search with popcount Hamming distances.
#include "optim/projection_search.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "features/hamming.h"

namespace mgslam::optim {
namespace {

constexpr int kCellPx = 16;

// Grid cell of a pixel coordinate, clamped to [0, cells - 1] in floating point before the cast (a NaN,
// infinite or huge coordinate would make the conversion undefined).
inline int cell_of_coord(double x, int cells) {
  const double c = x / kCellPx;
  if (!(c >= 0.0)) return 0;  // also NaN
  if (c >= static_cast<double>(cells - 1)) return cells - 1;
  return static_cast<int>(c);
}

}  // namespace

int64_t search_by_projection(const ProjectionSearchParams& p, const double* T, int64_t n,
                             const double* points_in_world, const uint8_t* landmark_desc,
                             const int32_t* landmark_octave, int64_t k, const float* keypoints_px,
                             const int32_t* keypoint_octave, const uint8_t* keypoint_desc, int n_scales,
                             const float* scale_factors, int32_t* match, int32_t* distance) {
  std::fill(match, match + n, -1);
  std::fill(distance, distance + n, std::numeric_limits<int32_t>::max());
  if (n == 0 || k == 0) return 0;
  // Keypoints bucketed into a grid (counting sort by cell).
  const int gw = (p.width + kCellPx - 1) / kCellPx, gh = (p.height + kCellPx - 1) / kCellPx;
  std::vector<int32_t> start(gw * gh + 1, 0), order(k);
  std::vector<int32_t> cell_of(k);
  for (int64_t i = 0; i < k; ++i) {
    const int cx = cell_of_coord(keypoints_px[2 * i], gw);
    const int cy = cell_of_coord(keypoints_px[2 * i + 1], gh);
    cell_of[i] = cy * gw + cx;
    start[cell_of[i] + 1]++;
  }
  for (int c = 0; c < gw * gh; ++c) start[c + 1] += start[c];
  {
    std::vector<int32_t> fill(start.begin(), start.end() - 1);
    for (int64_t i = 0; i < k; ++i) order[fill[cell_of[i]]++] = static_cast<int32_t>(i);
  }
  for (int64_t j = 0; j < n; ++j) {
    const double* X = points_in_world + 3 * j;
    const double x = T[0] * X[0] + T[1] * X[1] + T[2] * X[2] + T[3];
    const double y = T[4] * X[0] + T[5] * X[1] + T[6] * X[2] + T[7];
    const double z = T[8] * X[0] + T[9] * X[1] + T[10] * X[2] + T[11];
    if (!(z > 0.0)) continue;
    const double u = p.fx * x / z + p.cx, v = p.fy * y / z + p.cy;
    if (!(u >= 0.0 && u <= p.width - 1 && v >= 0.0 && v <= p.height - 1)) continue;
    const int oct = landmark_octave ? landmark_octave[j] : -1;
    double r = p.radius_px;
    if (oct >= 0 && n_scales > 0) r *= scale_factors[std::clamp(oct, 0, n_scales - 1)];
    if (!(r >= 0.0)) continue;
    r = std::min(r, static_cast<double>(p.width) + p.height);  // a larger radius covers the image too
    const double r2 = r * r;
    const int x0 = cell_of_coord(u - r, gw), x1 = cell_of_coord(u + r, gw);
    const int y0 = cell_of_coord(v - r, gh), y1 = cell_of_coord(v + r, gh);
    int best = 257, second = 257, best_i = -1;
    const uint8_t* d = landmark_desc + 32 * j;
    for (int cy = y0; cy <= y1; ++cy) {
      for (int cx = x0; cx <= x1; ++cx) {
        const int c = cy * gw + cx;
        for (int s = start[c]; s < start[c + 1]; ++s) {
          const int i = order[s];
          const double du = keypoints_px[2 * i] - u, dv = keypoints_px[2 * i + 1] - v;
          if (!(du * du + dv * dv <= r2)) continue;  // also a NaN keypoint
          if (oct >= 0 && std::abs(keypoint_octave[i] - oct) > p.octave_window) continue;
          const int h = hamming256(d, keypoint_desc + 32 * i);
          if (h < best) {
            second = best;
            best = h;
            best_i = i;
          } else if (h < second) {
            second = h;
          }
        }
      }
    }
    if (best_i < 0 || best > p.max_hamming) continue;
    if (second <= 256 && !(best < p.ratio * second)) continue;
    match[j] = best_i;
    distance[j] = best;
  }
  // One landmark per keypoint: the smallest distance wins (ties: the lower landmark index).
  std::vector<int32_t> owner(k, -1);
  for (int64_t j = 0; j < n; ++j) {
    const int i = match[j];
    if (i < 0) continue;
    const int o = owner[i];
    if (o < 0 || distance[j] < distance[o]) owner[i] = static_cast<int32_t>(j);
  }
  int64_t count = 0;
  for (int64_t j = 0; j < n; ++j) {
    if (match[j] >= 0 && owner[match[j]] != j) match[j] = -1;
    if (match[j] >= 0) ++count;
    else distance[j] = -1;
  }
  return count;
}

}  // namespace mgslam::optim
