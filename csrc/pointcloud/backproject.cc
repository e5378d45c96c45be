#include "pointcloud/backproject.h"

#include <cmath>

namespace mgslam {

int64_t backproject_depth(const float* depth_m, int64_t height, int64_t width, float fx, float fy,
                          float cx, float cy, float max_rel_jump, float* points_in_cam,
                          float* normals_in_cam) {
  const float inv_fx = 1.0f / fx, inv_fy = 1.0f / fy;
  int64_t valid = 0;
#pragma omp parallel for schedule(static) reduction(+ : valid)
  for (int64_t v = 0; v < height; ++v) {
    float* row = points_in_cam + v * width * 3;
    const float* drow = depth_m + v * width;
    const float y_over_z = (static_cast<float>(v) - cy) * inv_fy;
    for (int64_t u = 0; u < width; ++u) {
      const float z = std::isfinite(drow[u]) && drow[u] > 0.0f ? drow[u] : 0.0f;
      row[3 * u + 0] = (static_cast<float>(u) - cx) * inv_fx * z;
      row[3 * u + 1] = y_over_z * z;
      row[3 * u + 2] = z;
      valid += z > 0.0f;
    }
  }
#pragma omp parallel for schedule(static)
  for (int64_t v = 0; v < height; ++v) {
    for (int64_t u = 0; u < width; ++u) {
      float* n = normals_in_cam + (v * width + u) * 3;
      n[0] = n[1] = n[2] = 0.0f;
      if (u == 0 || v == 0 || u == width - 1 || v == height - 1) continue;
      const float* p = points_in_cam + (v * width + u) * 3;
      const float* l = p - 3;
      const float* r = p + 3;
      const float* t = p - 3 * width;
      const float* b = p + 3 * width;
      const float z = p[2];
      if (z <= 0.0f || l[2] <= 0.0f || r[2] <= 0.0f || t[2] <= 0.0f || b[2] <= 0.0f) continue;
      const float jump = max_rel_jump * z;
      if (std::fabs(r[2] - l[2]) > 2.0f * jump || std::fabs(b[2] - t[2]) > 2.0f * jump) continue;
      const float du[3] = {r[0] - l[0], r[1] - l[1], r[2] - l[2]};
      const float dv[3] = {b[0] - t[0], b[1] - t[1], b[2] - t[2]};
      float nx = du[1] * dv[2] - du[2] * dv[1];
      float ny = du[2] * dv[0] - du[0] * dv[2];
      float nz = du[0] * dv[1] - du[1] * dv[0];
      const float len = std::sqrt(nx * nx + ny * ny + nz * nz);
      if (len <= 0.0f) continue;
      const float sign = (nx * p[0] + ny * p[1] + nz * p[2]) > 0.0f ? -1.0f : 1.0f;
      n[0] = sign * nx / len;
      n[1] = sign * ny / len;
      n[2] = sign * nz / len;
    }
  }
  return valid;
}

}  // namespace mgslam
