// Pose-only Levenberg-Marquardt with Huber loss and ORB-SLAM-style chi-square rejection rounds,
// optionally with the dense point-to-plane term (depth_term.h) in the same problem.
#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <algorithm>

#include "optim/depth_term.h"
#include "optim/problem.h"

namespace mgslam::optim {
namespace {

// An LM round stops once an accepted step lowers the cost by less than this fraction.
constexpr double kRelativeDecrease = 1e-6;

// Robust cost at (R, t) over the active blocks and, when depth is given, the dense term at its
// level; fills H, g when given.
double accumulate(const Settings& s, const std::vector<Block>& blocks, const std::vector<uint8_t>& active,
                  const Vec3* lms, const Mat3& R, const Vec3& t, bool robust, Mat6* H, Vec6* g,
                  const DepthTerm* depth = nullptr, int level = 0, int* depth_inliers = nullptr,
                  int* depth_points = nullptr) {
  double cost = 0.0;
  if (H) H->setZero();
  if (g) g->setZero();
  Linearized lin;
  for (size_t i = 0; i < blocks.size(); ++i) {
    if (!active[i]) continue;
    linearize_block(s, blocks[i], R, t, lms, robust, H != nullptr, lin);
    cost += lin.cost;
    if (!H || lin.w_info == 0.0) continue;
    for (int r = 0; r < lin.ev.dim; ++r) {
      const Vec6 j = lin.J_pose.row(r).transpose();
      H->noalias() += (lin.w_info * j) * j.transpose();
      *g += (lin.w_info * lin.ev.e[r]) * j;
    }
  }
  if (depth) cost += accumulate_depth(*depth, R, t, level, robust, H, g, depth_inliers, depth_points);
  return cost;
}

// Adds the pose prior's cost, and its H and g when given, at (R, t).
double accumulate_prior(const PosePrior& p, const Mat3& R, const Vec3& t, Mat6* H, Vec6* g) {
  const Mat3 dR = R * p.R.transpose();
  const Eigen::AngleAxisd aa(dR);
  Vec6 e;
  e.head<3>() = t - dR * p.t;
  e.tail<3>() = aa.angle() * aa.axis();
  const Vec6 info_e = p.info * e;
  if (H) *H += p.info;
  if (g) *g += info_e;
  return 0.5 * e.dot(info_e);
}

}  // namespace

OptimStats optimize_pose(const Settings& s, const std::vector<Block>& blocks, const Vec3* lms, Mat3& R, Vec3& t,
                         int n_owners, uint8_t* owner_inlier, const DepthTerm* depth_term,
                         const PosePrior* pose_prior) {
  OptimStats st;
  const PosePrior* prior = pose_prior && pose_prior->enabled ? pose_prior : nullptr;
  const DepthTerm* depth = depth_term && depth_term->enabled() ? depth_term : nullptr;
  std::vector<uint8_t> candidate(blocks.size()), active(blocks.size());
  for (size_t i = 0; i < blocks.size(); ++i) candidate[i] = active[i] = owner_inlier[blocks[i].owner] != 0;
  BlockEval ev;
  for (int round = 0; round < s.rounds; ++round) {
    const bool robust = round < s.robust_rounds;
    const int level = depth ? depth_level_of_round(*depth, round) : 0;
    Mat6 H, H_new;
    Vec6 g, g_new;
    double cost = accumulate(s, blocks, active, lms, R, t, robust, &H, &g, depth, level);
    if (prior) cost += accumulate_prior(*prior, R, t, &H, &g);
    if (round == 0) st.initial_cost = cost;
    double lambda = 1e-5 * std::max(1.0, H.diagonal().maxCoeff());
    for (int it = 0; it < s.iterations; ++it) {
      ++st.iterations;
      bool accepted = false, converged = false;
      Vec6 step = Vec6::Zero();
      for (int attempt = 0; attempt < 8 && !accepted; ++attempt) {
        Mat6 A = H;
        A.diagonal().array() += lambda;
        step = A.ldlt().solve(-g);
        Mat3 R_new = R;
        Vec3 t_new = t;
        apply_left_twist(step, R_new, t_new);
        double cost_new =
            accumulate(s, blocks, active, lms, R_new, t_new, robust, &H_new, &g_new, depth, level);
        if (prior) cost_new += accumulate_prior(*prior, R_new, t_new, &H_new, &g_new);
        if (cost_new <= cost) {
          accepted = true;
          converged = cost - cost_new <= kRelativeDecrease * cost;
          R = R_new;
          t = t_new;
          H = H_new;
          g = g_new;
          cost = cost_new;
          lambda = std::max(lambda / 3.0, 1e-12);
        } else {
          lambda *= 4.0;
        }
      }
      if (!accepted || converged || step.norm() < 1e-10) break;
    }
    st.final_cost = cost;
    // Classify every candidate block at the new pose: outliers may come back, as in ORB-SLAM.
    int n_active = 0;
    for (size_t i = 0; i < blocks.size(); ++i) {
      if (!candidate[i]) continue;
      eval_block(s, blocks[i], R, t, lms, ev);
      active[i] = ev.valid && ev.chi2 <= chi2_threshold(s, blocks[i]);
      n_active += active[i];
    }
    if (n_active < 3 && !depth && !prior) break;
  }
  report_owners(blocks, candidate, active, n_owners, owner_inlier, st);
  // How well the final inliers determine the pose: the smallest eigenvalue of J^T W J (plain
  // least-squares weights, dense term at level 0; the prior left out).
  Mat6 H;
  Vec6 g;
  accumulate(s, blocks, active, lms, R, t, false, &H, &g, depth, 0, &st.depth_inliers, &st.depth_points);
  st.min_eigenvalue = Eigen::SelfAdjointEigenSolver<Mat6>(H, Eigen::EigenvaluesOnly).eigenvalues()(0);
  return st;
}

}  // namespace mgslam::optim
