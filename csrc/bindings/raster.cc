// Bindings of the Gaussian rasteriser (csrc/raster). Arrays are C-contiguous CPU arrays; outputs are
// allocated by the caller (mgslam.ops.raster); every call releases the GIL.
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/string.h>

#include <string>

#include "raster/raster.h"

namespace nb = nanobind;
namespace rs = mgslam::raster;

namespace {

template <typename T>
using In = nb::ndarray<const T, nb::c_contig, nb::device::cpu>;
template <typename T>
using Out = nb::ndarray<T, nb::c_contig, nb::device::cpu>;

template <typename A>
void expect(const char* fn, const char* name, const A& a, std::initializer_list<int64_t> shape) {
  bool ok = a.ndim() == shape.size();
  size_t d = 0;
  for (int64_t s : shape) {
    if (!ok) break;
    ok = s < 0 || static_cast<int64_t>(a.shape(d)) == s;
    ++d;
  }
  if (!ok) throw nb::value_error((std::string(fn) + ": " + name + " has the wrong shape").c_str());
}

constexpr int kMaxImageSide = 1 << 16;

rs::Intrinsics intrinsics(float fx, float fy, float cx, float cy, int width, int height) {
  if (width <= 0 || height <= 0 || width > kMaxImageSide || height > kMaxImageSide)
    throw nb::value_error("raster: image width and height must be in [1, 65536]");
  return {fx, fy, cx, cy, width, height};
}

int64_t n_tiles(int width, int height) {
  return static_cast<int64_t>((width + rs::kTile - 1) / rs::kTile) * ((height + rs::kTile - 1) / rs::kTile);
}

[[noreturn]] void inconsistent(const char* fn, const std::string& what) {
  throw nb::value_error((std::string(fn) + ": inconsistent tile lists: " + what).c_str());
}

// offsets[0] == 0, non-decreasing, offsets[count] == total.
void check_offsets(const char* fn, const char* name, const int64_t* offsets, int64_t count, int64_t total) {
  if (offsets[0] != 0) inconsistent(fn, std::string(name) + "[0] must be 0");
  for (int64_t i = 0; i < count; ++i)
    if (offsets[i + 1] < offsets[i]) inconsistent(fn, std::string(name) + " must be non-decreasing");
  if (offsets[count] != total)
    inconsistent(fn, std::string(name) + "[-1] must equal the number of pairs (" + std::to_string(total) + ")");
}

template <typename T>
void check_range(const char* fn, const char* name, const T* values, int64_t count, int64_t lo, int64_t hi) {
  for (int64_t i = 0; i < count; ++i)
    if (values[i] < lo || values[i] >= hi)
      inconsistent(fn, std::string(name) + " holds " + std::to_string(values[i]) + ", outside [" +
                           std::to_string(lo) + ", " + std::to_string(hi) + ")");
}

// What the tile kernels index with: every offset, Gaussian id and slot in bounds (O(tiles + N + P),
// next to the O(256 P) blending).
void check_tile_lists(const char* fn, int64_t n, int64_t tiles, const int64_t* tile_offsets,
                      const int32_t* tile_gaussians, const int32_t* pair_slots, const int64_t* pair_base, int64_t p) {
  check_offsets(fn, "tile_offsets", tile_offsets, tiles, p);
  check_offsets(fn, "pair_base", pair_base, n, p);
  check_range(fn, "tile_gaussians", tile_gaussians, p, 0, n);
  check_range(fn, "pair_slots", pair_slots, p, 0, p);
}

}  // namespace

void bind_raster(nb::module_& m) {
  m.def(
      "raster_project_forward",
      [](In<float> means, In<float> log_scales, In<float> quats, In<float> view, float fx, float fy, float cx,
         float cy, int width, int height, float near_m, Out<float> means2d, Out<float> conics,
         Out<float> depths, Out<int32_t> radii) {
        const char* fn = "raster_project_forward";
        const int64_t n = means.ndim() == 2 ? means.shape(0) : -1;
        expect(fn, "means", means, {n, 3});
        expect(fn, "log_scales", log_scales, {n, 3});
        expect(fn, "quats", quats, {n, 4});
        expect(fn, "view", view, {4, 4});
        expect(fn, "means2d", means2d, {n, 2});
        expect(fn, "conics", conics, {n, 3});
        expect(fn, "depths", depths, {n});
        expect(fn, "radii", radii, {n});
        const rs::Intrinsics k = intrinsics(fx, fy, cx, cy, width, height);
        nb::gil_scoped_release release;
        rs::project_forward(n, means.data(), log_scales.data(), quats.data(), view.data(), k, near_m,
                            means2d.data(), conics.data(), depths.data(), radii.data());
      },
      "Projects N Gaussians: writes means2d N x 2, conics N x 3, depths N, radii N (0 = culled).");
  m.def(
      "raster_project_backward",
      [](In<float> means, In<float> log_scales, In<float> quats, In<float> view, float fx, float fy, float cx,
         float cy, int width, int height, In<int32_t> radii, In<float> grad_means2d, In<float> grad_conics,
         In<float> grad_depths, Out<float> grad_means, Out<float> grad_log_scales, Out<float> grad_quats,
         Out<float> grad_view) {
        const char* fn = "raster_project_backward";
        const int64_t n = means.ndim() == 2 ? means.shape(0) : -1;
        expect(fn, "means", means, {n, 3});
        expect(fn, "log_scales", log_scales, {n, 3});
        expect(fn, "quats", quats, {n, 4});
        expect(fn, "view", view, {4, 4});
        expect(fn, "radii", radii, {n});
        expect(fn, "grad_means2d", grad_means2d, {n, 2});
        expect(fn, "grad_conics", grad_conics, {n, 3});
        expect(fn, "grad_depths", grad_depths, {n});
        expect(fn, "grad_means", grad_means, {n, 3});
        expect(fn, "grad_log_scales", grad_log_scales, {n, 3});
        expect(fn, "grad_quats", grad_quats, {n, 4});
        expect(fn, "grad_view", grad_view, {4, 4});
        const rs::Intrinsics k = intrinsics(fx, fy, cx, cy, width, height);
        nb::gil_scoped_release release;
        rs::project_backward(n, means.data(), log_scales.data(), quats.data(), view.data(), k, radii.data(),
                             grad_means2d.data(), grad_conics.data(), grad_depths.data(), grad_means.data(),
                             grad_log_scales.data(), grad_quats.data(), grad_view.data());
      },
      "Chain rule of raster_project_forward: gradients of means, log-scales, quaternions and the 4 x 4 view.");
  m.def(
      "raster_bin_count",
      [](In<float> means2d, In<float> conics, In<float> opacities, In<int32_t> radii, int width, int height,
         Out<int32_t> rects, Out<float> row_extent, Out<int64_t> pair_base) {
        const char* fn = "raster_bin_count";
        const int64_t n = means2d.ndim() == 2 ? means2d.shape(0) : -1;
        expect(fn, "means2d", means2d, {n, 2});
        expect(fn, "conics", conics, {n, 3});
        expect(fn, "opacities", opacities, {n});
        expect(fn, "radii", radii, {n});
        expect(fn, "rects", rects, {n, 4});
        expect(fn, "row_extent", row_extent, {n});
        expect(fn, "pair_base", pair_base, {n + 1});
        const rs::Intrinsics k = intrinsics(1, 1, 0, 0, width, height);
        nb::gil_scoped_release release;
        return rs::bin_count(n, means2d.data(), conics.data(), opacities.data(), radii.data(), k, rects.data(),
                             row_extent.data(), pair_base.data());
      },
      "Tile rectangles of N Gaussians; returns the number of (tile, Gaussian) pairs.");
  m.def(
      "raster_bin_fill",
      [](In<float> depths, In<int32_t> rects, In<int64_t> pair_base, int width, int height,
         Out<int64_t> tile_offsets, Out<int32_t> tile_gaussians, Out<int32_t> pair_slots) {
        const char* fn = "raster_bin_fill";
        const int64_t n = depths.ndim() == 1 ? depths.shape(0) : -1;
        expect(fn, "depths", depths, {n});
        expect(fn, "rects", rects, {n, 4});
        expect(fn, "pair_base", pair_base, {n + 1});
        expect(fn, "tile_offsets", tile_offsets, {n_tiles(width, height) + 1});
        const int64_t p = pair_base.data()[n];
        expect(fn, "tile_gaussians", tile_gaussians, {p});
        expect(fn, "pair_slots", pair_slots, {p});
        if (p >= (int64_t{1} << 31)) throw nb::value_error("raster_bin_fill: more than 2^31 tile pairs");
        const rs::Intrinsics k = intrinsics(1, 1, 0, 0, width, height);
        // bin_fill writes where rects and pair_base say: each rectangle inside the tile grid, each
        // Gaussian's pair count its rectangle's area.
        const int32_t* r = rects.data();
        const int64_t* base = pair_base.data();
        if (base[0] != 0) inconsistent(fn, "pair_base[0] must be 0");
        for (int64_t g = 0; g < n; ++g, r += 4) {
          if (!(0 <= r[0] && r[0] <= r[2] && r[2] <= rs::tiles_x(k) && 0 <= r[1] && r[1] <= r[3] &&
                r[3] <= rs::tiles_y(k)))
            inconsistent(fn, "rects[" + std::to_string(g) + "] is not a rectangle of the tile grid");
          if (base[g + 1] - base[g] != static_cast<int64_t>(r[2] - r[0]) * (r[3] - r[1]))
            inconsistent(fn, "pair_base does not count the tiles of rects[" + std::to_string(g) + "]");
        }
        nb::gil_scoped_release release;
        rs::bin_fill(n, depths.data(), rects.data(), pair_base.data(), k, tile_offsets.data(),
                     tile_gaussians.data(), pair_slots.data());
      },
      "Per-tile Gaussian lists sorted by depth.");
  m.def(
      "raster_forward",
      [](In<float> means2d, In<float> conics, In<float> opacities, In<float> channels, In<float> background,
         In<float> row_extent, int width, int height, In<int64_t> tile_offsets, In<int32_t> tile_gaussians,
         In<int32_t> pair_slots, In<int64_t> pair_base, Out<float> image, Out<float> transmittance,
         Out<int32_t> n_contrib, Out<int32_t> last) {
        const char* fn = "raster_forward";
        const int64_t n = means2d.ndim() == 2 ? means2d.shape(0) : -1;
        const int64_t nc = channels.ndim() == 2 ? channels.shape(1) : -1;
        expect(fn, "means2d", means2d, {n, 2});
        expect(fn, "conics", conics, {n, 3});
        expect(fn, "opacities", opacities, {n});
        expect(fn, "channels", channels, {n, nc});
        expect(fn, "background", background, {nc});
        expect(fn, "row_extent", row_extent, {n});
        expect(fn, "tile_offsets", tile_offsets, {n_tiles(width, height) + 1});
        expect(fn, "pair_base", pair_base, {n + 1});
        const int64_t p = tile_gaussians.ndim() == 1 ? tile_gaussians.shape(0) : -1;
        expect(fn, "pair_slots", pair_slots, {p});
        expect(fn, "image", image, {height, width, nc});
        expect(fn, "transmittance", transmittance, {height, width});
        expect(fn, "n_contrib", n_contrib, {height, width});
        expect(fn, "last", last, {height, width});
        if (nc < 1) throw nb::value_error("raster_forward: need at least one channel");
        const rs::Intrinsics k = intrinsics(1, 1, 0, 0, width, height);
        check_tile_lists(fn, n, n_tiles(width, height), tile_offsets.data(), tile_gaussians.data(),
                         pair_slots.data(), pair_base.data(), p);
        const rs::TileLists lists{tile_offsets.data(), tile_gaussians.data(), pair_slots.data(), pair_base.data(),
                                  p};
        nb::gil_scoped_release release;
        return rs::rasterize_forward(n, means2d.data(), conics.data(), opacities.data(), channels.data(),
                                     static_cast<int>(nc), background.data(), row_extent.data(), k, lists,
                                     image.data(), transmittance.data(), n_contrib.data(), last.data());
      },
      "Front-to-back blending over tiles; returns the number of Gaussian-pixel evaluations.");
  m.def(
      "raster_backward",
      [](In<float> means2d, In<float> conics, In<float> opacities, In<float> channels, In<float> background,
         In<float> row_extent, int width, int height, In<int64_t> tile_offsets, In<int32_t> tile_gaussians,
         In<int32_t> pair_slots, In<int64_t> pair_base, In<float> transmittance, In<int32_t> last,
         In<float> grad_image, In<float> grad_transmittance, Out<float> grad_means2d, Out<float> grad_conics,
         Out<float> grad_opacities, Out<float> grad_channels) {
        const char* fn = "raster_backward";
        const int64_t n = means2d.ndim() == 2 ? means2d.shape(0) : -1;
        const int64_t nc = channels.ndim() == 2 ? channels.shape(1) : -1;
        expect(fn, "means2d", means2d, {n, 2});
        expect(fn, "conics", conics, {n, 3});
        expect(fn, "opacities", opacities, {n});
        expect(fn, "channels", channels, {n, nc});
        expect(fn, "background", background, {nc});
        expect(fn, "row_extent", row_extent, {n});
        expect(fn, "tile_offsets", tile_offsets, {n_tiles(width, height) + 1});
        expect(fn, "pair_base", pair_base, {n + 1});
        const int64_t p = tile_gaussians.ndim() == 1 ? tile_gaussians.shape(0) : -1;
        expect(fn, "pair_slots", pair_slots, {p});
        expect(fn, "transmittance", transmittance, {height, width});
        expect(fn, "last", last, {height, width});
        expect(fn, "grad_image", grad_image, {height, width, nc});
        expect(fn, "grad_transmittance", grad_transmittance, {height, width});
        expect(fn, "grad_means2d", grad_means2d, {n, 2});
        expect(fn, "grad_conics", grad_conics, {n, 3});
        expect(fn, "grad_opacities", grad_opacities, {n});
        expect(fn, "grad_channels", grad_channels, {n, nc});
        const rs::Intrinsics k = intrinsics(1, 1, 0, 0, width, height);
        check_tile_lists(fn, n, n_tiles(width, height), tile_offsets.data(), tile_gaussians.data(),
                         pair_slots.data(), pair_base.data(), p);
        // last: each pixel's last contributor, a position in its own tile's list (or -1).
        const int64_t* off = tile_offsets.data();
        const int32_t* lp = last.data();
        for (int y = 0; y < height; ++y)
          for (int x = 0; x < width; ++x) {
            const int64_t t = static_cast<int64_t>(y / rs::kTile) * rs::tiles_x(k) + x / rs::kTile;
            const int32_t l = lp[static_cast<int64_t>(y) * width + x];
            if (l < -1 || l >= off[t + 1] - off[t])
              inconsistent(fn, "last holds " + std::to_string(l) + " beyond its tile's list");
          }
        const rs::TileLists lists{tile_offsets.data(), tile_gaussians.data(), pair_slots.data(), pair_base.data(),
                                  p};
        nb::gil_scoped_release release;
        return rs::rasterize_backward(n, means2d.data(), conics.data(), opacities.data(), channels.data(),
                                      static_cast<int>(nc), background.data(), row_extent.data(), k, lists,
                                      transmittance.data(), last.data(), grad_image.data(),
                                      grad_transmittance.data(), grad_means2d.data(), grad_conics.data(),
                                      grad_opacities.data(), grad_channels.data());
      },
      "Reverse traversal of raster_forward; returns the number of Gaussian-pixel evaluations.");
  m.def("raster_simd_path", &rs::simd_path, "The SIMD path the tile kernels take on this CPU.");
  m.def("raster_force_simd_path", &rs::force_simd_path, nb::arg("path"),
        "Forces 'avx2' or 'avx512' tile kernels ('' = automatic), for benchmarks.");
}
