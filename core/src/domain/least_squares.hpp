#pragma once
// The one nonlinear least-squares solver of the domain models (internal to core): a short
// Levenberg–Marquardt with a central-difference Jacobian, and the covariance of its solution.
// Used by Tsai's calibration (domain/README.md §8.1) and the system calibration (§8.2).
//
// Why hand-written rather than Eigen's unsupported LevenbergMarquardt: (a) the residuals are
// CameraModel::projectPoint itself, so no derivative of it (through the Newton inversion of the
// distortion) has to be written and kept in step; (b) a projection can fail (behind the camera,
// or no distorted point for q < 0), and a step that makes one fail must be rejected, which is a
// boolean residual here. The parameters are scaled (p = scale ⊙ z, each scale a typical
// magnitude) so that Marquardt's damping and the difference steps are uniform.
#include <Eigen/Core>
#include <functional>
#include <optional>

namespace rhecs::lsq {

/// r(p) into `out`; false where the model cannot be evaluated (a point does not project).
using Residuals = std::function<bool(const Eigen::VectorXd& p, Eigen::VectorXd& out)>;

struct LmOutcome {
  Eigen::VectorXd p;
  int iterations = 0;
  bool converged = false;
};

/// ∂r/∂z with p = scale ⊙ z, by central differences of step 1e-6 in z; m residuals. False where
/// r cannot be evaluated at a difference point.
bool jacobian(const Residuals& r, const Eigen::VectorXd& p, const Eigen::VectorXd& scale, Eigen::Index m,
              Eigen::MatrixXd& J);

/// Minimises |r(p)|² from p. Converged: the relative decrease of the cost fell below 1e-12, or no
/// damped step decreases it any more (the minimum to numerical precision). iterations = 0 and
/// not converged: r cannot be evaluated at the start.
LmOutcome levenbergMarquardt(const Residuals& r, Eigen::VectorXd p, const Eigen::VectorXd& scale, int max_iterations);

/// σ̂² (JᵀJ)⁻¹ with σ̂² = |res|² / (m − P), the covariance of the scaled parameters z at a
/// least-squares solution (J = ∂r/∂z, m rows, P columns). Empty when m ≤ P.
std::optional<Eigen::MatrixXd> covariance(const Eigen::MatrixXd& J, const Eigen::VectorXd& res);

}  // namespace rhecs::lsq
