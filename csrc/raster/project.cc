// EWA projection of 3D Gaussians (forward) and its chain rule (backward).
#include <algorithm>
#include <cmath>
#include <vector>

#include "raster/raster.h"
#include "raster/simd.h"

namespace mgslam::raster {
namespace {

struct View {
  float R[3][3];
  float t[3];
};

View load_view(const float* m) {
  View v;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) v.R[r][c] = m[4 * r + c];
    v.t[r] = m[4 * r + 3];
  }
  return v;
}

// Screen-space limits of the tangent clamp in the Jacobian (as gsplat, for pixel centres at integers).
struct Limits {
  float x_neg, x_pos, y_neg, y_pos;
};

Limits limits(const Intrinsics& k) {
  const float tan_x = 0.5f * k.width / k.fx, tan_y = 0.5f * k.height / k.fy;
  return {(k.cx + 0.5f) / k.fx + 0.3f * tan_x, (k.width - 0.5f - k.cx) / k.fx + 0.3f * tan_x,
          (k.cy + 0.5f) / k.fy + 0.3f * tan_y, (k.height - 0.5f - k.cy) / k.fy + 0.3f * tan_y};
}

void quat_to_rotmat(const float* q_raw, float q[4], float& inv_norm, float R[3][3]) {
  const float norm = std::sqrt(q_raw[0] * q_raw[0] + q_raw[1] * q_raw[1] + q_raw[2] * q_raw[2] +
                               q_raw[3] * q_raw[3]);
  inv_norm = 1.0f / norm;
  for (int i = 0; i < 4; ++i) q[i] = q_raw[i] * inv_norm;
  const float x = q[0], y = q[1], z = q[2], w = q[3];
  R[0][0] = 1 - 2 * (y * y + z * z);
  R[0][1] = 2 * (x * y - w * z);
  R[0][2] = 2 * (x * z + w * y);
  R[1][0] = 2 * (x * y + w * z);
  R[1][1] = 1 - 2 * (x * x + z * z);
  R[1][2] = 2 * (y * z - w * x);
  R[2][0] = 2 * (x * z - w * y);
  R[2][1] = 2 * (y * z + w * x);
  R[2][2] = 1 - 2 * (x * x + y * y);
}

// Everything project_forward derives for one Gaussian, kept for the backward pass.
struct Projected {
  float p[3];        // centre in the camera frame
  float ux, uy;      // clamped tangents x/z, y/z
  bool clamp_x, clamp_y;
  float J[2][3];     // projection Jacobian
  float JW[2][3];    // J * R_view
  float Rg[3][3];    // Gaussian rotation
  float q[4], q_inv_norm;
  float s[3];        // scales
  float M[3][3];     // Rg * diag(s)
  float T[2][3];     // JW * M; 2D covariance = T T^T + eps
  float a, b, c, det;
};

// Returns false when the Gaussian is culled before the tile test (behind the near plane, degenerate).
bool project_one(const float* mean, const float* log_scale, const float* quat, const View& v,
                 const Intrinsics& k, const Limits& lim, float near_m, Projected& g) {
  for (int r = 0; r < 3; ++r)
    g.p[r] = v.R[r][0] * mean[0] + v.R[r][1] * mean[1] + v.R[r][2] * mean[2] + v.t[r];
  const float z = g.p[2];
  if (!(z >= near_m)) return false;
  const float rx = g.p[0] / z, ry = g.p[1] / z;
  g.clamp_x = !(rx >= -lim.x_neg && rx <= lim.x_pos);
  g.clamp_y = !(ry >= -lim.y_neg && ry <= lim.y_pos);
  g.ux = std::min(std::max(rx, -lim.x_neg), lim.x_pos);
  g.uy = std::min(std::max(ry, -lim.y_neg), lim.y_pos);
  g.J[0][0] = k.fx / z;
  g.J[0][1] = 0.0f;
  g.J[0][2] = -k.fx * g.ux / z;
  g.J[1][0] = 0.0f;
  g.J[1][1] = k.fy / z;
  g.J[1][2] = -k.fy * g.uy / z;
  for (int r = 0; r < 2; ++r)
    for (int c = 0; c < 3; ++c)
      g.JW[r][c] = g.J[r][0] * v.R[0][c] + g.J[r][1] * v.R[1][c] + g.J[r][2] * v.R[2][c];
  quat_to_rotmat(quat, g.q, g.q_inv_norm, g.Rg);
  for (int c = 0; c < 3; ++c) g.s[c] = std::exp(log_scale[c]);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) g.M[r][c] = g.Rg[r][c] * g.s[c];
  for (int r = 0; r < 2; ++r)
    for (int c = 0; c < 3; ++c)
      g.T[r][c] = g.JW[r][0] * g.M[0][c] + g.JW[r][1] * g.M[1][c] + g.JW[r][2] * g.M[2][c];
  g.a = g.T[0][0] * g.T[0][0] + g.T[0][1] * g.T[0][1] + g.T[0][2] * g.T[0][2] + kEps2d;
  g.b = g.T[0][0] * g.T[1][0] + g.T[0][1] * g.T[1][1] + g.T[0][2] * g.T[1][2];
  g.c = g.T[1][0] * g.T[1][0] + g.T[1][1] * g.T[1][1] + g.T[1][2] * g.T[1][2] + kEps2d;
  g.det = g.a * g.c - g.b * g.b;
  return g.det > 0.0f;
}

constexpr int64_t kChunk = 1024;  // Gaussians per pose-gradient partial sum (fixed: determinism)

}  // namespace

namespace {

// Forward projection of W Gaussians at once, the arithmetic of project_one in lane vectors: AoS
// inputs are transposed into lanes, projected, and the outputs transposed back.
template <int W>
MGSLAM_INLINE void project_block(int64_t i0, int count, const float* means, const float* log_scales,
                                 const float* quats_xyzw, const View& v, const Intrinsics& k,
                                 const Limits& lim, float near_m, float* means2d, float* conics,
                                 float* depths, int32_t* radii) {
  using F = typename Lanes<W>::F;
  using I = typename Lanes<W>::I;
  alignas(64) float in[10][W];
  for (int i = 0; i < W; ++i) {
    const int64_t g = i0 + std::min(i, count - 1);  // the tail repeats the last Gaussian
    for (int c = 0; c < 3; ++c) {
      in[c][i] = means[3 * g + c];
      in[3 + c][i] = log_scales[3 * g + c];
    }
    for (int c = 0; c < 4; ++c) in[6 + c][i] = quats_xyzw[4 * g + c];
  }
  const F zero = F{}, one = splat<F>(1.0f);
  const F mx = vload<F>(in[0]), my = vload<F>(in[1]), mz = vload<F>(in[2]);
  F p[3];
  for (int r = 0; r < 3; ++r) p[r] = v.R[r][0] * mx + v.R[r][1] * my + v.R[r][2] * mz + v.t[r];
  // 1 where z >= near_m, from the sign bit (a compare-made mask here would be merged with the det
  // one below into scalar code); NaN depths fail the finiteness test at the end.
  const F in_front = (F)(~((I)(p[2] - near_m) >> 31) & (I)one);
  const F z = p[2] < near_m ? one : p[2];
  F ux = p[0] / z, uy = p[1] / z;
  ux = ux < -lim.x_neg ? splat<F>(-lim.x_neg) : ux;
  ux = ux > lim.x_pos ? splat<F>(lim.x_pos) : ux;
  uy = uy < -lim.y_neg ? splat<F>(-lim.y_neg) : uy;
  uy = uy > lim.y_pos ? splat<F>(lim.y_pos) : uy;
  const F j00 = k.fx / z, j02 = -k.fx * ux / z, j11 = k.fy / z, j12 = -k.fy * uy / z;
  F JW[2][3];
  for (int c = 0; c < 3; ++c) {
    JW[0][c] = j00 * v.R[0][c] + j02 * v.R[2][c];
    JW[1][c] = j11 * v.R[1][c] + j12 * v.R[2][c];
  }
  const F q0 = vload<F>(in[6]), q1 = vload<F>(in[7]), q2 = vload<F>(in[8]), q3 = vload<F>(in[9]);
  const F inv_norm = one / vsqrt<W>(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3);
  const F x = q0 * inv_norm, y = q1 * inv_norm, w_ = q3 * inv_norm, zq = q2 * inv_norm;
  const F Rg[3][3] = {
      {1.0f - 2.0f * (y * y + zq * zq), 2.0f * (x * y - w_ * zq), 2.0f * (x * zq + w_ * y)},
      {2.0f * (x * y + w_ * zq), 1.0f - 2.0f * (x * x + zq * zq), 2.0f * (y * zq - w_ * x)},
      {2.0f * (x * zq - w_ * y), 2.0f * (y * zq + w_ * x), 1.0f - 2.0f * (x * x + y * y)}};
  F s[3];
  for (int c = 0; c < 3; ++c) s[c] = vexp<W, true>(vload<F>(in[3 + c]));
  F T[2][3];
  for (int r = 0; r < 2; ++r)
    for (int c = 0; c < 3; ++c)
      T[r][c] = (JW[r][0] * Rg[0][c] + JW[r][1] * Rg[1][c] + JW[r][2] * Rg[2][c]) * s[c];
  const F a = T[0][0] * T[0][0] + T[0][1] * T[0][1] + T[0][2] * T[0][2] + kEps2d;
  const F b = T[0][0] * T[1][0] + T[0][1] * T[1][1] + T[0][2] * T[1][2];
  const F c = T[1][0] * T[1][0] + T[1][1] * T[1][1] + T[1][2] * T[1][2] + kEps2d;
  const F det = a * c - b * b;
  const F ok = det > 0.0f ? in_front : zero;
  const F det_s = ok > 0.5f ? det : one;
  const F mid = 0.5f * (a + c);
  const F disc = mid * mid - det;
  const F lambda = mid + vsqrt<W>(disc > 0.1f ? disc : splat<F>(0.1f));
  F radius_f = 3.0f * vsqrt<W>(lambda);
  radius_f = radius_f < 4e6f ? radius_f : splat<F>(4e6f);  // within the rounding trick's range
  const F rn = vfloor<W>(-radius_f);
  const F radius = -rn;  // ceil
  const F u = k.fx * p[0] / z + k.cx, vv = k.fy * p[1] / z + k.cy;
  // The tile rectangle of the radius square is non-empty (tile_rects in raster_reference.py);
  // clamping before the floor keeps far-off values in the range of the rounding trick.
  const float nx = static_cast<float>(tiles_x(k)), ny = static_cast<float>(tiles_y(k));
  const float inv = 1.0f / kTile;
  auto clamp = [](F x_, float lo, float hi) {
    x_ = x_ > lo ? x_ : splat<F>(lo);
    return x_ < hi ? x_ : splat<F>(hi);
  };
  const F x0 = clamp(vfloor<W>(clamp((u - radius) * inv, -1.0f, nx + 1.0f)), 0.0f, nx);
  const F x1 = clamp(vfloor<W>(clamp((u + radius) * inv, -1.0f, nx + 1.0f)) + 1.0f, 0.0f, nx);
  const F y0 = clamp(vfloor<W>(clamp((vv - radius) * inv, -1.0f, ny + 1.0f)), 0.0f, ny);
  const F y1 = clamp(vfloor<W>(clamp((vv + radius) * inv, -1.0f, ny + 1.0f)) + 1.0f, 0.0f, ny);
  // One compare per mask: GCC scalarises products of compare-made masks.
  const F touches = (x1 - x0) * (y1 - y0) > 0.5f ? ok : zero;
  const F finite = touches * ((u - u) + (vv - vv) + 1.0f);  // NaN where u or v is not finite
  const I rad_i = __builtin_convertvector(finite > 0.5f ? radius : zero, I);
  alignas(64) float out[7][W];
  vstore(out[0], finite > 0.5f ? u : zero);
  vstore(out[1], finite > 0.5f ? vv : zero);
  vstore(out[2], finite > 0.5f ? c / det_s : zero);
  vstore(out[3], finite > 0.5f ? -b / det_s : zero);
  vstore(out[4], finite > 0.5f ? a / det_s : zero);
  vstore(out[5], finite > 0.5f ? p[2] : zero);
  alignas(64) int32_t rad_out[W];
  std::memcpy(rad_out, &rad_i, sizeof rad_out);
  for (int i = 0; i < count; ++i) {
    const int64_t g = i0 + i;
    means2d[2 * g] = out[0][i];
    means2d[2 * g + 1] = out[1][i];
    conics[3 * g] = out[2][i];
    conics[3 * g + 1] = out[3][i];
    conics[3 * g + 2] = out[4][i];
    depths[g] = out[5][i];
    radii[g] = rad_out[i];
  }
}

// The parallel loop sits lexically inside each ISA-specific function (see rasterize.cc).
#define MGSLAM_DEFINE_PROJECT(NAME, W, ATTR)                                                            \
  ATTR void NAME(int64_t n, const float* means, const float* log_scales, const float* quats, const View& v, \
                 const Intrinsics& k, const Limits& lim, float near_m, float* means2d, float* conics,        \
                 float* depths, int32_t* radii) {                                                         \
    const int64_t n_blocks = (n + W - 1) / W;                                                             \
    _Pragma("omp parallel for schedule(static)") for (int64_t blk = 0; blk < n_blocks; ++blk)             \
      project_block<W>(blk * W, static_cast<int>(std::min<int64_t>(W, n - blk * W)), means, log_scales,   \
                       quats, v, k, lim, near_m, means2d, conics, depths, radii);                         \
  }

MGSLAM_DEFINE_PROJECT(project_avx2, 8, )
#if defined(__x86_64__)
MGSLAM_DEFINE_PROJECT(project_avx512, 16, MGSLAM_TARGET_AVX512)
#endif

}  // namespace

void project_forward(int64_t n, const float* means, const float* log_scales, const float* quats_xyzw,
                     const float* cam_from_world, const Intrinsics& k, float near_m, float* means2d,
                     float* conics, float* depths, int32_t* radii) {
  const View v = load_view(cam_from_world);
  const Limits lim = limits(k);
#if defined(__x86_64__)
  if (use_avx512())
    return project_avx512(n, means, log_scales, quats_xyzw, v, k, lim, near_m, means2d, conics, depths, radii);
#endif
  project_avx2(n, means, log_scales, quats_xyzw, v, k, lim, near_m, means2d, conics, depths, radii);
}

void project_backward(int64_t n, const float* means, const float* log_scales, const float* quats_xyzw,
                      const float* cam_from_world, const Intrinsics& k, const int32_t* radii,
                      const float* grad_means2d, const float* grad_conics, const float* grad_depths,
                      float* grad_means, float* grad_log_scales, float* grad_quats, float* grad_view) {
  const View v = load_view(cam_from_world);
  const Limits lim = limits(k);
  const int64_t n_chunks = (n + kChunk - 1) / kChunk;
  std::vector<double> partial(static_cast<size_t>(n_chunks) * 12, 0.0);
#pragma omp parallel for schedule(dynamic, 1)
  for (int64_t chunk = 0; chunk < n_chunks; ++chunk) {
    double* acc = partial.data() + 12 * chunk;  // dL/dR (9, row-major) then dL/dt (3)
    const int64_t end = std::min(n, (chunk + 1) * kChunk);
    for (int64_t i = chunk * kChunk; i < end; ++i) {
      float* gm = grad_means + 3 * i;
      float* gs = grad_log_scales + 3 * i;
      float* gq = grad_quats + 4 * i;
      gm[0] = gm[1] = gm[2] = gs[0] = gs[1] = gs[2] = gq[0] = gq[1] = gq[2] = gq[3] = 0.0f;
      if (radii[i] <= 0) continue;
      Projected g;
      const float* mean = means + 3 * i;
      if (!project_one(mean, log_scales + 3 * i, quats_xyzw + 4 * i, v, k, lim, 0.0f, g)) continue;
      const float x = g.p[0], y = g.p[1], z = g.p[2];
      const float iz = 1.0f / z, iz2 = iz * iz;
      // conic (A, B, C) = (c, -b, a) / det  ->  dL/d(a, b, c) = -Q Gq Q with Gq = [[gA, gB/2], [gB/2, gC]].
      const float idet = 1.0f / g.det;
      const float QA = g.c * idet, QB = -g.b * idet, QC = g.a * idet;
      const float gA = grad_conics[3 * i], gB = 0.5f * grad_conics[3 * i + 1], gC = grad_conics[3 * i + 2];
      // (Q Gq Q) entries for symmetric 2x2 matrices.
      const float m00 = QA * gA + QB * gB, m01 = QA * gB + QB * gC;
      const float m10 = QB * gA + QC * gB, m11 = QB * gB + QC * gC;
      const float S00 = -(m00 * QA + m01 * QB);
      const float S01 = -(m00 * QB + m01 * QC);
      const float S11 = -(m10 * QB + m11 * QC);
      // cov = T T^T: dL/dT = 2 S T (S symmetric with off-diagonal S01).
      float gT[2][3];
      for (int c = 0; c < 3; ++c) {
        gT[0][c] = 2.0f * (S00 * g.T[0][c] + S01 * g.T[1][c]);
        gT[1][c] = 2.0f * (S01 * g.T[0][c] + S11 * g.T[1][c]);
      }
      // T = JW M.
      float gM[3][3], gJW[2][3];
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) gM[r][c] = g.JW[0][r] * gT[0][c] + g.JW[1][r] * gT[1][c];
      for (int r = 0; r < 2; ++r)
        for (int c = 0; c < 3; ++c)
          gJW[r][c] = gT[r][0] * g.M[c][0] + gT[r][1] * g.M[c][1] + gT[r][2] * g.M[c][2];
      // M = Rg diag(s).
      float gR[3][3];
      for (int c = 0; c < 3; ++c) {
        float ds = 0.0f;
        for (int r = 0; r < 3; ++r) {
          gR[r][c] = gM[r][c] * g.s[c];
          ds += gM[r][c] * g.Rg[r][c];
        }
        gs[c] = ds * g.s[c];
      }
      // Rotation matrix of the normalised quaternion (x, y, z, w).
      const float qx = g.q[0], qy = g.q[1], qz = g.q[2], qw = g.q[3];
      float dq[4];
      dq[0] = 2 * (qy * (gR[0][1] + gR[1][0]) + qz * (gR[0][2] + gR[2][0]) + qw * (gR[2][1] - gR[1][2])) -
              4 * qx * (gR[1][1] + gR[2][2]);
      dq[1] = 2 * (qx * (gR[0][1] + gR[1][0]) + qz * (gR[1][2] + gR[2][1]) + qw * (gR[0][2] - gR[2][0])) -
              4 * qy * (gR[0][0] + gR[2][2]);
      dq[2] = 2 * (qx * (gR[0][2] + gR[2][0]) + qy * (gR[1][2] + gR[2][1]) + qw * (gR[1][0] - gR[0][1])) -
              4 * qz * (gR[0][0] + gR[1][1]);
      dq[3] = 2 * (qx * (gR[2][1] - gR[1][2]) + qy * (gR[0][2] - gR[2][0]) + qz * (gR[1][0] - gR[0][1]));
      const float dot = dq[0] * qx + dq[1] * qy + dq[2] * qz + dq[3] * qw;
      for (int j = 0; j < 4; ++j) gq[j] = (dq[j] - dot * g.q[j]) * g.q_inv_norm;
      // JW = J R_view.
      float gJ[2][3];
      for (int r = 0; r < 2; ++r)
        for (int c = 0; c < 3; ++c)
          gJ[r][c] = gJW[r][0] * v.R[c][0] + gJW[r][1] * v.R[c][1] + gJW[r][2] * v.R[c][2];
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) acc[3 * r + c] += g.J[0][r] * gJW[0][c] + g.J[1][r] * gJW[1][c];
      // J entries: fx/z, -fx ux/z, fy/z, -fy uy/z, with ux = x/z unless clamped.
      float gp[3] = {0.0f, 0.0f, 0.0f};
      gp[2] += -(gJ[0][0] * k.fx + gJ[1][1] * k.fy) * iz2 + (gJ[0][2] * k.fx * g.ux + gJ[1][2] * k.fy * g.uy) * iz2;
      const float gux = -gJ[0][2] * k.fx * iz, guy = -gJ[1][2] * k.fy * iz;
      if (!g.clamp_x) {
        gp[0] += gux * iz;
        gp[2] -= gux * x * iz2;
      }
      if (!g.clamp_y) {
        gp[1] += guy * iz;
        gp[2] -= guy * y * iz2;
      }
      // means2d = (fx x / z + cx, fy y / z + cy), depth = z.
      const float gu = grad_means2d[2 * i], gv = grad_means2d[2 * i + 1];
      gp[0] += gu * k.fx * iz;
      gp[1] += gv * k.fy * iz;
      gp[2] += -(gu * k.fx * x + gv * k.fy * y) * iz2 + grad_depths[i];
      // p = R_view mean + t.
      for (int c = 0; c < 3; ++c) gm[c] = v.R[0][c] * gp[0] + v.R[1][c] * gp[1] + v.R[2][c] * gp[2];
      for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < 3; ++c) acc[3 * r + c] += gp[r] * mean[c];
        acc[9 + r] += gp[r];
      }
    }
  }
  double total[12] = {0.0};
  for (int64_t chunk = 0; chunk < n_chunks; ++chunk)
    for (int j = 0; j < 12; ++j) total[j] += partial[12 * chunk + j];
  for (int j = 0; j < 16; ++j) grad_view[j] = 0.0f;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) grad_view[4 * r + c] = static_cast<float>(total[3 * r + c]);
    grad_view[4 * r + 3] = static_cast<float>(total[9 + r]);
  }
}

}  // namespace mgslam::raster
