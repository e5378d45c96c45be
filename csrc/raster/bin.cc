// Tile binning: rectangles, a stable depth sort, and per-tile Gaussian lists (no backward).
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <vector>

#include "raster/raster.h"

namespace mgslam::raster {
namespace {

// Stable LSD radix sort of indices by non-negative float keys (their bit patterns order like the floats).
void radix_sort_by_key(std::vector<uint32_t>& keys, std::vector<int32_t>& ids) {
  const size_t n = keys.size();
  std::vector<uint32_t> keys_tmp(n);
  std::vector<int32_t> ids_tmp(n);
  for (int shift = 0; shift < 32; shift += 8) {
    size_t count[257] = {0};
    for (size_t i = 0; i < n; ++i) ++count[((keys[i] >> shift) & 0xFF) + 1];
    if (count[1 + ((keys[0] >> shift) & 0xFF)] == n) continue;  // every key shares this byte
    for (int b = 0; b < 256; ++b) count[b + 1] += count[b];
    for (size_t i = 0; i < n; ++i) {
      const size_t dst = count[(keys[i] >> shift) & 0xFF]++;
      keys_tmp[dst] = keys[i];
      ids_tmp[dst] = ids[i];
    }
    keys.swap(keys_tmp);
    ids.swap(ids_tmp);
  }
}

uint32_t float_bits(float f) {
  uint32_t u;
  std::memcpy(&u, &f, sizeof u);
  return u;
}

}  // namespace

int64_t bin_count(int64_t n, const float* means2d, const float* conics, const float* opacities,
                  const int32_t* radii, const Intrinsics& k, int32_t* rects, float* row_extent,
                  int64_t* pair_base) {
  const float nx = static_cast<float>(tiles_x(k)), ny = static_cast<float>(tiles_y(k));
  const float inv = 1.0f / kTile;
#pragma omp parallel for schedule(static)
  for (int64_t i = 0; i < n; ++i) {
    int32_t* rect = rects + 4 * i;
    rect[0] = rect[1] = rect[2] = rect[3] = 0;
    row_extent[i] = 0.0f;
    const float o = opacities[i];
    if (radii[i] <= 0 || !(o * 255.0f > 1.0f)) continue;
    // alpha >= 1/255 inside d^T S^-1 d <= 2 ln(255 o); that ellipse's half extents are
    // sqrt(t S_xx), sqrt(t S_yy) with S = conic^-1. The margin covers float rounding.
    const float A = conics[3 * i], B = conics[3 * i + 1], C = conics[3 * i + 2];
    const float det = A * C - B * B;
    if (!(det > 0.0f)) continue;
    const float t = 2.0f * std::log(255.0f * o);
    const float ex = std::sqrt(t * C / det) * 1.001f + 0.05f;
    const float ey = std::sqrt(t * A / det) * 1.001f + 0.05f;
    const float r = static_cast<float>(radii[i]);
    const float u = means2d[2 * i], v = means2d[2 * i + 1];
    const float x0 = std::clamp(std::floor((u - std::min(r, ex)) * inv), 0.0f, nx);
    const float x1 = std::clamp(std::floor((u + std::min(r, ex)) * inv) + 1.0f, 0.0f, nx);
    const float y0 = std::clamp(std::floor((v - std::min(r, ey)) * inv), 0.0f, ny);
    const float y1 = std::clamp(std::floor((v + std::min(r, ey)) * inv) + 1.0f, 0.0f, ny);
    // Only ever a subset of the radius square's tiles: min(r, e) shrinks both ends.
    if (x1 <= x0 || y1 <= y0) continue;
    rect[0] = static_cast<int32_t>(x0);
    rect[1] = static_cast<int32_t>(y0);
    rect[2] = static_cast<int32_t>(x1);
    rect[3] = static_cast<int32_t>(y1);
    row_extent[i] = ey;
  }
  int64_t total = 0;
  for (int64_t i = 0; i < n; ++i) {
    pair_base[i] = total;
    const int32_t* rect = rects + 4 * i;
    total += static_cast<int64_t>(rect[2] - rect[0]) * (rect[3] - rect[1]);
  }
  pair_base[n] = total;
  return total;
}

void bin_fill(int64_t n, const float* depths, const int32_t* rects, const int64_t* pair_base,
              const Intrinsics& k, int64_t* tile_offsets, int32_t* tile_gaussians, int32_t* pair_slots) {
  const int gx = tiles_x(k), n_tiles = gx * tiles_y(k);
  std::vector<uint32_t> keys;
  std::vector<int32_t> order;
  keys.reserve(static_cast<size_t>(n));
  order.reserve(static_cast<size_t>(n));
  for (int64_t i = 0; i < n; ++i) {
    if (pair_base[i + 1] == pair_base[i]) continue;
    keys.push_back(float_bits(std::max(depths[i], 0.0f)));
    order.push_back(static_cast<int32_t>(i));
  }
  if (!order.empty()) radix_sort_by_key(keys, order);
  // Counting sort by tile over contiguous chunks of the depth order: the same lists as a serial
  // pass for any number of chunks.
  const int64_t m = static_cast<int64_t>(order.size());
  const int n_chunks = std::max(1, std::min(omp_get_max_threads(), static_cast<int>(m / 4096) + 1));
  std::vector<int64_t> counts(static_cast<size_t>(n_chunks) * n_tiles, 0);
  auto chunk_range = [&](int c) { return std::pair<int64_t, int64_t>{m * c / n_chunks, m * (c + 1) / n_chunks}; };
#pragma omp parallel for schedule(static, 1) num_threads(n_chunks)
  for (int c = 0; c < n_chunks; ++c) {
    int64_t* cnt = counts.data() + static_cast<size_t>(c) * n_tiles;
    const auto [lo, hi] = chunk_range(c);
    for (int64_t j = lo; j < hi; ++j) {
      const int32_t* r = rects + 4 * order[j];
      for (int ty = r[1]; ty < r[3]; ++ty)
        for (int tx = r[0]; tx < r[2]; ++tx) ++cnt[ty * gx + tx];
    }
  }
  int64_t running = 0;
  for (int t = 0; t < n_tiles; ++t) {
    tile_offsets[t] = running;
    for (int c = 0; c < n_chunks; ++c) {
      int64_t& cnt = counts[static_cast<size_t>(c) * n_tiles + t];
      const int64_t here = cnt;
      cnt = running;  // becomes this chunk's write cursor for tile t
      running += here;
    }
  }
  tile_offsets[n_tiles] = running;
#pragma omp parallel for schedule(static, 1) num_threads(n_chunks)
  for (int c = 0; c < n_chunks; ++c) {
    int64_t* cursor = counts.data() + static_cast<size_t>(c) * n_tiles;
    const auto [lo, hi] = chunk_range(c);
    for (int64_t j = lo; j < hi; ++j) {
      const int32_t g = order[j];
      const int32_t* r = rects + 4 * g;
      int32_t slot = static_cast<int32_t>(pair_base[g]);
      for (int ty = r[1]; ty < r[3]; ++ty)
        for (int tx = r[0]; tx < r[2]; ++tx) {
          const int64_t pos = cursor[ty * gx + tx]++;
          tile_gaussians[pos] = g;
          pair_slots[pos] = slot++;
        }
    }
  }
}

}  // namespace mgslam::raster
