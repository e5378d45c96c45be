// SE(3) pose-graph Levenberg-Marquardt with a sparse Cholesky (Eigen SimplicialLDLT).
#include "optim/pose_graph.h"

#include <Eigen/Geometry>
#include <Eigen/Sparse>
#include <Eigen/SparseCholesky>
#include <cmath>
#include <vector>

namespace mgslam::pose_graph {
namespace {

Mat3 hat(const Vec3& v) {
  Mat3 m;
  m << 0.0, -v.z(), v.y(), v.z(), 0.0, -v.x(), -v.y(), v.x(), 0.0;
  return m;
}

// SO(3) left Jacobian and its inverse at phi.
Mat3 so3_left_jacobian(const Vec3& phi) {
  const double th = phi.norm();
  const Mat3 W = hat(phi);
  if (th < 1e-6) return Mat3::Identity() + 0.5 * W + W * W / 6.0;
  return Mat3::Identity() + (1.0 - std::cos(th)) / (th * th) * W + (th - std::sin(th)) / (th * th * th) * W * W;
}

Mat3 so3_left_jacobian_inverse(const Vec3& phi) {
  const double th = phi.norm();
  const Mat3 W = hat(phi);
  if (th < 1e-6) return Mat3::Identity() - 0.5 * W + W * W / 12.0;
  const double c = 1.0 / (th * th) - (1.0 + std::cos(th)) / (2.0 * th * std::sin(th));
  return Mat3::Identity() - 0.5 * W + c * W * W;
}

// Barfoot's Q(rho, phi): the upper-right block of the SE(3) left Jacobian.
Mat3 se3_q(const Vec3& rho, const Vec3& phi) {
  const double th = phi.norm();
  const Mat3 P = hat(phi), Rh = hat(rho);
  const Mat3 PR = P * Rh, RP = Rh * P, PRP = P * Rh * P;
  double c1, c2, c3;
  if (th < 1e-4) {  // series of the coefficients below
    const double t2 = th * th;
    c1 = 1.0 / 6.0 - t2 / 120.0;
    c2 = 1.0 / 24.0 - t2 / 720.0;
    c3 = 1.0 / 120.0 - t2 / 2520.0;
  } else {
    const double s = std::sin(th), co = std::cos(th);
    const double t2 = th * th, t3 = t2 * th, t4 = t3 * th, t5 = t4 * th;
    c1 = (th - s) / t3;
    c2 = (t2 + 2.0 * co - 2.0) / (2.0 * t4);
    c3 = (2.0 * th - 3.0 * s + th * co) / (2.0 * t5);
  }
  return 0.5 * Rh + c1 * (PR + RP + PRP) + c2 * (P * PR + RP * P - 3.0 * PRP) + c3 * (PRP * P + P * PRP);
}

// Adjoint of T for twists (rho, phi): [[R, t^ R], [0, R]].
Mat6 adjoint(const Pose& T) {
  Mat6 A = Mat6::Zero();
  A.topLeftCorner<3, 3>() = T.R;
  A.topRightCorner<3, 3>() = hat(T.t) * T.R;
  A.bottomRightCorner<3, 3>() = T.R;
  return A;
}

Pose compose(const Pose& a, const Pose& b) { return Pose{a.R * b.R, a.R * b.t + a.t}; }
Pose inverse(const Pose& a) { return Pose{a.R.transpose(), -(a.R.transpose() * a.t)}; }

void orthonormalize(Mat3& R) {
  const Eigen::Quaterniond q(R);
  R = q.normalized().toRotationMatrix();
}

double total_cost(int64_t m, const int32_t* edges, const Pose* poses, const Pose* z, const double* info) {
  double cost = 0.0;
  for (int64_t k = 0; k < m; ++k) {
    Vec6 e;
    edge_residual(poses[edges[2 * k]], poses[edges[2 * k + 1]], z[k], e, nullptr, nullptr);
    const Eigen::Map<const Eigen::Matrix<double, 6, 6, Eigen::RowMajor>> O(info + 36 * k);
    cost += 0.5 * e.dot(O * e);
  }
  return cost;
}

}  // namespace

Pose exp_se3(const Vec6& xi) {
  const Vec3 rho = xi.head<3>(), phi = xi.tail<3>();
  const double th = phi.norm();
  Pose T;
  T.R = th < 1e-12 ? Mat3(Mat3::Identity() + hat(phi)) : Mat3(Eigen::AngleAxisd(th, phi / th).toRotationMatrix());
  if (th < 1e-12) orthonormalize(T.R);
  T.t = so3_left_jacobian(phi) * rho;
  return T;
}

Vec6 log_se3(const Pose& T) {
  const Eigen::AngleAxisd aa(T.R);
  const Vec3 phi = aa.angle() * aa.axis();
  Vec6 xi;
  xi.head<3>() = so3_left_jacobian_inverse(phi) * T.t;
  xi.tail<3>() = phi;
  return xi;
}

Mat6 right_jacobian_inverse(const Vec6& xi) {
  // J_r(xi) = J_l(-xi); J_l^-1 = [[Jinv, -Jinv Q Jinv], [0, Jinv]].
  const Vec3 rho = -xi.head<3>(), phi = -xi.tail<3>();
  const Mat3 Jinv = so3_left_jacobian_inverse(phi);
  Mat6 out = Mat6::Zero();
  out.topLeftCorner<3, 3>() = Jinv;
  out.bottomRightCorner<3, 3>() = Jinv;
  out.topRightCorner<3, 3>() = -Jinv * se3_q(rho, phi) * Jinv;
  return out;
}

void edge_residual(const Pose& Ti, const Pose& Tj, const Pose& Zij, Vec6& e, Mat6* Ji, Mat6* Jj) {
  const Pose Tij = compose(inverse(Ti), Tj);
  e = log_se3(compose(inverse(Zij), Tij));
  if (!Ji && !Jj) return;
  const Mat6 Jr_inv = right_jacobian_inverse(e);
  if (Jj) *Jj = Jr_inv;
  if (Ji) *Ji = -Jr_inv * adjoint(inverse(Tij));
}

Stats optimize(const Settings& s, int64_t n, Pose* poses, const uint8_t* fixed, int64_t m, const int32_t* edges,
               const Pose* measurements, const double* information) {
  Stats st;
  std::vector<int64_t> var(n, -1);
  int64_t n_free = 0;
  for (int64_t i = 0; i < n; ++i)
    if (!fixed[i]) var[i] = n_free++;
  st.initial_cost = st.final_cost = total_cost(m, edges, poses, measurements, information);
  if (n_free == 0 || m == 0) {
    st.converged = true;
    return st;
  }
  const int64_t dim = 6 * n_free;
  double lambda = s.initial_lambda;
  double cost = st.initial_cost;
  std::vector<Pose> trial(poses, poses + n);
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> solver;
  bool pattern_ready = false;
  for (int it = 0; it < s.iterations; ++it) {
    // Normal equations H dx = -g, assembled block by block.
    std::vector<Eigen::Triplet<double>> trip;
    trip.reserve(static_cast<size_t>(m) * 4 * 36 + static_cast<size_t>(dim));
    for (int64_t r = 0; r < dim; ++r) trip.emplace_back(r, r, 0.0);  // the diagonal is always stored
    Eigen::VectorXd g = Eigen::VectorXd::Zero(dim);
    Eigen::VectorXd diag = Eigen::VectorXd::Zero(dim);
    for (int64_t k = 0; k < m; ++k) {
      const int32_t i = edges[2 * k], j = edges[2 * k + 1];
      Vec6 e;
      Mat6 Ji, Jj;
      edge_residual(poses[i], poses[j], measurements[k], e, &Ji, &Jj);
      const Eigen::Map<const Eigen::Matrix<double, 6, 6, Eigen::RowMajor>> O(information + 36 * k);
      const int64_t vi = var[i], vj = var[j];
      const Mat6* J[2] = {&Ji, &Jj};
      const int64_t v[2] = {vi, vj};
      for (int a = 0; a < 2; ++a) {
        if (v[a] < 0) continue;
        const Eigen::Matrix<double, 6, 6> JtO = J[a]->transpose() * O;
        g.segment<6>(6 * v[a]) += JtO * e;
        for (int b = 0; b < 2; ++b) {
          if (v[b] < 0) continue;
          const Mat6 H = JtO * (*J[b]);
          for (int r = 0; r < 6; ++r)
            for (int c = 0; c < 6; ++c) trip.emplace_back(6 * v[a] + r, 6 * v[b] + c, H(r, c));
          if (a == b) diag.segment<6>(6 * v[a]) += H.diagonal();
        }
      }
    }
    const double gmax = g.lpNorm<Eigen::Infinity>();
    if (gmax < 1e-14) {
      st.converged = true;
      break;
    }
    Eigen::SparseMatrix<double> H0(dim, dim);
    H0.setFromTriplets(trip.begin(), trip.end());
    bool accepted = false;
    for (int attempt = 0; attempt < 10 && !accepted; ++attempt) {
      Eigen::SparseMatrix<double> H = H0;
      for (int64_t r = 0; r < dim; ++r) H.coeffRef(r, r) += lambda * (diag(r) + 1e-9);
      if (!pattern_ready) {
        solver.analyzePattern(H);
        pattern_ready = true;
      }
      solver.factorize(H);
      if (solver.info() != Eigen::Success) {
        lambda *= 10.0;
        continue;
      }
      const Eigen::VectorXd dx = solver.solve(-g);
      for (int64_t i = 0; i < n; ++i) {
        trial[i] = poses[i];
        if (var[i] >= 0) {
          trial[i] = compose(poses[i], exp_se3(dx.segment<6>(6 * var[i])));
          orthonormalize(trial[i].R);
        }
      }
      const double new_cost = total_cost(m, edges, trial.data(), measurements, information);
      if (std::isfinite(new_cost) && new_cost < cost) {
        const double decrease = (cost - new_cost) / std::max(cost, 1e-300);
        std::copy(trial.begin(), trial.end(), poses);
        cost = new_cost;
        lambda = std::max(lambda / 3.0, 1e-12);
        accepted = true;
        if (decrease < s.function_tolerance || dx.norm() < s.step_tolerance) st.converged = true;
      } else {
        lambda *= 4.0;
        if (dx.norm() < s.step_tolerance) {
          st.converged = true;
          break;
        }
      }
    }
    st.iterations = it + 1;
    if (!accepted) st.converged = true;  // no step lowers the cost: a minimum to working precision
    if (st.converged) break;
  }
  st.final_cost = cost;
  return st;
}

}  // namespace mgslam::pose_graph
