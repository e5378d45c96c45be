// The A/B harness of benchmarks/raster_ab.py: the base revision's tile kernels (namespace mgslam_base)
// and the working tree's, interleaved on one thread; prints one JSON line.
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <string>
#include <vector>
#include "raster/raster.h"
// The base build's entry points; its Intrinsics and TileLists have the layout of ours (cast below).
namespace mgslam_base { namespace raster {
struct Intrinsics;
struct TileLists;
int64_t rasterize_forward(int64_t, const float*, const float*, const float*, const float*, int, const float*,
                          const float*, const Intrinsics&, const TileLists&, float*, float*, int32_t*, int32_t*);
int64_t rasterize_backward(int64_t, const float*, const float*, const float*, const float*, int, const float*,
                           const float*, const Intrinsics&, const TileLists&, const float*, const int32_t*,
                           const float*, const float*, float*, float*, float*, float*);
void force_simd_path(const std::string&);
} }
namespace rs = mgslam::raster;
static double cpu_ms() { timespec t; clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t); return t.tv_sec * 1e3 + t.tv_nsec / 1e6; }
int main(int argc, char** argv) {
  FILE* f = std::fopen(argv[1], "rb");
  const int rounds = std::atoi(argv[2]);
  rs::force_simd_path(argv[3]);
  mgslam_base::raster::force_simd_path(argv[3]);
  int64_t hdr[4];
  if (std::fread(hdr, 8, 4, f) != 4) return 1;
  const int64_t n = hdr[0], nc = hdr[3];
  const int w = static_cast<int>(hdr[1]), h = static_cast<int>(hdr[2]);
  auto rd = [&](size_t c) { std::vector<float> v(c); if (std::fread(v.data(), 4, c, f) != c) std::exit(1); return v; };
  auto m2d = rd(n * 2), con = rd(n * 3), op = rd(n), dep = rd(n), ch = rd(n * nc), gi = rd(w * h * nc), gt = rd(w * h);
  std::vector<int32_t> rad(n);
  if (std::fread(rad.data(), 4, n, f) != static_cast<size_t>(n)) return 1;
  const rs::Intrinsics k{1, 1, 0, 0, w, h};
  std::vector<int32_t> rects(n * 4);
  std::vector<float> ext(n);
  std::vector<int64_t> base(n + 1), offsets(rs::tiles_x(k) * rs::tiles_y(k) + 1);
  const int64_t p = rs::bin_count(n, m2d.data(), con.data(), op.data(), rad.data(), k, rects.data(), ext.data(), base.data());
  std::vector<int32_t> ids(p), slots(p);
  rs::bin_fill(n, dep.data(), rects.data(), base.data(), k, offsets.data(), ids.data(), slots.data());
  const rs::TileLists lists{offsets.data(), ids.data(), slots.data(), base.data(), p};
  std::vector<float> bg(nc, 0.0f);
  struct Out { std::vector<float> img, T, gm, gc, go, gch; std::vector<int32_t> cnt, last; double fwd = 1e30, bwd = 1e30; int64_t ff = 0, bf = 0; };
  Out out[2];
  for (Out& o : out) { o.img.resize(w * h * nc); o.T.resize(w * h); o.cnt.resize(w * h); o.last.resize(w * h);
                       o.gm.resize(n * 2); o.gc.resize(n * 3); o.go.resize(n); o.gch.resize(n * nc); }
  for (int r = 0; r < rounds; ++r)
    for (int v = 0; v < 2; ++v) {
      Out& o = out[v];
      namespace bs = mgslam_base::raster;
      const auto& bk = *reinterpret_cast<const bs::Intrinsics*>(&k);
      const auto& bl = *reinterpret_cast<const bs::TileLists*>(&lists);
      const double t0 = cpu_ms();
      o.ff = v == 0 ? bs::rasterize_forward(n, m2d.data(), con.data(), op.data(), ch.data(), nc, bg.data(), ext.data(), bk, bl, o.img.data(), o.T.data(), o.cnt.data(), o.last.data())
                    : rs::rasterize_forward(n, m2d.data(), con.data(), op.data(), ch.data(), nc, bg.data(), ext.data(), k, lists, o.img.data(), o.T.data(), o.cnt.data(), o.last.data());
      const double t1 = cpu_ms();
      o.bf = v == 0 ? bs::rasterize_backward(n, m2d.data(), con.data(), op.data(), ch.data(), nc, bg.data(), ext.data(), bk, bl, o.T.data(), o.last.data(), gi.data(), gt.data(), o.gm.data(), o.gc.data(), o.go.data(), o.gch.data())
                    : rs::rasterize_backward(n, m2d.data(), con.data(), op.data(), ch.data(), nc, bg.data(), ext.data(), k, lists, o.T.data(), o.last.data(), gi.data(), gt.data(), o.gm.data(), o.gc.data(), o.go.data(), o.gch.data());
      const double t2 = cpu_ms();
      o.fwd = std::min(o.fwd, t1 - t0);
      o.bwd = std::min(o.bwd, t2 - t1);
    }
  auto same = [](const auto& a, const auto& b) { return std::memcmp(a.data(), b.data(), a.size() * 4) == 0; };
  const bool identical = same(out[0].img, out[1].img) && same(out[0].T, out[1].T) && same(out[0].cnt, out[1].cnt) &&
                         same(out[0].last, out[1].last) && same(out[0].gm, out[1].gm) && same(out[0].gc, out[1].gc) &&
                         same(out[0].go, out[1].go) && same(out[0].gch, out[1].gch);
  std::printf("{\"base\": {\"forward_ms\": %.4f, \"backward_ms\": %.4f, \"forward_fragments\": %lld, \"backward_fragments\": %lld}, "
              "\"new\": {\"forward_ms\": %.4f, \"backward_ms\": %.4f, \"forward_fragments\": %lld, \"backward_fragments\": %lld}, "
              "\"bitwise_identical\": %s}\n",
              out[0].fwd, out[0].bwd, (long long)out[0].ff, (long long)out[0].bf, out[1].fwd, out[1].bwd,
              (long long)out[1].ff, (long long)out[1].bf, identical ? "true" : "false");
}
