#include "synth/shade.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace mgslam::synth {
namespace {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

// Largest texel-coordinate change to neighbour j on the same quad, NaN otherwise.
inline float texel_step(const int32_t* prim, const float* texel, int64_t i, int64_t j, int32_t quad) {
  const int32_t pj = prim[j];
  if (pj < 0 || (pj >> 1) != quad) return kNaN;
  return std::max(std::fabs(texel[2 * i] - texel[2 * j]), std::fabs(texel[2 * i + 1] - texel[2 * j + 1]));
}

inline float level_of_detail(const int32_t* prim, const float* texel, int64_t v, int64_t u, int64_t height,
                             int64_t width) {
  const int64_t i = v * width + u;
  const int32_t quad = prim[i] >> 1;
  const float left = u > 0 ? texel_step(prim, texel, i, i - 1, quad) : kNaN;
  const float right = u + 1 < width ? texel_step(prim, texel, i, i + 1, quad) : kNaN;
  const float up = v > 0 ? texel_step(prim, texel, i, i - width, quad) : kNaN;
  const float down = v + 1 < height ? texel_step(prim, texel, i, i + width, quad) : kNaN;
  float footprint = std::fmax(std::fmin(left, right), std::fmin(up, down));
  if (std::isnan(footprint)) footprint = 1.0f;
  return std::log2(std::max(footprint, 1.0f));
}

inline uint64_t albedo(const ShadeTables& t, int32_t material, float tx, float ty, float lod) {
  const int32_t level = std::min(static_cast<int32_t>(std::nearbyint(lod)), t.n_levels - 1);
  const int32_t key = material * t.n_levels + std::min(level, t.last_level[material]);
  const int32_t start = t.level_start[key], side = t.level_side[key];
  const float scale = t.level_scale[key];
  const float sx = tx * scale - 0.5f, sy = ty * scale - 0.5f;
  const float x0f = std::floor(sx), y0f = std::floor(sy);
  const uint64_t wx = static_cast<uint64_t>(std::nearbyint((sx - x0f) * 16.0f));
  const uint64_t wy = static_cast<uint64_t>(std::nearbyint((sy - y0f) * 16.0f));
  const int32_t mask = side - 1;
  const int32_t x0 = static_cast<int32_t>(x0f) & mask, y0 = static_cast<int32_t>(y0f) & mask;
  const int32_t x1 = (x0 + 1) & mask, y1 = (y0 + 1) & mask;
  const uint64_t* row0 = t.texels + start + static_cast<int64_t>(y0) * side;
  const uint64_t* row1 = t.texels + start + static_cast<int64_t>(y1) * side;
  const uint64_t upper = row0[x0] * (16 - wx) + row0[x1] * wx;
  const uint64_t lower = row1[x0] * (16 - wx) + row1[x1] * wx;
  return upper * (16 - wy) + lower * wy;
}

inline float irradiance(const ShadeTables& t, int32_t prim, float w1, float w2) {
  const int32_t quad = prim >> 1;
  const bool odd = prim & 1;
  const float a = std::clamp(odd ? w1 : w1 + w2, 0.0f, 1.0f);
  const float b = std::clamp(odd ? w1 + w2 : w2, 0.0f, 1.0f);
  const int32_t na = t.quad_na[quad], nb = t.quad_nb[quad];
  const float fa = a * static_cast<float>(na - 1), fb = b * static_cast<float>(nb - 1);
  const int32_t ia = std::min(static_cast<int32_t>(fa), na - 2);
  const int32_t ib = std::min(static_cast<int32_t>(fb), nb - 2);
  const float ta = fa - static_cast<float>(ia), tb = fb - static_cast<float>(ib);
  const float* g = t.irradiance + t.quad_offset[quad] + static_cast<int64_t>(ib) * na + ia;
  const float low = g[0] * (1 - ta) + g[1] * ta;
  const float high = g[na] * (1 - ta) + g[na + 1] * ta;
  return low * (1 - tb) + high * tb;
}

}  // namespace

void shade_textured(const ShadeTables& t, const int32_t* prim, const float* bary, int64_t height,
                    int64_t width, float gain, float* texel, float* rgb_out) {
#pragma omp parallel for schedule(static)
  for (int64_t v = 0; v < height; ++v) {
    for (int64_t i = v * width; i < (v + 1) * width; ++i) {
      const int32_t p = prim[i];
      if (p < 0) {
        texel[2 * i] = texel[2 * i + 1] = 0.0f;
        continue;
      }
      const float* f = t.face_texel + 6 * static_cast<int64_t>(p);
      const float w1 = bary[2 * i], w2 = bary[2 * i + 1];
      texel[2 * i] = f[0] + w1 * f[1] + w2 * f[2];
      texel[2 * i + 1] = f[3] + w1 * f[4] + w2 * f[5];
    }
  }
#pragma omp parallel for schedule(static)
  for (int64_t v = 0; v < height; ++v) {
    for (int64_t u = 0; u < width; ++u) {
      const int64_t i = v * width + u;
      float* out = rgb_out + 3 * i;
      const int32_t p = prim[i];
      if (p < 0) {
        out[0] = out[1] = out[2] = 0.0f;
        continue;
      }
      const float lod = level_of_detail(prim, texel, v, u, height, width);
      const uint64_t blend = albedo(t, t.face_material[p], texel[2 * i], texel[2 * i + 1], lod);
      const float scale = irradiance(t, p, bary[2 * i], bary[2 * i + 1]) * gain;
      out[0] = static_cast<float>(blend & 0xFFFF) * scale;
      out[1] = static_cast<float>((blend >> 16) & 0xFFFF) * scale;
      out[2] = static_cast<float>(blend >> 32) * scale;
    }
  }
}

}  // namespace mgslam::synth
