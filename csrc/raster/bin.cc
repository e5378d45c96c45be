// Tile binning: rectangles, a stable depth sort, and per-tile Gaussian lists (no backward).
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <vector>

#include "raster/raster.h"
#include "raster/simd.h"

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

namespace {

// Tile rectangles of W Gaussians (lane vectors). ln(255 o) is bounded from above from the float's
// exponent and mantissa (ln x <= ln 2 (e + m - 1 + 0.0861) for x = m 2^e, m in [1, 2)), so the
// ellipse is at most 0.6 % too large: still conservative, hence exact.
template <int W>
MGSLAM_INLINE void rect_block(int64_t i0, int count, const float* means2d, const float* conics,
                              const float* opacities, const int32_t* radii, const Intrinsics& k, int32_t* rects,
                              float* row_extent) {
  using F = typename Lanes<W>::F;
  using I = typename Lanes<W>::I;
  alignas(64) float in[7][W];
  for (int i = 0; i < W; ++i) {
    const int64_t g = i0 + std::min(i, count - 1);
    in[0][i] = means2d[2 * g];
    in[1][i] = means2d[2 * g + 1];
    for (int c = 0; c < 3; ++c) in[2 + c][i] = conics[3 * g + c];
    in[5][i] = opacities[g];
    in[6][i] = static_cast<float>(radii[g]);
  }
  const F zero = F{}, one = splat<F>(1.0f);
  const F A = vload<F>(in[2]), B = vload<F>(in[3]), C = vload<F>(in[4]);
  const F x = 255.0f * vload<F>(in[5]), r = vload<F>(in[6]);
  const F det = A * C - B * B;
  // One compare for all three conditions (x > 1, det > 0, r > 0): min by value selects.
  F m = x - 1.0f;
  m = m < det ? m : det;
  m = m < r ? m : r;
  // m > 0 from the integer view (positive floats are positive integers): a compare-made float
  // mask here would be merged with the later selects into scalar code.
  const F valid = (F)(((I)m > 0) & (I)one);
  const I bits = (I)(x > 1.0f ? x : one);
  const F e = __builtin_convertvector((bits >> 23) - 127, F);
  const F mant = (F)((bits & 0x007FFFFF) | 0x3F800000);
  const F t = 2.0f * 0.69314718f * (e + mant - 1.0f + 0.0861f);
  const F det_s = valid > 0.5f ? det : one;
  const F ex = vsqrt<W>(valid > 0.5f ? t * C / det_s : zero) * 1.001f + 0.05f;
  const F ey = vsqrt<W>(valid > 0.5f ? t * A / det_s : zero) * 1.001f + 0.05f;
  const F hx = ex < r ? ex : r, hy = ey < r ? ey : r;
  const F u = vload<F>(in[0]), v = vload<F>(in[1]);
  const float nx = static_cast<float>(tiles_x(k)), ny = static_cast<float>(tiles_y(k));
  const float inv = 1.0f / kTile;
  auto clamp = [](F x_, float lo, float hi) {
    x_ = x_ > lo ? x_ : splat<F>(lo);
    return x_ < hi ? x_ : splat<F>(hi);
  };
  const F x0 = clamp(vfloor<W>(clamp((u - hx) * inv, -1.0f, nx + 1.0f)), 0.0f, nx);
  const F x1 = clamp(vfloor<W>(clamp((u + hx) * inv, -1.0f, nx + 1.0f)) + 1.0f, 0.0f, nx);
  const F y0 = clamp(vfloor<W>(clamp((v - hy) * inv, -1.0f, ny + 1.0f)), 0.0f, ny);
  const F y1 = clamp(vfloor<W>(clamp((v + hy) * inv, -1.0f, ny + 1.0f)) + 1.0f, 0.0f, ny);
  const F keep = (x1 - x0) * (y1 - y0) > 0.5f ? valid : zero;
  alignas(64) int32_t out[4][W];
  alignas(64) float extent[W];
  const F corners[4] = {x0, y0, x1, y1};
  for (int c = 0; c < 4; ++c) {
    const I ci = __builtin_convertvector(keep * corners[c], I);
    std::memcpy(out[c], &ci, sizeof out[c]);
  }
  vstore(extent, keep * ey);
  for (int i = 0; i < count; ++i) {
    const int64_t g = i0 + i;
    for (int c = 0; c < 4; ++c) rects[4 * g + c] = out[c][i];
    row_extent[g] = extent[i];
  }
}

#define MGSLAM_DEFINE_RECTS(NAME, W, ATTR)                                                                  \
  ATTR void NAME(int64_t n, const float* means2d, const float* conics, const float* opacities,              \
                 const int32_t* radii, const Intrinsics& k, int32_t* rects, float* row_extent) {            \
    const int64_t n_blocks = (n + W - 1) / W;                                                               \
    _Pragma("omp parallel for schedule(static)") for (int64_t blk = 0; blk < n_blocks; ++blk)               \
      rect_block<W>(blk * W, static_cast<int>(std::min<int64_t>(W, n - blk * W)), means2d, conics, opacities, \
                    radii, k, rects, row_extent);                                                           \
  }

MGSLAM_DEFINE_RECTS(rects_avx2, 8, )
#if defined(__x86_64__)
MGSLAM_DEFINE_RECTS(rects_avx512, 16, MGSLAM_TARGET_AVX512)
#endif

}  // namespace

int64_t bin_count(int64_t n, const float* means2d, const float* conics, const float* opacities,
                  const int32_t* radii, const Intrinsics& k, int32_t* rects, float* row_extent,
                  int64_t* pair_base) {
#if defined(__x86_64__)
  if (use_avx512())
    rects_avx512(n, means2d, conics, opacities, radii, k, rects, row_extent);
  else
#endif
    rects_avx2(n, means2d, conics, opacities, radii, k, rects, row_extent);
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
