// Local bundle adjustment: Levenberg-Marquardt over poses and landmarks with the Schur
// complement on the landmarks (3x3 blocks) and a dense LDLT of the reduced camera system.
#include <omp.h>

#include <Eigen/Cholesky>
#include <Eigen/LU>
#include <algorithm>
#include <numeric>

#include "optim/problem.h"

namespace mgslam::optim {
namespace {

using Mat63 = Eigen::Matrix<double, 6, 3>;
using MatX = Eigen::MatrixXd;
using VecX = Eigen::VectorXd;

// LM stops once an accepted step lowers the cost by less than this fraction.
constexpr double kRelativeDecrease = 1e-6;

// A (block, row slot) pair attached to one landmark: slot 0 = every row of a point block or
// row 0 of a line block, slot 1 = row 1 of a line block.
struct Entry {
  int32_t block;
  int32_t slot;
};

struct Problem {
  const Settings& s;
  const std::vector<Block>& blocks;
  int n_cams, n_lms;
  std::vector<int> cam_var;           // free-pose index of each pose, -1 when fixed
  int n_free = 0;
  std::vector<int> lm_start;          // CSR of entries by landmark
  std::vector<Entry> entries;
  std::vector<uint8_t> active;

  Problem(const Settings& s_, const std::vector<Block>& b_, int nc, int nl, const uint8_t* fixed)
      : s(s_), blocks(b_), n_cams(nc), n_lms(nl), cam_var(nc, -1) {
    for (int i = 0; i < nc; ++i)
      if (!fixed[i]) cam_var[i] = n_free++;
  }

  void build_entries() {
    std::vector<int> count(n_lms + 1, 0);
    for (size_t i = 0; i < blocks.size(); ++i) {
      if (!active[i]) continue;
      count[blocks[i].lm0 + 1]++;
      if (is_line(blocks[i].kind)) count[blocks[i].lm1 + 1]++;
    }
    std::partial_sum(count.begin(), count.end(), count.begin());
    lm_start = count;
    entries.assign(lm_start[n_lms], Entry{0, 0});
    std::vector<int> fill(lm_start.begin(), lm_start.end() - 1);
    for (size_t i = 0; i < blocks.size(); ++i) {
      if (!active[i]) continue;
      entries[fill[blocks[i].lm0]++] = Entry{static_cast<int32_t>(i), 0};
      if (is_line(blocks[i].kind)) entries[fill[blocks[i].lm1]++] = Entry{static_cast<int32_t>(i), 1};
    }
  }

  double cost(const Mat3* R, const Vec3* t, const Vec3* lms, bool robust, std::vector<Linearized>* lin) const {
    double total = 0.0;
    const int nb = static_cast<int>(blocks.size());
#pragma omp parallel for schedule(static) reduction(+ : total) num_threads(s.num_threads)
    for (int i = 0; i < nb; ++i) {
      if (!active[i]) continue;
      const Block& b = blocks[i];
      if (lin) {
        linearize_block(s, b, R[b.cam], t[b.cam], lms, robust, true, (*lin)[i]);
        total += (*lin)[i].cost;
      } else {
        Linearized l;
        linearize_block(s, b, R[b.cam], t[b.cam], lms, robust, false, l);
        total += l.cost;
      }
    }
    return total;
  }
};

// Rows of a linearised block that belong to an entry's landmark.
inline void entry_rows(const Block& b, const Linearized& l, int slot, int& r0, int& r1) {
  if (!is_line(b.kind)) {
    r0 = 0;
    r1 = l.ev.dim;
  } else {
    r0 = slot;
    r1 = slot + 1;
  }
}

}  // namespace

OptimStats local_bundle_adjustment(const Settings& s, const std::vector<Block>& blocks, int n_cams,
                                   Mat3* R, Vec3* t, const uint8_t* fixed, int n_lms, Vec3* lms,
                                   int n_owners, uint8_t* owner_inlier) {
  OptimStats st;
  Problem p(s, blocks, n_cams, n_lms, fixed);
  std::vector<uint8_t> candidate(blocks.size());
  p.active.resize(blocks.size());
  for (size_t i = 0; i < blocks.size(); ++i) candidate[i] = p.active[i] = owner_inlier[blocks[i].owner] != 0;
  const int nf = p.n_free;
  std::vector<Linearized> lin(blocks.size());
  std::vector<Mat3> R_new(R, R + n_cams);
  std::vector<Vec3> t_new(t, t + n_cams), lm_new(lms, lms + n_lms);
  std::vector<Mat3> V_inv(n_lms);
  std::vector<Vec3> g_l(n_lms);
  std::vector<Mat63> W;  // one per entry
  const int n_threads = std::max(1, s.num_threads);
  std::vector<MatX> S_thread(n_threads);
  std::vector<VecX> rhs_thread(n_threads);
  BlockEval ev;

  for (int round = 0; round < s.rounds; ++round) {
    const bool robust = round < s.robust_rounds;
    p.build_entries();
    W.assign(p.entries.size(), Mat63::Zero());
    double cost = p.cost(R, t, lms, robust, &lin);
    if (round == 0) st.initial_cost = cost;
    double lambda = -1.0;
    for (int it = 0; it < s.iterations; ++it) {
      ++st.iterations;
      // Camera blocks of the normal equations.
      std::vector<Mat6> H_cc(nf, Mat6::Zero());
      std::vector<Vec6> g_c(nf, Vec6::Zero());
      for (size_t i = 0; i < blocks.size(); ++i) {
        const int c = p.cam_var[blocks[i].cam];
        if (!p.active[i] || c < 0 || lin[i].w_info == 0.0) continue;
        const Linearized& l = lin[i];
        for (int r = 0; r < l.ev.dim; ++r) {
          const Vec6 j = l.J_pose.row(r).transpose();
          H_cc[c].selfadjointView<Eigen::Lower>().rankUpdate(j, l.w_info);
          g_c[c] += (l.w_info * l.ev.e[r]) * j;
        }
      }
      for (int c = 0; c < nf; ++c) H_cc[c] = H_cc[c].selfadjointView<Eigen::Lower>();
      // Landmark blocks V, g_l and the coupling W, per landmark.
      std::vector<Mat3> V(n_lms, Mat3::Zero());
      double max_diag = 0.0;
      for (int c = 0; c < nf; ++c) max_diag = std::max(max_diag, H_cc[c].diagonal().maxCoeff());
#pragma omp parallel for schedule(dynamic, 64) num_threads(n_threads) reduction(max : max_diag)
      for (int m = 0; m < n_lms; ++m) {
        Mat3 v = Mat3::Zero();
        Vec3 g = Vec3::Zero();
        for (int k = p.lm_start[m]; k < p.lm_start[m + 1]; ++k) {
          const Entry& e = p.entries[k];
          const Block& b = blocks[e.block];
          const Linearized& l = lin[e.block];
          Mat63 w = Mat63::Zero();
          if (l.w_info != 0.0) {
            int r0, r1;
            entry_rows(b, l, e.slot, r0, r1);
            for (int r = r0; r < r1; ++r) {
              const Vec3 jl = l.J_lm.row(r).transpose();
              v.selfadjointView<Eigen::Lower>().rankUpdate(jl, l.w_info);
              g += (l.w_info * l.ev.e[r]) * jl;
              w.noalias() += (l.w_info * l.J_pose.row(r).transpose()) * jl.transpose();
            }
          }
          W[k] = w;
        }
        V[m] = v.selfadjointView<Eigen::Lower>();
        g_l[m] = g;
        max_diag = std::max(max_diag, V[m].diagonal().maxCoeff());
      }
      if (lambda < 0.0) lambda = 1e-5 * std::max(1.0, max_diag);

      bool accepted = false;
      for (int attempt = 0; attempt < 8 && !accepted; ++attempt) {
        // Reduced camera system S dc = rhs.
        for (int th = 0; th < n_threads; ++th) {
          S_thread[th].setZero(6 * nf, 6 * nf);
          rhs_thread[th].setZero(6 * nf);
        }
#pragma omp parallel for schedule(dynamic, 64) num_threads(n_threads)
        for (int m = 0; m < n_lms; ++m) {
          Mat3 v = V[m];
          v.diagonal().array() += lambda;
          V_inv[m] = v.inverse();
          MatX& S = S_thread[omp_get_thread_num()];
          VecX& rhs = rhs_thread[omp_get_thread_num()];
          for (int a = p.lm_start[m]; a < p.lm_start[m + 1]; ++a) {
            const int ca = p.cam_var[blocks[p.entries[a].block].cam];
            if (ca < 0) continue;
            const Mat63 Y = W[a] * V_inv[m];
            rhs.segment<6>(6 * ca) += Y * g_l[m];
            for (int b = p.lm_start[m]; b < p.lm_start[m + 1]; ++b) {
              const int cb = p.cam_var[blocks[p.entries[b].block].cam];
              if (cb < 0) continue;
              S.block<6, 6>(6 * ca, 6 * cb).noalias() -= Y * W[b].transpose();
            }
          }
        }
        MatX S = S_thread[0];
        VecX rhs = rhs_thread[0];
        for (int th = 1; th < n_threads; ++th) {
          S += S_thread[th];
          rhs += rhs_thread[th];
        }
        for (int c = 0; c < nf; ++c) {
          S.block<6, 6>(6 * c, 6 * c) += H_cc[c];
          S.block<6, 6>(6 * c, 6 * c).diagonal().array() += lambda;
          rhs.segment<6>(6 * c) -= g_c[c];
        }
        const VecX dc = nf > 0 ? VecX(S.ldlt().solve(rhs)) : VecX();
        // Back-substitution and the trial state.
        for (int i = 0; i < n_cams; ++i) {
          R_new[i] = R[i];
          t_new[i] = t[i];
          if (p.cam_var[i] >= 0) apply_left_twist(dc.segment<6>(6 * p.cam_var[i]), R_new[i], t_new[i]);
        }
        double step_sq = nf > 0 ? dc.squaredNorm() : 0.0;
#pragma omp parallel for schedule(dynamic, 64) num_threads(n_threads) reduction(+ : step_sq)
        for (int m = 0; m < n_lms; ++m) {
          Vec3 r = -g_l[m];
          for (int k = p.lm_start[m]; k < p.lm_start[m + 1]; ++k) {
            const int c = p.cam_var[blocks[p.entries[k].block].cam];
            if (c >= 0) r -= W[k].transpose() * dc.segment<6>(6 * c);
          }
          const Vec3 dl = V_inv[m] * r;
          lm_new[m] = lms[m] + dl;
          step_sq += dl.squaredNorm();
        }
        const double cost_new = p.cost(R_new.data(), t_new.data(), lm_new.data(), robust, nullptr);
        if (cost_new <= cost) {
          accepted = true;
          std::copy(R_new.begin(), R_new.end(), R);
          std::copy(t_new.begin(), t_new.end(), t);
          std::copy(lm_new.begin(), lm_new.end(), lms);
          lambda = std::max(lambda / 3.0, 1e-12);
          if (step_sq < 1e-20 || cost - cost_new <= kRelativeDecrease * cost) it = s.iterations;  // converged
          cost = p.cost(R, t, lms, robust, &lin);
        } else {
          lambda *= 4.0;
        }
      }
      if (!accepted) break;
    }
    st.final_cost = cost;
    for (size_t i = 0; i < blocks.size(); ++i) {
      if (!candidate[i]) continue;
      const Block& b = blocks[i];
      eval_block(s, b, R[b.cam], t[b.cam], lms, ev);
      p.active[i] = ev.valid && ev.chi2 <= chi2_threshold(s, b);
    }
  }
  report_owners(blocks, candidate, p.active, n_owners, owner_inlier, st);
  return st;
}

}  // namespace mgslam::optim
