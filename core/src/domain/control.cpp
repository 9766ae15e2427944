#include "rhecs/domain/control.hpp"

#include <Eigen/Dense>
#include <Eigen/SVD>
#include <algorithm>
#include <cmath>

namespace rhecs {

Eigen::Vector3d cartesianError(const Eigen::Vector4d& error_px, const Eigen::Matrix<double, 4, 3>& J) {
  // (JᵀJ)⁻¹Jᵀe by the normal equations: J has full column rank wherever the two cameras see the
  // point from different directions (their rays are not parallel).
  return (J.transpose() * J).ldlt().solve(J.transpose() * error_px);
}

Eigen::Vector3d VisualServoLaw::step(const Eigen::Vector4d& error_px, const Eigen::Matrix<double, 4, 3>& J, double dt_s) {
  const Eigen::Vector3d x = cartesianError(error_px, J);
  cartesian_error_m_ = x;  // NaN stays NaN: no arrival judged on it
  if (!x.allFinite() || !(dt_s > 0)) return Eigen::Vector3d::Zero();  // nothing to act on: stop, the integral kept
  auto output = [&](const Eigen::Vector3d& z) { return Eigen::Vector3d(-(gains_.k_p_per_s * x + gains_.k_i_per_s2 * z)); };
  // Conditional integration: the integral grows only when the output it gives is not limited
  // (it may always shrink), and never beyond its bound.
  Eigen::Vector3d z = integral_m_s_ + x * dt_s;
  if (z.norm() > gains_.max_integral_m_times_s) z *= gains_.max_integral_m_times_s / z.norm();
  if (output(z).norm() > gains_.max_speed_m_s && z.norm() > integral_m_s_.norm()) z = integral_m_s_;
  integral_m_s_ = z;
  Eigen::Vector3d v = output(z);
  saturated_ = v.norm() > gains_.max_speed_m_s;
  if (saturated_) v *= gains_.max_speed_m_s / v.norm();
  return v;
}

Eigen::Vector3d jointVelocityFor(const FingerKinematics& finger, const Eigen::Vector3d& q, const Eigen::Vector3d& v_m_s,
                                 double dt_s) {
  // The inverse through the SVD, damped only near a singularity (the finger stretched or
  // folded): λ² = λ₀² (1 − (σ₃/ε)²) when the least singular value σ₃ < ε (Maciejewski &
  // Klein), so elsewhere the tip moves exactly as asked. The links' Jacobian columns are
  // ~5 cm/rad; ε = 5 mm/rad, λ₀ = 5 mm/rad.
  constexpr double kEpsilon = 5e-3, kLambda0 = 5e-3;
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(finger.jacobian(q), Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Vector3d sigma = svd.singularValues();
  const double least = sigma[2];
  const double lambda2 = least < kEpsilon ? kLambda0 * kLambda0 * (1 - (least / kEpsilon) * (least / kEpsilon)) : 0.0;
  const Eigen::Vector3d gain = sigma.array() / (sigma.array().square() + lambda2).max(1e-300);
  Eigen::Vector3d qdot = svd.matrixV() * gain.asDiagonal() * svd.matrixU().transpose() * v_m_s;
  if (!qdot.allFinite() || !q.allFinite() || !(dt_s > 0)) return Eigen::Vector3d::Zero();  // stop rather than guess
  const JointLimits& lim = finger.limits();
  // Speed: scaled as a whole, so the tip keeps its direction.
  double worst = 1.0;
  for (int j = 0; j < 3; ++j) worst = std::max(worst, std::abs(qdot[j]) / lim.max_speed_rad_s[j]);
  qdot /= worst;
  // Position: no joint may pass its limit within the period.
  for (int j = 0; j < 3; ++j) {
    const double room_up = (lim.max_rad[j] - q[j]) / dt_s, room_down = (lim.min_rad[j] - q[j]) / dt_s;
    qdot[j] = std::clamp(qdot[j], std::min(room_down, 0.0), std::max(room_up, 0.0));
  }
  return qdot;
}

}  // namespace rhecs
