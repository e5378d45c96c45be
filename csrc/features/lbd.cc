#include "features/lbd.h"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <vector>

#if defined(__AVX2__)
#include <immintrin.h>
#endif

namespace mgslam::lbd {

namespace {

constexpr float kClamp = 0.4f;    // LBD's suppression of large components
constexpr float kMinLength = 2.0f;  // shorter segments are not described
constexpr float kOutside = -1.0f;   // marks a grid sample off the image (intensities are >= 0)

typedef float F8 __attribute__((vector_size(32)));
typedef int32_t I8 __attribute__((vector_size(32)));

inline F8 load8(const float* p) {
  F8 v;
  std::memcpy(&v, p, sizeof v);
  return v;
}

inline float lane_sum(F8 v) {
  return ((v[0] + v[4]) + (v[2] + v[6])) + ((v[1] + v[5]) + (v[3] + v[7]));
}

// Bilinear intensities at (bx + s ux, by + s uy) for s = s0 + c, c = 0 .. n-1, into out (room for
// n rounded up to 8); kOutside where the point is off [0, w-1] x [0, h-1]. Needs h, w >= 2.
void sample_row(const uint8_t* img, int64_t h, int64_t w, float bx, float by, float ux, float uy,
                float s0, int n, float* out) {
#if defined(__AVX2__)
  // Two 32-bit gathers per 8 points: bytes 0, 1 of the one at the top-left pixel are the top
  // neighbours; bytes 2, 3 of the one two bytes before the bottom-left pixel are the bottom ones
  // (so no read leaves the image buffer).
  const __m256 lane = _mm256_setr_ps(0, 1, 2, 3, 4, 5, 6, 7);
  const __m256 zero = _mm256_setzero_ps();
  const __m256 xmax = _mm256_set1_ps(static_cast<float>(w - 1));
  const __m256 ymax = _mm256_set1_ps(static_cast<float>(h - 1));
  const __m256i x0max = _mm256_set1_epi32(static_cast<int>(w - 2));
  const __m256i y0max = _mm256_set1_epi32(static_cast<int>(h - 2));
  const __m256i stride = _mm256_set1_epi32(static_cast<int>(w));
  const __m256i bottom_shift = _mm256_set1_epi32(static_cast<int>(w - 2));
  const __m256i byte = _mm256_set1_epi32(0xFF);
  const __m256 vux = _mm256_set1_ps(ux), vuy = _mm256_set1_ps(uy);
  const __m256 vbx = _mm256_set1_ps(bx), vby = _mm256_set1_ps(by);
  const __m256 outside = _mm256_set1_ps(kOutside);
  const int* base = reinterpret_cast<const int*>(img);
  for (int c = 0; c < n; c += 8) {
    const __m256 s = _mm256_add_ps(_mm256_set1_ps(s0 + static_cast<float>(c)), lane);
    const __m256 x = _mm256_fmadd_ps(s, vux, vbx);
    const __m256 y = _mm256_fmadd_ps(s, vuy, vby);
    const __m256 inside = _mm256_and_ps(
        _mm256_and_ps(_mm256_cmp_ps(x, zero, _CMP_GE_OQ), _mm256_cmp_ps(y, zero, _CMP_GE_OQ)),
        _mm256_and_ps(_mm256_cmp_ps(x, xmax, _CMP_LE_OQ), _mm256_cmp_ps(y, ymax, _CMP_LE_OQ)));
    const __m256 xc = _mm256_min_ps(_mm256_max_ps(x, zero), xmax);
    const __m256 yc = _mm256_min_ps(_mm256_max_ps(y, zero), ymax);
    const __m256i x0 = _mm256_min_epi32(_mm256_cvttps_epi32(xc), x0max);
    const __m256i y0 = _mm256_min_epi32(_mm256_cvttps_epi32(yc), y0max);
    const __m256 fx = _mm256_sub_ps(xc, _mm256_cvtepi32_ps(x0));
    const __m256 fy = _mm256_sub_ps(yc, _mm256_cvtepi32_ps(y0));
    const __m256i top = _mm256_add_epi32(_mm256_mullo_epi32(y0, stride), x0);
    const __m256i gt = _mm256_i32gather_epi32(base, top, 1);
    const __m256i gb = _mm256_i32gather_epi32(base, _mm256_add_epi32(top, bottom_shift), 1);
    const __m256 a = _mm256_cvtepi32_ps(_mm256_and_si256(gt, byte));
    const __m256 b = _mm256_cvtepi32_ps(_mm256_and_si256(_mm256_srli_epi32(gt, 8), byte));
    const __m256 cc = _mm256_cvtepi32_ps(_mm256_and_si256(_mm256_srli_epi32(gb, 16), byte));
    const __m256 d = _mm256_cvtepi32_ps(_mm256_srli_epi32(gb, 24));
    const __m256 upper = _mm256_fmadd_ps(fx, _mm256_sub_ps(b, a), a);
    const __m256 lower = _mm256_fmadd_ps(fx, _mm256_sub_ps(d, cc), cc);
    const __m256 v = _mm256_fmadd_ps(fy, _mm256_sub_ps(lower, upper), upper);
    _mm256_storeu_ps(out + c, _mm256_blendv_ps(outside, v, inside));
  }
#else
  for (int c = 0; c < n; ++c) {
    const float s = s0 + static_cast<float>(c);
    const float x = bx + s * ux, y = by + s * uy;
    if (!(x >= 0.0f && y >= 0.0f && x <= static_cast<float>(w - 1) && y <= static_cast<float>(h - 1))) {
      out[c] = kOutside;
      continue;
    }
    const int64_t x0 = std::min(static_cast<int64_t>(x), w - 2);
    const int64_t y0 = std::min(static_cast<int64_t>(y), h - 2);
    const float fx = x - static_cast<float>(x0), fy = y - static_cast<float>(y0);
    const uint8_t* p = img + y0 * w + x0;
    const float upper = p[0] + fx * (static_cast<float>(p[1]) - p[0]);
    const float lower = p[w] + fx * (static_cast<float>(p[w + 1]) - p[w]);
    out[c] = upper + fy * (lower - upper);
  }
#endif
}

// One segment: row sums, orientation, band statistics, normalisation, bits. Returns validity.
class SegmentDescriber {
 public:
  SegmentDescriber(const uint8_t* img, int64_t h, int64_t w, int band_width, float min_inside)
      : img_(img), h_(h), w_(w), bw_(band_width), rows_(kBands * band_width), min_inside_(min_inside),
        row_sums_(4 * rows_), global_(rows_) {
    const float sigma_g = 0.5f * static_cast<float>(rows_ - 1);
    for (int r = 0; r < rows_; ++r) {
      const float d = static_cast<float>(r) - 0.5f * static_cast<float>(rows_ - 1);
      global_[r] = std::exp(-d * d / (2.0f * sigma_g * sigma_g));
    }
    // local_[k]: weight of the row k rows below the first row of a band's upper neighbour.
    const float sigma_l = static_cast<float>(band_width);
    local_.resize(3 * band_width);
    for (int k = 0; k < static_cast<int>(local_.size()); ++k) {
      const float d = static_cast<float>(k) - 0.5f * static_cast<float>(band_width - 1) -
                      static_cast<float>(band_width);
      local_[k] = std::exp(-d * d / (2.0f * sigma_l * sigma_l));
    }
    band_pairs(pairs_);
    // The longest accepted segment's grid, so that describe() never allocates (it runs inside an
    // OpenMP region, where std::bad_alloc would terminate the process).
    grid_.reserve(3 * static_cast<size_t>(grid_stride(static_cast<int>(max_length()) + 1)));
  }

  bool describe(const float* seg, float* floats, uint8_t* bits) {
    std::memset(floats, 0, sizeof(float) * kFloats);
    std::memset(bits, 0, kBytes);
    if (!row_sums(seg)) return false;
    orient();
    if (!bands(floats)) return false;
    binarise(floats, bits);
    return true;
  }

 private:
  // Fills row_sums_ (per row: sums of the positive and negative parts of the gradient across and
  // along the line, in a geometrically canonical frame). False if too short or off the image.
  bool row_sums(const float* seg) {
    float x0 = seg[0], y0 = seg[1], x1 = seg[2], y1 = seg[3];
    if (!(std::isfinite(x0) && std::isfinite(y0) && std::isfinite(x1) && std::isfinite(y1))) return false;
    if (x0 > x1 || (x0 == x1 && y0 > y1)) {  // endpoint order must not matter
      std::swap(x0, x1);
      std::swap(y0, y1);
    }
    const float length = std::hypot(x1 - x0, y1 - y0);
    if (!(length >= kMinLength && length <= max_length())) return false;
    const float ux = (x1 - x0) / length, uy = (y1 - y0) / length;  // d_line
    const float nx = -uy, ny = ux;                                // d_perp
    const float cx = 0.5f * (x0 + x1), cy = 0.5f * (y0 + y1);
    const int cols = static_cast<int>(length) + 1;
    const float s0 = -0.5f * static_cast<float>(cols - 1);
    const float t0 = -0.5f * static_cast<float>(rows_ - 1);
    // Rolling buffer of three grid rows (columns -1 .. cols), padded with kOutside so that the
    // 8-wide loop below may run past the last column.
    const int stride = grid_stride(cols);
    grid_.resize(3 * stride);  // within the capacity reserved by the constructor
    auto fill = [&](int g, float* out) {  // grid row g in -1 .. rows_
      const float t = t0 + static_cast<float>(g);
      sample_row(img_, h_, w_, cx + t * nx, cy + t * ny, ux, uy, s0 - 1.0f, cols + 2, out);
      std::fill(out + cols + 2, out + stride, kOutside);
    };
    float* prev = grid_.data();
    float* cur = prev + stride;
    float* next = cur + stride;
    fill(-1, prev);
    fill(0, cur);
    const F8 zero{};
    I8 inside8{};
    for (int r = 0; r < rows_; ++r) {
      fill(r + 1, next);
      F8 pp{}, pn{}, lp{}, ln{};
      for (int c = 1; c <= cols; c += 8) {
        const F8 up = load8(prev + c), down = load8(next + c);
        const F8 left = load8(cur + c - 1), right = load8(cur + c + 1);
        const I8 ok = (up >= zero) & (down >= zero) & (left >= zero) & (right >= zero);
        const F8 gp = (F8)((I8)(0.5f * (down - up)) & ok);
        const F8 gl = (F8)((I8)(0.5f * (right - left)) & ok);
        pp += gp > zero ? gp : zero;
        pn -= gp < zero ? gp : zero;
        lp += gl > zero ? gl : zero;
        ln -= gl < zero ? gl : zero;
        inside8 -= ok;
      }
      float* s = row_sums_.data() + 4 * r;
      s[0] = lane_sum(pp);
      s[1] = lane_sum(pn);
      s[2] = lane_sum(lp);
      s[3] = lane_sum(ln);
      float* rolled = prev;
      prev = cur;
      cur = next;
      next = rolled;
    }
    int64_t inside = 0;
    for (int i = 0; i < 8; ++i) inside += inside8[i];
    return static_cast<float>(inside) >= min_inside_ * static_cast<float>(rows_) * static_cast<float>(cols);
  }

  // Flips the frame (both axes) when the weighted mean gradient across the line is negative:
  // rows reverse, the positive and negative parts swap.
  void orient() {
    double across = 0.0;
    for (int r = 0; r < rows_; ++r)
      across += static_cast<double>(global_[r]) * (row_sums_[4 * r] - row_sums_[4 * r + 1]);
    if (across >= 0.0) return;
    for (int a = 0, b = rows_ - 1; a <= b; ++a, --b) {
      float* ra = row_sums_.data() + 4 * a;
      float* rb = row_sums_.data() + 4 * b;
      const float fa[4] = {ra[1], ra[0], ra[3], ra[2]};
      const float fb[4] = {rb[1], rb[0], rb[3], rb[2]};
      std::memcpy(ra, fb, sizeof fb);
      std::memcpy(rb, fa, sizeof fa);
    }
  }

  // Per band: mean and std over the rows of the band and its neighbours of the weighted row sums;
  // then each half (means, stds) normalised, clamped, renormalised. False without gradient.
  bool bands(float* floats) {
    for (int j = 0; j < kBands; ++j) {
      const int r_begin = std::max(0, (j - 1) * bw_), r_end = std::min(rows_, (j + 2) * bw_);
      const int offset = bw_ - j * bw_;  // local_ index of row r is r + offset
      double mean[4] = {0, 0, 0, 0};
      for (int r = r_begin; r < r_end; ++r) {
        const double lambda = static_cast<double>(global_[r]) * local_[r + offset];
        for (int q = 0; q < 4; ++q) mean[q] += lambda * row_sums_[4 * r + q];
      }
      const double n = r_end - r_begin;
      for (double& m : mean) m /= n;
      double var[4] = {0, 0, 0, 0};
      for (int r = r_begin; r < r_end; ++r) {
        const double lambda = static_cast<double>(global_[r]) * local_[r + offset];
        for (int q = 0; q < 4; ++q) {
          const double d = lambda * row_sums_[4 * r + q] - mean[q];
          var[q] += d * d;
        }
      }
      for (int q = 0; q < 4; ++q) {
        floats[8 * j + q] = static_cast<float>(mean[q]);
        floats[8 * j + 4 + q] = static_cast<float>(std::sqrt(var[q] / n));
      }
    }
    for (int half = 0; half < 2; ++half) {
      for (int pass = 0; pass < 2; ++pass) {
        double sq = 0.0;
        for (int j = 0; j < kBands; ++j)
          for (int q = 0; q < 4; ++q) sq += static_cast<double>(floats[8 * j + 4 * half + q]) * floats[8 * j + 4 * half + q];
        if (!(sq > 0.0)) {
          std::memset(floats, 0, sizeof(float) * kFloats);
          return false;
        }
        const float inv = static_cast<float>(1.0 / std::sqrt(sq));
        for (int j = 0; j < kBands; ++j)
          for (int q = 0; q < 4; ++q) {
            float& v = floats[8 * j + 4 * half + q];
            v *= inv;
            if (pass == 0) v = std::min(v, kClamp);
          }
      }
    }
    return true;
  }

  void binarise(const float* floats, uint8_t* bits) const {
    for (int p = 0; p < kPairs; ++p) {
      const float* a = floats + 8 * pairs_[p][0];
      const float* b = floats + 8 * pairs_[p][1];
      uint8_t byte = 0;
      for (int q = 0; q < 8; ++q) byte |= static_cast<uint8_t>(a[q] > b[q]) << q;
      bits[p] = byte;
    }
  }

  const uint8_t* img_;
  int64_t h_, w_;
  int bw_, rows_;
  float min_inside_;
  std::vector<float> row_sums_, global_, local_, grid_;

  // A segment over twice the image diagonal has most of its region off the image.
  float max_length() const { return 2.0f * std::hypot(static_cast<float>(w_), static_cast<float>(h_)); }
  static int grid_stride(int cols) { return (cols + 2 + 7) / 8 * 8 + 8; }
  int pairs_[kPairs][2];
};

}  // namespace

void band_pairs(int pairs[kPairs][2]) {
  int p = 0;
  for (int d = 1; d <= 5; ++d)
    for (int i = 0; i + d < kBands; ++i) pairs[p][0] = i, pairs[p][1] = i + d, ++p;
  pairs[p][0] = 0, pairs[p][1] = 6, ++p;
  pairs[p][0] = 2, pairs[p][1] = 8;
}

int64_t describe(const uint8_t* image, int64_t height, int64_t width, const float* segments,
                 int64_t count, int band_width, float min_inside, int n_threads, float* floats_out,
                 uint8_t* bits_out, uint8_t* valid_out) {
  int64_t n_valid = 0;
  const int threads = std::max(1, n_threads);
  const int team = threads > 1 && count > 1 ? threads : 1;
  // Allocated here, not inside the parallel region: std::bad_alloc reaches Python as MemoryError.
  std::vector<SegmentDescriber> describers;
  describers.reserve(static_cast<size_t>(team));
  for (int i = 0; i < team; ++i) describers.emplace_back(image, height, width, band_width, min_inside);
#pragma omp parallel num_threads(team) if (team > 1) reduction(+ : n_valid)
  {
    SegmentDescriber& describer = describers[omp_get_thread_num()];
#pragma omp for schedule(dynamic, 1)
    for (int64_t k = 0; k < count; ++k) {
      const bool ok = height >= 2 && width >= 2 &&
                      describer.describe(segments + 4 * k, floats_out + kFloats * k, bits_out + kBytes * k);
      valid_out[k] = ok;
      n_valid += ok;
    }
  }
  return n_valid;
}

}  // namespace mgslam::lbd
