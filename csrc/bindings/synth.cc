#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>

#include "synth/shade.h"

namespace nb = nanobind;
template <typename T, size_t D>
using In = nb::ndarray<const T, nb::ndim<D>, nb::c_contig, nb::device::cpu>;
template <typename T, size_t D>
using Out = nb::ndarray<T, nb::ndim<D>, nb::c_contig, nb::device::cpu>;

void bind_synth(nb::module_& m) {
  m.def(
      "shade_textured",
      [](In<float, 2> face_texel, In<int32_t, 1> face_material, In<uint64_t, 1> texels,
         In<int32_t, 2> level_start, In<int32_t, 2> level_side, In<float, 2> level_scale,
         In<int32_t, 1> last_level, In<float, 1> irradiance, In<int32_t, 1> quad_offset,
         In<int32_t, 1> quad_na, In<int32_t, 1> quad_nb, In<int32_t, 2> prim, In<float, 3> bary, float gain,
         Out<float, 3> texel_scratch, Out<float, 3> rgb) {
        const int64_t h = prim.shape(0), w = prim.shape(1);
        const int64_t n_faces = face_texel.shape(0), n_materials = level_start.shape(0);
        const int64_t n_quads = quad_offset.shape(0);
        if (face_texel.shape(1) != 6 || face_material.shape(0) != n_faces || 2 * n_quads != n_faces)
          throw nb::value_error("shade_textured: face tables must be T x 6 and T, with T = 2 x quads");
        if (level_side.shape(0) != n_materials || level_scale.shape(0) != n_materials ||
            level_side.shape(1) != level_start.shape(1) || level_scale.shape(1) != level_start.shape(1) ||
            last_level.shape(0) != n_materials)
          throw nb::value_error("shade_textured: level tables must all be M x L (last_level: M)");
        if (quad_na.shape(0) != n_quads || quad_nb.shape(0) != n_quads)
          throw nb::value_error("shade_textured: quad tables must have one entry per quad");
        if (bary.shape(0) != h || bary.shape(1) != w || bary.shape(2) != 2 || rgb.shape(0) != h ||
            rgb.shape(1) != w || rgb.shape(2) != 3 || texel_scratch.shape(0) != h ||
            texel_scratch.shape(1) != w || texel_scratch.shape(2) != 2)
          throw nb::value_error("shade_textured: bary, texel_scratch and rgb must be H x W x 2/2/3 like prim");
        const mgslam::synth::ShadeTables tables{face_texel.data(), face_material.data(), texels.data(),
                                                level_start.data(), level_side.data(), level_scale.data(),
                                                last_level.data(), static_cast<int32_t>(level_start.shape(1)),
                                                irradiance.data(), quad_offset.data(), quad_na.data(),
                                                quad_nb.data()};
        nb::gil_scoped_release release;
        mgslam::synth::shade_textured(tables, prim.data(), bary.data(), h, w, gain, texel_scratch.data(),
                                      rgb.data());
      },
      nb::arg("face_texel"), nb::arg("face_material"), nb::arg("texels"), nb::arg("level_start"),
      nb::arg("level_side"), nb::arg("level_scale"), nb::arg("last_level"), nb::arg("irradiance"),
      nb::arg("quad_offset"), nb::arg("quad_na"), nb::arg("quad_nb"), nb::arg("prim"), nb::arg("bary"),
      nb::arg("gain"), nb::arg("texel_scratch"), nb::arg("rgb"),
      "Textured, lightmapped shading of ray-cast hits into rgb (H x W x 3 float32); see ops/shading.py.");
}
