// Tile rasteriser: front-to-back blending (forward) and the 3DGS reverse traversal (backward).
//
// One OpenMP task per 16x16 tile (dynamic schedule). A tile gathers its depth-sorted Gaussians into
// structure-of-arrays scratch; a Gaussian only visits the tile rows its alpha >= 1/255 ellipse
// reaches, and a row is one 16-lane vector (one AVX-512 register, two AVX2 registers).
//   forward:  pixel-row outer, the row's state in registers, two rows per pass on AVX-512;
//   backward: Gaussian outer from the last contributor down, recomputing the transmittance by
//             division; each (tile, Gaussian) writes its summed gradient to its own slot of a
//             buffer that each Gaussian then reduces in slot order (no atomics, bitwise
//             reproducible for any thread count).
// The kernels are compiled twice (simd.h) and the wider one is chosen at run time.
#include <omp.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstring>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "raster/raster.h"
#include "raster/simd.h"

namespace mgslam::raster {
namespace {

alignas(64) constexpr float kLaneIndex[kTile] = {0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15};

struct Args {
  const float* means2d;
  const float* conics;
  const float* opacities;
  const float* channels;
  const float* background;
  const float* row_extent;
  int nc;
  Intrinsics k;
  TileLists lists;
  int n_tiles, gx;
  int64_t max_list;
  // forward outputs / backward inputs
  float* image;
  float* transmittance;
  int32_t* n_contrib;
  int32_t* last;
  // backward
  const float* grad_image;
  const float* grad_transmittance;
  float* frag_grad;  // n_pairs x (6 + nc), Gaussian-major slots
};

// Per-thread scratch: the tile's Gaussians (SoA) and per-pixel state planes, allocated once per call.
struct Scratch {
  std::vector<float> mx, my, A, B, C, op, cut, kx, col;
  std::vector<int32_t> rlo, rhi;
  std::vector<int32_t> row_lists;  // forward: per-row list positions, up to 16 x max_list
  std::vector<float> out_planes;   // forward: one row's channel planes, nc x 16
  std::vector<float> pix;  // per-pixel channel planes: nc x 256 (forward sums, backward dL/dpixel)
  std::vector<float> acc;  // channel accumulators of the generic-channel kernels: 2 x nc x 16
  alignas(64) float T[kTilePixels];
  alignas(64) float Q[kTilePixels];
  alignas(64) float Bk[kTilePixels];
  alignas(64) float last[kTilePixels];  // list position (exact in float below 2^24), -1 = none
  Scratch(int64_t max_list, int nc)
      : mx(max_list), my(max_list), A(max_list), B(max_list), C(max_list), op(max_list), cut(max_list),
        kx(max_list), col(max_list * nc), rlo(max_list), rhi(max_list), row_lists(kTile * max_list),
        out_planes(static_cast<size_t>(nc) * kTile), pix(static_cast<size_t>(nc) * kTilePixels),
        acc(static_cast<size_t>(2 * nc) * kTile) {}
};

struct TileGeom {
  int x0, y0, rows, cols;
  int64_t start, count;
};

MGSLAM_INLINE TileGeom tile_geom(int tile, const Args& a) {
  TileGeom t;
  t.x0 = (tile % a.gx) * kTile;
  t.y0 = (tile / a.gx) * kTile;
  t.rows = std::min(kTile, a.k.height - t.y0);
  t.cols = std::min(kTile, a.k.width - t.x0);
  t.start = a.lists.tile_offsets[tile];
  t.count = a.lists.tile_offsets[tile + 1] - t.start;
  return t;
}

// The exponent below which Gaussian g has alpha < 1/255: cut = -ln2 (e + m - 1 + 0.0861) for
// 255 o = m 2^e (m in [1, 2)) is at most -ln(255 o) (bin.cc's bound), so o exp(power) < 1/255 there.
// Binning keeps only Gaussians with 255 o > 1, so e >= 0 and the cut is <= 0.
MGSLAM_INLINE float alpha_cut(float opacity) {
  const float x = 255.0f * opacity;
  uint32_t bits;
  std::memcpy(&bits, &x, sizeof bits);
  const uint32_t mant_bits = (bits & 0x007FFFFFu) | 0x3F800000u;
  float mant;
  std::memcpy(&mant, &mant_bits, sizeof mant);
  const float e = static_cast<float>(static_cast<int>(bits >> 23) - 127);
  return -0.69314718f * (e + mant - 1.0f + 0.0861f);
}

// Whether the kernels of lane width W test each tile row against the Gaussian's alpha cut before
// evaluating it (row_below_cut). On the 640x480 100k scene of benchmarks/raster.py, with 8-lane half
// rows (AVX2) 44 % of the evaluations are skipped: callgrind counts -19 % instructions in the
// backward pass and -10 % in the forward, benchmarks/raster_ab.py 0.74x backward CPU time and 1.00x
// forward. With 16-lane rows (AVX-512) only 14 % are skippable and the test cost 1.5-13 % CPU time.
template <int W>
constexpr bool RowCut = W == 8;

template <int NC, bool Cut>
MGSLAM_INLINE void gather(const TileGeom& t, const Args& a, Scratch& s) {
  const int nc = NC > 0 ? NC : a.nc;
  for (int64_t j = 0; j < t.count; ++j) {
    const int32_t g = a.lists.tile_gaussians[t.start + j];
    s.mx[j] = a.means2d[2 * g];
    s.my[j] = a.means2d[2 * g + 1];
    s.A[j] = a.conics[3 * g];
    s.B[j] = a.conics[3 * g + 1];
    s.C[j] = a.conics[3 * g + 2];
    s.op[j] = a.opacities[g];
    if constexpr (Cut) {
      s.cut[j] = alpha_cut(s.op[j]);
      s.kx[j] = -s.B[j] / s.A[j];  // A > 0 for every binned Gaussian (positive definite conic)
    }
    for (int c = 0; c < nc; ++c) s.col[j * nc + c] = a.channels[static_cast<int64_t>(g) * nc + c];
    const float ey = a.row_extent[g];
    s.rlo[j] = std::max(0, static_cast<int>(std::ceil(s.my[j] - ey)) - t.y0);
    s.rhi[j] = std::min(t.rows - 1, static_cast<int>(std::floor(s.my[j] + ey)) - t.y0);
  }
}

// True when Gaussian j has alpha < 1/255 on every lane of a tile row: the exponent's maximum over
// the row's span of dx (lane 0 has dx = dx0, the last lane dx0 - span; the quadratic peaks at dx = -B dy / A),
// with a margin for rounding and the vector exp's error, is below the Gaussian's cut. Skipping such
// a row is exact: every lane would blend alpha = 0 and add zero gradients.
MGSLAM_INLINE bool row_below_cut(const Scratch& s, int64_t j, float dx0, float span, float dy, float bdy,
                                 float cdy) {
  const float A = s.A[j];
  const float d = std::min(std::max(s.kx[j] * dy, dx0 - span), dx0);
  const float peak = (-0.5f * A * d - bdy) * d - cdy;
  const float magnitude = 0.5f * A * d * d + std::fabs(bdy * d) + cdy;
  // The sign bit rather than a float compare: tests/native/test_raster_simd.py keeps the forward
  // free of scalar compares (the mark of a lane mask GCC scalarised).
  return std::signbit(peak + 1e-3f + 1e-5f * magnitude - s.cut[j]);
}

constexpr int kStopCheckEvery = 8;  // Gaussians between checks whether a row group's pixels all stopped

// Rows walked together by the forward pass: two independent transmittance chains keep the
// AVX-512 units busy (the chain of one row is latency bound); AVX2 has registers for one.
template <int W>
constexpr int kRowsPerPass = W == 16 ? 2 : 1;

// Forward, pixel-row outer: a group of rows walks the depth-ordered Gaussians that reach any of
// its rows, with transmittance, counters and channel sums held in registers. A Gaussian listed
// for a row it does not reach only yields alpha < 1/255 there (the row extent is conservative),
// which is skipped, so grouping rows changes nothing but the work.
template <int NC, int W>
MGSLAM_INLINE int64_t forward_tile(int tile, const Args& a, Scratch& s) {
  using F = typename Lanes<W>::F;
  constexpr int R = kRowsPerPass<W>;
  constexpr int kGroups = kTile / R;
  const int nc = NC > 0 ? NC : a.nc;
  const TileGeom t = tile_geom(tile, a);
  gather<NC, RowCut<W>>(t, a, s);
  // Group lists: for each row group the list positions of the Gaussians reaching it, in depth order.
  int64_t group_start[kGroups + 1] = {0};
  for (int64_t j = 0; j < t.count; ++j)
    for (int q = s.rlo[j] / R; q <= s.rhi[j] / R; ++q) ++group_start[q + 1];
  for (int q = 0; q < kGroups; ++q) group_start[q + 1] += group_start[q];
  int32_t* lists = s.row_lists.data();
  {
    int64_t cursor[kGroups];
    std::copy(group_start, group_start + kGroups, cursor);
    for (int64_t j = 0; j < t.count; ++j)
      for (int q = s.rlo[j] / R; q <= s.rhi[j] / R; ++q) lists[cursor[q]++] = static_cast<int32_t>(j);
  }
  int64_t frags = 0;
  const F zero = F{}, one = splat<F>(1.0f);
  const F lane = vload<F>(kLaneIndex);
  const int width = a.k.width;
  auto T_out_v = [](const F& T_live, const F& T_kept) { return T_live > 0.0f ? T_live : T_kept; };
  for (int q = 0; q < kGroups && q * R < t.rows; ++q) {
    for (int h = 0; h < kTile; h += W) {
      const float px0 = static_cast<float>(t.x0 + h);
      // T is the live transmittance and drops to 0 once a pixel stops (so later Gaussians add
      // nothing); T_keep remembers the last non-zero value, the final transmittance of a stopped
      // pixel. The loop-carried chain per row is one multiply, one compare and one blend.
      const F inside = lane + static_cast<float>(h) < static_cast<float>(t.cols) ? one : zero;
      F T[R], T_keep[R], last[R], cnt[R];
      F sums[R][NC > 0 ? NC : 1];
      float py[R];
      for (int i = 0; i < R; ++i) {
        py[i] = static_cast<float>(t.y0 + q * R + i);
        T[i] = q * R + i < t.rows ? inside : zero;
        T_keep[i] = T[i];
        last[i] = splat<F>(-1.0f);
        cnt[i] = zero;
        if constexpr (NC > 0) {
          for (int c = 0; c < NC; ++c) sums[i][c] = zero;
        }
      }
      if constexpr (NC == 0) std::fill(s.acc.begin(), s.acc.begin() + static_cast<size_t>(R * nc) * W, 0.0f);
      for (int64_t k = group_start[q]; k < group_start[q + 1]; ++k) {
        const int32_t j = lists[k];
        const float A = s.A[j], B = s.B[j], C = s.C[j], op = s.op[j];
        const float dx0 = s.mx[j] - px0;
        bool skip[R];
        bool skip_all = true;
        for (int i = 0; i < R; ++i) {
          const float dy = s.my[j] - py[i];
          skip[i] = RowCut<W> && row_below_cut(s, j, dx0, W - 1, dy, B * dy, 0.5f * C * dy * dy);
          skip_all = skip_all && skip[i];
        }
        if (skip_all) continue;
        const float* col = s.col.data() + static_cast<int64_t>(j) * nc;
        const F dx = splat<F>(dx0) - lane;
        const F qx = (-0.5f * A) * dx * dx;
        const F jf = splat<F>(static_cast<float>(j));
        for (int i = 0; i < R; ++i) {
          if (skip[i]) continue;
          const float dy = s.my[j] - py[i];
          const F power = qx - (0.5f * C * dy * dy) - (B * dy) * dx;
          const F og = op * vexp<W>(power);
          const F alpha = og < kAlphaMax ? og : splat<F>(kAlphaMax);
          const F a_used = alpha < kAlphaMin ? zero : alpha;
          const F t_next = T[i] * (1.0f - a_used);  // bitwise T (1 - alpha) where alpha is used
          const F w = t_next < kTransmittanceMin ? zero : a_used * T[i];
          T[i] = t_next < kTransmittanceMin ? zero : t_next;
          T_keep[i] = T[i] > 0.0f ? T[i] : T_keep[i];
          last[i] = w > 0.0f ? jf : last[i];
          cnt[i] += w > 0.0f ? one : zero;
          if constexpr (NC > 0) {
            for (int c = 0; c < NC; ++c) sums[i][c] += w * col[c];
          } else {
            for (int c = 0; c < nc; ++c) {
              float* acc = s.acc.data() + (i * nc + c) * W;
              vstore(acc, vload<F>(acc) + w * col[c]);
            }
          }
          frags += W;
        }
        if ((k - group_start[q]) % kStopCheckEvery == kStopCheckEvery - 1) {
          F live = T[0];
          for (int i = 1; i < R; ++i) live += T[i];
          if (hsum<W>(live) == 0.0f) break;
        }
      }
      for (int i = 0; i < R && q * R + i < t.rows; ++i) {
        alignas(64) float T_out[W], last_out[W], cnt_out[W];
        vstore(T_out, T_out_v(T[i], T_keep[i]));
        vstore(last_out, last[i]);
        vstore(cnt_out, cnt[i]);
        const int lanes = std::min(W, t.cols - h);
        const int64_t pix0 = static_cast<int64_t>(t.y0 + q * R + i) * width + (t.x0 + h);
        for (int x = 0; x < lanes; ++x) {
          a.transmittance[pix0 + x] = T_out[x];
          a.n_contrib[pix0 + x] = static_cast<int32_t>(cnt_out[x]);
          a.last[pix0 + x] = static_cast<int32_t>(last_out[x]);
        }
        // Channel planes to the interleaved H x W x C image, written in address order.
        float* planes = s.out_planes.data();
        for (int c = 0; c < nc; ++c) {
          if constexpr (NC > 0) {
            vstore(planes + c * W, sums[i][c] + T_out_v(T[i], T_keep[i]) * a.background[c]);
          } else {
            vstore(planes + c * W, vload<F>(s.acc.data() + (i * nc + c) * W) +
                                       T_out_v(T[i], T_keep[i]) * a.background[c]);
          }
        }
        float* out = a.image + pix0 * nc;
        for (int x = 0; x < lanes; ++x)
          for (int c = 0; c < nc; ++c) out[x * nc + c] = planes[c * W + x];
      }
    }
  }
  return frags;
}

template <int NC, int W>
MGSLAM_INLINE int64_t backward_tile(int tile, const Args& a, Scratch& s) {
  using F = typename Lanes<W>::F;
  using I = typename Lanes<W>::I;
  const int nc = NC > 0 ? NC : a.nc;
  const int stride = 6 + nc;
  const TileGeom t = tile_geom(tile, a);
  gather<NC, RowCut<W>>(t, a, s);
  const int width = a.k.width;
  float row_max_last[kTile];
  float max_last = -1.0f;
  for (int r = 0; r < kTile; ++r) {
    row_max_last[r] = -1.0f;
    for (int x = 0; x < kTile; ++x) {
      const int p = r * kTile + x;
      const bool inside = r < t.rows && x < t.cols;
      const int64_t pix = static_cast<int64_t>(t.y0 + r) * width + (t.x0 + x);
      float dot_bg = 0.0f;
      for (int c = 0; c < nc; ++c) {
        const float gch = inside ? a.grad_image[pix * nc + c] : 0.0f;
        s.pix[c * kTilePixels + p] = gch;
        dot_bg += gch * a.background[c];
      }
      s.T[p] = inside ? a.transmittance[pix] : 1.0f;
      s.last[p] = inside ? static_cast<float>(a.last[pix]) : -1.0f;
      s.Q[p] = 0.0f;
      s.Bk[p] = inside ? (dot_bg + a.grad_transmittance[pix]) * s.T[p] : 0.0f;
      row_max_last[r] = std::max(row_max_last[r], s.last[p]);
    }
    max_last = std::max(max_last, row_max_last[r]);
  }
  const int64_t j_last = static_cast<int64_t>(max_last);
  for (int64_t j = j_last + 1; j < t.count; ++j) {
    float* out = a.frag_grad + static_cast<int64_t>(a.lists.pair_slots[t.start + j]) * stride;
    for (int c = 0; c < stride; ++c) out[c] = 0.0f;
  }
  int64_t frags = 0;
  const F zero = F{}, one = splat<F>(1.0f);
  F acc_fixed[NC > 0 ? NC : 1];
  for (int64_t j = j_last; j >= 0; --j) {
    const float mx = s.mx[j], my = s.my[j], A = s.A[j], B = s.B[j], C = s.C[j], op = s.op[j];
    const float* col = s.col.data() + j * nc;
    const float jf_s = static_cast<float>(j);
    const F jf = splat<F>(jf_s);
    F g_mx = zero, g_my = zero, g_A = zero, g_B = zero, g_C = zero, g_op = zero;
    if constexpr (NC > 0) {
      for (int c = 0; c < NC; ++c) acc_fixed[c] = zero;
    } else {
      std::fill(s.acc.begin(), s.acc.begin() + static_cast<size_t>(nc) * W, 0.0f);
    }
    for (int r = s.rlo[j]; r <= s.rhi[j]; ++r) {
      if (row_max_last[r] < jf_s) continue;
      const float dy = my - static_cast<float>(t.y0 + r);
      const float cdy = 0.5f * C * dy * dy, bdy = B * dy;
      for (int h = 0; h < kTile; h += W) {
        const float dx0 = mx - static_cast<float>(t.x0 + h);
        if (RowCut<W> && row_below_cut(s, j, dx0, W - 1, dy, bdy, cdy)) continue;
        const int p = r * kTile + h;
        F gc = zero;
        for (int c = 0; c < nc; ++c) gc += vload<F>(s.pix.data() + c * kTilePixels + p) * col[c];
        const F dx = splat<F>(dx0) - vload<F>(kLaneIndex);
        const F power = (-0.5f * A) * dx * dx - cdy - bdy * dx;
        const F G = vexp<W>(power);
        const F og = op * G;
        const F alpha = og < kAlphaMax ? og : splat<F>(kAlphaMax);
        // j <= last as a 0/1 float from the sign bit of last - j + 0.5 (integers in float): a second
        // compare-made mask would be merged with the alpha one into a scalarised integer mask.
        const I before_last = (I)(vload<F>(s.last + p) - jf + 0.5f) >> 31;
        const F valid = alpha < kAlphaMin ? zero : (F)(~before_last & (I)one);
        const F inv = one / (one - alpha);
        const F T = vload<F>(s.T + p), Q = vload<F>(s.Q + p);
        const F t_here = T * inv;
        const F wt = alpha * t_here;
        const F d_alpha = t_here * gc - (Q + vload<F>(s.Bk + p)) * inv;
        const F wv = valid * wt;
        vstore(s.Q + p, Q + wv * gc);
        vstore(s.T + p, T * (one + valid * (inv - one)));  // exactly t_here where valid
        const F live = og > kAlphaMax ? zero : valid;
        const F d_power = live * og * d_alpha;
        g_op += live * G * d_alpha;
        g_mx -= d_power * (A * dx + B * dy);
        g_my -= d_power * (B * dx + C * dy);
        g_A -= (0.5f * d_power) * dx * dx;
        g_B -= d_power * dx * dy;
        g_C -= (0.5f * d_power) * dy * dy;
        if constexpr (NC > 0) {
          for (int c = 0; c < NC; ++c) acc_fixed[c] += wv * vload<F>(s.pix.data() + c * kTilePixels + p);
        } else {
          for (int c = 0; c < nc; ++c) {
            float* ac = s.acc.data() + c * W;
            vstore(ac, vload<F>(ac) + wv * vload<F>(s.pix.data() + c * kTilePixels + p));
          }
        }
        frags += W;
      }
    }
    float* out = a.frag_grad + static_cast<int64_t>(a.lists.pair_slots[t.start + j]) * stride;
    out[0] = hsum<W>(g_mx);
    out[1] = hsum<W>(g_my);
    out[2] = hsum<W>(g_A);
    out[3] = hsum<W>(g_B);
    out[4] = hsum<W>(g_C);
    out[5] = hsum<W>(g_op);
    for (int c = 0; c < nc; ++c) {
      if constexpr (NC > 0) {
        out[6 + c] = hsum<W>(acc_fixed[c]);
      } else {
        out[6 + c] = hsum<W>(vload<F>(s.acc.data() + c * W));
      }
    }
  }
  return frags;
}

// Channel counts with a specialised kernel: colour + depth, colour + 3 features + depth.
template <bool Backward, int W>
MGSLAM_INLINE int64_t tile_dispatch(int tile, const Args& a, Scratch& s) {
  if constexpr (Backward) {
    switch (a.nc) {
      case 4: return backward_tile<4, W>(tile, a, s);
      case 7: return backward_tile<7, W>(tile, a, s);
      default: return backward_tile<0, W>(tile, a, s);
    }
  } else {
    switch (a.nc) {
      case 4: return forward_tile<4, W>(tile, a, s);
      case 7: return forward_tile<7, W>(tile, a, s);
      default: return forward_tile<0, W>(tile, a, s);
    }
  }
}

// One scratch per thread, allocated before the parallel region: an exception (std::bad_alloc) thrown
// inside an OpenMP region terminates the process, outside it reaches Python as MemoryError.
std::vector<Scratch> thread_scratch(const Args& a, int n_threads) {
  std::vector<Scratch> scratch;
  scratch.reserve(static_cast<size_t>(n_threads));
  for (int i = 0; i < n_threads; ++i) scratch.emplace_back(a.max_list, a.nc);
  return scratch;
}

// The parallel tile loop must sit lexically inside each ISA-specific function, so that OpenMP's
// outlined body inherits its target attribute and the inlined tile kernels are compiled for it.
#define MGSLAM_DEFINE_TILE_LOOP(NAME, W, ATTR)                                                  \
  template <bool Backward>                                                                      \
  ATTR int64_t NAME(const Args& a) {                                                            \
    const int n_threads = std::max(1, std::min(omp_get_max_threads(), a.n_tiles));              \
    std::vector<Scratch> scratch = thread_scratch(a, n_threads);                                \
    int64_t frags = 0;                                                                          \
    _Pragma("omp parallel num_threads(n_threads) reduction(+ : frags)") {                       \
      Scratch& s = scratch[omp_get_thread_num()];                                               \
      _Pragma("omp for schedule(dynamic, 1)") for (int t = 0; t < a.n_tiles; ++t)             \
        frags += tile_dispatch<Backward, W>(t, a, s);                                           \
    }                                                                                           \
    return frags;                                                                               \
  }

MGSLAM_DEFINE_TILE_LOOP(tile_loop_avx2, 8, )
#if defined(__x86_64__)
MGSLAM_DEFINE_TILE_LOOP(tile_loop_avx512, 16, MGSLAM_TARGET_AVX512)
#endif

template <bool Backward>
int64_t run_tiles(const Args& a) {
#if defined(__x86_64__)
  if (use_avx512()) return tile_loop_avx512<Backward>(a);
#endif
  return tile_loop_avx2<Backward>(a);
}

}  // namespace

std::atomic<int> g_forced{0};  // 0 automatic, 1 avx2, 2 avx512

namespace {

// Whether the CPU runs the AVX-512 kernels (the target features of MGSLAM_TARGET_AVX512).
bool cpu_has_avx512() {
#if defined(__x86_64__)
  static const bool has = __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512vl") &&
                          __builtin_cpu_supports("avx512bw") && __builtin_cpu_supports("avx512dq") &&
                          __builtin_cpu_supports("avx512cd");
  return has;
#else
  return false;
#endif
}

}  // namespace

bool use_avx512() {
  const int forced = g_forced.load();
  if (forced != 0) return forced == 2;
  return cpu_has_avx512();
}

namespace {

Args make_args(const float* means2d, const float* conics, const float* opacities, const float* channels,
               int nc, const float* background, const float* row_extent, const Intrinsics& k,
               const TileLists& lists) {
  Args a{};
  a.means2d = means2d;
  a.conics = conics;
  a.opacities = opacities;
  a.channels = channels;
  a.background = background;
  a.row_extent = row_extent;
  a.nc = nc;
  a.k = k;
  a.lists = lists;
  a.gx = tiles_x(k);
  a.n_tiles = a.gx * tiles_y(k);
  a.max_list = 1;
  for (int t = 0; t < a.n_tiles; ++t)
    a.max_list = std::max(a.max_list, lists.tile_offsets[t + 1] - lists.tile_offsets[t]);
  return a;
}

}  // namespace

int64_t rasterize_forward(int64_t n, const float* means2d, const float* conics, const float* opacities,
                          const float* channels, int n_channels, const float* background,
                          const float* row_extent, const Intrinsics& k, const TileLists& lists,
                          float* image, float* transmittance, int32_t* n_contrib, int32_t* last) {
  Args a = make_args(means2d, conics, opacities, channels, n_channels, background, row_extent, k, lists);
  a.image = image;
  a.transmittance = transmittance;
  a.n_contrib = n_contrib;
  a.last = last;
  return run_tiles<false>(a);
}

int64_t rasterize_backward(int64_t n, const float* means2d, const float* conics, const float* opacities,
                           const float* channels, int n_channels, const float* background,
                           const float* row_extent, const Intrinsics& k, const TileLists& lists,
                           const float* transmittance, const int32_t* last, const float* grad_image,
                           const float* grad_transmittance, float* grad_means2d, float* grad_conics,
                           float* grad_opacities, float* grad_channels) {
  Args a = make_args(means2d, conics, opacities, channels, n_channels, background, row_extent, k, lists);
  a.transmittance = const_cast<float*>(transmittance);
  a.last = const_cast<int32_t*>(last);
  a.grad_image = grad_image;
  a.grad_transmittance = grad_transmittance;
  const int stride = 6 + n_channels;
  // Every slot is written by its tile (zeros past the tile's last contributor): no initialisation.
  std::unique_ptr<float[]> frag_grad(new float[static_cast<size_t>(lists.n_pairs) * stride]);
  a.frag_grad = frag_grad.get();
  const int64_t frags = run_tiles<true>(a);
  // Each Gaussian sums its own slots in a fixed order: no atomics, bitwise reproducible.
  const int64_t* base = lists.pair_base;
#pragma omp parallel for schedule(static)
  for (int64_t g = 0; g < n; ++g) {
    float sums[6] = {0, 0, 0, 0, 0, 0};
    float* gch = grad_channels + g * n_channels;
    for (int c = 0; c < n_channels; ++c) gch[c] = 0.0f;
    for (int64_t slot = base[g]; slot < base[g + 1]; ++slot) {
      const float* f = frag_grad.get() + slot * stride;
      for (int c = 0; c < 6; ++c) sums[c] += f[c];
      for (int c = 0; c < n_channels; ++c) gch[c] += f[6 + c];
    }
    grad_means2d[2 * g] = sums[0];
    grad_means2d[2 * g + 1] = sums[1];
    grad_conics[3 * g] = sums[2];
    grad_conics[3 * g + 1] = sums[3];
    grad_conics[3 * g + 2] = sums[4];
    grad_opacities[g] = sums[5];
  }
  return frags;
}

std::string simd_path() { return use_avx512() ? "avx512" : "avx2"; }

void force_simd_path(const std::string& path) {
  if (path != "" && path != "avx2" && path != "avx512")
    throw std::invalid_argument("raster_force_simd_path: path must be '', 'avx2' or 'avx512', got '" + path + "'");
  if (path == "avx512" && !cpu_has_avx512())
    throw std::invalid_argument(
        "raster_force_simd_path: this CPU lacks AVX-512 (avx512f/vl/bw/dq/cd), so the avx512 kernels "
        "cannot run here; use 'avx2' or '' (automatic)");
  g_forced.store(path == "avx2" ? 1 : path == "avx512" ? 2 : 0);
}

}  // namespace mgslam::raster
