// Accumulation of the dense point-to-plane term (see depth_term.h), OpenMP over source points.
#include "optim/depth_term.h"

#include <omp.h>

#include <algorithm>
#include <vector>

namespace mgslam::optim {

int depth_level_of_round(const DepthTerm& d, int round) {
  int coarsest = 0;
  for (int64_t i = 0; i < d.src.n; ++i) coarsest = std::max(coarsest, static_cast<int>(d.src.level[i]));
  return round < d.cfg.coarse_rounds ? coarsest : 0;
}

double accumulate_depth(const DepthTerm& d, const Mat3& R, const Vec3& t, int level, bool robust, Mat6* H,
                        Vec6* g, int* n_inliers, int* n_points) {
  const Mat3 Rt = R.transpose();
  const double gate = depth_gate(d.cfg, level);
  const double delta = d.cfg.huber_delta;
  // Per thread: upper triangle of H (21), g (6), cost, inliers, points; summed in thread order so
  // that the result is deterministic for a given thread count.
  constexpr int kSlots = 30;
  const int threads = std::max(1, d.cfg.num_threads);
  std::vector<double> acc(static_cast<size_t>(threads) * kSlots, 0.0);
#pragma omp parallel num_threads(threads) if (threads > 1 && d.src.n > 512)
  {
    double* a_loc = acc.data() + kSlots * omp_get_thread_num();
    DepthEval e;
#pragma omp for schedule(static)
    for (int64_t i = 0; i < d.src.n; ++i) {
      if (d.src.level[i] != level) continue;
      a_loc[29] += 1.0;
      eval_depth_point(d, i, R, Rt, t, gate, e);
      double w = 0.0;
      a_loc[27] += depth_point_cost(e, gate, delta, robust, w);
      a_loc[28] += e.inlier;
      if (!H || w == 0.0) continue;
      int c = 0;
      for (int a = 0; a < 6; ++a) {
        const double wa = w * e.J(a);
        a_loc[21 + a] += wa * e.r;
        for (int b = a; b < 6; ++b) a_loc[c++] += wa * e.J(b);
      }
    }
  }
  double sum[kSlots] = {0};
  for (int th = 0; th < threads; ++th)
    for (int c = 0; c < kSlots; ++c) sum[c] += acc[kSlots * th + c];
  const double* h = sum;
  const double* gv = sum + 21;
  const double cost = sum[27];
  const int inliers = static_cast<int>(sum[28]), points = static_cast<int>(sum[29]);
  if (H) {
    int c = 0;
    for (int a = 0; a < 6; ++a)
      for (int b = a; b < 6; ++b) {
        (*H)(a, b) += h[c];
        (*H)(b, a) = (*H)(a, b);
        ++c;
      }
    for (int a = 0; a < 6; ++a) (*g)(a) += gv[a];
  }
  if (n_inliers) *n_inliers = inliers;
  if (n_points) *n_points = points;
  return cost;
}

}  // namespace mgslam::optim
