// Bindings of csrc/features: LBD line descriptors, line segment fusion.
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>

#include "features/fusion.h"
#include "features/lbd.h"

namespace nb = nanobind;

namespace {

using Image = nb::ndarray<const uint8_t, nb::ndim<2>, nb::c_contig, nb::device::cpu>;
using Segments = nb::ndarray<const float, nb::ndim<2>, nb::c_contig, nb::device::cpu>;
using Floats = nb::ndarray<float, nb::ndim<2>, nb::c_contig, nb::device::cpu>;
using Bytes = nb::ndarray<uint8_t, nb::ndim<2>, nb::c_contig, nb::device::cpu>;
using Flags = nb::ndarray<bool, nb::ndim<1>, nb::c_contig, nb::device::cpu>;
using SegmentsOut = nb::ndarray<float, nb::ndim<2>, nb::c_contig, nb::device::cpu>;

}  // namespace

void bind_features(nb::module_& m) {
  m.def(
      "lbd_describe",
      [](Image image, Segments segments, int band_width, float min_inside, int n_threads,
         Floats floats, Bytes bits, Flags valid) {
        const int64_t k = segments.shape(0);
        if (segments.shape(1) != 4) throw nb::value_error("lbd_describe: segments must be K x 4");
        if (floats.shape(0) != k || floats.shape(1) != mgslam::lbd::kFloats || bits.shape(0) != k ||
            bits.shape(1) != mgslam::lbd::kBytes || valid.shape(0) != k)
          throw nb::value_error("lbd_describe: outputs must be K x 72 float32, K x 32 uint8, K bool");
        if (band_width < 1) throw nb::value_error("lbd_describe: band_width must be >= 1");
        if (image.shape(0) * image.shape(1) >= (int64_t{1} << 31))
          throw nb::value_error("lbd_describe: the image must have fewer than 2^31 pixels");
        nb::gil_scoped_release release;
        return mgslam::lbd::describe(image.data(), image.shape(0), image.shape(1), segments.data(), k,
                                     band_width, min_inside, n_threads, floats.data(), bits.data(),
                                     reinterpret_cast<uint8_t*>(valid.data()));
      },
      nb::arg("image"), nb::arg("segments_px"), nb::arg("band_width"), nb::arg("min_inside"),
      nb::arg("n_threads"), nb::arg("floats"), nb::arg("bits"), nb::arg("valid"),
      "LBD of K segments (x0 y0 x1 y1, image px) on an H x W uint8 image into caller-allocated "
      "K x 72 float32, K x 32 uint8 and K bool arrays; returns the valid count.");
  m.def(
      "fuse_segments",
      [](Segments segments, double cos_max_angle, double max_gap_px, double max_perp_px,
         double max_overlap_px, int max_rounds, SegmentsOut out) {
        const int64_t n = segments.shape(0);
        if (segments.shape(1) != 4 || out.shape(0) != n || out.shape(1) != 4)
          throw nb::value_error("fuse_segments: segments and out must be N x 4");
        const mgslam::fusion::Params params{cos_max_angle, max_gap_px, max_perp_px, max_overlap_px, max_rounds};
        nb::gil_scoped_release release;
        return mgslam::fusion::fuse_segments(segments.data(), n, params, out.data());
      },
      nb::arg("segments_px"), nb::arg("cos_max_angle"), nb::arg("max_gap_px"), nb::arg("max_perp_px"),
      nb::arg("max_overlap_px"), nb::arg("max_rounds"), nb::arg("out"),
      "Fuses N x 4 float32 segments into the first rows of a caller-allocated N x 4 float32 array; "
      "returns how many rows it wrote.");
}
