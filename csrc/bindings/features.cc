// Bindings of csrc/features: LBD line descriptors.
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>

#include "features/lbd.h"

namespace nb = nanobind;

namespace {

using Image = nb::ndarray<const uint8_t, nb::ndim<2>, nb::c_contig, nb::device::cpu>;
using Segments = nb::ndarray<const float, nb::ndim<2>, nb::c_contig, nb::device::cpu>;
using Floats = nb::ndarray<float, nb::ndim<2>, nb::c_contig, nb::device::cpu>;
using Bytes = nb::ndarray<uint8_t, nb::ndim<2>, nb::c_contig, nb::device::cpu>;
using Flags = nb::ndarray<bool, nb::ndim<1>, nb::c_contig, nb::device::cpu>;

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
}
