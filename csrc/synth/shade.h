// Textured, lightmapped shading of ray-cast hits (synthetic scenes): albedo from a mip-mapped
// atlas at a level of detail from screen-space texel steps, times baked irradiance.
#pragma once
#include <cstdint>

namespace mgslam::synth {

// Static per-scene tables (see src/mgslam/ops/shading.py for the numpy twin).
//   face_texel: T x 6, level-0 texel coordinates c0 + w1 e1 + w2 e2 as (x0, x1, x2, y0, y1, y2)
//     with w1, w2 the hit's barycentrics; face_material: T material ids.
//   texels: the atlas, one uint64 per texel holding R, G, B (0..255) in 16-bit lanes 0, 1, 2.
//   level_start / level_side / level_scale: M x n_levels first texel, side (a power of two) and
//     level-0 -> level scale of each material's mip levels; last_level: M, its coarsest level.
//   irradiance: lightmap samples; quad q (triangles 2q, 2q+1) owns an n_a x n_b grid starting at
//     quad_offset[q], row-major in b.
struct ShadeTables {
  const float* face_texel;
  const int32_t* face_material;
  const uint64_t* texels;
  const int32_t* level_start;
  const int32_t* level_side;
  const float* level_scale;
  const int32_t* last_level;
  int32_t n_levels;
  const float* irradiance;
  const int32_t* quad_offset;
  const int32_t* quad_na;
  const int32_t* quad_nb;
};

// prim: H x W triangle ids (-1 = miss); bary: H x W x 2 barycentrics (w1, w2).
// texel_scratch: H x W x 2 floats of work space. rgb_out: H x W x 3, written: the blended 16-bit
// lanes times irradiance times gain (0 where nothing was hit).
void shade_textured(const ShadeTables& tables, const int32_t* prim, const float* bary, int64_t height,
                    int64_t width, float gain, float* texel_scratch, float* rgb_out);

}  // namespace mgslam::synth
