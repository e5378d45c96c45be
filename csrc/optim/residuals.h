// Residuals and analytic Jacobians of the tracking / bundle-adjustment terms (paper §III-A).
//
// Every residual is written as a function of a point x_in_cam = R x_in_world + t, where
// (R, t) = cam_from_world. Jacobians are returned with respect to x_in_cam; callers chain them
// with d x_in_cam / d xi = [I | -[x_in_cam]x] for the left-multiplied twist xi = (rho, phi)
// (cam_from_world <- exp(xi) cam_from_world) and d x_in_cam / d x_in_world = R.
// Residuals are "predicted minus observed" (pixels or metres), before whitening.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cmath>

#include "optim/eigen_types.h"

namespace mgslam::optim {

// Pinhole intrinsics (pixels) and the RGB-D "stereo" baseline times fx (bf, pixels * metres):
// the virtual right-image coordinate of a point at depth z is u - bf / z, as ORB-SLAM2 RGB-D.
struct Intrinsics {
  double fx, fy, cx, cy, bf;
};

inline Mat3 skew(const Vec3& v) {
  Mat3 m;
  m << 0.0, -v.z(), v.y(), v.z(), 0.0, -v.x(), -v.y(), v.x(), 0.0;
  return m;
}

// d x_in_cam / d xi for the left twist (rho, phi): [I | -[x]x].
inline Mat36 point_twist_jacobian(const Vec3& x_in_cam) {
  Mat36 j;
  j.leftCols<3>().setIdentity();
  j.rightCols<3>() = -skew(x_in_cam);
  return j;
}

// Point reprojection: e = (u, v[, u_r]) - observed. Writes dim (2 mono, 3 stereo) rows of
// e and de_dx. stereo = observed u_r >= 0.
inline void point_residual(const Intrinsics& k, const Vec3& x, const double* uv_obs, double ur_obs,
                           bool stereo, Vec3& e, Mat3& de_dx) {
  const double iz = 1.0 / x.z(), iz2 = iz * iz;
  const double u = k.fx * x.x() * iz + k.cx;
  const double v = k.fy * x.y() * iz + k.cy;
  e(0) = u - uv_obs[0];
  e(1) = v - uv_obs[1];
  de_dx.row(0) << k.fx * iz, 0.0, -k.fx * x.x() * iz2;
  de_dx.row(1) << 0.0, k.fy * iz, -k.fy * x.y() * iz2;
  if (stereo) {
    e(2) = u - k.bf * iz - ur_obs;
    de_dx.row(2) = de_dx.row(0);
    de_dx(2, 2) += k.bf * iz2;
  } else {
    e(2) = 0.0;
    de_dx.row(2).setZero();
  }
}

// Line reprojection of one endpoint: signed pixel distance of its projection to the observed
// image line l (l0 u + l1 v + l2 = 0 with l0^2 + l1^2 = 1).
inline double line2d_residual(const Intrinsics& k, const Vec3& x, const double* line, Eigen::RowVector3d& de_dx) {
  const double iz = 1.0 / x.z(), iz2 = iz * iz;
  const double u = k.fx * x.x() * iz + k.cx;
  const double v = k.fy * x.y() * iz + k.cy;
  de_dx << line[0] * k.fx * iz, line[1] * k.fy * iz,
      -(line[0] * k.fx * x.x() + line[1] * k.fy * x.y()) * iz2;
  return line[0] * u + line[1] * v + line[2];
}

// The paper's 3D line back-projection error of one endpoint x (camera frame):
//   e = e_3D + beta * e_P = |(x - a) x (x - b)| / |a - b| + beta * |x - own|,
// where a, b are the observed segment's back-projected endpoints and own is the one of them
// that corresponds to x. Non-differentiable points (zero norms) get a zero gradient part.
inline double line3d_residual(const Vec3& x, const Vec3& a, const Vec3& b, const Vec3& own, double beta,
                              Eigen::RowVector3d& de_dx) {
  const Vec3 ab = b - a;
  const double len = ab.norm();
  const Vec3 d = len > 0.0 ? Vec3(ab / len) : Vec3::Zero();
  const Vec3 v = x - a;
  const Vec3 perp = v - v.dot(d) * d;
  const double e3d = perp.norm();
  const Vec3 w = x - own;
  const double ep = w.norm();
  de_dx.setZero();
  if (e3d > 1e-15) de_dx += perp.transpose() / e3d;
  if (ep > 1e-15) de_dx += beta * w.transpose() / ep;
  return e3d + beta * ep;
}

// Huber weight and robust cost of a whitened squared error chi2 with threshold delta (on the
// square root): weight 1 inside, delta / sqrt(chi2) outside; cost chi2 or 2 delta sqrt(chi2) - delta^2.
inline double huber_weight(double chi2, double delta) {
  if (delta <= 0.0 || chi2 <= delta * delta) return 1.0;
  return delta / std::sqrt(chi2);
}
inline double huber_cost(double chi2, double delta) {
  if (delta <= 0.0 || chi2 <= delta * delta) return chi2;
  return 2.0 * delta * std::sqrt(chi2) - delta * delta;
}

// exp of a twist (rho, phi) as a rotation and translation.
inline void exp_se3(const Vec6& xi, Mat3& R, Vec3& t) {
  const Vec3 rho = xi.head<3>(), phi = xi.tail<3>();
  const double theta = phi.norm();
  const Mat3 W = skew(phi);
  Mat3 V;
  if (theta < 1e-10) {
    R = Mat3::Identity() + W;
    V = Mat3::Identity() + 0.5 * W;
  } else {
    const double a = std::sin(theta) / theta;
    const double b = (1.0 - std::cos(theta)) / (theta * theta);
    const double c = (1.0 - a) / (theta * theta);
    R = Mat3::Identity() + a * W + b * W * W;
    V = Mat3::Identity() + b * W + c * W * W;
  }
  t = V * rho;
}

// cam_from_world <- exp(xi) cam_from_world, rotation re-orthonormalised.
inline void apply_left_twist(const Vec6& xi, Mat3& R, Vec3& t) {
  Mat3 dR;
  Vec3 dt;
  exp_se3(xi, dR, dt);
  t = dR * t + dt;
  R = Eigen::Quaterniond(dR * R).normalized().toRotationMatrix();
}

}  // namespace mgslam::optim
