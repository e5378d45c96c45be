// SE(3) pose-graph optimisation (the essential graph of loop closure), Levenberg-Marquardt.
//
// Nodes are rigid transforms world_from_cam T_i, perturbed on the right: T_i <- T_i exp(delta_i)
// with twists delta = (rho, phi), translation first (as mgslam.geometry.exp_se3). An edge (i, j)
// measures Z_ij = i_from_j, the pose of j in i; its residual is e_ij = log(Z_ij^-1 T_i^-1 T_j)
// (6-vector, zero when the poses agree with the measurement), whitened by a 6x6 information
// matrix Omega_ij: cost = 1/2 sum e^T Omega e. Jacobians are exact (SE(3) right Jacobians).
#pragma once

#include <Eigen/Core>
#include <cstdint>

#include "optim/eigen_types.h"

namespace mgslam::pose_graph {

struct Pose {
  Mat3 R = Mat3::Identity();
  Vec3 t = Vec3::Zero();
};

struct Settings {
  int iterations = 50;              // the most LM iterations
  double initial_lambda = 1e-4;     // damping, relative to the diagonal of the normal equations
  double function_tolerance = 1e-12;  // stop when the relative cost decrease is below this
  double step_tolerance = 1e-12;      // stop when the step's norm is below this
};

struct Stats {
  int iterations = 0;
  double initial_cost = 0.0;
  double final_cost = 0.0;
  bool converged = false;
};

Pose exp_se3(const Vec6& xi);
Vec6 log_se3(const Pose& T);
Mat6 right_jacobian_inverse(const Vec6& xi);

// Residual of one edge and its Jacobians with respect to delta_i and delta_j.
void edge_residual(const Pose& Ti, const Pose& Tj, const Pose& Zij, Vec6& e, Mat6* Ji, Mat6* Jj);

// Optimises the n poses in place; fixed[i] != 0 keeps node i (at least one must be fixed).
// edges: m x 2 node indices; measurements: m poses i_from_j; information: m row-major 6 x 6.
Stats optimize(const Settings& s, int64_t n, Pose* poses, const uint8_t* fixed, int64_t m, const int32_t* edges,
               const Pose* measurements, const double* information);

}  // namespace mgslam::pose_graph
