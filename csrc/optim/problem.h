// Residual blocks shared by pose optimisation and local bundle adjustment.
//
// A block is one measurement: a point reprojection (2 rows), the RGB-D stereo coordinate of a
// point (1 row), a line reprojection (2 rows, one per endpoint) or a 3D line back-projection
// (2 rows, one per endpoint). Each row depends on the camera pose and on one landmark: the
// point, or the line's endpoint P (row 0) or Q (row 1). The 2D blocks are primary, the
// depth-based ones (stereo coordinate, 3D line) secondary: bad depth rejects only its own block. Blocks are whitened by one scalar information (1 / sigma^2),
// robustified with Huber on their chi2 and rejected when chi2 exceeds their chi-square threshold.
#pragma once

#include <cstdint>
#include <vector>

#include "optim/residuals.h"

namespace mgslam::optim {

enum class BlockKind : int32_t { kPoint = 0, kLine2D = 1, kLine3D = 2, kPointDepth = 3 };

inline bool is_line(BlockKind k) { return k == BlockKind::kLine2D || k == BlockKind::kLine3D; }
inline bool is_primary(BlockKind k) { return k == BlockKind::kPoint || k == BlockKind::kLine2D; }

struct Settings {
  Intrinsics k{};
  double beta = 0.1;           // weight of e_P in the 3D line error
  double chi2_mono = 5.991;    // 2-dof threshold of point reprojections
  double chi2_depth = 3.841;   // 1-dof threshold of the stereo-coordinate row
  double chi2_line = 5.991;    // 2-dof threshold of line blocks (both kinds)
  double min_depth_m = 1e-3;   // a block whose point lies closer than this is an outlier
  int rounds = 4;              // outlier-rejection rounds
  int iterations = 10;         // LM iterations per round
  int robust_rounds = 2;       // rounds that use Huber (later rounds plain least squares)
  int num_threads = 1;         // OpenMP threads of the bundle adjustment
};

struct Block {
  BlockKind kind;
  int32_t cam;       // pose index (0 in pose optimisation)
  int32_t lm0, lm1;  // landmark of row 0 (point or P) and of row 1 (Q); lm1 = lm0 for points
  const double* obs; // points: u, v, u_r; line2d: l0, l1, l2; line3d: a(3), b(3)
  double info;       // 1 / sigma^2 of every row
  int32_t owner;     // index of the flag this block reports to
};

// One evaluated block: rows, residuals, d e / d x_in_cam per row, the point per row.
struct BlockEval {
  int dim = 0;
  bool valid = false;  // false when a point is behind / too close to the camera
  double e[3] = {0, 0, 0};
  Eigen::Matrix<double, 3, 3, Eigen::RowMajor> de_dx = Eigen::Matrix<double, 3, 3, Eigen::RowMajor>::Zero();
  Vec3 x_in_cam[3];
  int lm[3] = {0, 0, 0};
  double chi2 = 0.0;
};

inline double chi2_threshold(const Settings& s, const Block& b) {
  if (b.kind == BlockKind::kPoint) return s.chi2_mono;
  if (b.kind == BlockKind::kPointDepth) return s.chi2_depth;
  return s.chi2_line;
}

// Evaluates block b at pose (R, t) with landmark positions lms (world frame).
inline void eval_block(const Settings& s, const Block& b, const Mat3& R, const Vec3& t, const Vec3* lms,
                       BlockEval& out) {
  const Vec3 x0 = R * lms[b.lm0] + t;
  if (!is_line(b.kind)) {
    const bool depth_row = b.kind == BlockKind::kPointDepth;
    out.dim = depth_row ? 1 : 2;
    out.valid = x0.z() > s.min_depth_m;
    out.x_in_cam[0] = out.x_in_cam[1] = out.x_in_cam[2] = x0;
    out.lm[0] = out.lm[1] = out.lm[2] = b.lm0;
    if (!out.valid) return;
    Vec3 e;
    Mat3 J;
    point_residual(s.k, x0, b.obs, b.obs[2], depth_row, e, J);
    out.de_dx.setZero();
    if (depth_row) {
      out.e[0] = e(2);
      out.e[1] = out.e[2] = 0.0;
      out.de_dx.row(0) = J.row(2);
    } else {
      out.e[0] = e(0);
      out.e[1] = e(1);
      out.e[2] = 0.0;
      out.de_dx.topRows<2>() = J.topRows<2>();
    }
  } else {
    const Vec3 x1 = R * lms[b.lm1] + t;
    out.dim = 2;
    out.x_in_cam[0] = x0;
    out.x_in_cam[1] = x1;
    out.lm[0] = b.lm0;
    out.lm[1] = b.lm1;
    Eigen::RowVector3d j0, j1;
    if (b.kind == BlockKind::kLine2D) {
      out.valid = x0.z() > s.min_depth_m && x1.z() > s.min_depth_m;
      if (!out.valid) return;
      out.e[0] = line2d_residual(s.k, x0, b.obs, j0);
      out.e[1] = line2d_residual(s.k, x1, b.obs, j1);
    } else {
      out.valid = x0.z() > s.min_depth_m && x1.z() > s.min_depth_m;
      if (!out.valid) return;
      const Vec3 a(b.obs[0], b.obs[1], b.obs[2]), q(b.obs[3], b.obs[4], b.obs[5]);
      out.e[0] = line3d_residual(x0, a, q, a, s.beta, j0);
      out.e[1] = line3d_residual(x1, a, q, q, s.beta, j1);
    }
    out.de_dx.row(0) = j0;
    out.de_dx.row(1) = j1;
    out.de_dx.row(2).setZero();
    out.e[2] = 0.0;
  }
  double sq = 0.0;
  for (int r = 0; r < out.dim; ++r) sq += out.e[r] * out.e[r];
  out.chi2 = sq * b.info;
}

// A linearised block: per row the residual, d e / d xi (pose twist) and d e / d x_in_world.
struct Linearized {
  BlockEval ev;
  double w_info = 0.0;  // robust weight * information, the same for all rows
  double cost = 0.0;    // robust cost (penalty when invalid)
  Eigen::Matrix<double, 3, 6, Eigen::RowMajor> J_pose = Eigen::Matrix<double, 3, 6, Eigen::RowMajor>::Zero();
  Eigen::Matrix<double, 3, 3, Eigen::RowMajor> J_lm = Eigen::Matrix<double, 3, 3, Eigen::RowMajor>::Zero();
};

// Cost charged for a block whose point is behind the camera, so that LM never gains by moving
// points there: a chi2 of 4x the threshold through the same Huber function.
inline double invalid_penalty(double threshold, bool robust) {
  return robust ? huber_cost(4.0 * threshold, std::sqrt(threshold)) : 4.0 * threshold;
}

inline void linearize_block(const Settings& s, const Block& b, const Mat3& R, const Vec3& t, const Vec3* lms,
                            bool robust, bool with_jacobians, Linearized& out) {
  eval_block(s, b, R, t, lms, out.ev);
  const double thr = chi2_threshold(s, b);
  if (!out.ev.valid) {
    out.w_info = 0.0;
    out.cost = invalid_penalty(thr, robust);
    return;
  }
  const double delta = robust ? std::sqrt(thr) : 0.0;
  out.w_info = huber_weight(out.ev.chi2, delta) * b.info;
  out.cost = huber_cost(out.ev.chi2, delta);
  if (!with_jacobians) return;
  for (int r = 0; r < out.ev.dim; ++r) {
    const Vec3 a = out.ev.de_dx.row(r).transpose();
    out.J_pose.row(r).head<3>() = a.transpose();
    out.J_pose.row(r).tail<3>() = out.ev.x_in_cam[r].cross(a).transpose();
    out.J_lm.row(r) = a.transpose() * R;
  }
}


struct OptimStats {
  int iterations = 0;        // LM iterations run (accepted or not)
  double initial_cost = 0.0; // robust cost of the first evaluation
  double final_cost = 0.0;   // robust cost at the end of the last round
  int n_inliers = 0;         // blocks whose chi2 passed in the last classification
  int n_outliers = 0;
  // Pose optimisation only: the smallest eigenvalue of the Gauss-Newton Hessian (J^T W J over the
  // final inliers and the dense term, twist (rho [m], phi [rad])) at the final pose; and the dense
  // term's inlier and point counts at level 0 (0 without it).
  double min_eigenvalue = 0.0;
  int depth_inliers = 0;
  int depth_points = 0;
};

struct DepthTerm;

// Per-owner flags: in, nonzero = use the owner's blocks; out, 1 = the owner's primary (2D) block
// passed its chi-square test in the last classification, or, for an owner without one, a
// secondary block did. Each block is gated on its own inside the solver, so bad depth drops only
// the depth-based block. An owner whose deciding blocks all failed (or lie behind the camera) is
// an outlier.
inline void report_owners(const std::vector<Block>& blocks, const std::vector<uint8_t>& candidate,
                          const std::vector<uint8_t>& active, int n_owners, uint8_t* owner_inlier,
                          OptimStats& st) {
  // Bits: 1 = has a primary, 2 = a primary passed, 4 = a secondary passed.
  std::vector<uint8_t> state(n_owners, 0), seen(n_owners, 0);
  for (size_t i = 0; i < blocks.size(); ++i) {
    if (!candidate[i]) continue;
    const int o = blocks[i].owner;
    seen[o] = 1;
    if (is_primary(blocks[i].kind)) {
      state[o] |= 1;
      if (active[i]) state[o] |= 2;
    } else if (active[i]) {
      state[o] |= 4;
    }
  }
  for (int o = 0; o < n_owners; ++o) {
    const bool ok = (state[o] & 1) ? (state[o] & 2) != 0 : (state[o] & 4) != 0;
    owner_inlier[o] = seen[o] && ok;
    st.n_inliers += owner_inlier[o];
    st.n_outliers += seen[o] && !ok;
  }
}

// Pose-only optimisation (landmarks fixed); R, t = cam_from_world, in/out. With a dense depth
// term (depth_term.h) its residuals join the same LM problem; the sparse blocks may then be empty.
// A Gaussian prior on the pose (the motion model's prediction): residual e = (rho, phi) ~ the
// left twist log(cam_from_world * inv(prior)), linearised with d e / d xi = I, cost e^T info e / 2
// (not robust). It steers the directions the data leave undetermined (a plain wall seen by the
// dense term alone) and is left out of OptimStats::min_eigenvalue, which measures the data alone.
struct PosePrior {
  bool enabled = false;
  Mat3 R = Mat3::Identity();  // prior cam_from_world rotation
  Vec3 t = Vec3::Zero();      // prior cam_from_world translation (m)
  Mat6 info = Mat6::Zero();   // information of (rho [m], phi [rad])
};

OptimStats optimize_pose(const Settings& s, const std::vector<Block>& blocks, const Vec3* lms, Mat3& R, Vec3& t,
                         int n_owners, uint8_t* owner_inlier, const DepthTerm* depth = nullptr,
                         const PosePrior* prior = nullptr);

// Local bundle adjustment over poses (R[i], t[i] = cam_from_world of pose i; fixed[i] != 0 keeps
// it) and landmarks lms (world frame, in/out). Landmark normal equations are eliminated by the
// Schur complement (3x3 blocks); the reduced camera system is solved densely (LDLT).
OptimStats local_bundle_adjustment(const Settings& s, const std::vector<Block>& blocks, int n_cams,
                                   Mat3* R, Vec3* t, const uint8_t* fixed, int n_lms, Vec3* lms,
                                   int n_owners, uint8_t* owner_inlier);

}  // namespace mgslam::optim
