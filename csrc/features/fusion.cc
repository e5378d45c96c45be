#include "features/fusion.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <utility>
#include <vector>

namespace mgslam::fusion {

namespace {

struct Seg {
  double p[2], q[2];
};

struct Geometry {
  double u[2], length;
};

Geometry geometry(const Seg& s) {
  const double dx = s.q[0] - s.p[0], dy = s.q[1] - s.p[1];
  const double length = std::hypot(dx, dy);
  const double inv = 1.0 / std::max(length, 1e-12);
  return {{dx * inv, dy * inv}, length};
}

// Pairs (i < j) of segments with an endpoint of one within `radius` of an endpoint of the other
// (a sweep over the endpoints sorted by x), sorted and unique.
std::vector<std::pair<int64_t, int64_t>> candidate_pairs(const std::vector<Seg>& segs, double radius) {
  const int64_t n = static_cast<int64_t>(segs.size());
  auto point = [&](int64_t e) { return (e & 1) ? segs[e >> 1].q : segs[e >> 1].p; };
  std::vector<int64_t> order(2 * n);
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](int64_t a, int64_t b) { return point(a)[0] < point(b)[0]; });
  std::vector<std::pair<int64_t, int64_t>> pairs;
  const double r2 = radius * radius;
  for (size_t a = 0; a < order.size(); ++a) {
    const double* pa = point(order[a]);
    for (size_t b = a + 1; b < order.size(); ++b) {
      const double* pb = point(order[b]);
      if (pb[0] - pa[0] > radius) break;
      const double dx = pb[0] - pa[0], dy = pb[1] - pa[1];
      const int64_t si = order[a] >> 1, sj = order[b] >> 1;
      if (si != sj && dx * dx + dy * dy <= r2) pairs.emplace_back(std::min(si, sj), std::max(si, sj));
    }
  }
  std::sort(pairs.begin(), pairs.end());
  pairs.erase(std::unique(pairs.begin(), pairs.end()), pairs.end());
  return pairs;
}

// Whether a and b satisfy the fusion criteria; their gap (nearest endpoints, px) in *gap.
bool mergeable(const Seg& a, const Seg& b, const Params& prm, double* gap) {
  const Geometry ga = geometry(a), gb = geometry(b);
  if (!(std::fabs(ga.u[0] * gb.u[0] + ga.u[1] * gb.u[1]) >= prm.cos_max_angle)) return false;
  if (!(ga.length > 0.0 && gb.length > 0.0)) return false;
  const double* ea[2] = {a.p, a.q};
  const double* eb[2] = {b.p, b.q};
  double d2 = INFINITY;
  for (const double* x : ea)
    for (const double* y : eb) d2 = std::min(d2, (x[0] - y[0]) * (x[0] - y[0]) + (x[1] - y[1]) * (x[1] - y[1]));
  *gap = std::sqrt(d2);
  if (!(*gap < prm.max_gap_px)) return false;
  auto along = [&](const double* x) { return x[0] * ga.u[0] + x[1] * ga.u[1]; };
  const double sa0 = along(a.p), sa1 = along(a.q), sb0 = along(b.p), sb1 = along(b.q);
  const double overlap =
      std::min(std::max(sa0, sa1), std::max(sb0, sb1)) - std::max(std::min(sa0, sa1), std::min(sb0, sb1));
  if (!(overlap <= prm.max_overlap_px)) return false;
  auto perp = [](const double* x, const double* origin, const Geometry& g) {
    return std::fabs((x[0] - origin[0]) * -g.u[1] + (x[1] - origin[1]) * g.u[0]);
  };
  const double b_to_a = std::max(perp(b.p, a.p, ga), perp(b.q, a.p, ga));
  const double a_to_b = std::max(perp(a.p, b.p, gb), perp(a.q, b.p, gb));
  return b_to_a < prm.max_perp_px && a_to_b < prm.max_perp_px;
}

// The segment through two pieces: length-weighted PCA of the pieces as uniform pixel sets, the
// orientation of the longer piece, spanning the extreme projections of the four endpoints.
Seg refit(const Seg& a, const Seg& b) {
  const Seg* pieces[2] = {&a, &b};
  double w[2], d[2][2], mid[2][2];
  for (int k = 0; k < 2; ++k) {
    d[k][0] = pieces[k]->q[0] - pieces[k]->p[0];
    d[k][1] = pieces[k]->q[1] - pieces[k]->p[1];
    w[k] = std::hypot(d[k][0], d[k][1]);
    mid[k][0] = 0.5 * (pieces[k]->p[0] + pieces[k]->q[0]);
    mid[k][1] = 0.5 * (pieces[k]->p[1] + pieces[k]->q[1]);
  }
  const double w_sum = std::max(w[0] + w[1], 1e-12);
  const double mean[2] = {(w[0] * mid[0][0] + w[1] * mid[1][0]) / w_sum,
                          (w[0] * mid[0][1] + w[1] * mid[1][1]) / w_sum};
  double sxx = 0.0, sxy = 0.0, syy = 0.0;
  for (int k = 0; k < 2; ++k) {
    const double cx = mid[k][0] - mean[0], cy = mid[k][1] - mean[1];
    sxx += w[k] * (cx * cx + d[k][0] * d[k][0] / 12.0);
    sxy += w[k] * (cx * cy + d[k][0] * d[k][1] / 12.0);
    syy += w[k] * (cy * cy + d[k][1] * d[k][1] / 12.0);
  }
  // Principal eigenvector of [[sxx, sxy], [sxy, syy]] (the larger eigenvalue).
  const double half = 0.5 * (sxx - syy);
  const double lambda = 0.5 * (sxx + syy) + std::hypot(half, sxy);
  double axis[2];
  if (sxx >= syy) {
    axis[0] = lambda - syy, axis[1] = sxy;
  } else {
    axis[0] = sxy, axis[1] = lambda - sxx;
  }
  const double norm = std::hypot(axis[0], axis[1]);
  if (norm > 0.0) {
    axis[0] /= norm, axis[1] /= norm;
  } else {
    axis[0] = 1.0, axis[1] = 0.0;
  }
  const double* longest = d[w[1] > w[0] ? 1 : 0];
  if (axis[0] * longest[0] + axis[1] * longest[1] < 0.0) axis[0] = -axis[0], axis[1] = -axis[1];
  double smin = INFINITY, smax = -INFINITY;
  for (const Seg* s : pieces)
    for (const double* e : {s->p, s->q}) {
      const double t = (e[0] - mean[0]) * axis[0] + (e[1] - mean[1]) * axis[1];
      smin = std::min(smin, t);
      smax = std::max(smax, t);
    }
  return {{mean[0] + smin * axis[0], mean[1] + smin * axis[1]},
          {mean[0] + smax * axis[0], mean[1] + smax * axis[1]}};
}

}  // namespace

int64_t fuse_segments(const float* segments, int64_t n, const Params& params, float* out) {
  std::vector<Seg> segs(n);
  for (int64_t i = 0; i < n; ++i)
    segs[i] = {{segments[4 * i], segments[4 * i + 1]}, {segments[4 * i + 2], segments[4 * i + 3]}};
  std::vector<char> alive(n, 1), changed(n, 1), used(n);
  if (n >= 2) {
    const auto original = candidate_pairs(segs, params.max_gap_px + params.max_perp_px);
    std::vector<int64_t> owner(n);
    std::iota(owner.begin(), owner.end(), 0);
    struct Merge {
      int64_t i, j;
      double gap;
    };
    std::vector<std::pair<int64_t, int64_t>> pairs;
    std::vector<Merge> merges;
    for (int round = 0; round < params.max_rounds; ++round) {
      pairs.clear();
      for (const auto& [i, j] : original) {
        const int64_t ci = owner[i], cj = owner[j];
        if (ci != cj && (changed[ci] || changed[cj])) pairs.emplace_back(std::min(ci, cj), std::max(ci, cj));
      }
      if (pairs.empty()) break;
      std::sort(pairs.begin(), pairs.end());
      pairs.erase(std::unique(pairs.begin(), pairs.end()), pairs.end());
      merges.clear();
      for (const auto& [i, j] : pairs) {
        double gap;
        if (mergeable(segs[i], segs[j], params, &gap)) merges.push_back({i, j, gap});
      }
      std::fill(changed.begin(), changed.end(), 0);
      if (merges.empty()) break;
      std::stable_sort(merges.begin(), merges.end(), [](const Merge& a, const Merge& b) { return a.gap < b.gap; });
      std::fill(used.begin(), used.end(), 0);
      std::vector<int64_t> remap(n);
      std::iota(remap.begin(), remap.end(), 0);
      for (const Merge& m : merges) {
        if (used[m.i] || used[m.j]) continue;
        used[m.i] = used[m.j] = 1;
        segs[m.i] = refit(segs[m.i], segs[m.j]);
        alive[m.j] = 0;
        changed[m.i] = 1;
        remap[m.j] = m.i;
      }
      for (int64_t& o : owner) o = remap[o];
    }
  }
  int64_t k = 0;
  for (int64_t i = 0; i < n; ++i) {
    if (!alive[i]) continue;
    const double v[4] = {segs[i].p[0], segs[i].p[1], segs[i].q[0], segs[i].q[1]};
    for (int c = 0; c < 4; ++c) out[4 * k + c] = static_cast<float>(v[c]);
    ++k;
  }
  return k;
}

}  // namespace mgslam::fusion
