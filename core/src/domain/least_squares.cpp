// Levenberg–Marquardt and the solution's covariance (least_squares.hpp).
#include "least_squares.hpp"

#include <Eigen/Dense>
#include <algorithm>

namespace rhecs::lsq {

bool jacobian(const Residuals& r, const Eigen::VectorXd& p, const Eigen::VectorXd& scale, Eigen::Index m,
              Eigen::MatrixXd& J) {
  constexpr double h = 1e-6;
  J.resize(m, p.size());
  Eigen::VectorXd plus(m), minus(m), q = p;
  for (Eigen::Index j = 0; j < p.size(); ++j) {
    q[j] = p[j] + h * scale[j];
    if (!r(q, plus)) return false;
    q[j] = p[j] - h * scale[j];
    if (!r(q, minus)) return false;
    q[j] = p[j];
    J.col(j) = (plus - minus) / (2 * h);
  }
  return true;
}

LmOutcome levenbergMarquardt(const Residuals& r, Eigen::VectorXd p, const Eigen::VectorXd& scale, int max_iterations) {
  Eigen::VectorXd res, trial_res;
  if (!r(p, res)) return {p, 0, false};
  double cost = res.squaredNorm(), lambda = 1e-3;
  Eigen::MatrixXd J;
  for (int it = 1; it <= max_iterations; ++it) {
    if (!jacobian(r, p, scale, res.size(), J)) return {p, it, false};
    const Eigen::MatrixXd H = J.transpose() * J;
    const Eigen::VectorXd g = J.transpose() * res;
    const double old_cost = cost;
    for (;;) {
      Eigen::MatrixXd A = H;
      // Marquardt's scaling by diag(H), floored so that a parameter the data barely see is damped too.
      A.diagonal() += lambda * H.diagonal().cwiseMax(1e-12 * H.diagonal().maxCoeff());
      const Eigen::VectorXd dz = -A.ldlt().solve(g);
      const Eigen::VectorXd trial = p + scale.cwiseProduct(dz);
      if (dz.allFinite() && r(trial, trial_res) && trial_res.squaredNorm() < cost) {
        p = trial, res = trial_res, cost = trial_res.squaredNorm();
        lambda = std::max(lambda / 10, 1e-12);
        break;
      }
      lambda *= 10;
      if (lambda > 1e12) return {p, it, true};
    }
    if (old_cost - cost <= 1e-12 * old_cost) return {p, it, true};
  }
  return {p, max_iterations, false};
}

std::optional<Eigen::MatrixXd> covariance(const Eigen::MatrixXd& J, const Eigen::VectorXd& res) {
  const Eigen::Index m = J.rows(), n = J.cols();
  if (m <= n) return std::nullopt;
  const double s2 = res.squaredNorm() / static_cast<double>(m - n);
  const Eigen::MatrixXd H = J.transpose() * J;
  return Eigen::MatrixXd(s2 * H.ldlt().solve(Eigen::MatrixXd::Identity(n, n)));
}

}  // namespace rhecs::lsq
