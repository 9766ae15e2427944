#pragma once
// Central-difference Jacobians: the independent truth the analytic Jacobians are tested against.
#include <Eigen/Core>

namespace rhecs::test {

/// ∂f/∂x at x by central differences of step h; f maps a 3-vector to an R-vector.
template <int R, class F>
Eigen::Matrix<double, R, 3> centralDifferences(F&& f, const Eigen::Vector3d& x, double h = 1e-6) {
  Eigen::Matrix<double, R, 3> J;
  for (int j = 0; j < 3; ++j) {
    Eigen::Vector3d d = Eigen::Vector3d::Zero();
    d[j] = h;
    J.col(j) = (f(x + d) - f(x - d)) / (2 * h);
  }
  return J;
}

}  // namespace rhecs::test
