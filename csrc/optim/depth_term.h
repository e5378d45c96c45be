// The dense geometric term of pose optimisation: point-to-plane ICP residuals (paper §III-A goes
// past ORB-SLAM2 here: it keeps the pose determined where walls, floor and furniture are seen but
// few features are).
//
// Sources: points of the current frame (camera frame, metres) sampled from a depth pyramid, each
// tagged with its pyramid level. Targets: vertex and normal maps of the nearest keyframes (their
// camera frames), with their kf_from_world poses and the depth-noise sigma of every pixel.
//
// For a source point p with the current estimate (R, t) = cam_from_world:
//   x_w = R^T (p - t),  y = R_k x_w + t_k (keyframe k),  q, n = the target's vertex and normal at
//   the pixel y projects to (nearest), r = n . (y - q)  (metres).
// Data association is projective and redone at every evaluation, over the targets in the order
// given (nearest keyframe first); the first target whose pixel holds a vertex within
// kPointGateFactor * gate of y, with a normal within acos(normal_cos) of the source point's
// normal, decides. A residual with |r| > gate, or a point without a target,
// costs the Huber cost of |r| = gate (so moving a point out of view or past the gate never lowers
// the cost) and adds no gradient. Information: weight / (sigma_source^2 + sigma_target^2).
//
// Jacobian with respect to the left twist xi = (rho, phi) of cam_from_world, n_c = R R_k^T n:
//   d r / d rho = -n_c,   d r / d phi = n_c x p.
#pragma once

#include <cstdint>
#include <vector>

#include "optim/residuals.h"

namespace mgslam::optim {

// A point beyond this many gates from its target vertex is not associated with it.
constexpr double kPointGateFactor = 3.0;

struct DepthSources {
  int64_t n = 0;
  const float* points = nullptr;  // N x 3, current camera frame (m)
  const float* normals = nullptr; // N x 3, unit, current camera frame
  const float* sigma = nullptr;   // N, depth-noise sigma (m)
  const int32_t* level = nullptr; // N, pyramid level (0 = finest)
};

struct DepthTargets {
  int64_t n = 0, height = 0, width = 0;
  double fx = 0, fy = 0, cx = 0, cy = 0;  // intrinsics of the maps (pixels of the maps)
  const float* vertex = nullptr;          // K x H x W x 3, keyframe camera frame; z <= 0 = none
  const float* normal = nullptr;          // K x H x W x 3, unit, keyframe camera frame
  const float* sigma = nullptr;           // K x H x W, depth-noise sigma (m)
  std::vector<Mat3> R;                    // kf_from_world rotations
  std::vector<Vec3> t;                    // kf_from_world translations
};

struct DepthSettings {
  double weight = 1.0;       // scale of the information of every residual
  double gate_m = 0.02;      // association / rejection gate at level 0 (doubles per level)
  double huber_delta = 1.96; // Huber threshold on the whitened residual (sqrt chi2)
  double normal_cos = 0.8;   // source and target normals must agree to this cosine
  int coarse_rounds = 1;     // rounds 0 .. coarse_rounds - 1 use the coarsest level, later level 0
  int num_threads = 1;       // OpenMP threads of the accumulation
};

struct DepthTerm {
  DepthSources src;
  DepthTargets tgt;
  DepthSettings cfg;
  bool enabled() const { return src.n > 0 && tgt.n > 0; }
};

// One evaluated source point.
struct DepthEval {
  bool associated = false;  // a target vertex was found near the point
  bool inlier = false;      // associated and |r| <= gate
  int target = -1;          // keyframe index
  double r = 0.0;           // residual (m)
  double info = 0.0;        // information (1 / m^2)
  Eigen::Matrix<double, 1, 6> J = Eigen::Matrix<double, 1, 6>::Zero();  // d r / d xi
};

inline double depth_gate(const DepthSettings& c, int level) { return c.gate_m * double(1 << level); }

// Evaluates source point i at (R, t); Rt = R^T (passed in so callers compute it once).
inline void eval_depth_point(const DepthTerm& d, int64_t i, const Mat3& R, const Mat3& Rt, const Vec3& t,
                             double gate_m, DepthEval& out) {
  out = DepthEval();
  const float* pf = d.src.points + 3 * i;
  const Vec3 p(pf[0], pf[1], pf[2]);
  const float* nf = d.src.normals + 3 * i;
  const Vec3 n_src(nf[0], nf[1], nf[2]);
  const Vec3 x_w = Rt * (p - t);
  const DepthTargets& T = d.tgt;
  const double point_gate2 = (kPointGateFactor * gate_m) * (kPointGateFactor * gate_m);
  const double s_src = d.src.sigma[i];
  for (int64_t k = 0; k < T.n; ++k) {
    const Vec3 y = T.R[k] * x_w + T.t[k];
    if (!(y.z() > 1e-3)) continue;
    const double u = T.fx * y.x() / y.z() + T.cx, v = T.fy * y.y() / y.z() + T.cy;
    if (!(u >= -0.5 && v >= -0.5 && u < T.width - 0.5 && v < T.height - 0.5)) continue;
    const int64_t ui = static_cast<int64_t>(std::floor(u + 0.5)), vi = static_cast<int64_t>(std::floor(v + 0.5));
    if (ui >= T.width || vi >= T.height) continue;
    const int64_t pix = (k * T.height + vi) * T.width + ui;
    const float* q = T.vertex + 3 * pix;
    if (!(q[2] > 0.0f)) continue;
    const Vec3 diff = y - Vec3(q[0], q[1], q[2]);
    if (diff.squaredNorm() > point_gate2) continue;
    const float* nk = T.normal + 3 * pix;
    const Vec3 n(nk[0], nk[1], nk[2]);
    const Vec3 n_c = R * (T.R[k].transpose() * n);
    if (n_c.dot(n_src) < d.cfg.normal_cos) continue;
    out.associated = true;
    out.target = static_cast<int>(k);
    out.r = n.dot(diff);
    const double s_tgt = T.sigma[pix];
    out.info = d.cfg.weight / std::max(s_src * s_src + s_tgt * s_tgt, 1e-12);
    out.inlier = std::abs(out.r) <= gate_m;
    out.J.head<3>() = -n_c.transpose();
    out.J.tail<3>() = n_c.cross(p).transpose();
    return;
  }
  out.info = d.cfg.weight / std::max(2.0 * s_src * s_src, 1e-12);
}

// Robust cost of an evaluated point (a gate-sized residual when not an inlier) and its weight.
inline double depth_point_cost(const DepthEval& e, double gate_m, double delta, bool robust, double& w_info) {
  const double dl = robust ? delta : 0.0;
  if (!e.inlier) {
    w_info = 0.0;
    return huber_cost(e.info * gate_m * gate_m, dl);
  }
  const double chi2 = e.info * e.r * e.r;
  w_info = huber_weight(chi2, dl) * e.info;
  return huber_cost(chi2, dl);
}

// Sum over the points of the active level: robust cost and, when H is given, H and g
// (J^T W J, J^T W r); counts inliers and points of the level.
double accumulate_depth(const DepthTerm& d, const Mat3& R, const Vec3& t, int level, bool robust, Mat6* H,
                        Vec6* g, int* n_inliers, int* n_points);

// The pyramid level of round r.
int depth_level_of_round(const DepthTerm& d, int round);

}  // namespace mgslam::optim
