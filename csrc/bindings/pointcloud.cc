#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>

#include "pointcloud/backproject.h"

namespace nb = nanobind;
using DepthIn = nb::ndarray<const float, nb::ndim<2>, nb::c_contig, nb::device::cpu>;
using Cloud = nb::ndarray<float, nb::ndim<3>, nb::c_contig, nb::device::cpu>;

void bind_pointcloud(nb::module_& m) {
  m.def(
      "backproject_depth",
      [](DepthIn depth, float fx, float fy, float cx, float cy, float max_rel_jump, Cloud points,
         Cloud normals) {
        const int64_t h = depth.shape(0), w = depth.shape(1);
        if (points.shape(0) != h || points.shape(1) != w || points.shape(2) != 3 ||
            normals.shape(0) != h || normals.shape(1) != w || normals.shape(2) != 3)
          throw nb::value_error("backproject_depth: outputs must be H x W x 3 like depth");
        nb::gil_scoped_release release;
        return mgslam::backproject_depth(depth.data(), h, w, fx, fy, cx, cy, max_rel_jump,
                                         points.data(), normals.data());
      },
      nb::arg("depth_m"), nb::arg("fx"), nb::arg("fy"), nb::arg("cx"), nb::arg("cy"),
      nb::arg("max_rel_jump"), nb::arg("points_in_cam"), nb::arg("normals_in_cam"),
      "Back-projects depth (H x W metres) into points and normals (H x W x 3, camera frame); "
      "returns the valid count.");
}
