// The fixed-size Eigen types the native solvers share (double precision).
#pragma once

#include <Eigen/Core>

namespace mgslam {

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;
using Vec6 = Eigen::Matrix<double, 6, 1>;
using Mat6 = Eigen::Matrix<double, 6, 6>;
using Mat36 = Eigen::Matrix<double, 3, 6>;

}  // namespace mgslam
